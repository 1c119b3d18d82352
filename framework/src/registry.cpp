#include "liquefy/registry.hpp"

#include <algorithm>
#include <boost/dll/runtime_symbol_info.hpp>
#include <boost/dll/shared_library.hpp>
#include <cstdlib>
#include <sstream>

#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include "liquefy/error.hpp"
#include "liquefy/scenario.hpp"

#ifndef LIQUEFY_INSTALL_PLUGIN_DIR
#define LIQUEFY_INSTALL_PLUGIN_DIR "/usr/local/lib/liquefy/plugins"
#endif

namespace fs = std::filesystem;

namespace liquefy {

Plugin::~Plugin() = default;

// Plugins that say checkpoints() = false never get here (check refuses checkpoint_interval and
// resume refuses the run); a plugin that says true must override these.
void SolidModel::restore(World&, const ContactLaw&, StateIn& state) {
  throw Error(state.what() + ": this solid plugin does not restore checkpoints");
}
void FluidModel::restore(World&, const PermeabilityLaw*, StateIn& state) {
  throw Error(state.what() + ": this fluid plugin does not restore checkpoints");
}
void Diagnostic::resume(const DiagnosticContext&, TimeSeries&, StateIn& state) {
  throw Error(state.what() + ": this diagnostic plugin does not resume from checkpoints");
}

const RoleInfo& role_info(Role r) {
  for (const auto& info : kRoles)
    if (info.role == r) return info;
  throw Error("internal: a role missing from kRoles");
}

const char* to_string(Role r) { return role_info(r).section; }

bool kept_on_plugin_swap(const std::string& section, const std::string& key) {
  const auto role = role_from_section(section);
  if (role == Role::Fluid) return key == "rho_f";
  if (role == Role::Diagnostic) return key == "interval" || key == "every" || key == "unavailable";
  return false;
}

std::string section_list() {
  std::string out = "[run]";
  for (const auto& info : kRoles)
    out += std::string(" [") + info.section + (info.named ? ".NAME]" : "]");
  return out;
}

std::optional<Role> role_from_section(const std::string& section) {
  std::string head = section.substr(0, section.find('.'));
  for (const auto& info : kRoles)
    if (head == info.section) return info.role;
  return std::nullopt;
}

void add_framework_options(Role role, OptionSet& o) {
  switch (role) {
    case Role::Fluid:  // a plugin may declare its own default coupling interval
      // One fluid density for every plugin that needs it (an initializer's buoyancy too).
      o.real("rho_f", 1000.0, "kg/m^3", "Fluid density", Range::non_negative());
      if (!o.find("every"))
        o.integer("every", 1, "Advance the fluid every n solid steps (coupling interval)",
                  Range::at_least(1));
      o.optional_real("coupling_interval", "s",
                      "Advance the fluid every this many seconds (rounded to whole solid steps), "
                      "instead of every n steps: the same coupling whatever the contact law's step",
                      "every n steps", Range::positive())
          .one_of({"every", "coupling_interval"});
      break;
    case Role::Diagnostic:
      o.real("interval", 1e-3, "s", "Simulated time between executions", Range::positive());
      o.integer("every", 0, "Execute every n steps instead of by time (0 = use interval)",
                Range::non_negative());
      o.string("unavailable", "skip",
               "When the scenario cannot serve this diagnostic (no pressure grid under hpp): skip it "
               "with a logged reason, or fail",
               {"skip", "fail"});
      break;
    default: break;
  }
}

// Libraries are kept loaded until the process exits: objects created by a plugin may outlive
// any registry, and unloading code that still has live objects is undefined behaviour.
static std::vector<boost::dll::shared_library>& kept_libraries() {
  static auto* libs = new std::vector<boost::dll::shared_library>();
  return *libs;
}

std::vector<fs::path> PluginRegistry::default_search_path() {
  std::vector<fs::path> out;
  if (const char* env = std::getenv("LIQUEFY_PLUGIN_PATH")) {
    std::stringstream ss(env);
    std::string item;
    while (std::getline(ss, item, ':'))
      if (!item.empty()) out.emplace_back(item);
  }
  fs::path exe = boost::dll::program_location().string();
  out.push_back(exe.parent_path().parent_path() / "lib" / "liquefy" / "plugins");
  out.emplace_back(LIQUEFY_INSTALL_PLUGIN_DIR);
  return out;
}

PluginRegistry::PluginRegistry(std::vector<fs::path> search_path)
    : search_path_(std::move(search_path)) {
  std::vector<fs::path> seen_dirs;
  for (const auto& dir : search_path_) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) continue;
    fs::path canon = fs::weakly_canonical(dir, ec);
    if (std::find(seen_dirs.begin(), seen_dirs.end(), canon) != seen_dirs.end()) continue;
    seen_dirs.push_back(canon);
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir, ec))
      if (e.path().extension() == ".so") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      try {
        load(f);
      } catch (const Error& e) {
        rejected_.push_back({f, e.what()});
      }
    }
  }
}

PluginRegistry::~PluginRegistry() = default;

const PluginEntry& PluginRegistry::load(const fs::path& file) {
  boost::dll::shared_library lib;
  try {
    lib.load(file.string(), boost::dll::load_mode::rtld_lazy | boost::dll::load_mode::rtld_local);
  } catch (const std::exception& e) {
    throw Error(file.string() + ": cannot load plugin library: " + e.what());
  }
  if (!lib.has("liquefy_plugin_abi") || !lib.has("liquefy_plugin_manifest"))
    throw Error(file.string() +
                ": not a liquefy plugin (exports no liquefy_plugin_abi / liquefy_plugin_manifest; "
                "did you forget LIQUEFY_PLUGIN(...)?)");
  const int abi = lib.get<int()>("liquefy_plugin_abi")();
  if (abi != kAbiVersion)
    throw Error(file.string() + ": plugin ABI version " + std::to_string(abi) +
                " but this liquefy expects " + std::to_string(kAbiVersion) +
                "; rebuild the plugin against this liquefy");
  const Manifest* m = lib.get<const Manifest*()>("liquefy_plugin_manifest")();
  if (!m || m->abi_version != kAbiVersion || !m->name || !m->create || !m->declare)
    throw Error(file.string() + ": plugin manifest is incomplete (null name, factory or options)");
  if (const PluginEntry* dup = try_find(m->name)) {
    if (fs::equivalent(dup->library, file)) return *dup;
    throw Error(file.string() + ": plugin '" + m->name + "' shadowed by " +
                dup->library.string() + " (earlier on the search path)");
  }
  PluginEntry e;
  e.manifest = m;
  e.library = file;
  try {
    m->declare(e.options);
    add_framework_options(m->role, e.options);
  } catch (const std::exception& ex) {
    throw Error(file.string() + ": plugin '" + m->name + "' failed to declare its options: " +
                ex.what());
  }
  kept_libraries().push_back(std::move(lib));
  plugins_.push_back(std::move(e));
  return plugins_.back();
}

const PluginEntry* PluginRegistry::try_find(const std::string& name) const {
  for (const auto& p : plugins_)
    if (name == p.manifest->name) return &p;
  return nullptr;
}

std::vector<std::string> PluginRegistry::names(std::optional<Role> role) const {
  std::vector<std::string> out;
  for (const auto& p : plugins_)
    if (!role || p.manifest->role == *role) out.emplace_back(p.manifest->name);
  return out;
}

const PluginEntry& PluginRegistry::find(const std::string& name, std::optional<Role> role) const {
  const PluginEntry* e = try_find(name);
  if (e && (!role || e->manifest->role == *role)) return *e;
  std::ostringstream msg;
  if (e)
    msg << "plugin '" << name << "' is a " << to_string(e->manifest->role) << " plugin, not a "
        << to_string(*role) << " plugin.";
  else
    msg << "unknown plugin '" << name << "'.";
  auto valid = names(role);
  std::string hint = closest_match(name, valid);
  if (!hint.empty()) msg << " Did you mean '" << hint << "'?";
  msg << " Valid" << (role ? std::string(" ") + to_string(*role) : std::string()) << " plugins:";
  if (valid.empty()) msg << " none found";
  for (const auto& p : plugins_)
    if (!role || p.manifest->role == *role)
      msg << "\n  " << p.manifest->name << "  (" << p.library.filename().string() << ")";
  for (const auto& r : rejected_) msg << "\n  rejected " << r.library.string() << ": " << r.reason;
  msg << "\nSearch path:";
  for (const auto& d : search_path_) msg << " " << d.string();
  throw Error(msg.str());
}

std::unique_ptr<Plugin> PluginRegistry::create(const PluginEntry& e, const Params& p,
                                               const PluginContext& ctx) const {
  try {
    auto obj = e.manifest->create(p, ctx);
    if (!obj) throw Error("factory returned nothing");
    return obj;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& ex) {
    throw Error(std::string("[") + p.section() + "] plugin '" + e.manifest->name + "': " +
                ex.what());
  }
}

std::unique_ptr<Plugin> PluginRegistry::make(const std::string& name,
                                             const std::map<std::string, std::string>& options,
                                             const fs::path& origin) const {
  const PluginEntry& e = find(name);
  std::map<std::string, RawValue> raw;
  for (const auto& [k, v] : options) raw[k] = RawValue{v, Origin{origin, 0}};
  Params p = parse_section(to_string(e.manifest->role), e.options, raw, origin.string());
  PluginContext ctx;
  ctx.log = std::make_shared<spdlog::logger>(name, std::make_shared<spdlog::sinks::null_sink_mt>());
  ctx.instance = to_string(e.manifest->role);
  return create(e, p, ctx);
}

}  // namespace liquefy
