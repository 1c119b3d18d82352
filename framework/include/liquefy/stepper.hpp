#pragma once
// One step of a composed model, in the one order that runs, preparation stages and tests share
// (documented in docs/user-guide.md, "One step, in order"):
//   1. solid.first_half      half kick of free grains, drift of all grains      -> x(t + dt)
//   2. driver.apply(t + dt)  wall grains to their prescribed position and velocity
//   3. fluid.update          every `every` steps: grains -> fluid -> forces on grains
//   4. solid.compute_forces  contacts (one batch call to the contact law)       -> F(t + dt)
//   5. solid.second_half     half kick                                          -> v(t + dt)
//   6. time and step count; the blow-up guard every 16 steps (when enabled)
// Diagnostics are not part of a step: the scheduler runs them after it. step(true) runs the next
// step's first_half at the end of this one (solid.forces_second_and_next_first_half: the two half
// kicks in one pass), where the caller knows that nothing looks at the state in between; the
// guard's steps are never run ahead. The next step() then skips its first_half.
#include <functional>
#include <limits>

#include "liquefy/roles.hpp"

namespace liquefy {

class Stepper {
 public:
  Stepper(World& world, SolidModel& solid, double dt) : w_(world), solid_(solid), dt_(dt) {}

  // The fluid model coupled every `every` steps (null: none).
  void set_fluid(FluidModel* fluid, long long every) {
    fluid_ = fluid;
    every_ = every < 1 ? 1 : every;
  }
  // The wall motion (null: walls stay where they are).
  void set_driver(Driver* driver) { driver_ = driver; }
  // Stops the run (liquefy::Error naming step, time, grain or cell) on a non-finite state or a
  // free grain faster than max_speed [m/s]; off until called.
  void enable_guard(double max_speed) {
    guard_ = true;
    max_speed2_ = max_speed * max_speed;
  }

  // Forces at the current state, before the first step: walls at t, the fluid's initial field
  // (update over 0 s), the contact forces.
  void prime();
  void step(bool run_ahead = false);
  // The last step ran the next one's first_half: the state is not a step boundary's (no
  // checkpoint, diagnostic or output may read it until a step without run_ahead).
  bool ahead() const { return ahead_; }
  long long steps_run_ahead() const { return ahead_steps_; }

  double dt() const { return dt_; }
  double fluid_seconds() const { return fluid_s_; }  // wall time spent in fluid updates [s]

 private:
  void guard() const;
  World& w_;
  SolidModel& solid_;
  double dt_;
  FluidModel* fluid_ = nullptr;
  long long every_ = 1;
  Driver* driver_ = nullptr;
  bool guard_ = false;
  bool ahead_ = false;
  long long ahead_steps_ = 0;
  double max_speed2_ = std::numeric_limits<double>::infinity();
  double fluid_s_ = 0;
};

// A preparation stage's wall motion as a driver: the walls at x_ref + x(t - t0), their velocity
// by a central difference over one time step, y and vy held at the reference.
class WallMotion final : public Driver {
 public:
  WallMotion(std::function<double(double)> x, double t0, double h)
      : x_(std::move(x)), t0_(t0), h_(h) {}
  void setup(World&) override {}
  void apply(World& w, double t) override;
  DriveInfo info() const override { return {}; }

 private:
  std::function<double(double)> x_;
  double t0_, h_;
};

}  // namespace liquefy
