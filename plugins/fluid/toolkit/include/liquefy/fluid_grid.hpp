#pragma once
// The Eulerian grid of the pore-fluid models (docs/model.md section 2, paper Sec. III A), shared by the
// dpp and drained plugins.
//
// Cells: nx x ny, spacing dx x dy (dx = L / nx, dy = level / ny, both close to the requested
// spacing, 2 mean diameters by default), from the wall's centre line y = 0 up to the fluid
// level; periodic in x. Unknowns sit at cell centres (finite volumes).
//
// Grain -> grid: bilinear (cloud-in-cell) weights of each grain's volume on the four nearest
// cell centres (rows beyond the first and last centre clamp to them). On a grid finer than 2
// mean diameters the kernel keeps the default grid's width: a tent of half-width 2 d_mean in
// each direction over the cells it reaches (up to 4 x 4; normalised; rows beyond the grid fold
// onto the first and last), so that the porosity's noise does not grow as the grid is refined:
//   phi = 1 - sum w V / (dx dy d_mean)   (3D porosity of a monolayer one mean diameter thick)
//   u_s = sum w V u / sum w V,           r2 = sum w V r^2 / sum w V
// Wall grains contribute the upper halves of their volumes to phi (and their velocity to u_s).
// Grid -> grain: grad P' and phi interpolated back with the same weights; the force on grain i
// is -grad P' V_i / (1 - phi)  (Eq. 17).
//
// The free surface (SurfaceRule, docs/model.md section 3):
//   CellAverage: the bed is whatever the deposit gives each cell; P' = 0 on the grid's top face
//     (the fluid level), half a cell above the top row's centres. A partly filled top row is a
//     loose cell: its phi, kappa and 1/(1 - phi) are the cell averages of packing and clear water.
//   Bed (default of the dpp and drained plugins): each column's bed surface s is located from
//     the grains (the column's solid volume above the bulk rows, packed at the porosity phi_b of
//     the rows just below the surface); P' = 0 at s (hydrostatic clear water above it, no Darcy
//     resistance, no storage). The column's highest unknown (its "top cell", the highest cell
//     whose centre lies at least a quarter cell below s) is packed at phi_b, and its flux to
//     P' = 0 runs over its true distance s - y_c (a ghost point: exact for a linear P'). Its
//     storage is its own cell's (phi_b beta): on Terzaghi's column that node-centred choice is
//     as accurate as a surface on a cell face (a control volume stretched to s triples the worst
//     error; docs/model.md). Cells above it are clear water: P' = 0, decoupled.
// The wall (WallRule): dP'/dy = 0 on the wall face (no flow) in the operator; row 0's gradient
//   for the forces is Linear: (-3 P0 + 4 P1 - P2) / (2 dy), exact for any quadratic (a linear
//   P' as well as the zero-slope one); Mirror: the legacy ghost P(-1) = P(0), (P1 - P0) / 2dy,
//   which halves a linear P'.
// The wall's grains (WallVelocity): glued to the wall, half inside the fluid, they count in phi
//   with half their volume. Include: their velocity (the drive's) enters u_s like any grain's
//   (the legacy rule); Exclude: u_s is the free grains' volume-weighted mean, since the wall's
//   rigid translation has no divergence (a cell's blend of the wall's velocity with the bed's,
//   in proportions that change as the wall's grains slide past the fixed cells, is not a
//   strain of the solid). docs/model.md, section 4.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "liquefy/options.hpp"
#include "liquefy/state.hpp"
#include "liquefy/world.hpp"

namespace spdlog {
class logger;
}

namespace liquefy {

enum class SurfaceRule : std::uint8_t { CellAverage = 0, Bed = 1 };
enum class WallRule : std::uint8_t { Mirror = 0, Linear = 1 };
enum class WallVelocity : std::uint8_t { Include = 0, Exclude = 1 };
// The role of a cell in the pressure problem.
enum class CellRole : std::uint8_t { Bulk = 0, Top = 1, Clear = 2 };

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
  // The deposit kernel's half-widths: the spacing (cloud-in-cell), or 2 d_mean on a finer grid.
  double kernel_x() const { return kx_; }
  double kernel_y() const { return ky_; }
  double level() const { return level_; }
  std::size_t index(std::size_t ix, std::size_t iy) const { return iy * nx_ + ix; }
  double yc(std::size_t iy) const { return (static_cast<double>(iy) + 0.5) * dy_; }

  // The rules at the free surface and the wall (default: CellAverage and Linear, which a grid
  // without a deposit, e.g. a fluid column, needs; the fluid plugins set theirs).
  void set_rules(SurfaceRule surface, WallRule wall);
  SurfaceRule surface_rule() const { return surface_rule_; }
  WallRule wall_rule() const { return wall_; }
  // Whether the wall's grains' velocity enters u_s (default Include: the legacy deposit).
  void set_wall_velocity(WallVelocity m) { wall_velocity_ = m; }
  WallVelocity wall_velocity() const { return wall_velocity_; }

  // Grain fields onto the grid: phi, u_s (x, y) and mean r^2 per cell; grains above the level
  // are ignored. Keeps each grain's weights for apply_forces(). With SurfaceRule::Bed, then
  // locates the bed surface of each column (locate_surface()).
  void deposit(const World& w);
  // The bed surface from the deposited solid volume (SurfaceRule::Bed; a CellAverage grid has
  // every column's top cell at the top row, 1/2 cell below the level). Called by deposit().
  void locate_surface();

  // The pressure problem's view of the bed (both rules):
  //   role(c): Bulk, Top (the column's highest unknown) or Clear (P' = 0, decoupled);
  //   top_row(ix): the row of column ix's top cell; top_distance(ix): from its centre to where
  //   P' = 0 (dy/2 for CellAverage, in [dy/4, 5 dy/4) for Bed);
  //   surface_height(ix): s (the level for CellAverage); bed_porosity(): phi_b (Bed);
  //   model_phi(): the porosity the solver and the forces use: the deposit's in Bulk cells,
  //   phi_b in Top and Clear cells (Bed); the deposit's everywhere (CellAverage).
  CellRole role(std::size_t c) const { return static_cast<CellRole>(role_[c]); }
  std::size_t top_row(std::size_t ix) const { return top_row_[ix]; }
  double top_distance(std::size_t ix) const { return top_dist_[ix]; }
  double surface_height(std::size_t ix) const { return surface_h_[ix]; }
  const std::vector<double>& surface_heights() const { return surface_h_; }
  double bed_porosity() const { return phi_bed_; }
  const std::vector<double>& model_phi() const { return surface_rule_ == SurfaceRule::Bed ? phi_model_ : phi_; }

  const std::vector<double>& phi() const { return phi_; }
  const std::vector<double>& usx() const { return usx_; }
  const std::vector<double>& usy() const { return usy_; }
  const std::vector<double>& r2() const { return r2_; }
  std::vector<double>& phi() { return phi_; }
  std::vector<double>& usx() { return usx_; }
  std::vector<double>& usy() { return usy_; }
  std::vector<double>& r2() { return r2_; }

  // div u_s at cell centres (finite volumes: face velocities are means of the two cells; the
  // bottom face carries the wall's zero vertical velocity, the top face (or the bed surface)
  // the top cell's; a face to clear water the cell's own; clear cells 0).
  void divergence(std::vector<double>& div) const;
  // grad P' at cell centres from cell-centre P': central differences inside; the top cell's to
  // P' = 0 at its true distance; row 0 by the wall rule. Clear cells take their column's top
  // cell's gradient (the grains of the surface's roughness feel the bed's gradient).
  void gradient(const std::vector<double>& p, std::vector<double>& gx, std::vector<double>& gy) const;
  // Forces -grad P' V / (1 - phi) (phi: model_phi()) on the free grains below the level (Bed:
  // whose bottom lies below their column's bed surface), written to fx_ext/fy_ext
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
  // A grain's weights: 4 cells (cloud-in-cell), up to 16 with the widened kernel.
  struct Stencil {
    std::size_t c[16];
    double w[16];
    int n = 4;
  };
  Stencil stencil(double x, double y) const;
  Stencil wide_stencil(double x, double y) const;

  void reset_surface();  // every column's top cell at the top row (CellAverage)

  std::size_t nx_ = 0, ny_ = 0;
  double width_ = 0, level_ = 0, dx_ = 0, dy_ = 0, d_mean_ = 0;
  double kx_ = 0, ky_ = 0;  // the deposit kernel's half-widths (max(spacing, 2 d_mean))
  SurfaceRule surface_rule_ = SurfaceRule::CellAverage;
  WallRule wall_ = WallRule::Linear;
  WallVelocity wall_velocity_ = WallVelocity::Include;
  std::vector<double> phi_, usx_, usy_, r2_, vol_;
  std::vector<double> vol_moving_;  // deposit()'s scratch (Exclude): the free grains' volume per cell
  // the surface (per column) and the cells' roles
  std::vector<double> surface_h_, top_dist_, phi_model_;
  std::vector<std::size_t> top_row_;
  std::vector<std::uint8_t> role_;
  double phi_bed_ = 0;
  std::vector<double> psi_row_;  // locate_surface()'s scratch: each row's solid fraction
  std::vector<Stencil> stencils_;  // per grain, from the last deposit() (not saved: it redoes them)
  std::int64_t stencil_step_ = -1;  // the world's step at that deposit

  // Checkpoints: the geometry and the fields of the last deposit() (diagnostics read them
  // between coupling steps).
  template <class A, class S>
  static void fields(A& a, S& g) {
    a(g.nx_, g.ny_, g.width_, g.level_, g.dx_, g.dy_, g.d_mean_, g.kx_, g.ky_, g.phi_, g.usx_, g.usy_, g.r2_, g.vol_,
      g.surface_rule_, g.wall_, g.wall_velocity_, g.surface_h_, g.top_dist_, g.phi_model_, g.top_row_, g.role_,
      g.phi_bed_);
  }
  friend void state_fields(StateOut& a, const FluidGrid& g) { fields(a, g); }
  friend void state_fields(StateIn& a, FluidGrid& g) { fields(a, g); }
};

}  // namespace liquefy
