#include "liquefy/simulation.hpp"

#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/dist_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <fstream>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/file_lock.hpp"
#include "liquefy/version.hpp"
#include "sha256.hpp"

namespace fs = std::filesystem;

namespace liquefy {

namespace {

// SIGINT and SIGTERM during a run stop it between two steps: the outputs are flushed, the
// summary is written with "status": "interrupted at t = ...", and the process then dies by the
// same signal (a shell, a batch system or the matrix runner sees what it sent).
volatile std::sig_atomic_t g_stop_signal = 0;
extern "C" void on_stop_signal(int sig) { g_stop_signal = sig; }

struct StopSignals {
  using Handler = void (*)(int);
  Handler old_int, old_term;
  StopSignals() {
    g_stop_signal = 0;
    old_int = std::signal(SIGINT, on_stop_signal);
    old_term = std::signal(SIGTERM, on_stop_signal);
    // a signal the parent chose to ignore (nohup, a background job's SIGINT) stays ignored
    if (old_int == SIG_IGN) std::signal(SIGINT, SIG_IGN);
    if (old_term == SIG_IGN) std::signal(SIGTERM, SIG_IGN);
  }
  ~StopSignals() {
    std::signal(SIGINT, old_int == SIG_ERR ? SIG_DFL : old_int);
    std::signal(SIGTERM, old_term == SIG_ERR ? SIG_DFL : old_term);
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
};

const char* stop_signal_name(int sig) { return sig == SIGINT ? "SIGINT" : "SIGTERM"; }

}  // namespace

// Throughput assumed by `liquefy check` for its wall-time estimate: the single-thread figure
// measured by bench/dem-throughput on the paper layer (4.27e7, docs/performance.md), rounded
// down; fluid coupling adds ~20-30 % (docs/validation.md).
static constexpr double kAssumedParticleStepsPerSecond = 4.0e7;

namespace {

using Clock = std::chrono::steady_clock;


}  // namespace

struct Simulation::Impl {
  const ResolvedScenario& scenario;
  const PluginRegistry& registry;
  std::shared_ptr<spdlog::logger> log;
  std::shared_ptr<spdlog::sinks::dist_sink_mt> sinks;
  const Params& run;

  std::unique_ptr<SolidModel> solid;
  std::unique_ptr<ContactLaw> law;
  std::unique_ptr<FluidModel> fluid;
  std::unique_ptr<PermeabilityLaw> permeability;
  long long fluid_every = 1;
  std::unique_ptr<Driver> driver;
  std::unique_ptr<Initializer> init;
  struct Diag {
    std::string name;
    std::unique_ptr<Diagnostic> obj;
    double interval = 0;
    long long every = 0;
    double next = 0;
    TimeSeries series;
    std::unique_ptr<DiagnosticContext> ctx;
    const Params* params = nullptr;  // its section, for error messages
  };
  std::vector<Diag> diags;

  World world;
  double dt = 0;
  bool solid_ready = false;
  double fluid_s = 0, diagnostics_s = 0;  // wall time in fluid updates and diagnostics [s]

  Impl(const ResolvedScenario& s, const PluginRegistry& r, std::shared_ptr<spdlog::logger> l)
      : scenario(s), registry(r), log(std::move(l)), run(s.find("run")->params) {
    max_speed2 = run.real("max_speed") * run.real("max_speed");
    sinks = std::make_shared<spdlog::sinks::dist_sink_mt>();
    for (auto& sink : log->sinks()) sinks->add_sink(sink);
  }

  template <class T>
  std::unique_ptr<T> make(const ResolvedSection& sec) {
    PluginContext ctx;
    ctx.log = std::make_shared<spdlog::logger>(sec.name, sinks);
    ctx.log->set_level(log->level());
    ctx.instance = sec.name;
    return plugin_cast<T>(registry.create(*sec.plugin, sec.params, ctx),
                          "[" + sec.name + "] " + sec.plugin->manifest->name);
  }

  void ensure_solid() {
    if (solid_ready) return;
    world.validate();
    solid->setup(world, *law);
    solid_ready = true;
  }

  // The runtime guard: a blow-up (non-finite state, a grain faster than [run] max_speed, a
  // non-finite pore pressure) stops the run naming step, time and grain or cell, instead of
  // "completing" with a layer 8 m high. Cheap: every 16 steps, one pass over the free grains.
  double max_speed2 = 0;
  void guard() const {
    if (world.step % 16 != 0) return;
    const World& w = world;
    for (std::size_t i = 0; i < w.size(); ++i) {
      if (w.kind[i] != GrainKind::Free) continue;
      const double spin = w.omega[i] * w.r[i];  // surface speed of the spin
      const double v2 = std::max(w.vx[i] * w.vx[i] + w.vy[i] * w.vy[i], spin * spin);
      const bool finite = std::isfinite(w.x[i]) && std::isfinite(w.y[i]) && std::isfinite(v2) &&
                          std::isfinite(w.omega[i]);
      if (finite && v2 <= max_speed2) continue;
      std::ostringstream m;
      m.precision(4);
      m << "blow-up at step " << w.step << ", t = " << w.time << " s: grain " << w.id[i] << " at (x, y) = ("
        << w.x[i] << ", " << w.y[i] << ") m ";
      if (finite)
        m << "moves at " << std::sqrt(v2) << " m/s, above [run] max_speed = " << std::sqrt(max_speed2)
          << " m/s (the time step or a force is unstable; `liquefy check` prints dt/t_c)";
      else
        m << "has a non-finite state (v = (" << w.vx[i] << ", " << w.vy[i] << ") m/s, omega = " << w.omega[i]
          << " 1/s)";
      throw Error(m.str());
    }
    if (fluid) {
      const std::string e = fluid->state_error();
      if (!e.empty()) {
        std::ostringstream m;
        m << "blow-up at step " << w.step << ", t = " << w.time << " s: " << e;
        throw Error(m.str());
      }
    }
  }

  // One velocity-Verlet step; wall kinematics from the driver (or an initializer's motion).
  template <class Walls>
  void step(Walls&& walls, bool with_fluid) {
    solid->first_half(world, dt);
    walls(world.time + dt);
    if (with_fluid && fluid && (world.step + 1) % fluid_every == 0) {
      const auto t0 = Clock::now();
      fluid->update(world, world.time + dt, dt * static_cast<double>(fluid_every));
      fluid_s += std::chrono::duration<double>(Clock::now() - t0).count();
    }
    solid->compute_forces(world, dt);
    solid->second_half(world, dt);
    world.time += dt;
    ++world.step;
    guard();
  }
};

Simulation::Simulation(const ResolvedScenario& s, const PluginRegistry& r,
                       std::shared_ptr<spdlog::logger> log)
    : impl_(std::make_unique<Impl>(s, r, std::move(log))) {
  auto& I = *impl_;
  I.law = I.make<ContactLaw>(*s.find("contact"));
  I.solid = I.make<SolidModel>(*s.find("solid"));
  I.init = I.make<Initializer>(*s.find("initializer"));
  if (auto* pm = s.find("permeability")) I.permeability = I.make<PermeabilityLaw>(*pm);
  if (auto* f = s.find("fluid")) {
    I.fluid = I.make<FluidModel>(*f);
    I.fluid_every = f->params.integer("every");
    if (I.fluid->needs_permeability() && !I.permeability) {
      std::string valid;
      for (const auto& n : r.names(Role::Permeability)) valid += " " + n;
      throw Error(s.file.string() + ": fluid plugin '" + f->plugin->manifest->name +
                  "' needs a [permeability] section (plugin =" + valid + ")");
    }
  }
  if (auto* d = s.find("driver")) I.driver = I.make<Driver>(*d);
  for (const auto* d : s.with_prefix("diagnostic")) {
    Impl::Diag diag;
    diag.name = d->name.substr(std::string("diagnostic.").size());
    diag.obj = I.make<Diagnostic>(*d);
    diag.interval = d->params.real("interval");
    diag.every = d->params.integer("every");
    diag.params = &d->params;
    I.diags.push_back(std::move(diag));
  }

  // Derived figures and the cross-field rule on the time step, before anything is allocated.
  auto& F = figures_;
  GrainEstimate est = I.init->estimate();
  F.free_grains = est.free;
  F.wall_grains = est.wall;
  F.dt_auto = I.run.real("dt") == 0.0;
  if (est.free == 0) {
    // No free grain, no collision (a fluid column for verification): the step is the user's.
    if (F.dt_auto)
      I.run.fail("dt", "the scene has no free grains, so no collision time sets the step: give [run] dt");
    F.dt = I.run.real("dt");
  } else {
    F.r_min = est.r_min;
    F.r_max = est.r_max;
    F.m_min = sphere_volume(est.r_min) * est.density;
    // The shortest collision: two of the smallest free grains (a wall counts as infinite mass,
    // which lengthens the contact).
    F.collision_time = I.law->collision_time(0.5 * F.m_min, 0.5 * F.r_min);
    if (!(std::isfinite(F.collision_time) && F.collision_time > 0)) {
      std::ostringstream m;
      m << "[contact] " << s.find("contact")->plugin->manifest->name
        << ": no finite collision time for the two smallest grains (m_eff = " << 0.5 * F.m_min
        << " kg, r_eff = " << 0.5 * F.r_min << " m): the contact is overdamped (lower its damping) "
        << "or has no stiffness, and no stable time step follows from it";
      throw Error(m.str());
    }
    F.dt = F.dt_auto ? I.run.real("dt_factor") * I.law->stiffness_time(F.m_min, F.r_min)
                     : I.run.real("dt");
    F.dt_ratio = F.dt / F.collision_time;
    const double m_eff = 0.5 * F.m_min, r_eff = 0.5 * F.r_min;
    const double w = 1.0 / I.law->stiffness_time(m_eff, r_eff), c = I.law->damping_rate(m_eff, r_eff);
    F.dt_stable_pair = I.solid->stable_step(w, c);
    F.dt_stable_chain = I.solid->stable_step(std::sqrt(2.0) * w, 2.0 * c);
    if (!(F.dt < F.dt_stable_chain) && !I.run.boolean("allow_unstable")) {
      std::ostringstream m;
      m << "time step past the integrator's stability limit: dt = " << F.dt << " s against "
        << F.dt_stable_chain << " s for a chain of the smallest grains (" << F.dt_stable_pair
        << " s for a pair; a bed blows up in between: docs/speed-accuracy.md); "
        << "[run] allow_unstable = true runs it anyway, to see the failure";
      I.run.fail(F.dt_auto ? "dt_factor" : "dt", m.str());
    }
  }
  if (est.free > 0 && !(F.dt_ratio <= I.run.real("max_dt_ratio"))) {
    std::ostringstream m;
    m << "time step above the stable limit: dt = " << F.dt << " s is " << F.dt_ratio
      << " of the smallest collision time " << F.collision_time << " s (at most "
      << I.run.real("max_dt_ratio") << " allowed by [run] max_dt_ratio)";
    I.run.fail(F.dt_auto ? "dt_factor" : "dt", m.str());
  }
  if (I.driver) F.drive = I.driver->info();
  if (F.drive.omega > 0) {
    F.frequency = F.drive.omega / (2 * M_PI);
    F.period = 1.0 / F.frequency;
  }
  F.duration = I.run.real("duration");
  // A step count that no run could reach (or that overflows): a duration or a step far off.
  if (!(F.duration / F.dt <= 1e12)) {
    std::ostringstream m;
    m << "duration " << F.duration << " s at dt = " << F.dt << " s is " << F.duration / F.dt
      << " steps, more than 1e12 (years of wall time)" << (F.dt_auto ? "; the automatic dt follows [contact] from the stiffness" : "");
    I.run.fail("duration", m.str());
  }
  F.steps = static_cast<long long>(std::ceil(F.duration / F.dt - 1e-9));
  F.estimated_rate = kAssumedParticleStepsPerSecond;
  if (I.fluid) {
    FluidCheckInput in;
    in.height = est.height;
    in.porosity = est.porosity;
    in.r_mean = est.r_mean;
    in.rho_s = est.density;
    in.gravity = I.run.real("gravity");
    in.dt = F.dt;
    in.every = I.fluid_every;
    in.period = F.drive.omega > 0 ? 2 * M_PI / F.drive.omega : 0.0;
    in.permeability = I.permeability.get();
    fluid_report_ = I.fluid->check_report(in);
  }
  F.estimated_wall_s = static_cast<double>(F.steps) * static_cast<double>(F.free_grains) /
                       F.estimated_rate;
  I.dt = F.dt;

  // Diagnostics: the framework's schedule against the time step, then their own checks.
  DiagnosticCheck dc;
  dc.fluid = static_cast<bool>(I.fluid);
  dc.fluid_grid = I.fluid && I.fluid->has_grid();
  dc.layer_depth = I.fluid && I.fluid->level() > 0 ? I.fluid->level() : est.height;
  dc.dt = F.dt;
  dc.duration = F.duration;
  dc.period = F.period;
  for (auto& d : I.diags) {
    if (d.every == 0 && d.interval < F.dt) {
      std::ostringstream m;
      m << "output interval " << d.interval << " s is shorter than the time step " << F.dt
        << " s (give an interval >= dt, or every = N steps)";
      d.params->fail("interval", m.str());
    }
    dc.interval = d.every > 0 ? static_cast<double>(d.every) * F.dt : d.interval;
    try {
      d.obj->check(dc);
    } catch (const Unavailable& e) {
      if (d.params->string("unavailable") == "fail")
        throw Error(s.file.string() + ": " + e.what() + " (set [diagnostic." + d.name +
                    "] unavailable = skip, or plugin = none)");
      skipped_.push_back(e.what());
      d.obj.reset();
    }
  }
  I.diags.erase(std::remove_if(I.diags.begin(), I.diags.end(), [](const Impl::Diag& d) { return !d.obj; }),
                I.diags.end());
  if (s.find("permeability") && I.fluid && !I.fluid->needs_permeability())
    notes_.push_back("[permeability] " + std::string(s.find("permeability")->plugin->manifest->name) +
                     " is not used: the fluid model " + s.find("fluid")->plugin->manifest->name +
                     " has no Darcy flow");
  if (s.find("permeability") && !I.fluid)
    notes_.push_back("[permeability] is not used: the scenario has no [fluid]");
}

Simulation::~Simulation() = default;

void Simulation::log_to(const fs::path& file) {
  auto sink = std::make_shared<spdlog::sinks::basic_file_sink_mt>(file.string());
  impl_->log->sinks().push_back(sink);
  impl_->sinks->add_sink(sink);
  impl_->log->flush_on(spdlog::level::info);  // a run stopped part way keeps its log
}

std::string Simulation::check_report() const {
  const auto& F = figures_;
  const auto& s = impl_->scenario;
  std::ostringstream o;
  o.precision(4);
  o << "scenario        " << s.file.string() << "\n";
  for (const auto& sec : s.sections)
    if (sec.plugin)
      o << "  [" << sec.name << "] " << sec.plugin->manifest->name << "  ("
        << sec.plugin->library.filename().string() << ")\n";
  o << "grains          " << F.free_grains << " free + " << F.wall_grains << " wall, radius "
    << F.r_min << " .. " << F.r_max << " m, m_min = " << F.m_min << " kg\n";
  o << "collision time  " << F.collision_time << " s (two smallest grains)\n";
  o << "time step       " << F.dt << " s" << (F.dt_auto ? " (automatic)" : "") << ", dt/t_c = "
    << F.dt_ratio << "\n";
  if (F.free_grains > 0 && std::isfinite(F.dt_stable_chain))
    o << "stability       dt is " << F.dt / F.dt_stable_chain << " of the integrator's limit for a chain of the "
      << "smallest grains (" << F.dt_stable_chain << " s; a pair: " << F.dt_stable_pair << " s)\n";
  if (F.drive.omega > 0)
    o << "shaking         Gamma = " << F.drive.gamma << ", f = " << F.frequency
      << " Hz, T = " << F.period << " s, A = " << F.drive.amplitude << " m\n";
  else
    o << "shaking         none\n";
  o << "run length      " << F.duration << " s = " << F.steps << " steps";
  if (F.period > 0) o << " = " << F.duration / F.period << " periods";
  o << "\n";
  o << "estimated wall  " << format_hms(F.estimated_wall_s) << " on one thread (at "
    << F.estimated_rate << " particle-steps/s, excluding initialisation)\n";
  if (!fluid_report_.empty()) o << fluid_report_;
  for (const auto& d : s.disabled) o << "disabled        [" << d << "] by plugin = none\n";
  for (const auto& d : s.dropped) o << "dropped key     " << d << "\n";
  for (const auto& d : skipped_) o << "skipped         " << d << "\n";
  for (const auto& d : notes_) o << "note            " << d << "\n";
  if (!s.preset.file.empty()) {
    o << "preset          " << s.preset.file.string() << ": " << s.preset.title << "\n";
    if (!s.preset.speedup.empty()) o << "  speed-up      " << s.preset.speedup << "\n";
    if (!s.preset.measured.empty()) o << "  measured      " << s.preset.measured << "\n";
    for (const auto& a : s.preset.applied) o << "  sets          " << a << "\n";
    for (const auto& w : s.preset.warnings) o << "  warning       " << w << "\n";
  }
  o << "status          valid\n";
  return o.str();
}

Summary Simulation::run(const fs::path& run_dir) {
  auto& I = *impl_;
  auto& w = I.world;
  auto& log = *I.log;
  Summary summary;
  const auto& F = figures_;
  summary.set("scenario", I.scenario.file.string());
  summary.set("title", I.run.string("title"));
  if (!I.scenario.preset.file.empty()) {
    summary.set("preset.file", I.scenario.preset.file.string());
    summary.set("preset.title", I.scenario.preset.title);
    summary.set("preset.outside_measured_region", static_cast<long long>(I.scenario.preset.warnings.size()));
    for (const auto& msg : I.scenario.preset.warnings) log.warn("{}", msg);
  }
  for (const auto& d : skipped_) log.warn("skipped {}", d);
  for (const auto& d : notes_) log.warn("{}", d);
  for (const auto& d : I.scenario.dropped) log.info("dropped key {}", d);
  auto joined = [](const std::vector<std::string>& v) {
    std::string out;
    for (const auto& x : v) out += (out.empty() ? "" : "; ") + x;
    return out;
  };
  if (!skipped_.empty()) summary.set("composition.skipped", joined(skipped_));
  if (!I.scenario.disabled.empty()) summary.set("composition.disabled", joined(I.scenario.disabled));
  if (!I.scenario.dropped.empty()) summary.set("composition.dropped_keys", joined(I.scenario.dropped));
  summary.set("liquefy.version", std::string(version()));
  summary.set("liquefy.commit", std::string(commit()));
  summary.set("liquefy.plugin_abi", static_cast<long long>(kAbiVersion));
  for (const auto& sec : I.scenario.sections)
    if (sec.plugin) {
      summary.set("plugins." + sec.name, std::string(sec.plugin->manifest->name));
      // Which library served the role, and its digest: a run is reproduced from its folder.
      const auto lib = std::filesystem::absolute(sec.plugin->library);
      summary.set("libraries." + sec.name + ".path", lib.string());
      summary.set("libraries." + sec.name + ".sha256", sha256_file(lib));
    }
  summary.set("time_step_s", F.dt);
  summary.set("collision_time_s", F.collision_time);
  summary.set("dt_over_collision_time", F.dt_ratio);
  if (F.free_grains > 0 && std::isfinite(F.dt_stable_chain)) {
    summary.set("stability.dt_chain_s", F.dt_stable_chain);
    summary.set("stability.dt_pair_s", F.dt_stable_pair);
    summary.set("stability.dt_over_chain", F.dt / F.dt_stable_chain);
  }

  w.gravity = -I.run.real("gravity");
  auto wall_clock0 = Clock::now();
  const double progress_every = I.run.real("progress_interval");

  // ---- initialisation (may run preparation stages through ctx.advance) ----
  InitContext ctx;
  ctx.advance = [&](double duration, const std::function<double(double)>& wall_x) {
    I.ensure_solid();
    const double t0 = w.time;
    const long long n = static_cast<long long>(std::ceil(duration / I.dt - 1e-9));
    const double h = I.dt;
    auto walls = [&](double t) {
      const double X = wall_x(t - t0);
      const double V = (wall_x(t - t0 + h) - wall_x(t - t0 - h)) / (2 * h);
      for (std::size_t i = 0; i < w.size(); ++i)
        if (w.kind[i] == GrainKind::Wall) {
          w.x[i] = w.x_ref[i] + X;
          w.vx[i] = V;
          w.y[i] = w.y_ref[i];
          w.vy[i] = 0;
        }
    };
    walls(w.time);
    I.solid->compute_forces(w, I.dt);
    auto last = Clock::now();
    for (long long k = 0; k < n; ++k) {
      I.step(walls, false);
      if ((k & 4095) == 4095 &&
          std::chrono::duration<double>(Clock::now() - last).count() >= progress_every) {
        last = Clock::now();
        log.info("preparation: stage t = {:.3f} / {:.3f} s", w.time - t0, duration);
      }
    }
  };
  ctx.kinetic_energy = [&] {
    double e = 0;
    for (std::size_t i = 0; i < w.size(); ++i)
      if (w.kind[i] == GrainKind::Free)
        e += 0.5 * w.m[i] * (w.vx[i] * w.vx[i] + w.vy[i] * w.vy[i]) +
             (w.inv_I[i] > 0 ? 0.5 * w.omega[i] * w.omega[i] / w.inv_I[i] : 0.0);
    return e;
  };
  log.info("initialising with {}", I.scenario.find("initializer")->plugin->manifest->name);
  I.init->initialize(w, ctx);
  w.validate();
  I.ensure_solid();
  I.init->summarize(summary);
  const double init_wall = std::chrono::duration<double>(Clock::now() - wall_clock0).count();
  log.info("initialised {} grains ({} free) in {:.1f} s", w.size(), w.count(GrainKind::Free),
           init_wall);

  // ---- the run proper: time starts at 0 ----
  w.time = 0;
  w.step = 0;
  w.viscous_damping = 0;
  w.friction_scale = 1;
  if (I.driver) I.driver->setup(w);
  auto walls = [&](double t) {
    if (I.driver) I.driver->apply(w, t);
  };
  if (I.fluid) I.fluid->setup(w, I.permeability.get());
  walls(0.0);
  if (I.fluid) I.fluid->update(w, 0.0, 0.0);
  I.solid->compute_forces(w, I.dt);
  // The summary's space is set aside before any output: a disk that fills up during the run
  // still gets its summary (and its status) at the end.
  Summary::reserve(run_dir / "summary.json", 256 * 1024);
  try {
    for (auto& d : I.diags) {
      d.ctx.reset(new DiagnosticContext{w, *I.solid, I.fluid.get(), F.drive, I.dt, F.duration, run_dir,
                                        d.name});
      d.series = TimeSeries(run_dir / (d.name + ".csv"));
      d.obj->start(*d.ctx, d.series);
    }
    for (auto& d : I.diags) {
      d.obj->execute(*d.ctx, d.series);
      d.next = d.interval;
    }
  } catch (const std::exception& e) {  // the summary says why, not "started"
    Summary failed = summary;
    failed.set("status", std::string("failed before the first step: ") + e.what());
    failed.write(run_dir / "summary.json");
    throw;
  }

  const SolidStats st0 = I.solid->stats();  // the preparation's share is not the run's
  const long long steps = F.steps;
  const double nfree = static_cast<double>(w.count(GrainKind::Free));
  auto t_start = Clock::now();
  auto t_last = t_start;
  long long last_step = 0;
  std::string status = "completed";
  StopSignals stop_signals;
  int stopped_by = 0;
  try {
    for (long long k = 0; k < steps; ++k) {
      if (g_stop_signal) {
        stopped_by = g_stop_signal;
        std::ostringstream m;
        m << "interrupted at t = " << w.time << " s (step " << w.step << ") by "
          << stop_signal_name(stopped_by);
        status = m.str();
        log.warn("{}: writing the outputs so far", status);
        break;
      }
      I.step(walls, true);
      for (auto& d : I.diags) {
        bool due = d.every > 0 ? w.step % d.every == 0 : w.time >= d.next - 0.5 * I.dt;
        if (due) {
          const auto t0 = Clock::now();
          d.obj->execute(*d.ctx, d.series);
          I.diagnostics_s += std::chrono::duration<double>(Clock::now() - t0).count();
          if (d.every == 0)
            while (d.next <= w.time + 0.5 * I.dt) d.next += d.interval;
        }
      }
      if ((k & 1023) == 1023) {
        auto now = Clock::now();
        double since = std::chrono::duration<double>(now - t_last).count();
        if (since >= progress_every) {
          double rate = static_cast<double>(w.step - last_step) / since;
          log.info("t = {:.4f} / {:.4f} s ({:.1f} %), {:.3g} steps/s, {:.3g} particle-steps/s, "
                   "{} left",
                   w.time, F.duration, 100.0 * static_cast<double>(k + 1) / static_cast<double>(steps),
                   rate, rate * nfree, format_hms(static_cast<double>(steps - k - 1) / rate));
          for (auto& d : I.diags) {
            d.series.flush();  // a failing CSV stops the run (outputs up to then kept)
            try {
              d.obj->write(*d.ctx);
            } catch (const std::exception& e) {  // retried at the end; the run goes on
              log.warn("[diagnostic.{}] write failed: {}", d.name, e.what());
            }
          }
          t_last = now;
          last_step = w.step;
        }
      }
    }
  } catch (const std::exception& e) {
    status = std::string("failed at t = ") + std::to_string(w.time) + " s: " + e.what();
    log.error("{}", status);
  }
  const double run_wall = std::chrono::duration<double>(Clock::now() - t_start).count();

  // A failing diagnostic must not lose the others' outputs, nor its own summary keys.
  auto guarded = [&](const std::string& name, const char* what, const std::function<void()>& f) {
    try {
      f();
    } catch (const std::exception& e) {
      log.error("[diagnostic.{}] {} failed: {}", name, what, e.what());
      if (status == "completed") status = "diagnostic " + name + " " + what + " failed: " + e.what();
    }
  };
  for (auto& d : I.diags) {
    if (!d.ctx) continue;
    guarded(d.name, "write", [&] { d.obj->write(*d.ctx); });
    guarded(d.name, "end", [&] { d.obj->end(*d.ctx, summary); });
    guarded(d.name, "csv", [&] { d.series.flush(); });
  }
  if (I.fluid) I.fluid->summarize(summary);
  if (F.drive.omega > 0) {
    summary.set("drive.gamma", F.drive.gamma);
    summary.set("drive.amplitude_m", F.drive.amplitude);
    summary.set("drive.frequency_hz", F.frequency);
    summary.set("drive.period_s", F.period);
  }
  const SolidStats st = I.solid->stats();
  summary.set("status", status);
  summary.set("grains.free", static_cast<long long>(w.count(GrainKind::Free)));
  summary.set("grains.wall", static_cast<long long>(w.count(GrainKind::Wall)));
  summary.set("run.simulated_s", w.time);
  summary.set("run.steps", static_cast<long long>(w.step));
  summary.set("performance.init_wall_s", init_wall);
  summary.set("performance.run_wall_s", run_wall);
  summary.set("performance.particle_steps_per_s",
              run_wall > 0 ? nfree * static_cast<double>(w.step) / run_wall : 0.0);
  const double tn = st.time_neighbours - st0.time_neighbours, tf = st.time_forces - st0.time_forces,
               ti = st.time_integrate - st0.time_integrate;
  summary.set("performance.solid_neighbours_s", tn);
  summary.set("performance.solid_forces_s", tf);
  summary.set("performance.solid_integrate_s", ti);
  summary.set("performance.fluid_s", I.fluid_s);
  summary.set("performance.diagnostics_s", I.diagnostics_s);
  summary.set("performance.other_s", run_wall - tn - tf - ti - I.fluid_s - I.diagnostics_s);  // driver, loop, progress
  summary.set("performance.neighbour_rebuilds", static_cast<long long>(st.rebuilds - st0.rebuilds));
  summary.set("performance.contacts_at_end", static_cast<long long>(st.contacts));
  summary.set("performance.list_pairs_at_end", static_cast<long long>(st.pairs));

  if (const std::string& sp = I.run.string("save_packing"); !sp.empty()) {
    fs::path p = fs::path(sp).is_absolute() ? fs::path(sp) : run_dir / sp;
    std::ostringstream c;
    c << "written by liquefy run " << I.scenario.file.string() << " at t = " << w.time << " s";
    write_packing(p, w, {c.str()});
    summary.set("saved_packing", p.string());
    log.info("packing saved to {}", p.string());
  }
  summary.write(run_dir / "summary.json");
  if (stopped_by) {
    log.warn("{}: outputs in {}", status, run_dir.string());
    log.flush();
    std::signal(stopped_by, SIG_DFL);
    std::raise(stopped_by);
  }
  if (status != "completed") throw Error(status + " (outputs up to then kept in " +
                                         run_dir.string() + ")");
  log.info("done: {} steps in {:.1f} s ({:.3g} particle-steps/s)", w.step, run_wall,
           run_wall > 0 ? nfree * static_cast<double>(w.step) / run_wall : 0.0);
  return summary;
}

Summary run_scenario(const RunRequest& req, const PluginRegistry& registry) {
  RawScenario raw = load_scenario(req.scenario);
  apply_overrides(raw, req.sets);
  ResolvedScenario resolved = resolve_scenario(raw, registry);
  fs::path out = req.out.empty() ? fs::path("runs") / req.scenario.stem() : req.out;
  return run_resolved(resolved, registry, out, req.force, req.quiet);
}

Summary run_resolved(const ResolvedScenario& resolved, const PluginRegistry& registry,
                     const fs::path& out, bool force, bool quiet) {
  auto console = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
  auto log = std::make_shared<spdlog::logger>("liquefy", console);
  if (quiet) console->set_level(spdlog::level::warn);  // the console only: log.txt keeps everything
  Simulation sim(resolved, registry, log);  // validates everything before the folder exists

  // One run per folder: a second run, even with --force, never replaces or mixes into a folder
  // that a running run holds (flock on RUN/.run.lock, released when that process ends).
  auto lock_folder = [&] {
    FileLock lock(out / ".run.lock", true);
    if (!lock.ok())
      throw Error("run folder " + out.string() + " is in use by a running run; wait for it or use --out DIR");
    return lock;
  };
  if (fs::exists(out)) {
    if (!force)
      throw Error("run folder " + out.string() +
                  " exists; pass --force to replace it or --out DIR to write elsewhere");
    if (fs::is_directory(out)) lock_folder();  // refuses a folder a running run holds
    std::error_code rec;
    fs::remove_all(out, rec);
    if (rec) throw Error("cannot replace the run folder " + out.string() + ": " + rec.message());
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec)
    throw Error("cannot create the run folder " + out.string() + ": " + ec.message() +
                " (choose another with --out DIR)");
  const FileLock held = lock_folder();
  {
    std::ofstream ini(out / "resolved.ini");
    ini << resolved.to_ini();
    ini.flush();
    if (!ini)
      throw Error("cannot write to the run folder " + out.string() +
                  " (permission denied or disk full; choose another with --out DIR)");
  }
  sim.log_to(out / "log.txt");
  log->info("run folder {}", out.string());
  std::istringstream rep(sim.check_report());
  for (std::string line; std::getline(rep, line);) log->info("{}", line);
  return sim.run(out);
}

}  // namespace liquefy
