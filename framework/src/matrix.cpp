#include "liquefy/matrix.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/files.hpp"

namespace fs = std::filesystem;

namespace liquefy {

namespace {

constexpr std::size_t npos = static_cast<std::size_t>(-1);

std::string trim(const std::string& s) {
  auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

struct Entry {
  std::string key, value;
  int line = 0;
};
struct Section {
  std::string name;
  int line = 0;
  std::vector<Entry> entries;
};

// The scenario files' syntax (liquefy/files.hpp, parse_ini_line), kept with line numbers; a key
// given twice in one section, or a section given twice, is an error.
std::vector<Section> read_ini(const fs::path& file) {
  std::istringstream in(read_input_file(file, "matrix file", kMaxScenarioBytes));
  std::vector<Section> out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    const std::string where = file.string() + ":" + std::to_string(n);
    IniLine l;
    try {
      l = parse_ini_line(line, /*quoted=*/false);
    } catch (const Error& e) {
      throw Error(where + ": " + e.what());
    }
    if (l.kind == IniLine::Kind::Blank) continue;
    if (l.kind == IniLine::Kind::Section) {
      for (const auto& sec : out)
        if (sec.name == l.name)
          throw Error(where + ": section [" + l.name + "] given twice (first on line " +
                      std::to_string(sec.line) + ")");
      out.push_back({l.name, n, {}});
      continue;
    }
    if (out.empty())
      throw Error(where + ": key '" + l.name + "' outside any section (a matrix file starts with [matrix])");
    Entry e{l.name, std::move(l.value), n};
    for (const auto& prev : out.back().entries)
      if (prev.key == e.key)
        throw Error(where + ": key '" + e.key + "' in [" + out.back().name +
                    "] given twice (first on line " + std::to_string(prev.line) + ")");
    out.back().entries.push_back(e);
  }
  return out;
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  int depth = 0;
  for (char c : s) {
    if (c == '(') ++depth;
    if (c == ')') --depth;
    if (c == ',' && depth == 0) {
      out.push_back(trim(cur));
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(trim(cur));
  return out;
}

// Formats a generated value so that it reads back exactly and looks as a person would write it.
std::string format_number(double v) {
  char buf[40];
  for (int p = 6; p <= 17; ++p) {
    std::snprintf(buf, sizeof buf, "%.*g", p, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

// One value list: "a, b, c", or range(start, stop, step) (stop included when the steps land on
// it), linspace(a, b, n), logspace(a, b, n) (geometric from a to b).
std::vector<std::string> expand_values(const std::string& text, const std::string& where) {
  const std::string t = trim(text);
  for (const char* fn : {"range", "linspace", "logspace"}) {
    const std::string f = fn;
    if (t.rfind(f + "(", 0) != 0) continue;
    if (t.back() != ')')
      throw Error(where + ": " + t + ": expected " + f + "(a, b, " +
                  (f == "range" ? "step" : "n") + ")");
    auto args = split_list(t.substr(f.size() + 1, t.size() - f.size() - 2));
    double a[3];
    if (args.size() != 3 || !read_number(args[0], a[0]) || !read_number(args[1], a[1]) ||
        !read_number(args[2], a[2]))
      throw Error(where + ": " + t + ": expected " + f + "(a, b, " +
                  (f == "range" ? "step" : "n") + ") with three finite numbers");
    std::vector<std::string> out;
    if (f == "range") {
      if (a[2] == 0 || (a[1] - a[0]) / a[2] < 0)
        throw Error(where + ": " + t + ": the step must be non-zero and lead from " + args[0] +
                    " to " + args[1]);
      const double n = std::floor((a[1] - a[0]) / a[2] + 1e-9);
      if (n > 10000) throw Error(where + ": " + t + ": more than 10000 values");
      for (long k = 0; k <= static_cast<long>(n); ++k) {
        double v = a[0] + static_cast<double>(k) * a[2];
        // Round off the accumulated binary error: range(0.05, 0.3, 0.05) gives 0.15, not
        // 0.15000000000000002.
        char buf[40];
        std::snprintf(buf, sizeof buf, "%.12g", v);
        out.push_back(format_number(std::strtod(buf, nullptr)));
      }
      return out;
    }
    const double n = a[2];
    if (n < 2 || n != std::floor(n) || n > 10000)
      throw Error(where + ": " + t + ": n must be an integer from 2 to 10000");
    if (f == "logspace" && (a[0] <= 0 || a[1] <= 0))
      throw Error(where + ": " + t + ": logspace needs positive ends");
    for (long k = 0; k < static_cast<long>(n); ++k) {
      const double s = static_cast<double>(k) / (n - 1);
      double v = f == "linspace" ? a[0] + s * (a[1] - a[0])
                                 : a[0] * std::pow(a[1] / a[0], s);
      char buf[40];
      std::snprintf(buf, sizeof buf, "%.12g", v);
      out.push_back(format_number(std::strtod(buf, nullptr)));
    }
    return out;
  }
  if (t.find('"') != std::string::npos || t.find('\'') != std::string::npos)
    throw Error(where + ": '" + text + "': quotes are not part of the syntax; separate values "
                "with ';' when they contain commas (0.07,0.14; 0.05,0.1)");
  std::vector<std::string> out;
  if (t.find(';') != std::string::npos) {
    std::string cur;
    for (char c : t + ";") {
      if (c == ';') {
        out.push_back(trim(cur));
        cur.clear();
      } else {
        cur += c;
      }
    }
  } else {
    out = split_list(t);
  }
  for (const auto& v : out)
    if (v.empty())
      throw Error(where + ": '" + text + "': empty value in the list (expected v1, v2, ...)");
  return out;
}

std::string label_of(const std::string& v) {
  std::string out;
  for (char c : v) {
    const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '+' ||
                    c == '-' || c == '_';
    out += ok ? c : '-';
  }
  if (!out.empty() && out[0] == '.') out[0] = '_';  // never ".", ".." or a hidden folder
  return out;
}

bool valid_name(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

bool parse_bool(const std::string& v, const std::string& where, const std::string& key) {
  if (v == "true" || v == "1" || v == "yes" || v == "on") return true;
  if (v == "false" || v == "0" || v == "no" || v == "off") return false;
  throw Error(where + ": " + key + " = " + v + ": expected true or false");
}

double parse_real(const std::string& v, const std::string& where, const std::string& key) {
  double d;
  if (!read_number(v, d)) throw Error(where + ": " + key + " = " + v + ": expected a finite number");
  return d;
}

// A dotted scenario key: "section.key" (the section may hold dots: diagnostic.front.window).
bool split_key(const std::string& k, std::string& section, std::string& key) {
  auto dot = k.rfind('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == k.size()) return false;
  section = k.substr(0, dot);
  key = k.substr(dot + 1);
  return true;
}

// ${NAME} references in a value.
std::vector<std::string> stage_refs(const std::string& v) {
  std::vector<std::string> out;
  for (std::size_t p = v.find("${"); p != std::string::npos; p = v.find("${", p + 2)) {
    auto e = v.find('}', p);
    if (e == std::string::npos) break;
    out.push_back(v.substr(p + 2, e - p - 2));
  }
  return out;
}

[[noreturn]] void unknown_setting(const std::string& where, const std::string& section,
                                  const std::string& key, const std::vector<std::string>& valid) {
  std::string msg = where + ": [" + section + "] unknown setting '" + key + "'";
  std::string hint = closest_match(key, valid);
  if (!hint.empty()) msg += "; did you mean '" + hint + "'?";
  msg += " Settings:";
  for (const auto& v : valid) msg += " " + v;
  if (section.rfind("expect", 0) != 0) msg += ". Scenario keys are written section.key (e.g. driver.gamma)";
  throw Error(msg);
}

}  // namespace

const std::vector<std::string>& summary_roots() {
  static const std::vector<std::string> roots = {
      "scenario", "title", "plugins", "time_step_s", "collision_time_s", "dt_over_collision_time",
      "status", "grains", "run", "performance", "drive", "saved_packing", "packing", "fluid",
      "stability", "preset"};
  return roots;
}

const MatrixStage& Matrix::stage(const std::string& name) const {
  for (const auto& s : stages)
    if (s.name == name) return s;
  throw Error(file.string() + ": no stage named '" + name + "'");
}

const MatrixCell* Matrix::find_cell(const std::string& st, const std::string& name) const {
  for (const auto& c : cells)
    if (c.stage == st && c.name == name) return &c;
  return nullptr;
}

const MatrixAxis* Matrix::find_axis(const std::string& name) const {
  for (const auto& a : axes)
    if (a.name == name) return &a;
  return nullptr;
}

fs::path Matrix::cell_dir(const MatrixCell& c, const fs::path& out) const {
  return out / c.stage / c.name;
}

std::optional<ExprValue> Matrix::axis_value(const MatrixCell& c, const std::string& axis) const {
  for (std::size_t a = 0; a < axes.size(); ++a) {
    if (axes[a].name != axis) continue;
    if (c.choice[a] == npos) return std::nullopt;
    const std::string& v = axes[a].values[0][c.choice[a]].text;
    double d;
    if (read_number(v, d)) return d;
    return v;
  }
  return std::nullopt;
}

RawScenario Matrix::scenario(const MatrixCell& c, const fs::path& out) const {
  const MatrixStage& st = stage(c.stage);
  RawScenario raw = load_scenario(st.scenario);
  auto subst = [&](RawValue v) {
    for (const auto& ref : stage_refs(v.text)) {
      auto it = c.upstream.find(ref);
      if (it == c.upstream.end()) continue;  // validated at load
      const MatrixCell* up = find_cell(ref, it->second);
      const std::string dir = fs::absolute(cell_dir(*up, out)).lexically_normal().string();
      std::string tok = "${" + ref + "}";
      for (auto p = v.text.find(tok); p != std::string::npos; p = v.text.find(tok, p))
        v.text.replace(p, tok.size(), dir), p += dir.size();
    }
    return v;
  };
  for (const auto& s : st.sets) apply_override(raw, s.section, s.key, subst(s.value));
  for (std::size_t a = 0; a < axes.size(); ++a) {
    if (c.choice[a] == npos || axes[a].stage != c.stage) continue;  // upstream axes: its input
    for (std::size_t k = 0; k < axes[a].keys.size(); ++k) {
      std::string section, key;
      split_key(axes[a].keys[k], section, key);
      apply_override(raw, section, key, subst(axes[a].values[k][c.choice[a]]));
    }
  }
  for (const auto& o : overrides) {
    if (o.stage != c.stage) continue;
    if (!o.where.empty()) {
      bool applies = o.where.truth([&](const std::string& n) { return axis_value(c, n); });
      if (!applies) continue;
    }
    for (const auto& s : o.sets) apply_override(raw, s.section, s.key, subst(s.value));
  }
  apply_overrides(raw, sets);
  return raw;
}

Matrix load_matrix(const fs::path& file) {
  Matrix m;
  m.file = file;
  const std::vector<Section> sections = read_ini(file);
  const fs::path dir = file.parent_path();
  auto at = [&](int line) { return file.string() + ":" + std::to_string(line); };
  auto origin = [&](int line) { return Origin{file.string(), line}; };
  auto resolve_path = [&](const std::string& p) {
    fs::path f(p);
    return f.is_absolute() ? f : dir / f;
  };

  // ---- sections
  const MatrixStage* main_stage = nullptr;
  std::vector<MatrixStage> stages;
  for (const auto& sec : sections) {
    const std::string head = sec.name.substr(0, sec.name.find('.'));
    const std::string tail =
        sec.name.find('.') == std::string::npos ? "" : sec.name.substr(sec.name.find('.') + 1);
    const bool named = !tail.empty();
    if (sec.name == "matrix" || head == "stage") {
      if (head == "stage" && !valid_name(tail))
        throw Error(at(sec.line) + ": [" + sec.name +
                    "]: a stage needs a name of letters, digits, '_' or '-' ([stage.NAME])");
      if (head == "stage" && tail == "main")
        throw Error(at(sec.line) + ": [stage.main]: 'main' is the [matrix] section's stage");
      MatrixStage st;
      st.name = sec.name == "matrix" ? "main" : tail;
      st.name_line = sec.line;
      for (const auto& e : sec.entries) {
        std::string section, key;
        if (split_key(e.key, section, key)) {
          st.sets.push_back({section, key, RawValue{e.value, origin(e.line)}});
          continue;
        }
        if (e.key == "scenario") {
          st.scenario = resolve_path(e.value);
          if (!fs::is_regular_file(st.scenario))
            throw Error(at(e.line) + ": scenario = " + e.value + ": base scenario not found (looked for " +
                        st.scenario.string() + ")");
        } else if (e.key == "name") {
          st.name_template = e.value;
          st.name_line = e.line;
        } else if (e.key == "where") {
          st.where = Expression::parse(e.value, at(e.line) + ": [" + sec.name + "] where");
        } else if (e.key == "title" && sec.name == "matrix") {
          m.title = e.value;
        } else if (e.key == "threads" && sec.name == "matrix") {
          long v = 0;
          if (e.value != "auto") {
            char* end = nullptr;
            v = std::strtol(e.value.c_str(), &end, 10);
            if (!end || *end || v < 1 || v > 256)
              throw Error(at(e.line) + ": threads = " + e.value +
                          ": expected auto or an integer from 1 to 256");
          }
          m.threads = e.value;
        } else {
          std::vector<std::string> valid = {"scenario", "name", "where"};
          if (sec.name == "matrix") valid.insert(valid.begin(), {"title", "threads"});
          unknown_setting(at(e.line), sec.name, e.key, valid);
        }
      }
      if (st.scenario.empty())
        throw Error(at(sec.line) + ": [" + sec.name +
                    "] needs 'scenario = FILE' (the base scenario of its cells)");
      stages.push_back(std::move(st));
      continue;
    }
    if (head == "axis" || head == "override" || head == "expect") {
      if (!named || !valid_name(tail) || tail.find('-') != std::string::npos)
        throw Error(at(sec.line) + ": [" + sec.name + "]: write [" + head +
                    ".NAME] with a NAME of ASCII letters, digits and '_'" +
                    (head == "axis" ? " (axis names are used in expressions and cell names)" : ""));
    }
    if (head == "axis") {
      // Names an expression or matrix.csv already gives a meaning: constants, operators,
      // functions, the summary's scalar figures, the table's own columns.
      static const std::set<std::string> reserved = {
          "pi", "and", "or", "not", "abs", "sqrt", "exp", "log", "log10", "pow", "min", "max",
          "scenario", "title", "time_step_s", "collision_time_s", "dt_over_collision_time",
          "saved_packing", "stage", "cell", "status", "wall_s", "estimate_s", "hash", "error"};
      if (reserved.count(tail))
        throw Error(at(sec.line) + ": [" + sec.name + "]: '" + tail +
                    "' is reserved (a constant, an operator, a function or a summary figure in "
                    "expressions, or a column of matrix.csv); choose another axis name");
      MatrixAxis ax;
      ax.name = tail;
      ax.origin = origin(sec.line);
      std::vector<std::string> labels;
      int labels_line = 0;
      for (const auto& e : sec.entries) {
        std::string section, key;
        if (split_key(e.key, section, key)) {
          auto vals = expand_values(e.value, at(e.line) + ": [" + sec.name + "] " + e.key);
          if (!ax.values.empty() && vals.size() != ax.size())
            throw Error(at(e.line) + ": [" + sec.name + "] " + e.key + " has " +
                        std::to_string(vals.size()) + " values but " + ax.keys.front() + " has " +
                        std::to_string(ax.size()) +
                        " (keys of one axis are zipped: give them lists of equal length, or "
                        "put them in separate [axis.NAME] sections to multiply them)");
          ax.keys.push_back(e.key);
          std::vector<RawValue> rv;
          for (auto& v : vals) rv.push_back(RawValue{v, origin(e.line)});
          ax.values.push_back(std::move(rv));
        } else if (e.key == "stage") {
          ax.stage = e.value;
        } else if (e.key == "replica") {
          ax.replica = parse_bool(e.value, at(e.line), "[" + sec.name + "] replica");
        } else if (e.key == "labels") {
          labels = split_list(e.value);
          labels_line = e.line;
        } else {
          unknown_setting(at(e.line), sec.name, e.key, {"stage", "replica", "labels"});
        }
      }
      if (ax.keys.empty())
        throw Error(at(sec.line) + ": [" + sec.name +
                    "] sweeps nothing: give at least one 'section.key = v1, v2, ...'");
      if (!labels.empty()) {
        if (labels.size() != ax.size())
          throw Error(at(labels_line) + ": [" + sec.name + "] labels has " +
                      std::to_string(labels.size()) + " names for " + std::to_string(ax.size()) +
                      " values");
        for (auto& l : labels) {
          if (l.empty() || label_of(l) != l || l[0] == '.')
            throw Error(at(labels_line) + ": [" + sec.name + "] labels: '" + l +
                        "' is not a valid label (letters, digits, '.', '+', '-', '_'; not starting with '.')");
        }
        ax.labels = labels;
      } else {
        for (const auto& v : ax.values.front()) ax.labels.push_back(label_of(v.text));
      }
      // The same value twice (1e5 and 100000 too): two cells would run one scenario.
      std::map<std::string, std::size_t> first_of;
      for (std::size_t i = 0; i < ax.size(); ++i) {
        std::string id;
        for (std::size_t k = 0; k < ax.keys.size(); ++k) {
          const std::string& t = ax.values[k][i].text;
          double d;
          id += (read_number(t, d) ? format_number(d) : t) + "\x1f";
        }
        auto [it, fresh] = first_of.emplace(id, i);
        if (!fresh)
          throw Error(ax.values[0][i].origin.describe() + ": [" + sec.name + "] values " +
                      std::to_string(it->second + 1) + " and " + std::to_string(i + 1) + " (" +
                      ax.values[0][it->second].text + ", " + ax.values[0][i].text +
                      ") are the same: two cells would run the same scenario");
      }
      std::set<std::string> seen;
      for (std::size_t i = 0; i < ax.size(); ++i)
        if (!seen.insert(ax.labels[i]).second)
          throw Error(at(labels_line ? labels_line : sec.line) + ": [" + sec.name + "] value '" +
                      ax.labels[i] + "' given twice (cells would share a name)");
      for (const auto& other : m.axes)
        for (const auto& k : ax.keys)
          if (std::find(other.keys.begin(), other.keys.end(), k) != other.keys.end() &&
              other.stage == ax.stage)
            throw Error(at(sec.line) + ": [" + sec.name + "] sweeps " + k +
                        ", which [axis." + other.name + "] (" + other.origin.describe() +
                        ") sweeps too (zip them in one axis instead)");
      m.axes.push_back(std::move(ax));
      continue;
    }
    if (head == "override") {
      MatrixOverride o;
      o.name = tail;
      o.origin = origin(sec.line);
      for (const auto& e : sec.entries) {
        std::string section, key;
        if (split_key(e.key, section, key))
          o.sets.push_back({section, key, RawValue{e.value, origin(e.line)}});
        else if (e.key == "where")
          o.where = Expression::parse(e.value, at(e.line) + ": [" + sec.name + "] where");
        else if (e.key == "stage")
          o.stage = e.value;
        else
          unknown_setting(at(e.line), sec.name, e.key, {"where", "stage"});
      }
      if (o.sets.empty())
        throw Error(at(sec.line) + ": [" + sec.name + "] sets nothing: give 'section.key = value'");
      m.overrides.push_back(std::move(o));
      continue;
    }
    if (head == "expect") {
      Expectation x;
      x.name = tail;
      x.origin = origin(sec.line);
      const std::string w = "[" + sec.name + "] ";
      for (const auto& e : sec.entries) {
        const std::string where = at(e.line) + ": " + w + e.key;
        if (e.key == "value") x.value = Expression::parse(e.value, where);
        else if (e.key == "where") x.where = Expression::parse(e.value, where);
        else if (e.key == "equals") x.equals = Expression::parse(e.value, where);
        else if (e.key == "min") x.min = Expression::parse(e.value, where);
        else if (e.key == "max") x.max = Expression::parse(e.value, where);
        else if (e.key == "kind") x.kind = e.value;
        else if (e.key == "stage") x.stage = e.value;
        else if (e.key == "aggregate") x.aggregate = e.value;
        else if (e.key == "along") x.along = e.value;
        else if (e.key == "direction") x.direction = e.value;
        else if (e.key == "reason") x.reason = e.value;
        else if (e.key == "outcome") x.outcome = e.value;
        else if (e.key == "message") x.message = e.value;
        else if (e.key == "rel_tol") x.rel_tol = parse_real(e.value, at(e.line), w + e.key);
        else if (e.key == "abs_tol") x.abs_tol = parse_real(e.value, at(e.line), w + e.key);
        else if (e.key == "exponent") x.exponent = parse_real(e.value, at(e.line), w + e.key);
        else if (e.key == "at") x.at = parse_real(e.value, at(e.line), w + e.key);
        else if (e.key == "below_max") x.below_max = parse_real(e.value, at(e.line), w + e.key);
        else if (e.key == "above_min") x.above_min = parse_real(e.value, at(e.line), w + e.key);
        else
          unknown_setting(at(e.line), sec.name, e.key,
                          {"value", "kind", "where", "equals", "rel_tol", "abs_tol", "min", "max",
                           "aggregate", "along", "exponent", "direction", "at", "below_max",
                           "above_min", "stage", "reason", "outcome", "message"});
        if ((e.key == "rel_tol" || e.key == "abs_tol") && parse_real(e.value, at(e.line), w + e.key) < 0)
          throw Error(where + " = " + e.value + ": expected a tolerance >= 0");
      }
      const std::string here = at(sec.line) + ": " + w;
      if (x.outcome != "completed" && x.outcome != "failed")
        throw Error(here + "outcome = " + x.outcome + ": expected completed or failed");
      if (x.outcome == "failed") {
        if (x.kind != "cell" || !x.value.empty() || !x.equals.empty() || !x.min.empty() || !x.max.empty())
          throw Error(here + "outcome = failed checks that cells fail (with 'message' in their error): "
                             "it takes no value, bounds or kind");
        if (x.reason.empty()) throw Error(here + "needs 'reason = ...': why these cells must fail");
        if (x.aggregate.empty()) x.aggregate = "each";
        m.expectations.push_back(std::move(x));
        continue;
      }
      if (!x.message.empty()) throw Error(here + "message belongs to outcome = failed");
      if (x.value.empty()) throw Error(here + "needs 'value = EXPR' (the figure it checks)");
      if (x.reason.empty())
        throw Error(here + "needs 'reason = ...': why this value and this tolerance");
      static const std::vector<std::string> kinds = {"cell", "scaling", "monotonic", "threshold"};
      if (std::find(kinds.begin(), kinds.end(), x.kind) == kinds.end())
        throw Error(here + "kind = " + x.kind + ": expected one of: cell, scaling, monotonic, threshold");
      if (x.aggregate.empty()) x.aggregate = x.kind == "cell" ? "each" : "mean";
      static const std::vector<std::string> aggs = {"each", "mean", "median", "min", "max"};
      if (std::find(aggs.begin(), aggs.end(), x.aggregate) == aggs.end())
        throw Error(here + "aggregate = " + x.aggregate +
                    ": expected one of: each, mean, median, min, max (over the replicas)");
      if (x.kind != "cell" && x.aggregate == "each")
        throw Error(here + "kind = " + x.kind +
                    " compares cells along an axis: aggregate replicas with mean, median, min or max");
      {
        // Keys another kind reads: an error, not silently ignored (a forgotten `kind = scaling`).
        std::map<std::string, std::vector<std::string>> allowed = {
            {"cell", {"equals", "rel_tol", "abs_tol", "min", "max"}},
            {"scaling", {"along", "exponent", "rel_tol"}},
            {"monotonic", {"along", "direction", "abs_tol"}},
            {"threshold", {"along", "at", "below_max", "above_min"}}};
        const std::vector<std::string> kind_keys = {"equals", "rel_tol", "abs_tol", "min", "max", "along",
                                                    "exponent", "direction", "at", "below_max", "above_min"};
        for (const auto& e : sec.entries) {
          if (std::find(kind_keys.begin(), kind_keys.end(), e.key) == kind_keys.end()) continue;
          const auto& ok = allowed[x.kind];
          if (std::find(ok.begin(), ok.end(), e.key) != ok.end()) continue;
          std::string other;
          for (const auto& [k, keys] : allowed)
            if (std::find(keys.begin(), keys.end(), e.key) != keys.end()) other += (other.empty() ? "" : " or ") + k;
          throw Error(at(e.line) + ": " + w + e.key + " belongs to kind = " + other + ", not to kind = " +
                      x.kind + (sec.entries.size() && x.kind == "cell" ? " (the default: did you forget 'kind = ...'?)" : ""));
        }
      }
      if (x.kind == "cell") {
        if (x.equals.empty() && x.min.empty() && x.max.empty())
          throw Error(here + "kind = cell needs 'equals = EXPR' (with rel_tol or abs_tol), "
                             "'min = EXPR' or 'max = EXPR'");
        if (!x.equals.empty() && !x.rel_tol && !x.abs_tol)
          throw Error(here + "equals needs a tolerance: rel_tol or abs_tol (and its reason)");
      } else {
        if (x.along.empty())
          throw Error(here + "kind = " + x.kind + " needs 'along = AXIS' (the axis it runs along)");
        if (x.kind == "scaling" && !x.rel_tol)
          throw Error(here + "kind = scaling needs rel_tol (value ratios against (x/x0)^exponent)");
        if (x.kind == "monotonic" && x.direction != "increasing" && x.direction != "decreasing")
          throw Error(here + "kind = monotonic needs 'direction = increasing' or 'decreasing'");
        if (x.kind == "threshold" && (!x.at || (!x.below_max && !x.above_min)))
          throw Error(here + "kind = threshold needs 'at = X' and below_max and/or above_min");
      }
      m.expectations.push_back(std::move(x));
      continue;
    }
    std::string hint = closest_match(head, {"matrix", "stage", "axis", "override", "expect"});
    std::string msg = at(sec.line) + ": unknown section [" + sec.name + "]";
    if (!hint.empty()) msg += "; did you mean [" + hint + (hint == "matrix" ? "" : ".NAME") + "]?";
    msg += " Sections: [matrix] [stage.NAME] [axis.NAME] [override.NAME] [expect.NAME]";
    throw Error(msg);
  }
  for (const auto& st : stages)
    if (st.name == "main") main_stage = &st;
  if (!main_stage) throw Error(file.string() + ": missing section [matrix] (with scenario = FILE)");

  // ---- stage references and order
  auto known_stage = [&](const std::string& n) {
    return std::any_of(stages.begin(), stages.end(), [&](const MatrixStage& s) { return s.name == n; });
  };
  auto check_stage = [&](const std::string& n, const Origin& o, const std::string& what) {
    if (!known_stage(n))
      throw Error(o.describe() + ": " + what + " stage = " + n + ": no such stage (stages: main" +
                  [&] {
                    std::string s;
                    for (const auto& st : stages)
                      if (st.name != "main") s += ", " + st.name;
                    return s;
                  }() +
                  ")");
  };
  for (const auto& a : m.axes) check_stage(a.stage, a.origin, "[axis." + a.name + "]");
  for (const auto& o : m.overrides) check_stage(o.stage, o.origin, "[override." + o.name + "]");
  for (const auto& x : m.expectations) check_stage(x.stage, x.origin, "[expect." + x.name + "]");
  std::map<std::string, std::map<std::string, Origin>> refs;  // stage -> stage it reads -> where
  auto note_refs = [&](const std::string& st, const RawValue& v) {
    for (const auto& r : stage_refs(v.text)) {
      if (!known_stage(r))
        throw Error(v.origin.describe() + ": ${" + r + "} names no stage (write ${NAME} for a [stage.NAME])");
      if (r == st)
        throw Error(v.origin.describe() + ": stage cycle: stage " + st + " reads its own output ${" + r + "}");
      refs[st].emplace(r, v.origin);
    }
  };
  for (const auto& st : stages)
    for (const auto& s : st.sets) note_refs(st.name, s.value);
  for (const auto& a : m.axes)
    for (const auto& vs : a.values)
      for (const auto& v : vs) note_refs(a.stage, v);
  for (const auto& o : m.overrides)
    for (const auto& s : o.sets) note_refs(o.stage, s.value);
  // Depth-first order; a cycle is reported with the chain and the line that closes it.
  std::vector<std::string> order, path;
  std::set<std::string> done;
  std::function<void(const std::string&)> visit = [&](const std::string& s) {
    if (done.count(s)) return;
    if (std::find(path.begin(), path.end(), s) != path.end()) {
      std::string chain;
      for (auto it = std::find(path.begin(), path.end(), s); it != path.end(); ++it) chain += *it + " -> ";
      const Origin& o = refs[path.back()][s];
      throw Error(o.describe() + ": stage cycle: " + chain + s + " (each stage reads the next's output)");
    }
    path.push_back(s);
    for (const auto& [r, o] : refs[s]) visit(r);
    path.pop_back();
    done.insert(s);
    order.push_back(s);
  };
  for (const auto& st : stages) visit(st.name);
  std::stable_sort(order.begin(), order.end(), [](const std::string& a, const std::string& b) {
    return a != "main" && b == "main";
  });
  for (const auto& n : order)
    for (auto& st : stages)
      if (st.name == n) {
        for (const auto& [r, o] : refs[n]) st.needs.push_back(r);
        m.stages.push_back(st);
      }

  // Stages' axes: their own and (transitively) those of the stages they read.
  for (auto& st : m.stages) {
    std::set<std::size_t> mine;
    std::function<void(const std::string&)> add = [&](const std::string& s) {
      for (std::size_t a = 0; a < m.axes.size(); ++a)
        if (m.axes[a].stage == s) mine.insert(a);
      for (const auto& r : refs[s]) add(r.first);
    };
    add(st.name);
    st.axes.assign(mine.begin(), mine.end());
    // A key that a stage sets may not also be swept in it.
    for (std::size_t a : st.axes) {
      if (m.axes[a].stage != st.name) continue;
      for (const auto& k : m.axes[a].keys)
        for (const auto& s : st.sets)
          if (s.section + "." + s.key == k)
            throw Error(m.axes[a].origin.describe() + ": [axis." + m.axes[a].name + "] sweeps " +
                        k + ", which " + s.value.origin.describe() +
                        " sets for the whole stage (remove one; use [override.NAME] for some cells)");
    }
  }

  // Names used in expressions: where clauses read axis names.
  for (const auto& o : m.overrides)
    for (const auto& n : o.where.names()) {
      const MatrixAxis* a = m.find_axis(n);
      if (!a)
        throw Error(o.where.where() + ": '" + o.where.text() + "': '" + n +
                    "' is not an axis (a where clause reads axis names)");
    }
  for (const auto& st : m.stages)
    for (const auto& n : st.where.names()) {
      const MatrixAxis* a = m.find_axis(n);
      if (!a || std::find(st.axes.begin(), st.axes.end(),
                          static_cast<std::size_t>(a - m.axes.data())) == st.axes.end())
        throw Error(st.where.where() + ": '" + st.where.text() + "': '" + n +
                    "' is not an axis of stage " + st.name + " (where reads the axes its cells run over)");
    }
  for (const auto& x : m.expectations) {
    if (x.along.empty()) continue;
    const auto& st = m.stage(x.stage);
    const MatrixAxis* a = m.find_axis(x.along);
    if (!a || std::find(st.axes.begin(), st.axes.end(),
                        static_cast<std::size_t>(a - m.axes.data())) == st.axes.end())
      throw Error(x.origin.describe() + ": [expect." + x.name + "] along = " + x.along +
                  ": not an axis of stage " + x.stage);
    if (a->replica)
      throw Error(x.origin.describe() + ": [expect." + x.name + "] along = " + x.along +
                  ": a replica axis holds samples, not a trend");
    double d;
    for (const auto& v : a->values.front())
      if (!read_number(v.text, d))
        throw Error(x.origin.describe() + ": [expect." + x.name + "] along = " + x.along +
                    ": its value '" + v.text + "' is not a number");
  }

  // ---- cells
  std::size_t total = 0;
  for (const auto& st : m.stages) {
    std::size_t n = 1;
    for (std::size_t a : st.axes) {
      n *= m.axes[a].size();
      if (n > 100000) break;
    }
    total += n;
    if (total > 100000)
      throw Error(file.string() + ": stage " + st.name + ": more than 100000 cells (the axes multiply); "
                  "split the study into several matrices");
  }
  for (const auto& st : m.stages) {
    std::vector<std::size_t> choice(m.axes.size(), npos);
    std::size_t index = 0;
    std::map<std::string, std::string> first_by_name;
    std::function<void(std::size_t)> expand = [&](std::size_t k) {
      if (k < st.axes.size()) {
        const auto& ax = m.axes[st.axes[k]];
        for (std::size_t i = 0; i < ax.size(); ++i) {
          choice[st.axes[k]] = i;
          expand(k + 1);
        }
        choice[st.axes[k]] = npos;
        return;
      }
      MatrixCell c;
      c.stage = st.name;
      c.choice = choice;
      if (!st.where.empty() &&
          !st.where.truth([&](const std::string& n) { return m.axis_value(c, n); }))
        return;
      c.index = index++;
      auto name_of = [&](const MatrixStage& s) {
        std::string name = s.name_template;
        if (name.empty()) {
          for (std::size_t a : s.axes)
            name += (name.empty() ? "" : "_") + m.axes[a].name + m.axes[a].labels[choice[a]];
          if (name.empty()) name = "base";
          return name;
        }
        for (std::size_t a : s.axes) {
          const std::string tok = "{" + m.axes[a].name + "}";
          for (auto p = name.find(tok); p != std::string::npos; p = name.find(tok, p))
            name.replace(p, tok.size(), m.axes[a].labels[choice[a]]);
        }
        if (name.find('{') != std::string::npos || name.find('}') != std::string::npos)
          throw Error(file.string() + ": [" + (s.name == "main" ? "matrix" : "stage." + s.name) +
                      "] name = " + s.name_template + ": '" + name +
                      "' names an axis its cells do not run over");
        if (label_of(name) != name || name[0] == '.')
          throw Error(file.string() + ": [" + (s.name == "main" ? "matrix" : "stage." + s.name) +
                      "] name = " + s.name_template + ": '" + name +
                      "' is not a folder name (letters, digits, '.', '+', '-', '_')");
        return name;
      };
      c.name = name_of(st);
      for (const auto& r : st.needs) c.upstream[r] = name_of(m.stage(r));
      auto [it, fresh] = first_by_name.emplace(c.name, c.name);
      if (!fresh)
        throw Error(file.string() + ":" + std::to_string(st.name_line) + ": stage " + st.name +
                    ": two cells are named '" + c.name +
                    "' (the name template must use every axis that takes more than one value)");
      m.cells.push_back(std::move(c));
    };
    expand(0);
    if (index == 0)
      throw Error((st.where.empty() ? file.string() : st.where.where()) + ": stage " + st.name +
                  " has no cells" + (st.where.empty() ? "" : " (where = " + st.where.text() + " holds for none)"));
  }
  // A cell reads the upstream cell of its upstream axes' values: a where clause upstream must
  // keep it.
  for (const auto& c : m.cells)
    for (const auto& [stage, name] : c.upstream)
      if (!m.find_cell(stage, name))
        throw Error(m.stage(stage).where.where() + ": stage " + c.stage + "'s cell " + c.name +
                    " reads ${" + stage + "} = cell " + name + ", which [stage." + stage +
                    "] where = " + m.stage(stage).where.text() + " leaves out");
  // An override whose clause matches no cell is a mistake (a value edited away, a typo in a
  // number): its keys would never be checked either.
  for (const auto& o : m.overrides) {
    bool any = false;
    for (const auto& c : m.cells)
      if (c.stage == o.stage &&
          (o.where.empty() || o.where.truth([&](const std::string& n) { return m.axis_value(c, n); })))
        any = true;
    if (!any)
      throw Error(o.origin.describe() + ": [override." + o.name + "] where = " + o.where.text() +
                  " matches no cell of stage " + o.stage +
                  " (axis names read their values, e.g. gamma == 0.25, mode == \"dpp\")");
  }
  return m;
}

}  // namespace liquefy
