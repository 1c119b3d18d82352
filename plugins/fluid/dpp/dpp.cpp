// dpp — dynamic pore pressure (paper Eqs. 13, 17, 19; docs/model.md section 2), the paper's DPP mode:
//
//   phi beta dP'/dt = div(kappa/eta grad P') - div u_s,   P' = 0 at the level, dP'/dy = 0 at
//   the wall, periodic in x; force on grain i: -grad P' V_i / (1 - phi), plus buoyancy.
//
// Conservative finite volumes on the grid (liquefy/fluid_grid.hpp), integrated with CVODE (BDF,
// analytic sparse Jacobian, sparse LDL^T Newton solves). The source div u_s is computed from the grains at each
// coupling step; between samples it is linear in time (continuous right-hand side), and CVODE
// stops exactly at each coupling time (CVodeSetStopTime). `restart = true` holds it constant
// instead and re-initialises CVODE at each coupling step (docs/user-guide.md).
// `integrator = euler` replaces CVODE by one forward-Euler step per coupling interval dt_c (the
// choice of several peer codes): stable only while r = dt_c |lambda_max| / 8 <= 1/4, lambda_max
// the largest eigenvalue of L / (phi beta) (D dt_c / h^2 on a uniform grid, D = kappa /
// (eta phi beta)); `check` (from phi0) and the run (every 100 coupling steps)
// refuse a larger r unless `allow_unstable = true` (the stability tests, which show the failure).
// Parameters: the common fluid keys (allow_unstable among them), rtol [1], atol [Pa],
// max_steps, initial_pressure [Pa], restart, integrator.
#include <spdlog/spdlog.h>

#include <cmath>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/grid_fluid.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"
#include "liquefy/pressure.hpp"

namespace liquefy {
namespace {

class Dpp final : public GridFluid {
 public:
  Dpp(const Params& p, const PluginContext& ctx)
      : GridFluid(p, ctx.log, "dpp"), rtol_(p.real("rtol")), atol_(p.real("atol")),
        max_steps_(p.integer("max_steps")), p_init_(p.real("initial_pressure")),
        restart_(p.boolean("restart")), euler_(p.string("integrator") == "euler") {}

  void setup(World& w, const PermeabilityLaw* perm) override {
    GridFluid::setup(w, perm);
    solver_ = std::make_unique<PressureDiffusion>(
        grid_, beta_, eta_, rtol_, atol_, max_steps_,
        restart_ ? SourceMode::Restart : SourceMode::Interpolate);
    solver_->set_pressure(std::vector<double>(grid_.size(), p_init_));
    p_ = solver_->pressure();
  }

  // Checkpoints: the grid state, then the solver's (a restart point of CVODE: pressure.hpp).
  bool checkpoints_exact() const override { return euler_ || solver_->exact_checkpoints(); }
  void save_state(StateOut& o) override {
    save_grid_state(o);
    o(max_r_, euler_steps_);
    solver_->save(o);
  }
  void restore(World&, const PermeabilityLaw* perm, StateIn& in) override {
    restore_grid_state(perm, in);
    solver_ = std::make_unique<PressureDiffusion>(
        grid_, beta_, eta_, rtol_, atol_, max_steps_,
        restart_ ? SourceMode::Restart : SourceMode::Interpolate);
    in(max_r_, euler_steps_);
    solver_->load(in);
  }

  std::string check_report(const FluidCheckInput& in) const override {
    std::string r = GridFluid::check_report(in);
    if (!euler_ || in.permeability == nullptr) return r;
    // The layer's estimate at phi0; the run checks the real operator every 100 coupling steps.
    const CheckState cs = check_state(in);
    const double number = cs.D * cs.dtc / (cs.dx * cs.dx);
    std::ostringstream o;
    o.precision(4);
    o << "  explicit      forward Euler, r = D dt_c / h^2 = " << number
      << " at the layer's phi0 (stable up to 0.25; with surface = cell-average the loose cells near the surface raise it, 2.2x "
         "on the small test layer, and the run checks the real operator every 100 coupling steps)\n";
    if (number > 0.25 && !allow_unstable_)
      params_.fail("integrator", "euler needs r = D dt_c / h^2 <= 0.25, here " + std::to_string(number) +
                                     ": lower [fluid] every (or coupling_interval) or [run] dt, or use integrator = cvode "
                                     "(allow_unstable = true runs it anyway, to see the failure)");
    return r + o.str();
  }

  void summarize(Summary& s) const override {
    GridFluid::summarize(s);
    if (euler_) {
      s.set("fluid.euler.max_r", max_r_);
      return;
    }
    const auto& st = solver_->stats();
    s.set("fluid.cvode.advances", static_cast<long long>(st.advances));
    s.set("fluid.cvode.steps", static_cast<long long>(st.steps));
    s.set("fluid.cvode.rhs_evaluations", static_cast<long long>(st.rhs));
    s.set("fluid.cvode.jacobians", static_cast<long long>(st.jacobians));
    s.set("fluid.cvode.linear_setups", static_cast<long long>(st.linear_setups));
    s.set("fluid.cvode.error_test_failures", static_cast<long long>(st.failures));
    s.set("fluid.cvode.newton_iterations", static_cast<long long>(st.newton_iterations));
    s.set("fluid.cvode.newton_failures", static_cast<long long>(st.newton_failures));
  }

 protected:
  void solve(double t, double dt) override {
    solver_->set_coefficients(grid_.model_phi(), kappa());
    if (euler_) {
      // One forward-Euler step: P += dt (L(P) - S) / (phi beta), after the stability number.
      const FvOperator& op = solver_->op();
      const auto& st = solver_->storage();
      const std::vector<double>& s = source();
      // Stability: forward Euler on dP/dt = M P (M = L / phi beta, similar to a symmetric
      // negative matrix) is stable while dt |lambda_max(M)| <= 2. r = dt |lambda_max| / 8 is
      // D dt / h^2 on a uniform grid (limit 1/4). lambda_max by power iteration, at the first
      // step and every 100 coupling steps (the field moves slowly); Gershgorin in between would
      // refuse stable runs (it overestimates near the loose surface).
      if (euler_steps_++ % 100 == 0) {
        const double r = dt * largest_eigenvalue(op, st) / 8;
        max_r_ = std::max(max_r_, r);
        if (r > 0.25 && !allow_unstable_) {
          std::ostringstream m;
          m << "integrator = euler: r = dt_c |lambda_max| / 8 = " << r << " > 0.25 at t = " << t
            << " s (D dt_c / h^2 on a uniform grid): the explicit step is unstable; lower [fluid] every (or coupling_interval) "
               "or [run] dt, or use integrator = cvode";
          params_.fail("integrator", m.str());
        }
      }
      lp_.resize(grid_.size());
      op.apply(grid_, p_.data(), lp_.data());
      for (std::size_t k = 0; k < grid_.size(); ++k) p_[k] += dt * (lp_[k] - s[k]) / st[k];
      return;
    }
    solver_->set_source(source());
    try {
      solver_->advance(t - dt, t);
    } catch (const Error& e) {  // name what the user can change
      throw Error(std::string("[fluid] dpp: ") + e.what() +
                  " (the solver's controls: [fluid] rtol, atol, max_steps, every; a blow-up of the "
                  "grains shows here first: `liquefy check` prints dt/t_c)");
    }
    p_ = solver_->pressure();
  }
  bool drained() const override { return false; }

 private:
  double rtol_, atol_;
  long max_steps_;
  double p_init_;
  bool restart_, euler_;
  double max_r_ = 0;
  long euler_steps_ = 0;
  std::vector<double> lp_, v_, w_;

  // |lambda_max| of L / (phi beta) by power iteration from a checkerboard (the mode that goes
  // unstable first), 200 iterations; it converges from below (on the Terzaghi column it gives
  // r = 0.2399 where D dt / h^2 = 0.24).
  double largest_eigenvalue(const FvOperator& op, const std::vector<double>& st) {
    const std::size_t n = grid_.size();
    v_.resize(n);
    w_.resize(n);
    for (std::size_t k = 0; k < n; ++k)
      v_[k] = ((k % grid_.nx() + k / grid_.nx()) % 2 ? 1.0 : -1.0) * (1.0 + 1e-3 * static_cast<double>(k % 7));
    double lambda = 0;
    for (int it = 0; it < 200; ++it) {
      op.apply(grid_, v_.data(), w_.data());
      double num = 0, den = 0;
      for (std::size_t k = 0; k < n; ++k) {
        w_[k] /= st[k];
        num += w_[k] * w_[k];
        den += v_[k] * v_[k];
      }
      lambda = std::sqrt(num / den);
      const double inv = 1.0 / std::sqrt(num);
      for (std::size_t k = 0; k < n; ++k) v_[k] = w_[k] * inv;
    }
    return lambda;
  }
  std::unique_ptr<PressureDiffusion> solver_;
};

void declare(OptionSet& o) {
  GridFluid::declare_common(o);
  o.integer("every", 20, "Advance the fluid every n solid steps (coupling interval)",
            Range::at_least(1))
      .real("rtol", 1e-3, "1", "CVODE relative tolerance", Range::between(1e-14, 0.5))
      .real("atol", 1.0, "Pa", "CVODE absolute tolerance (P' reaches ~ 3e3 Pa)", Range::between(1e-20, 1e20))
      .integer("max_steps", 5000, "CVODE steps allowed per coupling interval", Range::at_least(1))
      .real("initial_pressure", 0.0, "Pa", "Uniform P' at t = 0 (verification runs)",
            Range::between(-1e8, 1e8))
      .string("integrator", "cvode",
              "cvode: implicit BDF with error control (default); euler: one explicit forward-Euler "
              "step per coupling interval, stable for D dt_c / h^2 <= 1/4",
              {"cvode", "euler"})
      .boolean("restart", false,
               "Hold the source constant over each coupling interval and restart CVODE at every "
               "coupling step (exact for that source, slower); default: the source is linear "
               "between coupling samples and CVODE runs on");
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext& ctx) {
  return std::make_unique<Dpp>(p, ctx);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("dpp", ::liquefy::Role::Fluid,
               "Dynamic pore pressure: transient diffusion with the compaction source, CVODE "
               "(BDF, sparse LDL^T), drag on the grains",
               ::liquefy::declare, ::liquefy::create)
