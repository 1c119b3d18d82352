// The scheduler's run: initialisation (an initializer's preparation stages through the same
// stepper), then the time loop with the diagnostics' schedule, progress lines and signals.
// The other parts: simulation_impl.hpp.
#include "liquefy/simulation.hpp"

#include <spdlog/sinks/basic_file_sink.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <csignal>
#include <map>
#include <fstream>
#include <iterator>
#include <optional>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/files.hpp"
#include "liquefy/plugin.hpp"
#include "liquefy/stepper.hpp"
#include "liquefy/version.hpp"
#include "build_files.hpp"
#include "sha256.hpp"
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

void Simulation::calibrate(double budget_s, bool diagnostics) {
  auto& I = *impl_;
  auto& w = I.world;
  auto& F = figures_;
  struct Prepares {};
  // The run's set-up, dry: the initializer, the solid (neighbour structures), the driver and the
  // fluid (its grid) as `run` sets them up before its first step, so that whatever `run` would
  // refuse there, `check` refuses first with the same message (errors propagate from here).
  w.gravity = -I.run.real("gravity");
  const auto t0 = Clock::now();
  InitContext ctx;
  ctx.advance = [&](double, const std::function<double(double)>&) {
    I.ensure_solid();  // (as the run's first preparation stage does)
    throw Prepares{};
  };
  ctx.kinetic_energy = [] { return 0.0; };
  try {
    I.init->initialize(w, ctx);
  } catch (const Prepares&) {
    F.calibration_note = "not calibrated: the initializer prepares the bed (the estimate assumes " +
                         std::to_string(static_cast<long long>(F.estimated_rate)) +
                         " particle-steps/s; the fluid's set-up on the prepared bed is checked when the run starts)";
    return;
  }
  w.validate();
  I.ensure_solid();
  Stepper stepper = begin_run(I);
  if (diagnostics) {
    // the diagnostics' start and t = 0 sample, in a scratch folder removed at once
    std::string scratch = (fs::temp_directory_path() / "liquefy-check-XXXXXX").string();
    if (!::mkdtemp(scratch.data()))
      throw Error("check: cannot make a scratch folder under " + fs::temp_directory_path().string() +
                  " for the diagnostics' dry start");
    struct Remove {
      fs::path p;
      ~Remove() {
        std::error_code ec;
        fs::remove_all(p, ec);
      }
    } remove{scratch};
    I.diags.start(w, *I.solid, I.fluid.get(), F.drive, I.dt, F.duration, scratch);
    for (auto& d : I.diags.entries) d.series = TimeSeries();  // (nothing more reaches the scratch folder)
  }
  F.init_wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!(budget_s > 0)) return;
  try {
    // Steps run ahead as in the run (the run's diagnostics, which stop that now and then, are not
    // timed here), each chunk of 64 ending on a whole step.
    // The first 30 % of the budget is a warm-up, not timed: the first steps of a loaded bed run
    // faster than the rest (measured on the paper layer: 4.5e7 particle-steps/s in the first
    // wall second, 3.8e7 after). It lasts at least the solid's settling steps (dem2d choosing
    // its threads: a team beside other runs is several times slower than the one thread it
    // keeps), up to 70 % of the budget or half the run's steps; the timing takes the rest of
    // the budget (at least 30 %).
    const long long settling = I.solid->settling_steps();
    long long n = 0;
    const auto t_warm = Clock::now();
    double warm = 0;
    for (;;) {
      warm = std::chrono::duration<double>(Clock::now() - t_warm).count();
      if (2 * n >= F.steps || warm >= 0.7 * budget_s || (warm >= 0.3 * budget_s && n >= settling)) break;
      for (int k = 0; k < 64 && n < F.steps; ++k, ++n) stepper.step(k < 63 && n + 1 < F.steps);
    }
    if (n < settling && settling < F.steps)
      F.calibration_note = "the solid's first " + std::to_string(settling) + " steps (its thread choice) outlast " +
                           "the warm-up: timed with them; a longer --calibrate leaves them out";
    const long long n0 = n;
    const double timing_s = std::max(0.3, 1.0 - warm / budget_s) * budget_s;
    const auto t1 = Clock::now();
    double wall = 0;
    while (n < F.steps && wall < timing_s) {
      for (int k = 0; k < 64 && n < F.steps; ++k, ++n) stepper.step(k < 63 && n + 1 < F.steps);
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
  } catch (const Error& e) {
    F.calibration_note = std::string("calibration stopped: ") + e.what();
  }
}

namespace {

template <class A, class W>
void world_fields(A& a, W& w) {
  w.for_each_array([&](auto& v) { a(v); });
  a(w.kind, w.id, w.width, w.gravity, w.time, w.step, w.viscous_damping, w.friction_scale);
}

template <class A, class T>
void times_fields(A& a, T& t) {
  a(t.init_wall, t.prior_run_wall, t.prior_fluid, t.prior_neighbours, t.prior_forces,
    t.prior_integrate, t.resumes, t.checkpoints, t.last_checkpoint_t, t.before.rebuilds);
}

// A file's SHA-256, computed once per process (libraries do not change while they are loaded).
const std::string& digest_once(const fs::path& p) {
  static std::map<fs::path, std::string> cache;
  auto it = cache.find(p);
  if (it == cache.end()) it = cache.emplace(p, sha256_file(p)).first;
  return it->second;
}

// The build that runs: the executable and the framework's libraries (libliquefy*.so beside the
// core library), path and SHA-256.
std::vector<std::pair<std::string, std::string>> build_digests() {
  static const std::vector<std::pair<std::string, std::string>> digests = [] {
  std::vector<std::pair<std::string, std::string>> out;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);  // (its name; the bytes: the running file's)
  if (!ec) out.emplace_back(exe.string(), sha256_file("/proc/self/exe"));
  for (const auto& l : core_libraries()) out.emplace_back(l.string(), sha256_file(l));
  return out;
  }();
  return digests;
}

// The input files a scenario reads (a packing), path and SHA-256: a checkpoint holds the state
// the files it was started from gave.
std::vector<std::pair<std::string, std::string>> input_digests(const Simulation::Impl& I) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& sec : I.scenario.sections) {
    const OptionSet& opts = sec.plugin ? sec.plugin->options : run_options();
    for (const auto& spec : opts.specs()) {
      if (!spec.input_file || !sec.params.has(spec.name) || sec.params.string(spec.name).empty()) continue;
      // the file's canonical name: a matrix names it through its own folder (../data/x), the
      // run folder's resolved.ini, which a resume reads, by the normal path
      std::error_code ec;
      fs::path p = fs::weakly_canonical(fs::absolute(sec.params.path(spec.name)), ec);
      if (ec) p = fs::absolute(sec.params.path(spec.name)).lexically_normal();
      out.emplace_back("[" + sec.name + "] " + spec.name + " = " + p.string(),
                       fs::is_regular_file(p, ec) ? sha256_file(p) : std::string("missing"));
    }
  }
  return out;
}

// What a checkpoint must agree with to be resumed by this process: the run's resolved
// scenario (RUN/resolved.ini, unedited), its input files, the time step and the step count, the
// very build and plugin libraries that wrote it.
std::string meta_state(const Simulation::Impl& I, const CheckFigures& F, const fs::path& run_dir) {
  StateOut o;
  std::ifstream in(run_dir / "resolved.ini", std::ios::binary);
  const std::string ini((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  o(std::string(version()), std::string(commit()), kAbiVersion, ini);
  // each plugin section's library: path and SHA-256
  std::vector<std::pair<std::string, std::pair<std::string, std::string>>> libs;
  for (const auto& sec : I.scenario.sections)
    if (sec.plugin) {
      const fs::path lib = fs::absolute(sec.plugin->library);
      libs.push_back({sec.name, {lib.string(), digest_once(lib)}});
    }
  o(libs, build_digests(), input_digests(I), F.dt, F.steps);
  return o.bytes();
}

void check_meta(const Simulation::Impl& I, const CheckFigures& F, const fs::path& run_dir,
                const CheckpointFile& c) {
  StateIn in = c.section("meta");
  std::string ver, com, ini;
  int abi = 0;
  std::vector<std::pair<std::string, std::pair<std::string, std::string>>> libs;
  std::vector<std::pair<std::string, std::string>> build, inputs;
  double dt = 0;
  long long steps = 0;
  in(ver, com, abi, ini, libs, build, inputs, dt, steps);
  in.finish();
  const std::string where = (run_dir / "checkpoint.bin").string();
  // The build is compared by its bytes below (executable, framework and plugin libraries), not by
  // the commit label: a later commit that changed no code resumes.
  if (abi != kAbiVersion)
    throw Error(where + ": written by liquefy " + ver + " (commit " + com + ", plugin ABI " + std::to_string(abi) +
                "); this is " + version() + " (commit " + commit() +
                "): resume it with the build that wrote it (a resumed run continues bit for bit only on the same code)");
  std::ifstream ini_now(run_dir / "resolved.ini", std::ios::binary);
  if (ini != std::string((std::istreambuf_iterator<char>(ini_now)), std::istreambuf_iterator<char>()))
    throw Error((run_dir / "resolved.ini").string() + " was changed after the checkpoint was written "
                "(resume continues the run that wrote it; to run something else, start a new run)");
  for (const auto& [sec, lib] : libs) {
    const auto* r = I.scenario.find(sec);
    const std::string now = r && r->plugin ? digest_once(fs::absolute(r->plugin->library)) : "";
    if (now != lib.second)
      throw Error(where + ": [" + sec + "] was written by the plugin library " + lib.first + " (SHA-256 " +
                  lib.second.substr(0, 12) + "...); this run would load " +
                  (r && r->plugin ? fs::absolute(r->plugin->library).string() + " (SHA-256 " + now.substr(0, 12) + "...)"
                                  : std::string("no plugin for it")) +
                  ": resume with the libraries that wrote it");
  }
  if (build != build_digests()) {
    std::string was;
    for (const auto& [path, digest] : build) was += (was.empty() ? "" : ", ") + path;
    throw Error(where + ": written by another build of liquefy (" + was +
                ": their SHA-256 differ from this one's): resume with the build that wrote it");
  }
  // each input file by its key, canonical name and content (both sides from input_digests: a
  // checkpoint of another build was refused above)
  const auto now = input_digests(I);
  if (now.size() != inputs.size())
    throw Error(where + ": the checkpoint's run read " + std::to_string(inputs.size()) + " input files, this one " +
                std::to_string(now.size()) + " (the scenario resolves differently now)");
  for (std::size_t k = 0; k < inputs.size(); ++k) {
    if (now[k].first != inputs[k].first)
      throw Error(where + ": the checkpoint's run read " + inputs[k].first + ", this one " + now[k].first +
                  " (the scenario resolves differently now)");
    if (now[k].second != inputs[k].second)
      throw Error(where + ": the input file " + inputs[k].first +
                  " changed after the checkpoint was written (its SHA-256 differs): the run's state "
                  "comes from the old file; start a new run");
  }
  if (dt != F.dt || steps != F.steps) {
    std::ostringstream m;
    m.precision(17);
    m << where << ": the checkpoint's run has dt = " << dt << " s and " << steps << " steps, this one "
      << F.dt << " s and " << F.steps << " (the scenario resolves differently now)";
    throw Error(m.str());
  }
}

// The run folder's CSVs (the diagnostics' series and files of their own) must still hold what
// they held at the checkpoint: they are cut back to it, never grown.
void check_files(const fs::path& run_dir, const CheckpointFile& c) {
  StateIn in = c.section("files");
  std::vector<std::pair<std::string, std::uintmax_t>> files;
  in(files);
  in.finish();
  for (const auto& [name, bytes] : files) {
    std::error_code ec;
    const std::uintmax_t now = fs::file_size(run_dir / name, ec);
    if (ec || now < bytes)
      throw Error((run_dir / name).string() + ": " + (ec ? std::string("missing") : std::to_string(now) + " bytes") +
                  ", the checkpoint expects at least " + std::to_string(bytes) +
                  " (removed or cut short after the checkpoint; the run cannot resume)");
  }
}

}  // namespace

void Simulation::check_checkpoint(const fs::path& run_dir, const CheckpointFile& checkpoint) const {
  try {
    check_meta(*impl_, figures_, run_dir, checkpoint);
    check_files(run_dir, checkpoint);
  } catch (const ResumeRefused&) {
    throw;
  } catch (const Error& e) {
    throw ResumeRefused(e.what());
  }
}

Summary Simulation::run(const fs::path& run_dir, const std::function<void()>& started) {
  return run_or_resume(run_dir, started, nullptr);
}

Summary Simulation::resume(const fs::path& run_dir, const CheckpointFile& checkpoint) {
  return run_or_resume(run_dir, {}, &checkpoint);
}

Summary Simulation::run_or_resume(const fs::path& run_dir, const std::function<void()>& started,
                                  const CheckpointFile* cp) {
  auto& I = *impl_;
  auto& w = I.world;
  auto& log = *I.log;
  const auto& F = figures_;
  Summary summary;
  record_setup(I, F, summary);

  w.gravity = -I.run.real("gravity");
  auto wall_clock0 = Clock::now();
  const double progress_every = I.run.real("progress_interval");
  RunTimes times;
  double next_checkpoint = 0;
  const double checkpoint_every = I.run.real("checkpoint_interval");
  const bool can_checkpoint = I.not_checkpointable.empty();
  std::optional<Stepper> stepper_slot;

  // (before initialisation reads the input files; unused when resuming). Only a run with
  // periodic checkpoints pays for the digests here; one that writes a checkpoint only at a
  // signal takes them then (the executable's bytes are the running file's either way).
  const std::string meta_at_start =
      cp || !(checkpoint_every > 0 && can_checkpoint) ? std::string() : meta_state(I, F, run_dir);
  if (!cp) {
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
    times.init_wall = std::chrono::duration<double>(Clock::now() - wall_clock0).count();
    log.info("initialised {} grains ({} free) in {:.1f} s", w.size(), w.count(GrainKind::Free),
             times.init_wall);
    // ---- the run proper: time starts at 0 ----
    stepper_slot.emplace(begin_run(I));
    next_checkpoint = checkpoint_every;
  } else {
    // ---- resumed: everything as the checkpoint left it, no initialisation, no priming ----
    // Everything that can refuse comes before the run folder is touched (ResumeRefused).
    try {
    check_meta(I, F, run_dir, *cp);
    check_files(run_dir, *cp);
    {
      StateIn in = cp->section("world");
      world_fields(in, w);
      in.finish();
      w.validate();
    }
    {
      StateIn in = cp->section("summary");
      summary.load(in);  // the records of the run's start (its scenario, its initialisation)
      in.finish();
    }
    {
      StateIn in = cp->section("run");
      times_fields(in, times);
      in(next_checkpoint);
      in.finish();
    }
    ++times.resumes;
    auto restore = [&](const char* sec, auto&& f) {
      StateIn in = cp->section(sec);
      f(in);
      in.finish();
    };
    restore("solid", [&](StateIn& in) { I.solid->restore(w, *I.law, in); });
    I.solid_ready = true;
    restore("contact", [&](StateIn& in) { I.law->load_state(in); });
    if (I.permeability) restore("permeability", [&](StateIn& in) { I.permeability->load_state(in); });
    if (I.driver) {
      I.driver->setup(w);
      restore("driver", [&](StateIn& in) { I.driver->load_state(in); });
    }
    if (I.fluid) restore("fluid", [&](StateIn& in) { I.fluid->restore(w, I.permeability.get(), in); });
    } catch (const ResumeRefused&) {
      throw;
    } catch (const Error& e) {
      throw ResumeRefused(e.what());
    }
    stepper_slot.emplace(w, *I.solid, I.dt);
    stepper_slot->set_driver(I.driver.get());
    stepper_slot->set_fluid(I.fluid.get(), I.fluid_every);
    stepper_slot->enable_guard(I.run.real("max_speed"));
    log.info("resumed from {} at t = {} s (step {} of {})", (run_dir / "checkpoint.bin").string(), w.time,
             w.step, F.steps);
  }
  Stepper& stepper = *stepper_slot;
  // The checkpoints' identity, taken at the run's start (a resumed run carries its checkpoint's
  // forward): a rebuild or an input file rewritten while the run goes on does not become it.
  const std::string meta = cp ? cp->bytes_of("meta") : meta_at_start;
  // (known once the plugins are set up)
  bool exact_checkpoints = true;
  std::string inexact_plugin;  // "[fluid] dpp's solver"
  {
    auto exact = [&](const Plugin* p, const std::string& sec) {
      if (!p || p->checkpoints_exact() || !exact_checkpoints) return;
      exact_checkpoints = false;
      const auto* r = I.scenario.find(sec);
      inexact_plugin = "[" + sec + "] " + (r && r->plugin ? r->plugin->manifest->name : "") + "'s solver";
    };
    exact(I.solid.get(), "solid");
    exact(I.fluid.get(), "fluid");
    for (const auto& d : I.diags.entries) exact(d.obj.get(), "diagnostic." + d.name);
  }
  const Summary start_summary = summary;  // what a checkpoint keeps of the summary

  // The summary's space is set aside before any output: a disk that fills up during the run
  // still gets its summary (and its status) at the end.
  // (a new run's folder was given its reserve when it was made: not written twice)
  {
    std::error_code ec;
    const auto size = fs::file_size(run_dir / "summary.json", ec);
    if (ec || size < kSummaryReserve) Summary::reserve(run_dir / "summary.json", kSummaryReserve);
  }
  try {
    if (!cp)
      I.diags.start(w, *I.solid, I.fluid.get(), F.drive, I.dt, F.duration, run_dir);
    else
      I.diags.resume(w, *I.solid, I.fluid.get(), F.drive, I.dt, F.duration, run_dir, *cp);
  } catch (const std::exception& e) {  // the summary says why, not "started"
    Summary failed = summary;
    failed.set("status", std::string(cp ? "failed to resume: " : "failed before the first step: ") + e.what());
    failed.write(run_dir / "summary.json");
    throw;
  }
  if (started) started();

  if (!cp) times.before = I.solid->stats();  // the preparation's share is not the run's
  const SolidStats segment0 = I.solid->stats();  // this process's timers start here
  const long long steps = F.steps;
  const double nfree = static_cast<double>(w.count(GrainKind::Free));
  auto t_start = Clock::now();
  auto t_last = t_start;
  long long last_step = w.step;
  std::string status = "completed";

  // The whole state into RUN/checkpoint.bin (atomically: a kill leaves the previous one).
  const fs::path checkpoint_file = run_dir / "checkpoint.bin";
  auto write_checkpoint = [&] {
    if (stepper.ahead())  // (a checkpoint holds a whole step's state)
      throw Error("internal error: a checkpoint of a step that ran the next one's first half");
    const auto t0 = Clock::now();
    CheckpointFile c;
    c.add("meta", meta.empty() ? meta_state(I, F, run_dir) : meta);
    RunTimes t = times;
    const SolidStats now = I.solid->stats();
    t.prior_run_wall += std::chrono::duration<double>(Clock::now() - t_start).count();
    t.prior_fluid += stepper.fluid_seconds();
    t.prior_neighbours += now.time_neighbours - segment0.time_neighbours;
    t.prior_forces += now.time_forces - segment0.time_forces;
    t.prior_integrate += now.time_integrate - segment0.time_integrate;
    ++t.checkpoints;
    t.last_checkpoint_t = w.time;
    {
      StateOut o;
      times_fields(o, t);
      o(next_checkpoint);
      c.add("run", std::move(o.bytes()));
    }
    {
      StateOut o;
      world_fields(o, w);
      c.add("world", std::move(o.bytes()));
    }
    {
      StateOut o;
      start_summary.save(o);
      c.add("summary", std::move(o.bytes()));
    }
    auto plugin = [&](const char* sec, Plugin* p) {
      if (!p) return;
      StateOut o;
      p->save_state(o);
      c.add(sec, std::move(o.bytes()));
    };
    plugin("solid", I.solid.get());
    plugin("contact", I.law.get());
    plugin("permeability", I.permeability.get());
    plugin("driver", I.driver.get());
    plugin("fluid", I.fluid.get());
    I.diags.save(c);  // (flushes every CSV: their lengths are final now)
    {
      std::vector<std::pair<std::string, std::uintmax_t>> files;
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(run_dir, ec))
        if (e.is_regular_file() && e.path().extension() == ".csv")
          files.emplace_back(e.path().filename().string(), e.file_size());
      std::sort(files.begin(), files.end());
      StateOut o;
      o(files);
      c.add("files", std::move(o.bytes()));
    }
    c.write(checkpoint_file);
    times.checkpoints = t.checkpoints;
    times.last_checkpoint_t = t.last_checkpoint_t;
    log.info("checkpoint at t = {} s (step {}): {} ({:.2f} MB, {:.2f} s)", w.time, w.step,
             checkpoint_file.string(), static_cast<double>(c.bytes()) / 1e6,
             std::chrono::duration<double>(Clock::now() - t0).count());
  };

  StopSignals stop_signals;
  int stopped_by = 0;
  try {
    for (long long k = w.step; k < steps; ++k) {
      if (g_stop_signal && !stepper.ahead()) {  // (after a step run ahead: one more step first)
        stopped_by = g_stop_signal;
        std::ostringstream m;
        m << "interrupted at t = " << w.time << " s (step " << w.step << ") by "
          << stop_signal_name(stopped_by);
        status = m.str();
        if (can_checkpoint && !exact_checkpoints && times.checkpoints > 0 && checkpoint_every > 0) {
          // (a checkpoint here would restart a solver where the uninterrupted run does not)
          log.warn("{}: writing the outputs so far; the checkpoint at t = {} s stays (a checkpoint "
                   "restarts {}, which the uninterrupted run does not do here): `liquefy resume {}` "
                   "continues from it",
                   status, times.last_checkpoint_t, inexact_plugin, run_dir.string());
        } else if (can_checkpoint) {
          if (!exact_checkpoints)
            log.warn("{}: a checkpoint here restarts {}: the resumed run will differ from an "
                     "uninterrupted one by that restart (set [run] checkpoint_interval for runs "
                     "that resume bit for bit)", status, inexact_plugin);
          log.warn("{}: writing a checkpoint and the outputs so far (`liquefy resume {}` continues)",
                   status, run_dir.string());
          I.diags.flush(log);  // (a CSV that cannot be written fails the run, as at progress lines)
          try {
            write_checkpoint();
          } catch (const std::exception& e) {
            log.error("the checkpoint failed: {}", e.what());
          }
        } else {
          log.warn("{}: writing the outputs so far (no checkpoint: {} cannot save its state)", status,
                   I.not_checkpointable.front());
        }
        break;
      }
      // The next step's first half kick runs at the end of this one where nothing reads the
      // state in between: not the last step, no stop asked, no progress line (it flushes the
      // diagnostics' files), no diagnostic and no checkpoint due after it (the guard's steps the
      // stepper leaves out itself).
      const auto checkpoint_due = [&](double time) {
        return checkpoint_every > 0 && time >= next_checkpoint - 0.5 * I.dt;
      };
      const bool run_ahead = k + 1 < steps && !g_stop_signal && (k & 1023) != 1023 &&
                             !I.diags.due_after_step(w, I.dt) && !checkpoint_due(w.time + I.dt);
      stepper.step(run_ahead);
      // (the predictions above and what follows must agree: nothing may read a state run ahead)
      if (stepper.ahead() && (I.diags.due_now(w, I.dt) || checkpoint_due(w.time) || (k & 1023) == 1023))
        throw Error("internal error: a diagnostic, checkpoint or progress line is due after a step "
                    "that ran the next one's first half (step " + std::to_string(w.step) + ")");
      I.diags.execute_due(w, I.dt);
      if (checkpoint_due(w.time)) {
        const double due = next_checkpoint;
        while (next_checkpoint <= w.time + 0.5 * I.dt) next_checkpoint += checkpoint_every;
        if (due < F.duration - 0.5 * I.dt) {  // (none at the run's end: `check` counts the same)
          I.diags.flush(log);  // (a CSV that cannot be written fails the run, as at progress lines)
          try {
            write_checkpoint();
          } catch (const std::exception& e) {  // the run goes on; the previous checkpoint stays
            log.error("the checkpoint at t = {} s failed (the previous one stays): {}", w.time, e.what());
          }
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
  if (cp) {  // this process's timers began at the checkpoint's, not at the run's start
    times.after.time_neighbours -= segment0.time_neighbours;
    times.after.time_forces -= segment0.time_forces;
    times.after.time_integrate -= segment0.time_integrate;
    times.before.time_neighbours = times.before.time_forces = times.before.time_integrate = 0;
  }
  times.fluid = stepper.fluid_seconds();
  times.steps_run_ahead = stepper.steps_run_ahead();
  times.diagnostics = I.diags.seconds();
  record_end(I, F, times, status, summary);

  if (const std::string& sp = I.run.string("save_packing"); !sp.empty() && !stopped_by) {
    const fs::path p = run_dir / sp;  // (a bare name: preflight)
    std::ostringstream c;
    c << "written by liquefy run " << I.scenario.file.string() << " at t = " << w.time << " s";
    try {
      check_inside(run_dir, sp, "[run] save_packing");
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
  if (status == "completed") {  // a finished run keeps no checkpoint (nothing left to resume)
    std::error_code ec;
    fs::remove(checkpoint_file, ec);
  }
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
