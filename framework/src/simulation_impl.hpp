#pragma once
// The scheduler's parts (internal to liquefy_core), one file each:
//   composition.cpp  the plugin instances a resolved scenario asks for
//   preflight.cpp    derived figures and every check that runs before the run folder exists;
//                    check's report
//   schedule.cpp     the diagnostics' schedule and life cycle within a run
//   records.cpp      the run folder (lock, --force, resolved.ini, log) and summary.json's records
//   simulation.cpp   initialisation and the time loop (one Stepper, liquefy/stepper.hpp)
#include <spdlog/sinks/dist_sink.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "liquefy/checkpoint.hpp"
#include "liquefy/output.hpp"
#include "liquefy/simulation.hpp"

namespace liquefy {

using Clock = std::chrono::steady_clock;

// The space summary.json is given before a run's first output (Summary::reserve).
inline constexpr std::size_t kSummaryReserve = 256 * 1024;

// The diagnostics of a run: the framework owns when each executes (interval in simulated
// seconds, or every n steps) and its CSV; a failing one never loses the others' outputs.
class DiagnosticSchedule {
 public:
  struct Entry {
    std::string name;
    std::unique_ptr<Diagnostic> obj;
    double interval = 0;
    long long every = 0;
    double next = 0;
    TimeSeries series;
    std::unique_ptr<DiagnosticContext> ctx;
    const Params* params = nullptr;  // its section, for error messages
  };
  std::vector<Entry> entries;

  // start() for each (their CSVs open), then the t = 0 sample.
  void start(World& w, const SolidModel& solid, const FluidModel* fluid, const DriveInfo& drive,
             double dt, double duration, const std::filesystem::path& run_dir);
  // After a step: the diagnostics due at the world's time.
  void execute_due(const World& w, double dt);
  // Before a step: whether execute_due will run any diagnostic after it (the step count and
  // time one step on, computed as the step computes them).
  bool due_after_step(const World& w, double dt) const;
  bool due_now(const World& w, double dt) const;  // what execute_due would run now
  // With the progress lines: CSVs flushed (a failing CSV throws), write() retried at the end.
  void flush(spdlog::logger& log);
  // At the end: write, end (summary.json keys), flush; failures logged and turned into the
  // run's status when it had none.
  void finish(Summary& summary, std::string& status, spdlog::logger& log);
  double seconds() const { return seconds_; }  // wall time in execute() [s]
  // (one rule for execute_due and both predictions)
  static bool due(const Entry& d, long long step, double time, double dt);
  bool any_due(long long step, double time, double dt) const;
  // Checkpoints: each diagnostic's write() and CSV flushed, then its state ("diagnostic.NAME")
  // and the schedule's ("schedule": next times, CSV lengths and rows).
  void save(CheckpointFile& c);
  // In place of start() when a run resumes: CSVs cut back to the checkpoint's lengths and opened
  // to append, each diagnostic's resume(); no t = 0 sample.
  void resume(World& w, const SolidModel& solid, const FluidModel* fluid, const DriveInfo& drive,
              double dt, double duration, const std::filesystem::path& run_dir,
              const CheckpointFile& c);

 private:
  double seconds_ = 0;
};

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
  DiagnosticSchedule diags;

  World world;
  double dt = 0;
  bool solid_ready = false;

  // What preflight found beside the figures: the fluid's report, diagnostics skipped as
  // unavailable (with the reason), sections present but unused.
  std::string fluid_report;
  std::vector<std::string> skipped, notes;
  // Plugins whose checkpoints() is false ("[diagnostic.x] myplugin"): no checkpoint possible.
  std::vector<std::string> not_checkpointable;

  Impl(const ResolvedScenario& s, const PluginRegistry& r, std::shared_ptr<spdlog::logger> l);

  template <class T>
  std::unique_ptr<T> make(const ResolvedSection& sec) {
    PluginContext ctx;
    ctx.log = std::make_shared<spdlog::logger>(sec.name, sinks);
    ctx.log->set_level(log->level());
    ctx.instance = sec.name;
    ctx.gravity = run.real("gravity");
    if (const auto* f = scenario.find("fluid")) ctx.fluid_density = f->params.real("rho_f");
    return plugin_cast<T>(registry.create(*sec.plugin, sec.params, ctx),
                          "[" + sec.name + "] " + sec.plugin->manifest->name);
  }

  void ensure_solid() {
    if (solid_ready) return;
    world.validate();
    solid->setup(world, *law);
    solid_ready = true;
  }
};

// composition.cpp: every plugin instance of the scenario.
void compose(Simulation::Impl& I);
// preflight.cpp: the derived figures and checks (throws liquefy::Error naming file and key).
void preflight(Simulation::Impl& I, CheckFigures& F);
std::string check_report(const Simulation::Impl& I, const CheckFigures& F);
// records.cpp: summary.json's first records (scenario, composition, build, libraries, time
// step) and its last (status, grains, performance).
void record_setup(const Simulation::Impl& I, const CheckFigures& F, Summary& summary);
struct RunTimes {
  double init_wall = 0, run_wall = 0;
  SolidStats before, after;  // the solid's counters at the start and the end of the run proper
  double fluid = 0, diagnostics = 0;
  // A resumed run: what the earlier processes spent (wall time), added to this one's.
  double prior_run_wall = 0, prior_fluid = 0, prior_neighbours = 0, prior_forces = 0,
         prior_integrate = 0;
  long long resumes = 0;
  long long steps_run_ahead = 0;  // this process's steps that ran the next one's first half
  long long checkpoints = 0;    // written so far
  double last_checkpoint_t = -1;  // simulated time of the last one [s] (-1: none)
};
void record_end(const Simulation::Impl& I, const CheckFigures& F, const RunTimes& t,
                const std::string& status, Summary& summary);

}  // namespace liquefy
