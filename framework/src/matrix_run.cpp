#include "liquefy/matrix_run.hpp"

#include <dlfcn.h>
#include <fcntl.h>
#include <fnmatch.h>
#include <signal.h>
#include <sys/wait.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <fstream>
#include <iterator>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include "build_files.hpp"
#include "liquefy/error.hpp"
#include "liquefy/file_lock.hpp"
#include "liquefy/files.hpp"
#include "liquefy/plugin.hpp"
#include "liquefy/registry.hpp"
#include "liquefy/simulation.hpp"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace liquefy {

namespace {

constexpr std::size_t npos = static_cast<std::size_t>(-1);
using Clock = std::chrono::steady_clock;


std::uint64_t fnv1a(const std::string& s, std::uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::string hex(std::uint64_t h) {
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream b;
  b << in.rdbuf();
  return b.str();
}

ExprValue to_expr(const Value& v) {
  if (const double* d = std::get_if<double>(&v)) return *d;
  if (const long long* i = std::get_if<long long>(&v)) return static_cast<double>(*i);
  if (const bool* b = std::get_if<bool>(&v)) return *b ? 1.0 : 0.0;
  return std::get<std::string>(v);
}

void flatten(const json& j, const std::string& prefix, std::map<std::string, ExprValue>& out) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it)
      flatten(it.value(), prefix.empty() ? it.key() : prefix + "." + it.key(), out);
  } else if (j.is_number()) {
    out[prefix] = j.get<double>();
  } else if (j.is_boolean()) {
    out[prefix] = j.get<bool>() ? 1.0 : 0.0;
  } else if (j.is_string()) {
    out[prefix] = j.get<std::string>();
  }
}

// ------------------------------------------------------------------ the matrix folder

struct Folder {
  const Matrix& m;
  fs::path out;
  fs::path lock_file() const { return out / ".matrix.lock"; }
  fs::path state(const MatrixCell& c) const { return m.cell_dir(c, out) / "cell.json"; }
  fs::path log(const MatrixCell& c) const { return out / "logs" / c.stage / (c.name + ".txt"); }
  fs::path cell_lock(const MatrixCell& c) const {
    return out / c.stage / ("." + c.name + ".lock");
  }

  // The folder belongs to one matrix file and one set of --set overrides: another file's or
  // another trial's runner is refused (it would replace the cells), and so is a folder that
  // holds anything but a matrix. `write` = false: check only (--gather, --list).
  void claim(bool write = true) const {
    const fs::path src = out / "matrix.source";
    const std::string me = fs::weakly_canonical(m.file).string();
    for (unsigned char ch : me)  // (matrix.source records it on a line of its own)
      if (ch < 0x20 || ch == 0x7f)
        throw Error("matrix file " + escape_value(me) + ": a control character (a newline) in its path; rename the file");
    std::string sets;
    for (const auto& s : m.sets) sets += (sets.empty() ? "" : " ") + s;
    std::error_code ec;
    if (fs::exists(out) && !fs::is_directory(out))
      throw Error("--out " + out.string() + " is not a folder (choose another with --out DIR)");
    if (fs::exists(src)) {
      std::istringstream in(read_file(src));
      std::string owner, owner_sets;
      std::getline(in, owner);
      std::getline(in, owner_sets);
      if (owner_sets.rfind("set: ", 0) == 0) owner_sets = owner_sets.substr(5);
      const bool moved = owner != me && !fs::exists(owner) &&
                         fs::path(owner).filename() == fs::path(me).filename();
      if (owner != me && !moved)
        throw Error("matrix folder " + out.string() + " holds the cells of " + owner + ", not of " +
                    me + " (choose another with --out DIR)");
      if (owner_sets != sets)
        throw Error("matrix folder " + out.string() + " was made with " +
                    (owner_sets.empty() ? std::string("no --set") : "--set " + owner_sets) + ", not " +
                    (sets.empty() ? std::string("without --set") : "--set " + sets) +
                    ": a trial with other overrides needs its own --out DIR (its cells would replace these)");
      if (moved && write) {
        std::cout << "matrix: " << me << " takes over the folder of " << owner << " (moved)" << std::endl;
        write_file_atomic(src, me + "\nset: " + sets + "\n");
      }
      return;
    }
    if (!write) return;
    if (fs::exists(out) && !fs::is_empty(out, ec))
      throw Error("--out " + out.string() + " exists and holds no matrix (no matrix.source): choose an "
                  "empty or new folder with --out DIR");
    fs::create_directories(out, ec);
    if (ec)
      throw Error("cannot create the matrix folder " + out.string() + ": " + ec.message() +
                  " (choose another with --out DIR)");
    write_file_atomic(src, me + "\nset: " + sets + "\n");
  }
};

struct CellRecord {
  std::string status, error, hash;
  double wall_s = 0;
};

CellRecord read_record(const fs::path& p) {
  CellRecord r;
  std::ifstream in(p);
  if (!in) return r;
  try {
    json j = json::parse(in);
    r.status = j.value("status", "");
    r.error = j.value("error", "");
    r.hash = j.value("hash", "");
    r.wall_s = j.value("wall_s", 0.0);
  } catch (const std::exception&) {
    r.status = "";
  }
  return r;
}

void write_record(const fs::path& p, const MatrixCell& c, const CellRecord& r) {
  json j;
  j["stage"] = c.stage;
  j["cell"] = c.name;
  j["hash"] = r.hash;
  j["status"] = r.status;
  j["error"] = r.error;
  j["wall_s"] = r.wall_s;
  write_file_atomic(p, j.dump(1) + "\n");
}

// --only: whether the cell is one the run takes (no patterns: every cell).
bool selected(const MatrixRunOptions& opt, const MatrixCell& c) {
  if (opt.only.empty()) return true;
  const std::string full = c.stage + "/" + c.name;
  for (const auto& p : opt.only)
    if (fnmatch(p.c_str(), c.name.c_str(), 0) == 0 || fnmatch(p.c_str(), full.c_str(), 0) == 0) return true;
  return false;
}

bool finished(const CellRecord& r, const std::string& hash, bool retry_failed) {
  if (r.hash != hash || hash.empty()) return false;
  if (r.status == "completed") return true;
  return !retry_failed && (r.status == "failed" || r.status == "crashed");
}

// ------------------------------------------------------------------ cell scenarios

struct Prepared {
  ResolvedScenario resolved;
  std::string hash;
};

// The cell's resolved scenario with the runner's thread count in [solid] threads when the
// solid plugin declares one and the matrix does not set it.
Prepared prepare(const Matrix& m, const MatrixCell& c, const fs::path& out,
                 const PluginRegistry& reg, int threads) {
  try {
    RawScenario raw = m.scenario(c, out);
    if (threads > 0 && raw.sections.count("solid") && raw.sections["solid"].count("plugin")) {
      auto& solid = raw.sections["solid"];
      const bool matrix_sets = solid.count("threads") && solid["threads"].origin.file == m.file.string();
      bool declares = false;
      try {
        declares = reg.find(solid["plugin"].text, Role::Solid).options.find("threads") != nullptr;
      } catch (const Error&) {
      }
      if (declares && !matrix_sets)
        solid["threads"] = RawValue{std::to_string(threads), Origin{"matrix runner", 0}};
    }
    Prepared p{resolve_scenario(raw, reg), {}};
    p.hash = cell_hash(p.resolved);
    return p;
  } catch (const Error& e) {
    throw Error("cell " + c.stage + "/" + c.name + ": " + e.what());
  }
}

std::map<std::string, ExprValue> params_of(const ResolvedScenario& s) {
  std::map<std::string, ExprValue> out;
  for (const auto& sec : s.sections) {
    if (sec.plugin) out[sec.name + ".plugin"] = std::string(sec.plugin->manifest->name);
    for (const auto& [k, v] : sec.params.values()) out[sec.name + "." + k] = to_expr(v);
  }
  return out;
}

// Threads per cell. auto = one: the cores are filled with cells (-j), which scales as far as the
// machine's cores do, while a second DEM thread pays only on large beds (docs/performance.md,
// "Threads"). Results do not depend on it. Set [matrix] threads or --threads for a few large
// cells.
int auto_threads(const Matrix& m, int) {
  if (m.threads != "auto") return std::stoi(m.threads);
  return 1;
}

// ------------------------------------------------------------------ validation

struct Plan {
  std::vector<CellResult> results;
  std::vector<std::string> hashes;  // "" until upstream stages ran
};

bool upstream_complete(const Matrix& m, const MatrixCell& c, const Folder& f) {
  for (const auto& [st, name] : c.upstream) {
    const MatrixCell* up = m.find_cell(st, name);
    if (read_record(f.state(*up)).status != "completed") return false;
  }
  return true;
}

// Resolves every cell (unknown keys, values out of range: naming the matrix file's line);
// cells whose inputs exist are checked whole, as `liquefy check` does, which also gives the
// wall-time estimates. Expectations' names must be axes, scenario keys or summary groups.
Plan validate(const Matrix& m, const Folder& f, const PluginRegistry& reg, int threads,
              bool full, bool dry_setup = false) {
  Plan plan;
  plan.results.resize(m.cells.size());
  plan.hashes.resize(m.cells.size());
  auto quiet = std::make_shared<spdlog::logger>("matrix-check",
                                                std::make_shared<spdlog::sinks::null_sink_mt>());
  for (std::size_t i = 0; i < m.cells.size(); ++i) {
    const MatrixCell& c = m.cells[i];
    Prepared p = prepare(m, c, f.out, reg, threads);
    plan.results[i].params = params_of(p.resolved);
    const bool inputs_ready = c.upstream.empty() || upstream_complete(m, c, f);
    if (inputs_ready) plan.hashes[i] = p.hash;
    if (full && inputs_ready) {  // a later stage once its inputs exist (a resumed matrix)
      try {
        Simulation sim(p.resolved, reg, quiet);
        plan.results[i].estimate_s = sim.figures().estimated_wall_s;
        // before a run: each cell's set-up, dry, as `run` does before it makes the cell's folder
        // (a cell the run would refuse there stops the matrix now, naming it)
        if (dry_setup) sim.calibrate(0, /*diagnostics=*/false);
      } catch (const Error& e) {
        throw Error("cell " + c.stage + "/" + c.name + ": " + e.what());
      }
    }
  }
  // Expectations: every name read must be something a cell of that stage has.
  for (const auto& x : m.expectations) {
    // What the stage's cells have: their scenario keys and their diagnostics' summary groups.
    std::set<std::string> groups(summary_roots().begin(), summary_roots().end());
    std::set<std::string> keys;
    bool any = false;
    for (std::size_t i = 0; i < m.cells.size(); ++i) {
      if (m.cells[i].stage != x.stage) continue;
      any = true;
      for (const auto& kv : plan.results[i].params) {
        const std::string& k = kv.first;
        keys.insert(k);
        if (k.rfind("diagnostic.", 0) == 0 && k.size() > 18 && k.substr(k.size() - 7) == ".plugin")
          groups.insert(k.substr(11, k.size() - 18));
      }
    }
    if (!any) continue;
    for (const Expression* e : {&x.value, &x.where, &x.equals, &x.min, &x.max}) {
      for (const auto& n : e->names()) {
        if (m.find_axis(n) || keys.count(n)) continue;
        const std::string root = n.substr(0, n.find('.'));
        if (groups.count(root) && n.find('.') != std::string::npos) continue;
        if (groups.count(root) && n.find('.') == std::string::npos &&
            std::find(summary_roots().begin(), summary_roots().end(), n) != summary_roots().end())
          continue;
        std::string g;
        for (const auto& s : groups) g += " " + s;
        throw Error(e->where() + ": '" + e->text() + "': '" + n +
                    "' is no axis, no scenario key of stage " + x.stage +
                    " and no summary figure its cells produce (summary groups:" + g +
                    "; diagnostics' figures are NAME.*, NAME of [diagnostic.NAME])");
      }
    }
  }
  // A where clause over axes and scenario keys only is evaluated now, on every cell of its stage.
  for (const auto& x : m.expectations) {
    if (x.where.empty()) continue;
    std::size_t i0 = 0;
    bool figures = false;
    for (const auto& n : x.where.names()) {
      bool known = m.find_axis(n) != nullptr;
      for (std::size_t i = 0; i < m.cells.size() && !known; ++i)
        known = m.cells[i].stage == x.stage && plan.results[i].params.count(n);
      figures = figures || !known;
    }
    if (figures) continue;  // reads summary figures: evaluated after the run
    bool any = false;
    for (std::size_t i = i0; i < m.cells.size(); ++i) {
      if (m.cells[i].stage != x.stage) continue;
      any = x.where.truth([&](const std::string& n) -> std::optional<ExprValue> {
              if (auto v = m.axis_value(m.cells[i], n)) return v;
              if (auto it = plan.results[i].params.find(n); it != plan.results[i].params.end()) return it->second;
              return std::nullopt;
            }) || any;
    }
    if (!any)
      throw Error(x.where.where() + ": '" + x.where.text() + "' matches no cell of stage " + x.stage);
  }
  return plan;
}

// ------------------------------------------------------------------ results

// One cell's state and figures from its folder.
CellResult gather_cell(const Matrix& m, const Folder& f, Plan& plan, std::size_t i,
                       const PluginRegistry& reg, int threads) {
  const MatrixCell& c = m.cells[i];
  CellResult r = plan.results[i];
  if (plan.hashes[i].empty() && (c.upstream.empty() || upstream_complete(m, c, f)))
    plan.hashes[i] = prepare(m, c, f.out, reg, threads).hash;
  r.hash = plan.hashes[i];
  CellRecord rec = read_record(f.state(c));
  if (rec.status.empty()) {
    r.status = "pending";
    return r;
  }
  if (!r.hash.empty() && rec.hash != r.hash) {
    r.status = "pending";
    r.error = "inputs changed since its last run";
    return r;
  }
  r.status = rec.status;
  r.error = rec.error;
  r.wall_s = rec.wall_s;
  std::ifstream in(m.cell_dir(c, f.out) / "summary.json");
  if (in) {
    try {
      flatten(json::parse(in), "", r.figures);
    } catch (const std::exception& e) {
      r.error += (r.error.empty() ? "" : "; ") + std::string("summary.json unreadable: ") + e.what();
    }
  }
  return r;
}

std::vector<CellResult> gather(const Matrix& m, const Folder& f, Plan& plan,
                               const PluginRegistry& reg, int threads) {
  std::vector<CellResult> out(m.cells.size());
  for (std::size_t i = 0; i < m.cells.size(); ++i) out[i] = gather_cell(m, f, plan, i, reg, threads);
  return out;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

// The pass/fail table beside matrix.csv (the runner's end and --gather).
void write_expectations(const fs::path& out, const std::vector<ExpectationRow>& rows) {
  std::ostringstream csv;
  csv << "expectation,subject,value,expected,result,detail\n";
  for (const auto& r : rows)
    csv << csv_field(r.expectation) << "," << csv_field(r.subject) << "," << csv_field(r.value) << ","
        << csv_field(r.expected) << "," << (r.pass ? "pass" : "FAIL") << "," << csv_field(r.detail) << "\n";
  write_file_atomic(out / "expectations.csv", csv.str());
}

std::string num_text(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

void write_results(const Matrix& m, const Folder& f, const std::vector<CellResult>& res) {
  // Figures: every scalar of any completed cell's summary, in first-seen order, plugins aside.
  std::vector<std::string> figs;
  std::set<std::string> seen;
  for (const auto& r : res)
    for (const auto& [k, v] : r.figures)
      if (k.rfind("plugins.", 0) != 0 && k != "scenario" && k != "status" && seen.insert(k).second)
        figs.push_back(k);  // the summary's status is the cell's (its own column)
  std::ostringstream csv;
  csv << "stage,cell,status";
  for (const auto& a : m.axes) csv << "," << csv_field(a.name);
  csv << ",wall_s,estimate_s,hash";
  for (const auto& k : figs) csv << "," << csv_field(k);
  csv << ",error\n";
  json cells = json::array();
  for (std::size_t i = 0; i < m.cells.size(); ++i) {
    const MatrixCell& c = m.cells[i];
    const CellResult& r = res[i];
    csv << c.stage << "," << c.name << "," << r.status;
    json values = json::object(), keys = json::object();
    for (std::size_t a = 0; a < m.axes.size(); ++a) {
      csv << ",";
      if (c.choice[a] == npos) continue;
      auto v = m.axis_value(c, m.axes[a].name);
      if (const double* d = std::get_if<double>(&*v)) {
        csv << num_text(*d);
        values[m.axes[a].name] = *d;
      } else {
        csv << csv_field(std::get<std::string>(*v));
        values[m.axes[a].name] = std::get<std::string>(*v);
      }
      for (std::size_t k = 0; k < m.axes[a].keys.size(); ++k)
        keys[m.axes[a].keys[k]] = m.axes[a].values[k][c.choice[a]].text;
    }
    csv << "," << num_text(r.wall_s) << "," << num_text(r.estimate_s) << "," << r.hash;
    json figures = json::object();
    for (const auto& k : figs) {
      csv << ",";
      auto it = r.figures.find(k);
      if (it == r.figures.end()) continue;
      if (const double* d = std::get_if<double>(&it->second)) {
        csv << num_text(*d);
        figures[k] = *d;
      } else {
        csv << csv_field(std::get<std::string>(it->second));
        figures[k] = std::get<std::string>(it->second);
      }
    }
    csv << "," << csv_field(r.error) << "\n";
    json j;
    j["stage"] = c.stage;
    j["cell"] = c.name;
    j["dir"] = (fs::path(c.stage) / c.name).string();
    j["status"] = r.status;
    j["error"] = r.error;
    j["values"] = values;
    j["keys"] = keys;
    j["replica_axes"] = [&] {
      json a = json::array();
      for (std::size_t k = 0; k < m.axes.size(); ++k)
        if (c.choice[k] != npos && m.axes[k].replica) a.push_back(m.axes[k].name);
      return a;
    }();
    j["wall_s"] = r.wall_s;
    j["estimate_s"] = r.estimate_s;
    j["hash"] = r.hash;
    j["figures"] = figures;
    cells.push_back(j);
  }
  json top;
  top["matrix"] = fs::weakly_canonical(m.file).string();
  top["title"] = m.title;
  json axes = json::array();
  for (const auto& a : m.axes) {
    json ax;
    ax["name"] = a.name;
    ax["stage"] = a.stage;
    ax["replica"] = a.replica;
    ax["keys"] = a.keys;
    ax["labels"] = a.labels;
    json vals = json::array();  // the first key's values as written (cells' "keys" hold the same text)
    for (const auto& v : a.values.front()) vals.push_back(v.text);
    ax["values"] = vals;
    axes.push_back(ax);
  }
  top["axes"] = axes;
  top["cells"] = cells;
  write_file_atomic(f.out / "matrix.csv", csv.str());
  write_file_atomic(f.out / "matrix.json", top.dump(1) + "\n");
}

}  // namespace

// ------------------------------------------------------------------ identity

namespace {

// Content hash of a file, once per process (libraries are hashed for every cell).
std::string file_hash(const fs::path& p) {
  static std::map<std::string, std::string> cache;
  auto [it, fresh] = cache.emplace(p.string(), "");
  if (fresh) it->second = hex(fnv1a(read_file(p)));
  return it->second;
}

// Input files change between calls (a stage rewrites its packing): cached by their name with
// the identity of their bytes on disk (device, inode, size, modification time in ns), so that a
// file rewritten is hashed again while a matrix of 100 000 cells on one packing reads it once.
// Read as every input is (a regular file below the packing files' limit).
std::string input_file_hash(const fs::path& p) {
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) return hex(fnv1a(read_input_file(p, "input file", kMaxPackingBytes)));
  std::ostringstream id;
  id << p.string() << '\n' << st.st_dev << ' ' << st.st_ino << ' ' << st.st_size << ' ' << st.st_mtim.tv_sec << '.'
     << st.st_mtim.tv_nsec << ' ' << st.st_ctim.tv_sec << '.' << st.st_ctim.tv_nsec;
  static std::map<std::string, std::string> cache;
  if (auto it = cache.find(id.str()); it != cache.end()) return it->second;
  const std::string h = hex(fnv1a(read_input_file(p, "input file", kMaxPackingBytes)));
  cache.emplace(id.str(), h);
  return h;
}

}  // namespace

// The framework's own libraries (libliquefy*.so beside the core library): a change in the
// scheduler or the fluid numerics changes results as surely as a plugin's. Not the commit
// label's library (libliquefy-commit.so): a new commit of the same code is the same build.
const std::vector<fs::path>& core_libraries() {
  static const std::vector<fs::path> libs = [] {
    std::vector<fs::path> out;
    Dl_info info;
    if (::dladdr(reinterpret_cast<void*>(&cell_hash), &info) && info.dli_fname) {
      const fs::path dir = fs::path(info.dli_fname).parent_path();
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string n = e.path().filename().string();
        if (n.rfind("libliquefy", 0) == 0 && n.find(".so") != std::string::npos &&
            n.rfind("libliquefy-commit.so", 0) != 0 && e.is_regular_file())
          out.push_back(e.path());
      }
      std::sort(out.begin(), out.end());
    }
    return out;
  }();
  return libs;
}


std::string cell_hash(const ResolvedScenario& s) {
  std::ostringstream o;
  for (const auto& lib : core_libraries()) o << "core " << lib.filename().string() << "=" << file_hash(lib) << "\n";
  for (const auto& sec : s.sections) {
    o << "[" << sec.name << "]\n";
    if (sec.plugin)
      o << "plugin=" << sec.plugin->manifest->name << " " << file_hash(sec.plugin->library) << "\n";
    for (const auto& [k, v] : sec.params.values()) {
      if ((sec.name == "solid" && k == "threads") || (sec.name == "run" && k == "progress_interval"))
        continue;  // scheduling, not identity
      const OptionSpec* spec = sec.plugin ? sec.plugin->options.find(k) : run_options().find(k);
      if (spec && spec->input_file && !std::get<std::string>(v).empty()) {
        // the file by its content, wherever it lies (a matrix folder may move)
        std::error_code ec;
        const fs::path p = sec.params.path(k);
        o << k << "#content=" << (fs::is_regular_file(p, ec) ? input_file_hash(p) : "missing") << "\n";
        continue;
      }
      o << k << "=" << format_value(v) << "\n";
    }
  }
  return hex(fnv1a(o.str()));
}

// ------------------------------------------------------------------ expectations

namespace {

double aggregate(std::vector<double> v, const std::string& how) {
  if (how == "min") return *std::min_element(v.begin(), v.end());
  if (how == "max") return *std::max_element(v.begin(), v.end());
  if (how == "median") {
    std::sort(v.begin(), v.end());
    const std::size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  }
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

std::string fmt(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

}  // namespace

std::vector<ExpectationRow> evaluate_expectations(const Matrix& m,
                                                  const std::vector<CellResult>& results) {
  std::vector<ExpectationRow> rows;
  for (const auto& x : m.expectations) {
    auto lookup_for = [&](std::size_t i) -> Expression::Lookup {
      return [&, i](const std::string& n) -> std::optional<ExprValue> {
        if (auto v = m.axis_value(m.cells[i], n)) return v;
        if (auto it = results[i].params.find(n); it != results[i].params.end()) return it->second;
        if (auto it = results[i].figures.find(n); it != results[i].figures.end()) return it->second;
        return std::nullopt;
      };
    };
    // Cells of the stage that the where clause keeps (it may read figures: only cells that
    // completed can be asked).
    std::vector<std::size_t> cells;
    for (std::size_t i = 0; i < m.cells.size(); ++i) {
      if (m.cells[i].stage != x.stage) continue;
      if (!x.where.empty()) {
        bool keep = false;
        try {
          keep = x.where.truth(lookup_for(i));
        } catch (const Error& e) {
          if (results[i].status == "completed") {
            rows.push_back({x.name, m.cells[i].name, "", "", false, e.what()});
            continue;
          }
          keep = true;  // cannot tell: the cell did not complete, reported below
        }
        if (!keep) continue;
      }
      cells.push_back(i);
    }
    if (cells.empty()) {
      rows.push_back({x.name, "(no cell)", "", "", false,
                      "no cell of stage " + x.stage + " matches where = " + x.where.text()});
      continue;
    }
    // Groups: cells equal on every non-replica axis (and, for relations, not on `along`).
    std::map<std::vector<std::size_t>, std::vector<std::size_t>> groups;
    std::vector<std::vector<std::size_t>> order;
    for (std::size_t i : cells) {
      std::vector<std::size_t> key;
      for (std::size_t a = 0; a < m.axes.size(); ++a) {
        const bool skip = (m.axes[a].replica && x.aggregate != "each") ||
                          (x.kind != "cell" && m.axes[a].name == x.along);
        key.push_back(skip ? npos : m.cells[i].choice[a]);
      }
      if (!groups.count(key)) order.push_back(key);
      groups[key].push_back(i);
    }
    auto group_name = [&](const std::vector<std::size_t>& members, bool drop_along) {
      std::string s;
      const MatrixCell& c = m.cells[members.front()];
      for (std::size_t a = 0; a < m.axes.size(); ++a) {
        if (c.choice[a] == npos) continue;
        if (m.axes[a].replica && (x.aggregate != "each")) continue;
        if (drop_along && m.axes[a].name == x.along) continue;
        s += (s.empty() ? "" : " ") + m.axes[a].name + "=" + m.axes[a].labels[c.choice[a]];
      }
      if (members.size() > 1 && !drop_along) s += " (" + x.aggregate + " of " + std::to_string(members.size()) + ")";
      return s.empty() ? std::string("all") : s;
    };
    // Value of a set of replicas: every member must have completed.
    auto value_of = [&](const std::vector<std::size_t>& members, double& v, std::string& why) {
      std::vector<double> vals;
      for (std::size_t i : members) {
        if (results[i].status != "completed") {
          why = "not evaluated: cell " + m.cells[i].name + " " + results[i].status +
                (results[i].error.empty() ? "" : " (" + results[i].error + ")");
          return false;
        }
        for (const auto& n : x.value.names()) {
          if (m.axis_value(m.cells[i], n) || results[i].params.count(n) || results[i].figures.count(n))
            continue;
          std::vector<std::string> have;
          for (const auto& kv : results[i].figures) have.push_back(kv.first);
          const std::string hint = closest_match(n, have);
          why = x.value.where() + ": figure '" + n + "' is not in the summary.json of cell " +
                m.cells[i].name + (hint.empty() ? "" : " (closest: " + hint + ")");
          return false;
        }
        try {
          vals.push_back(x.value.number(lookup_for(i)));
        } catch (const Error& e) {
          why = e.what();
          return false;
        }
      }
      v = aggregate(vals, x.aggregate);
      return true;
    };
    if (x.outcome == "failed") {
      for (std::size_t i : cells) {
        const auto& r = results[i];
        ExpectationRow row{x.name, m.cells[i].name, r.status, "failed" + (x.message.empty() ? "" : " (" + x.message + ")"),
                           false, r.error};
        row.pass = (r.status == "failed" || r.status == "crashed") &&
                   (x.message.empty() || r.error.find(x.message) != std::string::npos);
        if (r.status == "completed") row.detail = "completed, but must fail";
        rows.push_back(row);
      }
      continue;
    }
    if (x.kind == "cell") {
      for (const auto& key : order) {
        const auto& members = groups[key];
        ExpectationRow row{x.name, group_name(members, false), "", "", false, ""};
        double v = 0;
        if (!value_of(members, v, row.detail)) {
          rows.push_back(row);
          continue;
        }
        row.value = fmt(v);
        bool pass = std::isfinite(v);
        std::vector<std::string> want;
        try {
          auto L = lookup_for(members.front());
          if (!x.equals.empty()) {
            const double e = x.equals.number(L);
            const double tol = std::max(x.abs_tol.value_or(0.0), x.rel_tol.value_or(0.0) * std::abs(e));
            pass = pass && std::abs(v - e) <= tol;
            want.push_back(fmt(e) + " +- " + fmt(tol));
            row.detail = "deviation " + fmt(e != 0 ? (v - e) / std::abs(e) * 100 : v - e) +
                         (e != 0 ? " %" : "");
          }
          if (!x.min.empty()) {
            const double lo = x.min.number(L);
            pass = pass && v >= lo;
            want.push_back(">= " + fmt(lo));
          }
          if (!x.max.empty()) {
            const double hi = x.max.number(L);
            pass = pass && v <= hi;
            want.push_back("<= " + fmt(hi));
          }
        } catch (const Error& e) {
          pass = false;
          row.detail = e.what();
        }
        for (const auto& w : want) row.expected += (row.expected.empty() ? "" : ", ") + w;
        row.pass = pass;
        rows.push_back(row);
      }
      continue;
    }
    // Relations along an axis, per group of the other axes.
    const MatrixAxis* along = m.find_axis(x.along);
    const std::size_t ai = static_cast<std::size_t>(along - m.axes.data());
    for (const auto& key : order) {
      const auto& members = groups[key];
      std::map<std::size_t, std::vector<std::size_t>> by_value;  // along index -> replicas
      for (std::size_t i : members) by_value[m.cells[i].choice[ai]].push_back(i);
      std::vector<std::pair<double, double>> pts;  // (x, value)
      ExpectationRow row{x.name, group_name(members, true), "", "", false, ""};
      bool ok = true;
      for (const auto& [vi, reps] : by_value) {
        double v = 0;
        if (!value_of(reps, v, row.detail)) {
          ok = false;
          break;
        }
        pts.push_back({std::strtod(along->values[0][vi].text.c_str(), nullptr), v});
      }
      if (!ok) {
        rows.push_back(row);
        continue;
      }
      std::sort(pts.begin(), pts.end());
      std::string vals;
      for (const auto& [px, pv] : pts) vals += (vals.empty() ? "" : " ") + fmt(pv);
      row.value = vals;
      if (x.kind == "scaling") {
        const double e = x.exponent.value_or(1.0);
        const auto [x0, v0] = pts.front();
        double worst = 0;
        bool pass = pts.size() >= 2 && v0 != 0 && x0 != 0;
        for (const auto& [px, pv] : pts) {
          const double want = std::pow(px / x0, e), got = pv / v0;
          const double dev = std::abs(got / want - 1);
          if (!(dev <= *x.rel_tol)) pass = false;
          worst = std::max(worst, std::isfinite(dev) ? dev : 1e300);
        }
        row.expected = "value ~ " + x.along + "^" + fmt(e) + " +- " + fmt(*x.rel_tol * 100) + " %";
        row.detail = pts.size() < 2 ? "needs two values along " + x.along
                     : v0 == 0        ? "the reference value at " + x.along + " = " + fmt(x0) + " is 0: no ratio"
                     : x0 == 0        ? "the reference " + x.along + " is 0: no ratio"
                                      : "worst ratio deviation " + fmt(worst * 100) + " %";
        row.pass = pass;
      } else if (x.kind == "monotonic") {
        // Strictly, or within the slack abs_tol when one is given.
        const double slack = x.abs_tol.value_or(0.0);
        bool pass = pts.size() >= 2;
        if (!pass) row.detail = "needs two values along " + x.along;
        for (std::size_t k = 1; k < pts.size(); ++k) {
          const double d = (pts[k].second - pts[k - 1].second) * (x.direction == "increasing" ? 1 : -1);
          if (slack > 0 ? d < -slack : !(d > 0)) {
            pass = false;
            row.detail = "breaks at " + x.along + " = " + fmt(pts[k].first);
          }
        }
        row.expected = x.direction + " along " + x.along + (slack > 0 ? " (slack " + fmt(slack) + ")" : " (strictly)");
        row.pass = pass;
      } else {  // threshold
        bool pass = true;
        std::size_t below = 0, above = 0;
        for (const auto& pt : pts) (pt.first < *x.at ? below : above)++;
        if ((x.below_max && below == 0) || (x.above_min && above == 0)) {
          pass = false;
          row.detail = "no value of " + x.along + (below == 0 ? " below " : " at or above ") + fmt(*x.at);
        }
        for (std::size_t k = 0; k < pts.size(); ++k) {
          const auto [px, pv] = pts[k];
          if (px < *x.at && x.below_max && !(pv < *x.below_max)) {
            pass = false;
            row.detail += (row.detail.empty() ? "" : "; ") + x.along + " = " + fmt(px) + ": " + fmt(pv) +
                          " not below " + fmt(*x.below_max);
          }
          if (px >= *x.at && x.above_min && !(pv > *x.above_min)) {
            pass = false;
            row.detail += (row.detail.empty() ? "" : "; ") + x.along + " = " + fmt(px) + ": " + fmt(pv) +
                          " not above " + fmt(*x.above_min);
          }
        }
        row.expected = (x.below_max ? "< " + fmt(*x.below_max) + " below " : std::string()) +
                       (x.above_min ? "> " + fmt(*x.above_min) + " from " : std::string()) +
                       x.along + " = " + fmt(*x.at);
        row.pass = pass;
      }
      rows.push_back(row);
    }
  }
  return rows;
}

namespace {
// Cells that an `outcome = failed` expectation asks to fail, and that did: not a failure of the
// matrix (the stability tests' unstable side).
std::size_t expected_failures(const Matrix& m, const std::vector<ExpectationRow>& rows,
                              const std::vector<CellResult>& res) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < m.cells.size(); ++i) {
    if (res[i].status == "completed") continue;
    n += std::any_of(m.expectations.begin(), m.expectations.end(), [&](const Expectation& x) {
      return x.outcome == "failed" && x.stage == m.cells[i].stage &&
             std::any_of(rows.begin(), rows.end(), [&](const ExpectationRow& r) {
               return r.expectation == x.name && r.subject == m.cells[i].name && r.pass;
             });
    });
  }
  return n;
}
}  // namespace

std::string format_expectations(const std::vector<ExpectationRow>& rows) {
  std::size_t w[4] = {11, 7, 5, 8};
  for (const auto& r : rows) {
    w[0] = std::max(w[0], r.expectation.size());
    w[1] = std::max(w[1], r.subject.size());
    w[2] = std::max(w[2], std::min<std::size_t>(r.value.size(), 40));
    w[3] = std::max(w[3], r.expected.size());
  }
  std::ostringstream o;
  auto pad = [](const std::string& s, std::size_t n) {
    return s.size() >= n ? s : s + std::string(n - s.size(), ' ');
  };
  o << pad("expectation", w[0]) << "  " << pad("subject", w[1]) << "  " << pad("value", w[2]) << "  "
    << pad("expected", w[3]) << "  result\n";
  for (const auto& r : rows)
    o << pad(r.expectation, w[0]) << "  " << pad(r.subject, w[1]) << "  " << pad(r.value, w[2]) << "  "
      << pad(r.expected, w[3]) << "  " << (r.pass ? "pass" : "FAIL")
      << (r.detail.empty() ? "" : "  " + r.detail) << "\n";
  return o.str();
}

// ------------------------------------------------------------------ running

namespace {

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop(int) { g_stop = 1; }

const char* signal_name(int s) {
  switch (s) {
    case SIGSEGV: return "SIGSEGV";
    case SIGABRT: return "SIGABRT";
    case SIGKILL: return "SIGKILL";
    case SIGTERM: return "SIGTERM";
    case SIGINT: return "SIGINT";
    case SIGFPE: return "SIGFPE";
    case SIGBUS: return "SIGBUS";
    case SIGILL: return "SIGILL";
    default: return "signal";
  }
}

std::string last_error_line(const fs::path& log) {
  std::ifstream in(log);
  std::string line, last;
  while (std::getline(in, line))
    if (line.find("error") != std::string::npos) last = line;
  const std::string tag = "liquefy: error: ";
  if (auto p = last.find(tag); p != std::string::npos) last = last.substr(p + tag.size());
  return last;
}

// One cell, in this process (a runner's child or a SLURM array task).
int run_one_cell(const Matrix& m, const MatrixCell& c, const Folder& f, const PluginRegistry& reg,
                 int threads, bool retry_failed) {
  std::error_code ec;
  fs::create_directories(f.out / c.stage, ec);
  FileLock lock(f.cell_lock(c), true);
  if (!lock.ok()) {
    std::cerr << "matrix: cell " << c.stage << "/" << c.name
              << " is being run by another task; left to it\n";
    return 0;
  }
  const fs::path dir = m.cell_dir(c, f.out);
  for (const auto& [st, name] : c.upstream) {
    const MatrixCell* up = m.find_cell(st, name);
    CellRecord r = read_record(f.state(*up));
    if (r.status != "completed") {
      std::cerr << "matrix: cell " << c.stage << "/" << c.name << " needs " << st << "/" << name
                << ", which has not completed (" << (r.status.empty() ? "not run" : r.status)
                << "); run its stage first\n";
      return 1;
    }
  }
  Prepared p = prepare(m, c, f.out, reg, threads);
  CellRecord rec = read_record(f.state(c));
  if (finished(rec, p.hash, retry_failed)) {
    std::cerr << "matrix: cell " << c.stage << "/" << c.name << " is up to date (" << rec.status
              << ")\n";
    return 0;
  }
  CellRecord r{"running", "", p.hash, 0};
  const auto t0 = Clock::now();
  int code = 0;
  // A cell that stopped part way (SIGTERM from a batch system's time limit, Ctrl-C, a SIGKILL
  // after a checkpoint) with these very inputs continues from its checkpoint.
  bool resumed = false, foreign = false;
  const bool retry = retry_failed && (rec.status == "failed" || rec.status == "crashed");
  if (resumable(dir) && !retry) {  // (a retry starts afresh)
    // the same cell: its identity (values, input files' content, libraries; not the scheduling
    // keys, threads and progress_interval) as the folder's resolved.ini gives it
    bool same = false;
    try {
      same = cell_hash(resolve_scenario(load_scenario(dir / "resolved.ini"), reg)) == p.hash;
    } catch (const std::exception&) {
    }
    if (!same)
      std::cerr << "matrix: cell " << c.stage << "/" << c.name
                << ": its checkpoint is for other inputs; running it again from the start\n";
    if (same) {
      try {
        resume_run(dir, reg, true);
        r.status = "completed";
        resumed = true;
      } catch (const ResumeRefused& e) {
        std::cerr << "matrix: cell " << c.stage << "/" << c.name << ": " << e.what()
                  << "; running it again from the start\n";
      } catch (const std::exception& e) {
        r.status = "failed";
        r.error = e.what();
        code = 1;
        resumed = true;
        std::cerr << "liquefy: error: " << e.what() << "\n";
      }
    }
  }
  if (!resumed) try {
    // A stale folder (other inputs, or a run that stopped) is the matrix's own: replaced, when it
    // is a run folder (its marker) or holds the matrix's record of the cell (cell.json, which the
    // runner writes into every cell folder it made, a matrix of a liquefy before the marker
    // included); a symlink, a file or a folder of the user's is refused and left untouched.
    if (fs::symlink_status(dir, ec).type() != fs::file_type::not_found) {
      const bool ours = fs::is_directory(fs::symlink_status(dir, ec)) &&
                        fs::is_regular_file(fs::symlink_status(f.state(c), ec));
      if (!ours) {
        try {
          check_replaceable(dir, "matrix cell " + c.stage + "/" + c.name);
        } catch (const Error&) {
          foreign = true;
          throw;
        }
      }
    }
    fs::remove_all(dir, ec);
    if (ec) throw Error("cannot replace the cell folder " + dir.string() + ": " + ec.message());
    Summary s = run_resolved(p.resolved, reg, dir, false, true);
    r.status = "completed";
  } catch (const std::exception& e) {
    r.status = "failed";
    r.error = e.what();
    code = 1;
    std::cerr << "liquefy: error: " << e.what() << "\n";
  }
  r.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (foreign) return code;  // (nothing is written into a folder that is not the matrix's)
  fs::create_directories(dir, ec);
  write_record(f.state(c), c, r);
  return code;
}

struct Running {
  pid_t pid;
  std::size_t cell;
  Clock::time_point start;
};

}  // namespace

WallEstimates::WallEstimates(const Matrix& m, const std::vector<CellResult>& res) : m_(m), res_(res) {}

double WallEstimates::measured(const CellResult& r) {
  auto figure = [&](const char* k) {
    auto it = r.figures.find(k);
    const double* v = it == r.figures.end() ? nullptr : std::get_if<double>(&it->second);
    return v ? *v : 0.0;
  };
  return std::max(r.wall_s, figure("performance.init_wall_s") + figure("performance.run_wall_s"));
}

const WallEstimates::Sum* WallEstimates::find(const std::map<std::string, Sum>& sums, const std::string& k) {
  auto it = sums.find(k);
  return it == sums.end() ? nullptr : &it->second;
}

std::string WallEstimates::kind(std::size_t i) const {
  auto it = res_[i].params.find("fluid.plugin");
  return m_.cells[i].stage + "/" + (it == res_[i].params.end() ? std::string() : to_string(it->second));
}

void WallEstimates::add(std::size_t i) {
  const CellResult& r = res_[i];
  const double w = measured(r);
  if (r.status != "completed" || !(w > 0)) return;
  for (Sum* s : {&by_kind_[kind(i)], &by_stage_[m_.cells[i].stage]}) {
    s->measured += w;
    ++s->n;
    if (r.estimate_s > 0) {
      s->measured_estimated += w;
      s->estimated += r.estimate_s;
    }
  }
  ++n_;
}

double WallEstimates::estimate(std::size_t i) const {
  const double e = res_[i].estimate_s;
  const Sum* kind_sum = find(by_kind_, kind(i));
  const Sum* stage_sum = find(by_stage_, m_.cells[i].stage);
  // Scaled by the completed cells that had an estimate; else the completed cells' mean wall.
  if (e > 0)
    for (const Sum* s : {kind_sum, stage_sum})
      if (s && s->estimated > 0) return e * s->measured_estimated / s->estimated;
  for (const Sum* s : {kind_sum, stage_sum})
    if (s) return s->measured / static_cast<double>(s->n);
  return e;  // 0: unknown until its upstream stage ran
}

std::string WallEstimates::origin() const {
  if (n_ == 0) return "check's estimate, initialisation excluded";
  return "calibrated on the wall times of " + std::to_string(n_) +
         " completed cells, per stage and fluid model";
}

int run_matrix(const fs::path& file, const MatrixRunOptions& opt, const PluginRegistry& reg) {
  using Mode = MatrixRunOptions::Mode;
  Matrix m = load_matrix(file);
  m.sets = opt.sets;
  for (const auto& s : opt.sets) {
    const std::string key = s.substr(0, s.find('='));
    for (const auto& a : m.axes)
      if (std::find(a.keys.begin(), a.keys.end(), key) != a.keys.end())
        throw Error("--set " + s + ": " + key + " is swept by [axis." + a.name + "] (" + a.origin.describe() +
                    "); the cells' names and matrix.csv would show values they did not run with");
  }
  const fs::path out = opt.out.empty() ? fs::path("runs") / file.stem() : opt.out;
  Folder f{m, out};

  // ---- one cell (a child of the runner, or a SLURM array task)
  if (opt.mode == Mode::Cell) {
    const MatrixCell* c = nullptr;
    if (!opt.cell.empty()) {
      auto slash = opt.cell.find('/');
      const std::string st = slash == std::string::npos ? "main" : opt.cell.substr(0, slash);
      const std::string name = slash == std::string::npos ? opt.cell : opt.cell.substr(slash + 1);
      c = m.find_cell(st, name);
      if (!c) throw Error(file.string() + ": no cell " + st + "/" + name + " (liquefy matrix FILE --list shows them)");
    } else {
      const std::string st = opt.stage.empty() ? "main" : opt.stage;
      for (const auto& cell : m.cells)
        if (cell.stage == st && static_cast<long>(cell.index) == opt.cell_index) c = &cell;
      if (!c)
        throw Error(file.string() + ": stage " + st + " has no cell " + std::to_string(opt.cell_index));
    }
    f.claim();
    FileLock shared;
    if (!opt.under_runner) {
      shared = FileLock(f.lock_file(), false);
      if (!shared.ok())
        throw Error("matrix folder " + out.string() +
                    " is held by a local runner (liquefy matrix); run the cells there or stop it");
    }
    const int threads = opt.threads > 0 ? opt.threads : auto_threads(m, 1);
    return run_one_cell(m, *c, f, reg, threads, opt.retry_failed);
  }

  for (const auto& p : opt.only) {
    if (p.empty()) throw Error("--only needs a cell name or shell pattern (e.g. 'dpp-G0.3-*')");
    MatrixRunOptions one;
    one.only = {p};
    if (std::none_of(m.cells.begin(), m.cells.end(), [&](const MatrixCell& c) { return selected(one, c); }))
      throw Error(file.string() + ": --only " + p + " matches no cell (NAME or STAGE/NAME; liquefy matrix " +
                  file.string() + " --list shows them)");
  }

  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::size_t stage_max = 0;
  for (const auto& st : m.stages) {
    std::size_t n = 0;
    for (const auto& c : m.cells) n += c.stage == st.name;
    stage_max = std::max(stage_max, n);
  }
  const int jobs = opt.jobs > 0 ? opt.jobs
                                : std::max(1, std::min(cores, static_cast<int>(stage_max)));
  const int threads = opt.threads > 0 ? opt.threads : auto_threads(m, jobs);

  if (opt.mode == Mode::List || opt.mode == Mode::Gather) {
    f.claim(false);
    Plan plan = validate(m, f, reg, threads, opt.mode == Mode::List);
    auto res = fs::exists(out) ? gather(m, f, plan, reg, threads) : plan.results;
    if (opt.mode == Mode::List) {
      WallEstimates walls(m, res);
      for (std::size_t i = 0; i < m.cells.size(); ++i) walls.add(i);
      double left = 0;
      for (std::size_t i = 0; i < m.cells.size(); ++i)
        if ((res[i].status == "pending" || res[i].status == "running") && selected(opt, m.cells[i]))
          left += walls.estimate(i);
      std::cout << "matrix " << file.string() << (m.title.empty() ? "" : ": " + m.title) << "\n"
                << "folder " << out.string() << "\n";
      if (left > 0)
        std::cout << "cells to run: estimated " << format_hms(left / jobs) << " at " << jobs
                  << " at a time (" << walls.origin() << ")\n";
      for (std::size_t i = 0; i < m.cells.size(); ++i) {
        const double e = walls.estimate(i);
        const std::string when = res[i].status == "completed"
                                     ? "took " + format_hms(WallEstimates::measured(res[i]))
                                     : (e > 0 ? "est. " + format_hms(e) : std::string());
        std::cout << "  " << std::left << std::setw(8) << m.cells[i].stage << " " << std::setw(40)
                  << m.cells[i].name << " " << std::setw(10) << res[i].status << " " << when
                  << (res[i].error.empty() ? "" : "  " + res[i].error)
                  << (selected(opt, m.cells[i]) ? "" : "  (not in --only)") << "\n";
      }
      return 0;
    }
    if (!fs::exists(out)) throw Error("matrix folder " + out.string() + " does not exist: nothing to gather");
    write_results(m, f, res);
    auto rows = evaluate_expectations(m, res);
    std::size_t done = 0, failed = 0, bad = 0;
    for (const auto& r : res) done += r.status == "completed", failed += r.status == "failed" || r.status == "crashed";
    for (const auto& r : rows) bad += !r.pass;
    if (!rows.empty()) {
      std::cout << format_expectations(rows);
      write_expectations(out, rows);
    }
    std::cout << "matrix: " << done << "/" << res.size() << " cells completed, " << failed
              << " failed; " << rows.size() - bad << "/" << rows.size()
              << " expectations hold; results in " << (out / "matrix.csv").string() << "\n";
    return done + expected_failures(m, rows, res) == res.size() && bad == 0 ? 0 : 1;
  }

  // ---- the local runner and the SLURM submitter: one at a time per folder
  f.claim();
  FileLock lock(f.lock_file(), true);
  if (!lock.ok())
    throw Error("matrix folder " + out.string() + " is in use by another runner or by its SLURM "
                "tasks (" + (f.lock_file()).string() + "); wait for it, or use --out DIR");
  Plan plan = validate(m, f, reg, threads, true, /*dry_setup=*/true);

  if (opt.mode == Mode::Submit) {
    const fs::path sdir = out / "slurm";
    std::error_code ec;
    fs::create_directories(sdir, ec);
    fs::create_directories(out / "logs" / "slurm", ec);
    const fs::path self = fs::absolute(opt.self), mf = fs::absolute(file), od = fs::absolute(out);
    std::map<std::string, std::string> job_of;
    std::ofstream jobs_txt(sdir / "jobs.txt", std::ios::app);
    int submitted = 0;
    for (const auto& st : m.stages) {
      std::vector<std::size_t> idx;
      bool upstream_submitted = false;
      for (const auto& n : st.needs) upstream_submitted = upstream_submitted || job_of.count(n);
      for (std::size_t i = 0; i < m.cells.size(); ++i) {
        const MatrixCell& c = m.cells[i];
        if (c.stage != st.name || !selected(opt, c)) continue;
        const bool known = !plan.hashes[i].empty();
        if (known && !upstream_submitted && finished(read_record(f.state(c)), plan.hashes[i], opt.retry_failed))
          continue;
        idx.push_back(c.index);
      }
      if (idx.empty()) {
        std::cout << "stage " << st.name << ": every cell is done\n";
        continue;
      }
      std::string array;
      for (std::size_t k = 0; k < idx.size(); ++k) array += (k ? "," : "") + std::to_string(idx[k]);
      const fs::path script = sdir / (st.name + ".sh");
      std::ostringstream sh;
      sh << "#!/bin/bash\n# liquefy matrix " << mf.string() << ", stage " << st.name
         << ": one array task per cell (a done cell returns at once)\n"
         << "#SBATCH --job-name=liquefy-" << file.stem().string() << "-" << st.name << "\n"
         << "#SBATCH --array=" << array << "\n"
         << "#SBATCH --cpus-per-task=" << threads << "\n"
         << "#SBATCH --output=" << (od / "logs" / "slurm" / (st.name + "-%a.txt")).string() << "\n"
         << "#SBATCH --chdir=" << fs::current_path().string() << "\n"
         << "exec " << self.string() << " matrix " << mf.string() << " --out " << od.string()
         << " --stage " << st.name << " --cell-index \"$SLURM_ARRAY_TASK_ID\" --threads " << threads
         << (opt.retry_failed ? " --retry-failed" : "") << [&] {
              std::string a;
              for (const auto& s : opt.sets) a += " --set '" + s + "'";
              return a;
            }() << "\n";
      write_file_atomic(script, sh.str());
      fs::permissions(script, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
      std::string cmd = "sbatch --parsable";
      std::string deps;
      for (const auto& n : st.needs)
        if (job_of.count(n)) deps += ":" + job_of[n];
      if (!deps.empty()) cmd += " --dependency=afterany" + deps;
      for (const auto& a : opt.sbatch_args) cmd += " '" + a + "'";
      cmd += " '" + script.string() + "' 2>&1";
      FILE* p = ::popen(cmd.c_str(), "r");
      if (!p) throw Error("cannot start sbatch: " + std::string(std::strerror(errno)));
      std::string reply;
      char buf[256];
      while (std::fgets(buf, sizeof buf, p)) reply += buf;
      const int rc = ::pclose(p);
      while (!reply.empty() && (reply.back() == '\n' || reply.back() == ' ')) reply.pop_back();
      if (rc != 0)
        throw Error("sbatch refused stage " + st.name + " (" + cmd + "): " +
                    (reply.empty() ? "no output; is SLURM installed and running?" : reply));
      const std::string id = reply.substr(0, reply.find(';'));
      job_of[st.name] = id;
      jobs_txt << st.name << " " << id << " " << array << "\n";
      std::cout << "stage " << st.name << ": job " << id << ", " << idx.size() << " array tasks ("
                << threads << " CPU each)" << (deps.empty() ? "" : ", after" + deps) << "\n";
      ++submitted;
    }
    std::cout << "submitted " << submitted << " job array(s); when they finish: liquefy matrix "
              << file.string() << " --out " << out.string() << " --gather\n";
    return 0;
  }

  // ---- local runner
  std::vector<std::size_t> todo;
  std::vector<CellResult> res = gather(m, f, plan, reg, threads);
  std::size_t done_before = 0, left_out = 0;
  for (std::size_t i = 0; i < m.cells.size(); ++i) {  // stages in run order
    // A cell reading a cell that will run now cannot be known to be done: its input changes.
    bool upstream_runs = false;
    for (const auto& [st, name] : m.cells[i].upstream) {
      const std::size_t ui = static_cast<std::size_t>(m.find_cell(st, name) - m.cells.data());
      upstream_runs = upstream_runs || std::find(todo.begin(), todo.end(), ui) != todo.end();
    }
    if (upstream_runs) plan.hashes[i].clear();  // decided when its inputs exist
    const bool known = !plan.hashes[i].empty();
    if (known && finished(read_record(f.state(m.cells[i])), plan.hashes[i], opt.retry_failed)) {
      ++done_before;
      continue;
    }
    if (!selected(opt, m.cells[i])) {  // --only: left as it is
      ++left_out;
      continue;
    }
    todo.push_back(i);
  }
  // Wall-time estimates, calibrated on the cells completed before and as cells complete now.
  WallEstimates walls(m, res);
  for (std::size_t i = 0; i < m.cells.size(); ++i)
    if (std::find(todo.begin(), todo.end(), i) == todo.end()) walls.add(i);
  std::map<std::string, std::size_t> stage_done;  // cells of each stage completed by this runner
  double total_est = 0;
  std::size_t unknown = 0;
  for (std::size_t i : todo) {
    total_est += walls.estimate(i);
    unknown += walls.estimate(i) <= 0 && !m.cells[i].upstream.empty();
  }
  std::cout << "matrix " << file.string() << (m.title.empty() ? "" : ": " + m.title) << "\n"
            << "  " << m.cells.size() << " cells, " << done_before << " done, " << todo.size()
            << " to run"
            << (left_out ? ", " + std::to_string(left_out) + " left out by --only" : std::string()) << "; " << jobs << " at a time, " << threads << " thread(s) each; estimated "
            << format_hms(total_est / jobs) << " (" << walls.origin()
            << (unknown ? "; " + std::to_string(unknown) + " cells known only once their inputs exist" : "")
            << ")\n"
            << "  folder " << out.string() << std::endl;

  std::signal(SIGINT, on_stop);
  std::signal(SIGTERM, on_stop);
  std::vector<Running> running;
  std::vector<bool> blocked(m.cells.size(), false);
  std::vector<std::string> blocked_why(m.cells.size());
  std::size_t finished_n = 0, failed_n = 0;
  auto t_start = Clock::now(), t_last = t_start;
  auto progress = [&] {
    double left = 0;
    std::size_t unknown_left = 0;
    for (std::size_t i : todo) {
      double e = walls.estimate(i);
      if (e <= 0 && !m.cells[i].upstream.empty()) ++unknown_left;
      for (const auto& r : running)
        if (r.cell == i) e = std::max(0.0, e - std::chrono::duration<double>(Clock::now() - r.start).count());
      left += e;
    }
    std::cout << "matrix: " << done_before + finished_n << "/" << m.cells.size() << " done ("
              << failed_n << " failed), " << running.size() << " running, " << todo.size() - running.size()
              << " waiting" << (left_out ? ", " + std::to_string(left_out) + " left out by --only" : std::string())
              << ", ETA " << format_hms(left / jobs)
              << (unknown_left ? " + " + std::to_string(unknown_left) + " cells not yet estimated" : "")
              << std::endl;
  };
  bool changed = true;  // a launch pass is needed: at the start and after each cell ends
  while ((!todo.empty() || !running.empty()) && !g_stop) {
    // Launch what can run (states from memory: res is updated as cells end).
    for (std::size_t k = 0; changed && k < todo.size() && static_cast<int>(running.size()) < jobs; ++k) {
      const std::size_t i = todo[k];
      if (std::any_of(running.begin(), running.end(), [&](const Running& r) { return r.cell == i; }))
        continue;
      const MatrixCell& c = m.cells[i];
      bool ready = true, broken = false;
      std::string why;
      for (const auto& [st, name] : c.upstream) {
        const MatrixCell* up = m.find_cell(st, name);
        const std::size_t ui = static_cast<std::size_t>(up - m.cells.data());
        const std::string s = res[ui].status == "pending" ? std::string() : res[ui].status;
        const bool pending = std::find(todo.begin(), todo.end(), ui) != todo.end();
        if (pending && !blocked[ui]) ready = false;  // it runs first (its old output is stale)
        if (s != "completed") {
          ready = false;
          if (!pending || blocked[ui]) broken = true, why = st + "/" + name + " " + (s.empty() ? "did not run" : s);
        }
      }
      if (broken) {
        blocked[i] = true;
        blocked_why[i] = "needs " + why;
        res[i].status = "blocked";
        res[i].error = blocked_why[i];
        std::cout << "matrix: " << c.stage << "/" << c.name << " blocked: needs " << why << std::endl;
        todo.erase(todo.begin() + static_cast<long>(k));
        --k;
        continue;
      }
      if (!ready) continue;
      if (plan.hashes[i].empty()) {
        plan.hashes[i] = prepare(m, c, out, reg, threads).hash;
        if (finished(read_record(f.state(c)), plan.hashes[i], opt.retry_failed)) {
          ++done_before;
          res[i] = gather_cell(m, f, plan, i, reg, threads);
          walls.add(i);
          todo.erase(todo.begin() + static_cast<long>(k));
          --k;
          continue;
        }
      }
      std::error_code ec;
      fs::create_directories(f.log(c).parent_path(), ec);
      const std::string log = f.log(c).string();
      std::vector<std::string> args = {opt.self.string(), "matrix", file.string(), "--out", out.string(),
                                       "--cell", c.stage + "/" + c.name, "--threads",
                                       std::to_string(threads), "--under-runner"};
      if (opt.retry_failed) args.push_back("--retry-failed");
      for (const auto& s : opt.sets) args.insert(args.end(), {"--set", s});
      std::cout.flush();
      pid_t pid = ::fork();
      if (pid < 0) throw Error("cannot start a cell process: " + std::string(std::strerror(errno)));
      if (pid == 0) {
        int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
          ::dup2(fd, 1);
          ::dup2(fd, 2);
          ::close(fd);
        }
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        ::execv(argv[0], argv.data());
        std::perror("execv");
        ::_exit(127);
      }
      running.push_back({pid, i, Clock::now()});
    }
    changed = false;
    if (running.empty()) {
      if (!todo.empty()) {  // nothing runnable and nothing running: a dependency never completes
        for (std::size_t i : todo) {
          res[i].status = "blocked";
          res[i].error = "its upstream cells did not complete";
        }
        todo.clear();
      }
      break;
    }
    // Reap.
    int st = 0;
    pid_t pid = ::waitpid(-1, &st, WNOHANG);
    if (pid <= 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    } else {
      auto it = std::find_if(running.begin(), running.end(), [&](const Running& r) { return r.pid == pid; });
      if (it != running.end()) {
        const std::size_t i = it->cell;
        const MatrixCell& c = m.cells[i];
        const double wall = std::chrono::duration<double>(Clock::now() - it->start).count();
        std::error_code ec;
        running.erase(it);
        todo.erase(std::find(todo.begin(), todo.end(), i));
        CellRecord rec = read_record(f.state(c));
        const int sig = WIFSIGNALED(st) ? WTERMSIG(st) : 0;
        if (sig == SIGINT || sig == SIGTERM || sig == SIGKILL || sig == SIGHUP) {
          // Stopped from outside (Ctrl-C, a scheduler, the OOM killer): not the cell's fault, so
          // nothing is recorded and the next run starts it again.
          ++finished_n;
          ++failed_n;
          std::cout << "[" << done_before + finished_n << "/" << m.cells.size() << "] " << c.stage << "/"
                    << c.name << " stopped by " << signal_name(sig) << "; it reruns next time" << std::endl;
          res[i] = gather_cell(m, f, plan, i, reg, threads);
          changed = true;
          continue;
        }
        if (WIFSIGNALED(st) || rec.status == "running" || rec.status.empty()) {
          rec.status = WIFSIGNALED(st) ? "crashed" : "failed";
          rec.error = WIFSIGNALED(st) ? std::string("killed by ") + signal_name(WTERMSIG(st)) +
                                            " (signal " + std::to_string(WTERMSIG(st)) + ")"
                                      : "exit code " + std::to_string(WEXITSTATUS(st)) + ": " +
                                            last_error_line(f.log(c));
          rec.hash = plan.hashes[i];
          rec.wall_s = wall;
          fs::create_directories(m.cell_dir(c, out), ec);
          write_record(f.state(c), c, rec);
        } else if (WIFEXITED(st) && WEXITSTATUS(st) != 0 && rec.status == "completed") {
          rec.status = "failed";  // (recorded: a rerun must not take it for done)
          rec.error = "exit code " + std::to_string(WEXITSTATUS(st)) + ": " + last_error_line(f.log(c));
          write_record(f.state(c), c, rec);
        }
        ++finished_n;
        if (rec.status != "completed") ++failed_n;
        std::cout << "[" << done_before + finished_n << "/" << m.cells.size() << "] " << c.stage << "/"
                  << c.name << " " << rec.status << " in " << std::fixed << std::setprecision(1) << wall
                  << " s" << std::defaultfloat << (rec.error.empty() ? "" : ": " + rec.error) << std::endl;
        res[i] = gather_cell(m, f, plan, i, reg, threads);
        if (rec.status == "completed") {
          walls.add(i);
          ++stage_done[c.stage];
        }
        changed = true;
        // The first completed cell of a stage shows the figures its cells produce: a name that
        // an expectation reads and this cell (matching its where) lacks is said now, not after
        // hours of cells.
        if (rec.status == "completed" && stage_done[c.stage] == 1) {
          for (const auto& x : m.expectations) {
            if (x.stage != c.stage) continue;
            auto lookup = [&](const std::string& n) -> std::optional<ExprValue> {
              if (auto v = m.axis_value(c, n)) return v;
              if (auto p = res[i].params.find(n); p != res[i].params.end()) return p->second;
              if (auto q = res[i].figures.find(n); q != res[i].figures.end()) return q->second;
              return std::nullopt;
            };
            try {
              if (!x.where.empty() && !x.where.truth(lookup)) continue;
            } catch (const Error&) {
              continue;
            }
            for (const Expression* e : {&x.value, &x.equals, &x.min, &x.max})
              for (const auto& n : e->names()) {
                if (lookup(n)) continue;
                std::vector<std::string> have;
                for (const auto& kv : res[i].figures) have.push_back(kv.first);
                const std::string hint = closest_match(n, have);
                std::cout << "matrix: warning: " << e->where() << ": '" << n << "' is not in the summary of "
                          << c.stage << "/" << c.name << (hint.empty() ? "" : " (closest: " + hint + ")")
                          << "; [expect." << x.name << "] will fail unless other cells write it" << std::endl;
              }
          }
        }
        write_results(m, f, res);
      }
    }
    if (std::chrono::duration<double>(Clock::now() - t_last).count() >= opt.progress_interval && !opt.quiet) {
      t_last = Clock::now();
      progress();
    }
  }
  if (g_stop) {
    std::cout << "matrix: interrupted; stopping " << running.size() << " running cell(s)" << std::endl;
    for (const auto& r : running) ::kill(r.pid, SIGTERM);
    for (const auto& r : running) ::waitpid(r.pid, nullptr, 0);
  }
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  res = gather(m, f, plan, reg, threads);
  for (std::size_t b = 0; b < blocked.size(); ++b)
    if (blocked[b]) res[b].status = "blocked", res[b].error = blocked_why[b];
  write_results(m, f, res);
  auto rows = evaluate_expectations(m, res);
  std::size_t done = 0, bad = 0;
  for (const auto& r : res) done += r.status == "completed";
  for (const auto& r : rows) bad += !r.pass;
  if (!rows.empty()) {
    std::cout << format_expectations(rows);
    write_expectations(out, rows);
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t_start).count();
  std::cout << "matrix: " << done << "/" << res.size() << " cells completed, "
            << res.size() - done << " not; " << rows.size() - bad << "/" << rows.size()
            << " expectations hold; " << std::fixed << std::setprecision(1) << wall << " s; results in "
            << (out / "matrix.csv").string() << std::endl;
  if (g_stop) return 130;
  if (!opt.only.empty()) {  // a part of the matrix: whether its cells completed (the expectations
    std::size_t sel = 0, sel_done = 0;  // read cells left out, so they do not decide)
    for (std::size_t i = 0; i < res.size(); ++i)
      if (selected(opt, m.cells[i])) ++sel, sel_done += res[i].status == "completed";
    std::cout << "matrix: --only: " << sel_done << "/" << sel << " selected cells completed" << std::endl;
    return sel_done == sel ? 0 : 1;
  }
  return done + expected_failures(m, rows, res) == res.size() && bad == 0 ? 0 : 1;
}

}  // namespace liquefy
