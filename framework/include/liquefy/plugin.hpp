#pragma once
// The plugin ABI. Each plugin library exports two C symbols through Boost.DLL:
//   int liquefy_plugin_abi();                          checked first, before anything else
//   const liquefy::Manifest* liquefy_plugin_manifest(); name, role, description, options, factory
// Bump kAbiVersion whenever Manifest, PluginContext, a role interface or a class of the installed
// toolkits (the fluid toolkit's liquefy/*.hpp, which a plugin may hold or allocate) changes
// layout. 9: PressureDiffusion and DiffusionStats grew. 10: FluidGrid keeps the deposit's weights.
#include <boost/config.hpp>
#include <memory>
#include <string>

#include "liquefy/options.hpp"
#include "liquefy/roles.hpp"

namespace spdlog {
class logger;
}

namespace liquefy {

inline constexpr int kAbiVersion = 12;

enum class Role { Solid, Contact, Fluid, Permeability, Driver, Diagnostic, Initializer };

// The one table of roles: the registry, the scenario reader's hints and the CLI are made from it.
struct RoleInfo {
  Role role;
  const char* section;  // the scenario section: [contact], or [diagnostic.NAME] for Diagnostic
  bool required;        // a scenario must have it (plugin = none is refused)
  bool named;           // sections take a name: [diagnostic.NAME], several per scenario
};
inline constexpr RoleInfo kRoles[] = {
    {Role::Solid, "solid", true, false},         {Role::Contact, "contact", true, false},
    {Role::Fluid, "fluid", false, false},        {Role::Permeability, "permeability", false, false},
    {Role::Driver, "driver", false, false},      {Role::Initializer, "initializer", true, false},
    {Role::Diagnostic, "diagnostic", false, true}};
const RoleInfo& role_info(Role r);
// "[run] [solid] [contact] [fluid] [permeability] [driver] [initializer] [diagnostic.NAME]"
std::string section_list();
const char* to_string(Role r);
// Framework-owned keys that keep their value when a scenario swaps a section's plugin (they do
// not belong to the plugin): [fluid] rho_f, a diagnostic's interval / every / unavailable.
bool kept_on_plugin_swap(const std::string& section, const std::string& key);
std::optional<Role> role_from_section(const std::string& section);  // "diagnostic.x" -> Diagnostic

// Handed to a factory: the host's logger for this plugin instance. File options resolve with
// Params::path (against the scenario file that set them).
struct PluginContext {
  std::shared_ptr<spdlog::logger> log;
  std::string instance;  // the section name, e.g. "diagnostic.compaction"
  // Physical quantities shared by every plugin, declared once by the framework: [run] gravity
  // (magnitude) and the scenario's [fluid] rho_f (0 without a fluid).
  double gravity = 9.81;      // [m/s^2]
  double fluid_density = 0;  // [kg/m^3]
};

struct Manifest {
  int abi_version;
  const char* name;
  Role role;
  const char* description;
  void (*declare)(OptionSet& options);
  std::unique_ptr<Plugin> (*create)(const Params& params, const PluginContext& ctx);
};

}  // namespace liquefy

// Put once in a plugin's .cpp:  LIQUEFY_PLUGIN(name, Role::Solid, "description", declare, create)
#define LIQUEFY_PLUGIN(NAME, ROLE, DESCRIPTION, DECLARE, CREATE)                           \
  extern "C" BOOST_SYMBOL_EXPORT int liquefy_plugin_abi() { return ::liquefy::kAbiVersion; } \
  extern "C" BOOST_SYMBOL_EXPORT const ::liquefy::Manifest* liquefy_plugin_manifest() {      \
    static const ::liquefy::Manifest manifest{::liquefy::kAbiVersion, NAME, ROLE, DESCRIPTION, \
                                              DECLARE, CREATE};                              \
    return &manifest;                                                                        \
  }
