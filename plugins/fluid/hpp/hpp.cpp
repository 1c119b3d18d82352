// hpp — hydrostatic pore pressure (paper Sec. III B, "HPP" mode; docs/model.md section 1).
//
//   F_buoyancy,i = V_imm,i rho_f |g|  (upward);  the dynamic term -grad P' V_i/(1 - phi) is absent.
//
// V_imm is the volume of the sphere below the fluid level (a spherical cap for grains that
// straddle it). Parameters: rho_f [kg/m^3], level [m] (<= 0: the initial top of the highest
// free grain, so that the layer starts fully immersed).
#include <algorithm>
#include <cmath>

#include "liquefy/error.hpp"
#include "liquefy/fluid_grid.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

#include <spdlog/spdlog.h>

namespace liquefy {
namespace {

class Hpp final : public FluidModel {
 public:
  Hpp(const Params& p, const PluginContext& ctx)
      : rho_f_(p.real("rho_f")), level_setting_(p), level_(level_setting_.absolute.value_or(0.0)),
        log_(ctx.log) {}

  void setup(World& w, const PermeabilityLaw*) override {
    level_ = level_setting_.resolve(w, *log_);
    double base = 1e300;
    for (std::size_t i = 0; i < w.size(); ++i) base = std::min(base, w.y[i] - w.r[i]);
    if (level_ < base)
      throw Error("[fluid] hpp: level = " + std::to_string(level_) +
                  " m lies below the grains' base (" + std::to_string(base) + " m)");
  }

  // Checkpoints: the level resolved at the start (level <= 0 follows the initial layer top).
  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override { o(level_); }
  void restore(World&, const PermeabilityLaw*, StateIn& in) override { in(level_); }

  void update(World& w, double, double) override {
    const double g = -w.gravity;
    for (std::size_t i = 0; i < w.size(); ++i) {
      w.fx_ext[i] = 0;
      if (w.kind[i] != GrainKind::Free) {
        w.fy_ext[i] = 0;
        continue;
      }
      w.fy_ext[i] = rho_f_ * g * immersed_volume(w.y[i], w.r[i], level_);
    }
  }

  double level() const override { return level_; }
  double fluid_density() const override { return rho_f_; }

  void summarize(Summary& s) const override {
    s.set("fluid.model", std::string("hpp"));
    s.set("fluid.level_m", level_);
  }

 private:
  double rho_f_;
  LevelSetting level_setting_;
  double level_ = 0;
  std::shared_ptr<spdlog::logger> log_;
};

void declare(OptionSet& o) {
  declare_level(o);
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext& ctx) {
  return std::make_unique<Hpp>(p, ctx);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("hpp", ::liquefy::Role::Fluid,
               "Hydrostatic pore pressure: buoyancy of the immersed volume only",
               ::liquefy::declare, ::liquefy::create)
