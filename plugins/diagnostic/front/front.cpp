// front — the compaction-front tracker and the drained theory's figures (paper Sec. V,
// Eqs. 21-27, Figs. 6, 8, 9, 11).
//
// Over windows of `window` seconds (0: one shaking period) it averages the row profiles of
// liquefy/profiles.hpp, in particular the gradient ratio
//   ratio(y) = -dP'/dy / grad sigma0,   grad sigma0 = (1 - phi0)(rho_s - rho_f) g  (Eq. 6),
// ~1 in the pressurised, compacting zone above the front and ~0 in the drained, compacted layer
// below it. Front height (noise-robust): the total thickness of the rows below the initial
// surface (or the level, if lower) whose window-mean ratio is below `threshold` (1/2) — a
// count, not a first crossing, so one noisy row moves it by one row at most. Two independent
// estimates cross-check it, over the rows below the initial surface: the thickness of the rows
// not settling (window-mean u_sy above -threshold u_sy0, Eq. 22) and of the rows still shaken
// (u_sx amplitude sqrt(2) rms above threshold A omega).
//
// The first sweep: from the layer's pressurisation (the front first below fit_to of the depth)
// until the front has drained every row (at the top for three windows running), or the run's
// end; a drained layer can pressurise again for a moment (measured: 7.4-7.8 s of the 10 s
// Gamma = 0.25 paper run), and that is not the front. Fit: y_front = y0 + u_front t (Eq. 26)
// over the sweep's windows after its lowest point while the front lies within
// (fit_from, fit_to) of the depth, up to the crossing (the front at fit_to for three windows
// running: crossing_time_s); the compaction rate d<phi>/dt over the same span. summary.json:
// both beside Eqs. 21, 22, 25; per-row start and end of the pressurisation episode (Fig. 9
// arrows; start: window-mean P' first reaches threshold sigma0(y); end: the ratio falls below
// threshold for the rest of the first sweep), beside the front model's end (y - y0) / u_front;
// and
// measured P'(y) at `profile_times` beside Eq. 27 (P' = sigma0(y) above the front,
// sigma0(y_front) below) for the fitted front and for Eq. 25's speed from the same y0 (with the
// final layer average as phi_c: model_eq25; with phi_c_passed below: model_passed).
// Eq. 25 with the porosities where the front has been: the rows it has passed are the slab
// [d, y_pass], d the mean diameter and y_pass the lowest front height of the last three windows
// less one grid row (the row holding the front is still compacting). Taken at the last window
// of the first sweep in which y_pass lies below the bulk's top H - 2 d (H the layer's height
// then): at the end of a run whose front is still rising, just before the front reaches the
// surface otherwise (so that compaction after the crossing is not counted). phi_c_passed is
// that slab's porosity then (measure_layer's monolayer measure); phi0_passed is the porosity
// the same grains had at the start: the initial slab [d, b0] holding the same solid volume (the
// grains below the front only moved down), b0 solved on the initial grains. Both exclude the
// wall's row; the packing's porosity varies with height, so phi0 is taken over the same grains,
// not the whole bulk (phi0_bulk, [d, H0 - 2 d], is reported beside it). u_sy (Eq. 22) keeps
// the layer's phi0 and kappa(phi0). measured.initial_rate_per_s: d<phi>/dt fitted over the windows in [0.5, 2.5] s,
// the same span in every run (the paper's initial, linear phase; compaction_rate_per_s spans
// the front's sweep, which depends on the run's length).
// front.csv: per window, its end t, its centre t_window, the three front heights, the mean ratio
// and the layer porosity.
// Eq. 25's band (predicted.u_front_band_m_per_s): phi_c shifted by +-phi_c_uncertainty about
// the passed porosities (the layer's where no passed figure exists); the tracker's own range
// (measured.u_front_threshold_range_m_per_s): the fit at the thresholds 0.3, `threshold` and 0.7.
// Parameters: window [s], threshold [1], phi_c [1], phi_c_uncertainty [1], fit_from, fit_to [1], column_width [m],
// profile_times [s].
#include <algorithm>
#include <cmath>
#include <limits>

#include "liquefy/fluid_fields.hpp"
#include "liquefy/error.hpp"
#include "liquefy/fluid_grid.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"
#include "liquefy/profiles.hpp"
#include "liquefy/theory.hpp"

namespace liquefy {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Fit {
  double slope = kNaN, intercept = kNaN;
  double slope_se = kNaN;  // standard error of the slope from the residuals (independent-error
                           // estimate: a staircase front's residuals are correlated, so a floor)
  std::size_t n = 0;
};
Fit line_fit(const std::vector<double>& x, const std::vector<double>& y) {
  Fit f;
  if (x.size() < 3) return f;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sx += x[i]; sy += y[i]; sxx += x[i] * x[i]; sxy += x[i] * y[i];
  }
  const double n = static_cast<double>(x.size()), d = n * sxx - sx * sx;
  if (d == 0) return f;
  f.n = x.size();  // samples of a fit that exists (0: none)
  f.slope = (n * sxy - sx * sy) / d;
  f.intercept = (sy - f.slope * sx) / n;
  double ss = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double r = y[i] - (f.intercept + f.slope * x[i]);
    ss += r * r;
  }
  f.slope_se = std::sqrt(ss / (n - 2) / (sxx - sx * sx / n));
  return f;
}

// Solid volume of the grains (heights y, radii r) between the planes y = a and y = b [m^3].
double slab_volume(const std::vector<double>& y, const std::vector<double>& r, double a, double b) {
  double v = 0;
  for (std::size_t i = 0; i < y.size(); ++i) v += sphere_slab_volume(y[i], r[i], a, b);
  return v;
}

// The height b above a at which the grains (heights y, radii r) hold the solid volume v between
// a and b: bisection on the monotone slab volume, to 1e-12 of the span; NaN when v exceeds it.
double slab_top_for_volume(const std::vector<double>& y, const std::vector<double>& r, double a,
                           double v) {
  double lo = a, hi = a;
  for (std::size_t i = 0; i < y.size(); ++i) hi = std::max(hi, y[i] + r[i]);
  if (!(v > 0) || slab_volume(y, r, a, hi) < v) return kNaN;
  for (int it = 0; it < 200 && hi - lo > 1e-12 * (hi - a); ++it) {
    const double mid = 0.5 * (lo + hi);
    (slab_volume(y, r, a, mid) < v ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

class Front final : public Diagnostic {
 public:
  explicit Front(const Params& p)
      : params_(p), window_(p.real("window")), threshold_(p.real("threshold")),
        phi_c_(p.real("phi_c")), dphi_c_(p.real("phi_c_uncertainty")), fit_from_(p.real("fit_from")), fit_to_(p.real("fit_to")),
        column_(p.real("column_width")), profile_times_(p.real_list("profile_times")) {
    p.require(fit_to_ > fit_from_, "fit_to", "must exceed fit_from = " + format_value(fit_from_));
    for (double t : profile_times_)
      p.require(t >= 0 && std::isfinite(t), "profile_times", "times must be finite and >= 0 s");
  }

  void check(const DiagnosticCheck& c) const override {
    if (!c.fluid_grid)
      throw Unavailable("[" + params_.section() +
                        "] front needs a fluid model with a pressure grid ([fluid] plugin = dpp or drained)");
    if (window_ == 0 && c.period <= 0)
      params_.fail("window", "window = 0 means one shaking period, but the scenario has no [driver]");
    if (window_ > 0 && window_ < c.dt) params_.fail("window", "the window is shorter than the time step");
  }

  void start(const DiagnosticContext& c, TimeSeries& out) override {
    const FluidFields* fields = fields_of(c.fluid);
    const FluidGrid* g = fields ? fields->grid() : nullptr;
    if (!g || !c.fluid->has_grid())
      throw Error("[" + params_.section() + "] front needs a fluid model with a pressure grid");
    ref_ = layer_reference(c.world, c.fluid, column_);
    level_ = g->level();
    top_ = std::min(level_, ref_.height);
    dy_ = g->dy();
    wall_speed_ = c.drive.amplitude * c.drive.omega;
    const double w = window_ > 0 ? window_ : 2 * M_PI / c.drive.omega;
    avg_ = WindowedProfiles(w);
    const LayerMeasure lm0 = measure_layer(c.world, column_);
    d_mean_ = lm0.mean_diameter;
    phi0_bulk_ = lm0.bulk_porosity;
    y0_grains_.assign(c.world.y.begin(), c.world.y.end());  // for phi0 of the passed grains
    r_grains_.assign(c.world.r.begin(), c.world.r.end());
    out.columns({"t_window", "y_front", "depth_front", "ratio_mean", "phi", "y_front_usy", "y_front_usx"});
  }

  void execute(const DiagnosticContext& c, TimeSeries& out) override {
    const FluidGrid* g = fields_of(c.fluid)->grid();
    if (!avg_.add(c.world.time, row_profiles(*g, &fields_of(c.fluid)->pressure(), ref_.grad_sigma0))) return;
    const RowProfiles& m = avg_.mean();
    const std::size_t ny = m.rows();
    double below = 0, below_lo = 0, below_hi = 0, mean = 0, still_usy = 0, still_usx = 0;
    std::size_t in_layer = 0;
    for (std::size_t k = 0; k < ny; ++k) {
      if (m.y[k] >= top_) continue;  // rows above the initial surface hold no pressure gradient
      ++in_layer;
      mean += m.grad_ratio[k];
      if (m.grad_ratio[k] < threshold_) below += dy_;
      if (m.grad_ratio[k] < 0.3) below_lo += dy_;
      if (m.grad_ratio[k] < 0.7) below_hi += dy_;
      if (m.y[k] < ref_.height - d_mean_) {  // rows that hold grains throughout
        if (m.usy[k] > -threshold_ * ref_.u_sy0) still_usy += dy_;
        if (std::sqrt(2.0) * avg_.usx_rms()[k] > threshold_ * wall_speed_) still_usx += dy_;
      }
    }
    mean /= static_cast<double>(std::max<std::size_t>(1, in_layer));
    const double y_front = std::min(below, top_);
    const double y_usx = wall_speed_ > 0 ? still_usx : kNaN;
    const LayerMeasure lm = measure_layer(c.world, column_);
    out.row(c.world.time, {avg_.t_mid(), y_front, top_ - y_front, mean, lm.porosity, still_usy, y_usx});
    samples_.push_back({avg_.t_mid(), y_front, lm.porosity, still_usy, y_usx, std::min(below_lo, top_),
                        std::min(below_hi, top_)});
    // the rows the front has passed, while below the bulk's top (see the header)
    double y_pass = y_front;
    for (std::size_t k = samples_.size() >= 3 ? samples_.size() - 3 : 0; k < samples_.size(); ++k)
      y_pass = std::min(y_pass, samples_[k].y);
    y_pass -= dy_;
    const bool in_bulk = y_pass < lm.height - 2 * d_mean_;
    passed_.push_back(
        {avg_.t_mid(), y_pass, in_bulk ? slab_volume(c.world.y, c.world.r, d_mean_, y_pass) : kNaN});
    p_rows_.push_back(m.p);
    ratio_rows_.push_back(m.grad_ratio);
    y_rows_ = m.y;
  }

  void end(const DiagnosticContext& c, Summary& s) override {
    // ---- the first sweep: from the layer's pressurisation (the front first below fit_to of the
    // depth) until the front has drained every row (at the top for three windows running; or the
    // run's end): a later re-pressurisation of the drained layer is not the front. The crossing
    // is the front's first reaching fit_to of the depth (three windows running) ----
    const std::size_t ns = samples_.size();
    const double y_cross = fit_to_ * top_;
    std::size_t k_low = 0;
    while (k_low < ns && !(samples_[k_low].y < y_cross)) ++k_low;
    auto first_held = [&](double level) {  // the first window after k_low from which y >= level
      for (std::size_t k = k_low + 1; k < ns; ++k) {  // holds three windows (or to the end)
        bool held = true;
        for (std::size_t j = k; j < std::min(ns, k + 3); ++j) held = held && samples_[j].y >= level;
        if (held) return k;
      }
      return ns;
    };
    const std::size_t k_c = first_held(y_cross);           // the crossing (ns: none)
    const std::size_t k_s = first_held(top_ - 0.5 * dy_);  // the sweep's end (ns: the run's)
    std::size_t k_min = k_low;
    for (std::size_t k = k_low; k < k_c; ++k)
      if (samples_[k].y < samples_[k_min].y) k_min = k;
    // ---- front fit (Eq. 26) over the first sweep ----
    auto fit_of = [&](double Sample::*field) {
      std::vector<double> t, y;
      for (std::size_t k = k_min; k < k_c; ++k) {
        const double v = samples_[k].*field;
        if (!std::isfinite(v)) continue;
        if (v > fit_from_ * top_ && v < fit_to_ * top_) {
          t.push_back(samples_[k].t);
          y.push_back(v);
        }
      }
      return std::make_pair(line_fit(t, y), t);
    };
    const double t_cross = k_c < ns ? samples_[k_c].t : -1.0;
    const auto [ff, tfit] = fit_of(&Sample::y);
    const Fit fu = fit_of(&Sample::y_usy).first;
    const Fit flo = fit_of(&Sample::y_lo).first, fhi = fit_of(&Sample::y_hi).first;
    const Fit fx = fit_of(&Sample::y_usx).first;
    // compaction rate over the front's sweep (the linear phase)
    std::vector<double> tp, ph;
    for (const auto& q : samples_)
      if (!tfit.empty() && q.t >= tfit.front() && q.t <= tfit.back()) {
        tp.push_back(q.t);
        ph.push_back(q.phi);
      }
    const Fit fc = line_fit(tp, ph);
    const double usy = ref_.u_sy0, phi0 = ref_.phi0;
    const double phi_end = samples_.empty() ? phi0 : samples_.back().phi;
    const double u25 = phi0 > phi_end ? theory::front_speed(usy, phi0, phi_end) : kNaN;
    // the rows the front has passed, at the last window of the first sweep below the bulk's top
    // (measured in execute()): at least two grains thick, or no figure
    Passed pass;
    for (std::size_t k = 0; k < std::min(k_s, passed_.size()); ++k)
      if (std::isfinite(passed_[k].volume)) pass = passed_[k];
    const double d = d_mean_, L = c.world.width, pass_top = pass.top;
    double phi_pass = kNaN, phi0_pass = kNaN, pass_b0 = kNaN;
    if (pass.t >= 0 && pass_top - d >= 2 * d) {
      phi_pass = 1.0 - pass.volume / (L * (pass_top - d) * d);
      pass_b0 = slab_top_for_volume(y0_grains_, r_grains_, d, pass.volume);
      if (std::isfinite(pass_b0)) phi0_pass = 1.0 - pass.volume / (L * (pass_b0 - d) * d);
    }
    // the initial, linear phase's rate over the same span in every run
    std::vector<double> ti, pi;
    for (const auto& q : samples_)
      if (q.t >= 0.5 && q.t <= 2.5) {
        ti.push_back(q.t);
        pi.push_back(q.phi);
      }
    const Fit fi = line_fit(ti, pi);
    const double u_pass = phi0_pass > phi_pass ? theory::front_speed(usy, phi0_pass, phi_pass) : kNaN;
    s.set(c.name + ".phi0", phi0);
    s.set(c.name + ".height0_m", ref_.height);
    s.set(c.name + ".level_m", level_);
    s.set(c.name + ".top_m", top_);
    s.set(c.name + ".grad_sigma0_pa_per_m", ref_.grad_sigma0);
    s.set(c.name + ".kappa0_m2", ref_.kappa0);
    s.set(c.name + ".windows", static_cast<long long>(samples_.size()));
    s.set(c.name + ".predicted.u_sy_m_per_s", usy);
    s.set(c.name + ".predicted.compaction_rate_per_s", theory::compaction_rate(usy, phi0, ref_.height));
    s.set(c.name + ".predicted.u_front_paper_phi_m_per_s", theory::front_speed(usy, 0.434, 0.429));
    s.set(c.name + ".predicted.u_front_phi_c_option_m_per_s",
          phi0 > phi_c_ ? theory::front_speed(usy, phi0, phi_c_) : kNaN);
    s.set(c.name + ".predicted.u_front_measured_phi_m_per_s", u25);
    s.set(c.name + ".predicted.u_front_passed_phi_m_per_s", u_pass);
    {
      const bool passed = std::isfinite(u_pass);
      set_front_ranges(s, c.name, usy, passed ? phi0_pass : phi0, passed ? phi_pass : phi_end, ff.slope,
                       {flo.slope, fhi.slope});
    }
    s.set(c.name + ".measured.u_front_m_per_s", ff.slope);
    s.set(c.name + ".measured.u_front_se_m_per_s", ff.slope_se);
    s.set(c.name + ".measured.y0_m", ff.intercept);
    s.set(c.name + ".measured.y0_below_surface_m", ff.intercept - ref_.height);  // the paper's y0 (< 0)
    s.set(c.name + ".measured.fit_samples", static_cast<long long>(ff.n));
    s.set(c.name + ".measured.compaction_rate_per_s", fc.slope);
    s.set(c.name + ".measured.phi_end", phi_end);
    s.set(c.name + ".measured.phi0_bulk", phi0_bulk_);
    s.set(c.name + ".measured.phi0_passed", phi0_pass);
    s.set(c.name + ".measured.phi_c_passed", phi_pass);
    s.set(c.name + ".measured.passed_top_m", std::isfinite(phi_pass) ? pass_top : kNaN);
    s.set(c.name + ".measured.passed_time_s", std::isfinite(phi_pass) ? pass.t : kNaN);
    s.set(c.name + ".measured.initial_rate_per_s", fi.slope);
    s.set(c.name + ".measured.passed_initial_top_m", pass_b0);
    s.set(c.name + ".measured.crossing_time_s", t_cross);
    set_cross_check(c.name, s, fu, fx);

    set_episodes(c.name, s, std::min(k_s, ns - 1), ff, u25, u_pass);
    set_profiles(c.name, s, ff, u25, u_pass);
  }

  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override { fields(o, *this); }
  void resume(const DiagnosticContext&, TimeSeries&, StateIn& in) override { fields(in, *this); }

 private:
  // The front from the grains' velocities (u_s,y and u_s,x) beside the pressure's: the fits and
  // the mean distance between the tracks.
  void set_cross_check(const std::string& name, Summary& s, const Fit& fu, const Fit& fx) const {
    s.set(name + ".cross_check.u_front_from_usy_m_per_s", fu.slope);
    s.set(name + ".cross_check.u_front_from_usx_m_per_s", fx.slope);
    s.set(name + ".cross_check.fit_samples_usy", static_cast<long long>(fu.n));
    s.set(name + ".cross_check.fit_samples_usx", static_cast<long long>(fx.n));
    double mad_u = 0, mad_x = 0;
    std::size_t nu = 0, nx = 0;
    for (const auto& q : samples_) {
      if (std::isfinite(q.y_usy)) { mad_u += std::abs(q.y_usy - q.y); ++nu; }
      if (std::isfinite(q.y_usx)) { mad_x += std::abs(q.y_usx - q.y); ++nx; }
    }
    s.set(name + ".cross_check.mean_abs_diff_usy_m", nu ? mad_u / static_cast<double>(nu) : kNaN);
    s.set(name + ".cross_check.mean_abs_diff_usx_m", nx ? mad_x / static_cast<double>(nx) : kNaN);
  }

  // The pressurisation episode of each row (Fig. 9's arrows), within the first sweep (to the
  // window kend at which the front drained the last row, or the run's end), beside the ends the
  // fitted front, Eq. 25 and Eq. 25 at the passed porosities give.
  void set_episodes(const std::string& name, Summary& s, std::size_t kend, const Fit& ff, double u25,
                    double u_pass) const {
    std::vector<double> ey, es, ee, ep, ep25, epp;
    for (std::size_t k = 0; k < y_rows_.size(); ++k) {
      const double y = y_rows_[k], sig = ref_.sigma0(y);
      if (!(sig > 0) || y > ref_.height - d_mean_) continue;
      double start = kNaN, end = kNaN;
      std::size_t ks = samples_.size();
      for (std::size_t n = 0; n < samples_.size(); ++n)
        if (p_rows_[n][k] >= threshold_ * sig) {
          start = samples_[n].t;
          ks = n;
          break;
        }
      bool pressurised = false;  // the row's gradient reached the threshold after the start
      for (std::size_t j = ks; j <= kend && !pressurised; ++j)
        pressurised = ratio_rows_[j][k] >= threshold_;
      if (pressurised && ratio_rows_[kend][k] < threshold_) {
        std::size_t last = kend;  // the sweep's last window at or above the threshold
        while (ratio_rows_[last][k] < threshold_) --last;
        end = samples_[last + 1].t;  // the first window of the sweep's final run below it
      }
      ey.push_back(y);
      es.push_back(start);
      ee.push_back(end);
      ep.push_back(ff.slope > 0 ? (y - ff.intercept) / ff.slope : kNaN);
      ep25.push_back(u25 > 0 ? (y - ff.intercept) / u25 : kNaN);
      epp.push_back(u_pass > 0 ? (y - ff.intercept) / u_pass : kNaN);
    }
    s.set(name + ".episodes.y_m", ey);
    s.set(name + ".episodes.start_s", es);
    s.set(name + ".episodes.end_s", ee);
    s.set(name + ".episodes.model_end_fit_s", ep);
    s.set(name + ".episodes.model_end_eq25_s", ep25);
    s.set(name + ".episodes.model_end_passed_s", epp);
  }

  // P'(y) at the requested times beside Eq. 27 (Fig. 11), the front from the fit, Eq. 25 and
  // Eq. 25 at the passed porosities.
  void set_profiles(const std::string& name, Summary& s, const Fit& ff, double u25, double u_pass) const {
    std::vector<double> times, sig;
    for (double y : y_rows_) sig.push_back(ref_.sigma0(y));
    s.set(name + ".profiles.y_m", y_rows_);
    s.set(name + ".profiles.sigma0_pa", sig);
    int idx = 0;
    std::vector<double> skipped;
    for (double t : profile_times_) {
      if (samples_.empty() || t > samples_.back().t + 0.5 * avg_window()) {
        skipped.push_back(t);  // past the run's last window
        continue;
      }
      std::size_t best = 0;
      for (std::size_t n = 0; n < samples_.size(); ++n)
        if (std::abs(samples_[n].t - t) < std::abs(samples_[best].t - t)) best = n;
      const double tw = samples_[best].t;  // the measured profile's time: the model's too
      auto model = [&](double u) {
        std::vector<double> p;
        const double yf = std::clamp(ff.intercept + u * tw, 0.0, ref_.height);
        for (double y : y_rows_) p.push_back(ref_.sigma0(std::max(y, yf)));
        return p;
      };
      const std::string key = name + ".profiles.t" + std::to_string(idx++);
      s.set(key + ".time_s", t);
      s.set(key + ".window_centre_s", tw);
      s.set(key + ".measured_pa", p_rows_[best]);
      s.set(key + ".model_fit_pa", std::isfinite(ff.slope) ? model(ff.slope) : std::vector<double>{});
      s.set(key + ".model_eq25_pa", std::isfinite(u25) && std::isfinite(ff.intercept) ? model(u25)
                                                                                       : std::vector<double>{});
      s.set(key + ".model_passed_pa", std::isfinite(u_pass) && std::isfinite(ff.intercept)
                                          ? model(u_pass) : std::vector<double>{});
      times.push_back(t);
    }
    s.set(name + ".profiles.times_s", times);
    s.set(name + ".profiles.skipped_times_s", skipped);
  }

  // Eq. 25's band: phi_c uncertain by phi_c_uncertainty (the paper's +-9.5e-4 on phi0 - phi_c ~
  // 0.005: +-19 %) about phi0, pc (the passed porosities where measured, else the layer's); and
  // the tracker's threshold 0.3 / `threshold` / 0.7 as a range of the fitted speed.
  void set_front_ranges(Summary& s, const std::string& name, double usy, double p0, double pc, double u_fit,
                        std::initializer_list<double> u_other) const {
    const double lo = p0 > pc + dphi_c_ ? theory::front_speed(usy, p0, pc + dphi_c_) : kNaN;
    const double hi = p0 > pc - dphi_c_ ? theory::front_speed(usy, p0, pc - dphi_c_) : kNaN;
    s.set(name + ".predicted.u_front_band_m_per_s", std::vector<double>{std::min(lo, hi), std::max(lo, hi)});
    double a = u_fit, b = u_fit;
    for (double v : u_other)
      if (std::isfinite(v)) {
        a = std::min(a, v);
        b = std::max(b, v);
      }
    s.set(name + ".measured.u_front_threshold_range_m_per_s", std::vector<double>{a, b});
  }

  struct Sample {
    double t, y, phi, y_usy, y_usx;
    double y_lo, y_hi;  // the front at the thresholds 0.3 and 0.7 (the tracker's own range)
  };
  template <class A, class S>
  static void fields(A& a, S& s) {
    a(s.ref_, s.avg_, s.level_, s.top_, s.dy_, s.wall_speed_, s.d_mean_, s.phi0_bulk_, s.y0_grains_,
      s.r_grains_, s.passed_, s.samples_, s.p_rows_, s.ratio_rows_, s.y_rows_);
  }
  double avg_window() const { return samples_.size() > 1 ? samples_[1].t - samples_[0].t : 0.0; }

  Params params_;
  double window_, threshold_, phi_c_, dphi_c_, fit_from_, fit_to_, column_;
  std::vector<double> profile_times_;
  LayerReference ref_;
  WindowedProfiles avg_;
  double level_ = 0, top_ = 0, dy_ = 0, wall_speed_ = 0, d_mean_ = 0, phi0_bulk_ = 0;
  std::vector<double> y0_grains_, r_grains_;  // the grains at the start (heights, radii) [m]
  struct Passed {
    double t = -1, top = 0, volume = 0;  // window time, slab top [m], solid volume in [d, top] [m^3]
  };                                     // (volume NaN: the slab reached the bulk's top)
  std::vector<Passed> passed_;           // one per window
  std::vector<Sample> samples_;
  std::vector<std::vector<double>> p_rows_, ratio_rows_;
  std::vector<double> y_rows_;
};

void declare(OptionSet& o) {
  o.real("window", 0.0, "s", "Averaging window; 0 = one shaking period", Range::non_negative())
      .real("threshold", 0.5, "1", "Gradient ratio separating pressurised from drained rows",
            Range::fraction_open())
      .real("phi_c", 0.429, "1", "Compacted porosity for the Eq. 25 prediction",
            Range::fraction_open())
      .real("phi_c_uncertainty", 9.5e-4, "1",
            "Uncertainty of the compacted porosity for Eq. 25's band (the paper's: phi_c = 0.429 +- 9.5e-4)",
            Range::non_negative())
      .real("fit_from", 0.15, "1", "Fit u_front while the front is above this fraction of the depth",
            Range::between(0, 1))
      .real("fit_to", 0.85, "1", "... and below this fraction", Range::between(0, 1))
      .real("column_width", 0.02, "m", "Column width for the layer porosity", Range::at_least(1e-5))
      .string("profile_times", "0.65,1.97,3.29,4.62,9.47",
              "Times of the P'(y) profiles beside Eq. 27 in summary.json (the paper's Fig. 11) [s]");
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Front>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("front", ::liquefy::Role::Diagnostic,
               "Compaction-front tracker: front height from the pressure-gradient ratio (cross-"
               "checked with u_sy and the u_sx amplitude), u_front, pressurisation episodes and "
               "Eq. 27 profiles beside Eqs. 21-27",
               ::liquefy::declare, ::liquefy::create)
