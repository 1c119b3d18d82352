#pragma once
// The scheduler: composes a simulation from a resolved scenario and runs it. One step is
// liquefy::Stepper's (liquefy/stepper.hpp: solid, walls, fluid, forces, kick, guard), the same
// for runs, preparation stages and the tests; diagnostics run after each step at their own
// interval.
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "liquefy/error.hpp"
#include "liquefy/output.hpp"
#include "liquefy/registry.hpp"
#include "liquefy/scenario.hpp"

namespace spdlog {
class logger;
}

namespace liquefy {

class CheckpointFile;

struct CheckFigures {
  std::size_t free_grains = 0, wall_grains = 0;
  double r_min = 0, r_max = 0, m_min = 0;
  double collision_time = 0;  // smallest pair (two smallest free grains) [s]
  double dt = 0, dt_ratio = 0;
  // The solid integrator's stability limit (SolidModel::stable_step) on the two smallest free
  // grains' contact (omega^2 = k / m_eff, the law's damping rate) and on the alternating mode
  // of a chain of them (omega^2 = 2 k / m_eff, twice the damping): beds fall between. inf when
  // the integrator does not know, 0 without free grains. [s]
  double dt_stable_pair = 0, dt_stable_chain = 0;
  bool dt_auto = false;
  DriveInfo drive;
  double frequency = 0, period = 0;
  double duration = 0;
  long long steps = 0;
  double estimated_wall_s = 0;
  double estimated_rate = 0;  // particle-steps/s assumed for the estimate
  // Set by Simulation::calibrate: the estimate measured on this machine (fluid included).
  bool calibrated = false;
  long long calibration_steps = 0;
  double calibration_wall_s = 0, init_wall_s = 0;
  std::string calibration_note;  // why there is no calibration, when there is none
};

class Simulation {
 public:
  Simulation(const ResolvedScenario& scenario, const PluginRegistry& registry,
             std::shared_ptr<spdlog::logger> log);
  ~Simulation();

  const CheckFigures& figures() const { return figures_; }
  std::string check_report() const;
  // `liquefy check`'s set-up and wall-time estimate: sets the scene up as a run does before its
  // first step, writing nothing — initializer, solid, driver, fluid grid — and throws what the
  // run would throw there (budget_s = 0: that only). Then times the real step — solid, contacts,
  // driver, fluid — for about `budget_s` of wall time and scales to the run's steps. Not for
  // scenes whose initializer prepares the bed (minutes of deposit): their set-up stops at the
  // first preparation stage, and figures().calibration_note says so.
  // Uses up the simulation (run() is not possible afterwards).
  // `diagnostics`: also start the diagnostics and take their t = 0 sample, in a scratch folder
  // under the system's temporary folder, removed at once (`check` only: a run's own set-up starts
  // them in its folder, where a refusal leaves a status).
  void calibrate(double budget_s, bool diagnostics = true);
  // Sends the host's and every plugin's log to this file too.
  void log_to(const std::filesystem::path& file);
  // Runs the scenario writing into run_dir (which must exist). Returns the summary.
  // `started` is called once the run has started (initialised, diagnostics open, before the
  // first step).
  Summary run(const std::filesystem::path& run_dir, const std::function<void()>& started = {});
  // Continues the run in run_dir from its checkpoint (written by this build with this scenario,
  // RUN/resolved.ini): CSVs cut back to the checkpoint and appended to, the summary rewritten.
  Summary resume(const std::filesystem::path& run_dir, const CheckpointFile& checkpoint);
  // Throws ResumeRefused when this build and scenario cannot resume the checkpoint.
  void check_checkpoint(const std::filesystem::path& run_dir, const CheckpointFile& checkpoint) const;

  struct Impl;  // the scheduler's parts (framework/src/simulation_impl.hpp)

 private:
  Summary run_or_resume(const std::filesystem::path& run_dir, const std::function<void()>& started,
                        const CheckpointFile* checkpoint);
  std::unique_ptr<Impl> impl_;
  CheckFigures figures_;
};

// The CLI's "run": creates the run folder (refusing to overwrite unless force), logs to it.
struct RunRequest {
  std::filesystem::path scenario;
  std::vector<std::string> sets;
  std::filesystem::path out;  // empty: runs/<scenario stem>
  bool force = false;
  bool quiet = false;  // no console progress
};
Summary run_scenario(const RunRequest& req, const PluginRegistry& registry);
// The same for a scenario already resolved (a matrix cell): `out` is replaced when `force`.
Summary run_resolved(const ResolvedScenario& resolved, const PluginRegistry& registry,
                     const std::filesystem::path& out, bool force, bool quiet);
// resume_run's refusal before anything ran (no checkpoint, another build, an edited
// resolved.ini, a damaged file): the run folder is as it was.
class ResumeRefused : public Error {
 public:
  using Error::Error;
};
// `liquefy resume RUN`: continues a stopped run (SIGKILL, SIGTERM, a time limit) from
// RUN/checkpoint.bin, with RUN/resolved.ini; refuses a run that completed, holds no checkpoint,
// or is running.
Summary resume_run(const std::filesystem::path& run_dir, const PluginRegistry& registry, bool quiet);
// What resume would do with this folder: true when it holds a checkpoint and did not complete.
bool resumable(const std::filesystem::path& run_dir);

}  // namespace liquefy
