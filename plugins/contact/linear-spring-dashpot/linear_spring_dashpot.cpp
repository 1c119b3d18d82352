// linear-spring-dashpot — the paper's contact law (Sec. III A, Table I; docs/model.md section 1).
//
//   normal      F_n = k_n delta + gamma m_eff d(delta)/dt      (gamma in 1/s)
//               clipped at 0 by default, so a separating pair never attracts
//   tangential  incremental spring: xi += v_t dt, F_t = -k_s xi, |F_t| <= mu F_n
//               (slip rescales the spring: xi = -F_t / k_s); no tangential damping
//
// Parameters: kn [N/m], ks [N/m], gamma [1/s], mu [1], clip (bool).
// Closed forms (docs/model.md section 6): omega0^2 = k_n/m_eff, t_c = pi / sqrt(omega0^2 - gamma^2/4),
// e = exp(-gamma t_c / 2) for the unclipped force; the clipped contact ends where the force
// vanishes, tan(omega_d t) = -gamma omega_d / (omega0^2 - gamma^2/2).
#include <cmath>
#include <limits>

#include "liquefy/contact_models.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class LinearSpringDashpot final : public ContactLaw {
 public:
  explicit LinearSpringDashpot(const Params& p)
      : kn_(p.real("kn")), ks_(p.real("ks")), gamma_(p.real("gamma")), mu_(p.real("mu")),
        clip_(p.boolean("clip")) {}

  int history_size() const override { return 1; }

  void compute(ContactBatch& b, std::size_t begin, std::size_t end) const override {
    const double kn = kn_, ks = ks_, g = gamma_, mu = b.step.friction, dt = b.step.dt;
    const double inv_ks = 1.0 / ks;
    const double* __restrict ov = b.overlap.data();
    const double* __restrict vn = b.vn.data();
    const double* __restrict vt = b.vt.data();
    const double* __restrict me = b.m_eff.data();
    double* __restrict fn = b.fn.data();
    double* __restrict ft = b.ft.data();
    const bool clip = clip_;
    for (std::size_t c = begin; c < end; ++c) {
      const double f = contact::linear_normal(kn, g, me[c], ov[c], vn[c], clip);
      fn[c] = f;
      ft[c] = contact::coulomb_spring(b.history(c)[0], vt[c], dt, ks, inv_ks, 0.0, mu, f);
    }
  }

  double collision_time(double m, double) const override {
    return contact::linear_collision_time(kn_, gamma_, m, clip_);
  }
  double stiffness_time(double m, double) const override { return std::sqrt(m / kn_); }
  double damping_rate(double, double) const override { return gamma_; }
  double friction() const override { return mu_; }

 private:
  double kn_, ks_, gamma_, mu_;
  bool clip_;
};

void declare(OptionSet& o) {
  contact::declare_linear_spring_dashpot(o).boolean("clip", true,
               "Clip the normal force at 0 (no attraction while separating); false reproduces "
               "LAMMPS gran/hooke/history");
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<LinearSpringDashpot>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("linear-spring-dashpot", ::liquefy::Role::Contact,
               "Linear spring-dashpot normal force, incremental tangential spring, Coulomb limit "
               "(the paper's law, Table I defaults)",
               ::liquefy::declare, ::liquefy::create)
