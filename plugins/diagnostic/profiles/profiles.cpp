// profiles — horizontally averaged u_sx, u_sy, phi, P' and grad P'_y / grad sigma0 on a (y, t)
// grid: the space-time maps of the paper's Figs. 5, 6 and 8 (liquefy/profiles.hpp defines each
// field). With a grid fluid (dpp, drained) the rows are the fluid grid's; otherwise (hpp, no
// fluid) the diagnostic deposits the grains on a grid of its own, `spacing` apart, up to the
// fluid level (or the layer's top plus two diameters).
// Rows of profiles.csv: t, y, usx, usy, phi, P, grad_ratio, usx_rms, P_sd, div_rms: one per
// grid row and output time; with cycles = k (or window > 0) each output is the mean over k
// shaking periods and t is the window's centre (usx_rms: root mean square of usx over the
// window; P_sd: the standard deviation of P' across the row's bed cells, the window's mean;
// div_rms: the rms of div u_s over the row's bed cells and the window).
// Parameters: cycles, window [s], spacing [m], column_width [m].
#include <cmath>
#include <optional>
#include <sstream>

#include "liquefy/fluid_fields.hpp"
#include "liquefy/error.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"
#include "liquefy/profiles.hpp"

namespace liquefy {
namespace {

class Profiles final : public Diagnostic {
 public:
  explicit Profiles(const Params& p)
      : params_(p), cycles_(p.integer("cycles")), window_(p.real("window")),
        spacing_(p.optional_real("spacing")), column_(p.real("column_width")) {}

  void check(const DiagnosticCheck& c) const override {
    if (window_ == 0 && cycles_ > 0 && c.period <= 0)
      params_.fail("cycles", "averaging over shaking cycles needs a [driver] (or give window in seconds)");
    if (window_ > 0 && window_ < c.interval) {
      std::ostringstream m;
      m << "the averaging window is shorter than the sampling interval " << c.interval
        << " s: each window would hold one sample (set window = 0 for instantaneous profiles)";
      params_.fail("window", m.str());
    }
    if (c.fluid_grid && spacing_)
      params_.fail("spacing", "the fluid model has a grid and the profiles use its rows; spacing "
                              "applies only without one (remove the key)");
  }

  void start(const DiagnosticContext& c, TimeSeries& out) override {
    const World& w = c.world;
    ref_ = layer_reference(w, c.fluid, column_);
    double window = window_;
    if (window == 0 && cycles_ > 0) window = static_cast<double>(cycles_) * 2 * M_PI / c.drive.omega;
    avg_ = WindowedProfiles(window);
    if (!fields_of(c.fluid)) {
      const LayerMeasure m = measure_layer(w, column_);
      const double d = m.mean_diameter;
      const double level = std::max(c.fluid ? c.fluid->level() : 0.0, m.height + 2 * d);
      const double spacing = spacing_ ? *spacing_ : 2 * d;
      if (spacing < d) {
        std::ostringstream msg;
        msg << "spacing " << spacing << " m is below a mean grain diameter (" << d
          << " m): rows would hold no grains";
        params_.fail("spacing", msg.str());
      }
      own_.emplace(w.width, level, spacing, d);
    }
    out.columns({"y", "usx", "usy", "phi", "P", "grad_ratio", "usx_rms", "P_sd", "div_rms"});
  }

  void execute(const DiagnosticContext& c, TimeSeries& out) override {
    const FluidGrid* g = nullptr;
    const std::vector<double>* p = nullptr;
    if (own_) {
      own_->deposit(c.world);
      g = &*own_;
    } else {
      g = fields_of(c.fluid)->grid();
      p = &fields_of(c.fluid)->pressure();
    }
    if (!avg_.add(c.world.time, row_profiles(*g, p, ref_.grad_sigma0, true))) return;
    const RowProfiles& m = avg_.mean();
    for (std::size_t k = 0; k < m.rows(); ++k)
      out.row(avg_.t_mid(), {m.y[k], m.usx[k], m.usy[k], m.phi[k], m.p[k], m.grad_ratio[k],
                             avg_.usx_rms()[k], m.p_sd[k], m.div_rms[k]});
    ++outputs_;
  }

  void end(const DiagnosticContext& c, Summary& s) override {
    s.set(c.name + ".outputs", static_cast<long long>(outputs_));
    s.set(c.name + ".grad_sigma0_pa_per_m", ref_.grad_sigma0);
    s.set(c.name + ".u_sy0_m_per_s", ref_.u_sy0);
    s.set(c.name + ".height0_m", ref_.height);
  }

  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override { fields(o, *this); }
  void resume(const DiagnosticContext&, TimeSeries&, StateIn& in) override { fields(in, *this); }

 private:
  template <class A, class S>
  static void fields(A& a, S& s) {
    a(s.ref_, s.avg_, s.own_, s.outputs_);
  }

  Params params_;
  long long cycles_;
  double window_;
  std::optional<double> spacing_;
  double column_;
  LayerReference ref_;
  WindowedProfiles avg_;
  std::optional<FluidGrid> own_;
  long long outputs_ = 0;
};

void declare(OptionSet& o) {
  o.integer("cycles", 0, "Average each output over this many shaking periods (0 = instantaneous)",
            Range::non_negative())
      .real("window", 0.0, "s", "Averaging window in seconds (overrides cycles when > 0)",
            Range::non_negative())
      .optional_real("spacing", "m", "Row spacing when the fluid has no grid (hpp, none)",
                     "2 mean grain diameters", Range::at_least(1e-5))
      .legacy_zero()
      .real("column_width", 0.02, "m", "Column width for the initial layer porosity phi0",
            Range::at_least(1e-5));
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Profiles>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("profiles", ::liquefy::Role::Diagnostic,
               "Horizontally averaged u_sx, u_sy, phi, P', grad P'_y / grad sigma0 against height "
               "and time (space-time maps), optionally averaged over shaking cycles",
               ::liquefy::declare, ::liquefy::create)
