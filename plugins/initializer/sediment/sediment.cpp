// sediment — the paper's packing preparation (Sec. III B): grains with diameters uniform in
// [d_min, d_max] are rained from a loose lattice onto a wall of glued half-grains, settled,
// shaken gently (0.53 s at Gamma = 0.042 in the paper) and relaxed.
//
// Stages, each run with the scenario's own solid and contact law:
//   1. deposit   gravity reduced for buoyancy (g (1 - rho_f/rho_s), rho_f the scenario's [fluid]
//                rho_f, dry without a fluid), friction scaled by
//                deposit_friction (1 = a plain deposit; lower gives denser beds, see
//                docs/validation.md for why the paper packing keeps 1), global viscous damping
//   2. settle    full friction, same damping, until the kinetic energy is small
//   3. shake     X = A sin(omega t) at shake_gamma for shake_time, no global damping
//   4. relax     wall at rest for relax_time, no global damping
// Wall: discs side by side at y = 0 spanning the width exactly (sizes rescaled to fit); their
// upper halves form the rough floor. Save the result with [run] save_packing.
#include <cmath>
#include <random>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

#include <spdlog/spdlog.h>

namespace liquefy {
namespace {

struct Spot {
  double x, y, r;
};

constexpr double kMaxWallGrains = 1e7;  // as [initializer] count's bound: ~2 GB of grains

class Sediment final : public Initializer {
 public:
  Sediment(const Params& p, const PluginContext& ctx)
      : p_(p), log_(ctx.log), rho_f_(ctx.fluid_density) {
    if (p.has("fluid_density")) {  // retired: [fluid] rho_f sets the buoyancy
      double old = 0;
      if (!read_number(p.string("fluid_density"), old) || old != rho_f_)
        p.fail("fluid_density", "retired: the scenario's [fluid] rho_f (" + std::to_string(rho_f_) +
                                    " kg/m^3, 0 without a [fluid]) sets the buoyancy while preparing; "
                                    "set [fluid] rho_f instead");
    }
    const double L = p.real("width"), dmin = p.real("d_min"), dmax = p.real("d_max");
    p.require(dmax >= dmin, "d_max", "must be >= d_min");
    p.require(L >= 8 * dmax, "width", "must hold at least 8 of the largest grains");
    // The wall is width / d_mean glued grains: an absurd width is refused before allocating.
    const double wall_grains = L / (0.5 * (dmin + dmax));
    if (!(wall_grains <= kMaxWallGrains)) {
      std::ostringstream m;
      m << "would make " << wall_grains << " wall grains (width / mean diameter); at most "
        << kMaxWallGrains << " (a layer " << kMaxWallGrains * 0.5 * (dmin + dmax) << " m wide)";
      p.fail("width", m.str());
    }
    std::mt19937_64 rng(static_cast<std::uint64_t>(p.integer("seed")));
    std::uniform_real_distribution<double> dist(dmin, dmax);
    // wall: diameters drawn until they span L, rescaled to span it exactly
    std::vector<double> dw;
    double sum = 0;
    while (sum < L) {
      dw.push_back(dmax > dmin ? dist(rng) : dmin);
      sum += dw.back();
    }
    if (std::abs(sum - dw.back() - L) < std::abs(sum - L)) {
      sum -= dw.back();
      dw.pop_back();
    }
    double x = 0;
    for (double d : dw) {
      const double ds = d * L / sum;
      wall_.push_back({x + 0.5 * ds, 0.0, 0.5 * ds});
      x += ds;
    }
    // free grains: square lattice (spacing > d_max) with jitter, above the wall
    const double a = 1.04 * dmax;
    const auto ncol = static_cast<std::size_t>(std::floor(L / a));
    const double ax = L / static_cast<double>(ncol);
    const double y0 = dmax + 0.2 * dmax;
    const auto n = static_cast<std::size_t>(p.integer("count"));
    for (std::size_t i = 0; i < n; ++i) {
      const double d = dmax > dmin ? dist(rng) : dmin;
      const double jit = 0.25 * (a - d);
      std::uniform_real_distribution<double> j(-jit, jit);
      const double xx = (static_cast<double>(i % ncol) + 0.5) * ax + j(rng);
      const double yy = y0 + static_cast<double>(i / ncol) * a + j(rng);
      free_.push_back({xx, yy, 0.5 * d});
    }
  }

  GrainEstimate estimate() const override {
    GrainEstimate e{free_.size(), wall_.size(), 0.5 * p_.real("d_min"), 0.5 * p_.real("d_max"),
                    p_.real("density")};
    e.r_mean = 0.25 * (p_.real("d_min") + p_.real("d_max"));
    return e;  // height and porosity are known only once the bed is deposited
  }

  void initialize(World& w, InitContext& ctx) override {
    const double rho = p_.real("density"), rho_f = rho_f_;
    w.width = p_.real("width");
    for (const auto& s : wall_) w.add_grain(GrainKind::Wall, s.x, s.y, s.r, rho);
    for (const auto& s : free_) w.add_grain(GrainKind::Free, s.x, s.y, s.r, rho);
    const double g_full = w.gravity;
    w.gravity = g_full * (1.0 - rho_f / rho);
    auto still = [](double) { return 0.0; };
    auto report = [&](const char* stage) {
      auto m = measure_layer(w, 2 * 0.5 * (p_.real("d_min") + p_.real("d_max")));
      log_->info("{:8s} done: kinetic energy {:.3e} J, height {:.4f} m, porosity {:.4f} "
                 "(bulk {:.4f})",
                 stage, ctx.kinetic_energy(), m.height, m.porosity, m.bulk_porosity);
      return m;
    };
    w.viscous_damping = p_.real("damping");
    w.friction_scale = p_.real("deposit_friction");
    // Deposit in chunks until the bed is at rest (kinetic energy per grain below rest_energy)
    // or deposit_time is spent: restoring friction on a moving bed would freeze it loose.
    const double chunk = 0.05, e_rest = p_.real("rest_energy") * static_cast<double>(free_.size());
    double spent = 0;
    while (spent < p_.real("deposit_time")) {
      const double h = std::min(chunk, p_.real("deposit_time") - spent);
      ctx.advance(h, still);
      spent += h;
      if (ctx.kinetic_energy() < e_rest) break;
    }
    deposit_ = report("deposit");
    log_->info("deposit took {:.2f} s of simulated time", spent);
    w.friction_scale = 1.0;
    ctx.advance(p_.real("settle_time"), still);
    settle_ = report("settle");
    w.viscous_damping = 0.0;
    const double A = p_.real("shake_amplitude"), G = p_.real("shake_gamma");
    double X_end = 0;  // the wall rests where the shaking left it (no jump back to X = 0)
    if (G > 0 && p_.real("shake_time") > 0) {
      const double om = std::sqrt(G * std::abs(g_full) / A), T = p_.real("shake_time");
      ctx.advance(T, [A, om](double s) { return A * std::sin(om * s); });
      X_end = A * std::sin(om * T);
      report("shake");
    }
    ctx.advance(p_.real("relax_time"), [X_end](double) { return X_end; });
    final_ = report("relax");
    for (std::size_t i = 0; i < w.size(); ++i) {
      w.theta[i] = 0;
      if (w.kind[i] == GrainKind::Wall) w.x_ref[i] = w.x[i];  // later drives start from here
    }
    w.gravity = g_full;
  }

  void summarize(Summary& s) const override {
    s.set("packing.phi_after_deposit", deposit_.porosity);
    s.set("packing.phi_after_settle", settle_.porosity);
    s.set("packing.phi0", final_.porosity);
    s.set("packing.phi0_bulk", final_.bulk_porosity);
    s.set("packing.height_m", final_.height);
  }

 private:
  Params p_;
  std::shared_ptr<spdlog::logger> log_;
  double rho_f_;  // the scenario's [fluid] rho_f (0: dry): buoyancy while preparing
  std::vector<Spot> wall_, free_;
  LayerMeasure deposit_, settle_, final_;
};

void declare(OptionSet& o) {
  o.integer("count", 2240, "Number of free grains", Range::between(1, 10000000))
      .real("width", 0.8, "m", "Periodic width L", Range::positive())
      .real("d_min", 0.008, "m", "Smallest grain diameter", Range::positive())
      .real("d_max", 0.012, "m", "Largest grain diameter", Range::positive())
      .real("density", 2640.0, "kg/m^3", "Grain density rho_s", Range::positive())
      .integer("seed", 12345, "Random seed for sizes and lattice jitter")
      .retired("fluid_density", "the scenario's [fluid] rho_f sets the buoyancy while preparing")
      .real("deposit_friction", 1.0, "1",
            "Friction scale while depositing (1: a plain deposit, the default; 0: frictionless, densest)",
            Range::between(0, 1))
      .real("damping", 5.0, "1/s", "Global viscous damping while depositing and settling",
            Range::non_negative())
      .real("deposit_time", 2.0, "s", "Longest deposit stage (it ends once the bed is at rest)",
            Range::non_negative())
      .real("rest_energy", 1e-8, "J", "Kinetic energy per grain below which the deposit is at rest",
            Range::positive())
      .real("settle_time", 0.1, "s", "Duration of the settle stage (full friction)",
            Range::non_negative())
      .real("shake_gamma", 0.042, "1", "Gentle shaking: Gamma (0 = no shaking)",
            Range::non_negative())
      .real("shake_amplitude", 0.0431e-2, "m", "Gentle shaking: amplitude", Range::positive())
      .real("shake_time", 0.53, "s", "Gentle shaking: duration", Range::non_negative())
      .real("relax_time", 0.2, "s", "Relaxation after shaking", Range::non_negative());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext& ctx) {
  return std::make_unique<Sediment>(p, ctx);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("sediment", ::liquefy::Role::Initializer,
               "Rain grains onto a glued half-grain wall, settle, shake gently, relax (paper's "
               "preparation)",
               ::liquefy::declare, ::liquefy::create)
