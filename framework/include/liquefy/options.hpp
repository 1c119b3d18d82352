#pragma once
// Option declarations: each plugin declares its parameters once (name, type, default, unit,
// range, help). The same declaration parses a scenario section (through Boost.Program_options),
// validates it, prints `liquefy describe`, and generates the reference page in docs/.
#include <boost/program_options/options_description.hpp>
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace liquefy {

enum class OptionType { Real, Integer, Boolean, String };
const char* to_string(OptionType t);

struct Range {
  std::optional<double> min, max;
  bool min_exclusive = false, max_exclusive = false;
  static Range positive() { return {0.0, std::nullopt, true, false}; }
  static Range non_negative() { return {0.0, std::nullopt, false, false}; }
  static Range at_least(double v) { return {v, std::nullopt, false, false}; }
  static Range between(double a, double b) { return {a, b, false, false}; }
  static Range fraction_open() { return {0.0, 1.0, true, true}; }  // (0, 1)
  bool contains(double v) const;
  std::string describe() const;  // "> 0", "in [0, 1]", ...
};

struct OptionSpec {
  std::string name;
  OptionType type = OptionType::Real;
  std::string default_value;  // as written in a scenario file; empty string = "" for String
  std::string unit;           // SI unit, "1" for dimensionless, "" for not a physical quantity
  std::string help;
  Range range;
  std::vector<std::string> choices;  // String options: allowed values (empty = any)
  // String options naming a file the run reads: resolved.ini writes its absolute path (a run
  // folder re-runs from anywhere) and a matrix cell's identity includes its content.
  bool input_file = false;
  // Optional values: no default; unset unless given (`auto` says so explicitly, and is what
  // resolved.ini writes). `unset` says what the plugin does then ("automatic: 0.1 sqrt(m/k)").
  bool optional = false;
  std::string unset;
  // Scenarios of liquefy <= 0.1 wrote 0 for "unset": read as unset, with a deprecation note.
  bool legacy_zero_unset = false;
  // A key that no longer exists (its quantity moved): given, it is ignored with a note saying
  // what is used instead, so that old scenarios and run folders still run. Not described.
  bool retired = false;
};

// Options of which at most one (or exactly one, when `required`) may be given.
struct OptionGroup {
  std::vector<std::string> names;
  bool required = false;
};

// Builder used by plugins in their `declare` function.
class OptionSet {
 public:
  OptionSet& real(std::string name, double def, std::string unit, std::string help,
                  Range range = {});
  OptionSet& integer(std::string name, long long def, std::string help, Range range = {});
  OptionSet& boolean(std::string name, bool def, std::string help);
  OptionSet& string(std::string name, std::string def, std::string help,
                    std::vector<std::string> choices = {});
  OptionSet& input_file(std::string name, std::string def, std::string help);
  // A real with no default: Params::optional_real is empty unless the scenario gives it.
  OptionSet& optional_real(std::string name, std::string unit, std::string help, std::string unset,
                           Range range = {});
  // At most one of `names` may be given (exactly one when `required`); checked by parse_section
  // naming both places. Declare the members first.
  OptionSet& one_of(std::vector<std::string> names, bool required = false);
  // Marks the last declared optional value: a 0 given for it (liquefy <= 0.1's "unset") is read
  // as unset with a deprecation note, so old scenarios and run folders still run.
  OptionSet& legacy_zero();
  // A retired key: `instead` says what is used now ("[run] gravity is the g of every plugin").
  OptionSet& retired(std::string name, std::string instead);
  OptionSet& add(OptionSpec spec);

  const std::vector<OptionSpec>& specs() const { return specs_; }
  const std::vector<OptionGroup>& groups() const { return groups_; }
  const OptionSpec* find(const std::string& name) const;
  std::vector<std::string> names() const;
  // The Program_options view of the same declaration (typed values with defaults).
  boost::program_options::options_description description(const std::string& caption) const;

 private:
  std::vector<OptionSpec> specs_;
  std::vector<OptionGroup> groups_;
};

using Value = std::variant<double, long long, bool, std::string>;

// Where a value came from, for error messages.
struct Origin {
  std::string file;  // scenario file, "command line" or "default"
  int line = 0;      // 0 when unknown
  std::string describe() const;
};

// The validated, typed parameters of one scenario section.
class Params {
 public:
  Params() = default;
  Params(std::string section, std::map<std::string, Value> values,
         std::map<std::string, Origin> origins);

  const std::string& section() const { return section_; }
  double real(const std::string& key) const;
  long long integer(const std::string& key) const;
  bool boolean(const std::string& key) const;
  const std::string& string(const std::string& key) const;
  // A file-name option: relative paths resolve against the directory of the scenario file that
  // set the key (a base file's paths stay its own), the working directory for --set values.
  std::string path(const std::string& key) const;
  // A string option holding comma-separated numbers ("0.07, 0.14"); fails naming the key on
  // anything else. Empty string: empty list.
  std::vector<double> real_list(const std::string& key) const;
  // False for an optional value left unset.
  bool has(const std::string& key) const { return values_.count(key) != 0; }
  // An optional real: empty when unset.
  std::optional<double> optional_real(const std::string& key) const {
    if (!has(key)) return std::nullopt;
    return real(key);
  }
  // Deprecation notes found while parsing (a legacy 0 for "unset"), with their origin.
  const std::vector<std::string>& notes() const { return notes_; }
  void add_note(std::string n) { notes_.push_back(std::move(n)); }
  // True when the key was not given, or was given its declared default value (a resolved.ini
  // writes every key: re-running it must mean the same as the scenario it came from).
  bool is_default(const std::string& key) const;
  void mark_default_valued(const std::string& key) { default_valued_.push_back(key); }
  const std::map<std::string, Value>& values() const { return values_; }
  const Origin& origin(const std::string& key) const;

  // Throws liquefy::Error naming the file, line, section, key and value: "<why>".
  [[noreturn]] void fail(const std::string& key, const std::string& why) const;
  // Throws unless a value is set and `pred` holds.
  void require(bool ok, const std::string& key, const std::string& why) const {
    if (!ok) fail(key, why);
  }

 private:
  const Value& get(const std::string& key) const;
  std::string section_;
  std::map<std::string, Value> values_;
  std::map<std::string, Origin> origins_;
  std::vector<std::string> default_valued_;
  std::vector<std::string> notes_;
};

std::string format_value(const Value& v);
// The whole text as one finite number (strtod, nothing left over).
bool read_number(const std::string& text, double& v);

// Edit distance based "did you mean" helper; empty when nothing is close.
std::string closest_match(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace liquefy
