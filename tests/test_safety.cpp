// Issue 27: no crash, hang or unbounded allocation on any input; check refuses what run would
// refuse before its first step, with the same message; string values round-trip. The run
// folder's own rules (--force, outputs inside the folder, titles through kill and resume) are
// tests/check-safety.sh (CTest run_folder_safety).
#include <sys/stat.h>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/expression.hpp"
#include "liquefy/files.hpp"
#include "support.hpp"

using namespace liquefy;
using namespace liquefy::test;
using Catch::Matchers::Contains;

namespace {
const std::string kDemo = std::string(LIQUEFY_SOURCE_DIR) + "/scenarios/demo.ini";
const std::string kSmall = std::string(LIQUEFY_SOURCE_DIR) + "/tests/data/small-layer.ini";

// `check` and a short `run` of the same scenario and overrides: both refuse, with one message,
// and the run leaves no folder.
void check_and_run_refuse(const std::string& scenario, const std::string& sets, const std::string& message) {
  const std::string dir = temp_dir("agree");
  auto c = cli("check " + scenario + " " + sets + " --calibrate 0");
  auto r = cli("run " + scenario + " " + sets + " --set run.duration=0.0002 --out " + dir + "/run --quiet");
  INFO(c.out << "\n----\n" << r.out);
  CHECK(c.status == 1);
  CHECK(r.status == 1);
  CHECK_THAT(c.out, Contains(message));
  CHECK_THAT(r.out, Contains(message));
  CHECK(!std::filesystem::exists(dir + "/run"));
}
}  // namespace

TEST_CASE("string values round-trip through the scenario syntax's quoted values", "[safety][scenario]") {
  std::vector<std::string> values = {"", "plain", " lead", "trail ", "\ttab", "a\nb", "a\rb", "# not a comment",
                                     "a;b=c", "\"quoted\" 'single'", "back\\slash", "$\\Gamma$ = 0.25", "\\n literal",
                                     "é ✓ ü", "[run]\nduration = 9", "\x01\x1f\x7f", "x\\", "\"", "a\"b"};
  std::string every;
  for (int c = 1; c < 256; ++c) every += static_cast<char>(c);
  values.push_back(every);
  for (const auto& v : values) {
    const std::string q = quote_value(v);
    INFO(q);
    CHECK(q.find('\n') == std::string::npos);
    CHECK(q.find('\r') == std::string::npos);
    const IniLine l = parse_ini_line("title = " + q + "   # a comment");
    CHECK(l.kind == IniLine::Kind::Key);
    CHECK(l.name == "title");
    CHECK(l.value == v);
  }
  // unquoted values are taken as they stand, backslashes included (a LaTeX title of older files)
  CHECK(parse_ini_line("title = $\\Gamma$ \\n # c").value == "$\\Gamma$ \\n");
  CHECK(quote_value("$\\Gamma$") == "$\\Gamma$");
  CHECK_THROWS_WITH(parse_ini_line("t = \"a\\qb\""), Contains("unknown escape '\\q'"));
  CHECK_THROWS_WITH(parse_ini_line("t = \"ab"), Contains("no closing"));
  CHECK_THROWS_WITH(parse_ini_line("t = \"a\" b"), Contains("text after a quoted value"));
  CHECK_THROWS_WITH(parse_ini_line("t = \"\\x00\""), Contains("two hex digits, not 00"));
  CHECK_THROWS_WITH(parse_ini_line(std::string("t = a\0b", 7)), Contains("NUL"));

  // ... and through a scenario file
  const std::string dir = temp_dir("escapes");
  write_file(dir + "/s.ini", "extends = " + kSmall + "\n[run]\ntitle = " + quote_value(every) + "   # a comment\n");
  RawScenario raw = load_scenario(dir + "/s.ini");
  CHECK(raw.sections.at("run").at("title").text == every);
  write_file(dir + "/bad.ini", "extends = " + kSmall + "\n[run]\ntitle = \"a\\qb\"\n");
  CHECK_THROWS_WITH(load_scenario(dir + "/bad.ini"), Contains("bad.ini:3: unknown escape"));
}

TEST_CASE("a UTF-8 byte order mark at the start of a scenario is read as nothing", "[safety][scenario]") {
  const std::string dir = temp_dir("bom");
  write_file(dir + "/s.ini", "\xEF\xBB\xBF" "extends = " + kSmall + "\n[run]\ntitle = with a BOM\n");
  auto r = cli("check " + dir + "/s.ini --calibrate 0");
  INFO(r.out);
  CHECK(r.status == 0);
}

TEST_CASE("inputs must be regular files below their size limit: no hang, no unbounded read", "[safety][files]") {
  const std::string dir = temp_dir("special");
  REQUIRE(::mkfifo((dir + "/fifo").c_str(), 0600) == 0);
  for (const std::string& f : {std::string("/dev/zero"), dir + "/fifo"}) {
    auto r = cli("check " + f);
    INFO(r.out);
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains(f + ": not a regular file"));
  }
  auto folder = cli("check " + dir);
  CHECK_THAT(folder.out, Contains(dir + ": is a folder, not a scenario file"));
  // a FIFO as the packing file
  auto p = cli("check " + kSmall + " --set initializer.file=" + dir + "/fifo --calibrate 0");
  INFO(p.out);
  CHECK(p.status == 1);
  CHECK_THAT(p.out, Contains("not a regular file (a FIFO, device or socket), so not a packing file"));
  // a matrix file
  auto m = cli("matrix " + dir + "/fifo --list --out " + dir + "/m");
  CHECK(m.status == 1);
  CHECK_THAT(m.out, Contains("so not a matrix file"));
  // over the size limit (sparse: no disk used)
  {
    std::ofstream big(dir + "/big.ini");
    big << "[run]\n";
  }
  std::filesystem::resize_file(dir + "/big.ini", kMaxScenarioBytes + 1);
  auto b = cli("check " + dir + "/big.ini");
  CHECK(b.status == 1);
  CHECK_THAT(b.out, Contains("more than the 4 MiB a scenario file may hold"));
}

TEST_CASE("an extends chain 5000 files deep is refused, not a stack overflow", "[safety][scenario]") {
  const std::string dir = temp_dir("deep");
  std::string prev = kSmall;
  for (int k = 0; k < 5000; ++k) {
    const std::string f = dir + "/s" + std::to_string(k) + ".ini";
    write_file(f, "extends = " + prev + "\n");
    prev = f;
  }
  auto r = cli("check " + prev + " --calibrate 0");
  INFO(r.out.substr(0, 500));
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("'extends' chain more than 32 files deep"));
}

TEST_CASE("an expression nested 100000 brackets deep is refused, not a stack overflow", "[safety][matrix]") {
  CHECK_THROWS_WITH(Expression::parse(std::string(100000, '(') + "1" + std::string(100000, ')'), "m.ini:3"),
                    Contains("more than 4096"));
  CHECK_THROWS_WITH(Expression::parse(std::string(1000, '(') + "1" + std::string(1000, ')'), "m.ini:3"),
                    Contains("nested more than 64 deep"));
  std::string minus(1000, '-');
  CHECK_THROWS_WITH(Expression::parse(minus + "1", "m.ini:3"), Contains("nested more than 64 deep"));
  CHECK_NOTHROW(Expression::parse(std::string(60, '(') + "1" + std::string(60, ')'), "m.ini:3"));
  // a flat sum of 500 operators evaluates (a left-deep tree as deep); 2000 are refused (the
  // evaluator recursed past the stack under the sanitizers' larger frames)
  std::string sum = "1";
  for (int k = 0; k < 500; ++k) sum += "+1";
  CHECK(Expression::parse(sum, "m.ini:3").number([](const std::string&) { return std::nullopt; }) == 501.0);
  for (int k = 0; k < 1500; ++k) sum += "+1";
  CHECK_THROWS_WITH(Expression::parse(sum, "m.ini:3"), Contains("more than 512 operators"));
  // through a matrix file
  const std::string dir = temp_dir("deep-expr");
  write_file(dir + "/m.ini", "[matrix]\ntitle = t\nscenario = " + kSmall + "\n[axis.a]\ndriver.gamma = 0.2\n"
                             "[expect.x]\nvalue = " + std::string(100000, '(') + "1" + std::string(100000, ')') +
                             "\nmin = 0\nreason = r\n");
  auto r = cli("matrix " + dir + "/m.ini --list --out " + dir + "/out");
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("characters, more than 4096"));
}

TEST_CASE("a fluid level of 1e6 to 1e300 m is refused at its key before the grid exists", "[safety][fluid]") {
  for (const char* level : {"1e6", "1e300"}) {
    INFO(level);
    check_and_run_refuse(kDemo, std::string("--set fluid.level=") + level, "[fluid] level = ");
    check_and_run_refuse(kDemo, std::string("--set fluid.level=") + level, "more than 1e+06");
  }
  check_and_run_refuse(kDemo, "--set fluid.level_above_top=1e7", "[fluid] level_above_top = 10000000: the fluid grid would have");
}

TEST_CASE("check refuses what run refuses before its first step, with the same message", "[safety][check]") {
  check_and_run_refuse(kDemo, "--set fluid.spacing=1e-3", "[fluid] spacing = 0.001: grid spacing 0.001000 m is smaller than a grain");
  check_and_run_refuse(kDemo, "--set solid.skin=1", "[solid] skin 1.000000 m");
  check_and_run_refuse(kDemo, "--set fluid.level=-10", "[fluid] level = -10: the fluid level lies below the grains' base");
  check_and_run_refuse(std::string(LIQUEFY_SOURCE_DIR) + "/scenarios/verification/collision-linear.ini",
                       "--set initializer.radius1=0.4", "a grain would touch its own image");
}

TEST_CASE("packing files: duplicates, overlaps and grains below the floor are refused by check", "[safety][packing]") {
  const std::string dir = temp_dir("packing-rules");
  const std::string base = slurp(data("small-packing.txt"));
  // the first free grain's row, to copy
  std::istringstream in(base);
  std::string row, free_row;
  while (std::getline(in, row))
    if (row.rfind("0 ", 0) == 0) {
      free_row = row;
      break;
    }
  REQUIRE(!free_row.empty());
  std::istringstream f(free_row);
  double kind, id, x, y, r;
  f >> kind >> id >> x >> y >> r;
  auto with = [&](const std::string& name, const std::string& extra) {
    write_file(dir + "/" + name, base + extra + "\n");
    return cli("check " + kSmall + " --set initializer.file=" + dir + "/" + name + " --calibrate 0");
  };
  std::ostringstream dup, over, below;
  dup.precision(17);
  over.precision(17);
  below.precision(17);
  dup << "0 9001 " << x << " " << y << " " << r << " 0 0 0 0";
  over << "0 9002 " << x + 0.2 * r << " " << y << " " << r << " 0 0 0 0";
  below << "0 9003 " << x << " " << -1.0 << " " << r << " 0 0 0 0";
  auto d = with("dup.txt", dup.str());
  INFO(d.out);
  CHECK(d.status == 1);
  CHECK_THAT(d.out, Contains("lie at one position"));
  auto o = with("over.txt", over.str());
  INFO(o.out);
  CHECK(o.status == 1);
  CHECK_THAT(o.out, Contains("of the smaller radius (at most 0.5"));
  auto b = with("below.txt", below.str());
  INFO(b.out);
  CHECK(b.status == 1);
  CHECK_THAT(b.out, Contains("below the floor"));
  // the packings the project ships pass
  for (const char* p : {"scenarios/data/paper-packing-f0.4.txt", "scenarios/data/narrow-packing.txt"}) {
    auto ok = cli("check " + kSmall + " --set initializer.file=" + std::string(LIQUEFY_SOURCE_DIR) + "/" + p +
                  " --set initializer.width=auto --calibrate 0");
    INFO(p << "\n" << ok.out);
    CHECK(ok.status == 0);
  }
}

TEST_CASE("denormals, non-finite derived figures and runs of 0 steps are refused at their key", "[safety][check]") {
  for (const char* set : {"fluid.beta=4.9e-324", "fluid.eta=2e-310", "driver.amplitude=4.9e-324",
                          "contact.kn=1e-320", "run.gravity=3e-320"}) {
    auto r = cli(std::string("check ") + kDemo + " --set " + set + " --calibrate 0");
    INFO(set << "\n" << r.out);
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("(this one is a denormal)"));
  }
  auto d = cli("check " + kDemo + " --set fluid.beta=1e-300 --set fluid.eta=1e-300 --calibrate 0");
  INFO(d.out);
  CHECK(d.status == 1);
  CHECK_THAT(d.out, Contains("is not a finite positive number"));
  const std::string terzaghi = std::string(LIQUEFY_SOURCE_DIR) + "/scenarios/verification/terzaghi.ini";
  check_and_run_refuse(terzaghi, "--set run.dt=1e300", "[run] dt = 1e+300: dt = 1e+300 s is longer than the run's duration");
}

TEST_CASE("a 300-character preset name is an error naming the key, not an internal error", "[safety][scenario]") {
  auto r = cli("check " + kDemo + " --set run.preset=" + std::string(300, 'x'));
  INFO(r.out.substr(0, 400));
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("[run] preset = xxx"));
  CHECK_THAT(r.out, Contains("File name too long"));
}
