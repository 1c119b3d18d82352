#pragma once
// The Eulerian grid of the pore-fluid models (physics.md §3, paper Sec. III A), shared by the
// dpp and drained plugins.
//
// Cells: nx x ny, spacing dx x dy (dx = L / nx, dy = level / ny, both close to the requested
// spacing, 2 mean diameters by default), from the wall's centre line y = 0 up to the fluid
// level; periodic in x. Unknowns sit at cell centres (finite volumes).
//
// Grain -> grid: bilinear (cloud-in-cell) weights of each grain's volume on the four nearest
// cell centres (rows beyond the first and last centre clamp to them):
//   phi = 1 - sum w V / (dx dy d_mean)   (3D porosity of a monolayer one mean diameter thick)
//   u_s = sum w V u / sum w V,           r2 = sum w V r^2 / sum w V
// Wall grains contribute the upper halves of their volumes to phi (and their velocity to u_s).
// Grid -> grain: grad P' and phi interpolated back with the same weights; the force on grain i
// is -grad P' V_i / (1 - phi)  (Eq. 17).
#include <cstddef>
#include <optional>
#include <vector>

#include "liquefy/options.hpp"
#include "liquefy/state.hpp"
#include "liquefy/world.hpp"

namespace spdlog {
class logger;
}

namespace liquefy {

// Volume of a sphere (centre height y, radius r) below the fluid level [m^3].
double immersed_volume(double y, double r, double level);

// The fluid level as every fluid model takes it: `level` (absolute, above the wall's centre line
// y = 0) or `level_above_top` (above the initial top of the highest free grain), at most one;
// neither: at that top.
void declare_level(OptionSet& o);
struct LevelSetting {
  std::optional<double> absolute;
  double above_top = 0;
  explicit LevelSetting(const Params& p);
  // The level for this world [m]; `top` is the highest free grain's top (no free grains: the
  // absolute level is needed). Logs how it was set.
  double resolve(const World& w, spdlog::logger& log) const;
};

class FluidGrid {
 public:
  FluidGrid() = default;
  FluidGrid(double width, double level, double spacing, double mean_diameter);

  std::size_t nx() const { return nx_; }
  std::size_t ny() const { return ny_; }
  std::size_t size() const { return nx_ * ny_; }
  double dx() const { return dx_; }
  double dy() const { return dy_; }
  double level() const { return level_; }
  std::size_t index(std::size_t ix, std::size_t iy) const { return iy * nx_ + ix; }
  double yc(std::size_t iy) const { return (static_cast<double>(iy) + 0.5) * dy_; }

  // Grain fields onto the grid: phi, u_s (x, y) and mean r^2 per cell; grains above the level
  // are ignored. porosity_cap bounds phi from above (sparse cells near the surface). Keeps each
  // grain's weights for apply_forces().
  void deposit(const World& w);
  const std::vector<double>& phi() const { return phi_; }
  const std::vector<double>& usx() const { return usx_; }
  const std::vector<double>& usy() const { return usy_; }
  const std::vector<double>& r2() const { return r2_; }
  std::vector<double>& phi() { return phi_; }
  std::vector<double>& usx() { return usx_; }
  std::vector<double>& usy() { return usy_; }
  std::vector<double>& r2() { return r2_; }

  // div u_s at cell centres (finite volumes: face velocities are means of the two cells; the
  // bottom face carries the wall's zero vertical velocity, the top face the top cell's).
  void divergence(std::vector<double>& div) const;
  // grad P' at cell centres from cell-centre P' (P' = 0 on the top face, dP'/dy = 0 at the
  // bottom): central differences inside, one-sided to the boundary values at the edges.
  void gradient(const std::vector<double>& p, std::vector<double>& gx, std::vector<double>& gy) const;
  // Forces -grad P' V / (1 - phi) on the free grains below the level, written to fx_ext/fy_ext
  // (added to `base_fy`, e.g. buoyancy, when given). The grains must stand where the last
  // deposit() saw them: their weights are the ones it computed (a coupling step deposits, solves
  // and applies at one instant); another grain count or step is refused.
  void apply_forces(World& w, const std::vector<double>& gx, const std::vector<double>& gy,
                    const std::vector<double>* base_fy = nullptr) const;

  // Mean of a cell-centre field over each row (ny values, bottom row first).
  std::vector<double> row_average(const std::vector<double>& field) const;
  // A row-averaged field at height y: linear between row centres, the first row's value below
  // the first centre, and linear to `top_value` at the level.
  double at_height(const std::vector<double>& rows, double y, double top_value) const;
  // A cell-centre field at a point, with the grains' bilinear weights.
  double interpolate(const std::vector<double>& field, double x, double y) const;
  // The solid volume a cell holds after deposit() [m^3].
  const std::vector<double>& solid_volume() const { return vol_; }

 private:
  struct Stencil {
    std::size_t c[4];
    double w[4];
  };
  Stencil stencil(double x, double y) const;

  std::size_t nx_ = 0, ny_ = 0;
  double width_ = 0, level_ = 0, dx_ = 0, dy_ = 0, d_mean_ = 0;
  std::vector<double> phi_, usx_, usy_, r2_, vol_;
  std::vector<Stencil> stencils_;  // per grain, from the last deposit() (not saved: it redoes them)
  std::int64_t stencil_step_ = -1;  // the world's step at that deposit

  // Checkpoints: the geometry and the fields of the last deposit() (diagnostics read them
  // between coupling steps).
  template <class A, class S>
  static void fields(A& a, S& g) {
    a(g.nx_, g.ny_, g.width_, g.level_, g.dx_, g.dy_, g.d_mean_, g.phi_, g.usx_, g.usy_, g.r2_, g.vol_);
  }
  friend void state_fields(StateOut& a, const FluidGrid& g) { fields(a, g); }
  friend void state_fields(StateIn& a, FluidGrid& g) { fields(a, g); }
};

}  // namespace liquefy
