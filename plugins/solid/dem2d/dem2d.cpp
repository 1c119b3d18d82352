// dem2d — two-dimensional discrete elements (docs/model.md section 1, paper Eqs. 17–18).
//
//   m_i du_i/dt = m_i g + sum_j F_ij + F_ext,i        I_i dw_i/dt = sum_j r_i F_t,ij
//
// Velocity Verlet (second order, symplectic for conservative forces) on translation and
// rotation. Neighbours: cell list (cells >= largest diameter + skin) feeding a half Verlet list,
// rebuilt when some grain has moved more than half the skin since the last build. At each
// rebuild the grains are reordered by cell (locality), x is wrapped into [0, L), and each pair
// stores its periodic image shift, so the inner loop has no branch on the boundary. Contact
// history lives beside the list entry and is carried across rebuilds by the pair's grain ids.
// Forces: three branch-free passes build a batch of touching pairs (per thread), the contact
// law is called once per batch, a last pass applies the forces: pushed onto both grains of each
// contact with one thread; with several, pushed onto the grains whose slots all lie in the
// thread's share of the list, and written by list slot and pulled in slot order for the few
// others — the same sums in the same order (results independent of the thread count, no force
// buffers).
//
// Damping velocity: the forces of step n+1 are computed after the drift, when the velocities
// are those of the half step n+1/2, so a velocity-dependent force (the normal dashpot) lags by
// half a step and the restitution is first order in dt (-2.0 % mean at the paper's step,
// docs/speed-accuracy.md section 1). `damping_velocity = extrapolated` hands the law the normal relative
// velocity at n+1 extrapolated from the half kick, v_{n+1} ~ v_{n+1/2} + (dt/2) a_n (second
// order); the tangential velocity stays the half step's, whose dt-multiple is the exact
// tangential displacement of the step (the incremental spring needs that, not v_{n+1}).
//
// Parameters: skin [m], threads (a number or auto), sort (reorder by cell at rebuilds),
// damping_velocity.
#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <exception>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <sstream>
#include <thread>

#include "liquefy/error.hpp"
#include "liquefy/plugin.hpp"
#include "team.hpp"
#include "thread_choice.hpp"

#ifdef __linux__
#include <sched.h>
#include <unistd.h>
#endif

namespace liquefy {
namespace {

// Largest |eigenvalue| of a real 3x3 matrix: the roots of its characteristic polynomial
// l^3 - t l^2 + q l - d (trace, sum of principal minors, determinant), by the cubic's closed form.
double spectral_radius3(const double (&m)[3][3]) {
  const double t = m[0][0] + m[1][1] + m[2][2];
  const double q = m[0][0] * m[1][1] - m[0][1] * m[1][0] + m[0][0] * m[2][2] - m[0][2] * m[2][0] +
                   m[1][1] * m[2][2] - m[1][2] * m[2][1];
  const double d = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                   m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                   m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  // depressed cubic y^3 + p y + r = 0 with l = y + t/3
  const double p = q - t * t / 3, r = -2 * t * t * t / 27 + t * q / 3 - d;
  const double disc = r * r / 4 + p * p * p / 27;
  double best = 0;
  if (disc > 0) {  // one real root, two complex conjugates
    const double s = std::sqrt(disc);
    const double y1 = std::cbrt(-r / 2 + s) + std::cbrt(-r / 2 - s);
    const double l1 = y1 + t / 3;
    // the complex pair: l^2 - s l + p2 with s = t - l1, p2 = q - l1 s (no division by l1,
    // which is 0 for the half-step scheme); |l|^2 = p2
    const double sum = t - l1, prod = q - l1 * sum;
    best = std::max(std::abs(l1), std::sqrt(std::abs(prod)));
  } else if (p == 0) {  // a triple root
    best = std::abs(t / 3);
  } else {  // three real roots
    const double rr = std::sqrt(-p / 3);
    const double phi = std::acos(std::clamp(-r / (2 * rr * rr * rr), -1.0, 1.0));
    for (int k = 0; k < 3; ++k)
      best = std::max(best, std::abs(2 * rr * std::cos((phi + 2 * M_PI * k) / 3) + t / 3));
  }
  return best;
}

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// [solid] threads: a count, or `auto` (0 here).
int parse_threads(const Params& p) {
  const std::string v = p.string("threads");
  if (v == "auto") return 0;
  int n = 0;
  try {
    std::size_t used = 0;
    n = std::stoi(v, &used);
    if (used != v.size()) n = 0;
  } catch (const std::exception&) {
    n = 0;
  }
  if (n < 1 || n > 256) p.fail("threads", "expected `auto` or a whole number from 1 to 256, got '" + v + "'");
  return n;
}

// Below this many free grains per thread a second thread costs more in synchronisation (three
// meetings per step) than it saves: the 560-grain demo ran at 0.75x with two threads
// (docs/performance.md, "Threads").
constexpr std::size_t kGrainsPerThread = 1000;

// The CPUs this process may run on (its affinity mask: taskset, Slurm's --cpus-per-task).
int available_cpus() {
#ifdef __linux__
  cpu_set_t set;
  if (sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
#endif
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

int auto_threads(std::size_t free_grains) {
  const auto by_size = static_cast<int>(std::max<std::size_t>(1, free_grains / kGrainsPerThread));
  return std::max(1, std::min(available_cpus(), by_size));
}

// /proc/stat's procs_running now (-1 where it cannot be read), and the host's online CPUs.
int procs_running_now() {
  std::ifstream in("/proc/stat");
  if (!in) return -1;
  std::ostringstream text;
  text << in.rdbuf();
  return procs_running(text.str());
}
int host_cpus() {
#ifdef __linux__
  const long n = sysconf(_SC_NPROCESSORS_ONLN);
  if (n > 0) return static_cast<int>(n);
#endif
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// The kick (and drift) of grains [g0, g1): straight-line code over arrays that GCC vectorises.
// The arrays are restrict-qualified parameters (GCC honours restrict on parameters, not on
// local copies: with locals it gave up on the loop, too many possible overlaps to check; and
// once inlined or cloned for constants it forgets them again, hence noinline, noclone). Two
// builds of it: x86-64's baseline (SSE2, 2 doubles a vector) and AVX2 (4), chosen once at run
// time; neither contracts a*b+c into an FMA, so both give the same bits.
#define LIQUEFY_KICK_PARAMS                                                                       \
  std::size_t g0, std::size_t g1, double h, double dt, double g, double c, double lim2,          \
      double *__restrict x, double *__restrict y, double *__restrict th, double *__restrict vx, \
      double *__restrict vy, double *__restrict om, double *__restrict fx,                      \
      double *__restrict fy, double *__restrict tq, double *__restrict dvx,                     \
      double *__restrict dvy, const double *__restrict ex, const double *__restrict ey,         \
      const double *__restrict im, const double *__restrict iI,                                 \
      const double *__restrict mass_mask, const double *__restrict x0,                          \
      const double *__restrict y0
#define LIQUEFY_KICK_BODY                                                                         \
  double moved = 0; /* a count, in a double: GCC 12 vectorises neither an | nor an int count */ \
  for (std::size_t i = g0; i < g1; ++i) {                                                       \
    const double mask = mass_mask[i];                                                           \
    double ux = vx[i] + h * ((fx[i] + ex[i]) * im[i] - mask * c * vx[i]);                       \
    double uy = vy[i] + h * ((fy[i] + ey[i]) * im[i] + mask * (g - c * vy[i]));                 \
    double uo = om[i] + h * (tq[i] * iI[i] - mask * c * om[i]);                                 \
    double u0x = vx[i], u0y = vy[i];                                                            \
    if constexpr (Both) { /* that was this step's second half; now the next step's first */     \
      u0x = ux;                                                                                 \
      u0y = uy;                                                                                 \
      ux = u0x + h * ((fx[i] + ex[i]) * im[i] - mask * c * u0x);                                \
      uy = u0y + h * ((fy[i] + ey[i]) * im[i] + mask * (g - c * u0y));                          \
      uo = uo + h * (tq[i] * iI[i] - mask * c * uo);                                            \
    }                                                                                           \
    if constexpr (Extrapolate) { /* the half kick, kept: v_{n+1} ~ v_{n+1/2} + (dt/2) a_n */    \
      dvx[i] = ux - u0x;                                                                        \
      dvy[i] = uy - u0y;                                                                        \
    }                                                                                           \
    vx[i] = ux;                                                                                 \
    vy[i] = uy;                                                                                 \
    om[i] = uo;                                                                                 \
    if constexpr (Drift) {                                                                      \
      fx[i] = 0.0;                                                                              \
      fy[i] = 0.0;                                                                              \
      tq[i] = 0.0;                                                                              \
      const double xn = x[i] + dt * ux, yn = y[i] + dt * uy;                                    \
      x[i] = xn;                                                                                \
      y[i] = yn;                                                                                \
      th[i] += dt * uo;                                                                         \
      const double ddx = xn - x0[i], ddy = yn - y0[i];                                          \
      moved += ddx * ddx + ddy * ddy > lim2 ? 1.0 : 0.0;                                        \
    }                                                                                           \
  }                                                                                             \
  return moved;

template <bool Drift, bool Extrapolate, bool Both>
__attribute__((noinline, noclone)) double kick_baseline(LIQUEFY_KICK_PARAMS) {
  LIQUEFY_KICK_BODY
}

#if defined(__x86_64__) && defined(__GNUC__)
template <bool Drift, bool Extrapolate, bool Both>
__attribute__((noinline, noclone, target("avx2"))) double kick_avx2(LIQUEFY_KICK_PARAMS) {
  LIQUEFY_KICK_BODY
}
#endif

// The touching pairs' normals: on entry nx, ny hold the separation (dx, dy) and ov the sum of
// the radii; on exit nx, ny the unit normal and ov the overlap. The arithmetic of the one-pass
// gather it replaced (d = sqrt(dx dx + dy dy), n = dx * (1 / d), rs - d), with no branch: the
// square roots and divisions of successive contacts overlap, four at a time in the AVX2 build
// (IEEE square root and division are correctly rounded in every width: same bits).
#define LIQUEFY_NORMALS_PARAMS \
  std::size_t n, double *__restrict nx, double *__restrict ny, double *__restrict ov
#define LIQUEFY_NORMALS_BODY                                   \
  for (std::size_t c = 0; c < n; ++c) {                        \
    const double d = std::sqrt(nx[c] * nx[c] + ny[c] * ny[c]); \
    const double inv = 1.0 / d;                                \
    nx[c] = nx[c] * inv;                                       \
    ny[c] = ny[c] * inv;                                       \
    ov[c] = ov[c] - d;                                         \
  }

__attribute__((noinline, noclone)) void normals_baseline(LIQUEFY_NORMALS_PARAMS) { LIQUEFY_NORMALS_BODY }
#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((noinline, noclone, target("avx2"))) void normals_avx2(LIQUEFY_NORMALS_PARAMS) {
  LIQUEFY_NORMALS_BODY
}
#endif
#undef LIQUEFY_NORMALS_BODY
#undef LIQUEFY_NORMALS_PARAMS

#if defined(__x86_64__) && defined(__GNUC__)
const bool kHasAvx2 = [] {
  __builtin_cpu_init();  // (this runs as the library's static initialiser)
  return __builtin_cpu_supports("avx2") != 0;
}();
#endif

// Both (with Drift): the second half kick of a step, then the next step's first half kick and
// drift, in one pass: the same arithmetic as the two passes, one stream of the arrays fewer.
template <bool Drift, bool Extrapolate, bool Both, class... A>
double kick_range(A... a) {
  static_assert(Drift || !Both, "the fused kicks end with the drift");
#if defined(__x86_64__) && defined(__GNUC__)
  if (kHasAvx2) return kick_avx2<Drift, Extrapolate, Both>(a...);
#endif
  return kick_baseline<Drift, Extrapolate, Both>(a...);
}

// Which slots of [k0, k1) touch, with no branch: each slot's list index, separation (dx, dy)
// and radii's sum are stored at c, and c moves on past the touching ones; a separated pair's
// history (NH values, or nh with NH < 0) is cleared through a bit mask (+0.0, as a store of
// 0.0). Returns the touching count. The branch it replaced mispredicted on a good part of the
// paper layer's slots (contacts there open and close at nanometre gaps).
template <int NH>
__attribute__((noinline)) std::size_t touching(
    std::size_t k0, std::size_t k1, const std::uint32_t* __restrict pi,
    const std::uint32_t* __restrict pj, const double* __restrict sh, const double* __restrict x,
    const double* __restrict y, const double* __restrict r, double* __restrict hist, int nh,
    std::uint32_t* __restrict bk, double* __restrict bnx, double* __restrict bny,
    double* __restrict bov) {
  const std::size_t stride = static_cast<std::size_t>(NH >= 0 ? NH : nh);
  std::size_t c = 0;
  for (std::size_t k = k0; k < k1; ++k) {
    const std::uint32_t i = pi[k], j = pj[k];
    const double dx = x[j] - x[i] + sh[k], dy = y[j] - y[i];
    const double rs = r[i] + r[j];
    const double d2 = dx * dx + dy * dy;
    const bool touch = !(d2 >= rs * rs);  // (as the branch it replaced: a NaN pair touches)
    const std::uint64_t keep = touch ? ~std::uint64_t{0} : 0;
    double* __restrict hk = hist + k * stride;
    for (std::size_t h = 0; h < stride; ++h)
      hk[h] = std::bit_cast<double>(std::bit_cast<std::uint64_t>(hk[h]) & keep);
    bk[c] = static_cast<std::uint32_t>(k);
    bnx[c] = dx;
    bny[c] = dy;
    bov[c] = rs;
    c += touch;
  }
  return c;
}

template <class... A>
void normals(A... a) {
#if defined(__x86_64__) && defined(__GNUC__)
  if (kHasAvx2) return normals_avx2(a...);
#endif
  normals_baseline(a...);
}
#undef LIQUEFY_KICK_BODY
#undef LIQUEFY_KICK_PARAMS

// The kicks the team's force job runs after each thread's pull: none, this step's second half,
// or that and the next step's first half (run ahead).
enum class Fused { None, Second, Both };

class Dem2d final : public SolidModel {
 public:
  explicit Dem2d(const Params& p)
      : skin_(p.real("skin")), threads_(parse_threads(p)), sort_(p.boolean("sort")),
        extrapolate_(p.string("damping_velocity") == "extrapolated") {}

  void setup(World& w, const ContactLaw& law) override {
    configure(w, law);
    build(w);
  }

  // Checkpoints: the neighbour list as it stands (its order is the grains' order and the force
  // summation order), the contact history, the displacement references and the last half kick;
  // the thread count is not saved (results do not depend on it).
  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override {
    o(nh_);
    fields(o, *this);
  }
  void restore(World& w, const ContactLaw& law, StateIn& in) override {
    configure(w, law);
    in.expect(nh_, "the contact law's history size");
    fields(in, *this);
    const std::size_t np = pi_.size(), n = w.size();
    if (x0_.size() != n || y0_.size() != n || free_.size() != n || pj_.size() != np ||
        shift_.size() != np || meff_.size() != np || reff_.size() != np ||
        hist_.size() != np * static_cast<std::size_t>(nh_) || (!dvx_.empty() && (dvx_.size() != n || dvy_.size() != n)))
      throw Error(in.what() + ": the neighbour list does not fit the world's grains");
    for (std::size_t k = 0; k < np; ++k)
      if (pi_[k] >= n || pj_[k] >= n)
        throw Error(in.what() + ": the neighbour list names a grain the world does not hold");
    for (std::uint32_t i : walls_)
      if (i >= n) throw Error(in.what() + ": the wall list names a grain the world does not hold");
    index_slots(w.size());
  }

 private:
  template <class A, class S>
  static void fields(A& a, S& s) {
    a(s.pi_, s.pj_, s.walls_, s.shift_, s.meff_, s.reff_, s.hist_, s.x0_, s.y0_, s.free_, s.dvx_,
      s.dvy_, s.moved_, s.stats_.rebuilds, s.stats_.contacts);
  }
  void configure(World& w, const ContactLaw& law) {
    law_ = &law;
    nh_ = law.history_size();
    needs_ = law.needs();
    if (w.size() == 0) throw Error("[solid] dem2d: the world holds no grains");
    team_size_ = threads_ > 0 ? threads_ : auto_threads(w.count(GrainKind::Free));
    nt_ = team_size_;
    adaptive_ = threads_ == 0 && team_size_ > 1;
    // `auto` starts with the team only where the CPUs are free: beside other runs a team waits
    // for cores they hold (3x slower than one thread, measured beside two matrix cells); the
    // trials at step 1 024 and every 50 000 steps after correct a wrong start either way.
    choice_ = ThreadChoice(adaptive_ ? team_size_ : 1,
                           adaptive_ && start_with_team(host_cpus(), procs_running_now(), team_size_));
    if (adaptive_) nt_ = choice_.threads();
    batches_.assign(static_cast<std::size_t>(team_size_), ContactBatch{});
    if (team_size_ > 1) team_ = std::make_unique<Team>(team_size_, available_cpus());
    share_slots_.assign(static_cast<std::size_t>(team_size_), 1.0 / team_size_);
    share_grains_ = share_slots_;
    busy_.assign(static_cast<std::size_t>(team_size_), Busy{});
    written_.assign(static_cast<std::size_t>(team_size_), {});
  }

 public:

  // Half kick, drift and the displacement check fused in one pass; the contact forces are
  // zeroed on the way (the next compute_forces accumulates into them).
  void first_half(World& w, double dt) override {
    adapt();
    auto t0 = Clock::now();
    moved_ = integrate<true>(w, dt);  // walls move again in the driver: see compute_forces
    forces_zeroed_ = true;
    stats_.time_integrate += seconds_since(t0);
  }

  void second_half(World& w, double dt) override {
    auto t0 = Clock::now();
    integrate<false>(w, dt);
    stats_.time_integrate += seconds_since(t0);
  }

  // One thread: gather, the law's batch call, and a push of each contact's force onto its two
  // grains in list order. Several threads: each gathers and computes its share of the list
  // (contiguous slots) and pushes the forces onto the grains whose slots all lie in its share
  // (local grains: most of them); the forces of the slots of other grains go into per-slot
  // arrays, and after one barrier each thread pulls, for those of its grains, the forces of their
  // slots in slot order. Either way a grain's force is the same additions in the same order as
  // the one-thread push, so the result does not depend on the thread count (bit for bit), and no
  // thread needs a full-size force buffer.
  void compute_forces(World& w, double dt) override {
    auto t0 = Clock::now();
    bool moved = moved_;
    const double lim2 = 0.25 * skin_ * skin_;
    for (std::uint32_t i : walls_) {
      const double ddx = w.x[i] - x0_[i], ddy = w.y[i] - y0_[i];
      moved = moved || ddx * ddx + ddy * ddy > lim2;
    }
    if (moved || w.size() != x0_.size()) build(w);
    auto t1 = Clock::now();
    stats_.time_neighbours += std::chrono::duration<double>(t1 - t0).count();

    const double friction = law_->friction() * w.friction_scale;
    if (nt_ == 1) {
      ContactBatch& b = batches_[0];
      contacts_of(w, b, 0, pi_.size(), dt, friction);
      if (!forces_zeroed_) {
        std::fill(w.fx.begin(), w.fx.end(), 0.0);
        std::fill(w.fy.begin(), w.fy.end(), 0.0);
        std::fill(w.tq.begin(), w.tq.end(), 0.0);
      }
      push(w, b, needs_.torque);
      for (std::size_t t = 1; t < batches_.size(); ++t) batches_[t].n = 0;  // (after a switch)
    } else {
      rebalance();
      if (!slots_clean_) clear_slots();
      if (!forces_zeroed_) {  // (local grains are added to in place)
        std::fill(w.fx.begin(), w.fx.end(), 0.0);
        std::fill(w.fy.begin(), w.fy.end(), 0.0);
        std::fill(w.tq.begin(), w.tq.end(), 0.0);
      }
      std::exception_ptr failed;  // a law that throws on one thread must not leave the other at the barrier
      std::mutex failed_mutex;
      team_->run([&](int ti) {
        const auto t = static_cast<std::size_t>(ti);
        ContactBatch& b = batches_[t];
        const std::size_t k0 = slot_split_[t], k1 = slot_split_[t + 1];
        auto t_start = Clock::now();
        try {
          contacts_of(w, b, k0, k1, dt, friction);
          push_and_slots(w, b, t);
        } catch (...) {
          std::lock_guard<std::mutex> lock(failed_mutex);
          if (!failed) failed = std::current_exception();
        }
        busy_[t].slots += seconds_since(t_start);
        team_->barrier();
        t_start = Clock::now();
        if (!failed) {
          pull(w, t);
          const std::size_t g0 = grain_split_[t], g1 = grain_split_[t + 1];
          if (fused_kick_ == Fused::Second) {
            kick<false, false>(w, dt, g0, g1);
          } else if (fused_kick_ == Fused::Both) {
            const bool m = extrapolate_ ? kick<true, true, true>(w, dt, g0, g1) : kick<true, false, true>(w, dt, g0, g1);
            if (m) moved_ahead_.store(1, std::memory_order_relaxed);
          }
        }
        busy_[t].grains += seconds_since(t_start);
      });
      if (failed) {
        forces_zeroed_ = false;  // (local grains may hold part of the forces: a retry zeroes them)
        std::rethrow_exception(failed);
      }
    }
    forces_zeroed_ = false;
    std::size_t c = 0;
    for (const auto& b : batches_) c += b.n;
    stats_.contacts = c;
    stats_.time_forces += seconds_since(t1);
  }

  // With the team, each thread kicks its grains right after pulling their forces (grain-local
  // work, the same arithmetic as second_half): three synchronisations per step instead of four.
  void forces_and_second_half(World& w, double dt) override {
    if (nt_ == 1) {
      compute_forces(w, dt);
      second_half(w, dt);
      return;
    }
    forces_with_kick(w, dt, Fused::Second);
  }

  // The team's force job with the kicks `mode` after each thread's pull.
  void forces_with_kick(World& w, double dt, Fused mode) {
    fused_kick_ = mode;
    try {
      compute_forces(w, dt);
    } catch (...) {
      fused_kick_ = Fused::None;
      throw;
    }
    fused_kick_ = Fused::None;
  }

  // The next step's first half in the same pass as this step's second half (one thread: after
  // the forces; the team: each thread on its grains right after their forces, as above). The
  // next step's thread choice (first_half's adapt) is made here, before this step's forces: one
  // call per step still, a phase early (thread counts change speed, not results).
  void forces_second_and_next_first_half(World& w, double dt) override {
    adapt();
    if (nt_ == 1) {
      compute_forces(w, dt);
      const auto t0 = Clock::now();
      moved_ = integrate<true, true>(w, dt);
      forces_zeroed_ = true;
      stats_.time_integrate += seconds_since(t0);
      return;
    }
    if (extrapolate_) {
      dvx_.resize(w.size());
      dvy_.resize(w.size());
    }
    moved_ahead_.store(0, std::memory_order_relaxed);
    forces_with_kick(w, dt, Fused::Both);
    moved_ = moved_ahead_.load(std::memory_order_relaxed) != 0;
    forces_zeroed_ = true;
  }

  SolidStats stats() const override {
    SolidStats s = stats_;
    s.pairs = pi_.size();
    s.threads = static_cast<std::size_t>(nt_);
    return s;
  }
  const std::vector<ContactBatch>& contacts() const override { return batches_; }
  long long settling_steps() const override { return adaptive_ ? choice_.settling_steps() : 0; }

  // Velocity Verlet on x'' = -w^2 x - c v, the dashpot seeing the half step's velocity (or the
  // extrapolated one): a linear map of (x, v, a_prev) per step; the largest step whose spectral
  // radius stays at 1, found by scanning w dt up to 2 (the undamped limit) then bisecting.
  double stable_step(double w, double c) const override {
    if (!(w > 0) || !std::isfinite(w)) return std::numeric_limits<double>::infinity();
    auto radius = [&](double dt) {
      const double h = 0.5 * dt;
      double m[3][3];
      for (int k = 0; k < 3; ++k) {
        double x = k == 0, v = k == 1, a = k == 2;
        const double u = v + h * a;
        const double x1 = x + dt * u;
        const double vd = extrapolate_ ? u + h * a : u;
        const double a1 = -w * w * x1 - c * vd;
        m[0][k] = x1;
        m[1][k] = u + h * a1;
        m[2][k] = a1;
      }
      return spectral_radius3(m);
    };
    const double unstable = 1.0 + 1e-9;
    double lo = 0, hi = 0;
    for (int k = 1; k <= 400; ++k) {  // w dt from 0.005 to 2.0
      const double dt = 0.005 * k / w;
      if (radius(dt) > unstable) { hi = dt; break; }
      lo = dt;
    }
    if (hi == 0) return 2.0 / w;
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (radius(mid) > unstable ? hi : lo) = mid;
    }
    return lo;
  }

 private:
  // Half kick v += (dt/2) a, omega += (dt/2) alpha with a = (F_contact + F_ext)/m + g - c v
  // (walls: inv_m = 0, no gravity, no damping). Drift: then x += dt v, theta += dt omega, the
  // force arrays are zeroed, and whether some grain has moved more than half the skin since the
  // last list build is returned. One source, three loops (templates: the branches are resolved
  // at compile time and the loop body is straight-line code the compiler vectorises).
  template <bool Drift, bool Both = false>
  bool integrate(World& w, double dt) {
    const std::size_t n = w.size();
    if (Drift && extrapolate_) {
      dvx_.resize(n);
      dvy_.resize(n);
    }
    auto range = [&](std::size_t g0, std::size_t g1) {
      if (!Drift) return kick<false, false>(w, dt, g0, g1);
      return extrapolate_ ? kick<true, true, Both>(w, dt, g0, g1) : kick<true, false, Both>(w, dt, g0, g1);
    };
    if (nt_ == 1) return range(0, n);
    std::atomic<int> moved{0};
    team_->run([&](int ti) {
      const auto t = static_cast<std::size_t>(ti);
      const auto t_start = Clock::now();
      if (range(grain_split_[t], grain_split_[t + 1])) moved.store(1, std::memory_order_relaxed);
      busy_[t].grains += seconds_since(t_start);
    });
    return moved != 0;
  }

  template <bool Drift, bool Extrapolate, bool Both = false>
  bool kick(World& w, double dt, std::size_t g0, std::size_t g1) {
    return kick_range<Drift, Extrapolate, Both>(
        g0, g1, 0.5 * dt, dt, w.gravity, w.viscous_damping, 0.25 * skin_ * skin_, w.x.data(),
        w.y.data(), w.theta.data(), w.vx.data(), w.vy.data(), w.omega.data(), w.fx.data(),
        w.fy.data(), w.tq.data(), dvx_.data(), dvy_.data(), w.fx_ext.data(), w.fy_ext.data(),
        w.inv_m.data(), w.inv_I.data(), free_.data(), x0_.data(), y0_.data()) > 0;
  }

  // The batch of slots [k0, k1) with the step context, the law called once on it.
  void contacts_of(const World& w, ContactBatch& b, std::size_t k0, std::size_t k1, double dt,
                   double friction) {
    gather(w, b, k0, k1);
    b.step.dt = dt;
    b.step.friction = friction;
    if (needs_.torque) {
      std::fill_n(b.torque_i.begin(), b.n, 0.0);
      std::fill_n(b.torque_j.begin(), b.n, 0.0);
    }
    law_->compute(b, 0, b.n);
  }

  // Touching pairs of list slots [k0, k1) into the batch; history of separated pairs reset.
  void gather(const World& w, ContactBatch& b, std::size_t k0, std::size_t k1) {
    b.ensure_capacity(k1 - k0, needs_);
    b.hist = hist_.data();
    b.stride = nh_;
    const double* __restrict x = w.x.data();
    const double* __restrict y = w.y.data();
    const double* __restrict vx = w.vx.data();
    const double* __restrict vy = w.vy.data();
    const double* __restrict om = w.omega.data();
    const double* __restrict r = w.r.data();
    // (before the first step, at the initial force evaluation, there is no half kick yet)
    const bool ex = extrapolate_ && dvx_.size() == w.size();
    const double* __restrict dvx = ex ? dvx_.data() : nullptr;
    const double* __restrict dvy = ex ? dvy_.data() : nullptr;
    const double* __restrict meff = meff_.data();
    const double* __restrict reff = reff_.data();
    const std::uint32_t* __restrict pi = pi_.data();
    const std::uint32_t* __restrict pj = pj_.data();
    const double* __restrict sh = shift_.data();
    double* __restrict hist = hist_.data();
    const int nh = nh_;
    std::uint32_t* __restrict bi = b.i.data();
    std::uint32_t* __restrict bj = b.j.data();
    std::uint32_t* __restrict bk = b.pair.data();
    double* __restrict bnx = b.nx.data();
    double* __restrict bny = b.ny.data();
    double* __restrict bov = b.overlap.data();
    double* __restrict bvn = b.vn.data();
    double* __restrict bvt = b.vt.data();
    double* __restrict bme = b.m_eff.data();
    double* __restrict bre = b.r_eff.data();
    // 1. which slots touch (history of the others cleared)
    std::size_t c;
    switch (nh) {
      case 0: c = touching<0>(k0, k1, pi, pj, sh, x, y, r, hist, nh, bk, bnx, bny, bov); break;
      case 1: c = touching<1>(k0, k1, pi, pj, sh, x, y, r, hist, nh, bk, bnx, bny, bov); break;
      case 2: c = touching<2>(k0, k1, pi, pj, sh, x, y, r, hist, nh, bk, bnx, bny, bov); break;
      default: c = touching<-1>(k0, k1, pi, pj, sh, x, y, r, hist, nh, bk, bnx, bny, bov);
    }
    b.n = c;
    // 2. unit normals and overlaps, branch-free (vectorised)
    normals(c, bnx, bny, bov);
    // 3. relative velocities and the pairs' constants
    for (std::size_t q = 0; q < c; ++q) {
      const std::uint32_t i = pi[bk[q]], j = pj[bk[q]];
      bi[q] = i;
      bj[q] = j;
      const double nx = bnx[q], ny = bny[q];
      const double rvx = vx[i] - vx[j], rvy = vy[i] - vy[j];
      double vn = rvx * nx + rvy * ny;
      if (dvx) vn += (dvx[i] - dvx[j]) * nx + (dvy[i] - dvy[j]) * ny;
      bvn[q] = vn;
      bvt[q] = -rvx * ny + rvy * nx + om[i] * r[i] + om[j] * r[j];
      bme[q] = meff[bk[q]];
      bre[q] = reff[bk[q]];
    }
    if (needs_.angular) {
      const double* __restrict iI = w.inv_I.data();
      for (std::size_t q = 0; q < c; ++q) {
        const std::uint32_t i = bi[q], j = bj[q];
        b.radius_i[q] = r[i];
        b.radius_j[q] = r[j];
        b.omega_i[q] = om[i];
        b.omega_j[q] = om[j];
        b.inv_inertia_i[q] = iI[i];
        b.inv_inertia_j[q] = iI[j];
      }
    }
  }

  // The forces of the batch onto its grains, contact by contact (one thread).
  static void push(World& w, const ContactBatch& b, bool torques) {
    double* __restrict fx = w.fx.data();
    double* __restrict fy = w.fy.data();
    double* __restrict tq = w.tq.data();
    const double* __restrict r = w.r.data();
    const std::uint32_t* __restrict bi = b.i.data();
    const std::uint32_t* __restrict bj = b.j.data();
    const double* __restrict bfn = b.fn.data();
    const double* __restrict bft = b.ft.data();
    const double* __restrict bnx = b.nx.data();
    const double* __restrict bny = b.ny.data();
    for (std::size_t c = 0; c < b.n; ++c) {
      const std::uint32_t i = bi[c], j = bj[c];
      const double fn = bfn[c], ft = bft[c], nx = bnx[c], ny = bny[c];
      const double Fx = -fn * nx - ft * ny, Fy = -fn * ny + ft * nx;
      fx[i] += Fx; fy[i] += Fy; fx[j] -= Fx; fy[j] -= Fy;
      tq[i] += r[i] * ft;
      tq[j] += r[j] * ft;
    }
    if (torques)
      for (std::size_t c = 0; c < b.n; ++c) {
        tq[bi[c]] += b.torque_i[c];
        tq[bj[c]] += b.torque_j[c];
      }
  }

  // Several threads: thread t's contacts onto their grains. A local grain (mark_local) gets its
  // forces added in place, in slot order, as push adds them; a slot with a grain that is not
  // local keeps its force for the pull (0 for such slots of [k0, k1) that do not touch). The
  // slots written at the last evaluation are reset first: resetting only them, not the whole
  // range, keeps the stores few. A rebuild or a new split resets every slot once (clear_slots).
  void push_and_slots(World& w, const ContactBatch& b, std::size_t t) {
    double* __restrict fx = w.fx.data();
    double* __restrict fy = w.fy.data();
    double* __restrict tq = w.tq.data();
    const double* __restrict r = w.r.data();
    double* __restrict sfx = slot_fx_.data();
    double* __restrict sfy = slot_fy_.data();
    double* __restrict sft = slot_ft_.data();
    const std::uint8_t* __restrict flags = slot_flags_.data();
    auto& written = written_[t];
    for (std::uint32_t k : written) {
      sfx[k] = 0.0;
      sfy[k] = 0.0;
      sft[k] = 0.0;
    }
    if (needs_.torque)
      for (std::uint32_t k : written) {
        slot_ti_[k] = 0.0;
        slot_tj_[k] = 0.0;
      }
    written.clear();
    for (std::size_t c = 0; c < b.n; ++c) {
      const std::uint32_t i = b.i[c], j = b.j[c], k = b.pair[c];
      const double fn = b.fn[c], ft = b.ft[c], nx = b.nx[c], ny = b.ny[c];
      const double Fx = -fn * nx - ft * ny, Fy = -fn * ny + ft * nx;
      const unsigned f = flags[k];
      if (f & kLocalI) { fx[i] += Fx; fy[i] += Fy; tq[i] += r[i] * ft; }
      if (f & kLocalJ) { fx[j] -= Fx; fy[j] -= Fy; tq[j] += r[j] * ft; }
      if (f & kWritten) {
        sfx[k] = Fx;
        sfy[k] = Fy;
        sft[k] = ft;
        written.push_back(k);
      }
    }
    if (needs_.torque)
      for (std::size_t c = 0; c < b.n; ++c) {
        const std::uint32_t k = b.pair[c];
        const unsigned f = flags[k];
        if (f & kLocalI) tq[b.i[c]] += b.torque_i[c];
        if (f & kLocalJ) tq[b.j[c]] += b.torque_j[c];
        if (f & kWritten) {
          slot_ti_[k] = b.torque_i[c];
          slot_tj_[k] = b.torque_j[c];
        }
      }
  }

  void clear_slots() {
    std::fill(slot_fx_.begin(), slot_fx_.end(), 0.0);
    std::fill(slot_fy_.begin(), slot_fy_.end(), 0.0);
    std::fill(slot_ft_.begin(), slot_ft_.end(), 0.0);
    std::fill(slot_ti_.begin(), slot_ti_.end(), 0.0);
    std::fill(slot_tj_.begin(), slot_tj_.end(), 0.0);
    for (auto& wr : written_) wr.clear();
    slots_clean_ = true;
  }

  // Thread t's grains that are not local sum their slots' forces in slot order (the grain is
  // the slot's i: +F, its j: -F): the push's additions, in the push's order.
  void pull(World& w, std::size_t t) const {
    double* __restrict fx = w.fx.data();
    double* __restrict fy = w.fy.data();
    double* __restrict tq = w.tq.data();
    const double* __restrict r = w.r.data();
    const double* __restrict sfx = slot_fx_.data();
    const double* __restrict sfy = slot_fy_.data();
    const double* __restrict sft = slot_ft_.data();
    const std::uint32_t* __restrict adj = adj_.data();
    const std::uint32_t* __restrict off = adj_off_.data();
    for (const std::uint32_t i : pulled_[t]) {
      double ax = 0.0, ay = 0.0, at = 0.0;
      const double ri = r[i];
      for (std::uint32_t e = off[i]; e < off[i + 1]; ++e) {
        // (s = +-1 made from the side bit, not by a select: GCC compiled that to a branch,
        // mispredicted about once a grain; a multiply, as one thread's subtraction, leaves a
        // NaN's sign as it is)
        const std::uint32_t k = adj[e] >> 1;
        const double s = std::bit_cast<double>(0x3FF0000000000000ull | (static_cast<std::uint64_t>(adj[e] & 1u) << 63));
        ax += s * sfx[k];
        ay += s * sfy[k];
        at += ri * sft[k];
      }
      if (needs_.torque)
        for (std::uint32_t e = off[i]; e < off[i + 1]; ++e) {
          const std::uint32_t k = adj[e] >> 1;
          at += (adj[e] & 1u) ? slot_tj_[k] : slot_ti_[k];
        }
      fx[i] = ax;
      fy[i] = ay;
      tq[i] = at;
    }
  }

  // `threads = auto`: the schedule of thread_choice.hpp, on the solid's own time.
  void adapt() {
    if (adaptive_) nt_ = choice_.before_step(stats_.time_forces + stats_.time_integrate);
  }
  static constexpr double kMaxCellRows = 1e6;
  static constexpr double kMaxCellColumns = 1e5;
  static constexpr double kMaxCells = 1e7;

  // Per-thread ranges from the threads' shares of the work, one share for the slot phase
  // (gather, law, pushes and slot writes: a slot costs the same wherever it is) and one for the
  // grain phases (the pull and the integration). The grain split's cost formula (list entries
  // plus a constant) is scaled as it was before most grains stopped being pulled: at equal
  // shares it starts the split at about a third of the grains, and the measured speeds move it
  // (rebalance). A consistent formula (grain counts) measured slower: 6.02-6.17e7 against
  // 6.17-6.50e7 particle-steps/s (docs/performance.md, "Threads: local grains").
  // With sorted grains pi_ ascends: each slot split is moved down to the first slot of the grain
  // that holds it as its i, so that no grain's i-slots are cut and most grains are local
  // (mark_local; a grain whose j-slots lie on the other side of a split is not); the grain split
  // near it then gives a thread mostly the grains whose slots it gathers (cache lines stay on its
  // core). No result depends on the split.
  void split() {
    const std::size_t n = adj_off_.size() - 1, np = pi_.size();
    const auto nt = static_cast<std::size_t>(team_size_);
    const bool sorted = std::is_sorted(pi_.begin(), pi_.end());
    const double per_grain = 2.0, total = 2.0 * static_cast<double>(np) + per_grain * static_cast<double>(n);
    grain_split_.assign(nt + 1, n);
    slot_split_.assign(nt + 1, np);
    grain_split_[0] = slot_split_[0] = 0;
    std::size_t i = 0;
    double cum_g = 0, cum_s = 0;
    for (std::size_t t = 1; t < nt; ++t) {
      cum_g += share_grains_[t - 1];
      cum_s += share_slots_[t - 1];
      const double target = total * cum_g;
      while (i < n && 2.0 * adj_off_[i] + per_grain * static_cast<double>(i) < target) ++i;
      grain_split_[t] = i;
      std::size_t k = std::min(np, static_cast<std::size_t>(std::llround(cum_s * static_cast<double>(np))));
      if (sorted && k < np) k = static_cast<std::size_t>(std::lower_bound(pi_.begin(), pi_.end(), pi_[k]) - pi_.begin());
      slot_split_[t] = std::max(slot_split_[t - 1], k);
    }
    mark_local(n, np);
    slots_clean_ = false;
  }

  // A grain is local when all its slots lie in one thread's slot range: that thread alone adds
  // its contacts' forces to it, in place and in slot order, as one thread's push does (the same
  // sums bit for bit). The others (near a split: about a row of cells of the paper layer) are
  // pulled from per-slot forces after the barrier by the thread that integrates them, also in
  // slot order. A slot is written only where one of its grains is not local.
  void mark_local(std::size_t n, std::size_t np) {
    const auto nt = static_cast<std::size_t>(team_size_);
    std::vector<std::uint8_t>& local = local_;  // (a member: no allocation every 64 steps)
    local.assign(n, 1);
    pulled_.resize(nt);
    for (std::size_t t = 0; t < nt; ++t) {
      pulled_[t].clear();
      for (std::size_t g = grain_split_[t]; g < grain_split_[t + 1]; ++g) {
        if (adj_off_[g] == adj_off_[g + 1]) continue;  // no slots: nothing to add
        // the slot range that holds g's first slot must hold them all (a grain's slots ascend)
        const std::size_t first = adj_[adj_off_[g]] >> 1, last = adj_[adj_off_[g + 1] - 1] >> 1;
        const auto owner = std::upper_bound(slot_split_.begin(), slot_split_.end(), first) - 1;
        if (last < *(owner + 1)) continue;
        local[g] = 0;
        pulled_[t].push_back(static_cast<std::uint32_t>(g));
      }
    }
    slot_flags_.resize(np);
    for (std::size_t k = 0; k < np; ++k) {
      const unsigned li = local[pi_[k]], lj = local[pj_[k]];
      slot_flags_[k] = static_cast<std::uint8_t>((li ? kLocalI : 0u) | (lj ? kLocalJ : 0u) | (li && lj ? 0u : kWritten));
    }
  }

  // Cores of one machine need not be equally fast (on the project's 2-vCPU machine one ran at
  // 45 % of the other's speed): every kBalanceSteps force evaluations each phase's shares follow
  // the threads' measured speeds in it (work done per second busy, waits excluded), half way.
  void rebalance() {
    if (++balance_count_ < kBalanceSteps) return;
    balance_count_ = 0;
    auto follow = [&](std::vector<double>& share, double Busy::*field) {
      const auto nt = share.size();
      std::vector<double> speed(nt);
      double sum = 0;
      for (std::size_t t = 0; t < nt; ++t) {
        const double busy = busy_[t].*field;
        if (!(busy > 0)) return;
        speed[t] = share[t] / busy;
        sum += speed[t];
      }
      for (std::size_t t = 0; t < nt; ++t) share[t] = 0.5 * share[t] + 0.5 * speed[t] / sum;
    };
    // Each phase on its own: on the project's machine the grain phases settled at 98/2 between
    // the threads while the slot phase stayed at 51/49 — and that measured faster than giving
    // the grain phases the slot phase's shares (5.5e7 against 4.2e7 particle-steps/s).
    follow(share_slots_, &Busy::slots);
    follow(share_grains_, &Busy::grains);
    for (auto& b : busy_) b = Busy{};
    split();
  }

  struct OldPair {
    std::int64_t a, b;  // ids, a < b
    bool a_first;       // grain a was the list's i
    std::size_t slot;
  };

  void build(World& w) {
    const std::size_t n = w.size();
    const double L = w.width;
    // 1. remember history by grain ids
    std::vector<OldPair> old;
    std::vector<double> old_hist;
    if (nh_ > 0) {
      for (std::size_t k = 0; k < pi_.size(); ++k) {
        bool any = false;
        for (int h = 0; h < nh_; ++h) any = any || hist_[k * nh_ + h] != 0.0;
        if (!any) continue;
        std::int64_t ia = w.id[pi_[k]], jb = w.id[pj_[k]];
        old.push_back({std::min(ia, jb), std::max(ia, jb), ia < jb, old.size()});
        old_hist.insert(old_hist.end(), hist_.begin() + static_cast<long>(k * nh_),
                        hist_.begin() + static_cast<long>((k + 1) * nh_));
      }
      std::sort(old.begin(), old.end(),
                [](const OldPair& p, const OldPair& q) { return p.a < q.a || (p.a == q.a && p.b < q.b); });
    }
    // 2. wrap x into [0, L) (walls' reference moves with them)
    double rmax = 0, ymin = w.y[0], ymax = w.y[0];
    for (std::size_t i = 0; i < n; ++i) {
      const double k = std::floor(w.x[i] / L);
      if (k != 0.0) {
        w.x[i] -= k * L;
        w.x_ref[i] -= k * L;
      }
      rmax = std::max(rmax, w.r[i]);
      ymin = std::min(ymin, w.y[i]);
      ymax = std::max(ymax, w.y[i]);
    }
    const double reach = 2 * rmax + skin_;
    if (L < 2 * reach)
      throw Error("[solid] dem2d: periodic width " + std::to_string(L) +
                  " m is below two interaction ranges (2 x (largest diameter " + std::to_string(2 * rmax) +
                  " m + [solid] skin " + std::to_string(skin_) + " m) = " + std::to_string(2 * reach) +
                  " m); a grain would touch its own image (lower skin, or widen the layer)");
    // (columns at least `reach` wide, at most kMaxCellColumns of them: a layer 1e12 m wide gets
    // wider columns, not 1e14 of them)
    const std::size_t ncx = static_cast<std::size_t>(std::min(kMaxCellColumns, std::floor(L / reach)));
    const double csx = L / static_cast<double>(ncx);
    // Rows of cells at least `reach` high; a bed blown up to 1e288 m (the run's guard stops it
    // within 16 steps and names the grain) gets taller rows instead of 1e285 of them, and a
    // non-finite coordinate cell 0: no float-to-integer cast out of range (UBSan found one).
    const double span = ymax - ymin;
    // (and at most kMaxCells cells in all: rows grow taller on a wide layer)
    const double max_rows = std::max(1.0, std::min(kMaxCellRows, kMaxCells / static_cast<double>(ncx)));
    const double hy = std::isfinite(span) ? std::max(reach, span / max_rows) : reach;
    const std::size_t ncy = std::isfinite(span) ? static_cast<std::size_t>(std::floor(span / hy)) + 1 : 1;
    auto index = [](double q, std::size_t cells) {
      if (!(q > 0)) return std::size_t{0};
      return q >= static_cast<double>(cells - 1) ? cells - 1 : static_cast<std::size_t>(q);
    };
    auto cell_of = [&](std::size_t i) {
      return index((w.y[i] - ymin) / hy, ncy) * ncx + index(w.x[i] / csx, ncx);
    };
    // 3. counting sort by cell; reorder the grains themselves for locality
    const std::size_t nc = ncx * ncy;
    std::vector<std::uint32_t> start(nc + 1, 0), order(n);
    std::vector<std::size_t> cell(n);
    for (std::size_t i = 0; i < n; ++i) ++start[(cell[i] = cell_of(i)) + 1];
    std::partial_sum(start.begin(), start.end(), start.begin());
    {
      std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
      for (std::size_t i = 0; i < n; ++i) order[fill[cell[i]]++] = static_cast<std::uint32_t>(i);
    }
    if (sort_) {
      w.permute(order);
      if (extrapolate_ && dvx_.size() == n) {
        std::vector<double> a(n), b(n);
        for (std::size_t k = 0; k < n; ++k) {
          a[k] = dvx_[order[k]];
          b[k] = dvy_[order[k]];
        }
        dvx_.swap(a);
        dvy_.swap(b);
      }
      std::iota(order.begin(), order.end(), 0u);  // grains are now in cell order
    }
    // 4. half list with periodic image shifts
    pi_.clear(); pj_.clear(); shift_.clear();
    auto consider = [&](std::uint32_t i, std::uint32_t j, double sh) {
      if (w.kind[i] == GrainKind::Wall && w.kind[j] == GrainKind::Wall) return;
      const double dx = w.x[j] - w.x[i] + sh, dy = w.y[j] - w.y[i];
      const double cut = w.r[i] + w.r[j] + skin_;
      if (dx * dx + dy * dy < cut * cut) {
        pi_.push_back(i); pj_.push_back(j); shift_.push_back(sh);
      }
    };
    const long stencil[4][2] = {{1, 0}, {-1, 1}, {0, 1}, {1, 1}};
    for (std::size_t cy = 0; cy < ncy; ++cy)
      for (std::size_t cx = 0; cx < ncx; ++cx) {
        const std::size_t c = cy * ncx + cx;
        for (std::uint32_t a = start[c]; a < start[c + 1]; ++a) {
          const std::uint32_t i = order[a];
          for (std::uint32_t bq = a + 1; bq < start[c + 1]; ++bq) consider(i, order[bq], 0.0);
          for (const auto& s : stencil) {
            long nxc = static_cast<long>(cx) + s[0];
            const std::size_t ny2 = cy + static_cast<std::size_t>(s[1]);
            if (ny2 >= ncy) continue;
            double sh = 0;
            if (nxc < 0) { nxc += static_cast<long>(ncx); sh = -L; }
            else if (nxc >= static_cast<long>(ncx)) { nxc -= static_cast<long>(ncx); sh = L; }
            const std::size_t c2 = ny2 * ncx + static_cast<std::size_t>(nxc);
            for (std::uint32_t bq = start[c2]; bq < start[c2 + 1]; ++bq) consider(i, order[bq], sh);
          }
        }
      }
    // per-pair constants: effective mass (walls: infinite) and radius
    meff_.resize(pi_.size());
    reff_.resize(pi_.size());
    for (std::size_t k = 0; k < pi_.size(); ++k) {
      const std::uint32_t i = pi_[k], j = pj_[k];
      meff_[k] = 1.0 / (w.inv_m[i] + w.inv_m[j]);
      reff_[k] = w.r[i] * w.r[j] / (w.r[i] + w.r[j]);
    }
    // 5. carry history across by grain ids
    hist_.assign(pi_.size() * static_cast<std::size_t>(nh_), 0.0);
    if (!old.empty()) {
      for (std::size_t k = 0; k < pi_.size(); ++k) {
        std::int64_t ia = w.id[pi_[k]], jb = w.id[pj_[k]];
        OldPair key{std::min(ia, jb), std::max(ia, jb), false, 0};
        auto it = std::lower_bound(old.begin(), old.end(), key, [](const OldPair& p, const OldPair& q) {
          return p.a < q.a || (p.a == q.a && p.b < q.b);
        });
        if (it == old.end() || it->a != key.a || it->b != key.b) continue;
        double* h = &hist_[k * nh_];
        std::copy_n(&old_hist[it->slot * nh_], nh_, h);
        if (it->a_first != (ia < jb)) law_->flip_history(h);
      }
    }
    // 6. reference positions for the displacement criterion; wall list
    x0_ = w.x;
    y0_ = w.y;
    walls_.clear();
    free_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      if (w.kind[i] == GrainKind::Wall) walls_.push_back(static_cast<std::uint32_t>(i));
      free_[i] = w.inv_m[i] > 0.0 ? 1.0 : 0.0;  // gravity and damping act on grains with a mass
    }
    moved_ = false;
    index_slots(n);
    ++stats_.rebuilds;
  }

  // 7. threads: each grain's slots in ascending order (the pull's addition order), then the
  //    per-thread ranges (split)
  void index_slots(std::size_t n) {
    if (team_size_ > 1) {
      const std::size_t np = pi_.size();
      adj_off_.assign(n + 1, 0);
      for (std::size_t k = 0; k < np; ++k) {
        ++adj_off_[pi_[k] + 1];
        ++adj_off_[pj_[k] + 1];
      }
      std::partial_sum(adj_off_.begin(), adj_off_.end(), adj_off_.begin());
      adj_.resize(2 * np);
      std::vector<std::uint32_t> fill(adj_off_.begin(), adj_off_.end() - 1);
      for (std::size_t k = 0; k < np; ++k) {
        adj_[fill[pi_[k]]++] = static_cast<std::uint32_t>(2 * k);
        adj_[fill[pj_[k]]++] = static_cast<std::uint32_t>(2 * k + 1);
      }
      split();
      slot_fx_.resize(np);
      slot_fy_.resize(np);
      slot_ft_.resize(np);
      if (needs_.torque) {
        slot_ti_.resize(np);
        slot_tj_.resize(np);
      }
    }
  }

  double skin_;
  int threads_;         // as asked (0: automatic)
  int team_size_ = 1;   // threads available to the loops
  int nt_ = 1;          // in use now: team_size_ or 1
  bool adaptive_ = false;  // automatic: choose between 1 and team_size_ by measuring
  ThreadChoice choice_{1, false};
  bool sort_;
  bool extrapolate_;
  std::vector<double> dvx_, dvy_;  // the last half kick per grain (extrapolated damping velocity)
  const ContactLaw* law_ = nullptr;
  int nh_ = 0;
  std::vector<std::uint32_t> pi_, pj_, walls_;
  std::vector<double> shift_, meff_, reff_, hist_, x0_, y0_;  // per pair / per grain
  std::vector<double> free_;  // per grain: 1 with a finite mass (gravity, damping), 0 for walls
  std::vector<ContactBatch> batches_;
  ContactNeeds needs_;
  // several threads: per-thread slot and grain ranges, each grain's slots (2 k + side), the
  // contacts' forces by slot
  std::vector<std::size_t> slot_split_{0, 0}, grain_split_{0, 0};
  std::vector<double> share_slots_, share_grains_;  // each thread's share of a phase (sum 1)
  struct alignas(64) Busy {
    double slots = 0, grains = 0;  // seconds in each phase since the last rebalance
  };
  std::vector<std::vector<std::uint32_t>> written_;  // per thread: slots written last time
  bool slots_clean_ = false;
  std::vector<Busy> busy_;  // per thread, since the last rebalance
  static constexpr int kBalanceSteps = 64;
  int balance_count_ = 0;
  std::vector<std::uint32_t> adj_off_, adj_;
  static constexpr unsigned kLocalI = 1, kLocalJ = 2, kWritten = 4;  // slot flags
  std::vector<std::uint8_t> slot_flags_;  // per slot: its i local, its j local, force kept for a pull
  std::vector<std::vector<std::uint32_t>> pulled_;  // per thread: the grains it integrates that are not local
  std::vector<std::uint8_t> local_;  // per grain, mark_local's scratch
  std::vector<double> slot_fx_, slot_fy_, slot_ft_, slot_ti_, slot_tj_;
  bool moved_ = false;
  bool forces_zeroed_ = false;
  Fused fused_kick_ = Fused::None;  // the team's pull phase also kicks (Fused, above the class)
  std::atomic<int> moved_ahead_{0};  // Both: some grain moved beyond half the skin
  std::unique_ptr<Team> team_;  // team_size_ > 1
  SolidStats stats_;
};

void declare(OptionSet& o) {
  o.real("skin", 1e-3, "m", "Verlet skin: list keeps pairs closer than r_i + r_j + skin",
         Range::positive())
      .string("threads", "auto",
              "Threads for the force and integration loops: a number, or auto (one per 1000 "
              "free grains, at most the CPUs available); results do not depend on it")
      .boolean("sort", true, "Reorder grains by cell at every list rebuild (memory locality)")
      .string("damping_velocity", "half-step",
              "Normal relative velocity the contact law's damping sees: half-step (v at n+1/2, "
              "first order in dt) or extrapolated (v_{n+1/2} + dt/2 a_n, second order)",
              {"half-step", "extrapolated"});
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Dem2d>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("dem2d", ::liquefy::Role::Solid,
               "2D DEM: velocity Verlet, cell + Verlet lists, periodic x, persistent contact history",
               ::liquefy::declare, ::liquefy::create)
