// packing-file — loads a saved packing: liquefy's own 9-column files (written by
// [run] save_packing) or the 4-column "type x y radius" tables of ../shared/peers/lammps.
// Parameters: file (relative to the scenario file), density [kg/m^3], width [m] (unset: from
// the file's header).
#include <algorithm>
#include <cstdint>
#include <map>
#include <mutex>
#include <set>
#include <cmath>
#include <vector>

#include "liquefy/error.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

constexpr double kMaxSpeed = 1e4;  // [m/s]: faster than sound in any grain material

class PackingFile final : public Initializer {
 public:
  explicit PackingFile(const Params& p) : density_(p.real("density")) {
    std::filesystem::path f = p.path("file");
    p.require(!f.empty(), "file", "give the packing file to load");
    if (!std::filesystem::exists(f)) p.fail("file", "packing file not found (looked for " + f.string() + ")");
    if (std::filesystem::is_directory(f)) p.fail("file", f.string() + " is a folder, not a packing file");
    packing_ = read_packing(f);  // errors name the file and line
    width_ = p.optional_real("width").value_or(packing_.width);
    p.require(width_ > 0, "width", "the file has no '# width' header; give the periodic width");
    file_ = f;
    fingerprint_ = fingerprint();
    check_layer(p, f.string());
  }

  // The packing's grains and width as one number (FNV-1a over their bytes): the checks and the
  // estimate below, the same for every cell of a matrix on one packing, run once per process.
  std::uint64_t fingerprint() const {
    std::uint64_t h = 1469598103934665603ull;
    auto mix = [&](const void* data, std::size_t n) {
      const auto* b = static_cast<const unsigned char*>(data);
      for (std::size_t k = 0; k < n; ++k) h = (h ^ b[k]) * 1099511628211ull;
    };
    mix(&width_, sizeof width_);
    mix(&density_, sizeof density_);
    for (const auto& g : packing_.rows) {
      mix(&g.kind, sizeof g.kind);
      mix(&g.x, sizeof g.x);
      mix(&g.y, sizeof g.y);
      mix(&g.r, sizeof g.r);
    }
    return h;
  }
  static std::mutex& cache_mutex() {
    static std::mutex m;
    return m;
  }

  // Refused before anything is allocated: values no packing holds (a grain 1e6 m away makes
  // a neighbour grid of terabytes; omega = 1e308 overflows at the first step).
  void check_layer(const Params& p, const std::string& f) const {
    double dmax = 0, ylo = 1e300, yhi = -1e300;
    for (const auto& g : packing_.rows) {
      dmax = std::max(dmax, 2 * g.r);
      ylo = std::min(ylo, g.y);
      yhi = std::max(yhi, g.y);
    }
    double xlo = 1e300, xhi = -1e300;
    for (const auto& g : packing_.rows) {
      xlo = std::min(xlo, g.x - g.r);
      xhi = std::max(xhi, g.x + g.r);
    }
    if (!(width_ <= 100 * (xhi - xlo)))  // a periodic cell of width / d cells: memory
      p.fail("width", "the grains span " + std::to_string(xhi - xlo) + " m; a periodic width more than " +
                          "100 times wider is not this packing's (give the layer's width, or leave it unset)");
    const double tall = std::max(1e4 * dmax, 100 * width_);
    for (const auto& g : packing_.rows) {
      const std::string at = f + ":" + std::to_string(g.line) + ": ";
      const double speed = std::max({std::abs(g.vx), std::abs(g.vy), std::abs(g.omega) * g.r});
      if (!(speed <= kMaxSpeed))
        p.fail("file", at + "a grain moving at " + std::to_string(speed) + " m/s (velocity or spin r omega): above " +
                           std::to_string(kMaxSpeed) + " m/s, not a packing");
      if (!(g.x >= -width_ && g.x <= 2 * width_))
        p.fail("file", at + "a grain at x = " + std::to_string(g.x) + " m, outside the layer's width " +
                           std::to_string(width_) + " m (more than a width beyond it)");
    }
    // Free grains below the base: the wall grains' lowest bottom is the floor; a free grain whose
    // centre lies under it is outside the domain (it would fall through the floor).
    double floor = 1e300;
    for (const auto& g : packing_.rows)
      if (g.kind == 1) floor = std::min(floor, g.y - g.r);
    if (floor < 1e300)
      for (const auto& g : packing_.rows)
        if (g.kind == 0 && !(g.y >= floor))
          p.fail("file", f + ":" + std::to_string(g.line) + ": a free grain at y = " + std::to_string(g.y) +
                             " m, below the floor (the wall grains' lowest bottom, y = " + std::to_string(floor) +
                             " m): outside the domain");
    if (!(yhi - ylo <= tall)) {  // name the grain farthest from the median height
      std::vector<double> ys;
      for (const auto& g : packing_.rows) ys.push_back(g.y);
      std::nth_element(ys.begin(), ys.begin() + static_cast<long>(ys.size() / 2), ys.end());
      const double mid = ys[ys.size() / 2];
      const PackingRow* far = &packing_.rows.front();
      for (const auto& g : packing_.rows)
        if (std::abs(g.y - mid) > std::abs(far->y - mid)) far = &g;
      p.fail("file", f + ":" + std::to_string(far->line) + ": a grain at y = " + std::to_string(far->y) +
                         " m, far outside the layer (its grains' median height " + std::to_string(mid) +
                         " m; a packing spans at most 1e4 grain diameters or 100 widths, " +
                         std::to_string(tall) + " m)");
    }
    check_overlaps(p, f);  // (positions bounded above: the grid's cell indices fit)
  }

  // Two grains whose overlap exceeds kMaxOverlap of the smaller radius (two at one position
  // among them) are no packing: their first contact force would throw them apart at once.
  // Found on a grid of cells one largest diameter wide, periodic in x.
  static constexpr double kMaxOverlap = 0.5;
  void check_overlaps(const Params& p, const std::string& f) const {
    static std::set<std::uint64_t> passed;  // (packings found free of such pairs)
    {
      std::lock_guard<std::mutex> lock(cache_mutex());
      if (passed.count(fingerprint_)) return;
    }
    find_overlaps(p, f);
    std::lock_guard<std::mutex> lock(cache_mutex());
    if (passed.size() >= 64) passed.clear();
    passed.insert(fingerprint_);
  }
  void find_overlaps(const Params& p, const std::string& f) const {
    const auto& rows = packing_.rows;
    double dmax = 0, ylo = 1e300;
    for (const auto& g : rows) {
      dmax = std::max(dmax, 2 * g.r);
      ylo = std::min(ylo, g.y);
    }
    const long nx = std::max(1L, std::min(1L << 20, static_cast<long>(width_ / dmax)));
    const double cw = width_ / static_cast<double>(nx);
    auto cx = [&](double x) {
      long c = static_cast<long>(std::floor((x - width_ * std::floor(x / width_)) / cw));
      return std::clamp(c, 0L, nx - 1);
    };
    auto cy = [&](double y) { return static_cast<long>(std::floor((y - ylo) / dmax)); };
    auto key = [&](long i, long j) { return static_cast<long long>(j) * (nx + 1) + i; };
    // grains sorted by cell: a cell's grains are one run of `order`
    std::vector<std::pair<long long, std::size_t>> order(rows.size());
    for (std::size_t k = 0; k < rows.size(); ++k) order[k] = {key(cx(rows[k].x), cy(rows[k].y)), k};
    std::sort(order.begin(), order.end());
    for (std::size_t a = 0; a < rows.size(); ++a) {
      const auto& ga = rows[a];
      const long i0 = cx(ga.x), j0 = cy(ga.y);
      for (long dj = -1; dj <= 1; ++dj)
        for (long di = -1; di <= 1; ++di) {
          const long i = ((i0 + di) % nx + nx) % nx;
          const long long cell = key(i, j0 + dj);
          auto it = std::lower_bound(order.begin(), order.end(), std::pair<long long, std::size_t>{cell, 0});
          for (; it != order.end() && it->first == cell; ++it) {
            const std::size_t b = it->second;
            if (b <= a) continue;
            const auto& gb = rows[b];
            double dx = gb.x - ga.x;
            dx -= width_ * std::round(dx / width_);
            const double dy = gb.y - ga.y, d = std::sqrt(dx * dx + dy * dy);
            const double overlap = ga.r + gb.r - d, rmin = std::min(ga.r, gb.r);
            if (overlap > kMaxOverlap * rmin)
              p.fail("file", f + ":" + std::to_string(gb.line) + ": this grain and line " + std::to_string(ga.line) +
                                 (d <= 1e-9 * rmin ? std::string(" lie at one position")
                                                   : " overlap by " + std::to_string(overlap / rmin) +
                                                         " of the smaller radius") +
                                 " (at most " + std::to_string(kMaxOverlap) + " allowed): not a packing");
          }
        }
    }
  }

  GrainEstimate estimate() const override {
    static std::map<std::uint64_t, GrainEstimate> done;
    {
      std::lock_guard<std::mutex> lock(cache_mutex());
      if (auto it = done.find(fingerprint_); it != done.end()) return it->second;
    }
    const GrainEstimate e = measure();
    std::lock_guard<std::mutex> lock(cache_mutex());
    if (done.size() >= 64) done.clear();
    done.emplace(fingerprint_, e);
    return e;
  }
  GrainEstimate measure() const {
    GrainEstimate e;
    e.r_min = 1e300;
    for (const auto& row : packing_.rows) {
      (row.kind == 1 ? e.wall : e.free)++;
      if (row.kind == 0) {
        e.r_min = std::min(e.r_min, row.r);
        e.r_max = std::max(e.r_max, row.r);
      }
    }
    e.density = density_;
    // the layer as loaded (measured on a scratch world: `check` reports it before any step)
    World w;
    w.width = width_;
    double rsum = 0;
    for (const auto& row : packing_.rows) {
      w.add_grain(row.kind == 1 ? GrainKind::Wall : GrainKind::Free, row.x, row.y, row.r, density_);
      if (row.kind == 0) rsum += row.r;
    }
    e.r_mean = e.free ? rsum / static_cast<double>(e.free) : 0.0;
    if (e.free > 0) {
      const LayerMeasure m = measure_layer(w, 4 * e.r_mean);
      e.height = m.height;
      e.porosity = m.porosity;
    }
    return e;
  }

  void initialize(World& w, InitContext&) override {
    w.width = width_;
    for (const auto& row : packing_.rows) {
      auto i = w.add_grain(row.kind == 1 ? GrainKind::Wall : GrainKind::Free, row.x, row.y, row.r,
                           density_);
      w.theta[i] = row.theta;
      if (row.kind == 0) {
        w.vx[i] = row.vx;
        w.vy[i] = row.vy;
        w.omega[i] = row.omega;
      }
    }
  }

  void summarize(Summary& s) const override { s.set("packing.file", file_.string()); }

 private:
  double density_, width_ = 0;
  std::uint64_t fingerprint_ = 0;
  Packing packing_;
  std::filesystem::path file_;
};

void declare(OptionSet& o) {
  o.input_file("file", "", "Packing file (relative to the scenario file that sets it)")
      .real("density", 2640.0, "kg/m^3", "Grain density rho_s", Range::positive())
      .optional_real("width", "m", "Periodic width", "from the file's '# width' header", Range::positive())
      .legacy_zero();
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<PackingFile>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("packing-file", ::liquefy::Role::Initializer,
               "Load grains from a packing file (liquefy's own or the peers' x y r tables)",
               ::liquefy::declare, ::liquefy::create)
