// Contact batch, second version: the two laws that use it (rolling resistance, tangential
// damping) against closed forms, and the contract every registered contact law must keep —
// generated over the registry, so a new law is tested by being registered.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <limits>

#include "liquefy/contact_models.hpp"
#include "liquefy/law_checks.hpp"
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;

namespace {

constexpr double kRho = 2640.0;

// A disc (radius r, density kRho, moment m r^2 / 2) on a fixed flat floor y = 0 under gravity,
// stepped with the law's forces and torques by semi-implicit Euler. The batch is filled the way
// the solid fills it: n points from the disc to the floor, t = (1, 0).
struct RollingDisc {
  const ContactLaw& law;
  double r, m, I, g = 9.81;
  double x = 0, y = 0, vx = 0, vy = 0, w = 0;
  ContactBatch b;
  std::vector<double> hist;
  RollingDisc(const ContactLaw& l, double radius) : law(l), r(radius) {
    m = kRho * M_PI * r * r * r * 4.0 / 3.0;  // spheres in a monolayer (World::add_grain)
    I = 0.4 * m * r * r;
    b.ensure_capacity(1, law.needs());
    hist.assign(static_cast<std::size_t>(law.history_size()), 0.0);
    b.hist = hist.data();
    b.stride = law.history_size();
  }
  void step(double dt) {
    const double overlap = r - y;
    double Fx = 0, Fy = -m * g, T = 0;
    if (overlap > 0) {
      b.set(0, 0, 1, 0, 0.0, -1.0, overlap, -vy, vx + w * r, m, r);
      if (law.needs().angular) {
        b.radius_i[0] = r;
        b.radius_j[0] = 1e9;
        b.omega_i[0] = w;
        b.omega_j[0] = 0;
        b.inv_inertia_i[0] = 1 / I;
        b.inv_inertia_j[0] = 0;
      }
      if (law.needs().torque) b.torque_i[0] = b.torque_j[0] = 0;
      b.n = 1;
      b.step.dt = dt;
      b.step.friction = law.friction();
      law.compute(b, 0, 1);
      Fx += b.ft[0];
      Fy += b.fn[0];
      T += r * b.ft[0] + (law.needs().torque ? b.torque_i[0] : 0.0);
    } else {
      std::fill(hist.begin(), hist.end(), 0.0);
    }
    vx += dt * Fx / m;
    vy += dt * Fy / m;
    w += dt * T / I;
    x += dt * vx;
    y += dt * vy;
  }
};

}  // namespace

TEST_CASE("rolling-resistance: a rolling disc decelerates at M_max / (m r + I / r) and stops "
          "after v0^2 / (2 a)",
          "[contact][physics][rolling]") {
  // World::add_grain gives grains the mass and moment of spheres (I = 2/5 m r^2), so the
  // deceleration is M_max / (m r + I / r) = mu_r g / 1.4 with M_max = mu_r r m g.
  const double mu_r = GENERATE(0.05, 0.2);
  auto law = make<ContactLaw>("rolling-resistance", {{"mu_r", num(mu_r)}});
  const double r = 0.002, v0 = 0.05;
  RollingDisc d(*law, r);
  d.y = r - d.m * d.g / 1e8;  // resting overlap
  d.vx = v0;
  d.w = -v0 / r;  // rolling without slip
  const double dt = 0.02 * std::sqrt(d.m / 1e8);
  const double a = mu_r * r * d.m * d.g / (d.m * r + d.I / r);
  const double t_stop = v0 / a;
  // The velocity at a quarter and at half the stopping time: the slope is the deceleration
  // (the rolling spring yields within ~1e-4 t_stop; the resting overlap's oscillation is
  // damped out within microseconds). Tolerance 0.5 %: the normal force oscillates around m g
  // by less than 1e-3 after the first ms.
  double t = 0, v_q = 0, v_h = 0;
  bool rolled_without_slip = true;
  while (t < 1.5 * t_stop) {
    d.step(dt);
    t += dt;
    if (v_q == 0 && t >= 0.25 * t_stop) v_q = d.vx;
    if (v_h == 0 && t >= 0.5 * t_stop) v_h = d.vx;
    if (t < 0.9 * t_stop && std::abs(d.vx + d.w * r) > 1e-3 * v0) rolled_without_slip = false;
  }
  const double a_measured = (v_q - v_h) / (0.25 * t_stop);
  INFO("mu_r = " << mu_r << ": a = " << a_measured << " (closed form " << a << "), stopped at x = "
                 << d.x << " (closed form " << v0 * v0 / (2 * a) << "), final v = " << d.vx);
  CHECK(rolled_without_slip);
  CHECK(a_measured == Approx(a).epsilon(5e-3));
  CHECK(d.x == Approx(v0 * v0 / (2 * a)).epsilon(5e-3));
  CHECK(std::abs(d.vx) < 1e-3 * v0);  // held by the elastic rolling spring
}

TEST_CASE("rolling-resistance: mu_r = 0 is the linear spring-dashpot law, bit for bit",
          "[contact][rolling]") {
  auto a = make<ContactLaw>("rolling-resistance", {{"mu_r", "0"}});
  auto b = make<ContactLaw>("linear-spring-dashpot");
  RollingDisc da(*a, 0.002), db(*b, 0.002);
  for (auto* d : {&da, &db}) {
    d->y = 0.002 - 1e-7;
    d->vx = 0.05;
  }
  for (int k = 0; k < 20000; ++k) {
    da.step(1e-7);
    db.step(1e-7);
  }
  CHECK(da.vx == db.vx);
  CHECK(da.w == db.w);
  CHECK(da.y == db.y);
}

TEST_CASE("linear-tangential-damping: normal restitution as the linear law, tangential "
          "restitution as the damped tangential oscillator",
          "[contact][physics]") {
  const double gamma_t = GENERATE(0.0, 5e4, 2e5);
  const double r = 0.004, kn = 1e8, ks = 2.64e8, gamma = 2.16e5, v = 0.1, vt0 = 0.02;
  DemRig rig("linear-tangential-damping",
             {{"gamma_t", num(gamma_t)}, {"mu", "1e6"}});  // no sliding until F_n ~ 0
  rig.w.width = 1.0;
  rig.w.gravity = 0;
  auto ia = rig.w.add_grain(GrainKind::Free, 0.3, 0.5, r, kRho);
  auto ib = rig.w.add_grain(GrainKind::Free, 0.3 + 2 * r + 1e-6, 0.5, r, kRho);
  rig.w.vx[ia] = 0.5 * v;
  rig.w.vx[ib] = -0.5 * v;
  rig.w.vy[ia] = 0.5 * vt0;  // n = +x from a to b, t = +y: v_t = (v_a - v_b).t = vt0
  rig.w.vy[ib] = -0.5 * vt0;
  const double m = rig.w.m[ia], I = 1.0 / rig.w.inv_I[ia];
  const double m_eff = 0.5 * m;
  const double tc = rig.law->collision_time(m_eff, 0.5 * r);
  rig.dt = tc / 4000;
  rig.setup();
  for (long k = 0; k < 3L * 4000; ++k) rig.step();
  const std::size_t a = rig.index(0), b = rig.index(1);
  const double e_n = (rig.w.vx[b] - rig.w.vx[a]) / v;
  const double vt1 = (rig.w.vy[a] - rig.w.vy[b]) + rig.w.omega[a] * r + rig.w.omega[b] * r;
  // The slip's oscillator: xi'' = -(ks/m_t) xi - gamma_t (m_eff/m_t) xi', 1/m_t = 1/m_eff + 2 r^2/I.
  const double inv_mt = 1 / m_eff + 2 * r * r / I;
  const double wt2 = ks * inv_mt, c = gamma_t * m_eff * inv_mt;
  const double wd = std::sqrt(wt2 - 0.25 * c * c);
  const double e_t = -std::exp(-0.5 * c * tc) * (std::cos(wd * tc) - 0.5 * c / wd * std::sin(wd * tc));
  // The linear law's clipped restitution (test_contact_collision.cpp's closed form).
  const double w0sq = kn / m_eff, an = gamma / 2, wn = std::sqrt(w0sq - an * an);
  const double th = std::atan2(gamma * wn, -(w0sq - gamma * gamma / 2));
  const double e_n_closed = -std::exp(-an * th / wn) * (std::cos(th) - an / wn * std::sin(th));
  INFO("gamma_t = " << gamma_t << ": e_n = " << e_n << " (" << e_n_closed << "), e_t = "
                    << -vt1 / vt0 << " (" << e_t << ")");
  // Tolerances: t_c resolved to 1/4000 (phase error wd dt ~ 1e-3 rad): 2e-3 absolute on e_t;
  // 1e-3 relative on e_n as test_contact_collision.
  CHECK(e_n == Approx(e_n_closed).epsilon(1e-3));
  CHECK(-vt1 / vt0 == Approx(e_t).margin(2e-3));
}

// The contract (liquefy/law_checks.hpp, also `liquefy verify NAME`) on every registered law.
TEST_CASE("every contact law keeps the batch contract", "[contact][registry]") {
  auto names = registry().names(Role::Contact);
  REQUIRE(names.size() >= 4);
  for (const auto& name : names) {
    auto law = make<ContactLaw>(name);
    for (const auto& c : check_contact_law(*law)) {
      INFO("law " << name << ": " << c.name << " (" << c.detail << ")");
      CHECK(c.passed);
    }
  }
}

TEST_CASE("every permeability law keeps the field contract", "[permeability][registry]") {
  auto names = registry().names(Role::Permeability);
  REQUIRE(names.size() >= 2);
  for (const auto& name : names) {
    auto law = make<PermeabilityLaw>(name);
    for (const auto& c : check_permeability_law(*law)) {
      INFO("law " << name << ": " << c.name << " (" << c.detail << ")");
      CHECK(c.passed);
    }
  }
}

// The checks can fail: a law that breaks each clause is caught by it.
namespace {
class BrokenLaw final : public ContactLaw {
 public:
  int history_size() const override { return 2; }
  void compute(ContactBatch& b, std::size_t begin, std::size_t end) const override {
    for (std::size_t c = begin; c < end; ++c) {
      b.fn[c] = 1e4 * b.overlap[c];
      b.ft[c] = 0.9 * b.fn[c];      // ignores step.friction
      b.hist[b.pair[c]] += 1.0;     // ignores the stride
    }
  }
  double collision_time(double, double) const override { return 1e-5; }
  double stiffness_time(double, double) const override { return 1e-6; }
  double friction() const override { return 0.5; }
};
class FallingPermeability final : public PermeabilityLaw {
 public:
  void evaluate(const double* phi, const double*, double* k, std::size_t n) const override {
    for (std::size_t c = 0; c < n; ++c) k[c] = 1e-10 * (1 - phi[c]);
  }
  double kappa0() const override { return 1e-10; }
  std::string describe() const override { return "falling"; }
};
bool failed(const std::vector<LawCheck>& checks, const std::string& what) {
  for (const auto& c : checks)
    if (c.name.find(what) != std::string::npos) return !c.passed;
  FAIL("no check named " << what);
  return false;
}
}  // namespace

TEST_CASE("the law checks catch a law that breaks the contract", "[contact][registry]") {
  BrokenLaw broken;
  auto checks = check_contact_law(broken);
  CHECK(failed(checks, "Coulomb"));
  CHECK(failed(checks, "step.friction = 0"));
  CHECK(failed(checks, "stride honoured"));
  CHECK(!failed(checks, "forces finite"));
  FallingPermeability falling;
  CHECK(failed(check_permeability_law(falling), "not falling"));
}

// contact_models.hpp computes the clip and the Coulomb cap without a branch (contact::select).
// The reference here is the branching form they replaced; the two must agree bit for bit
// (signed zeros and NaNs included) on sticking, sliding, exactly-at-the-limit, negative and
// non-finite normal forces and zero friction, or a run's bits would change with the build.
namespace {
double clip_branching(double kn, double gamma, double m, double ov, double vn) {
  double f = kn * ov + gamma * m * vn;
  f = std::max(f, 0.0);
  return f;
}
double coulomb_branching(double& xi, double vt, double dt, double ks, double inv_ks, double ct,
                         double mu, double fn) {
  xi += vt * dt;
  double t = -ks * xi - ct * vt;
  const double lim = mu * std::max(fn, 0.0);
  if (std::abs(t) > lim) {
    t = std::copysign(lim, t);
    xi = -(t + ct * vt) * inv_ks;
  }
  return t;
}
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
}  // namespace

TEST_CASE("contact_models: the branch-free clip and Coulomb cap equal the branching forms bit for bit",
          "[contact]") {
  CHECK(same_bits(contact::select(true, 1.5, -2.0), 1.5));
  CHECK(same_bits(contact::select(false, 1.5, -2.0), -2.0));
  CHECK(same_bits(contact::select(false, 1.0, -0.0), -0.0));
  CHECK(std::isnan(contact::select(true, std::numeric_limits<double>::quiet_NaN(), 0.0)));

  const double ks = 2.64e8, inv_ks = 1.0 / ks, dt = 2.66e-7;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double xis[] = {0.0, -0.0, 3e-9, -3e-9, 1e-6, -1e-6, 2e-5};
  const double vts[] = {0.0, -0.0, 1e-3, -1e-3, 0.2, -0.2, nan};
  const double fns[] = {0.0, -0.0, -5.0, 1e-3, 0.7, 40.0, nan, -nan};
  const double cts[] = {0.0, 3.0};
  const double mus[] = {0.0, 0.5};
  int sliding = 0, sticking = 0;
  for (double xi0 : xis)
    for (double vt : vts)
      for (double fn : fns)
        for (double ct : cts)
          for (double mu : mus) {
            double a = xi0, b = xi0;
            const double ta = contact::coulomb_spring(a, vt, dt, ks, inv_ks, ct, mu, fn);
            const double tb = coulomb_branching(b, vt, dt, ks, inv_ks, ct, mu, fn);
            INFO("xi0 " << xi0 << " vt " << vt << " fn " << fn << " ct " << ct << " mu " << mu);
            CHECK(same_bits(ta, tb));
            CHECK(same_bits(a, b));
            (same_bits(b, xi0 + vt * dt) ? sticking : sliding)++;
          }
  CHECK(sliding > 500);  // both outcomes are exercised (measured: about 860 slide, 140 stick
  CHECK(sticking > 100);  // among the finite cases)
  // exactly at the limit: |t| == lim sticks (the comparison is strict)
  {
    double a = 1e-6, b = 1e-6;
    const double t = -ks * (1e-6 + 0.0);
    CHECK(same_bits(contact::coulomb_spring(a, 0.0, dt, ks, inv_ks, 0.0, 1.0, std::abs(t)),
                    coulomb_branching(b, 0.0, dt, ks, inv_ks, 0.0, 1.0, std::abs(t))));
    CHECK(same_bits(a, 1e-6));
  }
  for (double ov : {-1e-4, -0.0, 0.0, 1e-6, nan})
    for (double vn : {-1.0, -0.0, 0.0, 0.3, nan}) {
      const double a = contact::linear_normal(1e8, 2.16e5, 1e-3, ov, vn, true);
      const double b = clip_branching(1e8, 2.16e5, 1e-3, ov, vn);
      INFO("ov " << ov << " vn " << vn);
      CHECK(same_bits(a, b));
    }
}
