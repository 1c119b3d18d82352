// hooke-restitution — a linear spring-dashpot set by its restitution coefficient instead of a
// damping rate: gamma(m_eff) = -2 ln(e) omega0 / sqrt(pi^2 + ln^2 e), omega0 = sqrt(k_n / m_eff),
// so that every pair, whatever its masses, rebounds with e (the unclipped force: LAMMPS'
// hooke convention). Tangential: the SDK's incremental Coulomb spring.
// [contact-law]
#include <cmath>

#include "liquefy/contact_models.hpp"
#include "liquefy/plugin.hpp"

namespace {

using namespace liquefy;

class HookeRestitution final : public ContactLaw {
 public:
  explicit HookeRestitution(const Params& p)
      : kn_(p.real("kn")), ks_(p.real("ks")), mu_(p.real("mu")) {
    const double le = std::log(p.real("restitution"));
    zeta_ = -2 * le / std::sqrt(M_PI * M_PI + le * le);  // gamma = zeta omega0
  }

  int history_size() const override { return 1; }  // the tangential spring

  // b.step carries dt and the Coulomb coefficient (friction() x the run's friction scale);
  // b.history(c) is this contact's history_size() values.
  void compute(ContactBatch& b, std::size_t begin, std::size_t end) const override {
    for (std::size_t c = begin; c < end; ++c) {
      const double gamma = zeta_ * std::sqrt(kn_ / b.m_eff[c]);
      const double fn = contact::linear_normal(kn_, gamma, b.m_eff[c], b.overlap[c], b.vn[c], false);
      b.fn[c] = fn;
      b.ft[c] = contact::coulomb_spring(b.history(c)[0], b.vt[c], b.step.dt, ks_, 1 / ks_, 0.0,
                                        b.step.friction, fn);
    }
  }

  // The time step rule and `check` use these.
  double collision_time(double m_eff, double) const override {
    const double w0 = std::sqrt(kn_ / m_eff);
    return M_PI / (w0 * std::sqrt(1 - 0.25 * zeta_ * zeta_));
  }
  double stiffness_time(double m, double) const override { return std::sqrt(m / kn_); }
  double damping_rate(double m_eff, double) const override { return zeta_ * std::sqrt(kn_ / m_eff); }
  double friction() const override { return mu_; }

 private:
  double kn_, ks_, mu_, zeta_ = 0;
};

void declare(OptionSet& o) {
  o.real("kn", 1e8, "N/m", "Normal spring stiffness", Range::positive())
      .real("ks", 2.64e8, "N/m", "Tangential spring stiffness", Range::positive())
      .real("restitution", 0.5, "1", "Restitution coefficient of every pair", {0.0, 1.0, true, false})
      .real("mu", 0.5, "1", "Coulomb friction coefficient", Range::non_negative());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<HookeRestitution>(p);
}

}  // namespace

LIQUEFY_PLUGIN("hooke-restitution", ::liquefy::Role::Contact,
               "Linear spring-dashpot set by its restitution coefficient (a user's law)", declare,
               create)
// [contact-law]
