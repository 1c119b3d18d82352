// power-law-permeability — kappa = kappa0 (phi / phi0)^n (r2 / r2_0): a permeability that rises
// as a power of the porosity and with the grains' squared radius, written outside liquefy.
// [perm-law]
#include <cmath>
#include <sstream>

#include "liquefy/plugin.hpp"

namespace {

using namespace liquefy;

class PowerLaw final : public PermeabilityLaw {
 public:
  explicit PowerLaw(const Params& p)
      : kappa0_(p.real("kappa0")), phi0_(p.real("phi0")), n_(p.real("n")),
        r2_0_(p.real("r0") * p.real("r0")), radius_(p.boolean("scale_with_radius")) {}

  // One call per field (every cell of the grid), never one per cell.
  void evaluate(const double* phi, const double* r2, double* kappa, std::size_t n) const override {
    for (std::size_t c = 0; c < n; ++c)
      kappa[c] = kappa0_ * std::pow(phi[c] / phi0_, n_) * (radius_ ? r2[c] / r2_0_ : 1.0);
  }
  double kappa0() const override { return kappa0_; }
  std::string describe() const override {
    std::ostringstream o;
    o << "power law kappa = " << kappa0_ << " m^2 (phi / " << phi0_ << ")^" << n_;
    return o.str();
  }

 private:
  double kappa0_, phi0_, n_, r2_0_;
  bool radius_;
};

// Options: name, default, unit, help, range. `liquefy describe power-law-permeability` prints
// them; a scenario's [permeability] section sets them; out-of-range values are refused by name.
void declare(OptionSet& o) {
  o.real("kappa0", 6.1e-11, "m^2", "Permeability at phi0 (and r0)", Range::positive())
      .real("phi0", 0.434, "1", "Reference porosity", Range::fraction_open())
      .real("n", 3.0, "1", "Exponent of the porosity", Range::non_negative())
      .real("r0", 1e-3, "m", "Reference grain radius", Range::positive())
      .boolean("scale_with_radius", false, "Scale kappa with <r^2> / r0^2");
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<PowerLaw>(p);
}

}  // namespace

LIQUEFY_PLUGIN("power-law-permeability", ::liquefy::Role::Permeability,
               "kappa0 (phi / phi0)^n: a user's permeability law (examples/out-of-tree-plugin)",
               declare, create)
// [perm-law]
