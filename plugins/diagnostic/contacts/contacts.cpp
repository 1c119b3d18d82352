// contacts — the liquefaction indicator (paper Sec. IV, Fig. 7): coordination number and the
// fraction of grains without a load-bearing contact, against height and time.
//
// Free grains are binned by centre height into rows `spacing` apart from the wall's centre line
// (the top row takes everything above). Per row and output time, rows of contacts.csv:
//   t, y, grains, coordination, coordination_loaded, floating_fraction
// coordination: touching contacts per grain (a contact with the wall counts for the free grain);
// coordination_loaded: contacts whose normal force exceeds force_threshold times the mean free
// grain's buoyant weight m g (1 - rho_f / rho_s); floating_fraction: grains with no such
// contact — they are carried by the fluid (or in flight), not by the skeleton.
// summary.json: the layer's values at the start, at the end and the peak floating fraction.
// Parameters: spacing [m], force_threshold [1].
#include <cmath>
#include <sstream>

#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"
#include "liquefy/profiles.hpp"

namespace liquefy {
namespace {

class Contacts final : public Diagnostic {
 public:
  explicit Contacts(const Params& p)
      : params_(p), spacing_(p.optional_real("spacing")), threshold_(p.real("force_threshold")) {}

  void start(const DiagnosticContext& c, TimeSeries& out) override {
    const World& w = c.world;
    const LayerMeasure m = measure_layer(w, 0.02);
    const double d = m.mean_diameter;
    dy_ = spacing_ ? *spacing_ : 2 * d;
    if (dy_ < 0.5 * d) {
      std::ostringstream msg;
      msg << "spacing " << dy_ << " m is below half a mean grain diameter (" << d << " m)";
      params_.fail("spacing", msg.str());
    }
    rows_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil((m.height + d) / dy_)));
    double mass = 0;
    std::size_t nf = 0;
    for (std::size_t i = 0; i < w.size(); ++i)
      if (w.kind[i] == GrainKind::Free) {
        mass += w.m[i];
        ++nf;
      }
    const LayerReference ref = layer_reference(w, c.fluid, 0.02);
    f_min_ = threshold_ * (nf ? mass / static_cast<double>(nf) : 0.0) * std::abs(w.gravity) *
             (ref.rho_s > 0 ? 1 - ref.rho_f / ref.rho_s : 1.0);
    out.columns({"y", "grains", "coordination", "coordination_loaded", "floating_fraction"});
  }

  void execute(const DiagnosticContext& c, TimeSeries& out) override {
    const World& w = c.world;
    const std::size_t n = w.size();
    ends_.assign(n, 0);
    loaded_.assign(n, 0);
    for (const auto& b : c.solid.contacts())
      for (std::size_t k = 0; k < b.n; ++k) {
        ++ends_[b.i[k]];
        ++ends_[b.j[k]];
        if (b.fn[k] > f_min_) {
          ++loaded_[b.i[k]];
          ++loaded_[b.j[k]];
        }
      }
    std::vector<double> grains(rows_, 0), z(rows_, 0), zl(rows_, 0), fl(rows_, 0);
    double tg = 0, tz = 0, tzl = 0, tfl = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (w.kind[i] != GrainKind::Free) continue;
      const double yy = std::max(0.0, w.y[i]);
      const std::size_t r = std::min(rows_ - 1, static_cast<std::size_t>(yy / dy_));
      grains[r] += 1;
      z[r] += ends_[i];
      zl[r] += loaded_[i];
      fl[r] += loaded_[i] == 0;
    }
    for (std::size_t r = 0; r < rows_; ++r) {
      const double g = grains[r];
      out.row(w.time, {(static_cast<double>(r) + 0.5) * dy_, g, g > 0 ? z[r] / g : 0.0,
                       g > 0 ? zl[r] / g : 0.0, g > 0 ? fl[r] / g : 0.0});
      tg += g;
      tz += z[r];
      tzl += zl[r];
      tfl += fl[r];
    }
    Layer l{w.time, tg > 0 ? tz / tg : 0.0, tg > 0 ? tzl / tg : 0.0, tg > 0 ? tfl / tg : 0.0};
    if (!have_first_) {
      first_ = l;
      have_first_ = true;
    }
    if (l.floating > peak_.floating || peak_.t < 0) peak_ = l;
    last_ = l;
  }

  void end(const DiagnosticContext& c, Summary& s) override {
    s.set(c.name + ".load_threshold_n", f_min_);
    s.set(c.name + ".start.coordination", first_.z);
    s.set(c.name + ".start.coordination_loaded", first_.zl);
    s.set(c.name + ".start.floating_fraction", first_.floating);
    s.set(c.name + ".end.coordination", last_.z);
    s.set(c.name + ".end.coordination_loaded", last_.zl);
    s.set(c.name + ".end.floating_fraction", last_.floating);
    s.set(c.name + ".peak.floating_fraction", peak_.floating);
    s.set(c.name + ".peak.time_s", peak_.t);
  }

  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override { fields(o, *this); }
  void resume(const DiagnosticContext&, TimeSeries&, StateIn& in) override { fields(in, *this); }

 private:
  template <class A, class S>
  static void fields(A& a, S& s) {
    a(s.dy_, s.f_min_, s.rows_, s.have_first_, s.first_, s.last_, s.peak_);
  }

  struct Layer {
    double t = -1, z = 0, zl = 0, floating = 0;
  };
  Params params_;
  std::optional<double> spacing_;
  double threshold_, dy_ = 0, f_min_ = 0;
  std::size_t rows_ = 1;
  std::vector<int> ends_, loaded_;
  bool have_first_ = false;
  Layer first_, last_, peak_;
};

void declare(OptionSet& o) {
  o.optional_real("spacing", "m", "Row spacing", "2 mean grain diameters", Range::positive())
      .legacy_zero()
      .real("force_threshold", 0.1, "1",
            "A contact bears load when its normal force exceeds this fraction of the mean "
            "grain's buoyant weight",
            Range::positive());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Contacts>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("contacts", ::liquefy::Role::Diagnostic,
               "Coordination number and fraction of grains without a load-bearing contact "
               "against height and time (liquefaction indicator)",
               ::liquefy::declare, ::liquefy::create)
