// dpp — dynamic pore pressure (paper Eqs. 13, 17, 19; physics.md §3), the paper's DPP mode:
//
//   phi beta dP'/dt = div(kappa/eta grad P') - div u_s,   P' = 0 at the level, dP'/dy = 0 at
//   the wall, periodic in x; force on grain i: -grad P' V_i / (1 - phi), plus buoyancy.
//
// Conservative finite volumes on the grid (liquefy/fluid_grid.hpp), integrated with CVODE (BDF,
// analytic sparse Jacobian, sparse LDL^T Newton solves). The source div u_s is computed from the grains at each
// coupling step; between samples it is linear in time (continuous right-hand side), and CVODE
// stops exactly at each coupling time (CVodeSetStopTime). `restart = true` holds it constant
// instead and re-initialises CVODE at each coupling step (docs/user-guide.md).
// Parameters: the common fluid keys, rtol [1], atol [Pa], max_steps, initial_pressure [Pa],
// restart.
#include <spdlog/spdlog.h>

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
        restart_(p.boolean("restart")) {}

  void setup(World& w, const PermeabilityLaw* perm) override {
    GridFluid::setup(w, perm);
    solver_ = std::make_unique<PressureDiffusion>(
        grid_, beta_, eta_, rtol_, atol_, max_steps_,
        restart_ ? SourceMode::Restart : SourceMode::Interpolate);
    solver_->set_pressure(std::vector<double>(grid_.size(), p_init_));
    p_ = solver_->pressure();
  }

  void summarize(Summary& s) const override {
    GridFluid::summarize(s);
    const auto& st = solver_->stats();
    s.set("fluid.cvode.advances", static_cast<long long>(st.advances));
    s.set("fluid.cvode.steps", static_cast<long long>(st.steps));
    s.set("fluid.cvode.rhs_evaluations", static_cast<long long>(st.rhs));
    s.set("fluid.cvode.jacobians", static_cast<long long>(st.jacobians));
    s.set("fluid.cvode.linear_setups", static_cast<long long>(st.linear_setups));
    s.set("fluid.cvode.error_test_failures", static_cast<long long>(st.failures));
  }

 protected:
  void solve(double t, double dt) override {
    solver_->set_coefficients(grid_.phi(), kappa());
    solver_->set_source(source());
    solver_->advance(t - dt, t);
    p_ = solver_->pressure();
  }
  bool drained() const override { return false; }

 private:
  double rtol_, atol_;
  long max_steps_;
  double p_init_;
  bool restart_;
  std::unique_ptr<PressureDiffusion> solver_;
};

void declare(OptionSet& o) {
  GridFluid::declare_common(o);
  o.integer("every", 20, "Advance the fluid every n solid steps (coupling interval)",
            Range::at_least(1))
      .real("rtol", 1e-3, "1", "CVODE relative tolerance", Range::positive())
      .real("atol", 1.0, "Pa", "CVODE absolute tolerance (P' reaches ~ 3e3 Pa)", Range::positive())
      .integer("max_steps", 5000, "CVODE steps allowed per coupling interval", Range::at_least(1))
      .real("initial_pressure", 0.0, "Pa", "Uniform P' at t = 0 (verification runs)")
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
