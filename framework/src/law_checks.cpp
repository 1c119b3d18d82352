#include "liquefy/law_checks.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <sstream>

namespace liquefy {
namespace {

constexpr double kRho = 2640.0;  // only sets the scale of the masses the checks use

struct Recorder {
  std::vector<LawCheck> out;
  void add(const std::string& name, bool ok, const std::string& detail = {}) {
    out.push_back({name, ok, detail});
  }
};

std::string str(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

// N overlapping pairs of 4 mm grains with random normals and velocities; history slots 3c + 1
// (the others hold a sentinel and must keep it).
constexpr double kSentinel = -7.25;
struct BatchRig {
  static constexpr std::size_t N = 9;
  ContactBatch b;
  std::vector<double> hist;
  int stride;
  BatchRig(const ContactLaw& law) : stride(law.history_size()) {
    const ContactNeeds needs = law.needs();
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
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
    b.step.dt = 0.05 * law.stiffness_time(0.5 * m, 0.5 * r);
    hist.assign((3 * N + 2) * static_cast<std::size_t>(std::max(stride, 0)), kSentinel);
    for (std::size_t c = 0; c < N; ++c)
      for (int h = 0; h < stride; ++h) hist[(3 * c + 1) * stride + h] = 0.0;
  }
  // Five steps of the law on a copy, with the given Coulomb coefficient and call ranges.
  std::pair<ContactBatch, std::vector<double>> run(
      const ContactLaw& law, double friction,
      const std::vector<std::pair<std::size_t, std::size_t>>& ranges) const {
    ContactBatch batch = b;
    std::vector<double> h = hist;
    batch.hist = h.data();
    batch.step.friction = friction;
    for (int s = 0; s < 5; ++s) {
      if (law.needs().torque) {
        std::fill(batch.torque_i.begin(), batch.torque_i.end(), 0.0);
        std::fill(batch.torque_j.begin(), batch.torque_j.end(), 0.0);
      }
      for (auto [b0, b1] : ranges) law.compute(batch, b0, b1);
    }
    return {batch, h};
  }
};

// Two equal grains meeting head on at 0.2 m/s, stepped at collision_time / 400 with the law's
// normal force alone (no solid): the measured contact time and restitution.
void collision(const ContactLaw& law, Recorder& rec) {
  const double r = 0.004, m = kRho * 4.0 / 3.0 * M_PI * r * r * r, m_eff = 0.5 * m;
  const double tc = law.collision_time(m_eff, 0.5 * r);
  if (!(tc > 0) || !std::isfinite(tc)) {
    rec.add("collision_time() > 0 and finite", false, "collision_time = " + str(tc));
    return;
  }
  rec.add("collision_time() > 0 and finite", true, str(tc) + " s");
  const double ts = law.stiffness_time(m_eff, 0.5 * r);
  rec.add("stiffness_time() > 0 and finite", ts > 0 && std::isfinite(ts), str(ts) + " s");
  ContactBatch b;
  b.ensure_capacity(1, law.needs());
  std::vector<double> hist(static_cast<std::size_t>(std::max(law.history_size(), 1)), 0.0);
  b.hist = hist.data();
  b.stride = law.history_size();
  b.n = 1;
  const double dt = tc / 400, v = 0.2;
  b.step.dt = dt;
  b.step.friction = law.friction();
  double gap = 0, vrel = v;  // overlap and its rate
  long active = 0;
  for (long k = 0; k < 40 * 400; ++k) {
    if (gap <= 0 && k > 0) break;
    b.set(0, 0, 1, 0, 1.0, 0.0, gap > 0 ? gap : 0.0, vrel, 0.0, m_eff, 0.5 * r);
    if (law.needs().angular) {
      b.radius_i[0] = b.radius_j[0] = r;
      b.omega_i[0] = b.omega_j[0] = 0;
      b.inv_inertia_i[0] = b.inv_inertia_j[0] = 1 / (0.4 * m * r * r);
    }
    double f = 0;
    if (gap > 0) {
      law.compute(b, 0, 1);
      f = b.fn[0];
    }
    if (f != 0.0) ++active;
    vrel -= dt * f / m_eff;
    gap += dt * vrel;
  }
  const double e = -vrel / v, t = static_cast<double>(active) * dt;
  rec.add("head-on collision: 0 < e <= 1", e > 0 && e <= 1 + 1e-9, "e = " + str(e));
  rec.add("head-on collision: contact time within a factor 2 of collision_time()",
          t > 0.5 * tc && t < 2 * tc, "measured " + str(t) + " s, collision_time " + str(tc) + " s");
}

}  // namespace

std::vector<LawCheck> check_contact_law(const ContactLaw& law) {
  Recorder rec;
  const int stride = law.history_size();
  rec.add("history_size() >= 0", stride >= 0, std::to_string(stride));
  if (stride < 0) return rec.out;
  const double mu = law.friction();
  rec.add("friction() >= 0 and finite", mu >= 0 && std::isfinite(mu), str(mu));
  BatchRig rig(law);
  constexpr std::size_t N = BatchRig::N;
  auto [whole, hw] = rig.run(law, mu, {{0, N}});
  auto [split, hs] = rig.run(law, mu, {{0, 4}, {4, N}});
  auto [frictionless, hf] = rig.run(law, 0.0, {{0, N}});
  bool finite = true, repulsive = true, coulomb = true, same = true, zero_ft = true, torques = true;
  std::ostringstream why;
  for (std::size_t c = 0; c < N; ++c) {
    finite = finite && std::isfinite(whole.fn[c]) && std::isfinite(whole.ft[c]);
    repulsive = repulsive && whole.fn[c] >= 0.0;
    if (!(std::abs(whole.ft[c]) <= mu * whole.fn[c] * (1 + 1e-12) + 1e-300)) {
      if (coulomb) why << "contact " << c << ": |F_t| = " << std::abs(whole.ft[c]) << " > mu F_n = " << mu * whole.fn[c];
      coulomb = false;
    }
    same = same && split.fn[c] == whole.fn[c] && split.ft[c] == whole.ft[c];
    zero_ft = zero_ft && frictionless.ft[c] == 0.0;
    if (law.needs().torque) {
      torques = torques && std::isfinite(whole.torque_i[c]) && std::isfinite(whole.torque_j[c]);
      same = same && split.torque_i[c] == whole.torque_i[c] && split.torque_j[c] == whole.torque_j[c];
    }
  }
  bool strided = true;
  for (std::size_t k = 0; k < hw.size(); ++k) {
    const std::size_t slot = k / static_cast<std::size_t>(stride);
    const bool own = slot % 3 == 1 && slot / 3 < N;
    if (own ? !(hw[k] == hs[k] || (std::isnan(hw[k]) && std::isnan(hs[k]))) : hw[k] != kSentinel)
      strided = false;
  }
  rec.add("forces finite", finite);
  rec.add("F_n >= 0 on overlapping pairs", repulsive);
  rec.add("|F_t| <= step.friction F_n (Coulomb)", coulomb, why.str());
  rec.add("step.friction = 0 gives F_t = 0 (the solid applies friction_scale)", zero_ft);
  rec.add("split ranges give the numbers of one call (thread safety)", same);
  rec.add("history only at history(c) (stride honoured)", strided);
  if (law.needs().torque) rec.add("torques finite", torques);
  collision(law, rec);
  return rec.out;
}

std::vector<LawCheck> check_permeability_law(const PermeabilityLaw& law) {
  Recorder rec;
  rec.add("describe() not empty", !law.describe().empty(), law.describe());
  const double k0 = law.kappa0();
  rec.add("kappa0() > 0 and finite", k0 > 0 && std::isfinite(k0), str(k0) + " m^2");
  std::vector<double> phi, r2;
  for (int p = 0; p <= 20; ++p)
    for (double rr : {0.5e-3, 1e-3, 2e-3}) {
      phi.push_back(0.30 + 0.02 * p);
      r2.push_back(rr * rr);
    }
  std::vector<double> k(phi.size());
  law.evaluate(phi.data(), r2.data(), k.data(), phi.size());
  bool positive = true, percell = true, rising = true;
  std::ostringstream why;
  for (std::size_t c = 0; c < phi.size(); ++c) {
    if (!(k[c] > 0 && std::isfinite(k[c]))) {
      if (positive) why << "kappa(" << phi[c] << ", " << r2[c] << ") = " << k[c];
      positive = false;
    }
    percell = percell && law.at(phi[c], r2[c]) == k[c];
    if (c >= 3 && !(k[c] >= k[c - 3])) rising = false;
  }
  rec.add("kappa > 0 and finite for phi 0.30-0.70, r 0.5-2 mm", positive, why.str());
  rec.add("evaluate() on a field equals at() per cell", percell);
  rec.add("kappa not falling with porosity", rising);
  return rec.out;
}

}  // namespace liquefy
