#include "liquefy/profiles.hpp"

#include <algorithm>
#include <cmath>

#include "liquefy/fluid_fields.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/theory.hpp"

namespace liquefy {

void RowProfiles::resize(std::size_t n) {
  for (auto* v : {&y, &usx, &usy, &phi, &p, &grad_ratio, &p_sd, &div_rms}) v->assign(n, 0.0);
}

RowProfiles row_profiles(const FluidGrid& g, const std::vector<double>* pressure,
                         double grad_sigma0, bool noise) {
  RowProfiles r;
  const std::size_t nx = g.nx(), ny = g.ny();
  r.resize(ny);
  const auto& vol = g.solid_volume();
  for (std::size_t iy = 0; iy < ny; ++iy) {
    double v = 0, ux = 0, uy = 0, ph = 0, pp = 0;
    for (std::size_t ix = 0; ix < nx; ++ix) {
      const std::size_t c = g.index(ix, iy);
      v += vol[c];
      ux += vol[c] * g.usx()[c];
      uy += vol[c] * g.usy()[c];
      ph += g.phi()[c];
      if (pressure && !pressure->empty()) pp += (*pressure)[c];
    }
    const double n = static_cast<double>(nx);
    r.y[iy] = g.yc(iy);
    r.usx[iy] = v > 0 ? ux / v : 0.0;
    r.usy[iy] = v > 0 ? uy / v : 0.0;
    r.phi[iy] = ph / n;
    r.p[iy] = pp / n;
  }
  if (grad_sigma0 > 0 && pressure && !pressure->empty()) {
    // The grid's own gradient (its surface and wall rules), averaged over each row's bed cells
    // (clear water above the bed surface holds none)
    std::vector<double> gx, gy;
    g.gradient(*pressure, gx, gy);
    for (std::size_t iy = 0; iy < ny; ++iy) {
      double sum = 0;
      std::size_t n = 0;
      for (std::size_t ix = 0; ix < nx; ++ix) {
        const std::size_t c = g.index(ix, iy);
        if (g.role(c) == CellRole::Clear) continue;
        sum += gy[c];
        ++n;
      }
      r.grad_ratio[iy] = n ? -sum / static_cast<double>(n) / grad_sigma0 : 0.0;
    }
  }
  if (noise && pressure && !pressure->empty()) {
    std::vector<double> div;
    g.divergence(div);
    for (std::size_t iy = 0; iy < ny; ++iy) {
      double s1 = 0, s2 = 0, d2 = 0, n = 0;
      for (std::size_t ix = 0; ix < nx; ++ix) {
        const std::size_t c = g.index(ix, iy);
        if (g.role(c) == CellRole::Clear) continue;
        s1 += (*pressure)[c];
        s2 += (*pressure)[c] * (*pressure)[c];
        d2 += div[c] * div[c];
        ++n;
      }
      if (n > 0) {
        const double mean = s1 / n;
        r.p_sd[iy] = std::sqrt(std::max(0.0, s2 / n - mean * mean));
        r.div_rms[iy] = std::sqrt(d2 / n);
      }
    }
  }
  return r;
}

LayerReference layer_reference(const World& w, const FluidModel* fluid, double column_width) {
  LayerReference ref;
  const LayerMeasure m = measure_layer(w, column_width);
  ref.phi0 = m.porosity;
  ref.height = m.height;
  std::size_t nf = 0;
  for (std::size_t i = 0; i < w.size(); ++i)
    if (w.kind[i] == GrainKind::Free) {
      if (nf == 0) ref.rho_s = w.m[i] / sphere_volume(w.r[i]);
      ref.r2_mean += w.r[i] * w.r[i];
      ++nf;
    }
  if (nf > 0) ref.r2_mean /= static_cast<double>(nf);
  ref.rho_f = fluid ? fluid->fluid_density() : 0.0;
  ref.grad_sigma0 = theory::grad_sigma0(ref.phi0, ref.rho_s, ref.rho_f, std::abs(w.gravity));
  if (const FluidFields* f = fields_of(fluid)) {
    ref.kappa0 = f->permeability_at(ref.phi0, ref.r2_mean);
    ref.eta = f->viscosity();
  }
  ref.u_sy0 = ref.eta > 0 ? theory::settling_speed(ref.kappa0, ref.eta, ref.grad_sigma0) : 0.0;
  return ref;
}

bool WindowedProfiles::add(double t, const RowProfiles& r) {
  if (window_ <= 0) {
    mean_ = r;
    rms_.resize(r.rows());
    for (std::size_t k = 0; k < r.rows(); ++k) rms_[k] = std::abs(r.usx[k]);
    t_mid_ = t;
    last_count_ = 1;
    return true;
  }
  if (!open_) {
    t_end_ = t + window_;
    open_ = true;
  }
  if (count_ == 0) {
    sum_.resize(r.rows());
    sum_sq_.assign(r.rows(), 0.0);
    sum_t_ = 0;
  }
  sum_t_ += t;
  for (std::size_t k = 0; k < r.rows(); ++k) {
    sum_.y[k] = r.y[k];
    sum_.usx[k] += r.usx[k];
    sum_.usy[k] += r.usy[k];
    sum_.phi[k] += r.phi[k];
    sum_.p[k] += r.p[k];
    sum_.grad_ratio[k] += r.grad_ratio[k];
    sum_.p_sd[k] += r.p_sd[k];
    sum_.div_rms[k] += r.div_rms[k] * r.div_rms[k];  // (the window's rms: mean of squares)
    sum_sq_[k] += r.usx[k] * r.usx[k];
  }
  ++count_;
  if (t + 1e-12 * std::max(1.0, std::abs(t)) < t_end_) return false;
  const double n = static_cast<double>(count_);
  mean_ = sum_;
  rms_.resize(r.rows());
  for (std::size_t k = 0; k < r.rows(); ++k) {
    mean_.usx[k] /= n;
    mean_.usy[k] /= n;
    mean_.phi[k] /= n;
    mean_.p[k] /= n;
    mean_.grad_ratio[k] /= n;
    mean_.p_sd[k] /= n;
    mean_.div_rms[k] = std::sqrt(mean_.div_rms[k] / n);
    rms_[k] = std::sqrt(sum_sq_[k] / n);
  }
  t_mid_ = sum_t_ / n;
  last_count_ = count_;
  count_ = 0;
  const double eps = 1e-12 * std::max(1.0, std::abs(t));
  if (t_end_ <= t + eps) t_end_ += std::ceil((t + eps - t_end_) / window_ + 1e-9) * window_;
  return true;
}

}  // namespace liquefy
