// The scheduler's run: initialisation (an initializer's preparation stages through the same
// stepper), then the time loop with the diagnostics' schedule, progress lines and signals.
// The other parts: simulation_impl.hpp.
#include "liquefy/simulation.hpp"

#include <spdlog/sinks/basic_file_sink.h>

#include <cmath>
#include <csignal>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/stepper.hpp"
#include "simulation_impl.hpp"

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

// The run proper's start, after initialisation: time 0, no preparation damping or friction
// scale, the driver and the fluid set up, a stepper primed (forces at t = 0).
static Stepper begin_run(Simulation::Impl& I) {
  World& w = I.world;
  w.time = 0;
  w.step = 0;
  w.viscous_damping = 0;
  w.friction_scale = 1;
  if (I.driver) I.driver->setup(w);
  if (I.fluid) I.fluid->setup(w, I.permeability.get());
  Stepper stepper(w, *I.solid, I.dt);
  stepper.set_driver(I.driver.get());
  stepper.set_fluid(I.fluid.get(), I.fluid_every);
  stepper.enable_guard(I.run.real("max_speed"));
  stepper.prime();
  return stepper;
}

Simulation::Simulation(const ResolvedScenario& s, const PluginRegistry& r,
                       std::shared_ptr<spdlog::logger> log)
    : impl_(std::make_unique<Impl>(s, r, std::move(log))) {
  compose(*impl_);
  preflight(*impl_, figures_);
}

Simulation::~Simulation() = default;

void Simulation::log_to(const fs::path& file) {
  auto sink = std::make_shared<spdlog::sinks::basic_file_sink_mt>(file.string());
  impl_->log->sinks().push_back(sink);
  impl_->sinks->add_sink(sink);
  impl_->log->flush_on(spdlog::level::info);  // a run stopped part way keeps its log
}

std::string Simulation::check_report() const { return liquefy::check_report(*impl_, figures_); }

void Simulation::calibrate(double budget_s) {
  auto& I = *impl_;
  auto& w = I.world;
  auto& F = figures_;
  struct Prepares {};
  try {
    w.gravity = -I.run.real("gravity");
    const auto t0 = Clock::now();
    InitContext ctx;
    ctx.advance = [](double, const std::function<double(double)>&) { throw Prepares{}; };
    ctx.kinetic_energy = [] { return 0.0; };
    I.init->initialize(w, ctx);
    w.validate();
    I.ensure_solid();
    Stepper stepper = begin_run(I);
    F.init_wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
    // The first 30 % of the budget is a warm-up, not timed: the first steps of a loaded bed run
    // faster than the rest (measured on the paper layer: 4.5e7 particle-steps/s in the first
    // wall second, 3.8e7 after).
    long long n = 0;
    const auto t_warm = Clock::now();
    while (n < F.steps && std::chrono::duration<double>(Clock::now() - t_warm).count() < 0.3 * budget_s)
      for (int k = 0; k < 64 && n < F.steps; ++k, ++n) stepper.step();
    const long long n0 = n;
    const auto t1 = Clock::now();
    double wall = 0;
    while (n < F.steps && wall < 0.7 * budget_s) {
      for (int k = 0; k < 64 && n < F.steps; ++k, ++n) stepper.step();
      wall = std::chrono::duration<double>(Clock::now() - t1).count();
    }
    n -= n0;
    if (n <= 0) return;
    F.calibrated = true;
    F.calibration_steps = n;
    F.calibration_wall_s = wall;
    const double per_step = wall / static_cast<double>(n);
    F.estimated_wall_s = per_step * static_cast<double>(F.steps);
    F.estimated_rate = static_cast<double>(F.free_grains) / per_step;
  } catch (const Prepares&) {
    F.calibration_note = "not calibrated: the initializer prepares the bed (the estimate assumes " +
                         std::to_string(static_cast<long long>(F.estimated_rate)) + " particle-steps/s)";
  } catch (const Error& e) {
    F.calibration_note = std::string("calibration stopped: ") + e.what();
  }
}

Summary Simulation::run(const fs::path& run_dir, const std::function<void()>& started) {
  auto& I = *impl_;
  auto& w = I.world;
  auto& log = *I.log;
  const auto& F = figures_;
  Summary summary;
  record_setup(I, F, summary);

  w.gravity = -I.run.real("gravity");
  auto wall_clock0 = Clock::now();
  const double progress_every = I.run.real("progress_interval");

  // ---- initialisation (may run preparation stages through ctx.advance) ----
  InitContext ctx;
  ctx.advance = [&](double duration, const std::function<double(double)>& wall_x) {
    I.ensure_solid();
    const long long n = static_cast<long long>(std::ceil(duration / I.dt - 1e-9));
    WallMotion motion(wall_x, w.time, I.dt);  // the stage's wall motion is a driver
    Stepper stage(w, *I.solid, I.dt);
    stage.set_driver(&motion);
    stage.enable_guard(I.run.real("max_speed"));
    stage.prime();
    const double t0 = w.time;
    auto last = Clock::now();
    for (long long k = 0; k < n; ++k) {
      stage.step();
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
  RunTimes times;
  times.init_wall = std::chrono::duration<double>(Clock::now() - wall_clock0).count();
  log.info("initialised {} grains ({} free) in {:.1f} s", w.size(), w.count(GrainKind::Free),
           times.init_wall);

  // ---- the run proper: time starts at 0 ----
  Stepper stepper = begin_run(I);
  // The summary's space is set aside before any output: a disk that fills up during the run
  // still gets its summary (and its status) at the end.
  Summary::reserve(run_dir / "summary.json", 256 * 1024);
  try {
    I.diags.start(w, *I.solid, I.fluid.get(), F.drive, I.dt, F.duration, run_dir);
  } catch (const std::exception& e) {  // the summary says why, not "started"
    Summary failed = summary;
    failed.set("status", std::string("failed before the first step: ") + e.what());
    failed.write(run_dir / "summary.json");
    throw;
  }
  if (started) started();

  times.before = I.solid->stats();  // the preparation's share is not the run's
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
      stepper.step();
      I.diags.execute_due(w, I.dt);
      if ((k & 1023) == 1023) {
        auto now = Clock::now();
        double since = std::chrono::duration<double>(now - t_last).count();
        if (since >= progress_every) {
          double rate = static_cast<double>(w.step - last_step) / since;
          log.info("t = {:.4f} / {:.4f} s ({:.1f} %), {:.3g} steps/s, {:.3g} particle-steps/s, "
                   "{} left",
                   w.time, F.duration, 100.0 * static_cast<double>(k + 1) / static_cast<double>(steps),
                   rate, rate * nfree, format_hms(static_cast<double>(steps - k - 1) / rate));
          I.diags.flush(log);
          t_last = now;
          last_step = w.step;
        }
      }
    }
  } catch (const std::exception& e) {
    status = std::string("failed at t = ") + std::to_string(w.time) + " s: " + e.what();
    log.error("{}", status);
  }
  times.run_wall = std::chrono::duration<double>(Clock::now() - t_start).count();
  I.diags.finish(summary, status, log);
  times.after = I.solid->stats();
  times.fluid = stepper.fluid_seconds();
  times.diagnostics = I.diags.seconds();
  record_end(I, F, times, status, summary);

  if (const std::string& sp = I.run.string("save_packing"); !sp.empty()) {
    fs::path p = fs::path(sp).is_absolute() ? fs::path(sp) : run_dir / sp;
    std::ostringstream c;
    c << "written by liquefy run " << I.scenario.file.string() << " at t = " << w.time << " s";
    try {
      write_packing(p, w, {c.str()});
    } catch (const std::exception& e) {  // the summary says so, not "started"
      summary.set("status", std::string("failed: [run] save_packing: ") + e.what());
      summary.write(run_dir / "summary.json");
      throw Error(std::string("[run] save_packing: ") + e.what() + " (the run's other outputs are in " +
                  run_dir.string() + ")");
    }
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
  log.info("done: {} steps in {:.1f} s ({:.3g} particle-steps/s)", w.step, times.run_wall,
           times.run_wall > 0 ? nfree * static_cast<double>(w.step) / times.run_wall : 0.0);
  return summary;
}

}  // namespace liquefy
