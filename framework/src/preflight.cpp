// Preflight: the derived figures (time step, stability limits, run length, the fluid's
// numbers) and every check that can run before the run folder exists; `liquefy check` prints
// the report.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/files.hpp"
#include "simulation_impl.hpp"

namespace liquefy {

namespace fs = std::filesystem;

// Throughput assumed by `liquefy check` for its wall-time estimate: the single-thread figure
// measured by bench/dem-throughput on the paper layer (4.27e7, docs/performance.md), rounded
// down; fluid coupling adds ~20-30 % (docs/validation.md).
static constexpr double kAssumedParticleStepsPerSecond = 4.0e7;
static constexpr double kMinStepSeconds = 2e-6;

// [run] save_packing names a file the run writes at its end: refused now, not after the run,
// when it cannot be one. It is a file of the (new) run folder: a safe bare name (letters,
// digits, '_', '-', '.'), not one of the folder's own files.
static void check_save_packing(const Params& run) {
  const std::string& sp = run.string("save_packing");
  if (sp.empty()) return;
  if (sp.front() == '/')
    run.fail("save_packing", "'" + sp + "': an absolute path; the packing is written inside the run folder "
                             "(give a file name, and copy it from there)");
  if (sp.find('/') != std::string::npos)
    run.fail("save_packing", "'" + sp + "': a file of the run folder is a bare name (no folder part)");
  if (const std::string why = unsafe_name(sp); !why.empty())
    run.fail("save_packing", "'" + sp + "': " + why);
  if (run_folder_entry(sp) || sp == "snapshots")
    run.fail("save_packing", "'" + sp + "' is one of the run folder's own files");
}

// The run's length in steps: refused when no run could reach it (or it overflows), when not one
// step fits, and at 0 steps unless the run saves what its initializer prepared.
static void run_length(const Simulation::Impl& I, CheckFigures& F) {
  F.duration = I.run.real("duration");
  // A step count that no run could reach (or that overflows): a duration or a step far off.
  if (!(F.duration / F.dt <= 1e12)) {
    std::ostringstream m;
    m << "duration " << F.duration << " s at dt = " << F.dt << " s is " << F.duration / F.dt
      << " steps, more than 1e12 (years of wall time)"
      << (F.dt_auto ? "; the automatic dt = [run] dt_factor (" + std::to_string(I.run.real("dt_factor")) +
                          ") x sqrt(m_min / k) follows the [contact] law's stiffness and the grains' mass ([initializer] "
                          "density and radii)"
                    : "");
    I.run.fail("duration", m.str());
  }
  F.steps = static_cast<long long>(std::ceil(F.duration / F.dt - 1e-9));
  // duration = 0 is a run of the initializer alone, a preparation that saves its packing; any
  // other duration holds at least one whole step.
  if (F.duration > 0 && !(F.dt <= F.duration * (1 + 1e-9))) {
    std::ostringstream m;
    m << "dt = " << F.dt << " s is longer than the run's duration " << F.duration
      << " s: not one step fits (give a dt below the duration, or duration = 0 with save_packing "
         "for a run of the initializer alone)";
    I.run.fail(F.dt_auto ? "duration" : "dt", m.str());
  }
  if (F.duration == 0 && I.run.string("save_packing").empty())
    I.run.fail("duration", "0: a run of 0 steps does nothing but initialise (give a duration, or "
                           "save_packing to keep what the initializer prepared)");
}

void preflight(Simulation::Impl& I, CheckFigures& F) {
  const ResolvedScenario& s = I.scenario;
  check_save_packing(I.run);
  // Derived figures and the cross-field rule on the time step, before anything is allocated.
  GrainEstimate est = I.init->estimate();
  F.free_grains = est.free;
  F.wall_grains = est.wall;
  F.dt_auto = !I.run.has("dt");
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
        << " kg from their radius " << F.r_min << " m and [initializer] density " << est.density
        << " kg/m^3, r_eff = " << 0.5 * F.r_min << " m): the contact is overdamped (lower its damping, "
        << "or check the grains' density and radius) or has no stiffness, and no stable time step follows from it";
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
  run_length(I, F);
  F.estimated_rate = kAssumedParticleStepsPerSecond;
  if (I.fluid) {
    const Params& fp = s.find("fluid")->params;
    if (auto ci = fp.optional_real("coupling_interval")) {
      const double n = std::round(*ci / F.dt);
      if (n < 1) {
        std::ostringstream m;
        m << "shorter than one solid step (dt = " << F.dt << " s)";
        fp.fail("coupling_interval", m.str());
      }
      I.fluid_every = static_cast<long long>(n);
    }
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
    I.fluid_report = I.fluid->check_report(in);
  }
  // (a step costs at least the loop's own work, whatever the grain count: 2.1 us measured for two
  // grains, collision-hertz.ini, on this project's 2-core machine)
  F.estimated_wall_s = static_cast<double>(F.steps) *
                       std::max(kMinStepSeconds, static_cast<double>(F.free_grains) / F.estimated_rate);
  I.dt = F.dt;

  // Diagnostics: the framework's schedule against the time step, then their own checks.
  DiagnosticCheck dc;
  dc.fluid = static_cast<bool>(I.fluid);
  dc.fluid_grid = I.fluid && I.fluid->has_grid();
  dc.layer_depth = I.fluid && I.fluid->level() > 0 ? I.fluid->level() : est.height;
  dc.dt = F.dt;
  dc.duration = F.duration;
  dc.period = F.period;
  std::vector<std::string> errors;  // every diagnostic's error in one pass
  for (auto& d : I.diags.entries) try {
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
      I.skipped.push_back(e.what());
      d.obj.reset();
    }
  } catch (const Error& e) {
    errors.push_back(e.what());
  }
  if (errors.size() == 1) throw Error(errors.front());
  if (errors.size() > 1) {
    std::string all = std::to_string(errors.size()) + " errors in the diagnostics:";
    for (const auto& e : errors) all += "\n  " + e;
    throw Error(all);
  }
  auto& E = I.diags.entries;
  E.erase(std::remove_if(E.begin(), E.end(), [](const DiagnosticSchedule::Entry& d) { return !d.obj; }),
          E.end());
  if (s.find("permeability") && I.fluid && !I.fluid->needs_permeability())
    I.notes.push_back("[permeability] " + std::string(s.find("permeability")->plugin->manifest->name) +
                     " is not used: the fluid model " + s.find("fluid")->plugin->manifest->name +
                     " has no Darcy flow");
  if (s.find("permeability") && !I.fluid)
    I.notes.push_back("[permeability] is not used: the scenario has no [fluid]");

  // Checkpoints: every plugin must save its state, else no checkpoint is written (SIGTERM
  // then only flushes) and an interval is refused.
  I.not_checkpointable.clear();
  auto plugin_name = [&](const std::string& sec) {
    const auto* r = s.find(sec);
    return std::string(r && r->plugin ? r->plugin->manifest->name : "?");
  };
  auto need = [&](const Plugin* p, const std::string& sec) {
    if (p && !p->checkpoints()) I.not_checkpointable.push_back("[" + sec + "] " + plugin_name(sec));
  };
  need(I.solid.get(), "solid");
  need(I.law.get(), "contact");
  need(I.fluid.get(), "fluid");
  need(I.permeability.get(), "permeability");
  need(I.driver.get(), "driver");
  for (const auto& d : I.diags.entries) need(d.obj.get(), "diagnostic." + d.name);
  const double ci = I.run.real("checkpoint_interval");
  if (ci > 0) {
    if (!std::isfinite(ci)) I.run.fail("checkpoint_interval", "must be finite (0 for none)");
    if (ci < F.dt) {
      std::ostringstream m;
      m << "checkpoint_interval " << ci << " s is shorter than the time step " << F.dt << " s";
      I.run.fail("checkpoint_interval", m.str());
    }
    if (!I.not_checkpointable.empty()) {
      std::string list;
      for (const auto& n : I.not_checkpointable) list += (list.empty() ? "" : ", ") + n;
      I.run.fail("checkpoint_interval", "these plugins do not save their state, so the run cannot be "
                                        "checkpointed: " + list + " (set 0, or remove them)");
    }
  }
}

std::string check_report(const Simulation::Impl& I, const CheckFigures& F) {
  const auto& s = I.scenario;
  std::ostringstream o;
  o.precision(4);
  o << "scenario        " << escape_value(s.file.string()) << "\n";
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
  if (I.fluid)
    o << "fluid coupling  every " << I.fluid_every << " solid steps = "
      << static_cast<double>(I.fluid_every) * F.dt << " s\n";
  if (F.calibrated)
    o << "estimated wall  " << format_hms(F.estimated_wall_s) << " + initialisation "
      << F.init_wall_s << " s, calibrated on this machine (" << F.calibration_steps
      << " steps in " << F.calibration_wall_s << " s: " << F.estimated_rate
      << " particle-steps/s, fluid and driver included, diagnostics not)"
      << (F.calibration_note.empty() ? "" : "; " + F.calibration_note) << "\n";
  else
    o << "estimated wall  " << format_hms(F.estimated_wall_s) << " on one thread (at "
      << F.estimated_rate << " particle-steps/s, excluding initialisation)"
      << (F.calibration_note.empty() ? "" : "; " + F.calibration_note) << "\n";
  const double ci = I.run.real("checkpoint_interval");
  if (!I.not_checkpointable.empty()) {
    o << "checkpoints     not possible: ";
    for (std::size_t k = 0; k < I.not_checkpointable.size(); ++k)
      o << (k ? ", " : "") << I.not_checkpointable[k];
    o << " cannot save its state (SIGTERM only flushes the outputs)\n";
  } else if (ci > 0) {
    o << "checkpoints     every " << ci << " s of simulated time ("
      << std::max(0LL, static_cast<long long>(std::ceil((F.duration - 0.5 * F.dt) / ci)) - 1)
      << " in the run) into RUN/checkpoint.bin, "
      << "and at SIGTERM/SIGINT; `liquefy resume RUN` continues\n";
  } else {
    o << "checkpoints     at SIGTERM/SIGINT only ([run] checkpoint_interval = 0); `liquefy resume RUN` continues\n";
  }
  if (!I.fluid_report.empty()) o << I.fluid_report;
  for (const auto& d : s.disabled) o << "disabled        [" << d << "] by plugin = none\n";
  for (const auto& d : s.dropped) o << "dropped key     " << d << "\n";
  for (const auto& d : I.skipped) o << "skipped         " << d << "\n";
  for (const auto& d : I.notes) o << "note            " << d << "\n";
  for (const auto& d : s.warnings) o << "warning         " << d << "\n";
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

}  // namespace liquefy
