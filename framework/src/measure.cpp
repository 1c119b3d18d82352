#include "liquefy/measure.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "liquefy/error.hpp"

namespace liquefy {

double sphere_slab_volume(double yc, double r, double a, double b) {
  const double u1 = std::clamp(a - yc, -r, r), u2 = std::clamp(b - yc, -r, r);
  auto F = [r](double u) { return M_PI * (r * r * u - u * u * u / 3.0); };
  return std::max(0.0, F(u2) - F(u1));
}

LayerMeasure measure_layer(const World& w, double column_width, double base) {
  LayerMeasure m;
  const double L = w.width;
  const std::size_t ncol =
      std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(L / column_width)));
  std::vector<double> top(ncol, -std::numeric_limits<double>::infinity());
  double dsum = 0;
  std::size_t nfree = 0;
  for (std::size_t i = 0; i < w.size(); ++i) {
    if (w.kind[i] != GrainKind::Free) continue;
    double xs = std::fmod(w.x[i], L);
    if (xs < 0) xs += L;
    auto c = std::min(ncol - 1, static_cast<std::size_t>(xs / L * static_cast<double>(ncol)));
    top[c] = std::max(top[c], w.y[i] + w.r[i]);
    dsum += 2 * w.r[i];
    ++nfree;
  }
  if (nfree == 0) throw Error("layer measurement: no free grains");
  double hsum = 0;
  std::size_t filled = 0;
  for (double t : top)
    if (std::isfinite(t)) {
      hsum += t;
      ++filled;
    }
  const double H = hsum / static_cast<double>(filled);
  m.height = H - base;
  m.mean_diameter = dsum / static_cast<double>(nfree);
  for (std::size_t i = 0; i < w.size(); ++i) m.solid_volume += sphere_slab_volume(w.y[i], w.r[i], base, H);
  m.porosity = 1.0 - m.solid_volume / (L * m.height * m.mean_diameter);
  const double d = m.mean_diameter, a = base + d, b = H - 2 * d;
  if (b > a) {
    double vb = 0;
    for (std::size_t i = 0; i < w.size(); ++i) vb += sphere_slab_volume(w.y[i], w.r[i], a, b);
    m.bulk_porosity = 1.0 - vb / (L * (b - a) * d);
  } else {
    m.bulk_porosity = m.porosity;
  }
  return m;
}

}  // namespace liquefy
