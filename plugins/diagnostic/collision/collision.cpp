// collision — measures the first binary collision of a two-grain scenario (initializer `pair`):
// the contact time (time with a non-zero normal force: a clipped law's contact ends where its
// force vanishes, before the grains part), the coefficient of restitution (relative normal
// speed after / before, along the line of centres), and the momentum error. Run it every step
// (`every = 1`); the contact is resolved to one step, so t_c carries a granularity of dt.
// summary.json: NAME.restitution, NAME.contact_time_s, NAME.m_eff_kg, NAME.r_eff_m,
// NAME.impact_speed_m_per_s, NAME.momentum_error (relative to m_eff v), NAME.complete (1 when
// the grains touched and parted within the run).
#include <cmath>

#include "liquefy/error.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class Collision final : public Diagnostic {
 public:
  explicit Collision(const Params&) {}

  void start(const DiagnosticContext& c, TimeSeries& out) override {
    const World& w = c.world;
    if (w.count(GrainKind::Free) != 2)
      throw Error("[diagnostic." + c.name + "] collision measures two free grains; the scene has " +
                  std::to_string(w.count(GrainKind::Free)) + " (use initializer = pair)");
    out.columns({"gap", "normal_force", "relative_speed"});
    const State s = state(w);
    v0_ = s.vn;
    p0_ = s.p;
    m_eff_ = s.m1 * s.m2 / (s.m1 + s.m2);
    r_eff_ = s.r1 * s.r2 / (s.r1 + s.r2);
  }

  void execute(const DiagnosticContext& c, TimeSeries& out) override {
    const State s = state(c.world);
    double fn = 0;  // an unclipped law's force turns attractive before the grains part
    for (const auto& b : c.solid.contacts())
      for (std::size_t q = 0; q < b.n; ++q)
        if (b.fn[q] != 0.0) fn = b.fn[q];
    const bool on = fn != 0.0;
    if (on && !done_) {
      touched_ = true;
      active_ += c.dt;
    }
    if (touched_ && !on && !done_) {
      done_ = true;
      v1_ = s.vn;
      p1_ = s.p;
    }
    out.row(c.world.time, {s.gap, fn, s.vn});
  }

  void end(const DiagnosticContext& c, Summary& sum) override {
    sum.set(c.name + ".complete", done_ ? 1.0 : 0.0);
    if (!done_) return;  // the run was too short: figures missing, expectations fail by name
    sum.set(c.name + ".restitution", -v1_ / v0_);
    sum.set(c.name + ".contact_time_s", active_);
    sum.set(c.name + ".m_eff_kg", m_eff_);
    sum.set(c.name + ".r_eff_m", r_eff_);
    sum.set(c.name + ".impact_speed_m_per_s", -v0_);
    sum.set(c.name + ".momentum_error", std::abs(p1_ - p0_) / (m_eff_ * std::abs(v0_)));
  }

  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override { fields(o, *this); }
  void resume(const DiagnosticContext&, TimeSeries&, StateIn& in) override { fields(in, *this); }

 private:
  template <class A, class S>
  static void fields(A& a, S& s) {
    a(s.v0_, s.v1_, s.p0_, s.p1_, s.m_eff_, s.r_eff_, s.active_, s.touched_, s.done_);
  }

  struct State {
    double gap, vn, p, m1, m2, r1, r2;
  };
  // Relative normal velocity (negative while approaching) along the line of centres, with the
  // periodic image closest in x.
  static State state(const World& w) {
    std::size_t a = w.size(), b = w.size();
    for (std::size_t i = 0; i < w.size(); ++i)
      if (w.kind[i] == GrainKind::Free) (a == w.size() ? a : b) = i;
    if (w.id[a] > w.id[b]) std::swap(a, b);
    double dx = w.x[b] - w.x[a];
    dx -= w.width * std::round(dx / w.width);
    const double dy = w.y[b] - w.y[a];
    const double d = std::hypot(dx, dy), nx = dx / d, ny = dy / d;
    State s;
    s.gap = d - w.r[a] - w.r[b];
    s.vn = (w.vx[b] - w.vx[a]) * nx + (w.vy[b] - w.vy[a]) * ny;
    s.p = w.m[a] * (w.vx[a] * nx + w.vy[a] * ny) + w.m[b] * (w.vx[b] * nx + w.vy[b] * ny);
    s.m1 = w.m[a];
    s.m2 = w.m[b];
    s.r1 = w.r[a];
    s.r2 = w.r[b];
    return s;
  }
  double v0_ = 0, v1_ = 0, p0_ = 0, p1_ = 0, m_eff_ = 0, r_eff_ = 0, active_ = 0;
  bool touched_ = false, done_ = false;
};

void declare(OptionSet&) {}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Collision>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("collision", ::liquefy::Role::Diagnostic,
               "Contact time, restitution and momentum error of a two-grain collision",
               ::liquefy::declare, ::liquefy::create)
