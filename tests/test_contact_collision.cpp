// Two-grain head-on collisions against the closed forms of docs/model.md section 6 and each law's own
// solution of the same oscillator. Time step t_c / 2000: the contact start and end are resolved
// to one step each, so contact times carry a 0.1 % granularity; Verlet's O(dt^2) error on the
// velocities is ~1e-6. Tolerances: 0.2 % on t_c, 0.1 % on e.
#include <catch2/catch.hpp>
#include <cmath>

#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;

namespace {

constexpr double kRho = 2640.0;

struct Collision {
  double contact_time = 0;  // time with a non-zero normal force
  double restitution = 0;
  double momentum_error = 0;  // relative
  double m_eff = 0, r_eff = 0;
};

Collision collide(const std::string& law, const std::map<std::string, std::string>& kv, double r1,
                  double r2, double v, int steps_per_contact = 2000) {
  DemRig rig(law, kv);
  rig.w.width = 1.0;
  rig.w.gravity = 0;
  const double gap = 1e-5;
  auto a = rig.w.add_grain(GrainKind::Free, 0.3, 0.5, r1, kRho);
  auto b = rig.w.add_grain(GrainKind::Free, 0.3 + r1 + r2 + gap, 0.5, r2, kRho);
  rig.w.vx[a] = 0.5 * v;
  rig.w.vx[b] = -0.5 * v;
  const double m1 = rig.w.m[a], m2 = rig.w.m[b];
  Collision c;
  c.m_eff = m1 * m2 / (m1 + m2);
  c.r_eff = r1 * r2 / (r1 + r2);
  rig.dt = rig.law->collision_time(c.m_eff, c.r_eff) / steps_per_contact;
  const double p0 = m1 * rig.w.vx[a] + m2 * rig.w.vx[b];
  rig.setup();
  long active = 0;
  bool touched = false;
  for (long k = 0; k < 20L * steps_per_contact + static_cast<long>(gap / v / rig.dt); ++k) {
    rig.step();
    bool on = false;
    for (const auto& batch : rig.solid->contacts())
      for (std::size_t q = 0; q < batch.n; ++q) on = on || batch.fn[q] != 0.0;
    active += on;
    touched = touched || on;
    const std::size_t ia = rig.index(0), ib = rig.index(1);
    const double dist = rig.w.x[ib] - rig.w.x[ia];
    if (touched && !on && dist > r1 + r2 + gap) break;
  }
  const std::size_t ia = rig.index(0), ib = rig.index(1);
  c.contact_time = static_cast<double>(active) * rig.dt;
  c.restitution = (rig.w.vx[ib] - rig.w.vx[ia]) / v;
  c.momentum_error = std::abs(m1 * rig.w.vx[ia] + m2 * rig.w.vx[ib] - p0) / (c.m_eff * v);
  return c;
}

}  // namespace

TEST_CASE("linear spring-dashpot, unclipped: t_c and e match the damped oscillator",
          "[contact][physics]") {
  const double gamma = GENERATE(0.0, 5e4, 2.16e5, 4e5);
  const double r = 0.005, kn = 1e8;
  auto c = collide("linear-spring-dashpot",
                   {{"kn", "1e8"}, {"gamma", num(gamma)}, {"clip", "false"}}, r, r, 0.1);
  const double w0sq = kn / c.m_eff;
  const double tc = M_PI / std::sqrt(w0sq - gamma * gamma / 4);
  const double e = std::exp(-gamma * tc / 2);
  INFO("gamma = " << gamma << ", measured t_c = " << c.contact_time << ", e = " << c.restitution);
  CHECK(c.contact_time == Approx(tc).epsilon(2e-3));
  CHECK(c.restitution == Approx(e).epsilon(1e-3));
  CHECK(c.momentum_error < 1e-12);
  if (gamma == 2.16e5) CHECK(e == Approx(0.394).epsilon(5e-3));  // docs/model.md section 6: ~0.394 (Table I)
}

TEST_CASE("linear spring-dashpot, clipped: contact ends where the force vanishes",
          "[contact][physics]") {
  const double gamma = GENERATE(5e4, 2.16e5, 4e5);
  const double r = 0.005, kn = 1e8;
  auto c = collide("linear-spring-dashpot", {{"gamma", num(gamma)}}, r, r, 0.1);
  // delta(t) = v/wd e^{-a t} sin(wd t), a = gamma/2; force k delta + gamma m delta' = 0 at
  // sin(wd t)(w0^2 - gamma^2/2) = -gamma wd cos(wd t); e = -delta'(t_c)/v.
  const double w0sq = kn / c.m_eff, a = gamma / 2, wd = std::sqrt(w0sq - a * a);
  const double th = std::atan2(gamma * wd, -(w0sq - gamma * gamma / 2));  // root in (0, pi)
  const double tc = th / wd;
  const double e = -std::exp(-a * tc) * (std::cos(wd * tc) - a / wd * std::sin(wd * tc));
  INFO("gamma = " << gamma << ", measured t_c = " << c.contact_time << ", e = " << c.restitution);
  CHECK(c.contact_time == Approx(tc).epsilon(2e-3));
  CHECK(c.restitution == Approx(e).epsilon(1e-3));
  if (gamma == 2.16e5) CHECK(e == Approx(0.47).epsilon(0.02));  // docs/model.md section 6: ~0.47 clipped
}

TEST_CASE("Hertz, undamped: contact time matches Hertz's closed form, e = 1",
          "[contact][physics]") {
  const double v = GENERATE(0.05, 0.5, 2.0);
  const double r1 = 0.004, r2 = 0.006, E = 1e10, nu = 0.25;
  auto c = collide("hertz-mindlin", {{"restitution", "1"}, {"v_ref", num(v)}}, r1, r2, v);
  const double Es = E / (2 * (1 - nu * nu));
  // t_c = 2.8683 (m*^2 / (R* E*^2 v))^(1/5)  (Johnson, Contact Mechanics, §11.4)
  const double tc = 2.8683 * std::pow(c.m_eff * c.m_eff / (c.r_eff * Es * Es * v), 0.2);
  INFO("v = " << v << ", measured t_c = " << c.contact_time);
  CHECK(c.contact_time == Approx(tc).epsilon(2e-3));
  CHECK(c.restitution == Approx(1.0).epsilon(1e-4));
}

TEST_CASE("Hertz, damped: restitution matches an independent solution of the same ODE and does "
          "not depend on impact speed",
          "[contact][physics]") {
  const double e_set = GENERATE(0.3, 0.6, 0.9);
  const double r = 0.005, E = 1e10, nu = 0.25;
  const double Es = E / (2 * (1 - nu * nu));
  const double le = std::log(e_set), beta = -le / std::sqrt(le * le + M_PI * M_PI);
  std::vector<double> es;
  for (double v : {0.05, 0.5}) {
    auto c = collide("hertz-mindlin",
                     {{"restitution", num(e_set)}, {"v_ref", num(v)}}, r, r, v);
    // RK4 of m x'' = -F(x, x') with tiny steps, F as the law's documentation states.
    auto F = [&](double d, double dd) {
      if (d <= 0) return 0.0;
      const double a = std::sqrt(c.r_eff * d);
      return std::max(0.0, 4.0 / 3.0 * Es * a * d +
                               2 * std::sqrt(5.0 / 6.0) * beta * std::sqrt(2 * Es * a * c.m_eff) * dd);
    };
    double d = 0, dd = v, h = c.contact_time / 2e5;
    for (int k = 0; k < 4000000 && (d > 0 || k == 0); ++k) {
      auto acc = [&](double x, double xd) { return -F(x, xd) / c.m_eff; };
      double k1x = dd, k1v = acc(d, dd);
      double k2x = dd + 0.5 * h * k1v, k2v = acc(d + 0.5 * h * k1x, dd + 0.5 * h * k1v);
      double k3x = dd + 0.5 * h * k2v, k3v = acc(d + 0.5 * h * k2x, dd + 0.5 * h * k2v);
      double k4x = dd + h * k3v, k4v = acc(d + h * k3x, dd + h * k3v);
      d += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
      dd += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
      if (F(d, dd) == 0.0 && dd < 0) break;
    }
    const double e_ref = -dd / v;
    INFO("e_set = " << e_set << ", v = " << v << ", measured " << c.restitution << ", ODE " << e_ref);
    CHECK(c.restitution == Approx(e_ref).epsilon(1e-3));
    es.push_back(c.restitution);
  }
  // Tsuji's damping ~ delta^(1/4) makes e speed independent (to the clip's small effect).
  CHECK(es[0] == Approx(es[1]).epsilon(5e-3));
}

TEST_CASE("every contact law: momentum conserved, 0 < e <= 1, t_c near its own estimate",
          "[contact][registry]") {
  auto names = registry().names(Role::Contact);
  REQUIRE(names.size() >= 2);
  for (const auto& name : names) {
    auto c = collide(name, {}, 0.004, 0.006, 0.2);
    auto law = make<ContactLaw>(name);
    INFO("law " << name << ": t_c = " << c.contact_time << ", e = " << c.restitution);
    CHECK(c.momentum_error < 1e-12);
    CHECK(c.restitution > 0.0);
    CHECK(c.restitution <= 1.0 + 1e-9);
    // Estimates are for undamped or reference-speed contacts: within a factor of two.
    const double est = law->collision_time(c.m_eff, c.r_eff);
    CHECK(c.contact_time > 0.5 * est);
    CHECK(c.contact_time < 2.0 * est);
  }
}
