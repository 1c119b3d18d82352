#pragma once
// Horizontally averaged profiles of the grain and fluid fields on the rows of a FluidGrid (paper
// Figs. 5, 6, 8), and their means over time windows (one or k shaking cycles; Figs. 8-10).
// Shared by the profiles and front diagnostics so that both see the same numbers.
//
// Per row (bottom row first, centres y = (k + 1/2) dy above the wall's centre line):
//   usx, usy    grain velocity, weighted by the solid volume each cell holds
//               (sum_cells V u / sum_cells V; 0 in an empty row)
//   phi         mean porosity of the row's cells
//   p           mean dynamic pore pressure P' [Pa] (0 without a pressure field)
//   grad_ratio  -dP'/dy / grad sigma0 at the row centre, the central difference of the row means
//               with FluidGrid::gradient's boundary rules (dP'/dy = 0 at the wall, P' = 0 on
//               the top face). ~1 where the fluid carries the grains' weight, ~0 when drained.
#include <vector>

#include "liquefy/fluid_grid.hpp"
#include "liquefy/roles.hpp"
#include "liquefy/state.hpp"

namespace liquefy {

struct RowProfiles {
  std::vector<double> y, usx, usy, phi, p, grad_ratio;
  // across the row's bed cells: the standard deviation of P' about the row's mean [Pa] and the
  // root mean square of the compaction source div u_s [1/s] (grid-scale noise: issue 28, item 5;
  // row_profiles(..., noise = true))
  std::vector<double> p_sd, div_rms;
  std::size_t rows() const { return y.size(); }
  void resize(std::size_t n);  // all fields to n zeros
  friend void state_fields(StateOut& a, const RowProfiles& r) {
    a(r.y, r.usx, r.usy, r.phi, r.p, r.grad_ratio, r.p_sd, r.div_rms);
  }
  friend void state_fields(StateIn& a, RowProfiles& r) {
    a(r.y, r.usx, r.usy, r.phi, r.p, r.grad_ratio, r.p_sd, r.div_rms);
  }
};

// The profiles of a grid whose deposit() is current; `pressure` may be null (HPP). noise: also
// p_sd and div_rms (the profiles diagnostic's; left zero otherwise, as the front and probes
// diagnostics sample every coupling step and read neither).
RowProfiles row_profiles(const FluidGrid& g, const std::vector<double>* pressure,
                         double grad_sigma0, bool noise = false);

// The reference state of the theory (paper Sec. V): measured at the start of the run.
struct LayerReference {
  double phi0 = 0;         // mean monolayer porosity of the layer (measure_layer) [1]
  double height = 0;       // layer height above the wall's centre line [m]
  double rho_s = 0;        // grain density [kg/m^3]
  double rho_f = 0;        // fluid density [kg/m^3] (0 without a fluid)
  double grad_sigma0 = 0;  // (1 - phi0)(rho_s - rho_f) g, Eq. 6 [Pa/m]
  double r2_mean = 0;      // mean squared radius of the free grains [m^2]
  double kappa0 = 0;       // the permeability law at phi0 and r2_mean [m^2] (0 without one)
  double eta = 0;          // viscosity [Pa s] (0 without Darcy flow)
  double u_sy0 = 0;        // kappa0 / eta * grad sigma0, Eq. 22 (magnitude) [m/s]
  // sigma0 at height y: the static effective stress grad_sigma0 (height - y), 0 above the layer.
  double sigma0(double y) const { return y < height ? grad_sigma0 * (height - y) : 0.0; }
};
LayerReference layer_reference(const World& w, const FluidModel* fluid, double column_width);

// Means of RowProfiles over consecutive windows of length W from the first sample: a window
// closes with the first sample at or after its end (that sample is its last); its time t_mid()
// is the mean of its samples' times. A window of 0 passes every sample through. Also keeps the root mean square of usx over the
// window (the horizontal velocity amplitude is sqrt(2) times it for a sinusoidal motion).
class WindowedProfiles {
 public:
  explicit WindowedProfiles(double window = 0) : window_(window) {}
  // Adds a sample; true when it closed a window: mean(), usx_rms() and t_mid() are then that
  // window's (until the next add()).
  bool add(double t, const RowProfiles& r);
  const RowProfiles& mean() const { return mean_; }
  const std::vector<double>& usx_rms() const { return rms_; }
  double t_mid() const { return t_mid_; }
  std::size_t samples_in_window() const { return last_count_; }

 private:
  double window_;
  bool open_ = false;
  double t_end_ = 0, t_mid_ = 0, sum_t_ = 0;
  std::size_t count_ = 0, last_count_ = 0;
  RowProfiles sum_, mean_;
  std::vector<double> sum_sq_, rms_;
  template <class A, class S>
  static void fields(A& a, S& w) {
    a(w.window_, w.open_, w.t_end_, w.t_mid_, w.sum_t_, w.count_, w.last_count_, w.sum_, w.mean_, w.sum_sq_, w.rms_);
  }
  friend void state_fields(StateOut& a, const WindowedProfiles& w) { fields(a, w); }
  friend void state_fields(StateIn& a, WindowedProfiles& w) { fields(a, w); }
};

}  // namespace liquefy
