// The diagnostics' schedule and life cycle within a run (as OpenFOAM's function objects):
// start, execute at the framework's interval, write with the progress lines, end.
#include <functional>

#include "liquefy/error.hpp"

#include "simulation_impl.hpp"

namespace liquefy {

namespace {
// A diagnostic's failure as the user reads it: its section named (a plugin's own message, e.g.
// "layer measurement: no free grains", names no key).
[[noreturn]] void rethrow_named(const std::string& name, const std::exception& e) {
  const std::string what = e.what();
  if (what.find("[diagnostic." + name + "]") != std::string::npos) throw Error(what);
  throw Error("[diagnostic." + name + "]: " + what);
}
}  // namespace

void DiagnosticSchedule::start(World& w, const SolidModel& solid, const FluidModel* fluid,
                               const DriveInfo& drive, double dt, double duration,
                               const std::filesystem::path& run_dir) {
  for (auto& d : entries) try {
    d.ctx.reset(new DiagnosticContext{w, solid, fluid, drive, dt, duration, run_dir, d.name});
    d.series = TimeSeries(run_dir / (d.name + ".csv"));
    d.obj->start(*d.ctx, d.series);
  } catch (const std::exception& e) {
    rethrow_named(d.name, e);
  }
  for (auto& d : entries) try {
    d.obj->execute(*d.ctx, d.series);
    d.next = d.interval;
  } catch (const std::exception& e) {
    rethrow_named(d.name, e);
  }
}

void DiagnosticSchedule::save(CheckpointFile& c) {
  StateOut sched;
  sched(entries.size(), seconds_);
  for (auto& d : entries) {
    d.obj->write(*d.ctx);  // its own files flushed: their lengths are part of its state
    d.series.flush();
    StateOut o;
    d.obj->save_state(o);
    c.add("diagnostic." + d.name, std::move(o.bytes()));
    sched(d.name, d.next, d.series.names(), d.series.bytes(), d.series.rows());
  }
  c.add("schedule", std::move(sched.bytes()));
}

void DiagnosticSchedule::resume(World& w, const SolidModel& solid, const FluidModel* fluid,
                                const DriveInfo& drive, double dt, double duration,
                                const std::filesystem::path& run_dir, const CheckpointFile& c) {
  StateIn sched = c.section("schedule");
  sched.expect(entries.size(), "the number of diagnostics");
  sched(seconds_);
  for (auto& d : entries) {
    std::string name;
    std::vector<std::string> names;
    std::uintmax_t bytes = 0;
    std::size_t rows = 0;
    sched(name, d.next, names, bytes, rows);
    if (name != d.name)
      throw Error(sched.what() + ": diagnostic " + name + " where the scenario has " + d.name);
    d.ctx.reset(new DiagnosticContext{w, solid, fluid, drive, dt, duration, run_dir, d.name});
    d.series = TimeSeries(run_dir / (d.name + ".csv"));
    d.series.reopen(names, bytes, rows);
    StateIn in = c.section("diagnostic." + d.name);
    d.obj->resume(*d.ctx, d.series, in);
    in.finish();
  }
  sched.finish();
}

bool DiagnosticSchedule::due(const Entry& d, long long step, double time, double dt) {
  return d.every > 0 ? step % d.every == 0 : time >= d.next - 0.5 * dt;
}

bool DiagnosticSchedule::any_due(long long step, double time, double dt) const {
  for (const auto& d : entries)
    if (due(d, step, time, dt)) return true;
  return false;
}

void DiagnosticSchedule::execute_due(const World& w, double dt) {
  for (auto& d : entries) {
    if (!due(d, w.step, w.time, dt)) continue;
    const auto t0 = Clock::now();
    d.obj->execute(*d.ctx, d.series);
    seconds_ += std::chrono::duration<double>(Clock::now() - t0).count();
    if (d.every == 0)
      while (d.next <= w.time + 0.5 * dt) d.next += d.interval;
  }
}

bool DiagnosticSchedule::due_now(const World& w, double dt) const {
  return any_due(w.step, w.time, dt);
}

bool DiagnosticSchedule::due_after_step(const World& w, double dt) const {
  return any_due(w.step + 1, w.time + dt, dt);
}

void DiagnosticSchedule::flush(spdlog::logger& log) {
  for (auto& d : entries) {
    d.series.flush();  // a failing CSV stops the run (outputs up to then kept)
    try {
      d.obj->write(*d.ctx);
    } catch (const std::exception& e) {  // retried at the end; the run goes on
      log.warn("[diagnostic.{}] write failed: {}", d.name, e.what());
    }
  }
}

void DiagnosticSchedule::finish(Summary& summary, std::string& status, spdlog::logger& log) {
  // A failing diagnostic must not lose the others' outputs, nor its own summary keys.
  auto guarded = [&](const std::string& name, const char* what, const std::function<void()>& f) {
    try {
      f();
    } catch (const std::exception& e) {
      log.error("[diagnostic.{}] {} failed: {}", name, what, e.what());
      if (status == "completed") status = "diagnostic " + name + " " + what + " failed: " + e.what();
    }
  };
  for (auto& d : entries) {
    if (!d.ctx) continue;
    guarded(d.name, "write", [&] { d.obj->write(*d.ctx); });
    guarded(d.name, "end", [&] { d.obj->end(*d.ctx, summary); });
    guarded(d.name, "csv", [&] { d.series.flush(); });
  }
}

}  // namespace liquefy
