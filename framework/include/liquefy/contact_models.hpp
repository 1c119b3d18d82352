#pragma once
// Building blocks for contact laws (header only, inline): the pieces the common DEM codes
// combine into their laws, so that a new law composes them instead of copying them.
// Conventions are ContactBatch's: fn > 0 repulsive, ft the tangential force on i along t,
// torques on i.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

#include "liquefy/options.hpp"

namespace liquefy::contact {

// c ? a : b, with no branch (bit masks): a contact's outcome (sliding or sticking, touching or
// not) varies from contact to contact without a pattern a branch predictor could learn, and a
// mispredicted branch costs more than both sides' arithmetic. The same value as the branch.
inline double select(bool c, double a, double b) {
  const std::uint64_t m = std::uint64_t{0} - static_cast<std::uint64_t>(c);
  return std::bit_cast<double>((std::bit_cast<std::uint64_t>(a) & m) |
                               (std::bit_cast<std::uint64_t>(b) & ~m));
}

// Linear spring-dashpot normal force k_n delta + gamma m_eff d(delta)/dt; clipped at 0 when
// `clip` (a separating pair never attracts).
inline double linear_normal(double kn, double gamma, double m_eff, double overlap, double vn,
                            bool clip) {
  const double f = kn * overlap + gamma * m_eff * vn;
  return clip ? select(f < 0.0, 0.0, f) : f;  // (std::max(f, 0.0), branch-free)
}

// Duration of a head-on contact under the linear spring-dashpot force (effective mass m):
// pi / omega_d unclipped; clipped, the contact ends where k delta + gamma m delta' vanishes,
// sin(wd t)(w0^2 - gamma^2/2) = -gamma wd cos(wd t), the first root with wd t in (0, pi).
// Infinite when overdamped.
inline double linear_collision_time(double kn, double gamma, double m, bool clip) {
  const double w0sq = kn / m;
  const double wdsq = w0sq - 0.25 * gamma * gamma;
  if (wdsq <= 0) return std::numeric_limits<double>::infinity();
  const double wd = std::sqrt(wdsq);
  if (!clip) return M_PI / wd;
  return std::atan2(gamma * wd, -(w0sq - 0.5 * gamma * gamma)) / wd;
}

// The linear spring-dashpot's options: kn, ks, gamma, mu (the paper's Table I defaults), for
// every law built on it.
inline OptionSet& declare_linear_spring_dashpot(OptionSet& o) {
  return o.real("kn", 1e8, "N/m", "Normal spring stiffness k_n", Range::positive())
      .real("ks", 2.64e8, "N/m", "Tangential spring stiffness k_s", Range::positive())
      .real("gamma", 2.16e5, "1/s", "Normal damping rate (force = gamma m_eff d(delta)/dt)",
            Range::non_negative())
      .real("mu", 0.5, "1", "Coulomb friction coefficient", Range::non_negative());
}

// Incremental tangential spring with an optional dashpot and a Coulomb limit:
//   xi += v_t dt, F_t = -k_s xi - c_t v_t, |F_t| <= mu max(F_n, 0);
// at the limit the spring is reset so that the spring and dashpot together give the limit
// (xi = -(F_t + c_t v_t) / k_s), as LAMMPS' gran/hooke/history does. Returns F_t.
inline double coulomb_spring(double& xi, double vt, double dt, double ks, double inv_ks,
                             double ct, double mu, double fn) {
  xi += vt * dt;
  const double t = -ks * xi - ct * vt;
  const double lim = mu * select(fn < 0.0, 0.0, fn);  // mu max(fn, 0)
  // both outcomes computed, one kept (no branch: whether a contact slides is unpredictable)
  const bool slide = std::abs(t) > lim;
  const double t_slide = std::copysign(lim, t);
  xi = select(slide, -(t_slide + ct * vt) * inv_ks, xi);
  return select(slide, t_slide, t);
}

// Elastic-plastic spring-dashpot rolling torque (Ai et al. 2011, model C; LIGGGHTS' epsd2):
//   M_k -= k_r omega_r dt, |M_k| <= M_max = mu_r R_eff max(F_n, 0),
//   M_d = -c_r omega_r while the spring is below its limit, 0 once it has yielded;
// omega_r = omega_i - omega_j. `mk` is the spring torque (history). Returns M_k + M_d, the
// rolling torque on i (j receives its negative).
inline double rolling_torque(double& mk, double omega_r, double dt, double kr, double cr,
                             double m_max) {
  mk -= kr * omega_r * dt;
  if (std::abs(mk) >= m_max) {
    mk = std::copysign(m_max, mk);
    return mk;
  }
  return mk - cr * omega_r;
}

}  // namespace liquefy::contact
