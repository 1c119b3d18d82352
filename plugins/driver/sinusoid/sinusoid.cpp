// sinusoid — horizontal shaking of the wall grains, X(t) = A sin(omega (t - start))
// (paper Sec. III B). Give the amplitude A and either the frequency f or the normalised
// acceleration Gamma = A omega^2 / g. No vertical motion. Outside [start, start + duration]
// the wall rests at X = 0 (before) or at its last position (after).
// Parameters: amplitude [m], frequency [Hz] or gamma [1] (with [run] gravity as g), start [s],
// duration [s].
#include <cmath>
#include <cstdint>
#include <vector>

#include "liquefy/error.hpp"
#include "liquefy/options.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class Sinusoid final : public Driver {
 public:
  Sinusoid(const Params& p, double g)
      : A_(p.real("amplitude")), start_(p.real("start")),
        duration_(p.optional_real("duration").value_or(0.0)) {
    // frequency or gamma, exactly one (checked by the declaration); g is [run] gravity.
    if (p.has("g")) {  // retired: [run] gravity is the g; a different old value would change Gamma
      double old = 0;
      if (!read_number(p.string("g"), old) || old != g)
        p.fail("g", "retired: [run] gravity (" + std::to_string(g) + ") is the g of Gamma = A omega^2 / g; "
                    "set [run] gravity instead");
    }
    const auto f = p.optional_real("frequency");
    if (!f && !(g > 0)) p.fail("gamma", "Gamma = A omega^2 / g needs [run] gravity > 0 (give frequency)");
    omega_ = f ? 2 * M_PI * *f : std::sqrt(*p.optional_real("gamma") * g / A_);
    if (!(std::isfinite(omega_) && omega_ > 0))
      p.fail(f ? "frequency" : "amplitude",
             f ? "the angular frequency 2 pi f is not finite"
               : "Gamma g / A gives no finite angular frequency (an amplitude this small shakes at "
                 "an infinite frequency)");
    gamma_ = A_ * omega_ * omega_ / g;
  }

  void setup(World& w) override {
    if (w.count(GrainKind::Wall) == 0)
      throw Error("[driver] sinusoid: the scene has no wall grains to shake");
  }

  void apply(World& w, double t) override {
    double s = t - start_;
    double X = 0, V = 0;
    if (s > 0) {
      if (duration_ > 0 && s > duration_) s = duration_;
      else V = A_ * omega_ * std::cos(omega_ * s);
      X = A_ * std::sin(omega_ * s);
    }
    if (!walls_current(w)) find_walls(w);
    for (std::uint32_t i : walls_) {
      w.x[i] = w.x_ref[i] + X;
      w.vx[i] = V;
      w.y[i] = w.y_ref[i];
      w.vy[i] = 0;
    }
  }

  DriveInfo info() const override { return {A_, omega_, gamma_, start_}; }

 private:
  // The wall grains' indices, found once and again whenever the solid reorders the grains (at
  // list rebuilds): a pass over the few walls' ids every step instead of over every grain.
  // The indices still name the walls while each holds the id it had and no grain was added.
  bool walls_current(const World& w) const {
    if (w.size() != size_) return false;
    for (std::size_t k = 0; k < walls_.size(); ++k)
      if (w.id[walls_[k]] != ids_[k]) return false;
    return true;
  }
  void find_walls(const World& w) {
    walls_.clear();
    ids_.clear();
    for (std::size_t i = 0; i < w.size(); ++i)
      if (w.kind[i] == GrainKind::Wall) {
        walls_.push_back(static_cast<std::uint32_t>(i));
        ids_.push_back(w.id[i]);
      }
    size_ = w.size();
  }

  double A_, start_, duration_, omega_ = 0, gamma_ = 0;
  std::vector<std::uint32_t> walls_;
  std::vector<std::int64_t> ids_;
  std::size_t size_ = static_cast<std::size_t>(-1);
};

void declare(OptionSet& o) {
  o.real("amplitude", 0.0431e-2, "m", "Displacement amplitude A", Range::positive())
      .optional_real("frequency", "Hz", "Frequency f", "from gamma", Range::positive())
      .legacy_zero()
      .optional_real("gamma", "1", "Normalised acceleration A omega^2 / g ([run] gravity)",
                     "from frequency", Range::positive())
      .legacy_zero()
      .one_of({"frequency", "gamma"}, true)
      .real("start", 0.0, "s", "Time the shaking starts", Range::non_negative())
      .optional_real("duration", "s", "How long it shakes", "until the end of the run",
                     Range::positive())
      .legacy_zero()
      .retired("g", "[run] gravity is the g of every plugin");
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext& ctx) {
  return std::make_unique<Sinusoid>(p, ctx.gravity);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("sinusoid", ::liquefy::Role::Driver,
               "Horizontal sinusoidal shaking of the wall grains from A and f or Gamma",
               ::liquefy::declare, ::liquefy::create)
