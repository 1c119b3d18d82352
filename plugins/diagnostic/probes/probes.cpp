// probes — dynamic pore pressure P' against time at given depths below the fluid level (paper
// Fig. 9), horizontally averaged over the grid rows at that depth, raw and smoothed over a
// window of `smooth_cycles` shaking periods (a centred running mean, computed at the end of the
// run into probes_smoothed.csv). Each depth also gets the static effective stress sigma0 there
// (the plateau P' rises to under full pressurisation) and, for Fig. 10, the row means of the
// grains' vertical velocity u_sy and of dP'/dy at the probe.
// Needs a grid fluid model (dpp, drained). Depths outside the layer are refused before the run.
// Parameters: depths [m] (comma separated, measured down from the level), smooth_cycles,
// column_width [m].
#include <cmath>
#include <fstream>
#include <sstream>

#include "liquefy/fluid_fields.hpp"
#include "liquefy/error.hpp"
#include "liquefy/fluid_grid.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"
#include "liquefy/profiles.hpp"

namespace liquefy {
namespace {

class Probes final : public Diagnostic {
 public:
  explicit Probes(const Params& p)
      : params_(p), depths_(p.real_list("depths")), smooth_(p.integer("smooth_cycles")),
        column_(p.real("column_width")) {
    p.require(!depths_.empty(), "depths", "give at least one depth");
    for (double d : depths_)
      if (!(d > 0)) p.fail("depths", "depths must be > 0 m (measured down from the fluid level)");
  }

  void check(const DiagnosticCheck& c) const override {
    if (!c.fluid_grid)
      no_grid();
    check_depths(c.layer_depth);
    if (smooth_ > 0 && c.period <= 0)
      params_.fail("smooth_cycles", "smoothing over shaking cycles needs a [driver] (set 0 for none)");
  }

  void start(const DiagnosticContext& c, TimeSeries& out) override {
    const FluidFields* fields = fields_of(c.fluid);
    const FluidGrid* g = fields ? fields->grid() : nullptr;
    if (!g || !c.fluid->has_grid())
      no_grid();
    check_depths(g->level());
    ref_ = layer_reference(c.world, c.fluid, column_);
    period_ = c.drive.omega > 0 ? 2 * M_PI / c.drive.omega : 0.0;
    file_smoothed_ = c.run_dir / (c.name + "_smoothed.csv");
    std::vector<std::string> cols;
    for (double d : depths_) {
      std::ostringstream n;
      n << "P_depth_" << d;
      cols.push_back(n.str());
    }
    for (double d : depths_) {
      std::ostringstream n;
      n << "usy_depth_" << d;
      cols.push_back(n.str());
    }
    for (double d : depths_) {
      std::ostringstream n;
      n << "dPdy_depth_" << d;
      cols.push_back(n.str());
    }
    names_ = cols;
    sum_.assign(cols.size(), 0.0);
    smooth_out_.open(file_smoothed_);
    smooth_out_.precision(10);
    smooth_out_ << "t";
    for (const auto& n : names_) smooth_out_ << ',' << n;
    smooth_out_ << '\n';
    if (!smooth_out_) throw Error("[" + params_.section() + "] cannot write " + file_smoothed_.string());
    out.columns(cols);
  }

  void execute(const DiagnosticContext& c, TimeSeries& out) override {
    const FluidGrid* g = fields_of(c.fluid)->grid();
    const RowProfiles r = row_profiles(*g, &fields_of(c.fluid)->pressure(), 1.0);  // ratio = -dP'/dy
    std::vector<double> v;
    for (double d : depths_) v.push_back(g->at_height(r.p, g->level() - d, 0.0));
    for (double d : depths_) v.push_back(g->at_height(r.usy, g->level() - d, r.usy.back()));
    for (double d : depths_) v.push_back(-g->at_height(r.grad_ratio, g->level() - d, r.grad_ratio.back()));
    out.row(c.world.time, v);
    t_.push_back(c.world.time);
    rows_.push_back(std::move(v));
  }

  // The smoothed series is appended as far as its windows are complete at every write
  // (progress lines), and to the end at the end of the run: a run stopped part way keeps it.
  void write(const DiagnosticContext&) override { emit(false); }

  void end(const DiagnosticContext& c, Summary& s) override {
    const FluidGrid* g = fields_of(c.fluid)->grid();
    std::vector<double> sigma;
    for (double d : depths_) sigma.push_back(ref_.sigma0(g->level() - d));
    emit(true);
    s.set(c.name + ".depths_m", depths_);
    s.set(c.name + ".sigma0_pa", sigma);
    s.set(c.name + ".smooth_window_s", static_cast<double>(smooth_) * period_);
  }

  // Checkpoints: the samples, the running sums and how far probes_smoothed.csv got (its length:
  // a resumed run cuts it back there and appends).
  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override {
    smooth_out_.flush();
    if (!smooth_out_) throw Error("[" + params_.section() + "] cannot write " + file_smoothed_.string());
    const std::uintmax_t length = std::filesystem::file_size(file_smoothed_);
    o(length);
    fields(o, *this);
  }
  void resume(const DiagnosticContext& c, TimeSeries&, StateIn& in) override {
    std::uintmax_t length = 0;
    in(length);
    fields(in, *this);
    file_smoothed_ = c.run_dir / (c.name + "_smoothed.csv");
    std::filesystem::resize_file(file_smoothed_, length);  // (resume checked it is no shorter)
    smooth_out_.open(file_smoothed_, std::ios::out | std::ios::app);
    smooth_out_.precision(10);
    if (!smooth_out_) throw Error("[" + params_.section() + "] cannot write " + file_smoothed_.string());
  }

 private:
  template <class A, class S>
  static void fields(A& a, S& s) {
    a(s.ref_, s.period_, s.sum_, s.lo_, s.hi_, s.emitted_, s.names_, s.t_, s.rows_);
  }
  // Centred running mean over smooth_cycles periods: two pointers over the samples, the sums
  // carried between calls.
  void emit(bool all) {
    const double half = 0.5 * static_cast<double>(smooth_) * period_;
    const double t_last = t_.empty() ? 0.0 : t_.back();
    while (emitted_ < t_.size() && (all || t_[emitted_] + half + 1e-12 < t_last)) {
      const double tk = t_[emitted_];
      while (hi_ < t_.size() && t_[hi_] <= tk + half + 1e-12) {
        for (std::size_t j = 0; j < sum_.size(); ++j) sum_[j] += rows_[hi_][j];
        ++hi_;
      }
      while (t_[lo_] < tk - half - 1e-12) {
        for (std::size_t j = 0; j < sum_.size(); ++j) sum_[j] -= rows_[lo_][j];
        ++lo_;
      }
      smooth_out_ << tk;
      for (double v : sum_) smooth_out_ << ',' << v / static_cast<double>(hi_ - lo_);
      smooth_out_ << '\n';
      ++emitted_;
    }
    smooth_out_.flush();
    if (!smooth_out_) throw Error("[" + params_.section() + "] cannot write " + file_smoothed_.string());
  }

  [[noreturn]] void no_grid() const {
    throw Unavailable("[" + params_.section() +
                      "] probes needs a fluid model with a pressure grid ([fluid] plugin = dpp or drained)");
  }
  void check_depths(double depth) const {
    if (!(depth > 0)) return;  // unknown before the layer exists (a sediment initializer)
    for (double d : depths_)
      if (d >= depth) {
        std::ostringstream m;
        m << "depth " << d << " m lies outside the layer: the fluid level is " << depth
          << " m above the wall (give depths in (0, " << depth << ") m)";
        params_.fail("depths", m.str());
      }
  }

  Params params_;
  std::vector<double> depths_;
  long long smooth_;
  double column_, period_ = 0;
  LayerReference ref_;
  std::filesystem::path file_smoothed_;
  std::ofstream smooth_out_;
  std::vector<double> sum_;
  std::size_t lo_ = 0, hi_ = 0, emitted_ = 0;
  std::vector<std::string> names_;
  std::vector<double> t_;
  std::vector<std::vector<double>> rows_;
};

void declare(OptionSet& o) {
  o.string("depths", "0.07,0.14,0.21", "Depths below the fluid level, comma separated [m]")
      .integer("smooth_cycles", 8, "Running-mean window of probes_smoothed.csv in shaking periods "
               "(the paper's Fig. 9 uses 8; 0 = none)", Range::non_negative())
      .real("column_width", 0.02, "m", "Column width for the initial layer porosity (sigma0)",
            Range::at_least(1e-5));
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext&) {
  return std::make_unique<Probes>(p);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("probes", ::liquefy::Role::Diagnostic,
               "Pore pressure P' against time at given depths (row-averaged, raw and smoothed "
               "over shaking cycles), with u_sy and dP'/dy there",
               ::liquefy::declare, ::liquefy::create)
