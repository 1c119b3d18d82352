// Composing scenarios as a new user meets them: swapping the fluid model under diagnostics that
// need its grid, disabling inherited sections, the keys a swap drops, unused sections, the
// version, and --quiet keeping the run's log.
#include <catch2/catch.hpp>

#include <sched.h>

#include "support.hpp"

using namespace liquefy::test;

namespace {
const std::string demo = std::string(LIQUEFY_SOURCE_DIR) + "/scenarios/demo.ini";
}

TEST_CASE("the README's fluid swap: grid diagnostics are skipped with a reason, dropped keys "
          "and the unused [permeability] are listed",
          "[composing]") {
  auto r = cli("check " + demo + " --set fluid.plugin=hpp");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(r.out.find("skipped         [diagnostic.probes] probes needs a fluid model with a pressure grid") != std::string::npos);
  CHECK(r.out.find("skipped         [diagnostic.front]") != std::string::npos);
  CHECK(r.out.find("dropped key     [fluid] every = 10 (") != std::string::npos);
  CHECK(r.out.find("demo.ini:20): plugin dpp -> hpp (command line)") != std::string::npos);
  CHECK(r.out.find("note            [permeability] kozeny-carman is not used") != std::string::npos);
}

TEST_CASE("unavailable = fail makes a grid diagnostic under hpp an error naming the file",
          "[composing]") {
  auto r = cli("check " + demo + " --set fluid.plugin=hpp --set diagnostic.probes.unavailable=fail");
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK(r.out.find("demo.ini: [diagnostic.probes] probes needs a fluid model with a pressure grid") != std::string::npos);
  CHECK(r.out.find("unavailable = skip, or plugin = none") != std::string::npos);
}

TEST_CASE("plugin = none disables an inherited section; required roles refuse it", "[composing]") {
  auto r = cli("check " + demo + " --set diagnostic.snapshots.plugin=none --set driver.plugin=none " +
               "--set diagnostic.probes.smooth_cycles=0 --set diagnostic.profiles.cycles=0 --set diagnostic.front.window=0.05");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(r.out.find("[diagnostic.snapshots] snapshots") == std::string::npos);
  CHECK(r.out.find("disabled        [diagnostic.snapshots (command line)] by plugin = none") != std::string::npos);
  CHECK(r.out.find("shaking         none") != std::string::npos);
  auto bad = cli("check " + demo + " --set contact.plugin=none");
  CHECK(bad.status == 1);
  CHECK(bad.out.find("[contact] plugin = none: a scenario needs a contact plugin") != std::string::npos);
}

TEST_CASE("unknown sections list every role's section, [permeability] included", "[composing]") {
  const std::string dir = temp_dir("sections");
  write_file(dir + "/s.ini", "[permeabilty]\nplugin = constant-kappa\n");
  auto r = cli("check " + dir + "/s.ini");
  CHECK(r.status == 1);
  CHECK(r.out.find("did you mean [permeability]?") != std::string::npos);
  CHECK(r.out.find("Sections: [run] [solid] [contact] [fluid] [permeability] [driver] [initializer] [diagnostic.NAME]") != std::string::npos);
}

TEST_CASE("liquefy --version, and summary.json records version, commit and each role's library", "[composing]") {
  auto v = cli("--version");
  CHECK(v.status == 0);
  CHECK(v.out.rfind("liquefy 0.1.0 (commit ", 0) == 0);
  const std::string dir = temp_dir("quiet");
  auto r = cli("run " + demo + " --set run.duration=0.002 --set diagnostic.snapshots.plugin=none --out " + dir +
               "/run --quiet");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(r.out.find("[info]") == std::string::npos);  // quiet console
  const std::string log = slurp(dir + "/run/log.txt");
  CHECK(log.find("[info] run folder") != std::string::npos);  // the log keeps everything
  const std::string summary = slurp(dir + "/run/summary.json");
  CHECK(summary.find("\"commit\"") != std::string::npos);
  CHECK(summary.find("\"sha256\"") != std::string::npos);
  CHECK(summary.find("liquefy-dpp.so") != std::string::npos);
}

TEST_CASE("the coupling interval in seconds: rounded to whole steps, one of every", "[composing]") {
  // drained: the swap drops demo.ini's every = 10, so the interval may be given in seconds
  auto r = cli("check " + demo + " --set fluid.plugin=drained --set fluid.coupling_interval=2.663e-6");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(r.out.find("fluid coupling  every 10 solid steps = 2.663e-06 s") != std::string::npos);
  auto both = cli("check " + demo + " --set fluid.coupling_interval=1e-5");  // demo.ini sets every
  CHECK(both.status == 1);
  CHECK(both.out.find("give every or coupling_interval, not both") != std::string::npos);
  auto tiny = cli("check " + demo + " --set fluid.plugin=drained --set fluid.coupling_interval=1e-9");
  INFO(tiny.out);
  CHECK(tiny.status == 1);
  CHECK(tiny.out.find("[fluid] coupling_interval = 1e-09: shorter than one solid step") != std::string::npos);
}

TEST_CASE("the fluid level above the grains' top, or absolute, not both", "[composing]") {
  const std::string dir = temp_dir("level");
  auto r = cli("run " + demo + " --set fluid.plugin=hpp --set fluid.level_above_top=0.01 --set run.duration=0.0005 "
               "--set diagnostic.snapshots.plugin=none --out " + dir + "/a --quiet");
  INFO(r.out);
  REQUIRE(r.status == 0);
  auto base = cli("run " + demo + " --set fluid.plugin=hpp --set run.duration=0.0005 "
                  "--set diagnostic.snapshots.plugin=none --out " + dir + "/b --quiet");
  REQUIRE(base.status == 0);
  auto level = [&](const std::string& run) {
    const std::string s = slurp(dir + "/" + run + "/summary.json");
    const auto k = s.find("\"level_m\"");
    REQUIRE(k != std::string::npos);
    return std::stod(s.substr(s.find(':', k) + 1));
  };
  CHECK(level("a") == Approx(level("b") + 0.01).epsilon(1e-9));
  auto both = cli("check " + demo + " --set fluid.level=0.3 --set fluid.level_above_top=0.01");
  CHECK(both.status == 1);
  CHECK(both.out.find("give level or level_above_top, not both") != std::string::npos);
}

TEST_CASE("a run folder written by liquefy 0.1 still checks: legacy zeros and retired keys are "
          "deprecation warnings",
          "[composing]") {
  const std::string dir = temp_dir("legacy");
  write_file(dir + "/resolved.ini", slurp(data("run-small/resolved.ini")));
  write_file(dir + "/small-packing.txt", slurp(data("small-packing.txt")));
  auto r = cli("check " + dir + "/resolved.ini");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(r.out.find("[run] dt = 0 is read as unset (automatic") != std::string::npos);
  CHECK(r.out.find("[driver] g = 9.81 is ignored: the key was retired ([run] gravity") != std::string::npos);
  CHECK(r.out.find("[permeability] alpha = 0 is read as unset") != std::string::npos);
  CHECK(r.out.find("status          valid") != std::string::npos);
}

TEST_CASE("a run folder with a coupling interval in seconds re-runs from its resolved.ini",
          "[composing]") {
  const std::string dir = temp_dir("rerun");
  auto r = cli("run " + demo + " --set fluid.plugin=drained --set fluid.coupling_interval=2.663e-6 "
               "--set run.duration=0.0003 --set diagnostic.snapshots.plugin=none --out " + dir + "/a --quiet");
  INFO(r.out);
  REQUIRE(r.status == 0);
  auto again = cli("check " + dir + "/a/resolved.ini");
  INFO(again.out);
  CHECK(again.status == 0);
  CHECK(again.out.find("fluid coupling  every 10 solid steps") != std::string::npos);
}

TEST_CASE("a retired key at another value than its replacement is refused", "[composing]") {
  auto r = cli("check " + demo + " --set driver.g=9.7");
  CHECK(r.status == 1);
  CHECK(r.out.find("[driver] g = 9.7: retired: [run] gravity") != std::string::npos);
  auto same = cli("check " + demo + " --set driver.g=9.81");
  CHECK(same.status == 0);
}

TEST_CASE("check's wall-time estimate is measured on this machine, unless the bed is prepared",
          "[composing][estimate]") {
  auto r = cli("check " + demo + " --calibrate 0.3");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(r.out.find("calibrated on this machine (") != std::string::npos);
  CHECK(r.out.find("fluid and driver included") != std::string::npos);
  auto none = cli("check " + demo + " --calibrate 0");
  CHECK(none.out.find("on one thread (at 4e+07 particle-steps/s") != std::string::npos);
  auto prep = cli("check " + std::string(LIQUEFY_SOURCE_DIR) + "/scenarios/prepare-narrow-packing.ini");
  INFO(prep.out);
  CHECK(prep.out.find("not calibrated: the initializer prepares the bed") != std::string::npos);
  auto bad = cli("check " + demo + " --calibrate -1");
  CHECK(bad.status == 1);
  CHECK(bad.out.find("--calibrate: expected 0 to 3600 seconds") != std::string::npos);
}

TEST_CASE("check's calibration leaves out the solid's settling steps, or says it could not",
          "[composing][estimate]") {
  // The paper layer (2 240 free grains): `threads = auto` makes a team of two on two CPUs, whose
  // thread choice settles after 2 176 steps (ThreadChoice::settling_steps). A budget of 0.02 s
  // cannot reach them (that would take 1.5e5 steps/s, 3.5e8 particle-steps/s), and check says
  // the timing includes them; one thread has nothing to settle.
  cpu_set_t set;  // (dem2d sizes its team from the affinity mask, not the host's CPUs)
  if (sched_getaffinity(0, sizeof set, &set) != 0 || CPU_COUNT(&set) < 2) {
    WARN("one CPU: auto makes no team here, nothing settles");
    return;
  }
  const std::string paper = std::string(LIQUEFY_SOURCE_DIR) + "/scenarios/paper-dpp-gamma0.25.ini";
  const std::string note = "the solid's first 2176 steps (its thread choice) outlast the warm-up";
  auto short_auto = cli("check " + paper + " --calibrate 0.02");
  INFO(short_auto.out);
  REQUIRE(short_auto.status == 0);
  CHECK(short_auto.out.find(note) != std::string::npos);
  auto one = cli("check " + paper + " --calibrate 0.02 --set solid.threads=1");
  INFO(one.out);
  REQUIRE(one.status == 0);
  CHECK(one.out.find("calibrated on this machine (") != std::string::npos);
  CHECK(one.out.find("outlast the warm-up") == std::string::npos);
}
