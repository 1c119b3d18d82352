// End to end through the CLI: the same scenario with each contact law by --set (no rebuild),
// `check`, `plugins`, `describe`, and the sediment preparation on a small box.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "liquefy/measure.hpp"
#include "liquefy/output.hpp"
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

const std::string kSmall = std::string(LIQUEFY_SOURCE_DIR) + "/tests/data/small-layer.ini";

}  // namespace

TEST_CASE("swap: one scenario, each contact law by --set, no rebuild", "[cli][swap]") {
  std::string dir = temp_dir("swap");
  std::map<std::string, std::string> phi;
  for (const auto& law : registry().names(Role::Contact)) {
    auto r = cli("run " + kSmall + " --quiet --out " + dir + "/" + law + " --set contact.plugin=" + law);
    INFO(r.out);
    REQUIRE(r.status == 0);
    std::string summary = slurp(dir + "/" + law + "/summary.json");
    CHECK_THAT(summary, Contains("\"contact\": \"" + law + "\""));
    CHECK_THAT(summary, Contains("\"status\": \"completed\""));
    CHECK_THAT(slurp(dir + "/" + law + "/resolved.ini"), Contains("plugin = " + law));
    phi[law] = slurp(dir + "/" + law + "/compaction.csv");
  }
  REQUIRE(phi.size() >= 2);
  CHECK(phi.begin()->second != std::next(phi.begin())->second);  // different physics ran
}

TEST_CASE("check prints the derived figures without running", "[cli]") {
  auto r = cli("check " + kSmall);
  INFO(r.out);
  REQUIRE(r.status == 0);
  for (const char* s : {"grains", "collision time", "time step", "dt/t_c", "Gamma = 0.25",
                        "f = ", "T = ", "steps", "estimated wall", "valid"})
    CHECK_THAT(r.out, Contains(s));
  auto bad = cli("check " + kSmall + " --set contact.kn=-1");
  CHECK(bad.status == 1);
  CHECK_THAT(bad.out, Contains("[contact] kn = -1") && Contains("expected a value > 0"));
}

TEST_CASE("plugins and describe", "[cli]") {
  auto p = cli("plugins");
  REQUIRE(p.status == 0);
  for (const char* n : {"dem2d", "linear-spring-dashpot", "hertz-mindlin", "hpp", "sinusoid",
                        "sediment", "packing-file", "compaction", "liquefy-dem2d.so"})
    CHECK_THAT(p.out, Contains(n));
  auto d = cli("describe linear-spring-dashpot");
  REQUIRE(d.status == 0);
  CHECK_THAT(d.out, Contains("kn") && Contains("[N/m]") && Contains("100000000") &&
                        Contains("Normal spring stiffness"));
  auto u = cli("describe no-such-plugin");
  CHECK(u.status == 1);
  CHECK_THAT(u.out, Contains("unknown plugin 'no-such-plugin'"));
}

TEST_CASE("sediment: a small bed is deposited, settles and is saved", "[initializer]") {
  std::string dir = temp_dir("sed");
  auto r = cli("run " + std::string(LIQUEFY_SOURCE_DIR) + "/scenarios/prepare-paper-packing.ini --quiet --out " +
               dir + "/prep --set initializer.count=60 --set initializer.width=0.12" +
               " --set initializer.deposit_time=0.4 --set initializer.settle_time=0.03" +
               " --set initializer.shake_time=0.03 --set initializer.relax_time=0.1");
  INFO(r.out);
  REQUIRE(r.status == 0);
  Packing p = read_packing(dir + "/prep/packing.txt");
  CHECK(p.width == Approx(0.12));
  std::size_t nfree = 0;
  double wall_span = 0, ymax = 0, vmax = 0;
  for (const auto& row : p.rows) {
    if (row.kind == 1) {
      wall_span += 2 * row.r;
      CHECK(row.y == 0.0);
    } else {
      ++nfree;
      CHECK(2 * row.r >= 0.008 - 1e-12);
      CHECK(2 * row.r <= 0.012 + 1e-12);
      ymax = std::max(ymax, row.y);
      vmax = std::max(vmax, std::hypot(row.vx, row.vy));
    }
  }
  CHECK(nfree == 60);
  CHECK(wall_span == Approx(0.12).epsilon(1e-12));  // the glued wall spans the period exactly
  // 60 grains of ~1 cm in a 12 cm box: about 5 rows once deposited (the lattice was 6 rows tall
  // from 1.4 cm up); all at rest (< 5 cm/s after relaxation).
  CHECK(ymax < 0.075);
  CHECK(vmax < 0.05);
}

TEST_CASE("run ahead: the two half kicks in one pass give the same bits as the steps apart",
          "[cli][dem]") {
  // The small layer with DPP, every grain written at 17 digits every 1 ms (5 snapshots of the
  // grains and of the grid, t = 0 .. 4 ms), and a diagnostic every 7 steps. Run A
  // as it comes: between the diagnostics the steps run the next step's first half at the end of
  // the step before (performance.steps_run_ahead counts them). Run B adds a diagnostic due at
  // every step, so that no step runs ahead. Same outputs byte for byte, at 1 and 2 threads.
  const std::string dir = temp_dir("run-ahead");
  const std::string common = " --quiet --set fluid.plugin=dpp --set permeability.plugin=kozeny-carman"
                             " --set diagnostic.snap.plugin=snapshots"
                             " --set diagnostic.snap.precision=17 --set diagnostic.snap.interval=0.001"
                             " --set diagnostic.seventh.plugin=compaction --set diagnostic.seventh.every=7";
  for (const char* threads : {"1", "2"}) {
    const std::string a = dir + "/a" + threads, b = dir + "/b" + threads;
    auto ra = cli("run " + kSmall + common + " --set solid.threads=" + threads + " --out " + a);
    auto rb = cli("run " + kSmall + common + " --set solid.threads=" + threads + " --out " + b +
                  " --set diagnostic.each.plugin=compaction --set diagnostic.each.every=1");
    INFO(ra.out << rb.out);
    REQUIRE(ra.status == 0);
    REQUIRE(rb.status == 0);
    const std::string sa = slurp(a + "/summary.json"), sb = slurp(b + "/summary.json");
    const auto ahead = [](const std::string& summary) {
      const auto at = summary.find("\"steps_run_ahead\": ");
      REQUIRE(at != std::string::npos);
      return std::stoll(summary.substr(at + 19));
    };
    const long long steps = static_cast<long long>(std::llround(0.004 / 2.66e-7));
    CHECK(ahead(sa) > steps / 2);  // most steps ran ahead (the guard's, every 16th, never do)
    CHECK(ahead(sb) == 0);
    const auto outputs = [](const std::string& run) {
      std::set<std::string> files;
      for (const auto& e : fs::recursive_directory_iterator(run)) {
        const auto ext = e.path().extension();
        if (ext == ".vtp" || ext == ".vti" || e.path().filename() == "compaction.csv" ||
            e.path().filename() == "seventh.csv")
          files.insert(fs::relative(e.path(), run).string());
      }
      return files;
    };
    const auto files = outputs(a);
    CHECK(files == outputs(b));
    CHECK(files.size() == 12);  // 5 + 5 snapshots, the compaction CSV, the every-7-steps CSV
    for (const auto& rel : files) {
      INFO(threads << " threads: " << rel);
      CHECK(slurp(a + "/" + rel) == slurp(b + "/" + rel));
    }

  }
}

TEST_CASE("runtime guard: a blow-up stops the run naming step, time and grain, outputs kept",
          "[cli][guard]") {
  // dt = 0.61 t_c on the small layer: the contacts gain energy at every step (Verlet is stable
  // only for omega dt < 2 on each contact, and the pairs' stiffness adds up in a packing).
  const std::string dir = temp_dir("guard");
  auto r = cli("run " + kSmall + " --set run.dt=3.2e-6 --set run.max_dt_ratio=0.63 --set run.allow_unstable=true --set run.duration=0.05 --out " +
               dir + "/blow --quiet");
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("blow-up at step") && Contains("above [run] max_speed = 50 m/s") &&
                        Contains("outputs up to then kept"));
  CHECK_THAT(slurp(dir + "/blow/summary.json"), Contains("\"status\": \"failed at t = ") && Contains("blow-up at step"));
  Csv c = read_csv(dir + "/blow/compaction.csv");
  REQUIRE_FALSE(c.rows.empty());
  CHECK(c.rows.back()[0] < 1e-3);  // stopped within a millisecond, not after 0.05 s at 8 m height
  // non-finite state (gravity 1e300 overflows within a few steps)
  auto g = cli("run " + kSmall + " --set run.gravity=1e300 --out " + dir + "/inf --quiet");
  CHECK(g.status == 1);
  CHECK_THAT(g.out, Contains("blow-up at step 16") && Contains("non-finite state"));
  // the same step well below the limit runs: the guard does not fire on a healthy run
  auto ok = cli("run " + kSmall + " --out " + dir + "/ok --quiet");
  CHECK(ok.status == 0);
  // the explicit pore-pressure step past its limit is refused at its first step (the operator's
  // largest eigenvalue; check's phi0 estimate is lower where the legacy surface rule leaves loose
  // cells at the top: 0.26 against 0.12) unless allow_unstable asks to see it fail
  const std::string ex = std::string(LIQUEFY_SOURCE_DIR) + "/scenarios/verification/explicit-dpp.ini";
  auto eu = cli("run " + ex + " --set run.dt=2.8e-7 --set run.duration=0.001 --set fluid.surface=cell-average --out " +
                dir + "/euler --quiet");
  CHECK(eu.status == 1);
  CHECK_THAT(eu.out, Contains("[fluid] integrator = euler") && Contains("> 0.25") && Contains("the explicit step is unstable"));
  auto eu2 = cli("check " + ex + " --set fluid.every=3");
  CHECK(eu2.status == 1);
  CHECK_THAT(eu2.out, Contains("euler needs r = D dt_c / h^2 <= 0.25, here 0.33"));
  // the coupling interval past the grains' Darcy relaxation time: refused, or run on request
  const std::string small_dpp = data("run-small.ini");
  auto cp = cli("check " + small_dpp + " --set fluid.every=4000");
  CHECK(cp.status == 1);
  CHECK_THAT(cp.out, Contains("[fluid] every = 4000") && Contains("Darcy relaxation time"));
  auto cp2 = cli("check " + small_dpp + " --set fluid.every=4000 --set fluid.allow_unstable=true");
  CHECK(cp2.status == 0);
  CHECK_THAT(cp2.out, Contains("unstable, run anyway (allow_unstable = true)"));
  // non-finite reals, unreachable step counts and an empty --out: refused naming the key
  for (const char* s : {"run.duration=inf", "contact.kn=inf", "driver.gamma=nan"}) {
    auto b = cli("check " + kSmall + " --set " + s);
    INFO(s << ": " << b.out);
    CHECK(b.status == 1);
    CHECK_THAT(b.out, Contains("expected a finite real number"));
  }
  for (const char* s : {"run.duration=1e300", "run.dt=1e-300", "contact.kn=1e300"}) {
    auto b = cli("check " + kSmall + " --set " + s);
    INFO(s << ": " << b.out);
    CHECK(b.status == 1);
    CHECK_THAT(b.out, Contains("[run] duration") && Contains("steps, more than 1e12"));
  }
  auto eo = cli("run " + kSmall + " --out ''");
  CHECK(eo.status == 1);
  CHECK_THAT(eo.out, Contains("--out needs a folder name"));
  // an overdamped contact has no collision time: refused before anything runs
  auto od = cli("check " + kSmall + " --set contact.gamma=1e7");
  CHECK(od.status == 1);
  CHECK_THAT(od.out, Contains("[contact] linear-spring-dashpot: no finite collision time") && Contains("overdamped"));
}
