#pragma once
// A batch of touching pairs, structure of arrays, handed to a contact law once per step.
// Geometry convention: n points from grain i to grain j; t = (-n_y, n_x).
//   overlap  delta = r_i + r_j - |x_j - x_i|  (> 0 in the batch)
//   vn       d(delta)/dt = (v_i - v_j).n   (> 0 while approaching)
//   vt       tangential slip velocity of i's contact point relative to j's, along t:
//            (v_i - v_j).t + omega_i r_i + omega_j r_j   (symmetric under swapping i and j)
// The law writes fn (normal force magnitude, > 0 repulsive; force on i is -fn n) and ft (the
// tangential force on i along t; j receives -ft t). Torque on both grains is r ft.
#include <cstdint>
#include <vector>

namespace liquefy {

struct ContactBatch {
  std::vector<std::uint32_t> i, j;  // grain indices (world order at this step)
  std::vector<std::uint32_t> pair;  // neighbour-list slot: history lives at hist[pair * stride]
  std::vector<double> nx, ny, overlap, vn, vt, m_eff, r_eff;
  std::vector<double> fn, ft;
  double* hist = nullptr;  // the neighbour list's history array (stride = law's history_size)
  int stride = 0;
  double friction_scale = 1.0;  // World::friction_scale, for preparation stages

  std::size_t n = 0;  // contacts in the batch (arrays may be longer: capacity)

  std::size_t size() const { return n; }
  // Makes room for `cap` contacts without shrinking; the hot loop then writes by index.
  void ensure_capacity(std::size_t cap);
  void set(std::size_t c, std::uint32_t ii, std::uint32_t jj, std::uint32_t slot, double nxv,
           double nyv, double ov, double vnv, double vtv, double meff, double reff) {
    i[c] = ii; j[c] = jj; pair[c] = slot;
    nx[c] = nxv; ny[c] = nyv; overlap[c] = ov;
    vn[c] = vnv; vt[c] = vtv; m_eff[c] = meff; r_eff[c] = reff;
  }
};

}  // namespace liquefy
