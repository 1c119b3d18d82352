// rolling-resistance — linear spring-dashpot contact with an elastic-plastic spring-dashpot
// rolling torque (Ai, Chen, Rotter & Ooi 2011, model C; LIGGGHTS' rolling_friction epsd2).
//
//   normal      F_n = k_n delta + gamma m_eff d(delta)/dt                 (clipped at 0)
//   tangential  xi += v_t dt, F_t = -k_s xi, |F_t| <= mu F_n               (history 0)
//   rolling     omega_r = omega_i - omega_j
//               M_k -= k_r omega_r dt, |M_k| <= M_max = mu_r R_eff F_n     (history 1)
//               M_d = -c_r omega_r while |M_k| < M_max (0 once the spring has yielded)
//               torque M_k + M_d on i, its negative on j
//   k_r = kr_factor k_n mu_r^2 R_eff^2 (2.25: Iwashita & Oda's estimate, as epsd2),
//   c_r = 2 eta_r sqrt(I_r k_r), 1/I_r = 1/I_i + 1/I_j.
//
// Closed form (tests/test_contact_laws.cpp): a grain of radius r rolling on a flat under
// gravity with a yielded rolling spring decelerates at a = M_max / (m r + I / r) = mu_r g / 1.4
// (R_eff = r; grains have the moment of spheres, I = 2/5 m r^2), and stops after v0^2 / (2 a).
#include <cmath>
#include <limits>

#include "liquefy/contact_models.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class RollingResistance final : public ContactLaw {
 public:
  explicit RollingResistance(const Params& p)
      : kn_(p.real("kn")), ks_(p.real("ks")), gamma_(p.real("gamma")), mu_(p.real("mu")),
        mu_r_(p.real("mu_r")), kr_factor_(p.real("kr_factor")), eta_r_(p.real("eta_r")) {}

  int history_size() const override { return 2; }
  ContactNeeds needs() const override { return {true, true}; }
  void flip_history(double* h) const override { h[1] = -h[1]; }  // omega_r changes sign

  void compute(ContactBatch& b, std::size_t begin, std::size_t end) const override {
    const double dt = b.step.dt, mu = b.step.friction, inv_ks = 1.0 / ks_;
    for (std::size_t c = begin; c < end; ++c) {
      const double f = contact::linear_normal(kn_, gamma_, b.m_eff[c], b.overlap[c], b.vn[c], true);
      double* h = b.history(c);
      b.fn[c] = f;
      b.ft[c] = contact::coulomb_spring(h[0], b.vt[c], dt, ks_, inv_ks, 0.0, mu, f);
      const double R = b.r_eff[c];
      const double kr = kr_factor_ * kn_ * mu_r_ * mu_r_ * R * R;
      const double inv_sum = b.inv_inertia_i[c] + b.inv_inertia_j[c];
      const double cr = inv_sum > 0 ? 2 * eta_r_ * std::sqrt(kr / inv_sum) : 0.0;
      const double m = contact::rolling_torque(h[1], b.omega_i[c] - b.omega_j[c], dt, kr, cr,
                                               mu_r_ * R * f);
      b.torque_i[c] = m;
      b.torque_j[c] = -m;
    }
  }

  double collision_time(double m, double) const override {
    return contact::linear_collision_time(kn_, gamma_, m, true);
  }
  // The normal spring sets the time step rule, as for linear-spring-dashpot (same dt_factor);
  // the rolling mode is slower (equal discs: k_r / I_r = 1.125 mu_r^2 k_n / m_eff).
  double stiffness_time(double m, double) const override { return std::sqrt(m / kn_); }
  double damping_rate(double, double) const override { return gamma_; }
  double friction() const override { return mu_; }

 private:
  double kn_, ks_, gamma_, mu_, mu_r_, kr_factor_, eta_r_;
};

void declare(OptionSet& o) {
  contact::declare_linear_spring_dashpot(o)
      .real("mu_r", 0.1, "1", "Rolling friction coefficient: |M| <= mu_r R_eff F_n",
            Range::non_negative())
      .real("kr_factor", 2.25, "1", "Rolling stiffness k_r = kr_factor k_n mu_r^2 R_eff^2",
            Range::positive())
      .real("eta_r", 0.3, "1", "Rolling damping ratio: c_r = 2 eta_r sqrt(I_r k_r)",
            Range::non_negative());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<RollingResistance>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("rolling-resistance", ::liquefy::Role::Contact,
               "Linear spring-dashpot contact with an elastic-plastic spring-dashpot rolling torque",
               ::liquefy::declare, ::liquefy::create)
