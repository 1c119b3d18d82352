// drained — the De << 1 limit of the pore pressure (paper Eq. 15; docs/model.md section 2):
//
//   div(kappa/eta grad P') = div u_s   each coupling step (no storage term),
//
// same grid, boundary conditions and grain forces as dpp. A sparse Cholesky factorisation
// (Eigen) of the operator is reused while kappa changes by less than refactor_tol (relative,
// largest over the cells) since it was computed. The cheaper model where De << 1 (check warns
// above De = 0.1). Parameters: the common fluid keys, refactor_tol [1].
#include <spdlog/spdlog.h>

#include "liquefy/grid_fluid.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"
#include "liquefy/pressure.hpp"

namespace liquefy {
namespace {

class Drained final : public GridFluid {
 public:
  Drained(const Params& p, const PluginContext& ctx)
      : GridFluid(p, ctx.log, "drained"), tol_(p.real("refactor_tol")) {}

  void setup(World& w, const PermeabilityLaw* perm) override {
    GridFluid::setup(w, perm);
    solver_ = std::make_unique<DrainedPressure>(grid_, eta_, tol_);
  }

  void save_state(StateOut& o) override {
    save_grid_state(o);
    solver_->save(o);
  }
  void restore(World&, const PermeabilityLaw* perm, StateIn& in) override {
    restore_grid_state(perm, in);
    solver_ = std::make_unique<DrainedPressure>(grid_, eta_, tol_);
    solver_->load(in);
  }

  void summarize(Summary& s) const override {
    GridFluid::summarize(s);
    s.set("fluid.drained.solves", static_cast<long long>(solver_->solves()));
    s.set("fluid.drained.factorizations", static_cast<long long>(solver_->factorizations()));
  }

 protected:
  void solve(double, double) override {
    solver_->set_permeability(kappa());
    solver_->solve(source());
    p_ = solver_->pressure();
  }
  bool drained() const override { return true; }

 private:
  double tol_;
  std::unique_ptr<DrainedPressure> solver_;
};

void declare(OptionSet& o) {
  GridFluid::declare_common(o);
  o.integer("every", 20, "Solve for the pressure every n solid steps (coupling interval)",
            Range::at_least(1))
      .real("refactor_tol", 0.01, "1",
            "Refactorise once kappa has changed by more than this fraction in some cell",
            Range::non_negative());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext& ctx) {
  return std::make_unique<Drained>(p, ctx);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("drained", ::liquefy::Role::Fluid,
               "Drained pore pressure (De << 1): a Poisson problem per coupling step (Eigen)",
               ::liquefy::declare, ::liquefy::create)
