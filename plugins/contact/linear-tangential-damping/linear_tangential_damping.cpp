// linear-tangential-damping — the linear spring-dashpot law with a tangential dashpot, as in
// LAMMPS' gran/hooke/history with gammat and most DEM codes' "linear" model.
//
//   normal      F_n = k_n delta + gamma m_eff d(delta)/dt        (clipped at 0)
//   tangential  xi += v_t dt, F_t = -k_s xi - gamma_t m_eff v_t, |F_t| <= mu F_n
//               (at the limit xi = -(F_t + gamma_t m_eff v_t) / k_s)
//
// Closed form (no sliding): the contact point's slip obeys
//   xi'' = -(k_s / m_t) xi - gamma_t (m_eff / m_t) xi',  1/m_t = 1/m_eff + r_i^2/I_i + r_j^2/I_j,
// so an oblique impact leaves with the tangential restitution e_t = -v_t(t_c) / v_t(0) of that
// damped oscillator at the normal contact time t_c (tests/test_contact_laws.cpp).
#include <cmath>
#include <limits>

#include "liquefy/contact_models.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class LinearTangentialDamping final : public ContactLaw {
 public:
  explicit LinearTangentialDamping(const Params& p)
      : kn_(p.real("kn")), ks_(p.real("ks")), gamma_(p.real("gamma")),
        gamma_t_(p.real("gamma_t")), mu_(p.real("mu")) {}

  int history_size() const override { return 1; }

  void compute(ContactBatch& b, std::size_t begin, std::size_t end) const override {
    const double dt = b.step.dt, mu = b.step.friction, inv_ks = 1.0 / ks_;
    for (std::size_t c = begin; c < end; ++c) {
      const double f = contact::linear_normal(kn_, gamma_, b.m_eff[c], b.overlap[c], b.vn[c], true);
      b.fn[c] = f;
      b.ft[c] = contact::coulomb_spring(b.history(c)[0], b.vt[c], dt, ks_, inv_ks,
                                        gamma_t_ * b.m_eff[c], mu, f);
    }
  }

  double collision_time(double m, double) const override {
    return contact::linear_collision_time(kn_, gamma_, m, true);
  }
  // The normal spring sets the time step rule, as for linear-spring-dashpot (same dt_factor).
  double stiffness_time(double m, double) const override { return std::sqrt(m / kn_); }
  double damping_rate(double, double) const override { return gamma_; }
  double friction() const override { return mu_; }

 private:
  double kn_, ks_, gamma_, gamma_t_, mu_;
};

void declare(OptionSet& o) {
  contact::declare_linear_spring_dashpot(o)
      .real("gamma_t", 1e5, "1/s", "Tangential damping rate (force = -gamma_t m_eff v_t)",
            Range::non_negative());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<LinearTangentialDamping>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("linear-tangential-damping", ::liquefy::Role::Contact,
               "Linear spring-dashpot normal force, tangential spring and dashpot, Coulomb limit",
               ::liquefy::declare, ::liquefy::create)
