#pragma once
// Scenario files: INI read by Boost.Program_options. One section per role instance
// ([solid], [contact], [fluid], [driver], [initializer], [diagnostic.NAME], ...), a `plugin = NAME`
// key selecting the implementation, SI units; [run] holds the framework's own keys.
// `extends = base.ini` (top of the file, before any section) composes files; the command line
// overrides any key with `--set section.key=value`.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "liquefy/options.hpp"

namespace liquefy {

class PluginRegistry;
struct PluginEntry;

struct RawValue {
  std::string text;
  Origin origin;
};

struct RawScenario {
  std::filesystem::path file;  // the top-level file
  std::vector<std::filesystem::path> chain;  // the file and its bases, most derived first
  // section -> key -> value, sections in first-seen order
  std::vector<std::string> section_order;
  std::map<std::string, std::map<std::string, RawValue>> sections;
  std::map<std::string, Origin> headers;  // where sections without keys were opened
  // Keys dropped because a later file, --set or a matrix picked another plugin for their
  // section ("[fluid] every = 10 (demo.ini:22): plugin dpp -> hpp (command line)"); check lists them.
  std::vector<std::string> dropped;
};

// Reads a file and its `extends` chain. Throws liquefy::Error for a missing file, a syntax
// error, a key given twice, or a cycle.
RawScenario load_scenario(const std::filesystem::path& file);
// Applies "section.key=value" overrides.
void apply_overrides(RawScenario& s, const std::vector<std::string>& sets);
// Sets one key with its origin (a matrix file's line); `plugin = X` for another plugin drops
// the section's keys from files, as --set does.
void apply_override(RawScenario& s, const std::string& section, const std::string& key,
                    const RawValue& value);

struct ResolvedSection {
  std::string name;                  // e.g. "diagnostic.compaction"
  const PluginEntry* plugin = nullptr;  // null for [run]
  Params params;
};

// A preset ([run] preset = FILE): a scenario fragment that sets cost knobs, measured against a
// reference (docs/speed-accuracy.md), with the region where it was measured.
//   [preset]            title = ..., speedup = ..., measured = ... (free text, shown by check)
//   [SECTION] key = v   keys applied over the scenario's files (not over --set or a matrix's)
//   [valid]             section.key = lo .. hi   or   section.key = a, b   (the measured region)
struct PresetInfo {
  std::filesystem::path file;  // empty: no preset
  std::string title, speedup, measured;
  std::vector<std::string> applied;   // section.key = value, by section and key
  std::vector<std::string> warnings;  // bounds of [valid] the scenario lies outside of
};

struct ResolvedScenario {
  std::filesystem::path file;
  PresetInfo preset;
  std::vector<ResolvedSection> sections;
  std::vector<std::string> disabled;  // sections removed by plugin = none ("fluid (demo.ini:3)")
  std::vector<std::string> dropped;   // RawScenario::dropped
  std::vector<std::string> warnings;  // deprecations met while parsing (Params::notes)
  const ResolvedSection* find(const std::string& name) const;
  std::vector<const ResolvedSection*> with_prefix(const std::string& prefix) const;
  // Every key, defaults included, as an INI text that reproduces the run.
  std::string to_ini() const;
};

// The framework's own [run] section.
const OptionSet& run_options();

// Validates every section against its plugin's declaration: unknown sections, plugins and keys
// (with suggestions), wrong types, out-of-range values. Nothing is allocated or run.
// A [run] preset is applied first (its keys over the files' keys), and its [valid] bounds
// checked on the resolved values (ResolvedScenario::preset.warnings).
ResolvedScenario resolve_scenario(const RawScenario& raw, const PluginRegistry& registry);

// Parses the values of one section against a declaration (used by resolve_scenario and tests).
Params parse_section(const std::string& section, const OptionSet& options,
                     const std::map<std::string, RawValue>& values,
                     const std::filesystem::path& file);

}  // namespace liquefy
