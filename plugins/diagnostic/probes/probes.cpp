// probes — dynamic pore pressure P' against time at given depths below the fluid level (paper
// Fig. 9), horizontally averaged over the grid row(s) at that height. Needs a grid fluid model
// (dpp, drained). Parameters: depths [m] (comma separated, measured down from the level).
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/fluid_grid.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {
namespace {

class Probes final : public Diagnostic {
 public:
  explicit Probes(const Params& p) : params_(p) {
    std::stringstream ss(p.string("depths"));
    std::string item;
    while (std::getline(ss, item, ',')) {
      try {
        std::size_t used = 0;
        const double d = std::stod(item, &used);
        if (item.find_first_not_of(" \t", used) != std::string::npos) throw std::invalid_argument(item);
        if (!(d >= 0)) p.fail("depths", "depths must be >= 0 m (measured down from the fluid level)");
        depths_.push_back(d);
      } catch (const std::logic_error&) {
        p.fail("depths", "expected comma-separated depths in metres, e.g. 0.07,0.14,0.21");
      }
    }
    p.require(!depths_.empty(), "depths", "give at least one depth");
  }

  void start(const World&, TimeSeries& out) override {
    std::vector<std::string> cols;
    for (double d : depths_) {
      std::ostringstream n;
      n << "P_depth_" << d;
      cols.push_back(n.str());
    }
    out.columns(cols);
  }

  void execute(const World& w, const SolidModel&, const FluidModel* fluid, TimeSeries& out) override {
    const FluidGrid* g = fluid ? fluid->grid() : nullptr;
    if (!g) throw Error("[diagnostic] probes: the fluid model has no pressure grid (use dpp or drained)");
    if (!checked_) {
      for (double d : depths_)
        if (d > g->level())
          params_.fail("depths", "depth " + std::to_string(d) + " m lies below the wall (the layer is " +
                                     std::to_string(g->level()) + " m deep)");
      checked_ = true;
    }
    const auto rows = g->row_average(fluid->pressure());
    std::vector<double> v;
    for (double d : depths_) v.push_back(g->at_height(rows, g->level() - d, 0.0));
    out.row(w.time, v);
  }

  void end(const World&, Summary&) override {}

 private:
  Params params_;
  std::vector<double> depths_;
  bool checked_ = false;
};

void declare(OptionSet& o) {
  o.string("depths", "0.07,0.14,0.21", "Depths below the fluid level, comma separated [m]");
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Probes>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("probes", ::liquefy::Role::Diagnostic,
               "Pore pressure P' against time at given depths (row-averaged)", ::liquefy::declare,
               ::liquefy::create)
