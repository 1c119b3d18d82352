// Time integration and contact bookkeeping of dem2d.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <thread>
#include <vector>

#include "support.hpp"
#include "thread_choice.hpp"

using namespace liquefy;
using namespace liquefy::test;

namespace {

// A frictionless, undamped little gas of grains bouncing on a row of wall grains under gravity.
// Total energy: kinetic (translation + rotation) + gravitational + elastic (k_n delta^2 / 2).
double energy_drift(double dt, double duration) {
  DemRig rig("linear-spring-dashpot", {{"gamma", "0"}, {"mu", "0"}, {"clip", "false"}});
  World& w = rig.w;
  w.width = 0.2;
  w.gravity = -9.81;
  for (int k = 0; k < 20; ++k) w.add_grain(GrainKind::Wall, 0.005 + 0.01 * k, 0.0, 0.005, 2640);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  for (int k = 0; k < 60; ++k) {  // 3 rows of 20, 1 mm gaps: collisions start at once
    auto i = w.add_grain(GrainKind::Free, 0.01 * (k % 20) + 0.005 + 0.002 * (k / 20),
                         0.0105 + 0.0095 * (k / 20), 0.0045, 2640);
    w.vx[i] = u(rng);
    w.vy[i] = u(rng);
  }
  rig.dt = dt;
  auto E = [&] {
    double e = 0;
    for (std::size_t i = 0; i < w.size(); ++i)
      if (w.kind[i] == GrainKind::Free)
        e += 0.5 * w.m[i] * (w.vx[i] * w.vx[i] + w.vy[i] * w.vy[i]) -
             w.m[i] * w.gravity * w.y[i] + 0.5 * w.omega[i] * w.omega[i] / w.inv_I[i];
    for (const auto& b : rig.solid->contacts())
      for (std::size_t c = 0; c < b.n; ++c) e += 0.5 * 1e8 * b.overlap[c] * b.overlap[c];
    return e;
  };
  rig.setup();
  const double e0 = E();
  double ke0 = 0;
  for (std::size_t i = 0; i < w.size(); ++i)
    ke0 += 0.5 * w.m[i] * (w.vx[i] * w.vx[i] + w.vy[i] * w.vy[i]);
  double worst = 0;
  const long n = std::lround(duration / dt);
  for (long k = 0; k < n; ++k) {
    rig.step();
    worst = std::max(worst, std::abs(E() - e0));
  }
  return worst / ke0;  // relative to the initial kinetic energy (the potential part is large)
}

}  // namespace

TEST_CASE("undamped system: energy error shrinks as dt^2", "[dem][physics]") {
  // Reference step: the paper's rule 0.1 sqrt(m_min / k_n) for these grains.
  const double m = sphere_volume(0.0045) * 2640;
  const double dt0 = 0.2 * std::sqrt(m / 1e8);
  const double T = 0.005;  // ~100 contact events; longer runs decorrelate (the gas is chaotic)
  const double e1 = energy_drift(dt0, T), e2 = energy_drift(dt0 / 2, T), e3 = energy_drift(dt0 / 4, T);
  const double p1 = std::log2(e1 / e2), p2 = std::log2(e2 / e3);
  INFO("max relative energy error: " << e1 << " " << e2 << " " << e3 << "; orders " << p1 << " " << p2);
  // Velocity Verlet is second order; collisions (a kink in the force) keep it second order in
  // the energy (measured 2.02 and 2.05 here). 1.8..2.3 allows for the finite number of contact
  // events sampled; at violent speeds (1 m/s) the chaotic gas makes single samples scatter.
  CHECK(p1 > 1.8);
  CHECK(p1 < 2.3);
  CHECK(p2 > 1.8);
  CHECK(p2 < 2.3);
  CHECK(e1 < 2e-3);
}

namespace {

// One grain, rotation locked (to isolate sliding from rolling), resting under gravity on a huge
// wall grain (locally flat), pushed sideways by a constant force f mu m g.
struct SlideResult {
  double velocity, displacement, accel, ft;
  std::size_t rebuilds;
};
SlideResult slide(const std::string& law, double f, double skin, double duration = 0.02) {
  DemRig rig(law, {}, {{"skin", num(skin)}});
  World& w = rig.w;
  w.width = 100.0;
  w.gravity = -9.81;
  const double R = 10.0, r = 0.005;
  w.add_grain(GrainKind::Wall, 50.0, -R, R, 2640);
  auto i = w.add_grain(GrainKind::Free, 50.0, r - 1e-7, r, 2640);
  w.inv_I[i] = 0;
  const double mu = rig.law->friction();
  const double m = w.m[i];
  rig.dt = 0.05 * rig.law->stiffness_time(m, r);
  rig.setup();
  // settle the normal contact first (no tangential load), with some damping
  w.viscous_damping = 200;
  for (int k = 0; k < 40000; ++k) rig.step();
  w.viscous_damping = 0;
  const std::size_t g = rig.index(1);
  w.fx_ext[g] = f * mu * m * 9.81;
  const double x0 = w.x[g];
  const long n = std::lround(duration / rig.dt);
  for (long k = 0; k < n; ++k) rig.step();
  const std::size_t g2 = rig.index(1);
  double ft = 0;
  for (const auto& b : rig.solid->contacts())
    for (std::size_t c = 0; c < b.n; ++c) ft = b.ft[c];
  return {w.vx[g2], w.x[g2] - x0, w.vx[g2] / duration, ft, rig.solid->stats().rebuilds};
}

}  // namespace

TEST_CASE("Coulomb threshold: sticks below mu F_n, slides above it", "[dem][physics]") {
  for (const auto& law : registry().names(Role::Contact)) {
    const double g = 9.81;
    auto l = make<ContactLaw>(law);
    const double mu = l->friction();
    SECTION("law " + law) {
      auto below = slide(law, 0.9, 1e-3);
      auto above = slide(law, 1.5, 1e-3);
      INFO(law << ": below v = " << below.velocity << " dx = " << below.displacement
               << "; above a = " << above.accel);
      // Sticking: only the elastic tangential deflection (micrometres), no drift.
      CHECK(std::abs(below.velocity) < 1e-4);
      CHECK(std::abs(below.displacement) < 1e-5);
      // Sliding: a = (f - 1) mu g once the spring saturates (within 2 %: the initial elastic
      // loading phase is a fraction of a millisecond out of 20 ms).
      CHECK(above.accel == Approx(0.5 * mu * g).epsilon(0.02));
    }
  }
}

TEST_CASE("list rebuilds keep the tangential history", "[dem][history]") {
  // A sticking grain under a sideways load (0.3 mu F_n: the undamped tangential spring swings
  // between 0 and 0.6 mu F_n, never slipping). With a skin of 1e-9 m the list is rebuilt every
  // step; the spring must survive each rebuild, so the tangential force matches the run with a
  // 1 mm skin (no rebuild) to round-off. A dropped history would reset it to zero.
  auto fixed = slide("linear-spring-dashpot", 0.3, 1e-3, 0.005);
  auto rebuilt = slide("linear-spring-dashpot", 0.3, 1e-9, 0.005);
  const double m = sphere_volume(0.005) * 2640, load = 0.3 * 0.5 * m * 9.81;
  INFO("rebuilds " << rebuilt.rebuilds << " vs " << fixed.rebuilds << ", ft " << rebuilt.ft
                   << " vs " << fixed.ft << ", load " << load);
  CHECK(rebuilt.rebuilds > 10000);
  CHECK(fixed.rebuilds < 5);
  CHECK(std::abs(fixed.ft) > 0.05 * load);
  CHECK(std::abs(fixed.ft) < 2.01 * load);
  CHECK(rebuilt.ft == Approx(fixed.ft).epsilon(1e-6));
  CHECK(std::abs(rebuilt.velocity) < 1e-3);
}

TEST_CASE("periodic crossing and rebuilds: same trajectory as without them", "[dem][history]") {
  // A sheared cluster drifting across x = 0 in contact with each other. Run A uses a huge skin
  // (one list, no rebuilds, no wrapping); run B a tiny skin (rebuilds, reorders and periodic
  // wraps nearly every step). Contacts and history must be carried exactly: the two runs agree
  // to round-off (1e-9 m after 4000 steps, far below the 1e-6 m overlaps).
  auto run = [](double skin) {
    DemRig rig("linear-spring-dashpot", {}, {{"skin", num(skin)}});
    World& w = rig.w;
    w.width = 0.3;
    w.gravity = 0;
    // a row of touching grains straddling x = 0 (periodic), pressed slightly, moving left,
    // spinning so that every contact slides and sticks in turn
    for (int k = 0; k < 6; ++k) {
      double x = std::fmod(0.3 + (k - 3) * 0.0099 + 0.004, 0.3);
      auto i = w.add_grain(GrainKind::Free, x, 0.1 + 0.0005 * (k % 2), 0.005, 2640);
      w.vx[i] = -0.5;
      w.vy[i] = 0.01 * (k % 2 ? 1 : -1);
      w.omega[i] = (k % 2 ? 30.0 : -20.0);
    }
    rig.dt = 2e-7;
    rig.setup();
    std::size_t max_contacts = 0;
    double hist_seen = 0;
    for (int k = 0; k < 4000; ++k) {
      rig.step();
      std::size_t n = 0;
      for (const auto& b : rig.solid->contacts()) {
        n += b.n;
        for (std::size_t c = 0; c < b.n; ++c) hist_seen = std::max(hist_seen, std::abs(b.ft[c]));
      }
      max_contacts = std::max(max_contacts, n);
    }
    std::vector<double> xs, ys;
    for (std::int64_t id = 0; id < 6; ++id) {
      auto i = rig.index(id);
      xs.push_back(std::fmod(std::fmod(w.x[i], 0.3) + 0.3, 0.3));
      ys.push_back(w.y[i]);
    }
    return std::tuple{xs, ys, rig.solid->stats().rebuilds, max_contacts, hist_seen};
  };
  auto [xa, ya, ra, ca, ha] = run(0.05);
  auto [xb, yb, rb, cb, hb] = run(1e-9);
  INFO("rebuilds A " << ra << ", B " << rb << "; contacts " << ca << " " << cb);
  CHECK(ra <= 2);
  CHECK(rb > 1000);
  CHECK(ca >= 3);
  CHECK(ha > 0);  // the tangential springs were loaded
  for (int k = 0; k < 6; ++k) {
    CHECK(xa[k] == Approx(xb[k]).margin(1e-9));
    CHECK(ya[k] == Approx(yb[k]).margin(1e-9));
  }
}

namespace {
// Every state value equal bit for bit (grain order included).
void check_same_state(const World& a, const World& b) {
  CHECK(a.id == b.id);
  CHECK(a.x == b.x);
  CHECK(a.y == b.y);
  CHECK(a.vx == b.vx);
  CHECK(a.vy == b.vy);
  CHECK(a.omega == b.omega);
  CHECK(a.theta == b.theta);
  CHECK(a.fx == b.fx);
  CHECK(a.fy == b.fy);
  CHECK(a.tq == b.tq);
}
}  // namespace

TEST_CASE("thread count is not physics: 1, 2 and 3 threads give the same bits", "[dem][threads]") {
  // A stack of 400 grains (two sizes) on a wall row, stirred for 3000 steps: contacts made
  // and broken, list rebuilds, sliding. Each grain's force is the same sum in the
  // same order whatever the thread count (dem2d's pull), so every state value must be equal bit
  // for bit — positions, velocities, spins, forces — for laws with and without torques, sorted
  // or not (the unsorted list takes the even slot split).
  auto run = [](const std::string& law, const std::map<std::string, std::string>& law_kv,
                const std::string& threads, const std::string& sort) {
    DemRig rig(law, law_kv, {{"threads", threads}, {"sort", sort}, {"skin", "2e-4"}});
    World& w = rig.w;
    w.width = 0.2;
    w.gravity = -9.81;
    for (int k = 0; k < 50; ++k) w.add_grain(GrainKind::Wall, 0.002 + 0.004 * k, 0.0, 0.002, 2640);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-0.1, 0.1);
    for (int k = 0; k < 400; ++k) {  // 8 stacked rings of 50 touching grains, every 7th larger
      const double r = k % 7 ? 0.002 : 0.00201;
      auto i = w.add_grain(GrainKind::Free, 0.004 * (k % 50) + 0.002, 0.004 * (1 + k / 50), r, 2640);
      w.vx[i] = u(rng);
      w.vy[i] = u(rng);
      w.omega[i] = 100 * u(rng);
    }
    rig.dt = 2e-6;  // soft contacts (k_n = 1e5 N/m: t_c ~ 1 ms) so that many touch at any time
    rig.setup();
    for (int k = 0; k < 3000; ++k) rig.step();
    std::size_t contacts = 0;
    for (const auto& b : rig.solid->contacts()) contacts += b.n;
    return std::tuple{w, rig.solid->stats().rebuilds, contacts};
  };
  for (const auto& [law, kv] : std::vector<std::pair<std::string, std::map<std::string, std::string>>>{
           {"linear-spring-dashpot", {{"kn", "1e5"}, {"ks", "2.64e5"}, {"gamma", "200"}}},
           {"rolling-resistance", {{"kn", "1e5"}, {"ks", "2.64e5"}, {"gamma", "200"}, {"mu_r", "0.1"}}}})
    for (const std::string sort : {"true", "false"}) {
      auto [w1, r1, c1] = run(law, kv, "1", sort);
      INFO(law << ", sort " << sort << ": " << r1 << " rebuilds, " << c1 << " contacts at the end");
      CHECK(r1 > 3);
      CHECK(c1 > 50);
      for (const std::string threads : {"2", "3"}) {
        auto [wt, rt, ct] = run(law, kv, threads, sort);
        INFO(threads << " threads");
        CHECK(rt == r1);
        CHECK(ct == c1);
        check_same_state(wt, w1);
      }
    }
}

TEST_CASE("[solid] threads: a number or auto, anything else refused by name", "[dem][threads]") {
  CHECK_NOTHROW(make<SolidModel>("dem2d", {{"threads", "auto"}}));
  CHECK_NOTHROW(make<SolidModel>("dem2d", {{"threads", "4"}}));
  for (const std::string bad : {"0", "-1", "2.5", "two", "", "257", "99999999999"})
    CHECK_THROWS_WITH(make<SolidModel>("dem2d", {{"threads", bad}}),
                      Catch::Contains("threads") && Catch::Contains("auto"));
}

TEST_CASE("threads = auto: switching between one thread and the team keeps the bits", "[dem][threads]") {
  // 2100 free grains: auto gives a team of two on a machine with two CPUs, and its timing trial
  // (steps 1024-2175, then every 50 000) runs one thread, then the team, then the faster: every
  // switch must leave the trajectory as one thread computes it.
  auto run = [](const std::string& threads) {
    DemRig rig("linear-spring-dashpot", {{"kn", "1e5"}, {"ks", "2.64e5"}, {"gamma", "200"}},
               {{"threads", threads}, {"skin", "2e-4"}});
    World& w = rig.w;
    w.width = 0.4;
    w.gravity = -9.81;
    for (int k = 0; k < 100; ++k) w.add_grain(GrainKind::Wall, 0.002 + 0.004 * k, 0.0, 0.002, 2640);
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(-0.1, 0.1);
    for (int k = 0; k < 2100; ++k) {
      auto i = w.add_grain(GrainKind::Free, 0.004 * (k % 100) + 0.002, 0.004 * (1 + k / 100),
                           k % 7 ? 0.002 : 0.00201, 2640);
      w.vx[i] = u(rng);
      w.vy[i] = u(rng);
    }
    rig.dt = 2e-6;
    rig.setup();
    for (int k = 0; k < 2300; ++k) rig.step();
    return w;
  };
  if (std::thread::hardware_concurrency() < 2)
    WARN("one CPU: auto makes no team here, so this test compares one thread with itself");
  check_same_state(run("auto"), run("1"));
}

namespace {

// Drives a ThreadChoice over `steps` steps on a made-up clock: a step costs cost(threads, step)
// seconds of the solid's time. Returns the thread count of each step and the total time.
struct Driven {
  std::vector<int> threads;
  double time = 0;
  long cut_short = 0;
};
template <class Cost>
Driven drive(ThreadChoice c, long steps, Cost cost) {
  Driven d;
  for (long k = 0; k < steps; ++k) {
    const int nt = c.before_step(d.time);
    d.threads.push_back(nt);
    d.time += cost(nt, k);
  }
  d.cut_short = c.trials_cut_short();
  return d;
}
long count(const std::vector<int>& v, long from, long to, int nt) {
  return std::count(v.begin() + from, v.begin() + to, nt);
}

}  // namespace

TEST_CASE("threads = auto: the schedule keeps the faster count and bounds a losing team's cost",
          "[dem][threads]") {
  using C = ThreadChoice;
  const long first = C::kFirstTrial, phase = C::kPhase, end = first + 2 * phase;
  REQUIRE(end == 2176);
  REQUIRE(C(2, true).settling_steps() == end);
  REQUIRE(C(1, true).settling_steps() == 0);

  SECTION("a team that pays is kept, after one thread, then the team, each for a whole phase") {
    auto d = drive(C(2, true), end + 1000, [](int nt, long) { return nt == 2 ? 0.6 : 1.0; });
    CHECK(count(d.threads, 0, first, 2) == first);                   // the team from the start
    CHECK(count(d.threads, first, first + phase, 1) == phase);       // one thread's phase
    CHECK(count(d.threads, first + phase, end, 2) == phase);         // the team's, whole
    CHECK(count(d.threads, end, end + 1000, 2) == 1000);             // kept
    CHECK(d.cut_short == 0);
  }
  SECTION("a team that does not pay by a little loses at the end of its phase") {
    auto d = drive(C(2, true), end + 1000, [](int nt, long) { return nt == 2 ? 1.05 : 1.0; });
    CHECK(count(d.threads, first + phase, end, 2) > phase - 40);  // (cut within its last steps)
    CHECK(d.cut_short == 1);
    CHECK(count(d.threads, end, end + 1000, 1) == 1000);
  }
  SECTION("a tie keeps one thread (the same speed for fewer cores)") {
    auto d = drive(C(2, true), end + 10, [](int, long) { return 1.0; });
    CHECK(d.cut_short == 0);
    CHECK(count(d.threads, first + phase, end, 2) == phase);
    CHECK(count(d.threads, end, end + 10, 1) == 10);
  }
  SECTION("a team settling slowly but faster once settled is kept (no cut while it settles)") {
    // settling at 1.5x one thread (480 of one thread's 576), then 0.9x
    auto d = drive(C(2, true), end + 100, [&](int nt, long k) {
      if (nt == 1) return 1.0;
      return k < first + phase + C::kSettle ? 1.5 : 0.9;
    });
    CHECK(d.cut_short == 0);
    CHECK(count(d.threads, end, end + 100, 2) == 100);
  }
  SECTION("a team ten times slower (threads waiting for busy cores) is cut short") {
    auto cost = [](int nt, long) { return nt == 2 ? 10.0 : 1.0; };
    auto d = drive(C(2, false), end + 1000, cost);
    CHECK(count(d.threads, 0, first, 1) == first);  // started on one thread: no slow start
    const long team_steps = count(d.threads, first, end, 2);
    CHECK(d.cut_short == 1);
    // its settling may take kSettleLimit x one thread's phase: 1152 of 5760 s for the whole phase
    CHECK(team_steps == static_cast<long>(C::kSettleLimit * phase / 10.0) + 1);
    CHECK(count(d.threads, end, end + 1000, 1) == 1000);
    // the cost beyond one thread's: the 116 team steps, at most kSettleLimit x one thread's
    // phase (and a step), where the whole team phase would have added 5 184 s
    CHECK(d.time - (end + 1000) <= C::kSettleLimit * phase + 10.0);
  }
  SECTION("a team cut in its timed steps, then retried 50 000 steps on, and kept when it pays") {
    // 1x while settling, 2x once timed until step 30 000, then 0.5x (the other run ended)
    auto d = drive(C(2, true), first + C::kRetrial + 2 * phase + 10, [&](int nt, long k) {
      if (nt == 1) return 1.0;
      return k < 30000 ? (k < first + phase + C::kSettle ? 1.0 : 2.0) : 0.5;
    });
    CHECK(d.cut_short == 1);
    const long timed = count(d.threads, first + phase + C::kSettle, end, 2);
    CHECK(timed == C::kTrial / 2 + 1);  // lost once it spent one thread's 256 steps' time
    CHECK(count(d.threads, end, first + C::kRetrial, 1) == first + C::kRetrial - end);
    const long retry = first + C::kRetrial;
    CHECK(count(d.threads, retry, retry + phase, 1) == phase);
    CHECK(count(d.threads, retry + 2 * phase, retry + 2 * phase + 10, 2) == 10);
  }
  SECTION("a team of one is never switched") {
    auto d = drive(C(1, true), end + 10, [](int, long) { return 1.0; });
    CHECK(count(d.threads, 0, end + 10, 1) == end + 10);
  }
}

TEST_CASE("threads = auto: the team starts only where the host leaves it free CPUs", "[dem][threads]") {
  CHECK(procs_running("cpu  1 2 3\nintr 5 6\nprocs_running 3\nprocs_blocked 0\n") == 3);
  CHECK(procs_running("procs_running 12") == 12);                 // the last line, no newline
  CHECK(procs_running("cpu 1\nprocs_blocked 0\n") == -1);        // missing
  CHECK(procs_running("procs_running \n") == -1);                 // malformed
  CHECK(procs_running("procs_running x1\n") == -1);
  CHECK(procs_running("xprocs_running 4\n") == -1);               // not at a line's start
  CHECK(procs_running("") == -1);
  CHECK(start_with_team(2, 1, 2));    // only the caller runs: both CPUs free
  CHECK(!start_with_team(2, 2, 2));   // one other run: one CPU left
  CHECK(!start_with_team(2, 3, 2));   // two matrix cells beside it
  CHECK(start_with_team(64, 40, 2));  // a big host, partly busy
  CHECK(start_with_team(2, -1, 2));   // unknown: free
}
