// hertz-mindlin — Hertz normal contact with Mindlin tangential stiffness and Coulomb friction.
//
//   normal      F_n = 4/3 E* sqrt(R delta) delta + 2 sqrt(5/6) beta sqrt(S_n m_eff) d(delta)/dt,
//               S_n = 2 E* sqrt(R delta), beta = -ln e / sqrt(ln^2 e + pi^2)  (clipped at 0)
//   tangential  dF_t = -S_t v_t dt, S_t = 8 G* sqrt(R delta), |F_t| <= mu F_n; history = F_t
//   identical materials: E* = E / (2 (1 - nu^2)), G* = E / (4 (2 - nu) (1 + nu))
//
// Parameters: E [Pa], nu [1], restitution [1], mu [1], v_ref [m/s] (impact speed used for the
// collision time and the time step rule). Undamped closed form: t_c = 2.8683 (m*^2/(R E*^2 v))^(1/5).
#include <cmath>

#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class HertzMindlin final : public ContactLaw {
 public:
  explicit HertzMindlin(const Params& p)
      : E_(p.real("E")), nu_(p.real("nu")), e_(p.real("restitution")), mu_(p.real("mu")),
        vref_(p.real("v_ref")) {
    Es_ = E_ / (2 * (1 - nu_ * nu_));
    Gs_ = E_ / (4 * (2 - nu_) * (1 + nu_));
    const double le = std::log(e_);
    beta_ = e_ >= 1 ? 0.0 : -le / std::sqrt(le * le + M_PI * M_PI);
  }

  int history_size() const override { return 1; }

  void compute(ContactBatch& b, std::size_t begin, std::size_t end) const override {
    const double mu = b.step.friction, dt = b.step.dt;
    const double cd = 2.0 * std::sqrt(5.0 / 6.0) * beta_;
    for (std::size_t c = begin; c < end; ++c) {
      const double d = b.overlap[c];
      const double a = std::sqrt(b.r_eff[c] * d);  // contact radius
      const double sn = 2 * Es_ * a;
      double f = (4.0 / 3.0) * Es_ * a * d + cd * std::sqrt(sn * b.m_eff[c]) * b.vn[c];
      f = std::max(f, 0.0);
      double& t = b.history(c)[0];
      t -= 8 * Gs_ * a * b.vt[c] * dt;
      const double lim = mu * f;
      if (std::abs(t) > lim) t = std::copysign(lim, t);
      b.fn[c] = f;
      b.ft[c] = t;
    }
  }

  double collision_time(double m, double r) const override {
    return 2.8682 * std::pow(m * m / (r * Es_ * Es_ * vref_), 0.2);  // undamped, at v_ref
  }
  double stiffness_time(double m, double r) const override {
    // Secant of the largest overlap reached at v_ref: delta_max = (15 m v^2 / (16 E* sqrt R))^(2/5)
    const double dmax = std::pow(15 * m * vref_ * vref_ / (16 * Es_ * std::sqrt(r)), 0.4);
    const double k = 2 * Es_ * std::sqrt(r * dmax);
    return std::sqrt(m / k);
  }
  double friction() const override { return mu_; }
  // Tsuji's dashpot 2 sqrt(5/6) beta sqrt(S_n m_eff) at the overlap reached at v_ref.
  double damping_rate(double m, double r) const override {
    const double dmax = std::pow(15 * m * vref_ * vref_ / (16 * Es_ * std::sqrt(r)), 0.4);
    const double sn = 2 * Es_ * std::sqrt(r * dmax);
    return 2.0 * std::sqrt(5.0 / 6.0) * beta_ * std::sqrt(sn / m);
  }

 private:
  double E_, nu_, e_, mu_, vref_, Es_ = 0, Gs_ = 0, beta_ = 0;
};

void declare(OptionSet& o) {
  o.real("E", 1e10, "Pa", "Young's modulus of the grains (Table I)", Range::positive())
      .real("nu", 0.25, "1", "Poisson's ratio", {-1.0, 0.5, true, true})
      .real("restitution", 0.5, "1", "Restitution coefficient setting the damping",
            {0.0, 1.0, true, false})
      .real("mu", 0.5, "1", "Coulomb friction coefficient", Range::non_negative())
      .real("v_ref", 1.0, "m/s", "Impact speed for the collision-time estimate",
            Range::positive());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<HertzMindlin>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("hertz-mindlin", ::liquefy::Role::Contact,
               "Hertz normal force with Tsuji damping, Mindlin tangential stiffness, Coulomb limit",
               ::liquefy::declare, ::liquefy::create)
