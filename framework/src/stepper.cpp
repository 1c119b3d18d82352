#include "liquefy/stepper.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "liquefy/error.hpp"

namespace liquefy {

using Clock = std::chrono::steady_clock;

void Stepper::prime() {
  ahead_ = false;
  if (driver_) driver_->apply(w_, w_.time);
  if (fluid_) fluid_->update(w_, w_.time, 0.0);
  solid_.compute_forces(w_, dt_);
}

void Stepper::step(bool run_ahead) {
  if (!ahead_) solid_.first_half(w_, dt_);
  if (driver_) driver_->apply(w_, w_.time + dt_);
  if (fluid_ && (w_.step + 1) % every_ == 0) {
    const auto t0 = Clock::now();
    fluid_->update(w_, w_.time + dt_, dt_ * static_cast<double>(every_));
    fluid_s_ += std::chrono::duration<double>(Clock::now() - t0).count();
  }
  const bool guard_due = guard_ && (w_.step + 1) % 16 == 0;
  ahead_ = false;  // (a throw below leaves no half step claimed)
  if (run_ahead && !guard_due) {
    solid_.forces_second_and_next_first_half(w_, dt_);
    ahead_ = true;
    ++ahead_steps_;
  } else {
    solid_.forces_and_second_half(w_, dt_);
  }
  w_.time += dt_;
  ++w_.step;
  if (guard_due) guard();
}

// A blow-up (non-finite state, a grain faster than max_speed, a non-finite pore pressure) stops
// the run naming step, time and grain or cell, instead of "completing" with a layer 8 m high.
// Cheap: every 16 steps, one pass over the grains.
void Stepper::guard() const {
  const World& w = w_;
  for (std::size_t i = 0; i < w.size(); ++i) {
    if (w.kind[i] != GrainKind::Free) continue;
    const double spin = w.omega[i] * w.r[i];  // surface speed of the spin
    const double v2 = std::max(w.vx[i] * w.vx[i] + w.vy[i] * w.vy[i], spin * spin);
    const bool finite = std::isfinite(w.x[i]) && std::isfinite(w.y[i]) && std::isfinite(v2) &&
                        std::isfinite(w.omega[i]);
    if (finite && v2 <= max_speed2_) continue;
    std::ostringstream m;
    m.precision(4);
    m << "blow-up at step " << w.step << ", t = " << w.time << " s: grain " << w.id[i] << " at (x, y) = ("
      << w.x[i] << ", " << w.y[i] << ") m ";
    if (finite)
      m << "moves at " << std::sqrt(v2) << " m/s, above [run] max_speed = " << std::sqrt(max_speed2_)
        << " m/s (the time step or a force is unstable; `liquefy check` prints dt/t_c)";
    else
      m << "has a non-finite state (v = (" << w.vx[i] << ", " << w.vy[i] << ") m/s, omega = " << w.omega[i]
        << " 1/s)";
    throw Error(m.str());
  }
  if (fluid_) {
    const std::string e = fluid_->state_error();
    if (!e.empty()) {
      std::ostringstream m;
      m << "blow-up at step " << w.step << ", t = " << w.time << " s: " << e;
      throw Error(m.str());
    }
  }
}

void WallMotion::apply(World& w, double t) {
  const double X = x_(t - t0_);
  const double V = (x_(t - t0_ + h_) - x_(t - t0_ - h_)) / (2 * h_);
  for (std::size_t i = 0; i < w.size(); ++i)
    if (w.kind[i] == GrainKind::Wall) {
      w.x[i] = w.x_ref[i] + X;
      w.vx[i] = V;
      w.y[i] = w.y_ref[i];
      w.vy[i] = 0;
    }
}

}  // namespace liquefy
