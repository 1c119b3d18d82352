// packing-file — loads a saved packing: liquefy's own 9-column files (written by
// [run] save_packing) or the 4-column "type x y radius" tables of ../shared/peers/lammps.
// Parameters: file (relative to the scenario file), density [kg/m^3], width [m] (0: from the
// file's header).
#include <algorithm>

#include "liquefy/error.hpp"
#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class PackingFile final : public Initializer {
 public:
  explicit PackingFile(const Params& p) : density_(p.real("density")) {
    std::filesystem::path f = p.path("file");
    p.require(!f.empty(), "file", "give the packing file to load");
    if (!std::filesystem::exists(f)) p.fail("file", "packing file not found (looked for " + f.string() + ")");
    packing_ = read_packing(f);  // errors name the file and line
    width_ = p.real("width") > 0 ? p.real("width") : packing_.width;
    p.require(width_ > 0, "width", "the file has no '# width' header; give the periodic width");
    file_ = f;
  }

  GrainEstimate estimate() const override {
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
  Packing packing_;
  std::filesystem::path file_;
};

void declare(OptionSet& o) {
  o.input_file("file", "", "Packing file (relative to the scenario file that sets it)")
      .real("density", 2640.0, "kg/m^3", "Grain density rho_s", Range::positive())
      .real("width", 0.0, "m", "Periodic width (0: from the file's header)", Range::non_negative());
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<PackingFile>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("packing-file", ::liquefy::Role::Initializer,
               "Load grains from a packing file (liquefy's own or the peers' x y r tables)",
               ::liquefy::declare, ::liquefy::create)
