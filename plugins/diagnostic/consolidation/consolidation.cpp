// consolidation — Terzaghi's one-dimensional consolidation against the fluid model's pressure
// field (docs/model.md section 2): a column of height H (the wall's top to the fluid level) starts at a
// uniform P0 ([fluid] initial_pressure), drains at the top (P' = 0) and not at the base; with
// c = kappa / (eta phi beta),
//   P'(z, t) = sum_m 2 P0 / M sin(M z / H) exp(-M^2 c t / H^2),  M = pi (2m + 1) / 2,
// z the depth below the level. Every execution compares every cell centre with the series;
// summary.json: NAME.max_error_rel (largest |P' - series| / P0 over samples at t >= from H^2/c),
// NAME.end_error_rel (at the last sample), NAME.diffusivity_m2_per_s, NAME.t_d_s (H^2 / c),
// NAME.height_m, NAME.p0_pa, NAME.end_time_over_td. Needs a grid fluid model with a uniform phi
// and kappa (a column without free grains: scenarios/verification/terzaghi.ini).
// Parameters: from [1] (start of the compared window, in H^2 / c).
#include <cmath>

#include "liquefy/fluid_fields.hpp"
#include "liquefy/error.hpp"
#include "liquefy/fluid_grid.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class Consolidation final : public Diagnostic {
 public:
  explicit Consolidation(const Params& p) : from_(p.real("from")) {}

  void check(const DiagnosticCheck& c) const override {
    if (!c.fluid_grid)
      throw Unavailable("[diagnostic] consolidation needs a fluid model with a pressure grid ([fluid] plugin = dpp)");
  }

  void start(const DiagnosticContext& c, TimeSeries& out) override {
    const FluidFields* f = fields_of(c.fluid);
    const FluidGrid* g = f ? f->grid() : nullptr;
    if (!g) throw Error("[diagnostic." + c.name + "] consolidation needs a fluid model with a pressure grid");
    const auto& p = f->pressure();
    const auto& kappa = f->permeability_field();
    double psum = 0, ksum = 0, phisum = 0;
    for (std::size_t i = 0; i < g->size(); ++i) {
      psum += p[i];
      ksum += kappa[i];
      phisum += g->phi()[i];
    }
    const double n = static_cast<double>(g->size());
    p0_ = psum / n;
    if (!(p0_ > 0))
      throw Error("[diagnostic." + c.name + "] consolidation needs a uniform P0 > 0 at t = 0 ([fluid] initial_pressure)");
    height_ = static_cast<double>(g->ny()) * g->dy();
    c_ = (ksum / n) / (f->viscosity() * (phisum / n) * f->compressibility());
    td_ = height_ * height_ / c_;
    out.columns({"max_error_rel"});
  }

  void execute(const DiagnosticContext& c, TimeSeries& out) override {
    const FluidGrid& g = *fields_of(c.fluid)->grid();
    const auto& p = fields_of(c.fluid)->pressure();
    const double t = c.world.time;
    double worst = 0;
    for (std::size_t iy = 0; iy < g.ny(); ++iy) {
      const double z = height_ - g.yc(iy);  // depth below the level (the grid starts at y = 0)
      const double want = series(z, t);
      for (std::size_t ix = 0; ix < g.nx(); ++ix)
        worst = std::max(worst, std::abs(p[g.index(ix, iy)] - want) / p0_);
    }
    if (t >= from_ * td_) max_ = std::max(max_, worst);
    last_ = worst;
    t_last_ = t;
    out.row(t, {worst});
  }

  void end(const DiagnosticContext& c, Summary& s) override {
    s.set(c.name + ".max_error_rel", max_);
    s.set(c.name + ".end_error_rel", last_);
    s.set(c.name + ".diffusivity_m2_per_s", c_);
    s.set(c.name + ".t_d_s", td_);
    s.set(c.name + ".height_m", height_);
    s.set(c.name + ".p0_pa", p0_);
    s.set(c.name + ".end_time_over_td", t_last_ / td_);
  }

  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override { fields(o, *this); }
  void resume(const DiagnosticContext&, TimeSeries&, StateIn& in) override { fields(in, *this); }

 private:
  template <class A, class S>
  static void fields(A& a, S& s) {
    a(s.p0_, s.height_, s.c_, s.td_, s.max_, s.last_, s.t_last_);
  }

  double series(double z, double t) const {
    double sum = 0;
    for (int m = 0; m < 400; ++m) {
      const double M = M_PI * (2 * m + 1) / 2;
      const double e = std::exp(-M * M * c_ * t / (height_ * height_));
      if (e < 1e-300 && m > 0) break;
      sum += 2 * p0_ / M * std::sin(M * z / height_) * e;
    }
    return sum;
  }
  double from_, p0_ = 0, height_ = 0, c_ = 0, td_ = 0, max_ = 0, last_ = 0, t_last_ = 0;
};

void declare(OptionSet& o) {
  o.real("from", 0.02, "1", "Compare from t = from H^2 / c on (the initial jump at the top is "
                            "not resolved by any grid)", Range::non_negative());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Consolidation>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("consolidation", ::liquefy::Role::Diagnostic,
               "Terzaghi consolidation of a fluid column against the series solution",
               ::liquefy::declare, ::liquefy::create)
