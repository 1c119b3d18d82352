// The plugin loader: every plugin comes from its own library through the one ABI entry; bad
// libraries are refused with the file and the reason.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "liquefy/error.hpp"
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;
using Catch::Matchers::Contains;

TEST_CASE("each built-in plugin is loaded from its own library", "[plugins]") {
  const std::vector<std::pair<std::string, Role>> expected = {
      {"dem2d", Role::Solid},          {"linear-spring-dashpot", Role::Contact},
      {"hertz-mindlin", Role::Contact}, {"hpp", Role::Fluid},
      {"sinusoid", Role::Driver},      {"sediment", Role::Initializer},
      {"packing-file", Role::Initializer}, {"compaction", Role::Diagnostic}};
  for (const auto& [name, role] : expected) {
    const PluginEntry& e = registry().find(name);
    CHECK(e.manifest->role == role);
    CHECK(e.library.filename().string() == "liquefy-" + name + ".so");
    CHECK(std::filesystem::exists(e.library));
    CHECK(e.manifest->abi_version == kAbiVersion);
    CHECK_FALSE(e.options.specs().empty());
  }
  CHECK(registry().rejected().empty());
}

TEST_CASE("an unknown plugin name lists the valid ones and suggests the closest", "[plugins]") {
  CHECK_THROWS_WITH(registry().find("linear-spring-dashpt", Role::Contact),
                    Contains("unknown plugin 'linear-spring-dashpt'") &&
                        Contains("Did you mean 'linear-spring-dashpot'") &&
                        Contains("hertz-mindlin") && Contains("liquefy-hertz-mindlin.so"));
  CHECK_THROWS_WITH(registry().find("dem2d", Role::Contact),
                    Contains("is a solid plugin, not a contact plugin"));
}

TEST_CASE("missing, broken, foreign and ABI-mismatched libraries give clear errors",
          "[plugins]") {
  PluginRegistry reg(std::vector<std::filesystem::path>{});
  const std::string dir = LIQUEFY_TEST_PLUGIN_DIR;
  CHECK_THROWS_WITH(reg.load("/nonexistent/liquefy-x.so"),
                    Contains("/nonexistent/liquefy-x.so") && Contains("cannot load plugin library"));
  const std::string broken = temp_dir("broken") + "/liquefy-broken.so";
  std::ofstream(broken) << "this is not an ELF file\n";
  CHECK_THROWS_WITH(reg.load(broken), Contains(broken) && Contains("cannot load plugin library"));
  CHECK_THROWS_WITH(reg.load(dir + "/test-no_manifest.so"),
                    Contains("test-no_manifest.so") && Contains("not a liquefy plugin"));
  CHECK_THROWS_WITH(reg.load(dir + "/test-bad_abi.so"),
                    Contains("test-bad_abi.so") && Contains("ABI version 999") &&
                        Contains("expects " + std::to_string(kAbiVersion)));
  CHECK(reg.plugins().empty());
}

TEST_CASE("a directory on the search path with bad libraries: they are listed as rejected",
          "[plugins]") {
  PluginRegistry reg(std::vector<std::filesystem::path>{LIQUEFY_TEST_PLUGIN_DIR});
  CHECK(reg.rejected().size() == 2);
  REQUIRE(reg.try_find("test-throwing"));
  CHECK_THROWS_WITH(reg.find("nothing-here"), Contains("rejected") && Contains("test-bad_abi.so"));
}

TEST_CASE("exceptions thrown inside a plugin come out as the host's, naming the plugin",
          "[plugins]") {
  PluginRegistry reg(std::vector<std::filesystem::path>{LIQUEFY_TEST_PLUGIN_DIR});
  const PluginEntry& e = reg.find("test-throwing");
  Params p = parse_section("driver", e.options, {}, "test");
  PluginContext ctx;
  CHECK_THROWS_AS(reg.create(e, p, ctx), Error);
  CHECK_THROWS_WITH(reg.create(e, p, ctx), Contains("[driver] plugin 'test-throwing'") &&
                                               Contains("deliberate failure"));
}

TEST_CASE("LIQUEFY_PLUGIN_PATH is searched first", "[plugins]") {
  ::setenv("LIQUEFY_PLUGIN_PATH", "/tmp/a:/tmp/b", 1);
  auto path = PluginRegistry::default_search_path();
  ::unsetenv("LIQUEFY_PLUGIN_PATH");
  REQUIRE(path.size() >= 3);
  CHECK(path[0] == "/tmp/a");
  CHECK(path[1] == "/tmp/b");
  CHECK_THAT(path[2].string(), Contains("lib/liquefy/plugins"));
}
