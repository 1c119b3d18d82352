#include "liquefy/pressure.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_linearsolver.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "liquefy/error.hpp"

namespace liquefy {

// ------------------------------------------------------------------ operator

void FvOperator::assemble(const FluidGrid& g, const std::vector<double>& kappa, double eta) {
  const std::size_t nx = g.nx(), ny = g.ny(), cells = g.size();
  for (auto* v : {&w, &e, &s, &n, &c}) v->assign(cells, 0.0);
  const double ix2 = 1.0 / (g.dx() * g.dx()), iy2 = 1.0 / (g.dy() * g.dy());
  auto harm = [](double a, double b) { return a + b > 0 ? 2 * a * b / (a + b) : 0.0; };
  const bool bed = g.surface_rule() == SurfaceRule::Bed;
  for (std::size_t iy = 0; iy < ny; ++iy)
    for (std::size_t ix = 0; ix < nx; ++ix) {
      const std::size_t k = g.index(ix, iy);
      const double kc = kappa[k];
      const CellRole r = g.role(k);
      if (r == CellRole::Clear) {
        // clear water above the bed: P' = 0, held by a coupling to zero on a cell's diffusion
        // time (a cell that was bed at the last step relaxes; no neighbour sees it)
        c[k] = -2.0 * kc / eta * iy2;
        continue;
      }
      const std::size_t kw = g.index((ix + nx - 1) % nx, iy), ke = g.index((ix + 1) % nx, iy);
      // no flow between the bed and the clear water beside it (the drainage is vertical)
      w[k] = bed && g.role(kw) == CellRole::Clear ? 0.0 : harm(kc, kappa[kw]) / eta * ix2;
      e[k] = bed && g.role(ke) == CellRole::Clear ? 0.0 : harm(kc, kappa[ke]) / eta * ix2;
      s[k] = iy > 0 ? harm(kc, kappa[g.index(ix, iy - 1)]) / eta * iy2 : 0.0;  // no flow
      double top = 0;
      if (r == CellRole::Top)  // P' = 0 at the top face (dy/2 away) or the bed surface
        top = bed ? kc / eta / (g.dy() * g.top_distance(ix)) : 2.0 * kc / eta * iy2;
      this->n[k] = r == CellRole::Bulk ? harm(kc, kappa[g.index(ix, iy + 1)]) / eta * iy2 : 0.0;
      c[k] = -(w[k] + e[k] + s[k] + this->n[k] + top);
    }
}

void FvOperator::apply(const FluidGrid& g, const double* p, double* out) const {
  const std::size_t nx = g.nx(), ny = g.ny();
  for (std::size_t iy = 0; iy < ny; ++iy)
    for (std::size_t ix = 0; ix < nx; ++ix) {
      const std::size_t k = g.index(ix, iy);
      double v = c[k] * p[k] + w[k] * p[g.index((ix + nx - 1) % nx, iy)] +
                 e[k] * p[g.index((ix + 1) % nx, iy)];
      if (iy > 0) v += s[k] * p[g.index(ix, iy - 1)];
      if (iy + 1 < ny) v += n[k] * p[g.index(ix, iy + 1)];
      out[k] = v;
    }
}

// Row k of the operator as sorted (column, value) pairs.
static int operator_row(const FluidGrid& g, const FvOperator& op, std::size_t k,
                        std::array<std::pair<std::size_t, double>, 5>& row) {
  const std::size_t nx = g.nx(), ny = g.ny(), ix = k % nx, iy = k / nx;
  int m = 0;
  row[m++] = {k, op.c[k]};
  row[m++] = {g.index((ix + nx - 1) % nx, iy), op.w[k]};
  row[m++] = {g.index((ix + 1) % nx, iy), op.e[k]};
  if (iy > 0) row[m++] = {g.index(ix, iy - 1), op.s[k]};
  if (iy + 1 < ny) row[m++] = {g.index(ix, iy + 1), op.n[k]};
  std::sort(row.begin(), row.begin() + m);
  return m;
}

// ------------------------------------------------------------------ linear solver
// CVODE's Newton matrix M = I - gamma J with J = D^-1 L (D = phi beta, L the symmetric FV
// operator) is, row-scaled by D, the symmetric positive definite K = D - gamma L. This custom
// SUNLinearSolver factorises K with Eigen's sparse LDL^T, analysing the (fixed) pattern once:
// SUNDIALS' KLU wrapper redoes its symbolic analysis after every CVodeReInit, i.e. at every
// coupling step, which cost more than the rest of the fluid step together.
struct SymmetricLdlt {
  const std::vector<double>* storage = nullptr;
  Eigen::SparseMatrix<double> K;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  bool analysed = false;
  bool in_place = false;  // K's pattern is A's: values written in place, not rebuilt
  std::vector<int> slot;  // A's k-th value (row-major) -> its index in K's value array
  Eigen::VectorXd rhs;

  static SymmetricLdlt* self(SUNLinearSolver S) { return static_cast<SymmetricLdlt*>(S->content); }
  static SUNLinearSolver_Type type(SUNLinearSolver) { return SUNLINEARSOLVER_DIRECT; }
  static SUNLinearSolver_ID id(SUNLinearSolver) { return SUNLINEARSOLVER_CUSTOM; }
  static int initialize(SUNLinearSolver) { return SUNLS_SUCCESS; }
  static int setup(SUNLinearSolver S, SUNMatrix A) {
    auto* me = self(S);
    const auto n = static_cast<int>(SUNSparseMatrix_Rows(A));
    const sunindextype* rp = SUNSparseMatrix_IndexPointers(A);
    const sunindextype* ci = SUNSparseMatrix_IndexValues(A);
    const sunrealtype* v = SUNSparseMatrix_Data(A);
    const std::vector<double>& st = *me->storage;
    if (me->in_place && (n != me->K.rows() || static_cast<std::size_t>(rp[n]) != me->slot.size())) {
      me->in_place = false;  // (another pattern: build it again, and analyse it again)
      me->analysed = false;
    }
    if (!me->in_place) {
      std::vector<Eigen::Triplet<double>> t;
      t.reserve(static_cast<std::size_t>(rp[n]));
      for (int r = 0; r < n; ++r)
        for (sunindextype k = rp[r]; k < rp[r + 1]; ++k)
          t.emplace_back(r, static_cast<int>(ci[k]), v[k] * st[static_cast<std::size_t>(r)]);
      me->K.resize(n, n);
      me->K.setFromTriplets(t.begin(), t.end());
      me->K.makeCompressed();
      // The pattern is fixed: the next setups write each value of A, scaled, straight into its
      // slot of K (found once here), instead of building and sorting triplets. The same value in
      // the same place as setFromTriplets puts it: the same factorisation, bit for bit.
      me->in_place = me->K.nonZeros() == rp[n];
      me->slot.assign(static_cast<std::size_t>(rp[n]), 0);
      const int* outer = me->K.outerIndexPtr();
      const int* inner = me->K.innerIndexPtr();
      for (int r = 0; r < n && me->in_place; ++r)
        for (sunindextype k = rp[r]; k < rp[r + 1]; ++k) {
          const int c = static_cast<int>(ci[k]);  // entry (r, c): column c's rows are sorted
          const int* at = std::lower_bound(inner + outer[c], inner + outer[c + 1], r);
          if (at == inner + outer[c + 1] || *at != r) {
            me->in_place = false;  // (a merged duplicate: keep building from triplets)
            break;
          }
          me->slot[static_cast<std::size_t>(k)] = static_cast<int>(at - inner);
        }
    } else {
      double* kv = me->K.valuePtr();
      for (int r = 0; r < n; ++r)
        for (sunindextype k = rp[r]; k < rp[r + 1]; ++k)
          kv[me->slot[static_cast<std::size_t>(k)]] = v[k] * st[static_cast<std::size_t>(r)];
    }
    if (!me->analysed) {
      me->ldlt.analyzePattern(me->K);
      me->analysed = true;
    }
    me->ldlt.factorize(me->K);
    return me->ldlt.info() == Eigen::Success ? SUNLS_SUCCESS : SUNLS_LUFACT_FAIL;
  }
  static int solve(SUNLinearSolver S, SUNMatrix, N_Vector x, N_Vector b, sunrealtype) {
    auto* me = self(S);
    const auto n = static_cast<Eigen::Index>(me->storage->size());
    const double* bb = N_VGetArrayPointer(b);
    me->rhs.resize(n);
    for (Eigen::Index k = 0; k < n; ++k) me->rhs[k] = bb[k] * (*me->storage)[static_cast<std::size_t>(k)];
    Eigen::Map<Eigen::VectorXd> xx(N_VGetArrayPointer(x), n);
    xx = me->ldlt.solve(me->rhs);
    return SUNLS_SUCCESS;
  }
  static int free_solver(SUNLinearSolver S) {
    delete self(S);
    S->content = nullptr;
    SUNLinSolFreeEmpty(S);
    return SUNLS_SUCCESS;
  }
  static SUNLinearSolver create(SUNContext ctx, const std::vector<double>* storage) {
    SUNLinearSolver S = SUNLinSolNewEmpty(ctx);
    if (!S) return nullptr;
    auto* me = new SymmetricLdlt();
    me->storage = storage;
    S->content = me;
    S->ops->gettype = &type;
    S->ops->getid = &id;
    S->ops->initialize = &initialize;
    S->ops->setup = &setup;
    S->ops->solve = &solve;
    S->ops->free = &free_solver;
    return S;
  }
};

// ------------------------------------------------------------------ CVODE

struct PressureDiffusion::Cvode {
  SUNContext ctx = nullptr;
  N_Vector y = nullptr;
  void* mem = nullptr;
  SUNMatrix A = nullptr;
  SUNLinearSolver LS = nullptr;
  std::string last_error;
  Cvode() = default;
  Cvode(const Cvode&) = delete;
  Cvode& operator=(const Cvode&) = delete;
  ~Cvode();

  static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* ud) {
    auto* self = static_cast<PressureDiffusion*>(ud);
    const double* p = N_VGetArrayPointer(y);
    double* f = N_VGetArrayPointer(ydot);
    self->op_.apply(self->g_, p, f);
    const std::size_t n = self->g_.size();
    const auto& S = self->source_;
    if (self->mode_ == SourceMode::Interpolate && self->t_to_ > self->t_from_) {
      const double a = std::clamp((t - self->t_from_) / (self->t_to_ - self->t_from_), 0.0, 1.0);
      const auto& S0 = self->source_prev_;
      for (std::size_t k = 0; k < n; ++k)
        f[k] = (f[k] - (S0[k] + a * (S[k] - S0[k]))) / self->storage_[k];
    } else {
      for (std::size_t k = 0; k < n; ++k) f[k] = (f[k] - S[k]) / self->storage_[k];
    }
    ++self->stats_.rhs;
    return 0;
  }

  static int jac(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* ud, N_Vector, N_Vector,
                 N_Vector) {
    auto* self = static_cast<PressureDiffusion*>(ud);
    const FluidGrid& g = self->g_;
    // J = D^-1 L with today's D = phi beta; CVODE keeps it for up to 51 steps, and the linear
    // solver scales M = I - gamma J back by the same D (K = D - gamma L: symmetric)
    self->jac_storage_ = self->storage_;
    sunindextype* rp = SUNSparseMatrix_IndexPointers(J);
    sunindextype* ci = SUNSparseMatrix_IndexValues(J);
    sunrealtype* v = SUNSparseMatrix_Data(J);
    std::array<std::pair<std::size_t, double>, 5> row;
    sunindextype nz = 0;
    for (std::size_t k = 0; k < g.size(); ++k) {
      rp[k] = nz;
      const int m = operator_row(g, self->op_, k, row);
      for (int q = 0; q < m; ++q) {
        ci[nz] = static_cast<sunindextype>(row[q].first);
        v[nz] = row[q].second / self->jac_storage_[k];
        ++nz;
      }
    }
    rp[g.size()] = nz;
    ++self->stats_.jacobians;
    return 0;
  }

  static void on_error(int, const char* module, const char* function, char* msg, void* ud) {
    auto* cv = static_cast<Cvode*>(ud);
    cv->last_error = std::string(module) + "/" + function + ": " + msg;
  }
};

PressureDiffusion::PressureDiffusion(const FluidGrid& grid, double beta, double eta, double rtol,
                                     double atol, long max_steps, SourceMode mode)
    : g_(grid), beta_(beta), eta_(eta), rtol_(rtol), atol_(atol), max_steps_(max_steps), mode_(mode) {
  p_.assign(g_.size(), 0.0);
  source_.assign(g_.size(), 0.0);
  source_prev_.assign(g_.size(), 0.0);
  storage_.assign(g_.size(), beta_);
  op_.assemble(g_, std::vector<double>(g_.size(), 0.0), eta_);
  make_cvode();
}

PressureDiffusion::Cvode::~Cvode() {
  if (mem) CVodeFree(&mem);
  if (LS) SUNLinSolFree(LS);
  if (A) SUNMatDestroy(A);
  if (y) N_VDestroy(y);
  if (ctx) SUNContext_Free(&ctx);
}

void PressureDiffusion::make_cvode() {
  cv_.reset();
  cv_ = std::make_unique<Cvode>();
  const auto n = static_cast<sunindextype>(g_.size());
  auto check = [](bool ok, const char* what) {
    if (!ok) throw Error(std::string("CVODE set-up failed: ") + what);
  };
  check(SUNContext_Create(nullptr, &cv_->ctx) == 0, "SUNContext_Create");
  cv_->y = N_VNew_Serial(n, cv_->ctx);
  check(cv_->y, "N_VNew_Serial");
  N_VConst(0.0, cv_->y);
  cv_->mem = CVodeCreate(CV_BDF, cv_->ctx);
  check(cv_->mem, "CVodeCreate");
  check(CVodeSetErrHandlerFn(cv_->mem, &Cvode::on_error, cv_.get()) == CV_SUCCESS, "error handler");
  check(CVodeInit(cv_->mem, &Cvode::rhs, 0.0, cv_->y) == CV_SUCCESS, "CVodeInit");
  check(CVodeSetUserData(cv_->mem, this) == CV_SUCCESS, "CVodeSetUserData");
  check(CVodeSStolerances(cv_->mem, rtol_, atol_) == CV_SUCCESS, "tolerances");
  check(CVodeSetMaxNumSteps(cv_->mem, max_steps_) == CV_SUCCESS, "max steps");
  cv_->A = SUNSparseMatrix(n, n, 5 * n, CSR_MAT, cv_->ctx);
  check(cv_->A, "SUNSparseMatrix");
  jac_storage_ = storage_;
  cv_->LS = SymmetricLdlt::create(cv_->ctx, &jac_storage_);
  check(cv_->LS, "linear solver");
  check(CVodeSetLinearSolver(cv_->mem, cv_->LS, cv_->A) == CV_SUCCESS, "linear solver");
  check(CVodeSetJacFn(cv_->mem, &Cvode::jac) == CV_SUCCESS, "Jacobian");
  // A new Newton matrix when gamma = h / l1 has grown to more than twice its value at the last
  // factorisation (dgmax_lsetup = 1; CVODE's default, 0.3, also refactorises after a shrink by
  // 30 %), besides CVODE's own triggers: the first step after a (re)initialisation, every 20
  // steps, a failed Newton iteration or error test. Each coupling interval ends at a stop time,
  // which shortens its last step, restored in the next interval: with the default that cost
  // about two factorisations per interval, the largest part of the fluid's cost
  // (docs/performance.md). A stale gamma changes the Newton iterates, not the error control.
  constexpr double kGammaGrowthBeforeSetup = 1.0;
  check(CVodeSetDeltaGammaMaxLSetup(cv_->mem, kGammaGrowthBeforeSetup) == CV_SUCCESS,
        "gamma change before a new Newton matrix");
  fresh_ = false;
}

PressureDiffusion::~PressureDiffusion() = default;

void PressureDiffusion::save(StateOut& o) {
  o(p_, source_, source_prev_, storage_, started_, t_from_, t_to_, h_last_, stats_);
  fresh_ = true;  // a restart point: the next advance begins from p_ with a new integrator
}

void PressureDiffusion::load(StateIn& in) {
  in(p_, source_, source_prev_, storage_, started_, t_from_, t_to_, h_last_, stats_);
  if (p_.size() != g_.size() || source_.size() != g_.size() || source_prev_.size() != g_.size() ||
      storage_.size() != g_.size())
    throw Error(in.what() + ": the pore-pressure state does not fit the grid");
  fresh_ = true;
}

void PressureDiffusion::set_coefficients(const std::vector<double>& phi,
                                         const std::vector<double>& kappa) {
  // phi beta per cell (clear water's porosity is 1)
  for (std::size_t k = 0; k < g_.size(); ++k)
    storage_[k] = g_.role(k) == CellRole::Clear ? beta_ : std::max(phi[k], 0.05) * beta_;
  op_.assemble(g_, kappa, eta_);
}

void PressureDiffusion::set_pressure(const std::vector<double>& p) {
  p_ = p;
  started_ = false;  // the next advance restarts from this state
}

void PressureDiffusion::set_source(const std::vector<double>& s) {
  source_prev_ = started_ ? source_ : s;
  source_ = s;
}

void PressureDiffusion::advance(double t0, double t1) {
  if (!(t1 > t0)) return;
  // After a checkpoint: a new integrator from p_ (the source's ramp goes on: started_ is kept).
  const bool fresh = fresh_;
  if (fresh) make_cvode();
  double* y = N_VGetArrayPointer(cv_->y);
  const bool restart = mode_ == SourceMode::Restart || !started_ || fresh;
  t_from_ = t0;
  t_to_ = t1;
  if (restart) {
    // Restart: the source jumped at t0, so the BDF history must not straddle it (and the
    // pressure may have been set from outside).
    std::copy(p_.begin(), p_.end(), y);
    CVodeReInit(cv_->mem, t0, cv_->y);
    // Start from the last interval's step rather than CVODE's conservative estimate.
    if (h_last_ > 0) CVodeSetInitStep(cv_->mem, std::min(h_last_, t1 - t0));
    started_ = true;
  }
  CVodeSetStopTime(cv_->mem, t1);
  // CVODE's counters since its (re)initialisation: steps, factorisations, error-test failures,
  // Newton iterations, Newton failures
  auto counters = [this] {
    std::array<long, 5> c{};
    CVodeGetNumSteps(cv_->mem, &c[0]);
    CVodeGetNumLinSolvSetups(cv_->mem, &c[1]);
    CVodeGetNumErrTestFails(cv_->mem, &c[2]);
    CVodeGetNonlinSolvStats(cv_->mem, &c[3], &c[4]);
    return c;
  };
  const std::array<long, 5> before = restart ? std::array<long, 5>{} : counters();
  sunrealtype t = t0;
  cv_->last_error.clear();
  const int flag = CVode(cv_->mem, t1, cv_->y, &t, CV_NORMAL);
  const std::array<long, 5> after = counters();
  stats_.steps += after[0] - before[0];
  stats_.linear_setups += after[1] - before[1];
  stats_.failures += after[2] - before[2];
  stats_.newton_iterations += after[3] - before[3];
  stats_.newton_failures += after[4] - before[4];
  ++stats_.advances;
  if (flag < 0) {
    // Name the cell where CVODE's weighted local error is largest.
    N_Vector ele = N_VClone(cv_->y), ew = N_VClone(cv_->y);
    CVodeGetEstLocalErrors(cv_->mem, ele);
    CVodeGetErrWeights(cv_->mem, ew);
    const double* a = N_VGetArrayPointer(ele);
    const double* b = N_VGetArrayPointer(ew);
    std::size_t worst = 0;
    double wv = -1;
    for (std::size_t k = 0; k < g_.size(); ++k)
      if (std::abs(a[k] * b[k]) > wv) {
        wv = std::abs(a[k] * b[k]);
        worst = k;
      }
    N_VDestroy(ele);
    N_VDestroy(ew);
    char* name = CVodeGetReturnFlagName(flag);
    std::ostringstream m;
    m << "pore-pressure solver (CVODE) failed with " << name << " at t = " << t << " s (advancing "
      << t0 << " -> " << t1 << " s); largest local error in cell (" << worst % g_.nx() << ", "
      << worst / g_.nx() << ") at x = " << (static_cast<double>(worst % g_.nx()) + 0.5) * g_.dx()
      << " m, y = " << g_.yc(worst / g_.nx()) << " m";
    if (!cv_->last_error.empty()) m << ": " << cv_->last_error;
    std::free(name);
    throw Error(m.str());
  }
  std::copy(y, y + g_.size(), p_.begin());
  sunrealtype hl = 0;
  CVodeGetLastStep(cv_->mem, &hl);
  h_last_ = hl;
}

// ------------------------------------------------------------------ drained (Eigen)

struct DrainedPressure::Impl {
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  FvOperator op;    // the factorised operator
  FvOperator next;  // the current one (kept: no allocation per coupling step)
};

DrainedPressure::DrainedPressure(const FluidGrid& grid, double eta, double refactor_tol)
    : g_(grid), eta_(eta), tol_(refactor_tol), impl_(std::make_unique<Impl>()) {
  p_.assign(g_.size(), 0.0);
}

DrainedPressure::~DrainedPressure() = default;

void DrainedPressure::set_permeability(const std::vector<double>& kappa) {
  // The operator depends on kappa and, with the Bed surface rule, on the surface: compare the
  // new coefficients with the factorised ones (relative to each row's diagonal).
  FvOperator& next = impl_->next;
  next.assemble(g_, kappa, eta_);
  if (factored_) {
    const FvOperator& o = impl_->op;
    double change = 0;
    for (std::size_t k = 0; k < kappa.size(); ++k) {
      const double d = std::abs(o.c[k]);
      const double m = std::max({std::abs(next.c[k] - o.c[k]), std::abs(next.n[k] - o.n[k]),
                                 std::abs(next.s[k] - o.s[k]), std::abs(next.e[k] - o.e[k]),
                                 std::abs(next.w[k] - o.w[k])});
      change = std::max(change, d > 0 ? m / d : (m > 0 ? HUGE_VAL : 0.0));
    }
    if (change <= tol_) return;  // reuse the factorisation
  }
  std::swap(impl_->op, next);
  factorize();
  ++factorizations_;
}

void DrainedPressure::factorize() {
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(5 * g_.size());
  std::array<std::pair<std::size_t, double>, 5> row;
  for (std::size_t k = 0; k < g_.size(); ++k) {
    const int m = operator_row(g_, impl_->op, k, row);
    for (int q = 0; q < m; ++q)
      t.emplace_back(static_cast<int>(k), static_cast<int>(row[q].first), -row[q].second);
  }
  const auto n = static_cast<Eigen::Index>(g_.size());
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(t.begin(), t.end());  // -L: symmetric positive definite (Dirichlet top)
  impl_->ldlt.compute(A);
  if (impl_->ldlt.info() != Eigen::Success)
    throw Error("drained pressure: factorisation of the Poisson operator failed");
  factored_ = true;
}

void DrainedPressure::save(StateOut& o) const {
  const FvOperator& op = impl_->op;
  o(p_, factored_, op.w, op.e, op.s, op.n, op.c, factorizations_, solves_);
}

void DrainedPressure::load(StateIn& in) {
  FvOperator& op = impl_->op;
  in(p_, factored_, op.w, op.e, op.s, op.n, op.c, factorizations_, solves_);
  const std::size_t n = g_.size();
  if (p_.size() != n || (factored_ && (op.w.size() != n || op.e.size() != n || op.s.size() != n ||
                                       op.n.size() != n || op.c.size() != n)))
    throw Error(in.what() + ": the drained pressure state does not fit the grid");
  if (factored_) factorize();  // the operator that was factorised: the same factor
}

void DrainedPressure::solve(const std::vector<double>& source) {
  Eigen::Map<const Eigen::VectorXd> s(source.data(), static_cast<Eigen::Index>(source.size()));
  Eigen::VectorXd x = impl_->ldlt.solve(-s);  // -L P = -S
  std::copy(x.data(), x.data() + x.size(), p_.begin());
  ++solves_;
}

}  // namespace liquefy
