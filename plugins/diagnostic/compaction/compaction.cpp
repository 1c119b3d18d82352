// compaction — mean 3D monolayer porosity of the layer and its change (paper Fig. 3):
// phi(t), d phi / phi0 = (phi(t) - phi0) / phi0 with phi0 the value at t = 0, layer height,
// kinetic energy (translation, rotation) and the mean coordination number of the free grains.
// The porosity definition is liquefy::measure_layer (measure.hpp; docs/user-guide.md).
// Parameters: column_width [m] (surface detection), average_window [s] (end-of-run mean).
#include <algorithm>
#include <cmath>
#include <deque>

#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class Compaction final : public Diagnostic {
 public:
  explicit Compaction(const Params& p)
      : column_(p.real("column_width")), window_(p.real("average_window")) {}

  void start(const DiagnosticContext&, TimeSeries& out) override {
    out.columns({"phi", "dphi_rel", "phi_bulk", "dphi_bulk_rel", "height", "ke_translation", "ke_rotation", "coordination"});
  }

  void execute(const DiagnosticContext& ctx, TimeSeries& out) override {
    const World& w = ctx.world;
    const SolidModel& solid = ctx.solid;
    const LayerMeasure m = measure_layer(w, column_);
    if (!have0_) {
      phi0_ = m.porosity;
      bulk0_ = m.bulk_porosity;
      h0_ = m.height;
      have0_ = true;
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
    out.row(w.time, {m.porosity, rel, m.bulk_porosity, brel, m.height, ket, ker, z});
    samples_.push_back({w.time, m.porosity, rel, brel, z});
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
  }

  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override { fields(o, *this); }
  void resume(const DiagnosticContext&, TimeSeries&, StateIn& in) override { fields(in, *this); }

 private:
  struct Sample {
    double t, phi, rel, brel, z;
  };
  double column_, window_;
  bool have0_ = false;
  double phi0_ = 0, bulk0_ = 0, h0_ = 0, ke_max_ = 0;
  LayerMeasure last_;
  std::vector<Sample> samples_;
  template <class A, class S>
  static void fields(A& a, S& s) {
    a(s.have0_, s.phi0_, s.bulk0_, s.h0_, s.ke_max_, s.last_, s.samples_);
  }
};

void declare(OptionSet& o) {
  o.real("column_width", 0.02, "m", "Column width for the surface height (2 mean diameters)",
         Range::at_least(1e-5))
      .real("average_window", 0.2, "s", "Window for the end-of-run means in summary.json",
            Range::positive());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Compaction>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("compaction", ::liquefy::Role::Diagnostic,
               "Layer porosity, relative compaction, kinetic energy, coordination number",
               ::liquefy::declare, ::liquefy::create)
