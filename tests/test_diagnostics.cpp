// Diagnostics on synthetic, known fields: row profiles and window means, the profiles, contacts
// and front plugins, the snapshot files read back, and the bad-input checks of issue 4.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <sstream>

#include "liquefy/fluid_fields.hpp"
#include "liquefy/fluid_grid.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/profiles.hpp"
#include "liquefy/theory.hpp"
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

// A fluid model serving a prescribed pressure field (and, after deposit, prescribed grain
// velocities) on a grid: the diagnostics see exactly what the test sets.
class PrescribedFluid final : public FluidModel, public FluidFields {
 public:
  PrescribedFluid(double width, double level) : g_(width, level, 0.02, 0.01), p_(g_.size(), 0.0) {}
  void setup(World&, const PermeabilityLaw*) override {}
  void update(World&, double, double) override {}
  const std::vector<double>& pressure() const override { return p_; }
  const FluidGrid* grid() const override { return &g_; }
  bool has_grid() const override { return true; }
  double level() const override { return g_.level(); }
  double fluid_density() const override { return 1000; }
  double viscosity() const override { return 1e-3; }
  double compressibility() const override { return 0; }
  double kappa0() const override { return 6.1e-11; }
  double permeability_at(double, double) const override { return kappa0(); }
  const std::vector<double>& permeability_field() const override { return k_; }
  FluidGrid g_;
  std::vector<double> k_;
  std::vector<double> p_;
};

// A 40 x 27 square lattice of 1 cm grains on a wall row, 40 cm wide.
World lattice() {
  World w;
  w.width = 0.4;
  for (int c = 0; c < 40; ++c) w.add_grain(GrainKind::Wall, 0.005 + 0.01 * c, 0.0, 0.005, 2640);
  for (int row = 1; row <= 27; ++row)
    for (int c = 0; c < 40; ++c) w.add_grain(GrainKind::Free, 0.005 + 0.01 * c, 0.01 * row, 0.005, 2640);
  return w;
}

struct Rig {
  World w = lattice();
  PrescribedFluid fluid{0.4, 0.28};
  std::unique_ptr<ContactLaw> law = make<ContactLaw>("linear-spring-dashpot");
  std::unique_ptr<SolidModel> solid = make<SolidModel>("dem2d");
  DriveInfo drive;
  std::string dir;
  explicit Rig(const std::string& tag) : dir(temp_dir(tag)) {
    solid->setup(w, *law);
    fluid.g_.deposit(w);
  }
  DiagnosticContext ctx(const std::string& name) const {
    return DiagnosticContext{w, *solid, &fluid, drive, 1e-5, 12, dir, name};
  }
};

}  // namespace

TEST_CASE("row profiles: volume-weighted velocities, porosity, exact gradient ratio", "[diagnostic][profiles]") {
  // Each lattice row moves with a known velocity; P' is linear, G (H - y) with P' = 0 at the
  // level, so the central difference is exact, and so is the bottom row's one-sided second-order
  // difference (the wall rule `linear`); the legacy mirror ghost (`wall = mirror`) halves it
  // there. Tolerance: round-off.
  World w = lattice();
  for (std::size_t i = 0; i < w.size(); ++i)
    if (w.kind[i] == GrainKind::Free) {
      w.vx[i] = 0.1;
      w.vy[i] = -0.01 * w.y[i];
    }
  FluidGrid g(w.width, 0.28, 0.02, 0.01);
  g.deposit(w);
  std::vector<double> p(g.size());
  const double G = 4000, gs = 8000;
  for (std::size_t iy = 0; iy < g.ny(); ++iy)
    for (std::size_t ix = 0; ix < g.nx(); ++ix) p[g.index(ix, iy)] = G * (0.28 - g.yc(iy));
  const RowProfiles r = row_profiles(g, &p, gs);
  REQUIRE(r.rows() == g.ny());
  for (std::size_t k = 1; k < r.rows(); ++k) {
    CHECK(r.grad_ratio[k] == Approx(G / gs).epsilon(1e-12));
    CHECK(r.p[k] == Approx(G * (0.28 - g.yc(k))).epsilon(1e-12));
    CHECK(r.usx[k] == Approx(0.1).epsilon(1e-12));
  }
  CHECK(r.grad_ratio[0] == Approx(G / gs).epsilon(1e-12));
  g.set_rules(SurfaceRule::CellAverage, WallRule::Mirror);
  CHECK(row_profiles(g, &p, gs).grad_ratio[0] == Approx(0.5 * G / gs).epsilon(1e-12));
  CHECK(row_profiles(g, &p, gs).grad_ratio[3] == Approx(G / gs).epsilon(1e-12));
  g.set_rules(SurfaceRule::CellAverage, WallRule::Linear);
  // the volume-weighted mean of -0.01 y over a row, y spread evenly about its centre
  for (std::size_t k = 2; k + 2 < r.rows(); ++k) CHECK(r.usy[k] == Approx(-0.01 * g.yc(k)).epsilon(0.05));
  // interior rows of a square lattice: 1 - (pi/6) (grain volume per d^3)
  CHECK(r.phi[5] == Approx(1 - M_PI / 6).epsilon(1e-9));
  // the grid-scale noise, asked for: P' = G (0.28 - y) + a cos(2 pi x / width) has the
  // standard deviation a / sqrt 2 across every row (round-off); the source div u_s = du_y/dy =
  // -0.01 1/s away from the wall and the top row (the lattice's deposit: 5 %, as u_s,y above);
  // not asked for, both stay zero
  std::vector<double> pw = p;
  const double a = 300;
  for (std::size_t iy = 0; iy < g.ny(); ++iy)
    for (std::size_t ix = 0; ix < g.nx(); ++ix)
      pw[g.index(ix, iy)] += a * std::cos(2 * M_PI * (static_cast<double>(ix) + 0.5) / static_cast<double>(g.nx()));
  const RowProfiles rn = row_profiles(g, &pw, gs, true);
  for (std::size_t k = 0; k < rn.rows(); ++k) CHECK(rn.p_sd[k] == Approx(a / std::sqrt(2.0)).epsilon(1e-9));
  for (std::size_t k = 2; k + 2 < rn.rows(); ++k) CHECK(rn.div_rms[k] == Approx(0.01).epsilon(0.05));
  const RowProfiles rq = row_profiles(g, &pw, gs);
  for (std::size_t k = 0; k < rq.rows(); ++k) CHECK((rq.p_sd[k] == 0.0 && rq.div_rms[k] == 0.0));
  // without a pressure field the pressure columns are zero
  const RowProfiles q = row_profiles(g, nullptr, gs);
  for (std::size_t k = 0; k < q.rows(); ++k) CHECK(q.grad_ratio[k] == 0.0);
}

TEST_CASE("window means: a sinusoid averages out, its rms is amplitude / sqrt 2", "[diagnostic][profiles]") {
  // Samples 1 ms apart over windows of two periods of a 12 Hz sinusoid: the mean of the sine is
  // ~0 (to the sampling's rectangle-rule error), the rms U / sqrt 2 within 0.5 %.
  WindowedProfiles avg(2.0 / 12.0);
  RowProfiles r;
  r.resize(1);
  const double U = 0.02;
  int closed = 0;
  for (int k = 0; k <= 1000; ++k) {
    const double t = 1e-3 * k;
    r.usx[0] = U * std::sin(2 * M_PI * 12 * t);
    r.p[0] = 100 + t;
    if (avg.add(t, r)) {
      ++closed;
      CHECK(std::abs(avg.mean().usx[0]) < 0.02 * U);
      CHECK(avg.usx_rms()[0] == Approx(U / std::sqrt(2.0)).epsilon(0.005));
      CHECK(avg.mean().p[0] == Approx(100 + avg.t_mid()).margin(2e-3));
    }
  }
  CHECK(closed == 6);  // 1 s of 1/6 s windows
  WindowedProfiles every(0);
  CHECK(every.add(0.5, r));
  CHECK(every.t_mid() == 0.5);
}

TEST_CASE("profiles plugin writes the (y, t) map, averaged over cycles", "[diagnostic][profiles]") {
  Rig rig("profiles");
  rig.drive.omega = 2 * M_PI * 12;
  rig.drive.amplitude = 4.31e-4;
  auto prof = make<Diagnostic>("profiles", {{"cycles", "2"}});
  TimeSeries out(rig.dir + "/profiles.csv");
  const auto c = rig.ctx("profiles");
  prof->start(c, out);
  const FluidGrid& g = rig.fluid.g_;
  for (int k = 0; k <= 500; ++k) {
    rig.w.time = 1e-3 * k;
    for (std::size_t i = 0; i < g.size(); ++i) rig.fluid.p_[i] = 1000 * rig.w.time;
    prof->execute(c, out);
  }
  Summary s;
  prof->end(c, s);
  out.flush();
  const Csv csv = read_csv(rig.dir + "/profiles.csv");
  const std::size_t windows = 3;  // 0.5 s of 1/6 s windows
  REQUIRE(csv.rows.size() == windows * g.ny());
  CHECK(csv.names ==
        std::vector<std::string>{"t", "y", "usx", "usy", "phi", "P", "grad_ratio", "usx_rms", "P_sd", "div_rms"});
  // P' is uniform across each row: no spread about the row's mean
  for (const auto& row : csv.rows) CHECK(row[csv.col("P_sd")] == Approx(0.0).margin(1e-9));
  // the first window: samples 0 .. 167 ms (the first at or after 1/6 s closes it), mean time
  // 83.5 ms, mean P' = 1000 t there (P' is linear in t)
  CHECK(csv.rows[0][csv.col("t")] == Approx(0.0835).epsilon(1e-9));
  CHECK(csv.rows[0][csv.col("P")] == Approx(83.5).epsilon(1e-9));
  CHECK(std::get<long long>(*s.get("profiles.outputs")) == static_cast<long long>(windows));
  // without a grid fluid the plugin deposits the grains itself
  auto own = make<Diagnostic>("profiles");
  TimeSeries out2(rig.dir + "/own.csv");
  DiagnosticContext c2{rig.w, *rig.solid, nullptr, rig.drive, 1e-5, 1, rig.dir, "own"};
  own->start(c2, out2);
  own->execute(c2, out2);
  out2.flush();
  const Csv o2 = read_csv(rig.dir + "/own.csv");
  REQUIRE(o2.rows.size() > 10);
  // its rows (up to the layer's top + 2 d) are not aligned with the 1 cm lattice: the lattice's
  // porosity within 0.1 %
  CHECK(o2.rows[5][o2.col("phi")] == Approx(1 - M_PI / 6).epsilon(1e-3));
}

TEST_CASE("contacts plugin: coordination and floating fraction per row", "[diagnostic][contacts]") {
  // Bottom rows: a compressed column on each wall grain (every grain touches the one below and
  // above, overlap 1 um: fn = kn * 1e-6 = 100 N, far above the threshold); top rows: grains
  // 2 mm apart from everything (no contact at all). Expected per row exactly.
  World w;
  w.width = 0.4;
  for (int c = 0; c < 20; ++c) w.add_grain(GrainKind::Wall, 0.01 + 0.02 * c, 0.0, 0.005, 2640);
  for (int c = 0; c < 20; ++c)
    for (int row = 1; row <= 4; ++row)
      w.add_grain(GrainKind::Free, 0.01 + 0.02 * c, row * (0.01 - 1e-6), 0.005, 2640);
  for (int c = 0; c < 20; ++c)
    for (int row = 0; row < 3; ++row) w.add_grain(GrainKind::Free, 0.01 + 0.02 * c, 0.1 + 0.012 * row, 0.005, 2640);
  auto law = make<ContactLaw>("linear-spring-dashpot");
  auto solid = make<SolidModel>("dem2d");
  solid->setup(w, *law);
  solid->compute_forces(w, 1e-6);
  std::string dir = temp_dir("contacts");
  auto diag = make<Diagnostic>("contacts", {{"spacing", "0.02"}});
  TimeSeries out(dir + "/contacts.csv");
  DiagnosticContext c{w, *solid, nullptr, DriveInfo{}, 1e-6, 1, dir, "contacts"};
  diag->start(c, out);
  diag->execute(c, out);
  Summary s;
  diag->end(c, s);
  out.flush();
  const Csv csv = read_csv(dir + "/contacts.csv");
  auto row_at = [&](double y) {
    for (const auto& r : csv.rows)
      if (std::abs(r[csv.col("y")] - y) < 1e-9) return r;
    FAIL("no row at " << y);
    return std::vector<double>{};
  };
  // column grains at 0.009999, 0.019998, 0.029997, 0.039996 m: row [0, 0.02) holds the first
  // two (z = 2 each: wall + next, previous + next); row [0.02, 0.04) the third (z = 2) and the
  // top one (z = 1)
  CHECK(row_at(0.01)[csv.col("coordination")] == Approx(2.0));
  CHECK(row_at(0.03)[csv.col("coordination")] == Approx(1.5));
  CHECK(row_at(0.03)[csv.col("coordination_loaded")] == Approx(1.5));
  CHECK(row_at(0.03)[csv.col("floating_fraction")] == Approx(0.0));
  CHECK(row_at(0.05)[csv.col("grains")] == Approx(0.0));
  CHECK(row_at(0.11)[csv.col("floating_fraction")] == Approx(1.0));
  CHECK(row_at(0.11)[csv.col("grains")] == Approx(40.0));
  // layer: 80 column grains (7 contact ends per column of 4: 2+2+2+1), 60 floating
  CHECK(std::get<double>(*s.get("contacts.start.floating_fraction")) == Approx(60.0 / 140.0));
  CHECK(std::get<double>(*s.get("contacts.start.coordination")) == Approx(20.0 * 7 / 140.0));
}

TEST_CASE("front tracker on a synthetic front with noise: u_front, cross-checks, episodes, Eq. 27 profiles",
          "[diagnostic][front]") {
  // P' = sigma0(max(y, y_front)) (paper Eqs. 26-27) plus 5 % noise, the front rising at
  // 0.02 m/s from 2 cm; grains settle at u_sy0 above the front and are shaken with the wall's
  // amplitude below it. The tracker must recover u_front within 2 % (the figure), the
  // two cross-checks within 5 % (row-quantised, no noise), the end of each row's pressurisation
  // episode within two windows of the model's, and the Eq. 27 profile it writes must match the
  // prescribed field away from the front.
  Rig rig("front");
  rig.drive.omega = 2 * M_PI * 12;
  rig.drive.amplitude = 4.31e-4;
  auto front = make<Diagnostic>("front", {{"window", "0.05"}, {"profile_times", "2,6"}});
  TimeSeries out(rig.dir + "/front.csv");
  const auto c = rig.ctx("front");
  front->start(c, out);
  const LayerReference ref = layer_reference(rig.w, &rig.fluid, 0.02);
  const double gs = ref.grad_sigma0, H = ref.height, u = 0.02, y0 = 0.02;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 1.0);
  FluidGrid& g = rig.fluid.g_;
  const double wall_speed = rig.drive.amplitude * rig.drive.omega;
  // The prescribed field at time t on a rig; the layer squeezed (every free grain's height x 0.97,
  // rows 9.7 mm apart: compacted) from t_squeeze on.
  const double squeeze = 0.97, d = 0.01;
  const World lattice0 = rig.w;
  auto set_field = [&](Rig& r, double t, double t_squeeze, double noise_amp) {
    r.w.time = t;
    for (std::size_t i = 0; i < r.w.size(); ++i)
      r.w.y[i] = lattice0.y[i] * (t >= t_squeeze - 1e-9 && r.w.kind[i] == GrainKind::Free ? squeeze : 1.0);
    // (13.0 .. 13.3 s: the drained layer pressurised again, the front back at the wall for a
    // moment; the tracker's first sweep ends before it)
    const double yf = t >= 13.0 && t < 13.3 ? 0.0 : y0 + u * t;
    FluidGrid& rg = r.fluid.g_;
    for (std::size_t iy = 0; iy < rg.ny(); ++iy)
      for (std::size_t ix = 0; ix < rg.nx(); ++ix) {
        const double y = rg.yc(iy), sigma = gs * (H - std::max(y, yf));
        const std::size_t cell = rg.index(ix, iy);
        r.fluid.p_[cell] = sigma + noise_amp * gs * rg.dy() * noise(rng);
        rg.usy()[cell] = y > yf ? -ref.u_sy0 : 0.0;
        rg.usx()[cell] = y > yf ? 0.0 : wall_speed * std::sin(r.drive.omega * t);
      }
  };
  // The main tracker: 0 .. 12 s in steps of 10 ms, 5 % noise, squeezed in its last window.
  for (int k = 0; k <= 1200; ++k) {
    set_field(rig, 0.01 * k, 11.9, 0.05);
    front->execute(c, out);
  }
  Summary s;
  front->end(c, s);
  auto num = [&](const std::string& k) { return std::get<double>(*s.get(k)); };
  // More trackers for Eq. 25 at the passed rows, each on its own rig: to 6 s (squeezed in its
  // last window), to 14 s (the front reaches the surface at 12.75 s; squeezed only from 13.5 s,
  // after it) and to 0.1 s (less than two grains passed: no figure).
  auto tracker = [&](const std::string& name, int steps, double t_squeeze) {
    auto r = std::make_unique<Rig>(name);
    r->drive = rig.drive;
    auto f = make<Diagnostic>("front", {{"window", "0.05"}});
    TimeSeries o(r->dir + "/" + name + ".csv");
    const auto cx = r->ctx(name);
    f->start(cx, o);
    for (int k = 0; k <= steps; ++k) {
      set_field(*r, 0.01 * k, t_squeeze, 0.0);
      f->execute(cx, o);
    }
    Summary sum;
    f->end(cx, sum);
    o.flush();
    return std::make_pair(std::move(sum), read_csv(r->dir + "/" + name + ".csv"));
  };
  const auto [s_mid, csv_mid] = tracker("mid", 600, 5.9);
  const auto [s_crossed, csv_crossed] = tracker("crossed", 1400, 13.5);
  const auto [s_early, csv_early] = tracker("early", 10, 0.0);
  // Eq. 25 at the passed rows, computed here from the grains directly: phi_c over [d, top] of
  // the squeezed layer; phi0 over the initial slab [d, b0] holding the same solid volume (b0 by
  // bisection on the lattice, as the tracker solves it: to 1e-9).
  const double L = rig.w.width;
  World squeezed = lattice0;
  for (std::size_t i = 0; i < squeezed.size(); ++i)
    if (squeezed.kind[i] == GrainKind::Free) squeezed.y[i] *= squeeze;
  auto volume = [](const World& w, double a, double b) {
    double v = 0;
    for (std::size_t i = 0; i < w.size(); ++i) v += sphere_slab_volume(w.y[i], w.r[i], a, b);
    return v;
  };
  // the lowest front height of the last three windows, less one grid row
  auto passed_top = [&](const Csv& fc, double t) {
    REQUIRE(fc.rows.size() >= 3);
    double y_min = fc.rows.back()[fc.col("y_front")];
    for (std::size_t k = fc.rows.size() - 3; k < fc.rows.size(); ++k) y_min = std::min(y_min, fc.rows[k][fc.col("y_front")]);
    CHECK(y_min == Approx(y0 + u * t).margin(2 * g.dy()));  // the front the field prescribes, to a row
    return y_min - g.dy();
  };
  auto check_passed = [&](const Summary& sum, const std::string& name, double top) {
    auto get = [&](const std::string& k) { return std::get<double>(*sum.get(name + "." + k)); };
    INFO(name << ": passed rows [d, " << top << "] m");
    CHECK(get("measured.passed_top_m") == Approx(top).epsilon(1e-12));
    const double v = volume(squeezed, d, top);
    double lo = d, hi = 0.3;
    for (int it = 0; it < 100; ++it) ((volume(lattice0, d, 0.5 * (lo + hi)) < v) ? lo : hi) = 0.5 * (lo + hi);
    const double phi_c = 1 - v / (L * (top - d) * d), phi0 = 1 - v / (L * (lo - d) * d);
    CHECK(get("measured.phi_c_passed") == Approx(phi_c).epsilon(1e-12));
    CHECK(get("measured.passed_initial_top_m") == Approx(lo).epsilon(1e-9));
    CHECK(get("measured.phi0_passed") == Approx(phi0).epsilon(1e-9));
    // and the lattice's porosities, squeezed and not, up to the part rows at the slabs' ends: a
    // slab end in a row moves the solid fraction by at most (pi/4 - pi/6) times half a row over
    // the slab's height
    CHECK(phi_c == Approx(1 - M_PI / 6 / squeeze).margin((M_PI / 4 - M_PI / 6) * 0.5 * squeeze * d / (top - d)));
    CHECK(phi0 == Approx(1 - M_PI / 6).margin((M_PI / 4 - M_PI / 6) * 0.5 * d / (lo - d)));
    CHECK(get("predicted.u_front_passed_phi_m_per_s") ==
          Approx(theory::front_speed(ref.u_sy0, get("measured.phi0_passed"), get("measured.phi_c_passed")))
              .epsilon(1e-12));
  };
  check_passed(s_mid, "mid", passed_top(csv_mid, 6));
  out.flush();
  check_passed(s, "front", passed_top(read_csv(rig.dir + "/front.csv"), 12));
  CHECK(num("front.measured.phi0_bulk") == Approx(1 - M_PI / 6).epsilon(1e-12));  // 24.5 whole rows
  // crossed: measured at the last window below the bulk's top, before the squeeze: the same
  // grains at the same porosity (no compaction counted after the crossing), so no Eq. 25 figure;
  // the re-pressurisation at 13 s (after the front drained the last row, 12.75 s) is not the
  // front: the fit, the crossing (the front at 85 % of the 0.275 m layer: 10.7 s, to a row) and
  // the episodes' ends are the first sweep's
  {
    auto get = [&](const std::string& k) { return std::get<double>(*s_crossed.get("crossed." + k)); };
    CHECK(get("measured.u_front_m_per_s") == Approx(u).epsilon(0.02));
    CHECK(get("measured.crossing_time_s") == Approx((0.85 * 0.275 - y0) / u).margin(g.dy() / u));
    const auto& cy = *s_crossed.get_vector("crossed.episodes.y_m");
    const auto& ce = *s_crossed.get_vector("crossed.episodes.end_s");
    for (std::size_t k = 1; k < cy.size(); ++k)
      if ((cy[k] - y0) / u < 12.5) CHECK(ce[k] == Approx((cy[k] - y0) / u).margin(0.06));
    CHECK(get("measured.passed_time_s") < 13.5);
    CHECK(get("measured.passed_top_m") <= H - 2 * d + 1e-12);
    // (the slab's top is where two rows touch, the cross-section vanishes: b0 to nanometres)
    CHECK(get("measured.phi0_passed") == Approx(get("measured.phi_c_passed")).epsilon(1e-7));
    CHECK(std::isnan(get("predicted.u_front_passed_phi_m_per_s")));
    CHECK(get("measured.initial_rate_per_s") == Approx(0.0).margin(1e-12));  // an unchanged layer
  }
  (void)csv_crossed;
  (void)csv_early;
  // 0.1 s: under two grains passed: no figure
  CHECK(std::isnan(std::get<double>(*s_early.get("early.measured.phi_c_passed"))));
  CHECK(std::isnan(std::get<double>(*s_early.get("early.predicted.u_front_passed_phi_m_per_s"))));
  INFO("u_front " << num("front.measured.u_front_m_per_s") << ", from u_sy "
                  << num("front.cross_check.u_front_from_usy_m_per_s") << ", from u_sx "
                  << num("front.cross_check.u_front_from_usx_m_per_s"));
  CHECK(num("front.measured.u_front_m_per_s") == Approx(u).epsilon(0.02));
  CHECK(num("front.measured.y0_m") == Approx(y0).margin(0.01));
  CHECK(num("front.cross_check.u_front_from_usy_m_per_s") == Approx(u).epsilon(0.05));
  CHECK(num("front.cross_check.u_front_from_usx_m_per_s") == Approx(u).epsilon(0.05));
  // episodes: the model's end (y - y0) / u for rows the front passed in the run; the bottom
  // row never reaches the threshold (dP'/dy = 0 at the wall halves its gradient): no episode
  const auto& ey = *s.get_vector("front.episodes.y_m");
  const auto& ee = *s.get_vector("front.episodes.end_s");
  const auto& es = *s.get_vector("front.episodes.start_s");
  REQUIRE(ee.size() == ey.size());
  CHECK(std::isnan(ee[0]));
  // the model's episode end with Eq. 25 at phi_c_passed: (y - y0) / u, row by row
  const auto& epp = *s.get_vector("front.episodes.model_end_passed_s");
  REQUIRE(epp.size() == ey.size());
  for (std::size_t k = 0; k < ey.size(); ++k)
    CHECK(epp[k] == Approx((ey[k] - num("front.measured.y0_m")) /
                           num("front.predicted.u_front_passed_phi_m_per_s")).epsilon(1e-12));
  for (std::size_t k = 1; k < ey.size(); ++k) {
    INFO("row at " << ey[k] << " m");
    CHECK(es[k] == Approx(0.025));  // pressurised from the first window
    const double model = (ey[k] - y0) / u;
    if (model < 11.4)
      CHECK(ee[k] == Approx(model).margin(0.06));  // the first window after the crossing
    else if (model > 11.9)
      CHECK(std::isnan(ee[k]));  // the front has not passed by the end (12 s)
  }
  // Eq. 27 profile at t = 6 s from the fitted front: equals the prescribed mean field, except in
  // the row that holds the front (the field's kink is inside it); tolerance 1 % of the largest
  // sigma0 (the noise of one window's row mean is ~0.1 %)
  CHECK(*s.get_vector("front.profiles.times_s") == std::vector<double>{2, 6});
  const auto& a = *s.get_vector("front.profiles.t1.measured_pa");
  const auto& b = *s.get_vector("front.profiles.t1.model_fit_pa");
  REQUIRE(a.size() == b.size());
  REQUIRE(a.size() == g.ny());
  // Eq. 27 with Eq. 25's front at phi_c_passed from the fitted y0: sigma0(max(y, y_f)) exactly
  const auto& mp = *s.get_vector("front.profiles.t1.model_passed_pa");
  REQUIRE(mp.size() == g.ny());
  const double yfp = std::clamp(num("front.measured.y0_m") + num("front.predicted.u_front_passed_phi_m_per_s") *
                                    num("front.profiles.t1.window_centre_s"), 0.0, ref.height);
  for (std::size_t k = 0; k < mp.size(); ++k)
    CHECK(mp[k] == Approx(ref.sigma0(std::max(g.yc(k), yfp))).margin(1e-9 * gs * H));
  const double yf6 = y0 + u * 6;
  for (std::size_t k = 0; k < a.size(); ++k)
    if (std::abs(g.yc(k) - yf6) > g.dy()) CHECK(a[k] == Approx(b[k]).margin(0.01 * gs * H));
}

TEST_CASE("probes: values at depth, and a centred running mean written in pieces", "[diagnostic][probes]") {
  // P' = G (H - y) (1 + t): the probes read G d (1 + t) at depth d (linear between row centres,
  // exact for a linear field); the centred mean over two periods of a linear signal is the
  // signal itself away from the ends. write() is called part way, as at progress lines: the
  // smoothed file must hold each sample once. Tolerance: round-off of the running sums.
  Rig rig("probes");
  rig.drive.omega = 2 * M_PI * 12;
  auto probes = make<Diagnostic>("probes", {{"depths", "0.05,0.15"}, {"smooth_cycles", "2"}});
  TimeSeries out(rig.dir + "/probes.csv");
  const auto c = rig.ctx("probes");
  probes->start(c, out);
  const FluidGrid& g = rig.fluid.g_;
  const double G = 5000, H = g.level();
  for (int k = 0; k <= 1000; ++k) {
    rig.w.time = 1e-3 * k;
    for (std::size_t iy = 0; iy < g.ny(); ++iy)
      for (std::size_t ix = 0; ix < g.nx(); ++ix)
        rig.fluid.p_[g.index(ix, iy)] = G * (H - g.yc(iy)) * (1 + rig.w.time);
    probes->execute(c, out);
    if (k == 400 || k == 401) probes->write(c);
  }
  probes->write(c);
  Summary s;
  probes->end(c, s);
  out.flush();
  const Csv raw = read_csv(rig.dir + "/probes.csv"), sm = read_csv(rig.dir + "/probes_smoothed.csv");
  REQUIRE(raw.rows.size() == 1001);
  REQUIRE(sm.rows.size() == 1001);
  for (std::size_t k = 0; k < raw.rows.size(); k += 50) {
    const double t = raw.rows[k][0];
    CHECK(sm.rows[k][0] == t);
    CHECK(raw.rows[k][raw.col("P_depth_0.05")] == Approx(G * 0.05 * (1 + t)).epsilon(1e-9));
    CHECK(raw.rows[k][raw.col("P_depth_0.15")] == Approx(G * 0.15 * (1 + t)).epsilon(1e-9));
    CHECK(raw.rows[k][raw.col("dPdy_depth_0.15")] == Approx(-G * (1 + t)).epsilon(1e-9));
    if (t > 0.1 && t < 0.9)
      CHECK(sm.rows[k][sm.col("P_depth_0.15")] == Approx(G * 0.15 * (1 + t)).epsilon(1e-9));
  }
  CHECK(s.get_vector("probes.sigma0_pa")->size() == 2);
}

TEST_CASE("snapshots: VTK PolyData, ImageData and .pvd series read back", "[diagnostic][snapshots][cli]") {
  // A short DPP run of the small layer with snapshots every 1 ms; the files are parsed back by
  // a minimal XML reader: the piece sizes, every array with the right name, component count and
  // number of values, and the collections listing every file with its time.
  const std::string dir = temp_dir("snapshots") + "/run";
  const std::string small = std::string(LIQUEFY_SOURCE_DIR) + "/tests/data/small-layer.ini";
  const Result r = cli("run " + small + " --quiet --out " + dir +
                       " --set fluid.plugin=dpp --set permeability.plugin=kozeny-carman"
                       " --set diagnostic.snap.plugin=snapshots --set diagnostic.snap.interval=0.001");
  INFO(r.out);
  REQUIRE(r.status == 0);
  const Packing pk = read_packing(std::string(LIQUEFY_SOURCE_DIR) + "/tests/data/small-packing.txt");
  const std::size_t grains = pk.rows.size();

  // every <DataArray ...>values</DataArray>: name -> (components, value count)
  auto arrays = [](const std::string& xml) {
    std::map<std::string, std::pair<int, std::size_t>> out;
    const std::regex re("<DataArray type=\"[A-Za-z0-9]+\" Name=\"([a-z_A-Z]+)\"(?: NumberOfComponents=\"([0-9])\")? "
                        "format=\"ascii\">([^<]*)</DataArray>");
    for (auto it = std::sregex_iterator(xml.begin(), xml.end(), re); it != std::sregex_iterator(); ++it) {
      std::stringstream ss((*it)[3].str());
      std::size_t n = 0;
      for (std::string v; ss >> v;) ++n;
      out[(*it)[1].str()] = {(*it)[2].matched ? std::stoi((*it)[2].str()) : 1, n};
    }
    return out;
  };
  const std::string pvd = slurp(dir + "/snapshots/grains.pvd");
  const std::regex ds("<DataSet timestep=\"([^\"]*)\" part=\"0\" file=\"([^\"]*)\"/>");
  std::vector<std::string> files;
  for (auto it = std::sregex_iterator(pvd.begin(), pvd.end(), ds); it != std::sregex_iterator(); ++it)
    files.push_back((*it)[2].str());
  REQUIRE(files.size() == 5);  // t = 0, 1, 2, 3, 4 ms
  for (const auto& f : files) {
    const std::string xml = slurp(dir + "/snapshots/" + f);
    CHECK_THAT(xml, Contains("<VTKFile type=\"PolyData\""));
    CHECK_THAT(xml, Contains("NumberOfPoints=\"" + std::to_string(grains) + "\""));
    CHECK_THAT(xml, Contains("</VTKFile>"));
    const auto a = arrays(xml);
    const std::map<std::string, int> expect{{"position", 3}, {"connectivity", 1}, {"offsets", 1},
                                            {"id", 1},       {"kind", 1},         {"radius", 1},
                                            {"velocity", 3}, {"omega", 1},        {"theta", 1},
                                            {"contact_force", 1}, {"normal_force", 1}};
    for (const auto& [name, comps] : expect) {
      INFO(f << " array " << name);
      REQUIRE(a.count(name) == 1);
      CHECK(a.at(name).first == comps);
      CHECK(a.at(name).second == grains * static_cast<std::size_t>(comps));
    }
  }
  const std::string gpvd = slurp(dir + "/snapshots/grid.pvd");
  std::vector<std::string> gfiles;
  for (auto it = std::sregex_iterator(gpvd.begin(), gpvd.end(), ds); it != std::sregex_iterator(); ++it)
    gfiles.push_back((*it)[2].str());
  REQUIRE(gfiles.size() == 5);
  const std::string vti = slurp(dir + "/snapshots/" + gfiles.back());
  std::smatch m;
  REQUIRE(std::regex_search(vti, m, std::regex("WholeExtent=\"0 ([0-9]+) 0 ([0-9]+) 0 0\"")));
  const std::size_t cells = std::stoul(m[1].str()) * std::stoul(m[2].str());
  const auto a = arrays(vti);
  for (const auto& [name, comps] : std::map<std::string, int>{{"P", 1}, {"phi", 1}, {"kappa", 1}, {"u_s", 3}}) {
    INFO("grid array " << name);
    REQUIRE(a.count(name) == 1);
    CHECK(a.at(name).second == cells * static_cast<std::size_t>(comps));
  }
}

TEST_CASE("bad diagnostic input is refused before the run starts", "[diagnostic][errors][cli]") {
  const std::string small = std::string(LIQUEFY_SOURCE_DIR) + "/tests/data/small-layer.ini";
  const std::string dpp = " --set fluid.plugin=dpp --set permeability.plugin=kozeny-carman";
  const std::string dir = temp_dir("diag-errors");
  SECTION("probe depth below the wall") {
    const Result r = cli("check " + small + dpp +
                         " --set diagnostic.p.plugin=probes --set diagnostic.p.depths=0.02,0.5");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("[diagnostic.p] depths = 0.02,0.5") && Contains("outside the layer"));
  }
  SECTION("probes without a pressure grid: an error when the scenario says unavailable = fail") {
    const Result r = cli("check " + small + " --set diagnostic.p.plugin=probes --set diagnostic.p.unavailable=fail");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("small-layer.ini: [diagnostic.p] probes needs a fluid model with a pressure grid"));
    const Result skip = cli("check " + small + " --set diagnostic.p.plugin=probes");  // default: skip
    CHECK(skip.status == 0);
    CHECK_THAT(skip.out, Contains("skipped         [diagnostic.p] probes needs a fluid model with a pressure grid"));
  }
  SECTION("malformed depths") {
    const Result r = cli("check " + small + dpp + " --set diagnostic.p.plugin=probes --set diagnostic.p.depths=0.07,abc");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("'abc' is not a number"));
  }
  SECTION("output interval shorter than the time step") {
    const Result r = cli("check " + small + " --set diagnostic.compaction.interval=1e-9");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("[diagnostic.compaction] interval = 1e-09") &&
                          Contains("shorter than the time step"));
  }
  // a regular file as a parent directory: unwritable for every user, root included
  const std::string blocker = dir + "/a-file";
  write_file(blocker, "not a directory\n");
  SECTION("unwritable run folder") {
    const Result r = cli("run " + small + " --quiet --out " + blocker + "/run");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("cannot create the run folder " + blocker + "/run"));
  }
  SECTION("a snapshot folder outside the run folder (absolute): refused, before the run folder exists") {
    const Result r = cli("run " + small + " --quiet --out " + dir + "/run" +
                         " --set diagnostic.s.plugin=snapshots --set diagnostic.s.folder=" + blocker + "/snaps");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("[diagnostic.s] folder = " + blocker + "/snaps") &&
                          Contains("an absolute path (outputs stay inside the run folder)"));
    CHECK_FALSE(fs::exists(dir + "/run"));
  }
  SECTION("a snapshot folder under one of the run folder's files: refused, before the run folder exists") {
    // resolved.ini is a file in the run folder: no folder can be made under it
    const Result r = cli("run " + small + " --quiet --out " + dir + "/run2" +
                         " --set diagnostic.s.plugin=snapshots --set diagnostic.s.folder=resolved.ini/x");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("[diagnostic.s] folder = resolved.ini/x") && Contains("is a file of the run folder"));
    CHECK_FALSE(fs::exists(dir + "/run2"));
  }
  SECTION("list options: trailing comma, non-finite values") {
    Result r = cli("check " + small + dpp + " --set diagnostic.p.plugin=probes --set diagnostic.p.depths=0.03,");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("[diagnostic.p] depths = 0.03,") && Contains("trailing comma"));
    r = cli("check " + small + dpp + " --set diagnostic.f.plugin=front --set diagnostic.f.profile_times=1,inf");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("'inf' is not a finite number"));
  }
  SECTION("snapshots with nothing to write; profiles window below its sampling interval") {
    Result r = cli("check " + small + " --set diagnostic.s.plugin=snapshots --set diagnostic.s.grains=false"
                   " --set diagnostic.s.fluid_grid=false");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("nothing to write"));
    r = cli("check " + small + " --set diagnostic.q.plugin=profiles --set diagnostic.q.window=1e-4"
            " --set diagnostic.q.interval=1e-3");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("[diagnostic.q] window = 0.0001") && Contains("shorter than the sampling interval"));
  }
  SECTION("front window shorter than the time step") {
    const Result r = cli("check " + small + dpp + " --set diagnostic.f.plugin=front --set diagnostic.f.window=1e-9");
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains("[diagnostic.f] window = 1e-09") && Contains("shorter than the time step"));
  }
}
