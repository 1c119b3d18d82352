// front — the compaction front and the drained theory's figures (paper Sec. V, Eqs. 21-25).
//
// Over windows of `window` seconds (one shaking period by default) it averages the row means of
// the vertical pressure gradient, normalised by the static effective stress gradient
//   ratio(y) = -dP'/dy / grad sigma0,   grad sigma0 = (1 - phi0)(rho_s - rho_f) g  (Eq. 6),
// which is ~1 in the pressurised, compacting zone above the front and ~0 in the drained,
// compacted layer below it. Front height (noise-robust): the base plus the total thickness of
// the rows whose window-mean ratio is below `threshold` (1/2). From the samples with the front
// inside (fit_from, fit_to) of the depth it fits u_front, and over the same span the compaction
// rate d<phi>/dt, and writes both beside Eq. 25 and Eq. 21 in summary.json.
// Parameters: window [s], threshold [1], phi_c [1], fit_from, fit_to [1], column_width [m].
#include <cmath>
#include <limits>

#include "liquefy/error.hpp"
#include "liquefy/fluid_grid.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

struct Fit {
  double slope = std::numeric_limits<double>::quiet_NaN(), intercept = slope;
  std::size_t n = 0;
};
Fit line_fit(const std::vector<double>& x, const std::vector<double>& y) {
  Fit f;
  f.n = x.size();
  if (f.n < 3) return f;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < f.n; ++i) {
    sx += x[i]; sy += y[i]; sxx += x[i] * x[i]; sxy += x[i] * y[i];
  }
  const double n = static_cast<double>(f.n), d = n * sxx - sx * sx;
  if (d == 0) return f;
  f.slope = (n * sxy - sx * sy) / d;
  f.intercept = (sy - f.slope * sx) / n;
  return f;
}

class Front final : public Diagnostic {
 public:
  explicit Front(const Params& p)
      : window_(p.real("window")), threshold_(p.real("threshold")), phi_c_(p.real("phi_c")),
        fit_from_(p.real("fit_from")), fit_to_(p.real("fit_to")), column_(p.real("column_width")) {
    p.require(fit_to_ > fit_from_, "fit_to", "must exceed fit_from");
  }

  void start(const World&, TimeSeries& out) override {
    out.columns({"y_front", "depth_front", "ratio_mean", "phi"});
  }

  void execute(const World& w, const SolidModel&, const FluidModel* fluid, TimeSeries& out) override {
    const FluidGrid* g = fluid ? fluid->grid() : nullptr;
    if (!g) throw Error("[diagnostic] front: the fluid model has no pressure grid (use dpp or drained)");
    if (!started_) {
      const LayerMeasure m = measure_layer(w, column_);
      phi0_ = m.porosity;
      h0_ = m.height;
      double rho_s = 0;
      for (std::size_t i = 0; i < w.size(); ++i)
        if (w.kind[i] == GrainKind::Free) {
          rho_s = w.m[i] / sphere_volume(w.r[i]);
          break;
        }
      grad_sigma0_ = (1 - phi0_) * (rho_s - fluid->fluid_density()) * std::abs(w.gravity);
      // kappa0 in Eqs. 21-25 is the permeability of the initial layer: the law at phi0 and the
      // grains' mean squared radius (not the law's reference point, which may differ).
      double r2 = 0;
      std::size_t nf = 0;
      for (std::size_t i = 0; i < w.size(); ++i)
        if (w.kind[i] == GrainKind::Free) {
          r2 += w.r[i] * w.r[i];
          ++nf;
        }
      kappa0_ = fluid->permeability_at(phi0_, r2 / static_cast<double>(nf));
      eta_ = fluid->viscosity();
      level_ = g->level();
      sum_.assign(g->ny(), 0.0);
      t_window_ = w.time + window_;
      started_ = true;
    }
    const auto rows = g->row_average(fluid->pressure());
    const std::size_t ny = g->ny();
    for (std::size_t k = 0; k < ny; ++k) {
      const double above = k + 1 < ny ? rows[k + 1] : 0.0;
      const double dy = k + 1 < ny ? g->dy() : 0.5 * g->dy();
      sum_[k] += -(above - rows[k]) / dy / grad_sigma0_;
    }
    ++count_;
    if (w.time + 1e-12 < t_window_) return;
    double below = 0, mean = 0;
    for (std::size_t k = 0; k < ny; ++k) {
      const double r = sum_[k] / static_cast<double>(count_);
      mean += r / static_cast<double>(ny);
      if (r < threshold_) below += g->dy();
    }
    const double y_front = std::min(below, level_);
    const LayerMeasure m = measure_layer(w, column_);
    out.row(w.time, {y_front, level_ - y_front, mean, m.porosity});
    samples_.push_back({w.time - 0.5 * window_, y_front, m.porosity, mean});
    std::fill(sum_.begin(), sum_.end(), 0.0);
    count_ = 0;
    t_window_ += window_;
  }

  void end(const World&, Summary& s) override {
    std::vector<double> t, y, tp, ph;
    double t_first = -1, t_cross = -1;
    for (const auto& q : samples_) {
      if (q.y > fit_from_ * level_ && q.y < fit_to_ * level_) {
        t.push_back(q.t);
        y.push_back(q.y);
        if (t_first < 0) t_first = q.t;
      }
      if (t_cross < 0 && q.y >= fit_to_ * level_ && t_first >= 0) t_cross = q.t;
    }
    const Fit ff = line_fit(t, y);
    // compaction rate over the front's sweep (the linear phase)
    for (const auto& q : samples_)
      if (!t.empty() && q.t >= t.front() && q.t <= t.back()) {
        tp.push_back(q.t);
        ph.push_back(q.phi);
      }
    const Fit fc = line_fit(tp, ph);
    const double usy = kappa0_ / eta_ * grad_sigma0_;  // Eq. 22 (magnitude, downward)
    const double phi_end = samples_.empty() ? phi0_ : samples_.back().phi;
    s.set("front.phi0", phi0_);
    s.set("front.height0_m", h0_);
    s.set("front.grad_sigma0_pa_per_m", grad_sigma0_);
    s.set("front.kappa0_m2", kappa0_);
    s.set("front.predicted.u_sy_m_per_s", usy);
    s.set("front.predicted.compaction_rate_per_s", -usy * (1 - phi0_) / h0_);  // Eq. 21
    s.set("front.predicted.u_front_paper_phi_m_per_s", (1 - 0.434) / (0.434 - 0.429) * usy);
    s.set("front.predicted.u_front_phi_c_option_m_per_s",
          phi0_ > phi_c_ ? (1 - phi0_) / (phi0_ - phi_c_) * usy : std::nan(""));
    s.set("front.predicted.u_front_measured_phi_m_per_s",
          phi0_ > phi_end ? (1 - phi0_) / (phi0_ - phi_end) * usy : std::nan(""));
    s.set("front.measured.u_front_m_per_s", ff.slope);
    s.set("front.measured.y0_m", ff.intercept);
    s.set("front.measured.fit_samples", static_cast<long long>(ff.n));
    s.set("front.measured.compaction_rate_per_s", fc.slope);
    s.set("front.measured.phi_end", phi_end);
    s.set("front.measured.crossing_time_s", t_cross);
  }

 private:
  struct Sample {
    double t, y, phi, ratio;
  };
  double window_, threshold_, phi_c_, fit_from_, fit_to_, column_;
  bool started_ = false;
  double phi0_ = 0, h0_ = 0, grad_sigma0_ = 0, kappa0_ = 0, eta_ = 0, level_ = 0, t_window_ = 0;
  std::vector<double> sum_;
  std::size_t count_ = 0;
  std::vector<Sample> samples_;
};

void declare(OptionSet& o) {
  o.real("window", 0.0833, "s", "Averaging window (one shaking period at Gamma = 0.25, A = 0.0431 cm)",
         Range::positive())
      .real("threshold", 0.5, "1", "Gradient ratio separating pressurised from drained rows",
            Range::fraction_open())
      .real("phi_c", 0.429, "1", "Compacted porosity for the Eq. 25 prediction",
            Range::fraction_open())
      .real("fit_from", 0.15, "1", "Fit u_front while the front is above this fraction of the depth",
            Range::between(0, 1))
      .real("fit_to", 0.85, "1", "... and below this fraction", Range::between(0, 1))
      .real("column_width", 0.02, "m", "Column width for the layer porosity", Range::positive());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Front>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("front", ::liquefy::Role::Diagnostic,
               "Compaction-front tracker: front height from the pressure-gradient ratio, u_front "
               "and the compaction rate beside Eqs. 21-25",
               ::liquefy::declare, ::liquefy::create)
