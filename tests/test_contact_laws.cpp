// Contact batch, second version: the two laws that use it (rolling resistance, tangential
// damping) against closed forms, and the contract every registered contact law must keep —
// generated over the registry, so a new law is tested by being registered.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <random>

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

TEST_CASE("every contact law keeps the batch contract", "[contact][registry]") {
  auto names = registry().names(Role::Contact);
  REQUIRE(names.size() >= 4);
  for (const auto& name : names) {
    auto law = make<ContactLaw>(name);
    const int stride = law->history_size();
    const ContactNeeds needs = law->needs();
    INFO("law " << name << " (history " << stride << ")");
    REQUIRE(stride >= 0);
    constexpr std::size_t N = 9;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    ContactBatch b;
    b.ensure_capacity(N, needs);
    const double r = 0.004, m = kRho * 4.0 / 3.0 * M_PI * r * r * r;
    for (std::size_t c = 0; c < N; ++c) {
      const double ang = M_PI * u(rng);
      b.set(c, static_cast<std::uint32_t>(c), static_cast<std::uint32_t>(c + N),
            static_cast<std::uint32_t>(3 * c + 1), std::cos(ang), std::sin(ang),
            1e-6 * (1.5 + u(rng)), 0.05 * u(rng), 0.05 * u(rng), 0.5 * m, 0.5 * r);
      if (needs.angular) {
        b.radius_i[c] = b.radius_j[c] = r;
        b.omega_i[c] = 20 * u(rng);
        b.omega_j[c] = 20 * u(rng);
        b.inv_inertia_i[c] = b.inv_inertia_j[c] = 1 / (0.4 * m * r * r);
      }
    }
    b.n = N;
    b.stride = stride;
    b.step.dt = 0.05 * law->stiffness_time(0.5 * m, 0.5 * r);
    // History: slots 3c + 1 are the batch's; every other slot holds NaN and must stay NaN.
    std::vector<double> hist((3 * N + 2) * static_cast<std::size_t>(stride),
                             std::numeric_limits<double>::quiet_NaN());
    for (std::size_t c = 0; c < N; ++c)
      for (int h = 0; h < stride; ++h) hist[(3 * c + 1) * stride + h] = 0.0;
    auto run = [&](ContactBatch batch, std::vector<double> h, double friction,
                   std::vector<std::pair<std::size_t, std::size_t>> ranges, int steps) {
      batch.hist = h.data();
      batch.step.friction = friction;
      for (int s = 0; s < steps; ++s) {
        if (needs.torque) {
          std::fill(batch.torque_i.begin(), batch.torque_i.end(), 0.0);
          std::fill(batch.torque_j.begin(), batch.torque_j.end(), 0.0);
        }
        for (auto [b0, b1] : ranges) law->compute(batch, b0, b1);
      }
      return std::make_pair(batch, h);
    };
    const double mu = law->friction();
    auto [whole, hw] = run(b, hist, mu, {{0, N}}, 5);
    auto [split, hs] = run(b, hist, mu, {{0, 4}, {4, N}}, 5);
    for (std::size_t c = 0; c < N; ++c) {
      INFO("contact " << c);
      CHECK(std::isfinite(whole.fn[c]));
      CHECK(std::isfinite(whole.ft[c]));
      CHECK(whole.fn[c] >= 0.0);  // the batch's pairs overlap: never attractive here
      // Coulomb: the tangential force never exceeds the step's coefficient times F_n.
      CHECK(std::abs(whole.ft[c]) <= mu * whole.fn[c] * (1 + 1e-12) + 1e-300);
      // Disjoint ranges give the same numbers as one call (threads may split a batch).
      CHECK(split.fn[c] == whole.fn[c]);
      CHECK(split.ft[c] == whole.ft[c]);
      if (needs.torque) {
        CHECK(std::isfinite(whole.torque_i[c]));
        CHECK(split.torque_i[c] == whole.torque_i[c]);
      }
    }
    // History lives at history(c) only: the stride is honoured, nothing else is touched.
    for (std::size_t k = 0; k < hw.size(); ++k) {
      const std::size_t slot = k / static_cast<std::size_t>(stride);
      const bool own = slot % 3 == 1 && slot / 3 < N;
      if (!own) CHECK(std::isnan(hw[k]));
      if (own) CHECK(hw[k] == hs[k]);
    }
    // The step's Coulomb coefficient is the law's only friction: 0 (friction_scale = 0 in a
    // preparation stage) leaves no tangential force.
    auto [frictionless, hf] = run(b, hist, 0.0, {{0, N}}, 5);
    for (std::size_t c = 0; c < N; ++c) CHECK(frictionless.ft[c] == 0.0);
    (void)hf;
    (void)hs;
  }
}

TEST_CASE("every permeability law: positive, finite, one call per field equals one per cell, "
          "not falling with porosity",
          "[permeability][registry]") {
  auto names = registry().names(Role::Permeability);
  REQUIRE(names.size() >= 2);
  for (const auto& name : names) {
    auto law = make<PermeabilityLaw>(name);
    INFO("law " << name << ": " << law->describe());
    CHECK(!law->describe().empty());
    CHECK(law->kappa0() > 0);
    CHECK(std::isfinite(law->kappa0()));
    std::vector<double> phi, r2;
    for (double p = 0.30; p <= 0.70001; p += 0.02)
      for (double rr : {0.5e-3, 1e-3, 2e-3}) {
        phi.push_back(p);
        r2.push_back(rr * rr);
      }
    std::vector<double> k(phi.size());
    law->evaluate(phi.data(), r2.data(), k.data(), phi.size());
    for (std::size_t c = 0; c < phi.size(); ++c) {
      INFO("phi = " << phi[c] << ", r2 = " << r2[c]);
      CHECK(k[c] > 0);
      CHECK(std::isfinite(k[c]));
      CHECK(law->at(phi[c], r2[c]) == k[c]);
      if (c >= 3) CHECK(k[c] >= k[c - 3]);  // same r2, porosity 0.02 higher
    }
  }
}
