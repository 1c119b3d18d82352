#include "liquefy/options.hpp"

#include <algorithm>
#include <boost/program_options/value_semantic.hpp>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "liquefy/error.hpp"

namespace po = boost::program_options;

namespace liquefy {

const char* to_string(OptionType t) {
  switch (t) {
    case OptionType::Real: return "real";
    case OptionType::Integer: return "integer";
    case OptionType::Boolean: return "boolean";
    case OptionType::String: return "string";
  }
  return "?";
}

bool Range::contains(double v) const {
  if (std::isnan(v)) return false;
  if (min && (min_exclusive ? !(v > *min) : !(v >= *min))) return false;
  if (max && (max_exclusive ? !(v < *max) : !(v <= *max))) return false;
  return true;
}

static std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string Range::describe() const {
  if (min && max)
    return std::string(min_exclusive ? "in (" : "in [") + num(*min) + ", " + num(*max) +
           (max_exclusive ? ")" : "]");
  if (min) return std::string(min_exclusive ? "> " : ">= ") + num(*min);
  if (max) return std::string(max_exclusive ? "< " : "<= ") + num(*max);
  return "any";
}

// 12 significant digits, or 17 when 12 would not read back to the same double: resolved.ini
// reproduces the run (and `liquefy resume` reads it) only with every value exact.
static std::string fmt_real(double v) {
  std::ostringstream s;
  s.precision(12);
  s << v;
  if (std::isfinite(v) && std::strtod(s.str().c_str(), nullptr) != v) {
    s.str(std::string());
    s.precision(17);
    s << v;
  }
  return s.str();
}

static OptionSpec spec_of(std::string name, OptionType type, std::string def, std::string unit,
                          std::string help, Range range, std::vector<std::string> choices) {
  OptionSpec s;
  s.name = std::move(name);
  s.type = type;
  s.default_value = std::move(def);
  s.unit = std::move(unit);
  s.help = std::move(help);
  s.range = range;
  s.choices = std::move(choices);
  return s;
}

OptionSet& OptionSet::add(OptionSpec spec) {
  if (find(spec.name)) throw Error("option '" + spec.name + "' declared twice");
  specs_.push_back(std::move(spec));
  return *this;
}

OptionSet& OptionSet::real(std::string name, double def, std::string unit, std::string help,
                           Range range) {
  return add(spec_of(std::move(name), OptionType::Real, fmt_real(def), std::move(unit), std::move(help),
              range, {}));
}
OptionSet& OptionSet::integer(std::string name, long long def, std::string help, Range range) {
  return add(spec_of(std::move(name), OptionType::Integer, std::to_string(def), "", std::move(help),
              range, {}));
}
OptionSet& OptionSet::boolean(std::string name, bool def, std::string help) {
  return add(spec_of(std::move(name), OptionType::Boolean, def ? "true" : "false", "", std::move(help),
              {}, {}));
}
OptionSet& OptionSet::string(std::string name, std::string def, std::string help,
                             std::vector<std::string> choices) {
  return add(spec_of(std::move(name), OptionType::String, std::move(def), "", std::move(help), {},
              std::move(choices)));
}

OptionSet& OptionSet::input_file(std::string name, std::string def, std::string help) {
  OptionSpec s = spec_of(std::move(name), OptionType::String, std::move(def), "", std::move(help), {}, {});
  s.input_file = true;
  return add(std::move(s));
}

OptionSet& OptionSet::optional_real(std::string name, std::string unit, std::string help,
                                    std::string unset, Range range) {
  OptionSpec s = spec_of(std::move(name), OptionType::Real, "auto", std::move(unit), std::move(help), range, {});
  s.optional = true;
  s.unset = std::move(unset);
  return add(std::move(s));
}

OptionSet& OptionSet::legacy_zero() {
  if (specs_.empty() || !specs_.back().optional)
    throw Error("legacy_zero: the last declared option is not an optional value");
  specs_.back().legacy_zero_unset = true;
  return *this;
}

OptionSet& OptionSet::retired(std::string name, std::string instead) {
  OptionSpec s = spec_of(std::move(name), OptionType::String, "", "", std::move(instead), {}, {});
  s.retired = true;
  return add(std::move(s));
}

OptionSet& OptionSet::one_of(std::vector<std::string> names, bool required) {
  for (const auto& n : names)
    if (!find(n)) throw Error("one_of: option '" + n + "' is not declared (declare the members first)");
  groups_.push_back({std::move(names), required});
  return *this;
}

const OptionSpec* OptionSet::find(const std::string& name) const {
  for (const auto& s : specs_)
    if (s.name == name) return &s;
  return nullptr;
}

std::vector<std::string> OptionSet::names() const {
  std::vector<std::string> n;
  for (const auto& s : specs_)
    if (!s.retired) n.push_back(s.name);
  return n;
}

po::options_description OptionSet::description(const std::string& caption) const {
  po::options_description d(caption);
  for (const auto& s : specs_) {
    std::string help = s.help;
    if (!s.unit.empty()) help += " [" + s.unit + "]";
    if (s.optional) {  // no default: parsed only when given
      d.add_options()(s.name.c_str(), po::value<double>(), help.c_str());
      continue;
    }
    switch (s.type) {
      case OptionType::Real:
        d.add_options()(s.name.c_str(),
                        po::value<double>()->default_value(std::stod(s.default_value),
                                                           s.default_value),
                        help.c_str());
        break;
      case OptionType::Integer:
        d.add_options()(s.name.c_str(),
                        po::value<long long>()->default_value(std::stoll(s.default_value),
                                                              s.default_value),
                        help.c_str());
        break;
      case OptionType::Boolean:
        d.add_options()(s.name.c_str(),
                        po::value<bool>()->default_value(s.default_value == "true",
                                                         s.default_value),
                        help.c_str());
        break;
      case OptionType::String:
        d.add_options()(s.name.c_str(), po::value<std::string>()->default_value(s.default_value),
                        help.c_str());
        break;
    }
  }
  return d;
}

std::string Origin::describe() const {
  if (line > 0) return file + ":" + std::to_string(line);
  return file;
}

Params::Params(std::string section, std::map<std::string, Value> values,
               std::map<std::string, Origin> origins)
    : section_(std::move(section)), values_(std::move(values)), origins_(std::move(origins)) {}

const Value& Params::get(const std::string& key) const {
  auto it = values_.find(key);
  if (it == values_.end())
    throw Error("internal: [" + section_ + "] has no option '" + key + "' (undeclared)");
  return it->second;
}

double Params::real(const std::string& key) const {
  const auto& v = get(key);
  if (auto* d = std::get_if<double>(&v)) return *d;
  if (auto* i = std::get_if<long long>(&v)) return static_cast<double>(*i);
  throw Error("internal: [" + section_ + "] " + key + " is not a real option");
}
long long Params::integer(const std::string& key) const {
  const auto& v = get(key);
  if (auto* i = std::get_if<long long>(&v)) return *i;
  throw Error("internal: [" + section_ + "] " + key + " is not an integer option");
}
bool Params::boolean(const std::string& key) const {
  const auto& v = get(key);
  if (auto* b = std::get_if<bool>(&v)) return *b;
  throw Error("internal: [" + section_ + "] " + key + " is not a boolean option");
}
const std::string& Params::string(const std::string& key) const {
  const auto& v = get(key);
  if (auto* s = std::get_if<std::string>(&v)) return *s;
  throw Error("internal: [" + section_ + "] " + key + " is not a string option");
}

std::vector<double> Params::real_list(const std::string& key) const {
  std::vector<double> out;
  const std::string& text = string(key);
  if (text.find_first_not_of(" \t") != std::string::npos &&
      text[text.find_last_not_of(" \t")] == ',')
    fail(key, "trailing comma (expected comma-separated numbers, e.g. 0.07,0.14,0.21)");
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.find_first_not_of(" \t") == std::string::npos) {
      if (out.empty() && ss.eof()) break;  // "" or "  ": no values
      fail(key, "empty item in the list (expected comma-separated numbers, e.g. 0.07,0.14,0.21)");
    }
    try {
      std::size_t used = 0;
      const double v = std::stod(item, &used);
      if (item.find_first_not_of(" \t", used) != std::string::npos) throw std::invalid_argument(item);
      if (!std::isfinite(v)) fail(key, "'" + item + "' is not a finite number");
      out.push_back(v);
    } catch (const std::logic_error&) {
      fail(key, "'" + item + "' is not a number (expected comma-separated numbers, e.g. 0.07,0.14,0.21)");
    }
  }
  return out;
}

std::string Params::path(const std::string& key) const {
  const std::string& v = string(key);
  if (v.empty() || v.front() == '/') return v;
  const Origin& o = origin(key);
  if (o.file == "default" || o.file == "command line") return v;
  auto slash = o.file.rfind('/');
  return slash == std::string::npos ? v : o.file.substr(0, slash + 1) + v;
}

const Origin& Params::origin(const std::string& key) const {
  static const Origin dflt{"default", 0};
  auto it = origins_.find(key);
  return it == origins_.end() ? dflt : it->second;
}

bool Params::is_default(const std::string& key) const {
  return origin(key).file == "default" ||
         std::find(default_valued_.begin(), default_valued_.end(), key) != default_valued_.end();
}

bool read_number(const std::string& s, double& v) {
  if (s.empty()) return false;
  char* e = nullptr;
  v = std::strtod(s.c_str(), &e);
  return e && *e == '\0' && std::isfinite(v);
}

std::string format_value(const Value& v) {
  struct V {
    std::string operator()(double d) const { return fmt_real(d); }
    std::string operator()(long long i) const { return std::to_string(i); }
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(const std::string& s) const { return s; }
  };
  return std::visit(V{}, v);
}

void Params::fail(const std::string& key, const std::string& why) const {
  std::string where = origin(key).describe();
  std::string val = has(key) ? format_value(values_.at(key)) : "auto";
  throw Error(where + ": [" + section_ + "] " + key + " = " + val + ": " + why);
}

static std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      std::size_t sub = prev[j - 1] + (std::tolower(a[i - 1]) == std::tolower(b[j - 1]) ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string closest_match(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_d = std::max<std::size_t>(2, word.size() / 3) + 1;
  for (const auto& c : candidates) {
    std::size_t d = edit_distance(word, c);
    bool prefix = c.rfind(word, 0) == 0 || word.rfind(c, 0) == 0;
    if (prefix && word.size() >= 3) d = std::min<std::size_t>(d, 1);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  return best;
}

}  // namespace liquefy
