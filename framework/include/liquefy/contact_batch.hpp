#pragma once
// A batch of touching pairs, structure of arrays, handed to a contact law once per step
// (version 2: angular inputs, torque outputs, the step context, strided history).
//
// Geometry convention: n points from grain i to grain j; t = (-n_y, n_x).
//   overlap  delta = r_i + r_j - |x_j - x_i|  (> 0 in the batch)
//   vn       d(delta)/dt = (v_i - v_j).n   (> 0 while approaching)
//   vt       tangential slip velocity of i's contact point relative to j's, along t:
//            (v_i - v_j).t + omega_i r_i + omega_j r_j   (symmetric under swapping i and j)
// The law writes fn (normal force magnitude, > 0 repulsive; force on i is -fn n) and ft (the
// tangential force on i along t; j receives -ft t). The solid adds the tangential force's torque
// r_i ft on i and r_j ft on j itself; a law that applies further torques (rolling resistance)
// writes them to torque_i / torque_j, which the solid zero-fills before the call.
//
// What a law needs beyond the always-present arrays it says once, in ContactLaw::needs(); the
// solid gathers angular inputs and applies torque outputs only for laws that ask.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace liquefy {

// The step a batch belongs to, set by the solid.
struct ContactStep {
  double dt = 0;        // solid time step [s]
  double friction = 0;  // the Coulomb coefficient to use: ContactLaw::friction() x
                        // World::friction_scale (preparation stages lower it) [1]
};

struct ContactNeeds {
  bool angular = false;  // radius_*, omega_*, inv_inertia_* filled
  bool torque = false;   // torque_i, torque_j zero-filled and applied
};

struct ContactBatch {
  std::vector<std::uint32_t> i, j;  // grain indices (world order at this step)
  std::vector<std::uint32_t> pair;  // neighbour-list slot (history(c) finds its values)
  std::vector<double> nx, ny, overlap, vn, vt, m_eff, r_eff;
  // Angular inputs (needs().angular): radii [m], angular velocities [rad/s], inverse moments of
  // inertia [1/(kg m^2)] (0 for wall grains) of i and j.
  std::vector<double> radius_i, radius_j, omega_i, omega_j, inv_inertia_i, inv_inertia_j;
  std::vector<double> fn, ft;
  std::vector<double> torque_i, torque_j;  // extra torques [N m] (needs().torque)
  ContactStep step;
  double* hist = nullptr;  // the neighbour list's history array (the law's history_size per pair)
  int stride = 0;

  std::size_t n = 0;  // contacts in the batch (arrays may be longer: capacity)

  std::size_t size() const { return n; }
  // The history values of contact c (history_size() of them), persistent while the pair touches
  // and zeroed when it separates.
  double* history(std::size_t c) const {
    return hist + static_cast<std::size_t>(pair[c]) * static_cast<std::size_t>(stride);
  }
  // Makes room for `cap` contacts without shrinking; the hot loop then writes by index.
  void ensure_capacity(std::size_t cap, ContactNeeds needs = {});
  void set(std::size_t c, std::uint32_t ii, std::uint32_t jj, std::uint32_t slot, double nxv,
           double nyv, double ov, double vnv, double vtv, double meff, double reff) {
    i[c] = ii; j[c] = jj; pair[c] = slot;
    nx[c] = nxv; ny[c] = nyv; overlap[c] = ov;
    vn[c] = vnv; vt[c] = vtv; m_eff[c] = meff; r_eff[c] = reff;
  }
};

}  // namespace liquefy
