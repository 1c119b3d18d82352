// Run records: the run folder (one writer, --force, resolved.ini, the log) and summary.json's
// records of what ran — scenario, composition, build and plugin libraries with their digests,
// the time step — and of how it went: status, grains, performance.
#include <spdlog/sinks/null_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <optional>
#include <sstream>

#include <unistd.h>

#include "liquefy/checkpoint.hpp"
#include "liquefy/error.hpp"
#include "liquefy/file_lock.hpp"
#include "liquefy/files.hpp"
#include "liquefy/version.hpp"
#include "sha256.hpp"
#include "simulation_impl.hpp"

namespace fs = std::filesystem;

namespace liquefy {

void record_setup(const Simulation::Impl& I, const CheckFigures& F, Summary& summary) {
  auto& log = *I.log;
  summary.set("scenario", I.scenario.file.string());
  summary.set("title", I.run.string("title"));
  if (!I.scenario.preset.file.empty()) {
    summary.set("preset.file", I.scenario.preset.file.string());
    summary.set("preset.title", I.scenario.preset.title);
    summary.set("preset.outside_measured_region", static_cast<long long>(I.scenario.preset.warnings.size()));
    for (const auto& msg : I.scenario.preset.warnings) log.warn("{}", msg);
  }
  for (const auto& d : I.skipped) log.warn("skipped {}", d);
  for (const auto& d : I.notes) log.warn("{}", d);
  for (const auto& d : I.scenario.warnings) log.warn("{}", d);
  for (const auto& d : I.scenario.dropped) log.info("dropped key {}", d);
  auto joined = [](const std::vector<std::string>& v) {
    std::string out;
    for (const auto& x : v) out += (out.empty() ? "" : "; ") + x;
    return out;
  };
  if (!I.skipped.empty()) summary.set("composition.skipped", joined(I.skipped));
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

}

void record_end(const Simulation::Impl& I, const CheckFigures& F, const RunTimes& t,
                const std::string& status, Summary& summary) {
  const World& w = I.world;
  if (I.fluid) I.fluid->summarize(summary);
  if (F.drive.omega > 0) {
    summary.set("drive.gamma", F.drive.gamma);
    summary.set("drive.amplitude_m", F.drive.amplitude);
    summary.set("drive.frequency_hz", F.frequency);
    summary.set("drive.period_s", F.period);
  }
  summary.set("status", status);
  summary.set("grains.free", static_cast<long long>(w.count(GrainKind::Free)));
  summary.set("grains.wall", static_cast<long long>(w.count(GrainKind::Wall)));
  summary.set("run.simulated_s", w.time);
  summary.set("run.steps", static_cast<long long>(w.step));
  const double run_wall = t.run_wall + t.prior_run_wall;
  summary.set("performance.init_wall_s", t.init_wall);
  summary.set("performance.run_wall_s", run_wall);
  summary.set("performance.particle_steps_per_s",
              run_wall > 0 ? static_cast<double>(w.count(GrainKind::Free)) * static_cast<double>(w.step) / run_wall : 0.0);
  const double tn = t.after.time_neighbours - t.before.time_neighbours + t.prior_neighbours,
               tf = t.after.time_forces - t.before.time_forces + t.prior_forces,
               ti = t.after.time_integrate - t.before.time_integrate + t.prior_integrate;
  summary.set("performance.solid_neighbours_s", tn);
  summary.set("performance.solid_forces_s", tf);
  summary.set("performance.solid_integrate_s", ti);
  summary.set("performance.fluid_s", t.fluid + t.prior_fluid);
  summary.set("performance.diagnostics_s", t.diagnostics);
  summary.set("performance.other_s", run_wall - tn - tf - ti - t.fluid - t.prior_fluid - t.diagnostics);  // driver, loop, progress, checkpoints
  // How the run got here: processes resumed from checkpoints, checkpoints written (wall-time
  // matters, not physics: kept under performance, outside the figures a resumed run reproduces).
  summary.set("performance.resumes", t.resumes);
  summary.set("performance.checkpoints_written", t.checkpoints);
  if (t.last_checkpoint_t >= 0) summary.set("performance.last_checkpoint_t_s", t.last_checkpoint_t);
  summary.set("performance.steps_run_ahead", t.steps_run_ahead);  // (this process's)
  summary.set("performance.neighbour_rebuilds", static_cast<long long>(t.after.rebuilds - t.before.rebuilds));
  summary.set("performance.contacts_at_end", static_cast<long long>(t.after.contacts));
  summary.set("performance.list_pairs_at_end", static_cast<long long>(t.after.pairs));
  summary.set("performance.solid_threads_at_end", static_cast<long long>(t.after.threads));
}

Summary run_scenario(const RunRequest& req, const PluginRegistry& registry) {
  RawScenario raw = load_scenario(req.scenario);
  apply_overrides(raw, req.sets);
  ResolvedScenario resolved = resolve_scenario(raw, registry);
  fs::path out = req.out.empty() ? fs::path("runs") / req.scenario.stem() : req.out;
  return run_resolved(resolved, registry, out, req.force, req.quiet);
}

// The space a run sets aside for its summary.json before any output (Summary::reserve), and
// the room it asks of the disk before it makes the folder: the reserve, its log and resolved.ini.
constexpr long double kRoomNeeded = kSummaryReserve + 16 * 1024;

namespace {

// A run folder whose set-up failed after it was made keeps a summary saying so (unless the
// run wrote its own status already): never a folder with no status, or with "started".
void record_setup_failure(const fs::path& out, const Summary& base, const std::string& why) {
  std::error_code ec;
  const fs::path sj = out / "summary.json";
  if (fs::is_regular_file(sj, ec)) {
    std::ifstream in(sj);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (text.find("\"status\": \"started") == std::string::npos && text.find("\"status\"") != std::string::npos)
      return;  // (the run's own: "failed before the first step: ...")
  }
  Summary s = base;
  s.set("status", "failed before the first step: " + why);
  s.write(sj);
}

}  // namespace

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
  std::error_code sec;
  const bool existed = fs::symlink_status(out, sec).type() != fs::file_type::not_found;
  if (existed && !force)
    throw Error("run folder " + out.string() + " exists; pass --force to replace it or --out DIR to write elsewhere");
  // --force replaces a run folder only (its marker, written first by the run that made it):
  // never a file, a symlink or a folder of the user's.
  if (existed) check_replaceable(out, "--force");
  if (const long double room = free_bytes_at(out.parent_path().empty() ? fs::path(".") : out.parent_path());
      room >= 0 && room < kRoomNeeded)
    throw Error("cannot start a run in " + out.string() + ": " + std::to_string(static_cast<long long>(room / 1024)) +
                " KiB free on its disk, less than the " + std::to_string(static_cast<long long>(kRoomNeeded / 1024)) +
                " KiB a run sets aside first (its summary, log and resolved.ini); choose another with --out DIR");
  {
    // ...and the set-up `check` runs, dry (initializer, solid, driver, fluid grid): a scene the
    // run would refuse there is refused before its folder is touched, with check's message.
    // (The diagnostics start in the run folder itself, where a refusal leaves a status: nothing
    // is written outside it.)
    auto silent = std::make_shared<spdlog::logger>("liquefy-setup", std::make_shared<spdlog::sinks::null_sink_mt>());
    Simulation dry(resolved, registry, silent);
    dry.calibrate(0, /*diagnostics=*/false);
  }
  // --force keeps the old run until the new one has started: it is moved aside
  // (OUT.replaced-PID), removed once the new run is past its initialisation, and moved back if
  // the new run fails before that.
  fs::path old;
  if (existed) {
    const FileLock old_lock = lock_folder();  // refuses a folder a running run holds
    fs::path aside = out;
    aside += ".replaced-" + std::to_string(::getpid());
    std::error_code rec;
    fs::rename(out, aside, rec);
    if (rec) throw Error("cannot move the old run folder " + out.string() + " aside: " + rec.message());
    old = aside;
  }
  bool started = false;
  auto restore = [&] {
    if (old.empty()) return false;
    std::error_code e1, e2;
    fs::remove_all(out, e1);
    fs::rename(old, out, e2);
    if (!e2) log->warn("the old run folder {} is kept (the new run failed before it started)", out.string());
    else
      log->error("the new run failed before it started, and the old run folder could not be put back: it is "
                 "in {} ({})", old.string(), e2.message());
    return true;
  };
  auto drop_old = [&] {
    started = true;
    if (old.empty()) return;
    std::error_code e;
    fs::remove_all(old, e);
    if (e) log->warn("could not remove the replaced run folder {}: {}", old.string(), e.message());
    old.clear();
  };
  bool made = false;
  Summary base;  // what a set-up failure's summary records
  base.set("scenario", resolved.file.string());
  base.set("title", resolved.find("run") ? resolved.find("run")->params.string("title") : std::string());
  try {
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec)
      throw Error("cannot create the run folder " + out.string() + ": " + ec.message() +
                  " (choose another with --out DIR)");
    made = true;
    write_run_marker(out);  // first: the folder is a run's from here on
    const FileLock held = lock_folder();
    // the summary's space next, so that a set-up failure below still leaves a status
    Summary::reserve(out / "summary.json", kSummaryReserve);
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
    try {
      return sim.run(out, drop_old);
    } catch (const std::exception& e) {
      if (!started && old.empty()) log->error("the run failed before its first step: {}", e.what());
      throw;
    }
  } catch (const std::exception& e) {
    // only while the old run is still aside: the new one never started, the old one comes back
    if (restore()) throw;
    if (made && !started) {
      try {
        record_setup_failure(out, base, e.what());
      } catch (const std::exception&) {
        // no room even for the summary: the folder holds nothing of use and goes (it is ours, new)
        std::error_code rm;
        fs::remove_all(out, rm);
      }
    }
    throw;
  }
}

bool resumable(const fs::path& run_dir) {
  std::error_code ec;
  return fs::is_regular_file(run_dir / "checkpoint.bin", ec) && fs::is_regular_file(run_dir / "resolved.ini", ec);
}

Summary resume_run(const fs::path& run_dir, const PluginRegistry& registry, bool quiet) {
  std::optional<FileLock> held;
  std::optional<CheckpointFile> checkpoint;
  std::optional<ResolvedScenario> resolved;
  std::optional<Simulation> sim;
  std::shared_ptr<spdlog::logger> log;
  try {  // everything that can refuse, before the folder is touched
    std::error_code ec;
    if (!fs::is_directory(run_dir, ec)) throw Error("resume " + run_dir.string() + ": no such run folder");
    // nothing is written into a folder that is not a run's (the lock file is the first thing)
    if (!is_run_folder(run_dir) && !(fs::is_regular_file(run_dir / "checkpoint.bin", ec) &&
                                     fs::is_regular_file(run_dir / "resolved.ini", ec)))
      throw Error("resume " + run_dir.string() + ": not a run folder (no " + kRunMarker +
                  ", no checkpoint.bin and resolved.ini); nothing to resume");
    // nothing is written through a symlink that leads out of the run folder
    for (const auto& e : fs::directory_iterator(run_dir, ec))
      if (e.is_symlink(ec) && run_folder_entry(e.path().filename().string()))
        throw Error("resume " + run_dir.string() + ": " + e.path().filename().string() +
                    " is a symlink; a run writes its own files in its folder (replace the link by the file)");
    held.emplace(run_dir / ".run.lock", true);
    if (!held->ok())
      throw Error("run folder " + run_dir.string() + " is in use by a running run; wait for it");
    const fs::path ckpt = run_dir / "checkpoint.bin";
    if (!fs::is_regular_file(ckpt, ec)) {
      std::string why = "it holds no checkpoint.bin";
      std::ifstream sj(run_dir / "summary.json");
      const std::string text((std::istreambuf_iterator<char>(sj)), std::istreambuf_iterator<char>());
      if (text.find("\"status\": \"completed\"") != std::string::npos) why = "it completed";
      throw Error("resume " + run_dir.string() + ": nothing to resume, " + why +
                  " (checkpoints are written every [run] checkpoint_interval and when SIGTERM or SIGINT stops a run)");
    }
    if (!fs::is_regular_file(run_dir / "resolved.ini", ec))
      throw Error("resume " + run_dir.string() + ": resolved.ini is missing (the scenario the run was started with)");
    checkpoint.emplace(CheckpointFile::read(ckpt));
    resolved.emplace(resolve_scenario(load_scenario(run_dir / "resolved.ini"), registry));
    auto console = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
    log = std::make_shared<spdlog::logger>("liquefy", console);
    if (quiet) console->set_level(spdlog::level::warn);
    sim.emplace(*resolved, registry, log);
    sim->check_checkpoint(run_dir, *checkpoint);
  } catch (const ResumeRefused&) {
    throw;
  } catch (const Error& e) {
    throw ResumeRefused(e.what());
  }
  sim->log_to(run_dir / "log.txt");  // appended to
  log->info("resuming the run in {}", run_dir.string());
  return sim->resume(run_dir, *checkpoint);
}

}  // namespace liquefy
