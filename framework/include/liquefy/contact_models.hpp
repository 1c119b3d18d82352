#pragma once
// Building blocks for contact laws (header only, inline): the pieces the common DEM codes
// combine into their laws, so that a new law composes them instead of copying them.
// Conventions are ContactBatch's: fn > 0 repulsive, ft the tangential force on i along t,
// torques on i.
#include <algorithm>
#include <cmath>

namespace liquefy::contact {

// Linear spring-dashpot normal force k_n delta + gamma m_eff d(delta)/dt; clipped at 0 when
// `clip` (a separating pair never attracts).
inline double linear_normal(double kn, double gamma, double m_eff, double overlap, double vn,
                            bool clip) {
  double f = kn * overlap + gamma * m_eff * vn;
  if (clip) f = std::max(f, 0.0);
  return f;
}

// Incremental tangential spring with an optional dashpot and a Coulomb limit:
//   xi += v_t dt, F_t = -k_s xi - c_t v_t, |F_t| <= mu max(F_n, 0);
// at the limit the spring is reset so that the spring and dashpot together give the limit
// (xi = -(F_t + c_t v_t) / k_s), as LAMMPS' gran/hooke/history does. Returns F_t.
inline double coulomb_spring(double& xi, double vt, double dt, double ks, double inv_ks,
                             double ct, double mu, double fn) {
  xi += vt * dt;
  double t = -ks * xi - ct * vt;
  const double lim = mu * std::max(fn, 0.0);
  if (std::abs(t) > lim) {
    t = std::copysign(lim, t);
    xi = -(t + ct * vt) * inv_ks;
  }
  return t;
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
