#include "liquefy/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <boost/program_options/parsers.hpp>
#include <boost/program_options/variables_map.hpp>
#include <fstream>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/files.hpp"
#include "liquefy/plugin.hpp"
#include "liquefy/registry.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace liquefy {

const OptionSet& run_options() {
  static const OptionSet set = [] {
    OptionSet o;
    o.string("title", "", "Free text describing the scenario")
        .real("duration", 1.0, "s", "Simulated time after initialisation", Range::non_negative())
        .optional_real("dt", "s", "Solid time step",
                       "automatic, dt_factor * sqrt(m_min / k_n)", Range::positive())
        .legacy_zero()
        .real("dt_factor", 0.1, "1", "Automatic time step as a fraction of sqrt(m_min / k_n)",
              {0.0, 1.0, true, false})
        .real("max_dt_ratio", 0.2, "1",
              "Refuse time steps above this fraction of the smallest collision time",
              {0.0, 0.63, true, false})
        .boolean("allow_unstable", false,
                 "Run a time step past the solid integrator's stability limit (a chain of the "
                 "smallest grains) that check would refuse: stability tests, to see the failure")
        .input_file("preset", "",
                    "A preset (scenarios/presets/*.ini): cost knobs measured against the reference, "
                    "applied over this scenario's keys (not over --set); check warns outside its "
                    "measured region")
        .real("gravity", 9.81, "m/s^2", "Gravitational acceleration (acts along -y)",
              Range::non_negative())
        .string("save_packing", "",
                "Write the grains to this packing file of the run folder after the run (a bare "
                "file name); empty = none")
        .real("max_speed", 50.0, "m/s",
              "A free grain faster than this stops the run as a blow-up (checked every 16 steps "
              "with non-finite positions, velocities and pore pressures)",
              Range::positive())
        .real("progress_interval", 10.0, "s", "Wall-clock seconds between progress lines",
              Range::positive())
        .real("checkpoint_interval", 0.0, "s",
              "Simulated seconds between checkpoints (RUN/checkpoint.bin, the whole state; "
              "`liquefy resume RUN` continues from the last); 0 = only when stopped by SIGTERM "
              "or SIGINT",
              Range::non_negative());
    return o;
  }();
  return set;
}

// ------------------------------------------------------------------ loading

namespace {

std::string trim(const std::string& s) {
  auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

struct IniEntry {
  std::string full, value;  // "section.key", the value with its quotes and escapes resolved
  int line;
};

// The scenario syntax (liquefy/files.hpp, parse_ini_line), with line numbers; a key given twice
// in one section is an error. `lines` gets each "section.key" and each "[section]" header's line.
std::vector<IniEntry> parse_ini(const fs::path& file, const std::string& text,
                                std::map<std::string, int>& lines) {
  std::vector<IniEntry> out;
  std::istringstream in(text);
  std::string line, section;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    IniLine l;
    try {
      l = parse_ini_line(line);
    } catch (const Error& e) {
      throw Error(file.string() + ":" + std::to_string(n) + ": " + e.what());
    }
    if (l.kind == IniLine::Kind::Blank) continue;
    if (l.kind == IniLine::Kind::Section) {
      section = l.name;
      if (!lines.count("[" + section + "]")) lines["[" + section + "]"] = n;  // headers, for empty sections
      continue;
    }
    const std::string full = section.empty() ? l.name : section + "." + l.name;
    if (lines.count(full))
      throw Error(file.string() + ":" + std::to_string(n) + ": key '" + l.name + "' in [" + section +
                  "] given twice (first on line " + std::to_string(lines[full]) + ")");
    lines[full] = n;
    out.push_back({full, std::move(l.value), n});
  }
  return out;
}

// An `extends` chain deeper than this is refused (a real one is two or three files deep).
constexpr std::size_t kMaxExtendsDepth = 32;

void load_into(const fs::path& file, RawScenario& out, std::vector<fs::path>& stack) {
  std::error_code cec;
  fs::path canon = fs::weakly_canonical(file, cec);
  if (cec) canon = fs::absolute(file, cec).lexically_normal();
  if (std::find(stack.begin(), stack.end(), canon) != stack.end())
    throw Error(file.string() + ": 'extends' cycle: this file extends itself through its bases");
  if (stack.size() >= kMaxExtendsDepth)
    throw Error(file.string() + ": 'extends' chain more than " + std::to_string(kMaxExtendsDepth) +
                " files deep (from " + stack.front().string() + ")");
  const std::string text = read_input_file(file, "scenario file", kMaxScenarioBytes);
  std::map<std::string, int> lines;
  const std::vector<IniEntry> parsed = parse_ini(file, text, lines);
  std::map<std::string, std::map<std::string, RawValue>> mine;
  std::map<std::string, int> empty_line;
  std::vector<std::string> order;
  std::string base;
  for (const auto& opt : parsed) {
    const std::string& full = opt.full;
    const std::string& value = opt.value;
    auto dot = full.rfind('.');
    std::string section = dot == std::string::npos ? "" : full.substr(0, dot);
    std::string key = dot == std::string::npos ? full : full.substr(dot + 1);
    int line = opt.line;
    if (section.empty()) {
      if (key != "extends")
        throw Error(file.string() + ":" + std::to_string(line) + ": key '" + key +
                    "' outside any section (only 'extends = base.ini' may stand there)");
      base = value;
      continue;
    }
    if (!mine.count(section)) order.push_back(section);
    mine[section][key] = RawValue{value, Origin{file.string(), line}};
  }
  // Sections without keys still count (a bare [foo] is an unknown section, a bare [fluid] needs
  // its plugin), with the header's line.
  for (const auto& [k, line] : lines) {
    if (k.size() < 3 || k.front() != '[' || k.back() != ']') continue;
    const std::string name = k.substr(1, k.size() - 2);
    if (mine.count(name)) continue;
    order.push_back(name);
    mine[name];
    empty_line[name] = line;
  }
  if (!base.empty()) {
    fs::path bp = fs::path(base).is_absolute() ? fs::path(base) : file.parent_path() / base;
    std::error_code bec;
    if (!fs::exists(bp, bec))
      throw Error(file.string() + ":" + std::to_string(lines["extends"]) + ": extends = " + base +
                  ": base scenario not found (looked for " + bp.string() + ")");
    if (!fs::is_regular_file(bp, bec))
      throw Error(file.string() + ":" + std::to_string(lines["extends"]) + ": extends = " + base +
                  ": not a scenario file (" + bp.string() + " is a folder or a device)");
    stack.push_back(canon);
    load_into(bp, out, stack);
    stack.pop_back();
  }
  out.chain.push_back(file);
  for (const auto& [name, line] : empty_line) out.headers.emplace(name, Origin{file.string(), line});
  for (const auto& s : order) {
    if (!out.sections.count(s)) out.section_order.push_back(s);
    auto& dst = out.sections[s];
    // A derived file that picks another plugin for a section starts that section afresh: the
    // base's keys belonged to the other plugin.
    if (mine[s].count("plugin") && dst.count("plugin") && dst["plugin"].text != mine[s]["plugin"].text) {
      std::map<std::string, RawValue> kept;
      for (const auto& [k, v] : dst)
        if (k != "plugin" && kept_on_plugin_swap(s, k)) kept[k] = v;
      for (const auto& [k, v] : dst)
        if (k != "plugin" && !mine[s].count(k) && !kept.count(k))
          out.dropped.push_back("[" + s + "] " + k + " = " + v.text + " (" + v.origin.describe() +
                                "): plugin " + dst["plugin"].text + " -> " + mine[s]["plugin"].text +
                                " (" + mine[s]["plugin"].origin.describe() + ")");
      dst.clear();
      dst.insert(kept.begin(), kept.end());
    }
    for (auto& [k, v] : mine[s]) dst[k] = v;  // derived file overrides its base
  }
}

}  // namespace

RawScenario load_scenario(const fs::path& file) {
  RawScenario s;
  s.file = file;
  std::vector<fs::path> stack;
  load_into(file, s, stack);
  std::reverse(s.chain.begin(), s.chain.end());
  return s;
}

void apply_overrides(RawScenario& s, const std::vector<std::string>& sets) {
  for (const auto& kv : sets) {
    auto eq = kv.find('=');
    std::string lhs = eq == std::string::npos ? "" : trim(kv.substr(0, eq));
    auto dot = lhs.rfind('.');
    if (eq == std::string::npos || dot == std::string::npos || dot == 0 || dot + 1 == lhs.size())
      throw Error("--set " + kv + ": expected section.key=value (e.g. --set contact.kn=1e8)");
    std::string section = lhs.substr(0, dot), key = lhs.substr(dot + 1);
    apply_override(s, section, key, RawValue{trim(kv.substr(eq + 1)), Origin{"command line", 0}});
  }
}

void apply_override(RawScenario& s, const std::string& section, const std::string& key,
                    const RawValue& value) {
  if (!s.sections.count(section)) s.section_order.push_back(section);
  auto& sec = s.sections[section];
  if (key == "plugin" && sec.count("plugin") && sec["plugin"].text != value.text) {
    // Swapping the plugin drops the file's keys of that section (they were the old plugin's);
    // keys set on the command line or by a matrix stay.
    const std::string old_plugin = sec["plugin"].text;
    for (auto it = sec.begin(); it != sec.end();) {
      const std::string& f = it->second.origin.file;
      const bool keep = f == "command line" || (f == value.origin.file && it->first != "plugin") ||
                        kept_on_plugin_swap(section, it->first);
      if (!keep && it->first != "plugin")
        s.dropped.push_back("[" + section + "] " + it->first + " = " + it->second.text + " (" +
                            it->second.origin.describe() + "): plugin " + old_plugin +
                            " -> " + value.text + " (" + value.origin.describe() + ")");
      it = keep ? std::next(it) : sec.erase(it);
    }
  }
  sec[key] = value;
}

// ------------------------------------------------------------------ resolution

namespace {

// A value's text converted to its option type as Program_options converts it (a one-option
// description of that type), nullopt when it cannot be. Cached by type and text: the cells of a
// matrix convert the same texts again and again (100 000 cells: ~100 keys each).
std::optional<Value> convert_value(OptionType type, const std::string& text) {
  if (type == OptionType::String) return Value(text);  // (no conversion: nothing to cache)
  static std::mutex mutex;
  static std::map<std::pair<int, std::string>, std::optional<Value>> cache;
  const std::pair<int, std::string> key{static_cast<int>(type), text};
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = cache.find(key); it != cache.end()) return it->second;
  }
  po::options_description d;
  switch (type) {
    case OptionType::Real: d.add_options()("v", po::value<double>()); break;
    case OptionType::Integer: d.add_options()("v", po::value<long long>()); break;
    case OptionType::Boolean: d.add_options()("v", po::value<bool>()); break;
    case OptionType::String: d.add_options()("v", po::value<std::string>()); break;
  }
  std::optional<Value> out;
  try {
    po::variables_map vm;
    po::parsed_options parsed(&d);
    po::option o;
    o.string_key = "v";
    o.value = {text};
    o.original_tokens = {"v", text};
    parsed.options.push_back(o);
    po::store(parsed, vm);
    switch (type) {
      case OptionType::Real: out = vm["v"].as<double>(); break;
      case OptionType::Integer: out = vm["v"].as<long long>(); break;
      case OptionType::Boolean: out = vm["v"].as<bool>(); break;
      case OptionType::String: out = vm["v"].as<std::string>(); break;
    }
  } catch (const po::error&) {
  }
  std::lock_guard<std::mutex> lock(mutex);
  if (cache.size() >= 200000) cache.clear();  // (bounded)
  cache.emplace(key, out);
  return out;
}

}  // namespace

Params parse_section(const std::string& section, const OptionSet& options,
                     const std::map<std::string, RawValue>& values, const fs::path& file) {
  std::map<std::string, Value> out;
  std::map<std::string, Origin> origins;
  // Every error of the section in one pass (one per line), not only the first.
  std::vector<std::string> errors;
  for (const auto& [key, raw] : values) {
    if (key == "plugin") continue;
    const OptionSpec* spec = options.find(key);
    if (!spec) {
      std::string hint = closest_match(key, options.names());
      std::string msg = raw.origin.describe() + ": [" + section + "] unknown key '" + key + "'";
      if (!hint.empty()) msg += "; did you mean '" + hint + "'?";
      msg += " Valid keys:";
      for (const auto& n : options.names()) msg += " " + n;
      errors.push_back(msg);
    }
  }
  std::vector<std::string> default_valued;
  std::vector<std::string> notes;
  // The declared defaults as typed values (for "given its default value"), as the options'
  // descriptions give them (OptionSet::description).
  auto parse_default = [&](const OptionSpec& spec) -> Value {
    switch (spec.type) {
      case OptionType::Real: return std::stod(spec.default_value);
      case OptionType::Integer: return static_cast<long long>(std::stoll(spec.default_value));
      case OptionType::Boolean: return spec.default_value == "true";
      case OptionType::String: break;
    }
    return spec.default_value;
  };
  for (const auto& spec : options.specs()) try {
    auto it = values.find(spec.name);
    const bool given = it != values.end();
    const std::string text = given ? it->second.text : spec.default_value;
    Origin origin = given ? it->second.origin : Origin{"default", 0};
    if (spec.retired) {
      if (given) {
        notes.push_back(origin.describe() + ": [" + section + "] " + spec.name + " = " + text +
                        " is ignored: the key was retired (" + spec.help + ")");
        out[spec.name] = text;  // kept, so that the plugin can refuse a value it would change
        origins[spec.name] = origin;
      }
      continue;
    }
    if (spec.optional) {
      origins[spec.name] = origin;
      if (text == "auto") continue;  // unset
      double zero = 1;
      if (spec.legacy_zero_unset && read_number(text, zero) && zero == 0) {
        notes.push_back(origin.describe() + ": [" + section + "] " + spec.name + " = " + text +
                        " is read as unset (" + spec.unset + "); write " + spec.name +
                        " = auto or leave it out: 0 for \"unset\" is deprecated");
        continue;
      }
    }
    const std::string unit = spec.unit.empty() ? "" : " [" + spec.unit + "]";
    auto bad = [&](const std::string& expected) -> Error {
      return Error(origin.describe() + ": [" + section + "] " + spec.name + " = " + text +
                   ": expected " + expected + unit);
    };
    // Program_options does the typed conversion (cached by type and text).
    const std::optional<Value> converted = convert_value(spec.type, text);
    if (!converted) {
      switch (spec.type) {
        case OptionType::Real: throw bad("a real number");
        case OptionType::Integer: throw bad("an integer");
        case OptionType::Boolean: throw bad("true or false");
        case OptionType::String: throw bad("a string");
      }
    }
    Value v = *converted;
    switch (spec.type) {
      case OptionType::Real:
        if (!std::isfinite(std::get<double>(v))) throw bad("a finite real number");
        // a denormal (below 2.2e-308) is no physical value; it turns derived figures into inf
        if (std::fpclassify(std::get<double>(v)) == FP_SUBNORMAL)
          throw bad("a real number that is 0 or of magnitude at least 2.2e-308 (this one is a denormal)");
        break;
      case OptionType::Integer: break;
      case OptionType::Boolean: break;
      case OptionType::String:
        // (summary.json and the logs hold it: JSON is UTF-8)
        if (!valid_utf8(std::get<std::string>(v))) throw bad("UTF-8 text (this value holds bytes that are not UTF-8)");
        break;
    }
    if (spec.type == OptionType::Real || spec.type == OptionType::Integer) {
      double d = spec.type == OptionType::Real ? std::get<double>(v)
                                               : static_cast<double>(std::get<long long>(v));
      if (!spec.range.contains(d)) throw bad("a value " + spec.range.describe());
    }
    if (spec.type == OptionType::String && !spec.choices.empty() &&
        std::find(spec.choices.begin(), spec.choices.end(), std::get<std::string>(v)) ==
            spec.choices.end()) {
      std::string c;
      for (const auto& ch : spec.choices) c += (c.empty() ? "" : ", ") + ch;
      throw bad("one of: " + c);
    }
    out[spec.name] = v;
    origins[spec.name] = origin;
    if (given && spec.optional) continue;
    if (given && format_value(v) == format_value(parse_default(spec))) default_valued.push_back(spec.name);
  } catch (const Error& e) {
    errors.push_back(e.what());
  }
  if (!errors.empty()) {
    std::string all;
    for (const auto& e : errors) all += (all.empty() ? "" : "\n") + e;
    throw Error(all);
  }
  // One-of groups: at most one member given, exactly one if required. A member with a default
  // counts only when given another value: resolved.ini writes every key with a default.
  for (const auto& g : options.groups()) {
    std::vector<std::string> set;
    for (const auto& n : g.names) {
      const bool dflt = std::find(default_valued.begin(), default_valued.end(), n) != default_valued.end();
      if (out.count(n) && origins[n].file != "default" && !dflt) set.push_back(n);
    }
    std::string list;
    for (const auto& n : g.names) list += (list.empty() ? "" : " or ") + n;
    if (set.size() > 1)
      throw Error(origins[set[1]].describe() + ": [" + section + "] " + set[1] + " = " +
                  format_value(out[set[1]]) + ": give " + list + ", not both (" + set[0] +
                  " is given at " + origins[set[0]].describe() + ")");
    if (g.required && set.empty())
      throw Error(values.empty() ? file.string() + ": [" + section + "] needs " + list
                                 : values.begin()->second.origin.describe() + ": [" + section +
                                       "] needs " + list);
  }
  Params params(section, std::move(out), std::move(origins));
  for (const auto& k : default_valued) params.mark_default_valued(k);
  for (auto& n : notes) params.add_note(std::move(n));
  return params;
}

const ResolvedSection* ResolvedScenario::find(const std::string& name) const {
  for (const auto& s : sections)
    if (s.name == name) return &s;
  return nullptr;
}

std::vector<const ResolvedSection*> ResolvedScenario::with_prefix(const std::string& p) const {
  std::vector<const ResolvedSection*> out;
  for (const auto& s : sections)
    if (s.name == p || s.name.rfind(p + ".", 0) == 0) out.push_back(&s);
  return out;
}

std::string ResolvedScenario::to_ini() const {
  std::ostringstream o;
  o << "# Fully resolved scenario (every key, defaults included). Re-run with:\n"
    << "#   liquefy run resolved.ini\n"
    << "# Source: " << escape_value(file.string()) << "\n";
  for (const auto& s : sections) {
    o << "\n[" << s.name << "]\n";
    if (s.plugin) o << "plugin = " << s.plugin->manifest->name << "\n";
    const OptionSet& opts = s.plugin ? s.plugin->options : run_options();
    for (const auto& spec : opts.specs()) {
      if (spec.retired) continue;
      if (spec.optional && !s.params.has(spec.name)) {
        o << spec.name << " = auto    # " << (spec.unit.empty() ? "" : "[" + spec.unit + "] ")
          << "unset: " << spec.unset << "\n";
        continue;
      }
      const Value& v = s.params.values().at(spec.name);
      if (!s.plugin && spec.name == "preset" && !std::get<std::string>(v).empty()) {
        // its keys are written with the values it gave; applying it again would override what
        // --set or a matrix gave over it
        o << "preset =     # applied: " << escape_value(fs::absolute(preset.file).lexically_normal().string()) << "\n";
        continue;
      } else if (spec.input_file && !std::get<std::string>(v).empty())
        o << spec.name << " = " << quote_value(fs::absolute(s.params.path(spec.name)).lexically_normal().string());
      else if (spec.type == OptionType::String)  // (user text: escaped, read back as given)
        o << spec.name << " = " << quote_value(std::get<std::string>(v));
      else
        o << spec.name << " = " << format_value(v);
      std::string note;
      if (!spec.unit.empty()) note += "[" + spec.unit + "] ";
      note += s.params.origin(spec.name).describe();
      o << "    # " << escape_value(note) << "\n";
    }
  }
  return o.str();
}

ResolvedScenario resolve_sections(const RawScenario& raw, const PluginRegistry& registry);

namespace {

// Reads the preset a [run] preset key names and applies its keys to `raw` (those the scenario's
// files set, or that nothing set; --set and matrix keys win).
PresetInfo apply_preset(RawScenario& raw, std::vector<std::pair<std::string, RawValue>>& bounds) {
  PresetInfo info;
  auto rit = raw.sections.find("run");
  if (rit == raw.sections.end() || !rit->second.count("preset")) return info;
  const RawValue pv = rit->second.at("preset");
  if (pv.text.empty()) return info;
  fs::path p = pv.text;
  if (p.is_relative() && pv.origin.file != "command line" && !pv.origin.file.empty())
    p = fs::path(pv.origin.file).parent_path() / p;
  std::error_code pec;
  if (!fs::is_regular_file(p, pec))
    throw Error(pv.origin.describe() + ": [run] preset = " + pv.text + ": no such preset file (looked for " +
                p.string() + (pec && pec != std::errc::no_such_file_or_directory ? ": " + pec.message() : std::string()) +
                "; the shipped ones are in scenarios/presets/)");
  RawScenario pre = load_scenario(p);
  info.file = p;
  std::set<std::string> chain;
  for (const auto& f : raw.chain) chain.insert(f.string());
  for (const auto& name : pre.section_order) {
    const auto& keys = pre.sections.at(name);
    if (name == "preset") {
      for (const auto& [k, v] : keys) {
        if (k == "title") info.title = v.text;
        else if (k == "speedup") info.speedup = v.text;
        else if (k == "measured") info.measured = v.text;
        else
          throw Error(v.origin.describe() + ": [preset] unknown key '" + k +
                      "' (title, speedup, measured)");
      }
      continue;
    }
    if (name == "valid" || name.rfind("valid.", 0) == 0) {
      // [valid] driver.gamma = ... reads as section "valid.driver", key "gamma"
      if (name == "valid")
        for (const auto& [k, v] : keys)
          throw Error(v.origin.describe() + ": [valid] " + k + ": write section.key (e.g. driver.gamma = 0.2 .. 0.3)");
      for (const auto& [k, v] : keys) bounds.push_back({name.substr(6) + "." + k, v});
      continue;
    }
    if (name == "run" && keys.count("preset"))
      throw Error(keys.at("preset").origin.describe() + ": a preset may not name another preset");
    for (const auto& [k, v] : keys) {
      if (auto sec = raw.sections.find(name); sec != raw.sections.end())
        if (auto it = sec->second.find(k); it != sec->second.end() && !chain.count(it->second.origin.file))
          continue;  // --set / matrix win
      apply_override(raw, name, k, v);
      info.applied.push_back(name + "." + k + " = " + v.text);
    }
  }
  if (info.title.empty())
    throw Error(p.string() + ": a preset needs [preset] title = ... (what it is, shown by check)");
  return info;
}

void check_bounds(const ResolvedScenario& s, const std::vector<std::pair<std::string, RawValue>>& bounds,
                  PresetInfo& info) {
  for (const auto& [key, bound] : bounds) {
    const std::string& text = bound.text;
    const std::string where = bound.origin.describe();
    const auto dot = key.rfind('.');
    const std::string section = key.substr(0, dot), name = key.substr(dot + 1);
    const ResolvedSection* sec = s.find(section);
    std::string actual;
    if (name == "plugin") actual = sec && sec->plugin ? sec->plugin->manifest->name : "(none)";
    else if (sec && sec->params.has(name)) actual = format_value(sec->params.values().at(name));
    else actual = "(not set)";
    bool ok = false;
    const auto dots = text.find("..");
    if (dots != std::string::npos) {
      double lo = 0, hi = 0, x = 0;
      if (!read_number(trim(text.substr(0, dots)), lo) || !read_number(trim(text.substr(dots + 2)), hi))
        throw Error(where + ": [valid] " + key + " = " + text + ": expected LO .. HI (numbers) or a list of values");
      ok = read_number(actual, x) && x >= lo * (1 - 1e-12) && x <= hi * (1 + 1e-12);
    } else {
      std::stringstream in(text);
      std::string item;
      while (std::getline(in, item, ',')) {
        double a = 0, b = 0;
        item = trim(item);
        if (item == actual || (read_number(item, a) && read_number(actual, b) && a == b)) ok = true;
      }
    }
    if (!ok)
      info.warnings.push_back("preset " + info.file.filename().string() + " was measured for " + key + " = " + text +
                              " (" + where + "); this scenario has " + actual +
                              ": its accuracy here is not measured (docs/speed-accuracy.md)");
  }
}

}  // namespace

ResolvedScenario resolve_scenario(const RawScenario& raw_in, const PluginRegistry& registry) {
  RawScenario raw = raw_in;
  std::vector<std::pair<std::string, RawValue>> bounds;
  PresetInfo preset = apply_preset(raw, bounds);
  ResolvedScenario out = resolve_sections(raw, registry);
  out.dropped = raw.dropped;
  out.preset = std::move(preset);
  check_bounds(out, bounds, out.preset);
  return out;
}

constexpr std::size_t kMaxDiagnostics = 256;

ResolvedScenario resolve_sections(const RawScenario& raw, const PluginRegistry& registry) {
  ResolvedScenario out;
  out.file = raw.file;
  std::vector<std::string> known = {"run"};
  for (const auto& info : kRoles) known.emplace_back(info.section);
  std::vector<std::string> errors;  // every section's errors in one pass
  for (const auto& name : raw.section_order) try {
    const auto& values = raw.sections.at(name);
    std::string where = values.empty() ? (raw.headers.count(name) ? raw.headers.at(name).describe() : raw.file.string())
                                       : values.begin()->second.origin.describe();
    if (name == "run") {
      if (values.count("plugin"))
        throw Error(values.at("plugin").origin.describe() +
                    ": [run] takes no 'plugin' key (it holds the framework's own settings)");
      out.sections.push_back({name, nullptr, parse_section(name, run_options(), values, raw.file)});
      for (const auto& n : out.sections.back().params.notes()) out.warnings.push_back(n);
      continue;
    }
    auto role = role_from_section(name);
    if (!role) {
      std::string head = name.substr(0, name.find('.'));
      std::string hint = closest_match(head, known);
      std::string msg = where + ": unknown section [" + name + "]";
      if (!hint.empty()) msg += "; did you mean [" + hint + (hint == "diagnostic" ? ".NAME" : "") + "]?";
      msg += " Sections: " + section_list();
      throw Error(msg);
    }
    if (role_info(*role).named && name.find('.') == std::string::npos)
      throw Error(where + ": diagnostics take a name: write [diagnostic.NAME], e.g. "
                          "[diagnostic.compaction]");
    if (role_info(*role).named) {
      // the name is a file of the run folder (NAME.csv): a safe one
      const std::string inst = name.substr(name.find('.') + 1);
      if (const std::string why = unsafe_name(inst); !why.empty())
        throw Error(where + ": [" + name + "]: the name '" + inst + "' " + why +
                    " (a diagnostic's name becomes its file NAME.csv: letters, digits, '_', '-' and '.', "
                    "up to 64, not starting with '.' or '-')");
    }
    auto pit = values.find("plugin");
    if (pit != values.end() && pit->second.text == "none") {
      // plugin = none disables a section a scenario inherited (or --set removes one).
      if (role_info(*role).required)
        throw Error(pit->second.origin.describe() + ": [" + name + "] plugin = none: a scenario needs a " +
                    to_string(*role) + " plugin (plugin = none disables only optional sections)");
      out.disabled.push_back(name + " (" + pit->second.origin.describe() + ")");
      continue;
    }
    if (pit == values.end() || pit->second.text.empty()) {
      std::string valid;
      for (const auto& n : registry.names(*role)) valid += " " + n;
      throw Error(where + ": [" + name + "] needs 'plugin = NAME'; " + to_string(*role) +
                  " plugins:" + (valid.empty() ? " (none found)" : valid));
    }
    const PluginEntry* entry = nullptr;
    try {
      entry = &registry.find(pit->second.text, *role);
    } catch (const Error& e) {
      throw Error(pit->second.origin.describe() + ": [" + name + "] plugin = " +
                  pit->second.text + ": " + e.what());
    }
    out.sections.push_back({name, entry, parse_section(name, entry->options, values, raw.file)});
    for (const auto& n : out.sections.back().params.notes()) out.warnings.push_back(n);
  } catch (const Error& e) {
    errors.push_back(e.what());
  }
  for (const auto& info : kRoles) {
    if (!info.required) continue;
    const char* required = info.section;
    if (!out.find(required) && !raw.sections.count(required)) {
      std::string valid;
      for (const auto& n : registry.names(*role_from_section(required))) valid += " " + n;
      errors.push_back(raw.file.string() + ": missing section [" + required + "] (plugin =" + valid +
                       ")");
    }
  }
  // A diagnostic is an open file and a pass over the grains at each of its samples: a few dozen
  // serve any study; thousands only exhaust the process's files.
  {
    std::size_t diagnostics = 0;
    for (const auto& sec : out.sections)
      if (sec.name.rfind("diagnostic.", 0) == 0) ++diagnostics;
    if (diagnostics > kMaxDiagnostics)
      errors.push_back(raw.file.string() + ": " + std::to_string(diagnostics) + " [diagnostic.NAME] sections, more than " +
                       std::to_string(kMaxDiagnostics) + " (each is an open file and a pass over the grains)");
  }
  if (errors.size() == 1) throw Error(errors.front());
  if (!errors.empty()) {
    std::size_t n = 0;  // a section's entry holds one error per line
    for (const auto& e : errors) n += 1 + static_cast<std::size_t>(std::count(e.begin(), e.end(), '\n'));
    std::string all = std::to_string(n) + " errors in " + raw.file.string() + ":";
    for (auto e : errors) {
      for (std::size_t k = e.find('\n'); k != std::string::npos; k = e.find('\n', k + 3)) e.replace(k, 1, "\n  ");
      all += "\n  " + e;
    }
    throw Error(all);
  }
  if (!out.find("run"))
    out.sections.insert(out.sections.begin(),
                        {"run", nullptr, parse_section("run", run_options(), {}, raw.file)});
  return out;
}

}  // namespace liquefy
