#pragma once
// World state: grains in structure-of-arrays form, 2D (x, y, rotation about z), periodic in x.
// Grains are spheres in a monolayer: m = 4/3 pi r^3 rho_s, I = 2/5 m r^2 (docs/model.md section 1).
// Wall grains (the glued, shaken half-grains) have infinite mass: inv_m = inv_I = 0; the driver
// sets their position and velocity.
#include <cstdint>
#include <vector>

namespace liquefy {

enum class GrainKind : std::uint8_t { Free = 0, Wall = 1 };

struct World {
  // ---- per-grain arrays (every one listed in for_each_array) ----
  std::vector<double> x, y;          // centre [m]; x wrapped into [0, width) at list rebuilds
  std::vector<double> vx, vy;        // velocity [m/s]
  std::vector<double> theta, omega;  // angle [rad], angular velocity [rad/s]
  std::vector<double> r;             // radius [m]
  std::vector<double> m, inv_m;      // mass [kg] (the sphere's, also for walls), inverse (0 for walls)
  std::vector<double> inv_I;         // inverse moment of inertia [1/(kg m^2)] (0 for walls)
  std::vector<double> fx, fy, tq;    // contact force [N] and torque [N m] of the last evaluation
  std::vector<double> fx_ext, fy_ext;  // force set by the fluid model (buoyancy, drag) [N]
  std::vector<double> x_ref, y_ref;  // wall grains: position at zero drive displacement [m]
  std::vector<GrainKind> kind;
  std::vector<std::int64_t> id;      // stable identity, survives reordering

  // ---- global state ----
  double width = 0.8;          // periodic length in x [m]
  double gravity = -9.81;      // y component of gravity [m/s^2]
  double time = 0.0;           // simulated time [s]
  std::int64_t step = 0;
  // Preparation knobs (sedimentation only; 0 / 1 in production runs):
  double viscous_damping = 0.0;  // global damping of free grains' velocity [1/s]
  double friction_scale = 1.0;   // multiplies every contact law's friction coefficient [1]

  std::size_t size() const { return x.size(); }
  std::size_t count(GrainKind k) const;
  // Appends a grain of material density rho [kg/m^3]; returns its index. Ids are assigned in order.
  std::size_t add_grain(GrainKind k, double x0, double y0, double radius, double rho);
  // Reorders every per-grain array: new[i] = old[perm[i]].
  void permute(const std::vector<std::uint32_t>& perm);
  // Calls f(array) on each per-grain double array (this is the one place that lists them).
  template <class F>
  void for_each_array(F&& f) { arrays(*this, f); }
  template <class F>
  void for_each_array(F&& f) const { arrays(*this, f); }
  // Throws liquefy::Error when arrays disagree in length or a grain is unphysical.
  void validate() const;

 private:
  template <class W, class F>
  static void arrays(W& w, F& f) {
    for (auto* a : {&w.x, &w.y, &w.vx, &w.vy, &w.theta, &w.omega, &w.r, &w.m, &w.inv_m, &w.inv_I,
                    &w.fx, &w.fy, &w.tq, &w.fx_ext, &w.fy_ext, &w.x_ref, &w.y_ref})
      f(*a);
  }
};

inline double sphere_volume(double r) { return 4.18879020478639098 * r * r * r; }  // 4/3 pi r^3

}  // namespace liquefy
