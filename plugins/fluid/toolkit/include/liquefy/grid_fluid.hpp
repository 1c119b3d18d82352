#pragma once
// Common part of the grid-based pore-fluid plugins (dpp, drained): fluid level, grid, grain ->
// grid fields, permeability, buoyancy plus the dynamic force -grad P' V / (1 - phi) on the
// grains, and the derived figures of `liquefy check` (docs/model.md sections 2-5).
// A subclass only solves for P' (solve()).
#include <memory>
#include <string>
#include <vector>

#include "liquefy/fluid_fields.hpp"
#include "liquefy/fluid_grid.hpp"
#include "liquefy/options.hpp"
#include "liquefy/roles.hpp"

namespace spdlog {
class logger;
}

namespace liquefy {

class GridFluid : public FluidModel, public FluidFields {
 public:
  // Declares level / level_above_top, beta, eta, spacing, phi_c ([fluid] rho_f is the
  // framework's: one fluid density for every plugin that needs it).
  static void declare_common(OptionSet& o);
  GridFluid(const Params& p, std::shared_ptr<spdlog::logger> log, std::string name);
  ~GridFluid() override;

  void setup(World& w, const PermeabilityLaw* permeability) override;
  void update(World& w, double t, double dt) override;
  bool needs_permeability() const override { return true; }
  std::string check_report(const FluidCheckInput& in) const override;
  const std::vector<double>& pressure() const override { return p_; }
  void summarize(Summary& s) const override;

  const FluidGrid* grid() const override { return &grid_; }
  bool has_grid() const override { return true; }
  std::string state_error() const override;
  const std::vector<double>& permeability_field() const override { return kappa_; }
  double level() const override { return level_; }
  double fluid_density() const override { return rho_f_; }
  double viscosity() const override { return eta_; }
  double compressibility() const override { return beta_; }
  double kappa0() const override { return perm_ ? perm_->kappa0() : 0.0; }
  double permeability_at(double phi, double r2) const override {
    return perm_ ? perm_->at(phi, r2) : 0.0;
  }
  const std::vector<double>& kappa() const { return kappa_; }
  bool checkpoints() const override { return true; }
  const std::vector<double>& source() const { return div_; }

 protected:
  // Advance P' over (t - dt, t] with the current coefficients and source; write p_.
  virtual void solve(double t, double dt) = 0;
  virtual bool drained() const = 0;
  std::vector<double> p_;
  FluidGrid grid_;
  double beta_, eta_;
  bool allow_unstable_ = false;  // [fluid] allow_unstable: run past a stability limit
  std::shared_ptr<spdlog::logger> log_;
  const Params params_;

  // What `check` knows of the layer before it runs: phi0, kappa0 = kappa(phi0, <r>^2),
  // D = kappa0 / (beta eta phi0), the grid spacing and the coupling interval dt_c.
  struct CheckState {
    double phi0 = 0, kappa0 = 0, D = 0, dx = 0, dtc = 0;
    bool grains = false, assumed_phi0 = false;
  };
  CheckState check_state(const FluidCheckInput& in) const;

  // Checkpoints: the level, the grid and its fields (diagnostics read them between coupling
  // steps), P' and kappa; a subclass adds its solver's state after them.
  void save_grid_state(StateOut& o) const;
  void restore_grid_state(const PermeabilityLaw* permeability, StateIn& in);

 private:
  std::string name_;
  double rho_f_;
  LevelSetting level_setting_;
  double level_ = 0;  // the absolute level when given (check), the resolved one after setup
  std::optional<double> spacing_;
  double phi_c_;
  SurfaceRule surface_rule_;
  WallRule wall_rule_;
  WallVelocity wall_velocity_;
  const PermeabilityLaw* perm_ = nullptr;
  std::vector<double> kappa_, div_, gx_, gy_, buoy_;
  // The check's dimensionless numbers, kept for summary.json (check runs before every run)
  mutable double check_td_ = 0, check_de_ = 0, check_D_ = 0;
};

}  // namespace liquefy
