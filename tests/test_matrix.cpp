// Matrices: expressions, matrix files (expansion, names, stages, bad input naming file, line and
// key), expectations on synthetic results (each kind passing and failing, replicas, cells that
// did not complete), and the cell identity hash. The runner itself (processes, resume, locks,
// crashes, SLURM) is exercised through the CLI by tests/check-matrix.sh and check-matrix-slurm.sh.
#include <dlfcn.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>

#include "liquefy/error.hpp"
#include "liquefy/expression.hpp"
#include "liquefy/matrix.hpp"
#include "liquefy/matrix_run.hpp"
#include "liquefy/registry.hpp"
#include "liquefy/scenario.hpp"
#include "liquefy/version.hpp"
#include "../framework/src/build_files.hpp"
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

double eval(const std::string& text, const std::map<std::string, ExprValue>& vars = {}) {
  return Expression::parse(text, "t").number([&](const std::string& n) -> std::optional<ExprValue> {
    auto it = vars.find(n);
    if (it == vars.end()) return std::nullopt;
    return it->second;
  });
}

// A matrix file in a fresh folder, next to a copy of the small test layer's scenario.
std::string matrix_file(const std::string& tag, const std::string& text) {
  const std::string dir = temp_dir("matrix-" + tag);
  write_file(dir + "/m.ini", text);
  return dir + "/m.ini";
}

const std::string kHead = "[matrix]\nscenario = " + data("small-layer.ini") + "\n";

std::string error_of(const std::string& text) {
  try {
    load_matrix(matrix_file("err", text));
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

CellResult done(std::map<std::string, ExprValue> figures) {
  CellResult r;
  r.status = "completed";
  r.figures = std::move(figures);
  return r;
}

}  // namespace

TEST_CASE("expressions: precedence, functions, strings, errors with the column", "[matrix]") {
  CHECK(eval("1 + 2 * 3") == 7);
  CHECK(eval("-2^2") == -4);        // unary minus binds looser than ^
  CHECK(eval("2^3^2") == 512);      // right-associative
  CHECK(eval("(1 + 2) * 3") == 9);
  CHECK(eval("exp(0) + sqrt(16) + abs(-2) + log10(100) + pow(2, 3) + min(4, 1, 3) + max(1, 5)") == 23);
  CHECK(eval("pi") == Approx(M_PI));
  CHECK(eval("driver.gamma >= 0.15 and mode == \"dpp\"", {{"driver.gamma", 0.2}, {"mode", std::string("dpp")}}) == 1);
  CHECK(eval("driver.gamma >= 0.15 and mode == 'dpp'", {{"driver.gamma", 0.1}, {"mode", std::string("dpp")}}) == 0);
  CHECK(eval("not 0 || 0") == 1);
  CHECK(eval("a.b_c.d / 2", {{"a.b_c.d", 3.0}}) == 1.5);
  CHECK_THROWS_WITH(eval("1 + * 2"), Contains("t: '1 + * 2'") && Contains("column 5"));
  CHECK_THROWS_WITH(eval("foo(1)"), Contains("unknown function 'foo'"));
  CHECK_THROWS_WITH(eval("(1 + 2"), Contains("missing ')'"));
  CHECK_THROWS_WITH(eval("x + 1"), Contains("unknown name 'x'"));
  CHECK_THROWS_WITH(eval("mode + 1", {{"mode", std::string("dpp")}}), Contains("needs a number"));
  CHECK_THROWS_WITH(eval("mode == 1", {{"mode", std::string("dpp")}}), Contains("cannot compare"));
  CHECK(Expression::parse("a + b * a", "t").names() == std::vector<std::string>{"a", "b"});
}

TEST_CASE("matrix files: cartesian products, zipped keys, ranges and names", "[matrix]") {
  Matrix m = load_matrix(matrix_file("expand", kHead +
                                                   "[axis.gamma]\ndriver.gamma = range(0.05, 0.3, 0.05)\n"
                                                   "[axis.drive]\ndriver.amplitude = 0.001, 0.002\n"
                                                   "driver.start = 0, 0.1\nlabels = small, large\n"
                                                   "[axis.k]\npermeability.kappa0 = logspace(1e-12, 1e-10, 3)\n"));
  REQUIRE(m.axes.size() == 3);
  CHECK(m.axes[0].size() == 6);
  std::vector<std::string> g;
  for (const auto& v : m.axes[0].values[0]) g.push_back(v.text);
  CHECK(g == std::vector<std::string>{"0.05", "0.1", "0.15", "0.2", "0.25", "0.3"});
  CHECK(m.axes[2].values[0][1].text == "1e-11");
  CHECK(m.cells.size() == 6 * 2 * 3);
  CHECK(m.cells.front().name == "gamma0.05_drivesmall_k1e-12");
  CHECK(m.cells.back().name == "gamma0.3_drivelarge_k1e-10");
  // zipped keys travel together; values carry the matrix file's line
  RawScenario raw = m.scenario(m.cells[3], "/tmp/out");  // gamma 0.05, large, 1e-12
  CHECK(raw.sections["driver"]["amplitude"].text == "0.002");
  CHECK(raw.sections["driver"]["start"].text == "0.1");
  CHECK(raw.sections["driver"]["amplitude"].origin.line == 6);
  CHECK(std::get<double>(*m.axis_value(m.cells[3], "gamma")) == 0.05);

  Matrix t = load_matrix(matrix_file("template", kHead + "name = G{g}-{mode}\n"
                                                         "[axis.g]\ndriver.gamma = linspace(0.1, 0.2, 3)\n"
                                                         "[axis.mode]\nfluid.plugin = hpp, dpp\n"));
  CHECK(t.cells[1].name == "G0.1-dpp");
  CHECK(t.cells[2].name == "G0.15-hpp");
}

TEST_CASE("matrix files: overrides apply where their clause holds; stages order and feed cells",
          "[matrix]") {
  Matrix m = load_matrix(matrix_file("stages", kHead +
                                                   "initializer.file = ${pack}/packing.txt\n"
                                                   "[stage.pack]\nscenario = " +
                                                   data("small-layer.ini") +
                                                   "\nrun.save_packing = packing.txt\n"
                                                   "[axis.friction]\nstage = pack\nrun.title = a, b\n"
                                                   "[axis.gamma]\ndriver.gamma = 0.1, 0.25\n"
                                                   "[override.long]\nwhere = gamma >= 0.25\nrun.duration = 2\n"));
  REQUIRE(m.stages.size() == 2);
  CHECK(m.stages[0].name == "pack");
  CHECK(m.stages[1].name == "main");
  CHECK(m.stages[1].needs == std::vector<std::string>{"pack"});
  REQUIRE(m.cells.size() == 2 + 4);
  CHECK(m.cells[0].stage == "pack");
  const MatrixCell& c = m.cells[5];  // friction b, gamma 0.25
  CHECK(c.name == "frictionb_gamma0.25");
  CHECK(c.upstream.at("pack") == "frictionb");
  RawScenario raw = m.scenario(c, "/tmp/mout");
  CHECK(raw.sections["initializer"]["file"].text == "/tmp/mout/pack/frictionb/packing.txt");
  CHECK(raw.sections["run"]["duration"].text == "2");
  CHECK(raw.sections["run"]["title"].text == "Small test layer");  // the pack axis stays upstream
  CHECK(m.scenario(m.cells[2], "/tmp/mout").sections["run"]["duration"].text == "0.004");
}

TEST_CASE("matrix files: a stage's where keeps only the combinations it names (one knob at a time)",
          "[matrix]") {
  // A reference and one knob at a time: 3 x 3 combinations, of which 5 are kept.
  Matrix m = load_matrix(matrix_file("where", kHead +
                                                  "where = (dt != 0.1) + (g != 0.25) <= 1\n"
                                                  "[axis.dt]\nrun.dt_factor = 0.1, 0.05, 0.2\n"
                                                  "[axis.g]\ndriver.gamma = 0.25, 0.1, 0.3\n"));
  REQUIRE(m.cells.size() == 5);
  std::vector<std::string> names;
  for (const auto& c : m.cells) names.push_back(c.name);
  CHECK(names == std::vector<std::string>{"dt0.1_g0.25", "dt0.1_g0.1", "dt0.1_g0.3", "dt0.05_g0.25",
                                          "dt0.2_g0.25"});
  for (std::size_t i = 0; i < m.cells.size(); ++i) CHECK(m.cells[i].index == i);  // SLURM indices dense
  // Upstream: a later stage's cell must find the cell it reads.
  const std::string base = data("small-layer.ini");
  const std::string two = "[stage.pack]\nscenario = " + base + "\nwhere = f == 1\n[axis.f]\nstage = pack\nrun.title = 1, 2\n";
  CHECK_THAT(error_of(kHead + "initializer.file = ${pack}/p\n" + two),
             Contains("stage main's cell f2 reads ${pack} = cell f2, which [stage.pack] where = f == 1 leaves out"));
  CHECK_NOTHROW(load_matrix(matrix_file("where-up", kHead + "initializer.file = ${pack}/p\nwhere = f == 1\n" + two)));
  CHECK_THAT(error_of(kHead + "where = dt > 1\n[axis.dt]\nrun.dt_factor = 0.1, 0.2\n"),
             Contains("m.ini:3: [matrix] where") && Contains("stage main has no cells (where = dt > 1 holds for none)"));
  CHECK_THAT(error_of(kHead + "where = gama == 1\n[axis.dt]\nrun.dt_factor = 0.1, 0.2\n"),
             Contains("'gama' is not an axis of stage main"));
}

TEST_CASE("matrix files: bad input is refused naming file, line and key", "[matrix]") {
  CHECK_THROWS_WITH(load_matrix("/nonexistent/m.ini"), Contains("cannot open matrix file"));
  CHECK_THROWS_WITH(load_matrix(matrix_file("nomatrix", "[axis.g]\ndriver.gamma = 1\n")),
                    Contains("missing section [matrix]"));
  CHECK_THAT(error_of(kHead + "[axes.g]\ndriver.gamma = 1\n"),
                    Contains("m.ini:3: unknown section [axes.g]; did you mean [axis.NAME]?"));
  CHECK_THAT(error_of(kHead + "scenery = x\n"), Contains("m.ini:3: [matrix] unknown setting 'scenery'"));
  CHECK_THAT(error_of("[matrix]\nscenario = nowhere.ini\n"), Contains("m.ini:2: scenario = nowhere.ini: base scenario not found"));
  // empty axes
  CHECK(error_of(kHead + "[axis.g]\ndriver.gamma =\n") != "(no error)");
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = 0.1, , 0.2\n"),
                    Contains("m.ini:4: [axis.g] driver.gamma") && Contains("empty value"));
  CHECK_THAT(error_of(kHead + "[axis.g]\nlabels = a\n"), Contains("m.ini:3: [axis.g] sweeps nothing"));
  // zipped lists of unequal length
  CHECK_THAT(error_of(kHead + "[axis.d]\ndriver.amplitude = 1, 2\ndriver.gamma = 1, 2, 3\n"),
                    Contains("m.ini:5: [axis.d] driver.gamma has 3 values but driver.amplitude has 2"));
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = range(0.1, 0.3, -0.1)\n"),
                    Contains("m.ini:4") && Contains("the step must be non-zero"));
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = linspace(0.1, 0.3)\n"),
                    Contains("expected linspace(a, b, n)"));
  // duplicate cell names
  CHECK_THAT(error_of(kHead + "name = G{g}\n[axis.g]\ndriver.gamma = 1, 2\n[axis.m]\nfluid.plugin = hpp, dpp\n"),
                    Contains("two cells are named 'G1'"));
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = 1, 2\nlabels = a, a\n"), Contains("value 'a' given twice"));
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = 1, 2\n[axis.h]\ndriver.gamma = 3, 4\n"),
                    Contains("[axis.h] sweeps driver.gamma, which [axis.g]"));
  CHECK_THAT(error_of(kHead + "driver.gamma = 1\n[axis.g]\ndriver.gamma = 1, 2\n"),
                    Contains("sweeps driver.gamma, which") && Contains("m.ini:3 sets for the whole stage"));
  // stages: a cycle, a reference to no stage, an unknown stage name
  const std::string base = data("small-layer.ini");
  CHECK_THAT(error_of(kHead + "[stage.a]\nscenario = " + base + "\ninitializer.file = ${b}/p\n[stage.b]\nscenario = " +
                             base + "\ninitializer.file = ${a}/p\n"),
                    Contains("stage cycle: a -> b -> a") || Contains("stage cycle: b -> a -> b"));
  CHECK_THAT(error_of(kHead + "initializer.file = ${nope}/p\n"), Contains("m.ini:3: ${nope} names no stage"));
  CHECK_THAT(error_of(kHead + "initializer.file = ${main}/p\n"), Contains("stage cycle: stage main reads its own output"));
  CHECK_THAT(error_of(kHead + "[axis.g]\nstage = prep\ndriver.gamma = 1\n"), Contains("stage = prep: no such stage"));
  // expectations
  CHECK_THAT(error_of(kHead + "[expect.x]\nvalue = run.steps\nmin = 1\n"), Contains("m.ini:3: [expect.x] needs 'reason"));
  CHECK_THAT(error_of(kHead + "[expect.x]\nvalue = run.steps\nequals = 1\nreason = r\n"),
                    Contains("equals needs a tolerance"));
  CHECK_THAT(error_of(kHead + "[expect.x]\nvalue = run.steps +\nmin = 1\nreason = r\n"),
                    Contains("m.ini:4: [expect.x] value: 'run.steps +'"));
  CHECK_THAT(error_of(kHead + "[expect.x]\nkind = trend\nvalue = a\nmin = 1\nreason = r\n"),
                    Contains("kind = trend: expected one of"));
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = 1, 2\n[expect.x]\nkind = scaling\nvalue = a\nalong = h\nrel_tol = 0.1\nreason = r\n"),
                    Contains("along = h: not an axis of stage main"));
  CHECK_THAT(error_of(kHead + "[axis.m]\nfluid.plugin = hpp, dpp\n[expect.x]\nkind = monotonic\nvalue = a\nalong = m\ndirection = increasing\nreason = r\n"),
                    Contains("its value 'hpp' is not a number"));
  CHECK_THAT(error_of(kHead + "[override.o]\nwhere = gama > 1\nrun.duration = 1\n"),
                    Contains("'gama' is not an axis"));
  // found by a hostile review: names that would escape the folder, the same cell twice, names an
  // expression already uses, keys of another kind, overrides that never apply, a runaway product
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = 1, 2\nlabels = a, ..\n"), Contains("'..' is not a valid label"));
  CHECK_THAT(error_of(kHead + "name = {g}\n[axis.g]\ndriver.start = 1, 2\nlabels = a, .x\n"), Contains("'.x' is not a valid label"));
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = 1e5, 100000\n"),
             Contains("m.ini:4: [axis.g] values 1 and 2 (1e5, 100000) are the same"));
  CHECK_THAT(error_of(kHead + "[axis.pi]\ndriver.gamma = 1, 2\n"), Contains("'pi' is reserved"));
  CHECK_THAT(error_of(kHead + "[axis.time_step_s]\ndriver.gamma = 1, 2\n"), Contains("'time_step_s' is reserved"));
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = 1, 2\n[expect.x]\nvalue = a\nalong = g\nexponent = 1\nequals = 1\nrel_tol = 0.1\nreason = r\n"),
             Contains("m.ini:7: [expect.x] along belongs to kind = monotonic or scaling or threshold, not to kind = cell") &&
                 Contains("did you forget 'kind = ...'?"));
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = 1, 2\n[expect.x]\nkind = scaling\nvalue = a\nalong = g\nrel_tol = 0.1\nmax = 3\nreason = r\n"),
             Contains("max belongs to kind = cell, not to kind = scaling"));
  CHECK_THAT(error_of(kHead + "[axis.g]\ndriver.gamma = 1, 2\n[override.o]\nwhere = g > 5\ncontact.knn = 1\n"),
             Contains("m.ini:5: [override.o] where = g > 5 matches no cell of stage main"));
  CHECK_THAT(error_of(kHead + "[axis.a]\ndriver.gamma = range(1, 1000, 1)\n[axis.b]\ndriver.start = range(1, 1000, 1)\n"),
             Contains("more than 100000 cells"));
  CHECK_THAT(error_of(kHead + "[axis.t]\nrun.title = \"a, b\", c\n"), Contains("quotes are not part of the syntax"));
  CHECK_THAT(error_of(kHead + "[expect.x]\noutcome = crash\nreason = r\n"), Contains("outcome = crash: expected completed or failed"));
  CHECK_THAT(error_of(kHead + "[expect.x]\noutcome = failed\nvalue = a\nreason = r\n"), Contains("it takes no value"));
  CHECK_THAT(error_of(kHead + "[expect.x]\nvalue = a\nmin = 0\nmessage = m\nreason = r\n"), Contains("message belongs to outcome = failed"));
  Matrix semi = load_matrix(matrix_file("semi", kHead + "[axis.d]\ndiagnostic.probes.depths = 0.07,0.14; 0.05,0.1\n"));
  REQUIRE(semi.cells.size() == 2);
  CHECK(semi.axes[0].values[0][0].text == "0.07,0.14");
}

TEST_CASE("matrix validation: unknown keys, values out of range and missing figures, before any cell runs",
          "[matrix]") {
  auto list = [](const std::string& text) {
    const std::string f = matrix_file("validate", text);
    return cli("matrix " + f + " --list --out " + fs::path(f).parent_path().string() + "/out");
  };
  auto r = list(kHead + "[axis.g]\ndriver.gama = 0.1, 0.2\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("cell main/g0.1: ") && Contains("m.ini:4: [driver] unknown key 'gama'; did you mean 'gamma'?"));
  r = list(kHead + "[axis.g]\ndriver.gamma = 0.1, -1\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("cell main/g-1") && Contains("m.ini:4: [driver] gamma = -1: expected a value > 0"));
  r = list(kHead + "[expect.x]\nvalue = front.measured.u_front_m_per_s\nmin = 0\nreason = r\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("m.ini:4: [expect.x] value") &&
                        Contains("'front.measured.u_front_m_per_s' is no axis, no scenario key of stage main and no summary figure"));
  r = list(kHead + "[axis.g]\ndriver.gamma = 0.1, 0.2\n");
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Contains("g0.1") && Contains("pending"));
}

TEST_CASE("expectations: each kind passes and fails, replicas aggregate, unfinished cells fail",
          "[matrix]") {
  Matrix m = load_matrix(matrix_file("expect", kHead +
                                                   "[axis.k]\npermeability.kappa0 = 1e-11, 2e-11, 4e-11\n"
                                                   "[axis.seed]\nreplica = true\nrun.title = a, b\n"
                                                   "[expect.scales]\nkind = scaling\nvalue = rate\nalong = k\n"
                                                   "exponent = 1\nrel_tol = 0.05\nreason = r\n"
                                                   "[expect.mono]\nkind = monotonic\nvalue = rate\nalong = k\n"
                                                   "direction = increasing\nreason = r\n"
                                                   "[expect.thr]\nkind = threshold\nvalue = rate\nalong = k\nat = 2e-11\n"
                                                   "below_max = 1.5\nabove_min = 1.5\nreason = r\n"
                                                   "[expect.each]\nvalue = rate\nwhere = k < 3e-11\nmin = 0.5\n"
                                                   "reason = r\n"
                                                   "[expect.eq]\nvalue = rate\naggregate = mean\nequals = k * 1e11\n"
                                                   "rel_tol = 0.01\nreason = r\n"));
  REQUIRE(m.cells.size() == 6);  // k x seed; seed varies fastest
  // rates ~ kappa, the two replicas 1.1 and 0.9 of it: means exactly proportional
  std::vector<CellResult> res;
  for (double k : {1.0, 2.0, 4.0})
    for (double f : {1.1, 0.9}) res.push_back(done({{"rate", k * f}}));
  auto rows = evaluate_expectations(m, res);
  std::map<std::string, std::vector<bool>> pass;
  for (const auto& r : rows) pass[r.expectation].push_back(r.pass);
  CHECK(pass["scales"] == std::vector<bool>{true});
  CHECK(pass["mono"] == std::vector<bool>{true});
  CHECK(pass["thr"] == std::vector<bool>{true});
  CHECK(pass["each"] == std::vector<bool>{true, true, true, true});  // 4 cells below 3e-11, each checked
  CHECK(pass["eq"] == std::vector<bool>{true, true, true});           // replicas averaged per k
  CHECK_THAT(format_expectations(rows), Contains("k=1e-11 (mean of 2)") && Contains("pass"));

  // Break each relation: a rate that stops growing and a replica that did not complete.
  res[4].figures["rate"] = 0.5;  // k = 4e-11, replica a: mean (0.5 + 3.6) / 2 = 2.05
  rows = evaluate_expectations(m, res);
  pass.clear();
  for (const auto& r : rows) pass[r.expectation].push_back(r.pass);
  CHECK(pass["scales"] == std::vector<bool>{false});
  CHECK(pass["mono"] == std::vector<bool>{true});  // 1, 2, 2.05: still increasing
  CHECK(pass["eq"] == std::vector<bool>{true, true, false});
  // flat is not increasing; a zero reference has no ratio; a threshold needs both sides
  {
    std::vector<CellResult> flat;
    for (int k = 0; k < 3; ++k)
      for (int r = 0; r < 2; ++r) flat.push_back(done({{"rate", k == 0 ? 0.0 : 1.0}}));
    auto fr = evaluate_expectations(m, flat);
    for (const auto& r : fr) {
      if (r.expectation == "mono") CHECK_FALSE(r.pass);
      if (r.expectation == "scales") {
        CHECK_FALSE(r.pass);
        CHECK_THAT(r.detail, Contains("is 0: no ratio"));
      }
    }
  }
  res[1].status = "failed";
  res[1].error = "CVODE failed";
  rows = evaluate_expectations(m, res);
  bool saw = false;
  for (const auto& r : rows)
    if (r.expectation == "mono") {
      CHECK_FALSE(r.pass);
      CHECK_THAT(r.detail, Contains("not evaluated") && Contains("failed") && Contains("CVODE failed"));
      saw = true;
    }
  CHECK(saw);
  // a figure a completed cell lacks is named, with the closest one it has
  res[1] = done({{"rates", 1.0}});
  rows = evaluate_expectations(m, res);
  bool named = false;
  for (const auto& r : rows) named = named || (r.detail.find("figure 'rate' is not in the summary.json") != std::string::npos &&
                                               r.detail.find("closest: rates") != std::string::npos);
  CHECK(named);
}

TEST_CASE("cell identity: the hash follows values and input files, not the thread count", "[matrix]") {
  const std::string dir = temp_dir("hash");
  write_file(dir + "/p.txt", slurp(data("small-packing.txt")));
  write_file(dir + "/s.ini", "extends = " + data("small-layer.ini") + "\n[initializer]\nplugin = packing-file\nfile = p.txt\n");
  auto hash = [&](const std::vector<std::string>& sets) {
    RawScenario raw = load_scenario(dir + "/s.ini");
    apply_overrides(raw, sets);
    return cell_hash(resolve_scenario(raw, registry()));
  };
  const std::string h0 = hash({});
  CHECK(h0.size() == 16);
  CHECK(hash({}) == h0);
  CHECK(hash({"solid.threads=2"}) == h0);
  CHECK(hash({"run.progress_interval=1"}) == h0);
  CHECK(hash({"driver.gamma=0.2"}) != h0);
  CHECK(hash({"run.title=other"}) != h0);
  write_file(dir + "/p.txt", slurp(data("small-packing.txt")) + "\n");
  CHECK(hash({}) != h0);
}

TEST_CASE("wall-time estimates: scaled per stage and fluid model by the completed cells", "[matrix]") {
  // Five main-stage cells with check's estimate 10 s each (and a pack cell): an hpp and a dpp
  // cell completed in 20 s and 60 s, so the pending ones of each model take their own ratio, a
  // drained cell (no completed cell of its model) the stage's, and the pack stage check's own.
  Matrix m;
  std::vector<CellResult> res;
  auto cell = [&](const std::string& stage, const std::string& fluid, const std::string& status,
                  double wall, double estimate) {
    MatrixCell c;
    c.stage = stage;
    c.name = "c" + std::to_string(m.cells.size());
    m.cells.push_back(c);
    CellResult r;
    r.status = status;
    r.wall_s = wall;
    r.estimate_s = estimate;
    r.params["fluid.plugin"] = fluid;
    res.push_back(r);
  };
  cell("main", "hpp", "completed", 20, 10);
  cell("main", "dpp", "completed", 5, 10);  // resumed: its last process ran 5 s of the 60
  res.back().figures["performance.init_wall_s"] = 1.0;
  res.back().figures["performance.run_wall_s"] = 59.0;
  cell("main", "hpp", "pending", 0, 10);
  cell("main", "dpp", "pending", 0, 10);
  cell("main", "drained", "pending", 0, 10);
  cell("pack", "hpp", "pending", 0, 3);
  cell("main", "dpp", "failed", 300, 10);  // a failed cell's wall calibrates nothing
  WallEstimates w(m, res);
  CHECK(w.origin() == "check's estimate, initialisation excluded");
  CHECK(w.estimate(2) == 10.0);
  for (std::size_t i = 0; i < m.cells.size(); ++i) w.add(i);
  CHECK(w.calibrated_on() == 2);
  CHECK(WallEstimates::measured(res[1]) == Approx(60.0));
  CHECK(w.estimate(2) == Approx(20.0));
  CHECK(w.estimate(3) == Approx(60.0));
  CHECK(w.estimate(4) == Approx(40.0));  // (20 + 60) / (10 + 10) x 10
  CHECK(w.estimate(5) == 3.0);
  CHECK_THAT(w.origin(), Contains("2 completed cells, per stage and fluid model"));
  // A stage whose cells had no estimate (inputs from an upstream stage): the mean wall, for
  // cells without an estimate; one with an estimate is scaled by the cells that had one.
  res[5].status = "completed";
  res[5].wall_s = 7;
  res[5].estimate_s = 0;
  cell("pack", "hpp", "pending", 0, 0);
  cell("pack", "hpp", "completed", 12, 4);
  cell("pack", "hpp", "pending", 0, 2);
  WallEstimates w2(m, res);
  for (std::size_t i = 0; i < m.cells.size(); ++i) w2.add(i);
  CHECK(w2.estimate(7) == Approx((7.0 + 12.0) / 2));  // no estimate: the mean of both
  CHECK(w2.estimate(9) == Approx(6.0));               // 2 x 12 / 4, not the mean
  CHECK(w2.calibrated_on() == 4);
}

TEST_CASE("build identity: the framework's libraries' bytes, not the commit label", "[matrix][checkpoint]") {
  // A matrix cell is up to date, and a checkpoint resumable, while the code that made it is the
  // same: the commit label lives in libliquefy-commit.so, which the identity leaves out, so a
  // commit that changes no code (docs, results) keeps every finished cell.
  std::vector<std::string> names;
  for (const auto& p : liquefy::core_libraries()) names.push_back(p.filename().string());
  INFO("core libraries: " << names.size());
  for (const char* lib : {"libliquefy.so", "libliquefy-fluid.so", "libliquefy-pressure.so"})
    CHECK(std::find(names.begin(), names.end(), lib) != names.end());
  for (const auto& n : names) CHECK(n.rfind("libliquefy-commit.so", 0) != 0);
  // the label is the commit library's, and that library sits beside the core (the exclusion is live)
  Dl_info label{}, core{};
  REQUIRE(::dladdr(reinterpret_cast<void*>(&liquefy::commit), &label) != 0);
  REQUIRE(::dladdr(reinterpret_cast<void*>(&liquefy::cell_hash), &core) != 0);
  CHECK(std::filesystem::path(label.dli_fname).filename() == "libliquefy-commit.so");
  CHECK(std::filesystem::path(core.dli_fname).filename() == "libliquefy.so");
  CHECK(std::filesystem::path(label.dli_fname).parent_path() == std::filesystem::path(core.dli_fname).parent_path());
}
