// The fluid grid's free surface and wall rules (liquefy/fluid_grid.hpp, docs/model.md section 3)
// against closed forms, at the settings users run (grid spacing 2 mean diameters):
//   - a packed column under a steady upward flux, its surface at 8 positions across one cell:
//     the base pressure is Darcy's over the packed thickness;
//   - a contact-free suspension with a free surface: the fluid force holds every row, the top
//     and the wall rows included, at the Darcy speed;
//   - Terzaghi consolidation with the drained boundary at the bed surface inside a cell;
//   - the gradient exact for a linear P' at the wall and at the surface.
// The legacy rules (surface = cell-average, wall = mirror) are run beside the default and their
// errors printed: the reason for the new rules.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "liquefy/fluid_grid.hpp"
#include "liquefy/pressure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/roles.hpp"
#include "liquefy/simulation.hpp"
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;

namespace {

constexpr double kD = 0.01, kEta = 1e-3, kBeta = 4.5e-10, kRhoS = 2640, kRhoF = 1000, kG = 9.81;
constexpr double kA = kD / 4;       // the lattice's row pitch
constexpr double kWidth = 0.24;     // 12 columns of 2 d
constexpr double kLevel = 0.14;     // 7 rows of 2 d: the grid is exactly 2 mean diameters
const double kPhiLattice = 1 - M_PI / 6;  // solid pi/6 d^3 per (d/4)(4 d)(d)

// N rows of grains of diameter d, rows d/4 apart, each row's grains 4 d apart and the rows
// offset by d, 3d, 0, 2d in turn (nearest neighbours 1.03 d apart: no two grains overlap).
// With dx = dy = 2 d the cloud-in-cell deposit is exactly uniform inside (each offset's rows are
// 1/2 cell apart), so the bed is homogeneous at phi = 1 - pi/6 from y = 0 to H = N d/4: the
// packed thickness is known without the grid.
World lattice(int rows, double vy = 0) {
  World w;
  w.width = kWidth;
  w.gravity = -kG;
  const double off[4] = {kD, 3 * kD, 0, 2 * kD};
  for (int k = 0; k < rows; ++k)
    for (int m = 0; m < 6; ++m) {
      const auto i = w.add_grain(GrainKind::Free, off[k % 4] + 4 * kD * m, kA / 2 + kA * k, kD / 2, kRhoS);
      w.vy[i] = vy;
    }
  return w;
}

std::unique_ptr<PermeabilityLaw> kozeny_carman() {
  return make<PermeabilityLaw>("kozeny-carman", {{"kappa0", "6.1e-11"}, {"r_ref", "0.005"}});
}

std::vector<double> kappa_of(const FluidGrid& g, const PermeabilityLaw& law) {
  std::vector<double> k(g.size());
  law.evaluate(g.model_phi().data(), g.r2().data(), k.data(), g.size());
  return k;
}

struct Rules {
  SurfaceRule surface;
  WallRule wall;
  const char* name;
};
const Rules kBed{SurfaceRule::Bed, WallRule::Linear, "bed + linear wall"};
const Rules kLegacy{SurfaceRule::CellAverage, WallRule::Mirror, "cell-average + mirror wall"};

}  // namespace

TEST_CASE("bed surface: a packed column under a steady upward flux, its surface at 8 positions "
          "across a cell: base pressure = Darcy over the packed thickness within 2 %",
          "[fluid][surface][physics]") {
  // The flux q enters through row 0 (the source -q/dy there) and leaves at the surface; P' is
  // linear, q eta (H - y) / kappa, and the base pressure (row 0's value extrapolated to the wall
  // with the row's gradient) is q eta H / kappa. 2 %: the bed rule is exact for this column up
  // to the lattice's row 0, whose columns alternate by +-5 % in solid (measured error below
  // 0.2 %); the legacy rule puts P' = 0 at the level and gives the surface cell the average
  // porosity of packing and water.
  const auto law = kozeny_carman();
  const double q = 1e-4;
  const double kappa = law->at(kPhiLattice, kD * kD / 4);
  std::ostringstream report;
  double worst_bed = 0, worst_legacy = 0;
  for (int rows = 40; rows < 48; ++rows) {  // H = 0.1 ... 0.1175 m: across row 5 [0.10, 0.12]
    const double H = kA * rows;
    World w = lattice(rows);
    for (const Rules& r : {kBed, kLegacy}) {
      FluidGrid g(w.width, kLevel, 2 * kD, kD);
      REQUIRE(g.dy() == Approx(2 * kD).epsilon(1e-12));
      g.set_rules(r.surface, r.wall);
      g.deposit(w);
      if (r.surface == SurfaceRule::Bed) {
        // the packed porosity exactly, the surface on the mean; each column's within the
        // lattice's own roughness (its top rows alternate between even and odd columns)
        CHECK(g.bed_porosity() == Approx(kPhiLattice).epsilon(1e-9));
        double mean = 0;
        for (std::size_t ix = 0; ix < g.nx(); ++ix) {
          mean += g.surface_height(ix) / static_cast<double>(g.nx());
          CHECK(std::abs(g.surface_height(ix) - H) <= kA);
        }
        CHECK(mean == Approx(H).epsilon(1e-9));
      }
      std::vector<double> S(g.size(), 0.0), gx, gy;
      for (std::size_t ix = 0; ix < g.nx(); ++ix) S[g.index(ix, 0)] = -q / g.dy();
      DrainedPressure d(g, kEta, 0.0);
      d.set_permeability(kappa_of(g, *law));
      d.solve(S);
      g.gradient(d.pressure(), gx, gy);
      double base = 0;
      for (std::size_t ix = 0; ix < g.nx(); ++ix)
        base += d.pressure()[g.index(ix, 0)] - gy[g.index(ix, 0)] * g.dy() / 2;
      base /= static_cast<double>(g.nx());
      const double exact = q * kEta * H / kappa, err = base / exact - 1;
      report << "H = " << H << " m (" << (H - 0.1) / 0.02 << " of the cell), " << r.name << ": base "
             << base << " Pa, Darcy " << exact << " Pa, error " << 100 * err << " %\n";
      (r.surface == SurfaceRule::Bed ? worst_bed : worst_legacy) =
          std::max(r.surface == SurfaceRule::Bed ? worst_bed : worst_legacy, std::abs(err));
      if (r.surface == SurfaceRule::Bed) CHECK(std::abs(err) < 0.02);
    }
  }
  INFO(report.str() << "largest error: bed " << 100 * worst_bed << " %, legacy " << 100 * worst_legacy << " %");
  CHECK(worst_bed < 0.02);
  CHECK(worst_legacy > 5 * worst_bed);  // (the test tells the rules apart)
  WARN("packed column, largest base-pressure error over 8 surface positions: bed rule "
       << 100 * worst_bed << " %, legacy cell-average rule " << 100 * worst_legacy << " %");
}

TEST_CASE("bed surface: a contact-free suspension with a free surface is held at the Darcy speed "
          "in every row, the top and wall rows included, within 5 %", "[fluid][surface][physics]") {
  // Every grain falls at u: the solid flux into the wall is the only source (row 0), the fluid it
  // displaces rises through the layer, and P' = eta u (H - y) / kappa. The fluid force per grain,
  // -grad P' V / (1 - phi), is linear in u, so the speed at which it carries a grain's buoyant
  // weight, (rho_s - rho_f) g V, is the settling speed the model gives that row; Darcy:
  // (kappa / eta)(1 - phi)(rho_s - rho_f) g. 5 %: the bound; the bed rule is exact here
  // (the lattice's row 0 aside: measured below 0.5 %).
  const auto law = kozeny_carman();
  const double kappa = law->at(kPhiLattice, kD * kD / 4);
  const double darcy = kappa / kEta * (1 - kPhiLattice) * (kRhoS - kRhoF) * kG;
  const double u = 1e-3;  // trial speed
  std::ostringstream report;
  double worst[2] = {0, 0};
  for (int rows : {42, 45}) {  // the surface a quarter and 5/8 into row 5
    World w = lattice(rows, -u);
    for (const Rules& r : {kBed, kLegacy}) {
      FluidGrid g(w.width, kLevel, 2 * kD, kD);
      g.set_rules(r.surface, r.wall);
      g.deposit(w);
      std::vector<double> div, gx, gy;
      g.divergence(div);
      DrainedPressure d(g, kEta, 0.0);
      d.set_permeability(kappa_of(g, *law));
      d.solve(div);
      g.gradient(d.pressure(), gx, gy);
      g.apply_forces(w, gx, gy);
      // the grains by the grid row their centre is in
      std::vector<double> f(g.ny(), 0.0);
      std::vector<int> n(g.ny(), 0);
      for (std::size_t i = 0; i < w.size(); ++i) {
        const auto j = static_cast<std::size_t>(w.y[i] / g.dy());
        f[j] += w.fy_ext[i];
        ++n[j];
      }
      const double weight = (kRhoS - kRhoF) * kG * sphere_volume(kD / 2);
      const int k = r.surface == SurfaceRule::Bed ? 0 : 1;
      for (std::size_t j = 0; j < g.ny(); ++j) {
        if (n[j] == 0) continue;
        const double speed = u * weight / (f[j] / n[j]);
        const double err = speed / darcy - 1;
        worst[k] = std::max(worst[k], std::abs(err));
        report << rows << " rows, " << r.name << ", grid row " << j << ": " << speed << " m/s ("
               << 100 * err << " %)\n";
        if (k == 0) CHECK(std::abs(err) < 0.05);
      }
    }
  }
  INFO(report.str() << "Darcy " << darcy << " m/s");
  CHECK(worst[0] < 0.05);
  CHECK(worst[1] > 0.3);  // the legacy wall row falls at twice the speed (half the gradient)
  WARN("suspension, largest settling-speed error over the rows: bed rule " << 100 * worst[0]
       << " %, legacy rules " << 100 * worst[1] << " %");
}

TEST_CASE("bed surface: Terzaghi consolidation drained at the bed surface inside a cell",
          "[fluid][surface][physics]") {
  // A bed of height H = 0.105 m (a quarter into a 2 cm cell, 1.75 cells below the level), P0 at
  // t = 0, dpp's diffusion (CVODE, the run's storage and operator): P' follows Terzaghi's series
  // with the drained boundary at H and c = kappa / (eta phi beta). Five cells over the bed (the
  // scene's grid): finite volumes with the surface on a cell face give 2.6 %, 1.4 % and 0.6 % of
  // P0 at t = 0.05, 0.1, 0.3 H^2/c (a 1D model of the same scheme, docs/model.md), so the bound
  // is 3 % from t = 0.05 and 1.5 % from 0.1 on; the legacy rule drains at the level (0.14 m),
  // 33 % too far.
  const auto law = kozeny_carman();
  const double kappa = law->at(kPhiLattice, kD * kD / 4);
  const double H = kA * 42, P0 = 1000, c = kappa / (kEta * kPhiLattice * kBeta);
  auto terzaghi = [&](double y, double t) {
    double p = 0;
    for (int m = 0; m < 400; ++m) {
      const double M = M_PI * (2 * m + 1) / 2;
      p += 2 * P0 / M * std::sin(M * (H - y) / H) * std::exp(-M * M * c * t / (H * H));
    }
    return p;
  };
  World w = lattice(42);
  std::ostringstream report;
  double worst[2] = {0, 0};
  for (const Rules& r : {kBed, kLegacy}) {
    FluidGrid g(w.width, kLevel, 2 * kD, kD);
    g.set_rules(r.surface, r.wall);
    g.deposit(w);
    PressureDiffusion s(g, kBeta, kEta, 1e-8, 1e-9 * P0, 1000000);
    s.set_coefficients(g.model_phi(), kappa_of(g, *law));
    std::vector<double> p0(g.size(), 0.0);
    for (std::size_t k = 0; k < g.size(); ++k)
      if (g.role(k) != CellRole::Clear && g.yc(k / g.nx()) < H) p0[k] = P0;
    s.set_pressure(p0);
    s.set_source(std::vector<double>(g.size(), 0.0));
    double t0 = 0;
    for (double f : {0.05, 0.1, 0.3, 1.0}) {
      const double t = f * H * H / c;
      s.advance(t0, t);
      t0 = t;
      double e = 0;
      for (std::size_t iy = 0; g.yc(iy) < H - g.dy() / 2; ++iy) {  // the rows whose centre is in the bed
        double mean = 0;
        for (std::size_t ix = 0; ix < g.nx(); ++ix) mean += s.pressure()[g.index(ix, iy)];
        mean /= static_cast<double>(g.nx());
        e = std::max(e, std::abs(mean - terzaghi(g.yc(iy), t)) / P0);
      }
      const int k = r.surface == SurfaceRule::Bed ? 0 : 1;
      worst[k] = std::max(worst[k], e);
      if (k == 0) CHECK(e < (f < 0.1 ? 0.03 : 0.015));
      report << r.name << ", t = " << f << " H^2/c: largest error " << 100 * e << " % of P0\n";
    }
  }
  INFO(report.str());
  CHECK(worst[0] < 0.03);
  CHECK(worst[1] > 2 * worst[0]);
  WARN("Terzaghi drained at the bed surface, largest error: bed rule " << 100 * worst[0]
       << " % of P0, legacy rule " << 100 * worst[1] << " %");
}

TEST_CASE("bed surface and wall: the gradient is exact for a linear P' in every bed row",
          "[fluid][surface]") {
  // P' = G (H - y) in the bed, 0 above it: the top cell's ghost at the surface, the interior's
  // central differences and the wall row's one-sided second-order difference all give -G
  // (round-off); clear cells carry the bed's gradient; the mirror wall halves row 0's.
  const int rows = 45;
  const double G = 5000;
  World w = lattice(rows);
  FluidGrid g(w.width, kLevel, 2 * kD, kD);
  g.set_rules(SurfaceRule::Bed, WallRule::Linear);
  g.deposit(w);
  std::vector<double> p(g.size()), gx, gy;
  for (std::size_t k = 0; k < g.size(); ++k)  // (to each column's own surface)
    p[k] = g.role(k) == CellRole::Clear ? 0.0 : G * (g.surface_height(k % g.nx()) - g.yc(k / g.nx()));
  g.gradient(p, gx, gy);
  for (std::size_t k = 0; k < g.size(); ++k) {
    INFO("cell " << k << " (row " << k / g.nx() << ", role " << static_cast<int>(g.role(k)) << ")");
    CHECK(gy[k] == Approx(-G).epsilon(1e-10));
    CHECK(std::abs(gx[k]) < 1e-9 * G);
  }
  g.set_rules(SurfaceRule::Bed, WallRule::Mirror);
  g.gradient(p, gx, gy);
  CHECK(gy[g.index(0, 0)] == Approx(-0.5 * G).epsilon(1e-10));
  // the roles: bulk below the top cell, which lies at least half a cell below the surface
  g.set_rules(SurfaceRule::Bed, WallRule::Linear);
  for (std::size_t ix = 0; ix < g.nx(); ++ix) {
    CHECK(g.top_row(ix) == 4);  // H = 0.1125 (+- the lattice's roughness): row 5's centre (0.11) is less than dy/4 below
    CHECK(g.top_distance(ix) == Approx(g.surface_height(ix) - g.yc(4)).epsilon(1e-9));
    CHECK(g.role(g.index(ix, 3)) == CellRole::Bulk);
    CHECK(g.role(g.index(ix, 5)) == CellRole::Clear);
  }
}

TEST_CASE("compaction rates: every measure beside Eq. 21 at its own height, nominal and self-consistent",
          "[diagnostic][surface]") {
  // The small test layer under dpp for 20 ms, the rates fitted over [0, 0.02] s: the summary's
  // Eq. 21 figures are the closed forms at each measure's height and initial porosity, with u_sy
  // from the law's kappa0 at phi0 = 0.434 (nominal) and from kappa(phi0, <r^2>) at the run's phi0
  // (self-consistent); each ratio is its rate over its figure. Tolerance: round-off.
  std::string dir = temp_dir("rates");
  std::string f = dir + "/s.ini";
  write_file(f, "extends = " + std::string(LIQUEFY_SOURCE_DIR) + "/tests/data/small-layer.ini\n" +
                    "[run]\nduration = 0.02\n[fluid]\nplugin = dpp\n[permeability]\nplugin = kozeny-carman\n"
                    "[diagnostic.compaction]\nrate_window = 0, 0.02\n");
  RunRequest req;
  req.scenario = f;
  req.out = dir + "/out";
  req.quiet = true;
  Summary s = run_scenario(req, registry());
  auto num = [&](const std::string& k) {
    auto v = s.get(k);
    INFO(k);
    REQUIRE(v);
    return std::get<double>(*v);
  };
  const double g = 9.81, rho_s = 2640, rho_f = 1000, eta = 1e-3;
  const double phi0 = num("compaction.phi0");
  const double u_nom = num("compaction.rates.u_sy_nominal_m_per_s"), u_self = num("compaction.rates.u_sy_self_m_per_s");
  CHECK(u_nom == Approx(num("compaction.rates.kappa_nominal_m2") / eta * (1 - 0.434) * (rho_s - rho_f) * g).epsilon(1e-12));
  CHECK(u_self == Approx(num("compaction.rates.kappa_self_m2") / eta * (1 - phi0) * (rho_s - rho_f) * g).epsilon(1e-12));
  for (const char* m : {"layer", "sublayer", "half", "bulk"}) {
    const std::string k = std::string("compaction.rates.") + m + ".";
    const double H = num(k + "height_m"), p0 = num(k + "phi0"), rate = num(k + "rate_per_s");
    CHECK(H > 0);
    CHECK(num(k + "eq21_self_per_s") == Approx(-u_self * (1 - p0) / H).epsilon(1e-12));
    CHECK(num(k + "eq21_nominal_per_s") == Approx(-u_nom * (1 - 0.434) / H).epsilon(1e-12));
    CHECK(num(k + "ratio_self") == Approx(rate / num(k + "eq21_self_per_s")).epsilon(1e-12));
  }
  CHECK(num("compaction.rates.sublayer.height_m") == Approx(num("compaction.height0_m") - 4 * 0.01).margin(2e-3));
  CHECK(num("compaction.rates.half.height_m") == Approx(0.5 * num("compaction.height0_m")).epsilon(1e-12));
  CHECK(std::isfinite(num("compaction.rates.surface.rate_m_per_s")));
  // the sublayer's porosity in compaction.csv: the slab [0, H] at t = 0 is the summary's phi0
  Csv c = read_csv(dir + "/out/compaction.csv");
  REQUIRE(c.rows.size() > 3);
  CHECK(c.rows[0][c.col("phi_sub")] == Approx(num("compaction.rates.sublayer.phi0")).epsilon(1e-8));
}

namespace {
// The paper's rough base in miniature: 24 touching grains of radii 0.42-0.55 d (polydisperse, as
// the packings' wall), centred on y = 0 from x = offset, all moving at vx = u.
void add_rough_wall(World& w, double offset, double u) {
  std::vector<double> r(24);
  double sum = 0;
  for (std::size_t m = 0; m < r.size(); ++m) {
    const double f = std::fmod(0.618034 * static_cast<double>(m), 1.0);
    r[m] = kD / 2 * (0.85 + 0.25 * f);
    sum += 2 * r[m];
  }
  double x = offset;
  for (std::size_t m = 0; m < r.size(); ++m) {
    x += r[m] * kWidth / sum;
    const auto i = w.add_grain(GrainKind::Wall, std::fmod(x, kWidth), 0.0, r[m], kRhoS);
    w.vx[i] = u;
    x += r[m] * kWidth / sum;
  }
}
}  // namespace

TEST_CASE("wall velocity: a rough wall sliding under a bed at rest is no strain of the solid; "
          "with the wall's grains in u_s the deposit makes one, excluded it is zero",
          "[fluid][surface][wall]") {
  // The paper's base: polydisperse grains glued at y = 0, touching, moving with the drive at U (A omega = 0.103 m/s at A = 0.431 cm, Gamma = 0.25); above it the lattice bed at
  // rest (the liquefied bed does not follow the wall). The solid's strain rate is zero (each
  // part moves rigidly); the wall's grains slide past the fixed cells, so each row-0 cell's
  // share of them changes with the offset. include (the legacy deposit) blends the wall's
  // velocity into u_s by that share: div u_s ~ U d(share)/dx, against Eq. 21's compaction rate
  // of ~1.2e-3 1/s on the paper layer. exclude: exactly zero. phi is the same either way.
  // (A bed moving with the wall, below: uniform u_s, zero in both.)
  constexpr double kU = 0.103;
  double worst_include = 0;
  for (int k = 0; k < 8; ++k) {  // the wall's offset across one grain pitch
    World w = lattice(24);
    const double offset = kD * k / 8.0;
    add_rough_wall(w, offset, kU);
    std::vector<double> phi[2], div[2];
    std::size_t nx = 0;
    for (int mode = 0; mode < 2; ++mode) {
      FluidGrid g(kWidth, kLevel, 2 * kD, kD);
      nx = g.nx();
      g.set_rules(SurfaceRule::Bed, WallRule::Linear);
      g.set_wall_velocity(mode == 0 ? WallVelocity::Include : WallVelocity::Exclude);
      g.deposit(w);
      g.divergence(div[mode]);
      phi[mode] = g.phi();
    }
    CHECK(phi[0] == phi[1]);
    for (double d : div[1]) CHECK(d == 0.0);
    double rms = 0;
    for (std::size_t ix = 0; ix < nx; ++ix) rms += div[0][ix] * div[0][ix];  // row 0
    rms = std::sqrt(rms / static_cast<double>(nx));
    worst_include = std::max(worst_include, rms);
  }
  // measured: include's row 0 carries an rms div u_s of 0.043 1/s on this uniform bed, 35 times
  // Eq. 21's rate (a random packing's row 0, whose free volume varies across x too, more)
  WARN("wall grains in u_s (include): row 0's rms div u_s up to " << worst_include << " 1/s at U = " << kU
                                                                  << " m/s; exclude: 0");
  CHECK(worst_include > 10 * 1.2e-3);

  // A bed moving with the wall (no slip): uniform u_s, no divergence in either mode
  World w = lattice(24, 0.0);
  for (std::size_t i = 0; i < w.size(); ++i) w.vx[i] = kU;
  add_rough_wall(w, 0.3 * kD, kU);
  for (auto mode : {WallVelocity::Include, WallVelocity::Exclude}) {
    FluidGrid g(kWidth, kLevel, 2 * kD, kD);
    g.set_rules(SurfaceRule::Bed, WallRule::Linear);
    g.set_wall_velocity(mode);
    g.deposit(w);
    std::vector<double> div;
    g.divergence(div);
    for (double d : div) CHECK(d == Approx(0.0).margin(1e-12));
  }
}
