// kozeny-carman — permeability from porosity (paper Eq. 19; docs/model.md section 2):
//
//   kappa = alpha r2 phi^3 / (1 - phi)^2,   r2 the local mean of squared radii,
//   kappa0 = alpha <r>^2 phi0^3 / (1 - phi0)^2   (alpha = 9.56e-6 <-> kappa0 = 6.1e-11 m^2).
//
// Give kappa0 (default; alpha follows) or alpha (kappa0 follows); both are logged. Near the free
// surface cells hold few grains and kappa diverges as phi -> 1: phi is capped at phi_max
// (kappa_max = kappa(phi_max)), a choice the validation shows the headline results do not
// depend on. Parameters: kappa0 [m^2], alpha [1], phi0 [1], r_ref [m], phi_max [1].
#include <algorithm>
#include <cmath>
#include <sstream>

#include "liquefy/plugin.hpp"

#include <spdlog/spdlog.h>

namespace liquefy {
namespace {

constexpr double kDefaultKappa0 = 6.1e-11;  // [m^2] Table I's highest permeability

double carman(double phi) { return phi * phi * phi / ((1 - phi) * (1 - phi)); }

class KozenyCarman final : public PermeabilityLaw {
 public:
  KozenyCarman(const Params& p, const PluginContext& ctx)
      : phi0_(p.real("phi0")), r_ref_(p.real("r_ref")), phi_max_(p.real("phi_max")) {
    // kappa0 or alpha (one of, checked by the declaration: kappa0 at its default does not count).
    if (auto alpha = p.optional_real("alpha")) {
      alpha_ = *alpha;
      kappa0_ = alpha_ * r_ref_ * r_ref_ * carman(phi0_);
    } else {
      kappa0_ = p.real("kappa0");
      alpha_ = kappa0_ / (r_ref_ * r_ref_ * carman(phi0_));
    }
    p.require(phi_max_ > phi0_, "phi_max", "must exceed the reference porosity phi0");
    // kappa0 and alpha through r_ref^2 and phi0: finite and positive, or the key that broke it named
    if (!(std::isfinite(alpha_) && alpha_ > 0 && std::isfinite(kappa0_) && kappa0_ > 0)) {
      std::ostringstream m;
      m << "alpha = " << alpha_ << " and kappa0 = " << kappa0_ << " m^2 from r_ref = " << r_ref_ << " m, phi0 = "
        << phi0_ << (p.optional_real("alpha") ? " and alpha" : " and kappa0")
        << ": not finite positive numbers (r_ref and the porosity's factor phi0^3/(1-phi0)^2 out of range)";
      p.fail(r_ref_ < 1e-100 || r_ref_ > 1e100 ? "r_ref" : (p.optional_real("alpha") ? "alpha" : "kappa0"), m.str());
    }
    if (ctx.log) ctx.log->info("{}", describe());
  }

  void evaluate(const double* phi, const double* r2, double* kappa, std::size_t n) const override {
    for (std::size_t c = 0; c < n; ++c) {
      const double f = std::clamp(phi[c], 1e-6, phi_max_);
      kappa[c] = alpha_ * r2[c] * carman(f);
    }
  }
  double kappa0() const override { return kappa0_; }
  std::string describe() const override {
    std::ostringstream o;
    o.precision(4);
    o << "Kozeny-Carman: alpha = " << alpha_ << ", kappa0 = " << kappa0_ << " m^2 at phi0 = "
      << phi0_ << ", <r> = " << r_ref_ << " m; phi capped at " << phi_max_ << " (kappa <= "
      << alpha_ * r_ref_ * r_ref_ * carman(phi_max_) << " m^2)";
    return o.str();
  }

 private:
  double phi0_, r_ref_, phi_max_, alpha_ = 0, kappa0_ = 0;
};

void declare(OptionSet& o) {
  o.real("kappa0", kDefaultKappa0, "m^2", "Permeability at phi0 and r_ref (unless alpha is given)",
         Range::positive())
      .optional_real("alpha", "1", "Prefactor alpha (instead of kappa0; kappa0 follows)",
                     "from kappa0", Range::positive())
      .legacy_zero()
      .one_of({"kappa0", "alpha"})
      .real("phi0", 0.434, "1", "Reference porosity of kappa0", Range::fraction_open())
      .real("r_ref", 0.005, "m", "Reference (mean) grain radius of kappa0", Range::positive())
      .real("phi_max", 0.8, "1", "Porosity cap near the free surface", Range::fraction_open());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext& ctx) {
  return std::make_unique<KozenyCarman>(p, ctx);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("kozeny-carman", ::liquefy::Role::Permeability,
               "Kozeny-Carman kappa = alpha r^2 phi^3 / (1 - phi)^2 with a porosity cap (Eq. 19)",
               ::liquefy::declare, ::liquefy::create)
