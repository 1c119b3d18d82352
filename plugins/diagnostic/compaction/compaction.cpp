// compaction — mean 3D monolayer porosity of the layer and its change (paper Fig. 3):
// phi(t), d phi / phi0 = (phi(t) - phi0) / phi0 with phi0 the value at t = 0, layer height,
// kinetic energy (translation, rotation) and the mean coordination number of the free grains.
// The porosity definition is liquefy::measure_layer (measure.hpp; docs/user-guide.md).
//
// The measures Eq. 21 speaks of (docs/model.md, section 5): besides the layer (the slab to the
// mean column-maximum grain top, which its rough surface dominates), the porosity of fixed
// sublayers [0, H] from the wall (Appendix B's general form, any 0 < H <= h): `phi_sub` with H
// = the initial height less `sublayer_depth` (below the surface rows) and `phi_half` with H =
// half the initial height; the bulk window (measure.hpp: [d, height - 2 d], its top following
// the surface); and the surface height. summary.json: each one's rate fitted over `rate_window`
// beside Eq. 21 at its own height, -u_sy (1 - phi0) / H, both nominal (the permeability law's
// kappa0, phi0 = 0.434) and self-consistent (the run's phi0, kappa(phi0, <r^2>) with <r^2> the
// number-weighted mean of the free grains' squared radii); the surface height's rate beside
// -u_sy.
// Parameters: column_width [m] (surface detection), average_window [s] (end-of-run mean),
// sublayer_depth [m], rate_window [s].
#include <algorithm>
#include <cmath>
#include <deque>
#include <optional>

#include "liquefy/fluid_fields.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class Compaction final : public Diagnostic {
 public:
  explicit Compaction(const Params& p)
      : column_(p.real("column_width")), window_(p.real("average_window")),
        sub_depth_(p.optional_real("sublayer_depth")), rate_window_(p.real_list("rate_window")) {
    if (rate_window_.size() != 2 || !(rate_window_[1] > rate_window_[0]) || rate_window_[0] < 0)
      p.fail("rate_window", "expected two times T0, T1 with 0 <= T0 < T1 (the fit's window) [s]");
  }

  void start(const DiagnosticContext&, TimeSeries& out) override {
    out.columns({"phi", "dphi_rel", "phi_bulk", "dphi_bulk_rel", "height", "ke_translation", "ke_rotation",
                 "coordination", "phi_sub", "phi_half"});
  }

  // Porosity of the slab [0, H] (every grain's volume inside it, the wall grains' upper halves).
  static double slab_porosity(const World& w, double H, double d) {
    double v = 0;
    for (std::size_t i = 0; i < w.size(); ++i) v += sphere_slab_volume(w.y[i], w.r[i], 0.0, H);
    return 1.0 - v / (w.width * H * d);
  }

  void execute(const DiagnosticContext& ctx, TimeSeries& out) override {
    const World& w = ctx.world;
    const SolidModel& solid = ctx.solid;
    const LayerMeasure m = measure_layer(w, column_);
    if (!have0_) {
      phi0_ = m.porosity;
      bulk0_ = m.bulk_porosity;
      h0_ = m.height;
      d_ = m.mean_diameter;
      h_sub_ = m.height - sub_depth_.value_or(4 * m.mean_diameter);
      h_half_ = 0.5 * m.height;
      bulk_h0_ = m.height - 3 * m.mean_diameter;
      have0_ = true;
    }
    const double sub = h_sub_ > 0 ? slab_porosity(w, h_sub_, d_) : m.porosity;
    const double half = slab_porosity(w, h_half_, d_);
    if (samples_.empty()) {
      sub0_ = sub;
      half0_ = half;
    }
    double ket = 0, ker = 0;
    std::size_t nfree = 0;
    for (std::size_t i = 0; i < w.size(); ++i) {
      if (w.kind[i] != GrainKind::Free) continue;
      ++nfree;
      ket += 0.5 * w.m[i] * (w.vx[i] * w.vx[i] + w.vy[i] * w.vy[i]);
      ker += 0.5 * w.omega[i] * w.omega[i] / w.inv_I[i];
    }
    // each contact counts for both partners that are free grains
    double ends = 0;
    for (const auto& b : solid.contacts())
      for (std::size_t c = 0; c < b.n; ++c)
        ends += (w.kind[b.i[c]] == GrainKind::Free) + (w.kind[b.j[c]] == GrainKind::Free);
    const double z = ends / static_cast<double>(nfree);
    const double rel = (m.porosity - phi0_) / phi0_;
    const double brel = (m.bulk_porosity - bulk0_) / bulk0_;
    out.row(w.time, {m.porosity, rel, m.bulk_porosity, brel, m.height, ket, ker, z, sub, half});
    samples_.push_back({w.time, m.porosity, rel, brel, z, m.bulk_porosity, sub, half, m.height});
    ke_max_ = std::max(ke_max_, ket + ker);
    last_ = m;
  }

  void end(const DiagnosticContext& ctx, Summary& s) override {
    const World& w = ctx.world;
    s.set(ctx.name + ".phi0", phi0_);
    s.set(ctx.name + ".phi0_bulk", bulk0_);
    s.set(ctx.name + ".height0_m", h0_);
    s.set(ctx.name + ".phi_final", last_.porosity);
    s.set(ctx.name + ".phi_bulk_final", last_.bulk_porosity);
    s.set(ctx.name + ".height_final_m", last_.height);
    // Means over the last `average_window` seconds: one sample is noisy (surface roughness).
    double sp = 0, sr = 0, sb = 0, sz = 0, minrel = 0;
    std::size_t n = 0;
    for (const auto& q : samples_) {
      minrel = std::min(minrel, q.rel);
      if (q.t >= w.time - window_) {
        sp += q.phi; sr += q.rel; sb += q.brel; sz += q.z; ++n;
      }
    }
    if (n > 0) {
      s.set(ctx.name + ".phi_end_mean", sp / static_cast<double>(n));
      s.set(ctx.name + ".dphi_rel_end_mean", sr / static_cast<double>(n));
      s.set(ctx.name + ".dphi_bulk_rel_end_mean", sb / static_cast<double>(n));
      s.set(ctx.name + ".coordination_end_mean", sz / static_cast<double>(n));
    }
    s.set(ctx.name + ".dphi_rel_min", minrel);
    s.set(ctx.name + ".samples", static_cast<long long>(samples_.size()));
    s.set(ctx.name + ".ke_max_j", ke_max_);  // free grains, translation + rotation, over the samples
    rates(ctx, s);
  }

  // Least-squares slope of a sample field over the rate window (NaN: fewer than 3 samples).
  template <class F>
  double slope(F f) const {
    double n = 0, st = 0, sv = 0, stt = 0, stv = 0;
    for (const auto& q : samples_)
      if (q.t >= rate_window_[0] && q.t <= rate_window_[1]) {
        const double v = f(q);
        n += 1;
        st += q.t;
        sv += v;
        stt += q.t * q.t;
        stv += q.t * v;
      }
    const double den = n * stt - st * st;
    return n >= 3 && den > 0 ? (n * stv - st * sv) / den : std::nan("");
  }

  void rates(const DiagnosticContext& ctx, Summary& s) const {
    const std::string k = ctx.name + ".rates.";
    s.set(k + "window_s", std::vector<double>{rate_window_[0], rate_window_[1]});
    // u_sy (Eq. 22) two ways, when the fluid has Darcy flow
    const FluidFields* ff = fields_of(ctx.fluid);
    const World& w = ctx.world;
    double rho_s = 0, r2 = 0;
    std::size_t nf = 0;
    for (std::size_t i = 0; i < w.size(); ++i)
      if (w.kind[i] == GrainKind::Free) {
        if (nf == 0) rho_s = w.m[i] / sphere_volume(w.r[i]);
        r2 += w.r[i] * w.r[i];
        ++nf;
      }
    if (nf) r2 /= static_cast<double>(nf);
    double u_nom = 0, u_self = 0, k_self = 0;
    if (ff && ctx.fluid && ff->viscosity() > 0) {
      const double g = std::abs(w.gravity), rho_f = ctx.fluid->fluid_density(), eta = ff->viscosity();
      k_self = ff->permeability_at(phi0_, r2);
      u_nom = ff->kappa0() / eta * (1 - 0.434) * (rho_s - rho_f) * g;
      u_self = k_self / eta * (1 - phi0_) * (rho_s - rho_f) * g;
      s.set(k + "u_sy_nominal_m_per_s", u_nom);
      s.set(k + "u_sy_self_m_per_s", u_self);
      s.set(k + "kappa_self_m2", k_self);
      s.set(k + "kappa_nominal_m2", ff->kappa0());
    }
    // each measure: its height, initial porosity, fitted rate, Eq. 21 at its height
    auto measure = [&](const std::string& name, double H, double p0, double rate) {
      s.set(k + name + ".height_m", H);
      s.set(k + name + ".phi0", p0);
      s.set(k + name + ".rate_per_s", rate);
      if (u_self > 0 && H > 0) {
        const double nom = -u_nom * (1 - 0.434) / H, self = -u_self * (1 - p0) / H;
        s.set(k + name + ".eq21_nominal_per_s", nom);
        s.set(k + name + ".eq21_self_per_s", self);
        s.set(k + name + ".ratio_nominal", rate / nom);
        s.set(k + name + ".ratio_self", rate / self);
      }
    };
    measure("layer", h0_, phi0_, slope([](const Sample& q) { return q.phi; }));
    measure("sublayer", h_sub_, sub0_, slope([](const Sample& q) { return q.sub; }));
    measure("half", h_half_, half0_, slope([](const Sample& q) { return q.half; }));
    measure("bulk", bulk_h0_, bulk0_, slope([](const Sample& q) { return q.bulk; }));
    const double sh = slope([](const Sample& q) { return q.height; });
    s.set(k + "surface.rate_m_per_s", sh);
    if (u_self > 0) {
      s.set(k + "surface.ratio_nominal", -sh / u_nom);
      s.set(k + "surface.ratio_self", -sh / u_self);
    }
  }

  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override { fields(o, *this); }
  void resume(const DiagnosticContext&, TimeSeries&, StateIn& in) override { fields(in, *this); }

 private:
  struct Sample {
    double t, phi, rel, brel, z, bulk, sub, half, height;
  };
  double column_, window_;
  std::optional<double> sub_depth_;
  std::vector<double> rate_window_;
  bool have0_ = false;
  double phi0_ = 0, bulk0_ = 0, h0_ = 0, ke_max_ = 0;
  double d_ = 0, h_sub_ = 0, h_half_ = 0, bulk_h0_ = 0, sub0_ = 0, half0_ = 0;
  LayerMeasure last_;
  std::vector<Sample> samples_;
  template <class A, class S>
  static void fields(A& a, S& s) {
    a(s.have0_, s.phi0_, s.bulk0_, s.h0_, s.ke_max_, s.last_, s.samples_, s.d_, s.h_sub_, s.h_half_,
      s.bulk_h0_, s.sub0_, s.half0_);
  }
};

void declare(OptionSet& o) {
  o.real("column_width", 0.02, "m", "Column width for the surface height (2 mean diameters)",
         Range::at_least(1e-5))
      .real("average_window", 0.2, "s", "Window for the end-of-run means in summary.json",
            Range::positive())
      .optional_real("sublayer_depth", "m",
                     "Depth below the initial surface of the sublayer [0, H] whose porosity phi_sub "
                     "is measured (Eq. 21 at its own height)",
                     "4 mean diameters (the two surface rows of the default fluid grid)",
                     Range::positive())
      .string("rate_window", "0.3, 1.0",
              "Times T0, T1 [s] over which summary.json's rates (NAME.rates.*) are fitted");
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Compaction>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("compaction", ::liquefy::Role::Diagnostic,
               "Layer porosity, relative compaction, kinetic energy, coordination number",
               ::liquefy::declare, ::liquefy::create)
