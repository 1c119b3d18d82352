// Pore-pressure numerics against closed forms (docs/model.md sections 2-6): Terzaghi consolidation,
// manufactured solutions (spatial order, temporal error against the CVODE tolerance),
// conservation, Darcy settling of a contact-free suspension, drained vs transient, and the
// grain <-> grid interpolation.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "liquefy/fluid_grid.hpp"
#include "liquefy/pressure.hpp"
#include "liquefy/simulation.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include <filesystem>
#include <spdlog/spdlog.h>
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;

namespace {

constexpr double kBeta = 4.5e-10, kEta = 1e-3, kKappa = 6.1e-11;

// Terzaghi: drained top, sealed base, uniform P0 at t = 0 over height H, c = kappa/(eta phi beta).
double terzaghi(double z, double t, double H, double c, double P0) {
  double p = 0;
  for (int m = 0; m < 400; ++m) {
    const double M = M_PI * (2 * m + 1) / 2;
    p += 2 * P0 / M * std::sin(M * z / H) * std::exp(-M * M * c * t / (H * H));
  }
  return p;
}

// A grid with no grains: phi = 1, uniform kappa.
struct Column {
  FluidGrid grid;
  std::vector<double> phi, kappa;
  Column(double H, double spacing, double width = 0.06)
      : grid(width, H, spacing, 0.01), phi(grid.size(), 1.0), kappa(grid.size(), kKappa) {}
};

double terzaghi_error(double spacing, double rtol, double t_frac, double* t_used = nullptr) {
  const double H = 0.28, P0 = 1000.0, c = kKappa / (kEta * kBeta);
  Column col(H, spacing);
  PressureDiffusion s(col.grid, kBeta, kEta, rtol, 1e-9 * P0, 100000);
  s.set_coefficients(col.phi, col.kappa);
  s.set_pressure(std::vector<double>(col.grid.size(), P0));
  const double T = t_frac * H * H / c;
  s.advance(0.0, T);
  if (t_used) *t_used = T;
  double worst = 0;
  for (std::size_t iy = 0; iy < col.grid.ny(); ++iy)
    for (std::size_t ix = 0; ix < col.grid.nx(); ++ix) {
      const double z = H - col.grid.yc(iy);
      worst = std::max(worst, std::abs(s.pressure()[col.grid.index(ix, iy)] - terzaghi(z, T, H, c, P0)));
    }
  return worst / P0;
}

}  // namespace

TEST_CASE("Terzaghi consolidation: pressure error below 1 % of P0 at several times", "[fluid][physics]") {
  // 1 cm cells (28 over the column; the scene's grid is 2 cm): the initial jump at the drained
  // top is the hardest part, and 1 % of P0 is reached from t = 0.02 H^2/c on.
  for (double f : {0.02, 0.1, 0.3, 1.0}) {
    const double err = terzaghi_error(0.01, 1e-8, f);
    INFO("t = " << f << " H^2/c: max error " << err << " P0");
    CHECK(err < 0.01);
  }
}

TEST_CASE("manufactured steady solution: second-order in space", "[fluid][physics]") {
  // P = P0 cos(pi y / 2H) (1 + cos(2 pi x / L) / 2) satisfies P(H) = 0, dP/dy(0) = 0 and
  // periodicity; its source S = div(kappa/eta grad P) is imposed and the drained solver (the
  // same operator as dpp) must recover P with an error falling as h^2.
  const double H = 0.28, L = 0.24, P0 = 500;
  std::vector<double> errs;
  for (double h : {0.04, 0.02, 0.01}) {
    FluidGrid g(L, H, h, 0.01);
    std::vector<double> kappa(g.size(), kKappa), S(g.size()), exact(g.size());
    const double a = M_PI / (2 * H), b = 2 * M_PI / L;
    for (std::size_t iy = 0; iy < g.ny(); ++iy)
      for (std::size_t ix = 0; ix < g.nx(); ++ix) {
        const double x = (static_cast<double>(ix) + 0.5) * g.dx(), y = g.yc(iy);
        const std::size_t k = g.index(ix, iy);
        exact[k] = P0 * std::cos(a * y) * (1 + 0.5 * std::cos(b * x));
        S[k] = -kKappa / kEta * P0 * std::cos(a * y) * (a * a * (1 + 0.5 * std::cos(b * x)) + 0.5 * b * b * std::cos(b * x));
      }
    DrainedPressure d(g, kEta, 0.0);
    d.set_permeability(kappa);
    d.solve(S);
    double e = 0;
    for (std::size_t k = 0; k < g.size(); ++k) e = std::max(e, std::abs(d.pressure()[k] - exact[k]));
    errs.push_back(e / P0);
  }
  const double p1 = std::log2(errs[0] / errs[1]), p2 = std::log2(errs[1] / errs[2]);
  INFO("errors " << errs[0] << " " << errs[1] << " " << errs[2] << "; orders " << p1 << " " << p2);
  CHECK(p1 > 1.8);
  CHECK(p2 > 1.8);
  CHECK(p1 < 2.3);
  CHECK(p2 < 2.3);
}

TEST_CASE("temporal error follows the CVODE tolerance", "[fluid][physics]") {
  // Same grid, same time; the reference is rtol = 1e-11. Tightening rtol by 100 must cut the
  // difference to the reference by at least 10 (BDF's error control is not exactly linear).
  const double H = 0.28, P0 = 1000.0, c = kKappa / (kEta * kBeta);
  auto run = [&](double rtol) {
    Column col(H, 0.02);
    PressureDiffusion s(col.grid, kBeta, kEta, rtol, 1e-12 * P0, 1000000);
    s.set_coefficients(col.phi, col.kappa);
    s.set_pressure(std::vector<double>(col.grid.size(), P0));
    s.advance(0.0, 0.1 * H * H / c);
    return s.pressure();
  };
  auto ref = run(1e-11);
  std::vector<double> e;
  for (double rtol : {1e-3, 1e-5, 1e-7}) {
    auto p = run(rtol);
    double m = 0;
    for (std::size_t k = 0; k < p.size(); ++k) m = std::max(m, std::abs(p[k] - ref[k]));
    e.push_back(m / P0);
  }
  INFO("errors at rtol 1e-3, 1e-5, 1e-7: " << e[0] << " " << e[1] << " " << e[2]);
  CHECK(e[1] < 0.1 * e[0]);
  CHECK(e[2] < 0.1 * e[1]);
  CHECK(e[0] < 1e-2);
}

TEST_CASE("coupled stepping: the run's coupling interval and tolerance against a tight reference",
          "[fluid][physics]") {
  // What a run does: the paper's grid (0.8 m x 0.28 m, 2 cm cells), a new source sample and new
  // coefficients at every coupling step of dt_c = 5.3 us (20 solid steps), rtol 1e-3 and atol
  // 1 Pa (the dpp defaults). The source is a band of compaction that rises and pulses
  // (period 5 ms: De = t_d / T = 0.05, faster than the paper's shaking, so the transient
  // matters), plus, as the grains give it, noise from sample to sample (uniform, as large as
  // the band); the porosity and the permeability change with it. The reference is the same
  // stepping at rtol 1e-9, atol 1e-6 Pa.
  const double H = 0.28, W = 0.8, dtc = 5.3e-6, T = 5e-3, S0 = 2e-3;
  const int n = 2000;  // two periods
  auto run = [&](double rtol, double atol, DiffusionStats* stats) {
    Column col(H, 0.02, W);
    PressureDiffusion s(col.grid, kBeta, kEta, rtol, atol, 100000);
    std::vector<double> S(col.grid.size());
    std::vector<std::vector<double>> out;
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> noise(-1, 1);
    for (int k = 0; k < n; ++k) {
      const double t1 = dtc * (k + 1), yf = 0.05 + 0.1 * t1 / (n * dtc);
      for (std::size_t iy = 0; iy < col.grid.ny(); ++iy)
        for (std::size_t ix = 0; ix < col.grid.nx(); ++ix) {
          const std::size_t q = col.grid.index(ix, iy);
          const double x = (static_cast<double>(ix) + 0.5) * col.grid.dx(), y = col.grid.yc(iy);
          const double band = std::exp(-std::pow((y - yf) / 0.03, 2));
          const double pulse = 1 + 0.5 * std::sin(2 * M_PI * t1 / T);
          S[q] = -S0 * band * pulse * (1 + 0.3 * std::cos(2 * M_PI * x / W)) + S0 * noise(rng);
          col.kappa[q] = kKappa * (1 + 0.2 * band * std::sin(2 * M_PI * t1 / T + y / H));
          col.phi[q] = 0.44 - 0.01 * band * t1 / (n * dtc);  // compacting where the band is
        }
      s.set_coefficients(col.phi, col.kappa);
      s.set_source(S);
      s.advance(dtc * k, t1);
      if ((k + 1) % 100 == 0) out.push_back(s.pressure());
    }
    if (stats) *stats = s.stats();
    return out;
  };
  DiffusionStats st;
  const auto p = run(1e-3, 1.0, &st);
  const auto ref = run(1e-9, 1e-6, nullptr);
  double worst = 0, scale = 0;
  for (std::size_t j = 0; j < ref.size(); ++j)
    for (std::size_t q = 0; q < ref[j].size(); ++q) {
      worst = std::max(worst, std::abs(p[j][q] - ref[j][q]));
      scale = std::max(scale, std::abs(ref[j][q]));
    }
  INFO("max difference " << worst << " Pa of max |P'| " << scale << " Pa; " << st.advances
       << " advances, " << st.steps << " steps, " << st.linear_setups << " factorisations, "
       << st.newton_iterations << " Newton iterations, " << st.newton_failures << " Newton failures");
  CHECK(scale > 100);  // the pressure the source builds (measured: 622 Pa)
  // Error: BDF at rtol 1e-3 keeps the global error within a few rtol of the peak (measured:
  // 0.31 %; 0.20 % with CVODE's default refactorisation, 0.3): 0.5 %, five rtol.
  CHECK(worst < 5e-3 * scale);
  // Work: the Newton matrix is refactorised when gamma has more than doubled (or every 20 steps,
  // or after a failure): measured 0.24 factorisations per advance here, 1.10 Newton iterations
  // per step. With CVODE's default each interval's shortened last step and its restoration cost
  // 1.5 per advance here (1.84 in the paper run; docs/performance.md), 1.23 iterations per step.
  CHECK(st.linear_setups < st.advances / 3);
  CHECK(st.linear_setups > 0);
  CHECK(st.newton_iterations >= st.steps);  // at least one per step: the counters count
  CHECK(st.newton_iterations < 2 * st.steps);
}

TEST_CASE("conservation: fluid leaving through the top equals the solid volume flux", "[fluid][physics]") {
  // Grains of a lattice all moving down at u over a resting wall: div u_s integrates to -u L d
  // (the discrete sum telescopes to the top face), so the drained pressure must push u L d of
  // fluid per second out
  // through the top face (discrete Darcy flux of the top row), to solver round-off.
  World w;
  w.width = 0.24;
  const double u = 1e-3, r = 0.005;
  for (int c = 0; c < 24; ++c) w.add_grain(GrainKind::Wall, 0.005 + 0.01 * c, 0.0, r, 2640);
  for (int row = 0; row < 10; ++row)
    for (int c = 0; c < 20; ++c) {
      auto i = w.add_grain(GrainKind::Free, 0.006 + 0.012 * c, 0.012 + 0.012 * row, r, 2640);
      w.vy[i] = -u;
    }
  FluidGrid g(w.width, 0.13, 0.02, 0.01);
  g.deposit(w);
  std::vector<double> div, kappa(g.size(), kKappa);
  g.divergence(div);
  DrainedPressure d(g, kEta, 0.0);
  d.set_permeability(kappa);
  d.solve(div);
  double source = 0, outflow = 0;
  const double depth = 0.01;  // the monolayer cell is one mean diameter thick
  for (std::size_t k = 0; k < g.size(); ++k) source += div[k] * g.dx() * g.dy() * depth;
  for (std::size_t ix = 0; ix < g.nx(); ++ix) {
    const std::size_t k = g.index(ix, g.ny() - 1);
    outflow += kKappa / kEta * d.pressure()[k] / (0.5 * g.dy()) * g.dx() * depth;  // q = -k/eta dP/dy
  }
  INFO("source " << source << " m^3/s, outflow " << outflow << " m^3/s");
  // Finite volumes telescope: the integral of div u_s is the top row's u_s (every top cell holds
  // grains moving at -u) times the top face, whatever the wall does to the bottom row.
  CHECK(outflow == Approx(-source).epsilon(1e-9));
  CHECK(-source == Approx(u * w.width * depth).epsilon(1e-12));
}

TEST_CASE("grain <-> grid interpolation conserves solid volume and momentum", "[fluid]") {
  // on the default grid (2 mean diameters: cloud-in-cell) and a finer one (1.5: the kernel keeps
  // its half-width of 2 mean diameters, up to 3 x 3 cells)
  for (double spacing : {0.02, 0.015}) {
  INFO("spacing " << spacing);
  World w;
  w.width = 0.3;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> ux(0, 0.3), uy(0.0, 0.2), uv(-1, 1), ur(0.004, 0.006);
  for (int i = 0; i < 300; ++i) {
    auto k = w.add_grain(GrainKind::Free, ux(rng), uy(rng), ur(rng), 2640);
    w.vx[k] = uv(rng);
    w.vy[k] = uv(rng);
  }
  FluidGrid g(w.width, 0.25, spacing, 0.01);
  CHECK(g.kernel_x() == Approx(spacing < 0.018 ? 0.02 : g.dx()));
  g.deposit(w);
  double V = 0, Mx = 0, My = 0;
  for (std::size_t i = 0; i < w.size(); ++i) {
    const double v = sphere_volume(w.r[i]);
    V += v; Mx += v * w.vx[i]; My += v * w.vy[i];
  }
  double Vg = 0, Mxg = 0, Myg = 0;
  for (std::size_t c = 0; c < g.size(); ++c) {
    Vg += g.solid_volume()[c];
    Mxg += g.solid_volume()[c] * g.usx()[c];
    Myg += g.solid_volume()[c] * g.usy()[c];
  }
  CHECK(Vg == Approx(V).epsilon(1e-13));
  CHECK(Mxg == Approx(Mx).epsilon(1e-12));
  CHECK(Myg == Approx(My).epsilon(1e-12));
  // back to the grains with the same weights (the transpose): sum V_i u~_i = sum V_i u_i
  double Mb = 0;
  for (std::size_t i = 0; i < w.size(); ++i) Mb += sphere_volume(w.r[i]) * g.interpolate(g.usx(), w.x[i], w.y[i]);
  CHECK(Mb == Approx(Mx).epsilon(1e-12));
  // The forces use the weights the deposit kept: -grad P' V / (1 - phi) with grad P' and phi
  // interpolated at each grain, bit for bit as interpolate() gives them.
  std::vector<double> gx(g.size()), gy(g.size());
  for (std::size_t c = 0; c < g.size(); ++c) {
    const double a = static_cast<double>(c);
    gx[c] = std::sin(0.3 * a);
    gy[c] = 1e3 * std::cos(0.7 * a);
  }
  g.apply_forces(w, gx, gy);
  std::size_t same = 0;
  for (std::size_t i = 0; i < w.size(); ++i) {
    const double f = sphere_volume(w.r[i]) / std::max(1.0 - g.interpolate(g.phi(), w.x[i], w.y[i]), 1e-3);
    same += w.fx_ext[i] == -g.interpolate(gx, w.x[i], w.y[i]) * f &&
            w.fy_ext[i] == -g.interpolate(gy, w.x[i], w.y[i]) * f;
  }
  CHECK(same == w.size());
  // A world stepped or grown since the deposit is refused, not given stale weights.
  ++w.step;
  CHECK_THROWS_WITH(g.apply_forces(w, gx, gy), Catch::Matchers::Contains("the last deposit saw 300 at step 0"));
  g.deposit(w);
  w.add_grain(GrainKind::Free, 0.1, 0.1, 0.005, 2640);
  CHECK_THROWS_WITH(g.apply_forces(w, gx, gy), Catch::Matchers::Contains("forces on 301 grains"));
}
}

TEST_CASE("drained vs transient: agree at De << 1, diverge as De -> 1", "[fluid][physics]") {
  // A source oscillating with period T in the lower half of the column; De = t_d / T.
  const double H = 0.28, c = kKappa / (kEta * kBeta), td = H * H / c;
  auto gap = [&](double De, SourceMode mode = SourceMode::Interpolate) {
    Column col(H, 0.02);
    std::vector<double> S(col.grid.size(), 0.0);
    PressureDiffusion s(col.grid, kBeta, kEta, 1e-8, 1e-9, 100000, mode);
    s.set_coefficients(col.phi, col.kappa);
    DrainedPressure d(col.grid, kEta, 0.0);
    d.set_permeability(col.kappa);
    const double T = td / De;
    const int n = 400;
    double worst = 0, scale = 0;
    for (int k = 0; k < n; ++k) {
      const double t0 = T * k / n, t1 = T * (k + 1) / n, tm = 0.5 * (t0 + t1);
      for (std::size_t iy = 0; iy < col.grid.ny(); ++iy)
        for (std::size_t ix = 0; ix < col.grid.nx(); ++ix)
          S[col.grid.index(ix, iy)] = col.grid.yc(iy) < H / 2 ? -1e-3 * std::sin(2 * M_PI * tm / T) : 0.0;
      s.set_source(S);
      s.advance(t0, t1);
      d.solve(S);
      if (k > n / 4)  // after the start-up transient
        for (std::size_t q = 0; q < S.size(); ++q) {
          worst = std::max(worst, std::abs(s.pressure()[q] - d.pressure()[q]));
          scale = std::max(scale, std::abs(d.pressure()[q]));
        }
    }
    return worst / scale;
  };
  const double small = gap(1e-3), large = gap(0.5);
  const double small_restart = gap(1e-3, SourceMode::Restart);
  INFO("relative difference at De = 1e-3: " << small << " (restart mode " << small_restart
                                             << "), at De = 0.5: " << large);
  CHECK(small < 0.02);
  CHECK(small_restart < 0.02);  // both ways of handling the coupling-step source agree
  CHECK(large > 0.2);
}

TEST_CASE("Darcy settling: a contact-free suspension settles at (kappa/eta)(1 - phi)(rho_s - rho_f) g",
          "[fluid][physics]") {
  // 24 x 15 grains (d = 8 mm, 2 mm gaps: no contact) over the wall, dpp with a uniform kappa.
  // Once the pressure gradient carries the grains' buoyant weight, the middle rows fall at the
  // Darcy speed. 5 %: discretisation of the boundary rows (measured: 1-2 %).
  DemRig rig("linear-spring-dashpot", {});
  World& w = rig.w;
  w.width = 0.24;
  w.gravity = -9.81;
  const double r = 0.004, rho_s = 2640, rho_f = 1000;
  for (int c = 0; c < 30; ++c) w.add_grain(GrainKind::Wall, 0.004 + 0.008 * c, 0.0, r, rho_s);
  for (int row = 0; row < 15; ++row)
    for (int c = 0; c < 24; ++c) w.add_grain(GrainKind::Free, 0.005 + 0.01 * c, 0.015 + 0.01 * row, r, rho_s);
  auto perm = make<PermeabilityLaw>("constant-kappa", {{"kappa", "6.1e-11"}});
  auto fluid = make<FluidModel>("dpp", {{"level", "0.16"}, {"spacing", "0.02"}});
  fluid->setup(w, perm.get());
  fluid->update(w, 0, 0);
  rig.dt = 2.66e-7;
  const int every = 10;
  rig.setup(fluid.get(), every);
  // 0.6 ms: > 4 diffusion times t_d = 1.3e-4 s and > 10 Darcy relaxation times 5.4e-5 s.
  // Free grains have no restoring force towards the mean speed: a 0.3 % imbalance between the
  // bottom row (next to the wall, where the source sits) and the middle slowly accelerates the
  // middle (+5 % per 3 ms) until the lattice compacts, so the speed is read once settled.
  const long n = std::lround(6e-4 / rig.dt);
  for (long k = 0; k < n; ++k) rig.step();
  double v = 0;
  int m = 0;
  for (std::size_t i = 0; i < w.size(); ++i)
    if (w.kind[i] == GrainKind::Free && w.y[i] > 0.05 && w.y[i] < 0.11) {
      v += w.vy[i];
      ++m;
    }
  v /= m;
  // porosity of the middle cells: 4 grains of d = 8 mm per 2 x 2 cm cell, one mean diameter deep
  const double phi = 1 - 4 * sphere_volume(r) / (0.02 * 0.02 * 2 * r);
  const double expected = -6.1e-11 / 1e-3 * (1 - phi) * (rho_s - rho_f) * 9.81;
  std::size_t contacts = 0;
  for (const auto& b : rig.solid->contacts()) contacts += b.n;
  INFO("mean settling velocity " << v << " m/s, Darcy " << expected << " m/s, phi " << phi);
  CHECK(contacts == 0);
  CHECK(v == Approx(expected).epsilon(0.05));
}

namespace {

// A small DPP scene from the committed test packing, built through the scenario machinery.
std::string fluid_scenario(const std::string& extra) {
  std::string dir = temp_dir("fluidsc");
  std::string f = dir + "/s.ini";
  write_file(f, "extends = " + std::string(LIQUEFY_SOURCE_DIR) + "/tests/data/small-layer.ini\n" +
                    "[fluid]\nplugin = dpp\n[permeability]\nplugin = kozeny-carman\n" + extra);
  return f;
}

std::string check_output(const std::string& scenario, const std::vector<std::string>& sets = {}) {
  RawScenario raw = load_scenario(scenario);
  apply_overrides(raw, sets);
  ResolvedScenario r = resolve_scenario(raw, registry());
  Simulation sim(r, registry(), std::make_shared<spdlog::logger>("t"));
  return sim.check_report();
}

}  // namespace

TEST_CASE("check prints the fluid's derived figures and warns where models break down",
          "[fluid][cli]") {
  using Catch::Matchers::Contains;
  auto f = fluid_scenario("");
  auto out = check_output(f);
  for (const char* s : {"D ", "t_d", "De", "stability", "u_sy", "u_front", "front crosses"})
    CHECK_THAT(out, Contains(s));
  // drained past its measured validity (De <= 0.0105, docs/speed-accuracy.md section 4): a
  // fluid 1000 x more compressible (t_d, De x 1000)
  auto warn = check_output(f, {"fluid.plugin=drained", "fluid.beta=4.5e-7"});
  CHECK_THAT(warn, Contains("past the drained model's measured validity (De <= 0.0105") && Contains("use dpp"));
  // the advice: dpp where drained would serve, and where it would not
  CHECK_THAT(check_output(f, {"fluid.plugin=dpp"}), Contains("advice        drained would serve at this De"));
  CHECK_THAT(check_output(f, {"fluid.plugin=dpp", "fluid.beta=4.5e-7"}), Contains("advice        dpp is needed at this De"));
  // the bed surface rule where it was measured unstable (issue 28: kappa(phi0) <= 3.6e-11 m^2 on
  // the paper layer), not where it was measured valid, nor under the legacy rule
  CHECK_THAT(check_output(f, {"permeability.kappa0=3e-11", "fluid.every=1"}),
             Contains("WARNING       surface = bed at kappa(phi0)") && Contains("docs/model.md, section 3"));
  CHECK_THAT(check_output(f, {"permeability.kappa0=3e-11", "fluid.every=1", "fluid.surface=cell-average"}),
             !Contains("surface = bed at kappa"));
  CHECK_THAT(check_output(f, {"permeability.kappa0=3e-10"}), !Contains("surface = bed at kappa"));
  // a coupling interval beyond the grains' Darcy relaxation time is refused
  CHECK_THROWS_WITH(check_output(f, {"fluid.every=2000"}),
                    Contains("exceeds the grains' Darcy relaxation time") &&
                        Contains("lower [fluid] every"));
}

TEST_CASE("fluid bad input: clear errors naming the cause", "[fluid][errors]") {
  using Catch::Matchers::Contains;
  auto run = [](const std::string& scenario, const std::vector<std::string>& sets) {
    RunRequest req;
    req.scenario = scenario;
    req.sets = sets;
    req.out = temp_dir("fluidbad") + "/out";
    req.quiet = true;
    req.force = true;
    return run_scenario(req, registry());
  };
  auto f = fluid_scenario("");
  CHECK_THROWS_WITH(run(f, {"fluid.level=0.003", "run.duration=1e-5"}),
                    Contains("[fluid] level = 0.003") && Contains("below the grains' base"));
  CHECK_THROWS_WITH(run(f, {"fluid.spacing=0.005", "run.duration=1e-5"}),
                    Contains("[fluid] spacing = 0.005") && Contains("smaller than a grain"));
  CHECK_THROWS_WITH(check_output(f, {"permeability.alpha=-1"}),
                    Contains("[permeability] alpha = -1") && Contains("expected a value > 0"));
  CHECK_THROWS_WITH(check_output(f, {"permeability.alpha=1e-5", "permeability.kappa0=1e-11"}),
                    Contains("[permeability] alpha = 1e-05: give kappa0 or alpha, not both"));
  // a solver failure names the time and the cell; the outputs up to then are kept
  auto dir = temp_dir("cvfail");
  RunRequest req;
  req.scenario = f;
  req.sets = {"fluid.max_steps=1", "fluid.rtol=1e-12", "fluid.atol=1e-12", "run.duration=1e-4"};
  req.out = dir + "/out";
  req.quiet = true;
  CHECK_THROWS_WITH(run_scenario(req, registry()),
                    Contains("CVODE") && Contains("at t = ") && Contains("cell (") &&
                        Contains("outputs up to then kept"));
  CHECK(std::filesystem::exists(dir + "/out/summary.json"));
  CHECK(std::filesystem::exists(dir + "/out/compaction.csv"));
}

TEST_CASE("hpp, dpp and drained swap by one key; at De << 1 dpp and drained agree",
          "[fluid][swap]") {
  // The small layer shaken for 2 ms under each fluid model: all run, and the two pressure
  // models give the same layer (porosity within 1e-4 after 2 ms: De ~ 1e-3 here).
  std::map<std::string, double> phi;
  for (const char* model : {"hpp", "dpp", "drained"}) {
    RunRequest req;
    req.scenario = fluid_scenario("");
    req.sets = {std::string("fluid.plugin=") + model, "run.duration=0.002"};
    req.out = temp_dir(std::string("swapf-") + model) + "/out";
    req.quiet = true;
    Summary s = run_scenario(req, registry());
    REQUIRE(s.get("compaction.phi_final"));
    phi[model] = std::get<double>(*s.get("compaction.phi_final"));
    CHECK(std::get<std::string>(*s.get("plugins.fluid")) == model);
  }
  CHECK(phi["dpp"] == Approx(phi["drained"]).margin(1e-4));
}

