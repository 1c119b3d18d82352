#include "liquefy/grid_fluid.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/output.hpp"
#include "liquefy/theory.hpp"

namespace liquefy {

// The most cells a fluid grid may have: a 1000 x 1000 grid (the paper layer has 40 x 16).
constexpr double kMaxGridCells = 1e6;

void GridFluid::declare_common(OptionSet& o) {
  declare_level(o);
  o.real("beta", 4.5e-10, "1/Pa", "Fluid compressibility", Range::positive())
      .real("eta", 1e-3, "Pa s", "Fluid dynamic viscosity", Range::positive())
      .optional_real("spacing", "m", "Grid spacing", "2 mean grain diameters (the paper's)",
                     Range::positive())
      .legacy_zero()
      .boolean("allow_unstable", false,
               "Run past a stability limit that check would refuse (the coupling interval against "
               "the grains' Darcy relaxation time; dpp's explicit step): stability tests, to see "
               "the failure")
      .real("phi_c", 0.429, "1",
            "Porosity after compaction, for the predicted front speed (Eq. 25) in check/summary",
            Range::fraction_open())
      .string("surface", "bed",
              "Free-surface rule. bed: each grid column's bed surface is located from the grains "
              "(its solid volume packed at the porosity of the rows below); P' = 0 there, the "
              "packed part of a partly filled cell at that porosity, clear water above it without "
              "Darcy resistance or storage. cell-average: the legacy rule, P' = 0 on the grid's top "
              "face and a partly filled cell at the average porosity of packing and water "
              "(docs/model.md, section 3)",
              {"bed", "cell-average"})
      .string("wall", "linear",
              "Pressure gradient of the row at the wall (no flow through the wall in both). "
              "linear: one-sided, second order, exact for a linear and for a quadratic P'; mirror: "
              "the legacy mirror ghost, which halves a linear P' in that row",
              {"linear", "mirror"})
      .string("wall_velocity", "include",
              "Whether the glued wall grains' velocity (the drive's) enters the cells' solid "
              "velocity u_s and so div u_s. include: like any grain's (the legacy deposit); "
              "exclude: u_s is the free grains' mean, the wall's rigid translation having no "
              "divergence. Their volume enters phi either way (docs/model.md, section 4)",
              {"include", "exclude"});
}

GridFluid::GridFluid(const Params& p, std::shared_ptr<spdlog::logger> log, std::string name)
    : beta_(p.real("beta")), eta_(p.real("eta")), log_(std::move(log)), params_(p),
      name_(std::move(name)), rho_f_(p.real("rho_f")), level_setting_(p),
      level_(level_setting_.absolute.value_or(0.0)),
      spacing_(p.optional_real("spacing")), phi_c_(p.real("phi_c")),
      surface_rule_(p.string("surface") == "cell-average" ? SurfaceRule::CellAverage : SurfaceRule::Bed),
      wall_rule_(p.string("wall") == "mirror" ? WallRule::Mirror : WallRule::Linear),
      wall_velocity_(p.string("wall_velocity") == "exclude" ? WallVelocity::Exclude : WallVelocity::Include) {
  allow_unstable_ = p.boolean("allow_unstable");
}

GridFluid::~GridFluid() = default;

FluidFields::~FluidFields() = default;

const FluidFields* fields_of(const FluidModel* fluid) {
  return fluid && fluid->has_grid() ? dynamic_cast<const FluidFields*>(fluid) : nullptr;
}

std::string GridFluid::state_error() const {
  for (std::size_t c = 0; c < p_.size(); ++c)
    if (!std::isfinite(p_[c])) {
      std::ostringstream m;
      m.precision(4);
      m << "pore pressure P' = " << p_[c] << " in fluid cell " << c;
      return m.str();
    }
  return {};
}

void GridFluid::setup(World& w, const PermeabilityLaw* permeability) {
  perm_ = permeability;
  if (!perm_) throw Error("[fluid] " + name_ + ": needs a [permeability] section");
  double base = 0, dsum = 0, dmax = 0;  // base: top of the glued wall grains
  std::size_t n = 0;
  for (std::size_t i = 0; i < w.size(); ++i) {
    if (w.kind[i] == GrainKind::Wall) base = std::max(base, w.y[i] + w.r[i]);
    if (w.kind[i] != GrainKind::Free) continue;
    dsum += 2 * w.r[i];
    dmax = std::max(dmax, 2 * w.r[i]);
    ++n;
  }
  // A fluid column without free grains (verification: Terzaghi) needs its level and spacing.
  if (n == 0 && (!level_setting_.absolute || !spacing_))
    params_.fail(!level_setting_.absolute ? "level" : "spacing",
                 "the scene has no free grains: give the fluid level and the grid spacing");
  const double dmean = n ? dsum / static_cast<double>(n) : *spacing_ / 2;
  level_ = level_setting_.resolve(w, *log_);
  if (level_ <= base)
    params_.fail("level", "the fluid level lies below the grains' base (the top of the wall "
                          "grains, " + std::to_string(base) + " m)");
  const double h = spacing_ ? *spacing_ : 2 * dmean;
  if (h < dmax)
    params_.fail("spacing", "grid spacing " + std::to_string(h) + " m is smaller than a grain (" +
                                "largest diameter " + std::to_string(dmax) + " m)");
  // The grid's size, bounded before anything is allocated (a level of 1e6 m is 1e8 rows).
  const double cells = std::max(3.0, std::round(w.width / h)) * std::max(1.0, std::round(level_ / h));
  if (!(cells <= kMaxGridCells)) {
    std::ostringstream m;
    m << "the fluid grid would have " << cells << " cells (" << w.width << " m wide, " << level_
      << " m high, at spacing " << h << " m), more than " << kMaxGridCells
      << ": a fluid level far above the grains or a spacing far below a grain";
    params_.fail(spacing_ && *spacing_ < 0.5 * dmean ? "spacing"
                 : level_setting_.absolute             ? "level"
                                                       : "level_above_top",
                 m.str());
  }
  grid_ = FluidGrid(w.width, level_, h, dmean);
  if (n == 0 && surface_rule_ == SurfaceRule::Bed) {
    // A fluid column without free grains (verification) is a medium up to the level: no bed
    // surface to locate
    surface_rule_ = SurfaceRule::CellAverage;
    log_->info("{}: no free grains: P' = 0 at the fluid level (surface = cell-average)", name_);
  }
  grid_.set_rules(surface_rule_, wall_rule_);
  grid_.set_wall_velocity(wall_velocity_);
  p_.assign(grid_.size(), 0.0);
  kappa_.assign(grid_.size(), 0.0);
  log_->info("{}: grid {} x {} cells of {:.4f} x {:.4f} m; {}", name_, grid_.nx(), grid_.ny(),
             grid_.dx(), grid_.dy(), perm_->describe());
}

// (div_, gx_, gy_ and buoy_ are recomputed by every update before they are read: not saved)
void GridFluid::save_grid_state(StateOut& o) const {
  o(level_, grid_, p_, kappa_, check_td_, check_de_, check_D_);
}

void GridFluid::restore_grid_state(const PermeabilityLaw* permeability, StateIn& in) {
  perm_ = permeability;
  if (!perm_) throw Error("[fluid] " + name_ + ": needs a [permeability] section");
  in(level_, grid_, p_, kappa_, check_td_, check_de_, check_D_);
  if (p_.size() != grid_.size() || kappa_.size() != grid_.size() || grid_.phi().size() != grid_.size())
    throw Error(in.what() + ": the pressure field does not fit the grid");
  // (the rules the run set up with: a fluid column without free grains runs cell-average)
  surface_rule_ = grid_.surface_rule();
  wall_rule_ = grid_.wall_rule();
  wall_velocity_ = grid_.wall_velocity();
}

void GridFluid::update(World& w, double t, double dt) {
  grid_.deposit(w);
  perm_->evaluate(grid_.model_phi().data(), grid_.r2().data(), kappa_.data(), grid_.size());
  grid_.divergence(div_);
  if (dt > 0) solve(t, dt);
  grid_.gradient(p_, gx_, gy_);
  buoy_.resize(w.size());
  const double g = -w.gravity;
  for (std::size_t i = 0; i < w.size(); ++i)
    buoy_[i] = w.kind[i] == GrainKind::Free ? rho_f_ * g * immersed_volume(w.y[i], w.r[i], level_) : 0.0;
  grid_.apply_forces(w, gx_, gy_, &buoy_);
}

GridFluid::CheckState GridFluid::check_state(const FluidCheckInput& in) const {
  CheckState c;
  c.grains = in.r_mean > 0;  // false: a fluid column without free grains (phi = 1)
  c.assumed_phi0 = in.porosity <= 0 && c.grains;
  c.phi0 = in.porosity > 0 ? in.porosity : (c.grains ? 0.434 : 1.0);
  // kappa0 of the theory: the law at the initial porosity and the mean radius squared (the
  // law's own reference point, e.g. Kozeny-Carman's phi0 option, may differ from the packing).
  c.kappa0 = in.permeability ? (in.porosity > 0 && in.r_mean > 0
                                    ? in.permeability->at(in.porosity, in.r_mean * in.r_mean)
                                    : in.permeability->kappa0())
                             : 0.0;
  c.D = c.kappa0 / (beta_ * eta_ * c.phi0);
  c.dx = spacing_ ? *spacing_ : 4 * in.r_mean;
  c.dtc = in.dt * static_cast<double>(in.every);
  return c;
}

namespace {
// The drained model against dpp, measured (docs/speed-accuracy.md, section 4).
constexpr double kDrainedMaxDe = 0.0105;
constexpr const char* kDrainedEvidence =
    "measured at the chaotic noise of dpp up to De = 0.0105, 29-78 % off from De = 0.052";
constexpr const char* kDrainedCost = "0.75-0.9x";
}  // namespace

std::string GridFluid::check_report(const FluidCheckInput& in) const {
  std::ostringstream o;
  o.precision(4);
  const CheckState cs = check_state(in);
  const bool grains = cs.grains;
  const double phi0 = cs.phi0, k0 = cs.kappa0;
  if (k0 <= 0) return "fluid           (no permeability law)\n";
  const double D = cs.D;
  if (!(std::isfinite(D) && D > 0 && std::isfinite(k0))) {
    std::ostringstream m;
    m << "the pore-pressure diffusivity D = kappa0 / (beta eta phi0) = " << D << " m^2/s (kappa0 = " << k0
      << " m^2, beta = " << beta_ << " 1/Pa, eta = " << eta_ << " Pa s, phi0 = " << phi0
      << ") is not a finite positive number: [fluid] beta and eta, or the [permeability] law's values";
    if (!std::isfinite(k0)) throw Error("[permeability] " + m.str());
    // (the key farther below its default is the one that made D overflow)
    params_.fail(beta_ / 4.5e-10 < eta_ / 1e-3 ? "beta" : "eta", m.str());
  }
  const double h = in.height;
  const double dx = cs.dx;
  const double dtc = cs.dtc;
  const double grad_sigma0 = theory::grad_sigma0(phi0, in.rho_s, rho_f_, in.gravity);
  const double usy = theory::settling_speed(k0, eta_, grad_sigma0);
  const double ufront = theory::front_speed(usy, phi0, phi_c_);
  const double tau = in.rho_s * (1 - phi0) * k0 / eta_;  // grain relaxation under Darcy drag
  o << "fluid           " << name_ << ", " << in.permeability->describe() << "\n";
  o << "  kappa0        " << k0 << " m^2 (the law at the layer's phi0)\n";
  o << "  D             " << D << " m^2/s (kappa0 / (beta eta phi0), phi0 = " << phi0
    << (cs.assumed_phi0 ? " assumed" : "") << ")\n";
  if (h > 0) {
    const double td = h * h / D;
    check_td_ = td;
    check_D_ = D;
    o << "  t_d           " << td << " s (h = " << h << " m)\n";
    if (in.period > 0) {
      const double De = td / in.period;
      check_de_ = De;
      o << "  De            " << De << " (t_d / T)\n";
      // Which model the scene needs, from the measured charts (docs/speed-accuracy.md,
      // section 4: drained against dpp on the narrow paper layer over De).
      if (drained() && De > kDrainedMaxDe)
        o << "  WARNING       De = " << De << " is past the drained model's measured validity (De <= "
          << kDrainedMaxDe << ": " << kDrainedEvidence << "): it drops the storage term that "
          << "matters here; use dpp\n";
      else if (!drained() && De <= kDrainedMaxDe)
        o << "  advice        drained would serve at this De (" << kDrainedEvidence << ", for "
          << kDrainedCost << " of dpp's wall time on the paper layer; docs/speed-accuracy.md, section 4)\n";
      else if (!drained())
        o << "  advice        dpp is needed at this De (drained is measured valid up to De = "
          << kDrainedMaxDe << ")\n";
    }
    // Measured (docs/speed-accuracy.md, section 3): coupling intervals up to 0.49 t_d (the
    // `faster` preset; every 100 steps is 0.12 t_d) kept the paper case's observables in the noise.
    if (dtc > 0.5 * td)
      o << "  WARNING       coupling interval " << dtc << " s exceeds half the diffusion "
        << "time " << td << " s (measured harmless up to 0.5 t_d): the pressure lags the grains; "
        << "lower [fluid] " << (params_.has("coupling_interval") ? "coupling_interval" : "every") << "\n";
  }
  o << "  stability     D dt_c / dx^2 = " << D * dtc / (dx * dx) << " (explicit diffusion "
    << "would need <= 0.25; CVODE's BDF is implicit)\n";
  o << "  coupling      every " << in.every << " steps = " << dtc << " s; Darcy relaxation "
    << "time of a grain " << tau << " s\n";
  // Measured (issue 28, docs/model.md section 3): on the paper layer the bed rule compacts at
  // kappa(phi0) = 7.1e-11 m^2 and dilates or erupts at 3.6e-11 m^2 and below, at the paper's
  // settings and the fast preset alike, while cell-average does not.
  constexpr double kBedMeasuredUnstable = 3.6e-11, kBedMeasuredStable = 7.1e-11;
  if (grains && surface_rule_ == SurfaceRule::Bed && k0 < 0.5 * (kBedMeasuredUnstable + kBedMeasuredStable))
    o << "  WARNING       surface = bed at kappa(phi0) = " << k0 << " m^2: measured unstable on the paper "
      << "layer at " << kBedMeasuredUnstable << " m^2 and below (the surface dilates or erupts; valid at "
      << kBedMeasuredStable << "); docs/model.md, section 3. surface = cell-average runs stably here\n";
  if (grains && dtc > tau && allow_unstable_) {
    o << "  WARNING       coupling interval " << dtc << " s exceeds the grains' Darcy relaxation time "
      << tau << " s: unstable, run anyway (allow_unstable = true)\n";
  } else if (grains && dtc > tau) {
    // The drag relaxes a grain's velocity on tau; an explicit (lagged) coupling over a longer
    // interval overshoots and grows (forward Euler on the relaxation is unstable above 2 tau).
    std::ostringstream m;
    m << "coupling interval every x dt = " << dtc << " s exceeds the grains' Darcy relaxation "
      << "time rho_s (1 - phi0) kappa0 / eta = " << tau << " s: the explicit coupling would be "
      << "unstable; ";
    const bool seconds = params_.has("coupling_interval");
    if (tau >= in.dt && seconds)
      m << "lower [fluid] coupling_interval to at most " << tau << " s";
    else if (tau >= in.dt)
      m << "lower [fluid] every to at most " << static_cast<long long>(tau / in.dt);
    else
      m << "even one solid step is longer (lower [run] dt, or raise the permeability)";
    params_.fail(seconds ? "coupling_interval" : "every", m.str());
  }
  o << "  u_sy          " << usy << " m/s downward (Eq. 22, grad sigma0 = " << grad_sigma0
    << " Pa/m)\n";
  o << "  d<phi>/dt     " << theory::compaction_rate(usy, phi0, h > 0 ? h : 1.0)
    << " 1/s (Eq. 21 at the layer's phi0 and kappa(phi0); of a slab [0, H] below the surface: "
       "this x h / H)\n";
  if (in.permeability && grains) {
    // the paper's nominal figures: the law's own kappa0 and phi0 = 0.434
    const double k_nom = in.permeability->kappa0();
    const double u_nom = theory::settling_speed(k_nom, eta_, theory::grad_sigma0(0.434, in.rho_s, rho_f_, in.gravity));
    o << "  nominal       u_sy " << u_nom << " m/s, d<phi>/dt " << theory::compaction_rate(u_nom, 0.434, h > 0 ? h : 1.0)
      << " 1/s, u_front " << theory::front_speed(u_nom, 0.434, 0.429)
      << " m/s (kappa0 = " << k_nom << " m^2, phi0 = 0.434, phi_c = 0.429; Eq. 25 +-19 % for phi_c +- 9.5e-4)\n";
  }
  o << "  u_front       " << ufront << " m/s upward (Eq. 25, phi0 = " << phi0 << ", phi_c = "
    << phi_c_ << "; the paper's 0.434 / 0.429 give " << theory::front_speed(usy, 0.434, 0.429)
    << ")\n";
  if (h > 0) o << "  front crosses " << h / std::abs(ufront) << " s after compaction starts\n";
  return o.str();
}

void GridFluid::summarize(Summary& s) const {
  s.set("fluid.model", name_);
  s.set("fluid.level_m", level_);
  s.set("fluid.grid_nx", static_cast<long long>(grid_.nx()));
  s.set("fluid.grid_ny", static_cast<long long>(grid_.ny()));
  s.set("fluid.dx_m", grid_.dx());
  s.set("fluid.dy_m", grid_.dy());
  s.set("fluid.surface", std::string(surface_rule_ == SurfaceRule::Bed ? "bed" : "cell-average"));
  s.set("fluid.wall", std::string(wall_rule_ == WallRule::Linear ? "linear" : "mirror"));
  s.set("fluid.wall_velocity", std::string(wall_velocity_ == WallVelocity::Exclude ? "exclude" : "include"));
  if (surface_rule_ == SurfaceRule::Bed) {
    // the last coupling step's bed: its porosity below the surface and the mean surface height
    double sh = 0;
    for (double v : grid_.surface_heights()) sh += v;
    s.set("fluid.bed_porosity", grid_.bed_porosity());
    s.set("fluid.bed_surface_m", sh / static_cast<double>(grid_.nx()));
  }
  if (perm_) s.set("fluid.permeability", perm_->describe());
  if (check_td_ > 0) {
    s.set("fluid.D_m2_per_s", check_D_);
    s.set("fluid.t_d_s", check_td_);
    if (check_de_ > 0) s.set("fluid.De", check_de_);
  }
}

}  // namespace liquefy
