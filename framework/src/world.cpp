#include "liquefy/world.hpp"

#include <cmath>
#include <string>

#include "liquefy/contact_batch.hpp"
#include "liquefy/error.hpp"

namespace liquefy {

std::size_t World::count(GrainKind k) const {
  std::size_t n = 0;
  for (auto g : kind) n += g == k;
  return n;
}

std::size_t World::add_grain(GrainKind k, double x0, double y0, double radius, double rho) {
  if (!(radius > 0) || !std::isfinite(radius))
    throw Error("grain radius must be > 0, got " + std::to_string(radius) + " m");
  if (!(rho > 0)) throw Error("grain density must be > 0, got " + std::to_string(rho));
  const double mass = sphere_volume(radius) * rho;
  const double inertia = 0.4 * mass * radius * radius;
  const bool wall = k == GrainKind::Wall;
  x.push_back(x0); y.push_back(y0); vx.push_back(0); vy.push_back(0);
  theta.push_back(0); omega.push_back(0); r.push_back(radius);
  m.push_back(mass); inv_m.push_back(wall ? 0.0 : 1.0 / mass);
  inv_I.push_back(wall ? 0.0 : 1.0 / inertia);
  fx.push_back(0); fy.push_back(0); tq.push_back(0); fx_ext.push_back(0); fy_ext.push_back(0);
  x_ref.push_back(x0); y_ref.push_back(y0);
  kind.push_back(k);
  id.push_back(static_cast<std::int64_t>(id.size()));
  return x.size() - 1;
}

void World::permute(const std::vector<std::uint32_t>& perm) {
  const std::size_t n = size();
  if (perm.size() != n) throw Error("internal: permutation of wrong size");
  std::vector<double> tmp(n);
  for_each_array([&](std::vector<double>& a) {
    for (std::size_t i = 0; i < n; ++i) tmp[i] = a[perm[i]];
    a.swap(tmp);
  });
  std::vector<GrainKind> k2(n);
  std::vector<std::int64_t> id2(n);
  for (std::size_t i = 0; i < n; ++i) {
    k2[i] = kind[perm[i]];
    id2[i] = id[perm[i]];
  }
  kind.swap(k2);
  id.swap(id2);
}

void World::validate() const {
  const std::size_t n = size();
  bool ok = kind.size() == n && id.size() == n;
  for_each_array([&](const std::vector<double>& a) { ok = ok && a.size() == n; });
  if (!ok) throw Error("internal: world arrays disagree in length");
  if (!(width > 0)) throw Error("world width must be > 0");
  for (std::size_t i = 0; i < n; ++i) {
    if (!(r[i] > 0)) throw Error("grain " + std::to_string(id[i]) + " has radius <= 0");
    if (!std::isfinite(x[i]) || !std::isfinite(y[i]))
      throw Error("grain " + std::to_string(id[i]) + " has a non-finite position");
  }
}

void ContactBatch::ensure_capacity(std::size_t cap, ContactNeeds needs) {
  if (i.size() < cap) {
    for (auto* v : {&i, &j, &pair}) v->resize(cap);
    for (auto* v : {&nx, &ny, &overlap, &vn, &vt, &m_eff, &r_eff, &fn, &ft}) v->resize(cap);
  }
  if (needs.angular && radius_i.size() < cap)
    for (auto* v : {&radius_i, &radius_j, &omega_i, &omega_j, &inv_inertia_i, &inv_inertia_j})
      v->resize(cap);
  if (needs.torque && torque_i.size() < cap)
    for (auto* v : {&torque_i, &torque_j}) v->resize(cap);
}

}  // namespace liquefy
