#include "liquefy/fluid_grid.hpp"

#include <algorithm>
#include <spdlog/spdlog.h>

#include <cmath>
#include <limits>
#include <string>

#include "liquefy/error.hpp"

namespace liquefy {

void declare_level(OptionSet& o) {
  o.optional_real("level", "m", "Fluid level above the wall's centre line (absolute)",
                  "at the initial top of the grains, or level_above_top above it")
      .legacy_zero()
      .optional_real("level_above_top", "m", "Fluid level above the initial top of the grains",
                     "0: at the top (unless level is given)", Range::non_negative())
      .one_of({"level", "level_above_top"});
}

LevelSetting::LevelSetting(const Params& p)
    : absolute(p.optional_real("level")), above_top(p.optional_real("level_above_top").value_or(0.0)) {}

double LevelSetting::resolve(const World& w, spdlog::logger& log) const {
  if (absolute) return *absolute;
  double top = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < w.size(); ++i)
    if (w.kind[i] == GrainKind::Free) top = std::max(top, w.y[i] + w.r[i]);
  if (!std::isfinite(top))
    throw Error("[fluid] level: the scene has no free grains, so there is no top to put the level at: give level");
  const double level = top + above_top;
  if (above_top > 0)
    log.info("fluid level set {:.4f} m above the top of the highest grain: {:.4f} m", above_top, level);
  else
    log.info("fluid level set to the top of the highest grain: {:.4f} m", level);
  return level;
}

double immersed_volume(double y, double r, double level) {
  const double h = std::clamp(level - (y - r), 0.0, 2 * r);  // submerged height of the sphere
  return M_PI * h * h * (3 * r - h) / 3.0;
}

FluidGrid::FluidGrid(double width, double level, double spacing, double mean_diameter)
    : width_(width), level_(level), d_mean_(mean_diameter) {
  if (!(level > 0)) throw Error("fluid grid: level must be above the wall (> 0 m)");
  if (!(spacing > 0)) throw Error("fluid grid: spacing must be > 0");
  nx_ = std::max<std::size_t>(3, static_cast<std::size_t>(std::lround(width / spacing)));
  ny_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(level / spacing)));
  dx_ = width / static_cast<double>(nx_);
  dy_ = level / static_cast<double>(ny_);
  // The kernel: cloud-in-cell down to 0.9 x 2 d_mean (the default spacing, rounded to fit the
  // width and the level); below, 2 d_mean (at most two cells: a tent that wide reaches 4).
  auto kernel = [&](double h) { return h >= 1.8 * mean_diameter ? h : std::min(2 * mean_diameter, 2 * h); };
  kx_ = kernel(dx_);
  ky_ = kernel(dy_);
  for (auto* v : {&phi_, &usx_, &usy_, &r2_, &vol_, &phi_model_}) v->assign(size(), 0.0);
  reset_surface();
}

void FluidGrid::set_rules(SurfaceRule surface, WallRule wall) {
  surface_rule_ = surface;
  wall_ = wall;
  reset_surface();
  if (surface_rule_ == SurfaceRule::Bed && stencil_step_ >= 0) locate_surface();
}

void FluidGrid::reset_surface() {
  surface_h_.assign(nx_, level_);
  top_dist_.assign(nx_, 0.5 * dy_);
  top_row_.assign(nx_, ny_ - 1);
  role_.assign(size(), static_cast<std::uint8_t>(CellRole::Bulk));
  for (std::size_t ix = 0; ix < nx_; ++ix) role_[index(ix, ny_ - 1)] = static_cast<std::uint8_t>(CellRole::Top);
  phi_bed_ = 0;
}

void FluidGrid::locate_surface() {
  // Solid height per column (the solid volume a column holds over its area dx x d_mean: the
  // deposit conserves each grain's volume, so this is exact whatever the kernel) and the
  // solid fraction of each row.
  const double per = dx_ * d_mean_;
  std::vector<double>& psi_row = psi_row_;
  psi_row.assign(ny_, 0.0);
  double hbar = 0;
  for (std::size_t iy = 0; iy < ny_; ++iy) {
    double v = 0;
    for (std::size_t ix = 0; ix < nx_; ++ix) v += vol_[index(ix, iy)];
    psi_row[iy] = v / (static_cast<double>(nx_) * per * dy_);
    hbar += v / (static_cast<double>(nx_) * per);
  }
  // The packed solid fraction psi_b: the mean of the two rows below the layer's top cells (the
  // rows whose deposit no grain above the surface reaches), found from the mean surface
  // hbar / psi_b by a fixed-point iteration from the densest row.
  double psi = *std::max_element(psi_row.begin(), psi_row.end());
  if (!(psi > 0)) {  // no grains: every column is clear water down to the wall
    phi_bed_ = 1;
    for (std::size_t ix = 0; ix < nx_; ++ix) {
      surface_h_[ix] = 0;
      top_row_[ix] = 0;
      top_dist_[ix] = 0.25 * dy_;
      for (std::size_t iy = 0; iy < ny_; ++iy)
        role_[index(ix, iy)] = static_cast<std::uint8_t>(iy == 0 ? CellRole::Top : CellRole::Clear);
    }
    std::fill(phi_model_.begin(), phi_model_.end(), 1.0);
    return;
  }
  auto top_of = [&](double s) {  // the highest row whose centre lies at least dy/4 below s
    const double f = std::floor(s / dy_ - 0.75 + 1e-9);
    return f <= 0 ? std::size_t{0} : std::min(ny_ - 1, static_cast<std::size_t>(f));
  };
  for (int it = 0; it < 4; ++it) {
    const std::size_t j = top_of(std::min(hbar / psi, level_));
    double sum = 0;
    int n = 0;
    for (std::size_t k = 1; k <= 2; ++k)
      if (j >= k) {
        sum += psi_row[j - k];
        ++n;
      }
    const double next = n ? sum / n : psi_row[0];
    if (!(next > 0) || next == psi) break;
    psi = std::min(next, 1.0);
  }
  phi_bed_ = 1 - psi;
  // Each column: s = the bottom of its top cell + the solid volume from there up, packed at
  // psi_b (the deposit below that face is the bed's own: no grain above the surface reaches
  // it); the top cell follows s (a few passes: s moves less than a cell per pass).
  for (std::size_t ix = 0; ix < nx_; ++ix) {
    double s = 0;
    for (std::size_t iy = 0; iy < ny_; ++iy) s += vol_[index(ix, iy)] / per;
    s = std::min(s / psi, level_);
    std::size_t j = top_of(s);
    for (int it = 0; it < 6; ++it) {
      double above = 0;
      for (std::size_t iy = j; iy < ny_; ++iy) above += vol_[index(ix, iy)] / per;
      s = std::min(static_cast<double>(j) * dy_ + above / psi, level_);
      const std::size_t jn = top_of(s);
      if (jn == j) break;
      j = jn;
    }
    surface_h_[ix] = s;
    top_row_[ix] = j;
    top_dist_[ix] = std::max(s - yc(j), 0.25 * dy_);
    for (std::size_t iy = 0; iy < ny_; ++iy) {
      const std::size_t c = index(ix, iy);
      const CellRole r = iy < j ? CellRole::Bulk : iy == j ? CellRole::Top : CellRole::Clear;
      role_[c] = static_cast<std::uint8_t>(r);
      phi_model_[c] = r == CellRole::Bulk ? phi_[c] : phi_bed_;
    }
  }
}

FluidGrid::Stencil FluidGrid::wide_stencil(double x, double y) const {
  // Tent weights max(0, 1 - |x - x_i| / k) over the cells within k, normalised to 1 in each
  // direction (periodic in x; rows below 0 or above ny - 1 fold onto the edge rows).
  Stencil s;
  s.n = 0;
  auto axis = [](double g, double k, long n, bool periodic, long* idx, double* wt) {
    // g: the position in cells (centres at i + 0.5), k: half-width in cells
    int m = 0;
    double sum = 0;
    if (!(std::abs(g) < 1e15)) g = 0;
    const long lo = static_cast<long>(std::floor(g - 0.5 - k)) + 1, hi = static_cast<long>(std::floor(g - 0.5 + k));
    for (long i = lo; i <= hi && m < 4; ++i) {
      const double w = 1.0 - std::abs(g - (static_cast<double>(i) + 0.5)) / k;
      if (w <= 0) continue;
      long j = i;
      if (periodic) {
        j %= n;
        if (j < 0) j += n;
      } else {
        j = std::clamp(j, 0L, n - 1);
      }
      int q = 0;
      while (q < m && idx[q] != j) ++q;  // (folded rows add up)
      if (q == m) {
        idx[m] = j;
        wt[m++] = 0;
      }
      wt[q] += w;
      sum += w;
    }
    for (int q = 0; q < m; ++q) wt[q] /= sum;
    return m;
  };
  long ix[4], iy[4];
  double wx[4], wy[4];
  const int mx = axis(x / dx_, kx_ / dx_, static_cast<long>(nx_), true, ix, wx);
  const int my = axis(y / dy_, ky_ / dy_, static_cast<long>(ny_), false, iy, wy);
  for (int b = 0; b < my; ++b)
    for (int a = 0; a < mx; ++a) {
      s.c[s.n] = index(static_cast<std::size_t>(ix[a]), static_cast<std::size_t>(iy[b]));
      s.w[s.n++] = wx[a] * wy[b];
    }
  return s;
}

FluidGrid::Stencil FluidGrid::stencil(double x, double y) const {
  if (kx_ > dx_ || ky_ > dy_) return wide_stencil(x, y);
  Stencil s;
  double gx = x / dx_ - 0.5;
  if (!(std::abs(gx) < 1e15)) gx = 0;  // a blown-up grain (the guard names it): no overflowing cast
  const double fl = std::floor(gx);
  const double fx = gx - fl;
  // (grains are wrapped into [0, L) at list rebuilds and drift less than a cell between them:
  // a comparison, not an integer division, in the common case)
  const long n = static_cast<long>(nx_);
  long ix0 = static_cast<long>(fl);
  if (ix0 < 0 || ix0 >= n) {
    ix0 %= n;
    if (ix0 < 0) ix0 += n;
  }
  const std::size_t i0 = static_cast<std::size_t>(ix0), i1 = i0 + 1 == nx_ ? 0 : i0 + 1;
  const double gy = y / dy_ - 0.5;
  std::size_t j0, j1;
  double fy;
  if (!(gy > 0)) {  // (also NaN)
    j0 = j1 = 0;
    fy = 0;
  } else if (gy >= static_cast<double>(ny_ - 1)) {
    j0 = j1 = ny_ - 1;
    fy = 0;
  } else {
    j0 = static_cast<std::size_t>(gy);
    j1 = j0 + 1;
    fy = gy - static_cast<double>(j0);
  }
  s.c[0] = index(i0, j0); s.w[0] = (1 - fx) * (1 - fy);
  s.c[1] = index(i1, j0); s.w[1] = fx * (1 - fy);
  s.c[2] = index(i0, j1); s.w[2] = (1 - fx) * fy;
  s.c[3] = index(i1, j1); s.w[3] = fx * fy;
  return s;
}

std::vector<double> FluidGrid::row_average(const std::vector<double>& field) const {
  std::vector<double> rows(ny_, 0.0);
  for (std::size_t iy = 0; iy < ny_; ++iy) {
    double sum = 0;
    for (std::size_t ix = 0; ix < nx_; ++ix) sum += field[index(ix, iy)];
    rows[iy] = sum / static_cast<double>(nx_);
  }
  return rows;
}

double FluidGrid::at_height(const std::vector<double>& rows, double y, double top_value) const {
  if (y <= yc(0)) return rows[0];
  if (y >= yc(ny_ - 1)) {
    const double f = std::min(1.0, (y - yc(ny_ - 1)) / (level_ - yc(ny_ - 1)));
    return rows[ny_ - 1] + f * (top_value - rows[ny_ - 1]);
  }
  const double g = y / dy_ - 0.5;
  const auto j = static_cast<std::size_t>(g);
  const double f = g - static_cast<double>(j);
  return rows[j] + f * (rows[j + 1] - rows[j]);
}

double FluidGrid::interpolate(const std::vector<double>& field, double x, double y) const {
  const Stencil s = stencil(x, y);
  double v = 0;
  for (int k = 0; k < s.n; ++k) v += s.w[k] * field[s.c[k]];
  return v;
}

void FluidGrid::deposit(const World& w) {
  std::fill(vol_.begin(), vol_.end(), 0.0);
  std::fill(usx_.begin(), usx_.end(), 0.0);
  std::fill(usy_.begin(), usy_.end(), 0.0);
  std::fill(r2_.begin(), r2_.end(), 0.0);
  stencils_.resize(w.size());
  stencil_step_ = w.step;
  const bool exclude = wall_velocity_ == WallVelocity::Exclude;
  if (exclude) vol_moving_.assign(size(), 0.0);
  for (std::size_t i = 0; i < w.size(); ++i) {
    if (w.y[i] > level_) continue;
    const bool wall = w.kind[i] == GrainKind::Wall;
    const double V = sphere_volume(w.r[i]) * (wall ? 0.5 : 1.0);
    const Stencil& s = stencils_[i] = stencil(w.x[i], w.y[i]);
    const bool moving = !(exclude && wall);  // its velocity enters u_s
    for (int k = 0; k < s.n; ++k) {
      const double wv = s.w[k] * V;
      vol_[s.c[k]] += wv;
      if (moving) {
        usx_[s.c[k]] += wv * w.vx[i];
        usy_[s.c[k]] += wv * w.vy[i];
        if (exclude) vol_moving_[s.c[k]] += wv;
      }
      r2_[s.c[k]] += wv * w.r[i] * w.r[i];
    }
  }
  const double cell = dx_ * dy_ * d_mean_;
  for (std::size_t c = 0; c < size(); ++c) {
    phi_[c] = 1.0 - vol_[c] / cell;
    // (Exclude: a cell holding only the wall's grains has u_s = 0, the wall's frame at rest)
    const double vu = exclude ? vol_moving_[c] : vol_[c];
    if (vu > 0) {
      usx_[c] /= vu;
      usy_[c] /= vu;
    }
    if (vol_[c] > 0) r2_[c] /= vol_[c];
  }
  // Empty cells take the mean r^2 of the grid (they only matter through a capped kappa).
  double r2m = 0, n = 0;
  for (std::size_t c = 0; c < size(); ++c)
    if (vol_[c] > 0) {
      r2m += r2_[c];
      ++n;
    }
  if (n > 0)
    for (std::size_t c = 0; c < size(); ++c)
      if (vol_[c] == 0) r2_[c] = r2m / n;
  if (surface_rule_ == SurfaceRule::Bed) locate_surface();
}

void FluidGrid::divergence(std::vector<double>& div) const {
  div.assign(size(), 0.0);
  const bool bed = surface_rule_ == SurfaceRule::Bed;
  for (std::size_t iy = 0; iy < ny_; ++iy)
    for (std::size_t ix = 0; ix < nx_; ++ix) {
      const std::size_t c = index(ix, iy);
      const CellRole r = role(c);
      if (r == CellRole::Clear) continue;  // clear water: no solid, no source
      const std::size_t e = index((ix + 1) % nx_, iy), wst = index((ix + nx_ - 1) % nx_, iy);
      // (a face to clear water carries the cell's own velocity: no lateral solid flux there)
      const double ue = bed && role(e) == CellRole::Clear ? usx_[c] : 0.5 * (usx_[c] + usx_[e]);
      const double uw = bed && role(wst) == CellRole::Clear ? usx_[c] : 0.5 * (usx_[c] + usx_[wst]);
      // the top cell's upper boundary (the top face, or the bed surface) moves with its grains
      const double un = r == CellRole::Bulk ? 0.5 * (usy_[c] + usy_[index(ix, iy + 1)]) : usy_[c];
      const double us = iy > 0 ? 0.5 * (usy_[c] + usy_[index(ix, iy - 1)]) : 0.0;
      div[c] = (ue - uw) / dx_ + (un - us) / dy_;
    }
}

namespace {
// d/dy at y0 of the quadratic through (y0, p0), (y1, p1), (y2, p2) (Lagrange).
double slope3(double y0, double p0, double y1, double p1, double y2, double p2) {
  return p0 * (2 * y0 - y1 - y2) / ((y0 - y1) * (y0 - y2)) + p1 * (y0 - y2) / ((y1 - y0) * (y1 - y2)) +
         p2 * (y0 - y1) / ((y2 - y0) * (y2 - y1));
}
}  // namespace

void FluidGrid::gradient(const std::vector<double>& p, std::vector<double>& gx,
                         std::vector<double>& gy) const {
  gx.assign(size(), 0.0);
  gy.assign(size(), 0.0);
  const bool bed = surface_rule_ == SurfaceRule::Bed;
  for (std::size_t iy = 0; iy < ny_; ++iy)
    for (std::size_t ix = 0; ix < nx_; ++ix) {
      const std::size_t c = index(ix, iy);
      const CellRole r = role(c);
      if (r == CellRole::Clear) continue;  // (below: the column's top cell's)
      const std::size_t e = index((ix + 1) % nx_, iy), wst = index((ix + nx_ - 1) % nx_, iy);
      const bool ce = bed && role(e) == CellRole::Clear, cw = bed && role(wst) == CellRole::Clear;
      gx[c] = ce && cw ? 0.0
              : ce     ? (p[c] - p[wst]) / dx_
              : cw     ? (p[e] - p[c]) / dx_
                       : (p[e] - p[wst]) / (2 * dx_);
      const double y0 = yc(iy);
      if (!bed && iy > 0) {  // CellAverage, the legacy formulas: P' = 0 on the top face (ghost -P)
        const double pn = iy + 1 < ny_ ? p[index(ix, iy + 1)] : -p[c];
        gy[c] = (pn - p[index(ix, iy - 1)]) / (2 * dy_);
        continue;
      }
      // the point above: the next cell's centre, or the top cell's boundary (P' = 0)
      const bool top = r == CellRole::Top;
      const double yn = top ? y0 + top_dist_[ix] : yc(iy + 1), pn = top ? 0.0 : p[index(ix, iy + 1)];
      if (iy > 0) {  // Bed
        gy[c] = top ? slope3(y0, p[c], yc(iy - 1), p[index(ix, iy - 1)], yn, pn)
                    : (pn - p[index(ix, iy - 1)]) / (2 * dy_);
        continue;
      }
      // row 0, at the wall
      if (wall_ == WallRule::Mirror) {
        gy[c] = ((bed || !top ? pn : -p[c]) - p[c]) / (2 * dy_);  // ghost P(-1) = P(0)
      } else if (top) {
        gy[c] = (pn - p[c]) / (yn - y0);  // one row only: linear to the surface
      } else {
        const bool top1 = role(index(ix, 1)) == CellRole::Top;
        const double y2 = top1 ? yc(1) + top_dist_[ix] : yc(2);
        const double p2 = top1 ? 0.0 : p[index(ix, 2)];
        gy[c] = slope3(y0, p[c], yn, pn, y2, p2);
      }
    }
  if (bed)  // clear water: the gradient of the bed below (the surface's grains feel it)
    for (std::size_t ix = 0; ix < nx_; ++ix) {
      const std::size_t t = index(ix, top_row_[ix]);
      for (std::size_t iy = top_row_[ix] + 1; iy < ny_; ++iy) {
        gx[index(ix, iy)] = gx[t];
        gy[index(ix, iy)] = gy[t];
      }
    }
}

void FluidGrid::apply_forces(World& w, const std::vector<double>& gx, const std::vector<double>& gy,
                             const std::vector<double>* base_fy) const {
  if (stencils_.size() != w.size() || stencil_step_ != w.step)
    throw Error("internal: fluid grid: forces on " + std::to_string(w.size()) + " grains at step " +
                std::to_string(w.step) + ", but the last deposit saw " + std::to_string(stencils_.size()) +
                " at step " + std::to_string(stencil_step_) + " (deposit before applying the forces)");
  const bool bed = surface_rule_ == SurfaceRule::Bed;
  const std::vector<double>& phi = model_phi();
  for (std::size_t i = 0; i < w.size(); ++i) {
    w.fx_ext[i] = 0;
    w.fy_ext[i] = base_fy ? (*base_fy)[i] : 0.0;
    if (w.kind[i] != GrainKind::Free || w.y[i] > level_) continue;
    if (bed) {  // a grain wholly above its column's bed surface is in clear water
      double cx = std::floor(w.x[i] / dx_);
      if (!(std::abs(cx) < 1e15)) cx = 0;
      long ix = static_cast<long>(cx) % static_cast<long>(nx_);
      if (ix < 0) ix += static_cast<long>(nx_);
      if (w.y[i] - w.r[i] >= surface_h_[static_cast<std::size_t>(ix)]) continue;
    }
    const Stencil& s = stencils_[i];
    double ax = 0, ay = 0, ph = 0;
    for (int k = 0; k < s.n; ++k) {
      ax += s.w[k] * gx[s.c[k]];
      ay += s.w[k] * gy[s.c[k]];
      ph += s.w[k] * phi[s.c[k]];
    }
    const double f = sphere_volume(w.r[i]) / std::max(1.0 - ph, 1e-3);
    w.fx_ext[i] = -ax * f;
    w.fy_ext[i] += -ay * f;
  }
}

}  // namespace liquefy
