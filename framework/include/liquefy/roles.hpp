#pragma once
// The plugin roles: one abstract interface each. Hot loops dispatch once per batch: a contact
// law sees every touching pair of a step in one call; the solid steps every grain in one call.
#include <cstddef>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "liquefy/contact_batch.hpp"
#include "liquefy/state.hpp"
#include "liquefy/world.hpp"

namespace liquefy {

class TimeSeries;
class Summary;

// Base of every plugin object. Its virtual destructor lives in liquefy_core so that type
// information is shared between the host and every plugin library (dynamic_cast across them).
class Plugin {
 public:
  virtual ~Plugin();
  // Checkpoints ([run] checkpoint_interval, `liquefy resume`; docs/plugin-guide.md):
  // checkpoints() is true when save_state writes every value the plugin keeps between calls
  // that a resumed run needs to continue bit for bit. Contact, permeability, driver and
  // initializer plugins default to true with nothing saved (laws and drives computed from
  // their parameters); solid, fluid and diagnostic plugins default to false, and a scenario
  // with one that says false refuses checkpoint_interval (check names it).
  virtual bool checkpoints() const { return true; }
  // Writes the state (liquefy/state.hpp). Called between two steps, after the diagnostics of
  // the step ran. May restart a solver whose history cannot be saved (dpp's CVODE), as long as
  // the restarted state is what the resumed run reads back.
  virtual void save_state(StateOut&) {}
  // Reads it back, after setup (contact, permeability, driver plugins).
  virtual void load_state(StateIn&) {}
  // False when writing a checkpoint changes what follows (a solver restarted at it: dpp's CVODE).
  // A resumed run still equals the uninterrupted one with the same checkpoints; SIGTERM/SIGINT
  // then keep the last periodic checkpoint rather than write one the uninterrupted run lacks.
  virtual bool checkpoints_exact() const { return true; }
};

// ---------------------------------------------------------------- contact
class ContactLaw : public Plugin {
 public:
  // Number of history values per neighbour pair (tangential spring, ...), read through
  // ContactBatch::history(c).
  virtual int history_size() const = 0;
  // What the batch must carry beyond the always-present arrays (ContactBatch).
  virtual ContactNeeds needs() const { return {}; }
  // Fills b.fn[c], b.ft[c] (and b.torque_i/j[c] when needs().torque) for c in [begin, end) and
  // updates history, with b.step's time step and Coulomb coefficient. Must be thread-safe for
  // disjoint ranges (the solid may call it from several threads on slices of one batch).
  virtual void compute(ContactBatch& b, std::size_t begin, std::size_t end) const = 0;
  // Called when a pair's (i, j) order is reversed across a neighbour-list rebuild.
  virtual void flip_history(double* /*h*/) const {}
  // Duration of a head-on collision of a pair with effective mass m_eff and radius r_eff [s].
  virtual double collision_time(double m_eff, double r_eff) const = 0;
  // sqrt(m / k) with the law's (effective) normal stiffness k: the unit of the time step rule.
  virtual double stiffness_time(double m, double r) const = 0;
  // The Coulomb coefficient; the solid hands friction() x World::friction_scale to compute() as
  // b.step.friction.
  virtual double friction() const = 0;
  // Linearised viscous damping rate c of a pair's relative motion, force = c m_eff d(delta)/dt
  // [1/s], at the overlap stiffness_time() refers to; 0 = undamped. Sets the integrator's
  // stability limit together with the stiffness (check).
  virtual double damping_rate(double /*m_eff*/, double /*r_eff*/) const { return 0.0; }
};

// ---------------------------------------------------------------- solid
struct SolidStats {
  std::size_t pairs = 0;      // neighbour-list entries
  std::size_t contacts = 0;   // touching pairs at the last force evaluation
  std::size_t rebuilds = 0;   // neighbour-list rebuilds so far
  std::size_t threads = 1;    // threads the solid's loops use now
  double time_neighbours = 0, time_forces = 0, time_integrate = 0;  // accumulated wall time [s]
};

class SolidModel : public Plugin {
 public:
  virtual void setup(World& w, const ContactLaw& law) = 0;
  // In place of setup when a run resumes: the world is the checkpoint's (grain order, forces of
  // the last step); the solid reads its state (neighbour list, contact history) and must not
  // reorder the grains. Forces are not recomputed: the next step continues from the world's.
  virtual void restore(World& w, const ContactLaw& law, StateIn& state);
  bool checkpoints() const override { return false; }
  // Velocity Verlet, split around the force evaluation so that the driver and the fluid act at
  // the right moment: first_half = half kick + drift; second_half = half kick.
  virtual void first_half(World& w, double dt) = 0;
  virtual void compute_forces(World& w, double dt) = 0;
  virtual void second_half(World& w, double dt) = 0;
  // compute_forces then second_half, as the scheduler's step calls them: one call, so that a
  // solid may fuse them (dem2d's threads kick each grain right after summing its force, one
  // synchronisation fewer per step). Same result as the two calls.
  virtual void forces_and_second_half(World& w, double dt) {
    compute_forces(w, dt);
    second_half(w, dt);
  }
  // forces_and_second_half, then the next step's first_half, in one call: a solid may fuse the
  // two half kicks in one pass over the grains. The stepper calls it only where nothing looks at
  // the state between the two steps (no diagnostic, checkpoint, guard, progress line or end of
  // run due): the next step then skips its first_half. Same result as the calls it replaces.
  virtual void forces_second_and_next_first_half(World& w, double dt) {
    forces_and_second_half(w, dt);
    first_half(w, dt);
  }
  virtual SolidStats stats() const = 0;
  // Steps from the run's start whose cost is not yet the run's (a solid still choosing its
  // threads by timing them, say): `liquefy check`'s calibration warms up through them before it
  // times, where its budget allows (and says when it does not).
  virtual long long settling_steps() const { return 0; }
  // The touching pairs of the last force evaluation (one batch per thread).
  virtual const std::vector<ContactBatch>& contacts() const = 0;
  // The largest step at which the integrator is stable on the linear mode x'' = -omega^2 x - c x'
  // [s] (check applies it to the smallest pair and to a chain of the smallest grains);
  // infinity when the integrator does not know.
  virtual double stable_step(double /*omega*/, double /*c*/) const {
    return std::numeric_limits<double>::infinity();
  }
};

// ---------------------------------------------------------------- permeability
// kappa(phi, r2) on whole grid fields: one call per coupling step, never one per cell.
class PermeabilityLaw : public Plugin {
 public:
  virtual void evaluate(const double* phi, const double* r2, double* kappa, std::size_t n) const = 0;
  double at(double phi, double r2) const {
    double k = 0;
    evaluate(&phi, &r2, &k, 1);
    return k;
  }
  // The reference permeability kappa0 (at the reference porosity and mean radius) [m^2].
  virtual double kappa0() const = 0;
  virtual std::string describe() const = 0;  // e.g. "Kozeny-Carman, alpha = ..., kappa0 = ..."
};

// ---------------------------------------------------------------- fluid
// What `liquefy check` knows before anything runs, for the fluid's derived figures.
struct FluidCheckInput {
  double height = 0;    // layer height [m] (0: unknown)
  double porosity = 0;  // initial layer porosity [1] (0: unknown)
  double r_mean = 0;    // mean grain radius [m]
  double rho_s = 0;     // grain density [kg/m^3]
  double gravity = 9.81;
  double dt = 0;        // solid step [s]
  long long every = 1;  // coupling interval [steps]
  double period = 0;    // shaking period [s] (0: none)
  const PermeabilityLaw* permeability = nullptr;
};

class FluidModel : public Plugin {
 public:
  // The permeability law is the scenario's [permeability] section (null when it has none).
  virtual void setup(World& w, const PermeabilityLaw* permeability) = 0;
  // In place of setup when a run resumes: the world is the checkpoint's, the state what
  // save_state wrote; the fluid's forces are in the world already.
  virtual void restore(World& w, const PermeabilityLaw* permeability, StateIn& state);
  bool checkpoints() const override { return false; }
  // Advances the fluid to time t (dt since its last call) and writes w.fx_ext, w.fy_ext.
  virtual void update(World& w, double t, double dt) = 0;
  virtual void summarize(Summary&) const {}
  virtual bool needs_permeability() const { return false; }
  // Derived figures and warnings for `liquefy check` (lines of text; empty: none).
  virtual std::string check_report(const FluidCheckInput&) const { return {}; }
  // True when the model keeps fields on a grid that diagnostics can read (known before setup,
  // for checks; the fields themselves are the fluid toolkit's, liquefy/fluid_fields.hpp).
  virtual bool has_grid() const { return false; }
  // After each update: a description of a non-finite state ("pore pressure P' = nan in fluid
  // cell 12"), or empty. The scheduler stops the run with it.
  virtual std::string state_error() const { return {}; }
  virtual double level() const = 0;         // fluid level [m]
  virtual double fluid_density() const = 0;  // [kg/m^3]
};

// ---------------------------------------------------------------- driver
struct DriveInfo {
  double amplitude = 0;  // [m]
  double omega = 0;      // angular frequency [rad/s]
  double gamma = 0;      // normalised acceleration A omega^2 / g [1]
  double start = 0;      // shaking starts [s]
};

class Driver : public Plugin {
 public:
  // Records the wall grains' reference positions.
  virtual void setup(World& w) = 0;
  // Sets wall grains' position and velocity at time t.
  virtual void apply(World& w, double t) = 0;
  virtual DriveInfo info() const = 0;
};

// ---------------------------------------------------------------- initializer
struct GrainEstimate {
  std::size_t free = 0, wall = 0;
  double r_min = 0, r_max = 0, density = 0;
  double r_mean = 0;    // [m]
  double height = 0;    // layer height when known before running (a loaded packing) [m]
  double porosity = 0;  // layer porosity when known before running [1]
};

// What an initializer may ask of the host: advance the DEM (the scenario's solid and contact
// law, no fluid, no diagnostics) with the wall moved by `wall_x(t)`, t from 0 within the stage.
struct InitContext {
  std::function<void(double duration, const std::function<double(double)>& wall_x)> advance;
  std::function<double()> kinetic_energy;  // of the free grains [J]
};

class Initializer : public Plugin {
 public:
  // What will be created, known before anything runs (for `liquefy check`).
  virtual GrainEstimate estimate() const = 0;
  virtual void initialize(World& w, InitContext& ctx) = 0;
  virtual void summarize(Summary&) const {}
};

// ---------------------------------------------------------------- diagnostic
// What a diagnostic sees at every call. The framework owns the schedule ([diagnostic.*] every /
// interval) and the run folder; a diagnostic that writes files of its own puts them under
// run_dir.
struct DiagnosticContext {
  const World& world;
  const SolidModel& solid;
  const FluidModel* fluid;  // the scenario's fluid model, or null when it has none
  DriveInfo drive;          // omega = 0 without a driver
  double dt = 0;            // solid time step [s]
  double duration = 0;      // run length [s]
  std::filesystem::path run_dir;
  // The instance: NAME of the section [diagnostic.NAME]. Its CSV is NAME.csv; its summary.json
  // keys and any further files start with NAME, so two instances of one plugin never collide.
  std::string name;
};

// What `liquefy check` knows before anything runs, for a diagnostic's own checks.
struct DiagnosticCheck {
  double layer_depth = 0;  // depth below the fluid level down to the wall's centre line [m] (0: unknown)
  bool fluid_grid = false;  // the fluid model has a pressure grid (dpp, drained)
  bool fluid = false;       // the scenario has a fluid model
  double dt = 0;            // solid time step [s]
  double duration = 0;      // run length [s]
  double period = 0;        // shaking period [s] (0: no driver)
  double interval = 0;      // this diagnostic's sampling interval [s] (every N steps: N dt)
};

// Life cycle (as OpenFOAM's function objects): check (before the run folder exists), start
// (after initialisation, before the first step: settings that depend on the loaded layer are
// checked here), execute (at the framework's schedule), write (files the diagnostic keeps open
// or in memory: called with the progress lines and before end), end (summary.json).
// Bad settings throw liquefy::Error through Params::fail, naming the key.
class Diagnostic : public Plugin {
 public:
  virtual void check(const DiagnosticCheck&) const {}
  virtual void start(const DiagnosticContext& c, TimeSeries& out) = 0;
  virtual void execute(const DiagnosticContext& c, TimeSeries& out) = 0;
  virtual void write(const DiagnosticContext&) {}
  virtual void end(const DiagnosticContext& c, Summary& summary) = 0;
  // Checkpoints: in place of start when a run resumes. The CSV is open at its saved end with its
  // columns (out.names()); files of the diagnostic's own are cut back to the lengths it saved
  // (append to them, never rewrite what they held). write() has been called and the CSV
  // flushed before each save_state.
  virtual void resume(const DiagnosticContext& c, TimeSeries& out, StateIn& state);
  bool checkpoints() const override { return false; }
};

}  // namespace liquefy
