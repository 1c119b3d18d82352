// pair — two free grains on a horizontal line, approaching head-on: the binary collision of
// docs/model.md section 6, as a scenario (the restitution and contact-time verification matrices,
// scenarios/matrices/verify-restitution-*.ini). No wall grains; run it with [run] gravity = 0.
// Parameters: radius1, radius2 [m], speed [m/s] (relative approach speed, each grain moving at
// half of it in the centre-of-mass frame), gap [m] (surface separation at t = 0), width [m]
// (periodic length in x), density [kg/m^3].
#include <algorithm>

#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class Pair final : public Initializer {
 public:
  explicit Pair(const Params& p)
      : r1_(p.real("radius1")), r2_(p.real("radius2")), v_(p.real("speed")), gap_(p.real("gap")),
        width_(p.real("width")), density_(p.real("density")) {
    p.require(width_ > 2 * (r1_ + r2_) + gap_, r1_ + r2_ > width_ ? (r1_ >= r2_ ? "radius1" : "radius2") : "width",
              "the periodic length must hold both grains and the gap twice over: width " + std::to_string(width_) +
                  " m > 2 (radius1 + radius2) + gap = " + std::to_string(2 * (r1_ + r2_) + gap_) + " m");
  }

  GrainEstimate estimate() const override {
    GrainEstimate e;
    e.free = 2;
    e.r_min = std::min(r1_, r2_);
    e.r_max = std::max(r1_, r2_);
    e.r_mean = 0.5 * (r1_ + r2_);
    e.density = density_;
    return e;
  }

  void initialize(World& w, InitContext&) override {
    w.width = width_;
    const double x1 = 0.25 * width_, y = 0.5;
    const std::size_t a = w.add_grain(GrainKind::Free, x1, y, r1_, density_);
    const std::size_t b = w.add_grain(GrainKind::Free, x1 + r1_ + r2_ + gap_, y, r2_, density_);
    // Centre-of-mass frame: total momentum zero, relative speed v.
    const double m1 = w.m[a], m2 = w.m[b];
    w.vx[a] = v_ * m2 / (m1 + m2);
    w.vx[b] = -v_ * m1 / (m1 + m2);
  }

  void summarize(Summary& s) const override {
    s.set("packing.pair_speed_m_per_s", v_);
  }

 private:
  double r1_, r2_, v_, gap_, width_, density_;
};

void declare(OptionSet& o) {
  o.real("radius1", 0.005, "m", "Radius of the left grain", Range::positive())
      .real("radius2", 0.005, "m", "Radius of the right grain", Range::positive())
      .real("speed", 0.1, "m/s", "Relative approach speed", Range::positive())
      .real("gap", 1e-5, "m", "Surface separation at t = 0", Range::non_negative())
      .real("width", 1.0, "m", "Periodic length in x", Range::positive())
      .real("density", 2640.0, "kg/m^3", "Grain density", Range::positive());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Pair>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("pair", ::liquefy::Role::Initializer,
               "Two free grains approaching head-on (binary-collision verification)",
               ::liquefy::declare, ::liquefy::create)
