#pragma once
// Pore-pressure solvers on a FluidGrid (docs/model.md section 2, paper Eqs. 13 and 15), used by the dpp and
// drained plugins and driven directly by the verification tests.
//
// Finite volumes: L(P)_c = sum over faces T_f (P_nb - P_c) / h^2, T_f = kappa_f / eta with the
// harmonic mean of the two cells' kappa; periodic in x; no flow through the wall (y = 0);
// P' = 0 where the grid's surface rule puts it (liquefy/fluid_grid.hpp): the top face (the
// fluid level), half a cell from the top centres (CellAverage), or each column's bed surface,
// top_distance() from its top cell's centre (Bed); clear-water cells are decoupled at P' = 0.
//
//   transient (dpp):  phi beta dP/dt = L(P) - S,      S = div u_s (held over a coupling step)
//   drained:          L(P) = S
#include <memory>
#include <vector>

#include "liquefy/fluid_grid.hpp"
#include "liquefy/state.hpp"

namespace liquefy {

// Five-point operator coefficients per cell (P_w, P_e, P_s, P_n, P_c).
struct FvOperator {
  std::vector<double> w, e, s, n, c;
  void assemble(const FluidGrid& g, const std::vector<double>& kappa, double eta);
  void apply(const FluidGrid& g, const double* p, double* out) const;  // out = L(p)
};

struct DiffusionStats {
  long steps = 0, rhs = 0, jacobians = 0, linear_setups = 0, failures = 0, advances = 0;
  long newton_iterations = 0, newton_failures = 0;
};

// CVODE (BDF, variable order) with the analytic sparse (CSR) Jacobian; the Newton systems are
// solved by a sparse LDL^T of their symmetric form (Eigen, pattern analysed once).
// The source is known only at coupling times. Two ways to tell the integrator:
//   SourceMode::Interpolate (default): S(t) is linear between the last two samples, so the
//     right-hand side is continuous; CVODE keeps its history across coupling steps and stops
//     exactly at each (CVodeSetStopTime), never integrating past the newest sample.
//   SourceMode::Restart: S is held constant over the interval (a jump at each coupling time);
//     every advance starts with CVodeReInit so that no BDF history straddles the jump. Exact for
//     the piecewise-constant source, but each restart costs a fresh Jacobian factorisation and
//     a ramp-up from order 1.
enum class SourceMode { Interpolate, Restart };
class PressureDiffusion {
 public:
  PressureDiffusion(const FluidGrid& grid, double beta, double eta, double rtol, double atol,
                    long max_steps, SourceMode mode = SourceMode::Interpolate);
  ~PressureDiffusion();
  PressureDiffusion(const PressureDiffusion&) = delete;
  PressureDiffusion& operator=(const PressureDiffusion&) = delete;

  // Storage phi beta and the operator from porosity and permeability fields.
  void set_coefficients(const std::vector<double>& phi, const std::vector<double>& kappa);
  // The source sample at the end of the next advance (Interpolate: the previous sample is the
  // value at its start; Restart: held over the whole advance).
  void set_source(const std::vector<double>& s);
  // Integrates from t0 to t1. Throws liquefy::Error naming the time and the cell with the
  // largest local error when CVODE fails.
  void advance(double t0, double t1);
  // Sets the state (the next advance restarts CVODE from it).
  void set_pressure(const std::vector<double>& p);
  const std::vector<double>& pressure() const { return p_; }
  const DiffusionStats& stats() const { return stats_; }
  const FvOperator& op() const { return op_; }
  const std::vector<double>& storage() const { return storage_; }
  // Checkpoints. CVODE's history (its Nordsieck array, step and order) cannot be saved, so a
  // checkpoint is a restart point: save() writes P', the source samples and the counters, and
  // the next advance starts a fresh integrator from that state (the source's linear ramp
  // unchanged), here and in the run resumed by load(). A resumed run thus matches the
  // uninterrupted one with the same checkpoints bit for bit; a run with checkpoints differs from
  // one without by a restart of the integrator at each checkpoint (within rtol, like any
  // restart). exact_checkpoints() is false then (Interpolate mode).
  bool exact_checkpoints() const { return mode_ == SourceMode::Restart; }
  void save(StateOut& o);
  void load(StateIn& in);

 private:
  struct Cvode;
  friend struct Cvode;
  void make_cvode();
  const FluidGrid& g_;
  double beta_, eta_, rtol_, atol_;
  long max_steps_;
  bool fresh_ = false;  // make a new integrator at the next advance (after a checkpoint)
  std::vector<double> p_, source_, source_prev_, storage_;
  // phi beta when CVODE last evaluated the Jacobian: the Newton matrix's row scaling (its
  // factorisation and solves use this, not storage_, which changes at every coupling step)
  std::vector<double> jac_storage_;
  SourceMode mode_;
  bool started_ = false;
  double t_from_ = 0, t_to_ = 0;  // the interval of the current source ramp
  FvOperator op_;
  double h_last_ = 0;
  DiffusionStats stats_;
  std::unique_ptr<Cvode> cv_;
};

// Drained limit: L(P) = S per coupling step with a sparse Cholesky factorisation (Eigen) that is
// reused until the operator (kappa, and the surface with the Bed rule) has changed by more than
// `refactor_tol` (largest coefficient change relative to its row's diagonal) since it was
// factorised.
class DrainedPressure {
 public:
  DrainedPressure(const FluidGrid& grid, double eta, double refactor_tol);
  ~DrainedPressure();
  void set_permeability(const std::vector<double>& kappa);
  void solve(const std::vector<double>& source);
  const std::vector<double>& pressure() const { return p_; }
  long factorizations() const { return factorizations_; }
  long solves() const { return solves_; }
  // Checkpoints: P', the counters and the operator that was factorised (factorised again on
  // load: the same matrix, the same factor).
  void save(StateOut& o) const;
  void load(StateIn& in);

 private:
  struct Impl;
  void factorize();  // the operator in impl_
  const FluidGrid& g_;
  double eta_, tol_;
  bool factored_ = false;
  std::vector<double> p_;
  long factorizations_ = 0, solves_ = 0;
  std::unique_ptr<Impl> impl_;
};

}  // namespace liquefy
