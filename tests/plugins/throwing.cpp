// A well-formed plugin whose factory throws a plain std::exception: the host must turn it into
// an error that names the section and the plugin.
#include <stdexcept>

#include "liquefy/plugin.hpp"

namespace {
void declare(liquefy::OptionSet& o) { o.real("x", 1.0, "1", "unused"); }
std::unique_ptr<liquefy::Plugin> create(const liquefy::Params&, const liquefy::PluginContext&) {
  throw std::runtime_error("deliberate failure inside the plugin");
}
}  // namespace

LIQUEFY_PLUGIN("test-throwing", ::liquefy::Role::Driver, "test plugin whose factory throws",
               declare, create)
