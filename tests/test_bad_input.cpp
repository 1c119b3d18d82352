// Bad inputs refused before anything is allocated or run (issue 12's list): each names the
// file, line or key and what was expected, and returns at once.
#include <catch2/catch.hpp>

#include <filesystem>
#include <sstream>

#include "support.hpp"

using namespace liquefy::test;

namespace {
// The small test layer with one more line in its packing.
std::string layer_with(const std::string& tag, const std::string& extra_row) {
  const std::string dir = temp_dir(tag);
  write_file(dir + "/packing.txt", slurp(data("small-packing.txt")) + extra_row + "\n");
  write_file(dir + "/s.ini", "extends = " + std::string(LIQUEFY_SOURCE_DIR) +
                                 "/scenarios/base/paper-layer.ini\n[run]\nduration = 0.001\n"
                                 "[initializer]\nplugin = packing-file\nfile = packing.txt\n");
  return dir + "/s.ini";
}
}  // namespace

TEST_CASE("a packing grain far outside the layer is refused naming its line", "[errors][packing]") {
  auto r = cli("check " + layer_with("far", "0 9999 0.05 1e6 0.004 0 0 0 0") + " --calibrate 0");
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK(r.out.find("packing.txt:172: a grain at y = 1000000") != std::string::npos);
  CHECK(r.out.find("far outside the layer") != std::string::npos);
}

TEST_CASE("a packing grain spinning at 1e308 rad/s is refused naming its line", "[errors][packing]") {
  auto r = cli("check " + layer_with("spin", "0 9999 0.05 0.1 0.004 0 0 0 1e308") + " --calibrate 0");
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK(r.out.find("packing.txt:172: a grain moving at") != std::string::npos);
  CHECK(r.out.find("not a packing") != std::string::npos);
}

TEST_CASE("a sediment width that would allocate 1e21 wall grains is refused at once", "[errors]") {
  const std::string dir = temp_dir("wide");
  write_file(dir + "/s.ini", "[run]\nduration = 0.001\n[solid]\nplugin = dem2d\n[contact]\n"
                             "plugin = linear-spring-dashpot\n[initializer]\nplugin = sediment\nwidth = 1e19\n");
  auto r = cli("check " + dir + "/s.ini");
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK(r.out.find("[initializer] width = 1e+19: would make 1e+21 wall grains") != std::string::npos);
}

TEST_CASE("a forced run keeps the old run until the new one has started", "[errors][force]") {
  const std::string dir = temp_dir("force");
  // A packing of free grains only: the sinusoid refuses it when the run starts (after the run
  // folder exists), so the new run fails before its first step.
  std::string free_only;
  std::istringstream packing(slurp(data("small-packing.txt")));
  for (std::string row; std::getline(packing, row);)
    if (row.rfind("1 ", 0) != 0) free_only += row + "\n";  // kind 1: wall grains
  write_file(dir + "/free.txt", free_only);
  const std::string small = std::string(LIQUEFY_SOURCE_DIR) + "/tests/data/small-layer.ini";
  auto first = cli("run " + small + " --set run.duration=0.0005 --out " + dir + "/run --quiet");
  REQUIRE(first.status == 0);
  const std::string before = slurp(dir + "/run/summary.json");
  REQUIRE(before.find("\"completed\"") != std::string::npos);
  auto failing = cli("run " + small + " --set run.duration=0.0005 --set initializer.file=" + dir +
                     "/free.txt --out " + dir + "/run --force --quiet");
  INFO(failing.out);
  CHECK(failing.status == 1);
  CHECK(failing.out.find("no wall grains") != std::string::npos);
  // (refused by the dry set-up, before the folder is touched: `check` says the same)
  CHECK(cli("check " + small + " --set initializer.file=" + dir + "/free.txt --calibrate 0").out.find("no wall grains") !=
        std::string::npos);
  CHECK(slurp(dir + "/run/summary.json") == before);  // the old run, untouched
  auto again = cli("run " + small + " --set run.duration=0.001 --out " + dir + "/run --force --quiet");
  CHECK(again.status == 0);
  CHECK(slurp(dir + "/run/summary.json").find("\"simulated_s\": 0.001") != std::string::npos);
  std::size_t aside = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    aside += e.path().filename().string().find(".replaced-") != std::string::npos;
  CHECK(aside == 0);
}
