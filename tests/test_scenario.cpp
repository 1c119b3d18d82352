// Scenario files: composition, overrides, and one test per user-facing error message. Every
// error names the file (and line when known), the section and key, and what was expected.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "liquefy/error.hpp"
#include "liquefy/simulation.hpp"
#include <spdlog/spdlog.h>
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

const char* kBase = R"(# a small valid scenario
[run]
duration = 0.001

[solid]
plugin = dem2d

[contact]
plugin = linear-spring-dashpot
kn = 1e8

[driver]
plugin = sinusoid
amplitude = 0.0431e-2
gamma = 0.25

[initializer]
plugin = packing-file
file = PACKING

[diagnostic.compaction]
plugin = compaction
)";

std::string scenario_text(const std::string& extra_replace_from = "",
                          const std::string& extra_replace_to = "") {
  std::string s = kBase;
  auto p = s.find("PACKING");
  s.replace(p, 7, data("small-packing.txt"));
  if (!extra_replace_from.empty()) {
    auto q = s.find(extra_replace_from);
    REQUIRE(q != std::string::npos);
    s.replace(q, extra_replace_from.size(), extra_replace_to);
  }
  return s;
}

std::string write_scenario(const std::string& tag, const std::string& text) {
  std::string f = temp_dir(tag) + "/scenario.ini";
  write_file(f, text);
  return f;
}

ResolvedScenario resolve(const std::string& file, const std::vector<std::string>& sets = {}) {
  RawScenario raw = load_scenario(file);
  apply_overrides(raw, sets);
  return resolve_scenario(raw, registry());
}

void construct(const ResolvedScenario& r) {
  auto log = std::make_shared<spdlog::logger>("t");
  Simulation sim(r, registry(), log);
}

}  // namespace

TEST_CASE("a valid scenario resolves with every default filled in", "[scenario]") {
  auto r = resolve(write_scenario("ok", scenario_text()));
  const auto* c = r.find("contact");
  REQUIRE(c);
  CHECK(c->params.real("kn") == 1e8);
  CHECK(c->params.real("gamma") == 2.16e5);  // default from the plugin's declaration
  CHECK(c->params.is_default("gamma"));
  // kn = 1e8 is written in the file and is also the declared default: it counts as the default
  // (a resolved.ini, which writes every key, means what its scenario meant), origin kept
  CHECK(c->params.is_default("kn"));
  CHECK(c->params.origin("kn").file != "default");
  CHECK(r.find("diagnostic.compaction"));
  CHECK(r.find("run")->params.real("duration") == 0.001);
}

TEST_CASE("unknown key: names file, line, section and suggests the right key", "[scenario][errors]") {
  auto f = write_scenario("unknown", scenario_text("amplitude = ", "amplitud = "));
  CHECK_THROWS_WITH(resolve(f), Contains(f + ":14") && Contains("[driver] unknown key 'amplitud'") &&
                                    Contains("did you mean 'amplitude'"));
}

TEST_CASE("wrong type: names the key, the value and the expected type", "[scenario][errors]") {
  auto f = write_scenario("type", scenario_text("kn = 1e8", "kn = stiff"));
  CHECK_THROWS_WITH(resolve(f), Contains(f + ":10") && Contains("[contact] kn = stiff") &&
                                    Contains("expected a real number [N/m]"));
  auto g = write_scenario("type2", scenario_text("[contact]", "[contact]\nclip = maybe"));
  CHECK_THROWS_WITH(resolve(g), Contains("clip = maybe") && Contains("expected true or false"));
}

TEST_CASE("out-of-range value: negative stiffness is refused with the allowed range",
          "[scenario][errors]") {
  auto f = write_scenario("range", scenario_text("kn = 1e8", "kn = -1e8"));
  CHECK_THROWS_WITH(resolve(f), Contains("[contact] kn = -1e8") && Contains("expected a value > 0"));
}

TEST_CASE("missing scenario file and missing base file", "[scenario][errors]") {
  CHECK_THROWS_WITH(load_scenario("/nonexistent/s.ini"),
                    Contains("/nonexistent/s.ini") && Contains("cannot open scenario file"));
  auto f = write_scenario("base", "extends = nothere.ini\n" + scenario_text());
  CHECK_THROWS_WITH(load_scenario(f), Contains("extends = nothere.ini") &&
                                          Contains("base scenario not found"));
}

TEST_CASE("syntax errors and duplicate keys carry line numbers", "[scenario][errors]") {
  auto f = write_scenario("syntax", scenario_text("[solid]", "[solid]\nthis line is wrong"));
  CHECK_THROWS_WITH(load_scenario(f), Contains(f + ":6") && Contains("expected 'key = value'"));
  auto g = write_scenario("dup", scenario_text("kn = 1e8", "kn = 1e8\nkn = 2e8"));
  CHECK_THROWS_WITH(load_scenario(g), Contains("given twice") && Contains("first on line 10"));
}

TEST_CASE("unknown section, unknown plugin and missing plugin key", "[scenario][errors]") {
  auto f = write_scenario("sec", scenario_text("[driver]", "[drivr]"));
  CHECK_THROWS_WITH(resolve(f), Contains("unknown section [drivr]") && Contains("did you mean [driver]"));
  auto g = write_scenario("plug", scenario_text("plugin = sinusoid", "plugin = sinusiod"));
  CHECK_THROWS_WITH(resolve(g), Contains("plugin = sinusiod") && Contains("Did you mean 'sinusoid'"));
  auto h = write_scenario("noplug", scenario_text("plugin = dem2d", "skin = 1e-3"));
  CHECK_THROWS_WITH(resolve(h), Contains("[solid] needs 'plugin = NAME'") && Contains("dem2d"));
}

TEST_CASE("extends composes files; a derived file and --set override keys", "[scenario]") {
  std::string dir = temp_dir("extends");
  write_file(dir + "/base.ini", scenario_text());
  write_file(dir + "/derived.ini", "extends = base.ini\n[contact]\nmu = 0.3\n[driver]\ngamma = 0.1\n");
  auto r = resolve(dir + "/derived.ini", {"driver.amplitude=0.001", "contact.kn=2e8"});
  CHECK(r.find("contact")->params.real("mu") == 0.3);
  CHECK(r.find("contact")->params.real("kn") == 2e8);
  CHECK(r.find("contact")->params.origin("kn").file == "command line");
  CHECK(r.find("driver")->params.real("gamma") == 0.1);
  CHECK(r.find("driver")->params.origin("gamma").line == 5);
  CHECK(r.find("driver")->params.real("amplitude") == 0.001);
  CHECK_THROWS_WITH(resolve(dir + "/derived.ini", {"contact.kn"}), Contains("expected section.key=value"));
}

TEST_CASE("swapping a plugin with --set drops the old plugin's keys", "[scenario]") {
  auto f = write_scenario("swap", scenario_text());
  auto r = resolve(f, {"contact.plugin=hertz-mindlin", "contact.restitution=0.6"});
  CHECK(std::string(r.find("contact")->plugin->manifest->name) == "hertz-mindlin");
  CHECK(r.find("contact")->params.real("restitution") == 0.6);
  CHECK_FALSE(r.find("contact")->params.has("kn"));
}

TEST_CASE("the resolved scenario reproduces itself", "[scenario]") {
  auto r = resolve(write_scenario("rt", scenario_text()), {"contact.mu=0.25"});
  std::string dir = temp_dir("rt2");
  write_file(dir + "/resolved.ini", r.to_ini());
  auto r2 = resolve(dir + "/resolved.ini");
  REQUIRE(r2.sections.size() == r.sections.size());
  for (const auto& s : r.sections) {
    const auto* s2 = r2.find(s.name);
    REQUIRE(s2);
    for (const auto& [k, v] : s.params.values()) CHECK(format_value(s2->params.values().at(k)) == format_value(v));
  }
}

TEST_CASE("presets: keys over the files, --set over the preset, warnings outside the measured region",
          "[scenario]") {
  std::string dir = temp_dir("preset");
  write_file(dir + "/fast.ini",
             "# a preset\n[preset]\ntitle = Test preset\nspeedup = 3x (measured)\n"
             "[run]\ndt_factor = 0.2\n[contact]\nkn = 1e7\n"
             "[valid]\ndriver.gamma = 0.2 .. 0.3\ncontact.plugin = linear-spring-dashpot\n");
  write_file(dir + "/s.ini", scenario_text() + "\n");
  write_file(dir + "/with.ini", "extends = s.ini\n[run]\npreset = fast.ini\n[contact]\nkn = 5e8\n");
  auto r = resolve(dir + "/with.ini");
  CHECK(r.find("run")->params.real("dt_factor") == 0.2);
  CHECK(r.find("contact")->params.real("kn") == 1e7);  // over the scenario file's 5e8
  CHECK(r.preset.title == "Test preset");
  CHECK(r.preset.applied == std::vector<std::string>{"run.dt_factor = 0.2", "contact.kn = 1e7"});
  CHECK(r.preset.warnings.empty());
  // --set wins over the preset
  auto r2 = resolve(dir + "/with.ini", {"contact.kn=2e8"});
  CHECK(r2.find("contact")->params.real("kn") == 2e8);
  CHECK(r2.preset.applied == std::vector<std::string>{"run.dt_factor = 0.2"});
  // outside the measured region: a warning naming the bound and the value
  auto r3 = resolve(dir + "/with.ini", {"driver.gamma=0.1"});
  REQUIRE(r3.preset.warnings.size() == 1);
  CHECK_THAT(r3.preset.warnings[0], Contains("preset fast.ini was measured for driver.gamma = 0.2 .. 0.3") &&
                                        Contains("fast.ini:10") && Contains("this scenario has 0.1"));
  // a preset's key another plugin does not take: the error names the preset's line
  CHECK_THROWS_WITH(resolve(dir + "/with.ini", {"contact.plugin=hertz-mindlin"}),
                    Contains("fast.ini:8: [contact] unknown key 'kn'"));
  write_file(dir + "/dt.ini", "[preset]\ntitle = t\n[run]\ndt_factor = 0.2\n[valid]\ncontact.plugin = linear-spring-dashpot\n");
  auto r4 = resolve(dir + "/s.ini", {"run.preset=" + dir + "/dt.ini", "contact.plugin=hertz-mindlin"});
  CHECK_THAT(r4.preset.warnings.at(0), Contains("contact.plugin = linear-spring-dashpot") && Contains("has hertz-mindlin"));
  // resolved.ini keeps the preset's values and does not apply it twice
  write_file(dir + "/resolved.ini", r2.to_ini());
  auto r5 = resolve(dir + "/resolved.ini");
  CHECK(r5.find("contact")->params.real("kn") == 2e8);
  CHECK(r5.preset.file.empty());
  // bad presets
  CHECK_THROWS_WITH(resolve(dir + "/s.ini", {"run.preset=nowhere.ini"}), Contains("[run] preset = nowhere.ini: no such preset file"));
  write_file(dir + "/untitled.ini", "[run]\ndt_factor = 0.2\n");
  CHECK_THROWS_WITH(resolve(dir + "/s.ini", {"run.preset=" + dir + "/untitled.ini"}), Contains("a preset needs [preset] title"));
  write_file(dir + "/badbound.ini", "[preset]\ntitle = t\n[valid]\ndriver.gamma = 0.2 .. high\n");
  CHECK_THROWS_WITH(resolve(dir + "/s.ini", {"run.preset=" + dir + "/badbound.ini"}),
                    Contains("badbound.ini:4: [valid] driver.gamma = 0.2 .. high: expected LO .. HI"));
  write_file(dir + "/nested.ini", "[preset]\ntitle = t\n[run]\npreset = fast.ini\n");
  CHECK_THROWS_WITH(resolve(dir + "/s.ini", {"run.preset=" + dir + "/nested.ini"}), Contains("may not name another preset"));
  write_file(dir + "/badkey.ini", "[preset]\ntitle = t\nspeed = 2\n");
  CHECK_THROWS_WITH(resolve(dir + "/s.ini", {"run.preset=" + dir + "/badkey.ini"}), Contains("[preset] unknown key 'speed'"));
  write_file(dir + "/badsec.ini", "[preset]\ntitle = t\n[contact]\nkm = 1\n");
  CHECK_THROWS_WITH(resolve(dir + "/s.ini", {"run.preset=" + dir + "/badsec.ini"}), Contains("badsec.ini:4") && Contains("km"));
}

TEST_CASE("cross-field rules and bad physical input fail before any step runs", "[scenario][errors]") {
  SECTION("time step above the stable limit") {
    auto f = write_scenario("dt", scenario_text("duration = 0.001", "duration = 0.001\ndt = 2e-6"));
    CHECK_THROWS_WITH(construct(resolve(f)),
                      Contains("[run] dt = 2e-06") && Contains("above the stable limit") &&
                          Contains("max_dt_ratio"));
  }
  SECTION("missing packing file") {
    auto f = write_scenario("nopack", scenario_text());
    std::ifstream in(f);
    std::string text((std::istreambuf_iterator<char>(in)), {});
    text.replace(text.find(data("small-packing.txt")), data("small-packing.txt").size(), "gone.txt");
    write_file(f, text);
    CHECK_THROWS_WITH(construct(resolve(f)), Contains("[initializer] file = gone.txt") &&
                                                 Contains("packing file not found"));
  }
  SECTION("zero radius in a packing file") {
    std::string dir = temp_dir("zero");
    write_file(dir + "/p.txt", "# width 0.2\n1 0.1 0.0 0.005\n1 0.1 0.02 0.0\n");
    auto f = write_scenario("zero2", scenario_text());
    std::ifstream in(f);
    std::string text((std::istreambuf_iterator<char>(in)), {});
    text.replace(text.find(data("small-packing.txt")), data("small-packing.txt").size(), dir + "/p.txt");
    write_file(f, text);
    CHECK_THROWS_WITH(construct(resolve(f)), Contains(dir + "/p.txt:3") && Contains("radius must be > 0"));
  }
  SECTION("a step past velocity Verlet's stability limit (a chain of the smallest grains)") {
    auto f = write_scenario("verlet", scenario_text());
    // the chain's limit at Table I damping is 0.753 sqrt(m_min/k_n) (docs/speed-accuracy.md)
    const std::vector<std::string> sets = {"run.max_dt_ratio=0.63", "run.dt_factor=0.8"};
    CHECK_THROWS_WITH(construct(resolve(f, sets)),
                      Contains("[run] dt_factor = 0.8") && Contains("past the integrator's stability limit") &&
                          Contains("allow_unstable"));
    auto with = sets;
    with.push_back("run.allow_unstable=true");
    CHECK_NOTHROW(construct(resolve(f, with)));
    CHECK_NOTHROW(construct(resolve(f, {"run.max_dt_ratio=0.63", "run.dt_factor=0.7"})));
  }
  SECTION("frequency and gamma both given") {
    auto f = write_scenario("fg", scenario_text("gamma = 0.25", "gamma = 0.25\nfrequency = 10"));
    CHECK_THROWS_WITH(construct(resolve(f)), Contains("[driver] gamma = 0.25: give frequency or gamma, not both (frequency is given at "));
  }
  SECTION("neither frequency nor gamma") {
    auto f = write_scenario("fg0", scenario_text("gamma = 0.25", "start = 0"));
    CHECK_THROWS_WITH(construct(resolve(f)), Contains("[driver] needs frequency or gamma"));
  }
  SECTION("an optional value: auto unsets, a legacy 0 reads as unset with a deprecation warning") {
    auto f = write_scenario("dt0", scenario_text("gamma = 0.25", "gamma = 0.25"));
    auto auto_dt = resolve(f, {"run.dt=auto"});
    CHECK(!auto_dt.find("run")->params.has("dt"));
    CHECK(auto_dt.warnings.empty());
    auto zero = resolve(f, {"run.dt=0"});
    CHECK(!zero.find("run")->params.has("dt"));
    REQUIRE(zero.warnings.size() == 1);
    CHECK_THAT(zero.warnings[0], Contains("[run] dt = 0 is read as unset") && Contains("deprecated"));
    CHECK_THAT(zero.to_ini(), Contains("dt = auto    # [s] unset: automatic"));
    CHECK_THROWS_WITH(resolve(f, {"run.dt=-1"}), Contains("[run] dt = -1: expected a value > 0"));
  }
  SECTION("every error of a scenario in one pass") {
    auto f = write_scenario("many", scenario_text("gamma = 0.25", "gamma = 0.25"));
    CHECK_THROWS_WITH(resolve(f, {"contact.kn=-1", "contact.mu=abc", "run.duration=-2"}),
                      Contains("3 errors in ") && Contains("[contact] kn = -1") &&
                          Contains("[contact] mu = abc") && Contains("[run] duration = -2"));
  }
}

TEST_CASE("run folders: never overwritten without --force, nothing written for bad input",
          "[scenario][errors]") {
  std::string dir = temp_dir("runs");
  auto f = write_scenario("runs-s", scenario_text());
  RunRequest req;
  req.scenario = f;
  req.out = dir + "/out";
  req.quiet = true;
  Summary s = run_scenario(req, registry());
  CHECK(fs::exists(dir + "/out/summary.json"));
  CHECK(fs::exists(dir + "/out/resolved.ini"));
  CHECK(fs::exists(dir + "/out/log.txt"));
  CHECK(fs::exists(dir + "/out/compaction.csv"));
  CHECK_THROWS_WITH(run_scenario(req, registry()), Contains("exists; pass --force"));
  req.force = true;
  CHECK_NOTHROW(run_scenario(req, registry()));

  RunRequest bad = req;
  bad.out = dir + "/bad";
  bad.sets = {"contact.kn=-5"};
  CHECK_THROWS(run_scenario(bad, registry()));
  CHECK_FALSE(fs::exists(dir + "/bad"));
}

TEST_CASE("sections without keys, a folder as base, a runaway grain count: refused with the line",
          "[scenario][errors]") {
  const std::string base = data("small-layer.ini");
  auto f = write_scenario("emptysec", "extends = " + base + "\n[foo]\n");
  CHECK_THROWS_WITH(resolve(f), Contains(f + ":2: unknown section [foo]"));
  auto g = write_scenario("dotbase", "extends = .\n");
  CHECK_THROWS_WITH(resolve(g), Contains(g + ":1: extends = .: not a scenario file"));
  // a bare section the base has keeps the base's keys
  auto h = write_scenario("barefluid", "extends = " + base + "\n[fluid]\n");
  CHECK(resolve(h).find("fluid")->plugin != nullptr);
  auto c = write_scenario("count", "extends = " + base + "\n[initializer]\nplugin = sediment\ncount = 1000000000\n");
  CHECK_THROWS_WITH(resolve(c), Contains("[initializer] count = 1000000000: expected a value in [1, 1e+07]"));
}
