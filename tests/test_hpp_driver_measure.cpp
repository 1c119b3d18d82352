// hpp buoyancy, the sinusoid driver and the layer porosity against closed forms.
#include <catch2/catch.hpp>
#include <cmath>

#include "liquefy/measure.hpp"
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;

TEST_CASE("hpp: buoyancy is rho_f g V_imm, spherical caps at the level", "[fluid][physics]") {
  World w;
  w.width = 1.0;
  const double r = 0.005;
  auto deep = w.add_grain(GrainKind::Free, 0.1, 0.1, r, 2640);
  auto half = w.add_grain(GrainKind::Free, 0.3, 0.2, r, 2640);
  auto dry = w.add_grain(GrainKind::Free, 0.5, 0.3, r, 2640);
  auto quarter = w.add_grain(GrainKind::Free, 0.7, 0.2 + r / 2, r, 2640);  // submerged height r/2
  auto fluid = make<FluidModel>("hpp", {{"level", "0.2"}, {"rho_f", "1000"}});
  fluid->setup(w, nullptr);
  fluid->update(w, 0, 0);
  const double V = sphere_volume(r), g = 9.81;
  CHECK(w.fy_ext[deep] == Approx(1000 * g * V).epsilon(1e-12));
  CHECK(w.fy_ext[half] == Approx(0.5 * 1000 * g * V).epsilon(1e-12));
  CHECK(w.fy_ext[dry] == 0.0);
  const double h = r / 2, cap = M_PI * h * h * (3 * r - h) / 3;  // = 5/32 V
  CHECK(w.fy_ext[quarter] == Approx(1000 * g * cap).epsilon(1e-12));
  CHECK(cap / V == Approx(5.0 / 32.0));
}

TEST_CASE("hpp: a grain resting on the wall carries its buoyant weight", "[fluid][physics]") {
  DemRig rig("linear-spring-dashpot", {});
  World& w = rig.w;
  w.width = 100;
  w.add_grain(GrainKind::Wall, 50, -10, 10, 2640);
  auto i = w.add_grain(GrainKind::Free, 50, 0.005, 0.005, 2640);
  auto fluid = make<FluidModel>("hpp", {});
  fluid->setup(w, nullptr);  // level: the grain's top, fully immersed
  fluid->update(w, 0, 0);
  rig.dt = 2e-7;
  rig.setup();
  w.viscous_damping = 500;
  for (int k = 0; k < 50000; ++k) rig.step();
  double fn = 0;
  for (const auto& b : rig.solid->contacts())
    for (std::size_t c = 0; c < b.n; ++c) fn += b.fn[c];
  (void)i;
  const double V = sphere_volume(0.005);
  CHECK(fn == Approx((2640 - 1000) * V * 9.81).epsilon(1e-4));
}

TEST_CASE("sinusoid: Gamma gives omega = sqrt(Gamma g / A), walls follow A sin(omega t)",
          "[driver]") {
  auto d = make<Driver>("sinusoid", {{"amplitude", "4.31e-4"}, {"gamma", "0.25"}});
  auto info = d->info();
  CHECK(info.omega == Approx(std::sqrt(0.25 * 9.81 / 4.31e-4)));
  CHECK(info.gamma == Approx(0.25));
  World w;
  w.width = 1;
  auto wall = w.add_grain(GrainKind::Wall, 0.3, 0.0, 0.005, 2640);
  auto grain = w.add_grain(GrainKind::Free, 0.3, 0.01, 0.005, 2640);
  d->setup(w);
  const double t = 0.0123;
  d->apply(w, t);
  CHECK(w.x[wall] == Approx(0.3 + 4.31e-4 * std::sin(info.omega * t)));
  CHECK(w.vx[wall] == Approx(4.31e-4 * info.omega * std::cos(info.omega * t)));
  CHECK(w.x[grain] == 0.3);  // free grains untouched
  // The solid reorders the grains at list rebuilds (and a run may add some): the walls followed
  // are still the wall grains, wherever they went.
  for (int k = 0; k < 6; ++k) {
    w.add_grain(GrainKind::Wall, 0.1 * k, 0.0, 0.005, 2640);
    w.add_grain(GrainKind::Free, 0.1 * k, 0.02, 0.005, 2640);
  }
  d->apply(w, t);  // (14 grains now: found again)
  for (std::size_t i = 0; i < w.size(); ++i)
    CHECK(w.x[i] == (w.kind[i] == GrainKind::Wall ? Approx(w.x_ref[i] + 4.31e-4 * std::sin(info.omega * t))
                                                  : Approx(w.x_ref[i])));
  const std::vector<std::uint32_t> perm = {13, 2, 0, 7, 1, 12, 4, 9, 3, 11, 5, 8, 10, 6};
  const double X = 4.31e-4 * std::sin(info.omega * 2 * t);
  for (const auto& order : {perm, std::vector<std::uint32_t>{1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10, 13, 12}}) {
    w.permute(order);
    for (std::size_t i = 0; i < w.size(); ++i) w.x[i] = w.x_ref[i] - 1.0;  // marks what apply moves
    d->apply(w, 2 * t);
    for (std::size_t i = 0; i < w.size(); ++i) {
      INFO("grain " << w.id[i]);
      if (w.kind[i] == GrainKind::Wall)
        CHECK(w.x[i] == Approx(w.x_ref[i] + X));
      else
        CHECK(w.x[i] == w.x_ref[i] - 1.0);
    }
  }
  auto f = make<Driver>("sinusoid", {{"amplitude", "4.31e-4"}, {"frequency", "12"}});
  CHECK(f->info().gamma == Approx(4.31e-4 * std::pow(2 * M_PI * 12, 2) / 9.81));
}

TEST_CASE("layer porosity of a square lattice is 1 - pi/6", "[measure]") {
  // Equal spheres on a square lattice of spacing 2r over a row of wall grains: every
  // 2r x 2r x 2r cell holds one sphere volume, so phi = 1 - pi/6 (the slab starts at the wall
  // centre line and ends at the top row's tops; the wall's upper halves fill the half row).
  World w;
  const double r = 0.005;
  const int ncol = 40, rows = 12;
  w.width = ncol * 2 * r;
  for (int c = 0; c < ncol; ++c) w.add_grain(GrainKind::Wall, (2 * c + 1) * r, 0.0, r, 2640);
  for (int k = 1; k <= rows; ++k)
    for (int c = 0; c < ncol; ++c) w.add_grain(GrainKind::Free, (2 * c + 1) * r, 2 * k * r, r, 2640);
  auto m = measure_layer(w, 4 * r);
  CHECK(m.height == Approx((2 * rows + 1) * r).epsilon(1e-12));
  CHECK(m.porosity == Approx(1 - M_PI / 6).epsilon(1e-12));
  CHECK(m.bulk_porosity == Approx(1 - M_PI / 6).epsilon(1e-12));  // whole rows by symmetry
  CHECK(m.mean_diameter == Approx(2 * r));
  CHECK(sphere_slab_volume(0, r, -1, 1) == Approx(sphere_volume(r)));
  CHECK(sphere_slab_volume(0, r, 0, 1) == Approx(0.5 * sphere_volume(r)));
}
