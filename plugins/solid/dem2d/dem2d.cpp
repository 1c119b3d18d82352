// dem2d — two-dimensional discrete elements (physics.md §1–2, paper Eqs. 17–18).
//
//   m_i du_i/dt = m_i g + sum_j F_ij + F_ext,i        I_i dw_i/dt = sum_j r_i F_t,ij
//
// Velocity Verlet (second order, symplectic for conservative forces) on translation and
// rotation. Neighbours: cell list (cells >= largest diameter + skin) feeding a half Verlet list,
// rebuilt when some grain has moved more than half the skin since the last build. At each
// rebuild the grains are reordered by cell (locality), x is wrapped into [0, L), and each pair
// stores its periodic image shift, so the inner loop has no branch on the boundary. Contact
// history lives beside the list entry and is carried across rebuilds by the pair's grain ids.
// Forces: one pass builds a batch of touching pairs (per thread), the contact law is called
// once per batch, a second pass scatters forces. Threads use private force buffers reduced
// after the pair loop.
//
// Damping velocity: the forces of step n+1 are computed after the drift, when the velocities
// are those of the half step n+1/2, so a velocity-dependent force (the normal dashpot) lags by
// half a step and the restitution is first order in dt (-2.0 % mean at the paper's step,
// docs/speed-accuracy.md section 1). `damping_velocity = extrapolated` hands the law the normal relative
// velocity at n+1 extrapolated from the half kick, v_{n+1} ~ v_{n+1/2} + (dt/2) a_n (second
// order); the tangential velocity stays the half step's, whose dt-multiple is the exact
// tangential displacement of the step (the incremental spring needs that, not v_{n+1}).
//
// Parameters: skin [m], threads, sort (reorder by cell at rebuilds), damping_velocity.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include "liquefy/error.hpp"
#include "liquefy/plugin.hpp"

#ifdef _OPENMP
#include <omp.h>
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

class Dem2d final : public SolidModel {
 public:
  explicit Dem2d(const Params& p)
      : skin_(p.real("skin")), threads_(static_cast<int>(p.integer("threads"))),
        sort_(p.boolean("sort")), extrapolate_(p.string("damping_velocity") == "extrapolated") {
#ifndef _OPENMP
    if (threads_ > 1) p.fail("threads", "this build has no OpenMP; only 1 thread is available");
#endif
  }

  void setup(World& w, const ContactLaw& law) override {
    law_ = &law;
    nh_ = law.history_size();
    needs_ = law.needs();
    if (w.size() == 0) throw Error("[solid] dem2d: the world holds no grains");
    batches_.assign(static_cast<std::size_t>(threads_), ContactBatch{});
    tbuf_.assign(static_cast<std::size_t>(threads_), {});
    build(w);
  }

  // Half kick, drift and the displacement check fused in one pass; the contact forces are
  // zeroed on the way (the next compute_forces accumulates into them).
  void first_half(World& w, double dt) override {
    auto t0 = Clock::now();
    moved2_ = integrate<true>(w, dt);  // walls move again in the driver: see compute_forces
    forces_zeroed_ = true;
    stats_.time_integrate += seconds_since(t0);
  }

  void second_half(World& w, double dt) override {
    auto t0 = Clock::now();
    integrate<false>(w, dt);
    stats_.time_integrate += seconds_since(t0);
  }

  void compute_forces(World& w, double dt) override {
    auto t0 = Clock::now();
    double m2 = moved2_;
    for (std::uint32_t i : walls_) {
      const double ddx = w.x[i] - x0_[i], ddy = w.y[i] - y0_[i];
      m2 = std::max(m2, ddx * ddx + ddy * ddy);
    }
    if (m2 > 0.25 * skin_ * skin_ || w.size() != x0_.size()) build(w);
    auto t1 = Clock::now();
    stats_.time_neighbours += std::chrono::duration<double>(t1 - t0).count();

    const std::size_t n = w.size(), np = pi_.size();
    const int nt = threads_;
#pragma omp parallel num_threads(nt) if (nt > 1)
    {
#ifdef _OPENMP
      const int t = omp_get_thread_num();
#else
      const int t = 0;
#endif
      const std::size_t k0 = np * static_cast<std::size_t>(t) / static_cast<std::size_t>(nt);
      const std::size_t k1 = np * static_cast<std::size_t>(t + 1) / static_cast<std::size_t>(nt);
      ContactBatch& b = batches_[static_cast<std::size_t>(t)];
      gather(w, b, k0, k1);
      b.step.dt = dt;
      b.step.friction = law_->friction() * w.friction_scale;
      if (needs_.torque) {
        std::fill_n(b.torque_i.begin(), b.n, 0.0);
        std::fill_n(b.torque_j.begin(), b.n, 0.0);
      }
      law_->compute(b, 0, b.n);
      if (t == 0) {
        if (!forces_zeroed_) {
          std::fill(w.fx.begin(), w.fx.end(), 0.0);
          std::fill(w.fy.begin(), w.fy.end(), 0.0);
          std::fill(w.tq.begin(), w.tq.end(), 0.0);
        }
        scatter(w, b, w.fx.data(), w.fy.data(), w.tq.data(), needs_.torque);
      } else {
        auto& buf = tbuf_[static_cast<std::size_t>(t)];
        buf.assign(3 * n, 0.0);
        scatter(w, b, buf.data(), buf.data() + n, buf.data() + 2 * n, needs_.torque);
      }
#pragma omp barrier
#pragma omp for schedule(static)
      for (std::size_t i = 0; i < n; ++i)
        for (int s = 1; s < nt; ++s) {
          const double* buf = tbuf_[static_cast<std::size_t>(s)].data();
          w.fx[i] += buf[i];
          w.fy[i] += buf[n + i];
          w.tq[i] += buf[2 * n + i];
        }
    }
    forces_zeroed_ = false;
    std::size_t c = 0;
    for (const auto& b : batches_) c += b.n;
    stats_.contacts = c;
    stats_.time_forces += seconds_since(t1);
  }

  SolidStats stats() const override {
    SolidStats s = stats_;
    s.pairs = pi_.size();
    return s;
  }
  const std::vector<ContactBatch>& contacts() const override { return batches_; }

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
  // force arrays are zeroed and the largest squared displacement since the last list build is
  // returned. One source, two loops (a template, so the branch is resolved at compile time).
  template <bool Drift>
  double integrate(World& w, double dt) {
    const std::size_t n = w.size();
    if (Drift && extrapolate_) {
      dvx_.resize(n);
      dvy_.resize(n);
    }
    double* __restrict dvx = Drift && extrapolate_ ? dvx_.data() : nullptr;
    double* __restrict dvy = Drift && extrapolate_ ? dvy_.data() : nullptr;
    const double h = 0.5 * dt, g = w.gravity, c = w.viscous_damping;
    double* __restrict x = w.x.data();
    double* __restrict y = w.y.data();
    double* __restrict th = w.theta.data();
    double* __restrict vx = w.vx.data();
    double* __restrict vy = w.vy.data();
    double* __restrict om = w.omega.data();
    double* __restrict fx = w.fx.data();
    double* __restrict fy = w.fy.data();
    double* __restrict tq = w.tq.data();
    const double* __restrict ex = w.fx_ext.data();
    const double* __restrict ey = w.fy_ext.data();
    const double* __restrict im = w.inv_m.data();
    const double* __restrict iI = w.inv_I.data();
    const double* __restrict x0 = x0_.data();
    const double* __restrict y0 = y0_.data();
    double dmax2 = 0;
#pragma omp parallel for num_threads(threads_) if (threads_ > 1) reduction(max : dmax2) schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      const double mask = im[i] > 0.0 ? 1.0 : 0.0;
      const double ux = vx[i] + h * ((fx[i] + ex[i]) * im[i] - mask * c * vx[i]);
      const double uy = vy[i] + h * ((fy[i] + ey[i]) * im[i] + mask * (g - c * vy[i]));
      const double uo = om[i] + h * (tq[i] * iI[i] - mask * c * om[i]);
      if constexpr (Drift) {
        if (dvx) {  // the half kick, kept: v_{n+1} ~ v_{n+1/2} + (dt/2) a_n
          dvx[i] = ux - vx[i];
          dvy[i] = uy - vy[i];
        }
      }
      vx[i] = ux;
      vy[i] = uy;
      om[i] = uo;
      if constexpr (Drift) {
        fx[i] = 0.0;
        fy[i] = 0.0;
        tq[i] = 0.0;
        x[i] += dt * ux;
        y[i] += dt * uy;
        th[i] += dt * uo;
        const double ddx = x[i] - x0[i], ddy = y[i] - y0[i];
        dmax2 = std::max(dmax2, ddx * ddx + ddy * ddy);
      }
    }
    return dmax2;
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
    std::size_t c = 0;
    for (std::size_t k = k0; k < k1; ++k) {
      const std::uint32_t i = pi[k], j = pj[k];
      const double dx = x[j] - x[i] + sh[k], dy = y[j] - y[i];
      const double rs = r[i] + r[j];
      const double d2 = dx * dx + dy * dy;
      if (d2 >= rs * rs) {
        for (int h = 0; h < nh; ++h) hist[k * nh + h] = 0.0;
        continue;
      }
      const double d = std::sqrt(d2);
      const double inv = 1.0 / d;
      const double nx = dx * inv, ny = dy * inv;
      const double rvx = vx[i] - vx[j], rvy = vy[i] - vy[j];
      double vn = rvx * nx + rvy * ny;
      if (dvx) vn += (dvx[i] - dvx[j]) * nx + (dvy[i] - dvy[j]) * ny;
      const double vt = -rvx * ny + rvy * nx + om[i] * r[i] + om[j] * r[j];
      b.set(c, i, j, static_cast<std::uint32_t>(k), nx, ny, rs - d, vn, vt, meff[k], reff[k]);
      ++c;
    }
    b.n = c;
    if (needs_.angular) {
      const double* __restrict iI = w.inv_I.data();
      for (std::size_t q = 0; q < c; ++q) {
        const std::uint32_t i = b.i[q], j = b.j[q];
        b.radius_i[q] = r[i];
        b.radius_j[q] = r[j];
        b.omega_i[q] = om[i];
        b.omega_j[q] = om[j];
        b.inv_inertia_i[q] = iI[i];
        b.inv_inertia_j[q] = iI[j];
      }
    }
  }

  static void scatter(const World& w, const ContactBatch& b, double* __restrict fx,
                      double* __restrict fy, double* __restrict tq, bool torques) {
    const double* __restrict r = w.r.data();
    for (std::size_t c = 0; c < b.n; ++c) {
      const std::uint32_t i = b.i[c], j = b.j[c];
      const double fn = b.fn[c], ft = b.ft[c], nx = b.nx[c], ny = b.ny[c];
      const double Fx = -fn * nx - ft * ny, Fy = -fn * ny + ft * nx;
      fx[i] += Fx; fy[i] += Fy; fx[j] -= Fx; fy[j] -= Fy;
      tq[i] += r[i] * ft;
      tq[j] += r[j] * ft;
    }
    if (torques)
      for (std::size_t c = 0; c < b.n; ++c) {
        tq[b.i[c]] += b.torque_i[c];
        tq[b.j[c]] += b.torque_j[c];
      }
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
                  " m is below two interaction ranges (2 x (largest diameter + skin) = " +
                  std::to_string(2 * reach) + " m); a grain would touch its own image");
    const std::size_t ncx = static_cast<std::size_t>(std::floor(L / reach));
    const double csx = L / static_cast<double>(ncx);
    const std::size_t ncy = static_cast<std::size_t>(std::floor((ymax - ymin) / reach)) + 1;
    auto cell_of = [&](std::size_t i) {
      std::size_t cx = std::min(ncx - 1, static_cast<std::size_t>(w.x[i] / csx));
      std::size_t cy = std::min(ncy - 1, static_cast<std::size_t>((w.y[i] - ymin) / reach));
      return cy * ncx + cx;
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
    for (std::size_t i = 0; i < n; ++i)
      if (w.kind[i] == GrainKind::Wall) walls_.push_back(static_cast<std::uint32_t>(i));
    moved2_ = 0;
    ++stats_.rebuilds;
  }

  double skin_;
  int threads_;
  bool sort_;
  bool extrapolate_;
  std::vector<double> dvx_, dvy_;  // the last half kick per grain (extrapolated damping velocity)
  const ContactLaw* law_ = nullptr;
  int nh_ = 0;
  std::vector<std::uint32_t> pi_, pj_, walls_;
  std::vector<double> shift_, meff_, reff_, hist_, x0_, y0_;  // per pair / per grain
  std::vector<ContactBatch> batches_;
  ContactNeeds needs_;
  std::vector<std::vector<double>> tbuf_;
  double moved2_ = 0;
  bool forces_zeroed_ = false;
  SolidStats stats_;
};

void declare(OptionSet& o) {
  o.real("skin", 1e-3, "m", "Verlet skin: list keeps pairs closer than r_i + r_j + skin",
         Range::positive())
      .integer("threads", 1, "Threads for the force and integration loops", Range::between(1, 256))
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
