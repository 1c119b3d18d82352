// A plugin built against a different ABI version: the host must refuse it by name.
#include "liquefy/plugin.hpp"

extern "C" BOOST_SYMBOL_EXPORT int liquefy_plugin_abi() { return 999; }
extern "C" BOOST_SYMBOL_EXPORT const liquefy::Manifest* liquefy_plugin_manifest() { return nullptr; }
