#pragma once
// The theory's closed forms (paper Sec. V; docs/model.md sections 5-6), in one place for `check`'s report,
// the front tracker and the tests. Signs: u_sy is the magnitude of the grains' settling speed
// (downward), u_front the front's upward speed.
namespace liquefy::theory {

// Eq. 6: the effective-stress gradient of the undisturbed layer, (1 - phi0)(rho_s - rho_f) g [Pa/m].
inline double grad_sigma0(double phi0, double rho_s, double rho_f, double g) {
  return (1 - phi0) * (rho_s - rho_f) * g;
}
// Eq. 22: the settling speed of grains carried by the fluid, kappa0 / eta grad sigma0 [m/s].
inline double settling_speed(double kappa0, double eta, double grad_sigma0) {
  return kappa0 / eta * grad_sigma0;
}
// Eq. 21: the initial compaction rate of the layer-average porosity, -u_sy (1 - phi0) / h [1/s].
inline double compaction_rate(double u_sy, double phi0, double height) {
  return -u_sy * (1 - phi0) / height;
}
// Eq. 25: the compaction front's speed, (1 - phi0) / (phi0 - phi_c) u_sy [m/s] (phi0 > phi_c).
inline double front_speed(double u_sy, double phi0, double phi_c) {
  return (1 - phi0) / (phi0 - phi_c) * u_sy;
}

}  // namespace liquefy::theory
