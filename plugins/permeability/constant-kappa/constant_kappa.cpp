// constant-kappa — a uniform permeability kappa, independent of porosity: the reference case of the
// theory (Eqs. 16, 20-27 take kappa ~ kappa0) and of the Terzaghi verification.
// Parameters: kappa [m^2].
#include <sstream>

#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class ConstantPermeability final : public PermeabilityLaw {
 public:
  explicit ConstantPermeability(const Params& p) : kappa_(p.real("kappa")) {}
  void evaluate(const double*, const double*, double* kappa, std::size_t n) const override {
    for (std::size_t c = 0; c < n; ++c) kappa[c] = kappa_;
  }
  double kappa0() const override { return kappa_; }
  std::string describe() const override {
    std::ostringstream o;
    o << "constant permeability kappa = " << kappa_ << " m^2";
    return o.str();
  }

 private:
  double kappa_;
};

void declare(OptionSet& o) {
  o.real("kappa", 6.1e-11, "m^2", "Permeability", Range::positive());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<ConstantPermeability>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("constant-kappa", ::liquefy::Role::Permeability, "Uniform permeability kappa",
               ::liquefy::declare, ::liquefy::create)
