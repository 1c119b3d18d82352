#pragma once
// Finds plugin libraries on the search path, checks their ABI, and owns them for the process
// lifetime (a library is never unloaded while objects from it may live).
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <deque>
#include <vector>

#include "liquefy/error.hpp"
#include "liquefy/plugin.hpp"

namespace liquefy {

struct PluginEntry {
  const Manifest* manifest = nullptr;
  std::filesystem::path library;
  OptionSet options;  // the plugin's declaration, plus the framework-owned keys of its role
};

struct RejectedLibrary {
  std::filesystem::path library;
  std::string reason;
};

class PluginRegistry {
 public:
  // Search path, in order: $LIQUEFY_PLUGIN_PATH (colon separated), the build or install tree
  // next to the executable (<exe>/../lib/liquefy/plugins), the install prefix.
  static std::vector<std::filesystem::path> default_search_path();
  explicit PluginRegistry(std::vector<std::filesystem::path> search_path = default_search_path());
  ~PluginRegistry();
  PluginRegistry(const PluginRegistry&) = delete;
  PluginRegistry& operator=(const PluginRegistry&) = delete;

  // Loads one library explicitly (tests, or a path given by a user). Throws liquefy::Error
  // naming the file and the reason when it is not a loadable liquefy plugin.
  const PluginEntry& load(const std::filesystem::path& library);

  const std::deque<PluginEntry>& plugins() const { return plugins_; }
  const std::vector<RejectedLibrary>& rejected() const { return rejected_; }
  const std::vector<std::filesystem::path>& search_path() const { return search_path_; }
  // Throws a liquefy::Error listing the valid names of that role (and rejected libraries).
  const PluginEntry& find(const std::string& name, std::optional<Role> role = std::nullopt) const;
  const PluginEntry* try_find(const std::string& name) const;
  std::vector<std::string> names(std::optional<Role> role = std::nullopt) const;

  // Creates an object, turning exceptions thrown inside the plugin into liquefy::Error.
  std::unique_ptr<Plugin> create(const PluginEntry& e, const Params& p,
                                 const PluginContext& ctx) const;
  // Creates plugin `name` with `options` (key -> value as written in a scenario; the others at
  // their defaults), parsed and range-checked as a scenario section would be, relative paths
  // against `origin`'s folder; logs go nowhere. How a test (ours or a user's) builds a law:
  //   auto law = plugin_cast<ContactLaw>(registry.make("my-law", {{"kn", "1e7"}}), "my-law");
  std::unique_ptr<Plugin> make(const std::string& name,
                               const std::map<std::string, std::string>& options = {},
                               const std::filesystem::path& origin = "api.ini") const;

 private:
  std::vector<std::filesystem::path> search_path_;
  std::deque<PluginEntry> plugins_;  // deque: entries never move (scenarios point at them)
  std::vector<RejectedLibrary> rejected_;
};

// Keys the framework owns in every section of a role (e.g. a diagnostic's interval).
void add_framework_options(Role role, OptionSet& options);

template <class T>
std::unique_ptr<T> plugin_cast(std::unique_ptr<Plugin> p, const std::string& what) {
  auto* t = dynamic_cast<T*>(p.get());
  if (!t) throw Error(what + ": plugin object does not implement its role's interface");
  p.release();
  return std::unique_ptr<T>(t);
}

}  // namespace liquefy
