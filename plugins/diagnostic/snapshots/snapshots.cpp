// snapshots — ParaView files: the grains as VTK XML PolyData (.vtp, one vertex per grain) and
// the fluid grid as VTK XML ImageData (.vti, cell data), each series listed in a .pvd
// collection (rewritten after every snapshot, so a run stopped part way opens too).
//
//   RUN/snapshots/grains.pvd, grains_000000.vtp ...   point data: id, kind (0 free, 1 wall),
//       radius [m], velocity [m/s] (3 components), omega [rad/s], theta [rad],
//       contact_force [N] (|sum of the contact forces| on the grain),
//       normal_force [N] (sum of the normal-force magnitudes of its contacts: force chains)
//   RUN/snapshots/grid.pvd, grid_000000.vti ...       cell data: P (P' [Pa]), phi [1],
//       kappa [m^2], u_s [m/s] (3 components); only with a grid fluid (dpp, drained)
// In ParaView: open grains.pvd, Glyph filter, glyph type Sphere, Scale Array = radius,
// Scale Factor 2 (the glyph's unit sphere has diameter 1).
// Parameters: folder, grains, fluid_grid, precision.
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "liquefy/fluid_fields.hpp"
#include "liquefy/error.hpp"
#include "liquefy/files.hpp"
#include "liquefy/fluid_grid.hpp"
#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace fs = std::filesystem;

namespace liquefy {
namespace {

class Snapshots final : public Diagnostic {
 public:
  Snapshots(const Params& p, std::shared_ptr<spdlog::logger> log)
      : params_(p), log_(std::move(log)), folder_(p.string("folder")), grains_(p.boolean("grains")),
        grid_(p.boolean("fluid_grid")), precision_(static_cast<int>(p.integer("precision"))) {
    p.require(!folder_.empty(), "folder", "give a folder name (relative to the run folder)");
    if (const std::string why = unsafe_relative_path(folder_); !why.empty())
      p.fail("folder", "'" + folder_ + "': " + why + " (a folder inside the run folder: parts of letters, "
                       "digits, '_', '-' and '.', no '..')");
    if (run_folder_entry(folder_.substr(0, folder_.find('/'))))
      p.fail("folder", "'" + folder_ + "' is a file of the run folder (summary.json, resolved.ini, log.txt, "
                       "checkpoint.bin, the diagnostics' CSVs), not a folder for snapshots");
  }

  // The folder inside the run folder, a symlink there that leads out refused.
  fs::path folder_in(const fs::path& run_dir) const {
    try {
      check_inside(run_dir, folder_, "folder");
    } catch (const Error& e) {
      params_.fail("folder", e.what());
    }
    return run_dir / folder_;
  }

  void check(const DiagnosticCheck& c) const override {
    if (!grains_ && !grid_) params_.fail("grains", "grains = false and fluid_grid = false: nothing to write");
    if (grid_ && !grains_ && !c.fluid_grid)
      params_.fail("fluid_grid", "the fluid model has no grid and grains = false: nothing to write");
  }

  void start(const DiagnosticContext& c, TimeSeries& out) override {
    dir_ = folder_in(c.run_dir);
    std::error_code ec;
    fs::create_directories(dir_, ec);
    const fs::path probe = dir_ / ".write-test";
    if (!ec) {
      std::ofstream t(probe);
      t << "x";
      t.flush();
      if (!t) ec = std::make_error_code(std::errc::permission_denied);
    }
    if (ec) params_.fail("folder", "cannot write snapshots to " + dir_.string() + ": " + ec.message());
    fs::remove(probe, ec);
    if (grid_ && !fields_of(c.fluid)) {
      log_->info("the fluid model has no grid: writing grains only");
      grid_ = false;
    }
    out.columns({"index", "grains_written", "grid_written"});
  }

  void execute(const DiagnosticContext& c, TimeSeries& out) override {
    char name[64];
    const double t = c.world.time;
    if (grains_) {
      std::snprintf(name, sizeof name, "grains_%06zu.vtp", count_);
      write_grains(c, dir_ / name);
      grain_files_.push_back({t, name});
      write_pvd(dir_ / "grains.pvd", grain_files_);
    }
    if (grid_) {
      std::snprintf(name, sizeof name, "grid_%06zu.vti", count_);
      write_grid(c, dir_ / name);
      grid_files_.push_back({t, name});
      write_pvd(dir_ / "grid.pvd", grid_files_);
    }
    out.row(t, {static_cast<double>(count_), grains_ ? 1.0 : 0.0, grid_ ? 1.0 : 0.0});
    ++count_;
  }

  void end(const DiagnosticContext& c, Summary& s) override {
    s.set(c.name + ".count", static_cast<long long>(count_));
    // paths as the scenario gave them: relative to the run folder unless absolute
    const fs::path f(folder_);
    s.set(c.name + ".folder", f.string());
    if (grains_) s.set(c.name + ".grains_pvd", (f / "grains.pvd").string());
    if (grid_) s.set(c.name + ".grid_pvd", (f / "grid.pvd").string());
  }

  // Checkpoints: the series so far; files of a killed run past the checkpoint are written again
  // with the same names (and the same content).
  bool checkpoints() const override { return true; }
  void save_state(StateOut& o) override { o(grid_, count_, grain_files_, grid_files_); }
  void resume(const DiagnosticContext& c, TimeSeries&, StateIn& in) override {
    in(grid_, count_, grain_files_, grid_files_);
    dir_ = folder_in(c.run_dir);
    std::error_code ec;
    fs::create_directories(dir_, ec);
    if (ec) params_.fail("folder", "cannot write snapshots to " + dir_.string() + ": " + ec.message());
  }

 private:
  struct Entry {
    double t;
    std::string file;
    friend void state_fields(StateOut& a, const Entry& e) { a(e.t, e.file); }
    friend void state_fields(StateIn& a, Entry& e) { a(e.t, e.file); }
  };

  std::ofstream open(const fs::path& f) const {
    std::ofstream o(f);
    if (!o) throw Error("[" + params_.section() + "] cannot write " + f.string());
    o.precision(precision_);
    return o;
  }
  void finish(std::ofstream& o, const fs::path& f) const {
    o.flush();
    if (!o) throw Error("[" + params_.section() + "] write failed for " + f.string() + " (disk full?)");
  }

  template <class F>
  static void array(std::ofstream& o, const char* type, const char* name, int comps, std::size_t n,
                    F&& value) {
    o << "        <DataArray type=\"" << type << "\" Name=\"" << name << "\"";
    if (comps > 1) o << " NumberOfComponents=\"" << comps << "\"";
    o << " format=\"ascii\">\n         ";
    for (std::size_t i = 0; i < n; ++i) {
      value(o, i);
      o << ((i + 1) % 8 == 0 ? "\n         " : " ");
    }
    o << "\n        </DataArray>\n";
  }

  void write_grains(const DiagnosticContext& c, const fs::path& f) {
    const World& w = c.world;
    const std::size_t n = w.size();
    normal_.assign(n, 0.0);
    for (const auto& b : c.solid.contacts())
      for (std::size_t k = 0; k < b.n; ++k) {
        normal_[b.i[k]] += b.fn[k];
        normal_[b.j[k]] += b.fn[k];
      }
    std::ofstream o = open(f);
    o << "<?xml version=\"1.0\"?>\n"
         "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
         "  <!-- liquefy grains, t = " << w.time << " s -->\n"
         "  <PolyData>\n"
         "    <Piece NumberOfPoints=\"" << n << "\" NumberOfVerts=\"" << n
      << "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
         "      <Points>\n";
    array(o, "Float64", "position", 3, n, [&](std::ostream& s, std::size_t i) {
      s << w.x[i] << ' ' << w.y[i] << " 0";
    });
    o << "      </Points>\n      <Verts>\n";
    array(o, "Int64", "connectivity", 1, n, [](std::ostream& s, std::size_t i) { s << i; });
    array(o, "Int64", "offsets", 1, n, [](std::ostream& s, std::size_t i) { s << i + 1; });
    o << "      </Verts>\n      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n";
    array(o, "Int64", "id", 1, n, [&](std::ostream& s, std::size_t i) { s << w.id[i]; });
    array(o, "UInt8", "kind", 1, n,
          [&](std::ostream& s, std::size_t i) { s << static_cast<int>(w.kind[i]); });
    array(o, "Float64", "radius", 1, n, [&](std::ostream& s, std::size_t i) { s << w.r[i]; });
    array(o, "Float64", "velocity", 3, n, [&](std::ostream& s, std::size_t i) {
      s << w.vx[i] << ' ' << w.vy[i] << " 0";
    });
    array(o, "Float64", "omega", 1, n, [&](std::ostream& s, std::size_t i) { s << w.omega[i]; });
    array(o, "Float64", "theta", 1, n, [&](std::ostream& s, std::size_t i) { s << w.theta[i]; });
    array(o, "Float64", "contact_force", 1, n,
          [&](std::ostream& s, std::size_t i) { s << std::hypot(w.fx[i], w.fy[i]); });
    array(o, "Float64", "normal_force", 1, n, [&](std::ostream& s, std::size_t i) { s << normal_[i]; });
    o << "      </PointData>\n    </Piece>\n  </PolyData>\n</VTKFile>\n";
    finish(o, f);
  }

  void write_grid(const DiagnosticContext& c, const fs::path& f) {
    const FluidGrid& g = *fields_of(c.fluid)->grid();
    const auto& p = fields_of(c.fluid)->pressure();
    const auto& kappa = fields_of(c.fluid)->permeability_field();
    const std::size_t n = g.size();
    std::ofstream o = open(f);
    o << "<?xml version=\"1.0\"?>\n"
         "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
         "  <!-- liquefy fluid grid, t = " << c.world.time << " s -->\n"
         "  <ImageData WholeExtent=\"0 " << g.nx() << " 0 " << g.ny() << " 0 0\" Origin=\"0 0 0\" Spacing=\""
      << g.dx() << ' ' << g.dy() << " 1\">\n"
         "    <Piece Extent=\"0 " << g.nx() << " 0 " << g.ny() << " 0 0\">\n"
         "      <CellData Scalars=\"P\" Vectors=\"u_s\">\n";
    auto field = [&](const std::vector<double>& v) {
      return [&v](std::ostream& s, std::size_t i) { s << (i < v.size() ? v[i] : 0.0); };
    };
    array(o, "Float64", "P", 1, n, field(p));
    array(o, "Float64", "phi", 1, n, field(g.phi()));
    array(o, "Float64", "kappa", 1, n, field(kappa));
    array(o, "Float64", "u_s", 3, n, [&](std::ostream& s, std::size_t i) {
      s << g.usx()[i] << ' ' << g.usy()[i] << " 0";
    });
    o << "      </CellData>\n    </Piece>\n  </ImageData>\n</VTKFile>\n";
    finish(o, f);
  }

  void write_pvd(const fs::path& f, const std::vector<Entry>& files) const {
    const fs::path tmp = f.string() + ".tmp";
    {
      std::ofstream o = open(tmp);
      o.precision(12);
      o << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\">\n  <Collection>\n";
      for (const auto& e : files)
        o << "    <DataSet timestep=\"" << e.t << "\" part=\"0\" file=\"" << e.file << "\"/>\n";
      o << "  </Collection>\n</VTKFile>\n";
      finish(o, tmp);
    }
    fs::rename(tmp, f);  // atomic: ParaView never sees half a collection
  }

  Params params_;
  std::shared_ptr<spdlog::logger> log_;
  std::string folder_;
  bool grains_, grid_;
  int precision_;
  fs::path dir_;
  std::size_t count_ = 0;
  std::vector<Entry> grain_files_, grid_files_;
  std::vector<double> normal_;
};

void declare(OptionSet& o) {
  o.string("folder", "snapshots", "Folder for the .vtp/.vti/.pvd files (relative to the run folder)")
      .boolean("grains", true, "Write the grains (VTK PolyData)")
      .boolean("fluid_grid", true, "Write the fluid grid (VTK ImageData) when the fluid has one")
      .integer("precision", 8, "Significant digits of the values", Range::between(3, 17));
}

std::unique_ptr<Plugin> create(const Params& p, const PluginContext& ctx) {
  return std::make_unique<Snapshots>(p, ctx.log);
}

}  // namespace
}  // namespace liquefy

LIQUEFY_PLUGIN("snapshots", ::liquefy::Role::Diagnostic,
               "ParaView snapshots: grains as VTK PolyData, the fluid grid as VTK ImageData, with "
               ".pvd series",
               ::liquefy::declare, ::liquefy::create)
