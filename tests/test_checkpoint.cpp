// Checkpoint state (liquefy/state.hpp, liquefy/checkpoint.hpp): values round-trip bit for bit,
// damaged or foreign state is refused naming the section and the file, and a scenario with a
// plugin that cannot save its state refuses checkpoint_interval. The whole cycle (SIGKILL,
// resume, byte-for-byte outputs per fluid model) is CTest run_resume (tests/check-resume.sh).
#include <catch2/catch.hpp>

#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>

#include "liquefy/checkpoint.hpp"
#include "liquefy/output.hpp"
#include "support.hpp"

using namespace liquefy;
using Catch::Matchers::Contains;

namespace {
struct Pod {
  double a;
  std::int64_t b;
};
struct Nested {
  std::vector<double> v;
  std::string s;
  friend void state_fields(StateOut& o, const Nested& n) { o(n.v, n.s); }
  friend void state_fields(StateIn& i, Nested& n) { i(n.v, n.s); }
};
}  // namespace

TEST_CASE("checkpoint state round-trips every kind of value bit for bit", "[checkpoint]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> v{1.0 / 3.0, -0.0, 1e-310, std::numeric_limits<double>::infinity(), nan};
  std::vector<std::vector<double>> vv{{1, 2}, {}, {3}};
  std::deque<Pod> dq{{0.1, -7}, {2.5, 1LL << 40}};
  std::optional<Nested> on = Nested{{4, 5}, "x"}, none;
  std::vector<std::pair<std::string, std::string>> pairs{{"solid", "abc"}, {"", ""}};
  bool flag = true;
  std::uint32_t u = 0xdeadbeef;
  std::string text("a\0b", 3);
  StateOut o;
  o(v, vv, dq, on, none, pairs, flag, u, text);

  std::vector<double> v2;
  std::vector<std::vector<double>> vv2;
  std::deque<Pod> dq2;
  std::optional<Nested> on2, none2 = Nested{};
  std::vector<std::pair<std::string, std::string>> pairs2;
  bool flag2 = false;
  std::uint32_t u2 = 0;
  std::string text2;
  StateIn in(o.bytes(), "[test]");
  in(v2, vv2, dq2, on2, none2, pairs2, flag2, u2, text2);
  in.finish();
  REQUIRE(v2.size() == v.size());
  for (std::size_t k = 0; k < v.size(); ++k)  // the bits, NaN and the sign of zero included
    CHECK(std::memcmp(&v[k], &v2[k], sizeof(double)) == 0);
  CHECK(vv2 == vv);
  REQUIRE(dq2.size() == 2);
  CHECK(dq2[1].b == (1LL << 40));
  REQUIRE(on2);
  CHECK(on2->s == "x");
  CHECK(on2->v == std::vector<double>{4, 5});
  CHECK_FALSE(none2);
  CHECK(pairs2 == pairs);
  CHECK(flag2);
  CHECK(u2 == 0xdeadbeef);
  CHECK(text2 == text);
}

TEST_CASE("truncated, longer or mismatched state is refused naming the section", "[checkpoint]") {
  StateOut o;
  o(std::vector<double>(100, 1.0), 42);
  std::vector<double> v;
  int n = 0;
  SECTION("cut short") {
    const std::string cut = o.bytes().substr(0, 400);
    StateIn in(cut, "[diagnostic.x] in RUN/checkpoint.bin");
    CHECK_THROWS_WITH(in(v), Contains("[diagnostic.x] in RUN/checkpoint.bin") && Contains("ends early"));
  }
  SECTION("a huge length read from foreign bytes allocates nothing") {
    std::string bad(8, '\xff');
    StateIn in(bad, "[solid]");
    CHECK_THROWS_WITH(in(v), Contains("ends early"));
  }
  SECTION("bytes left over: another layout") {
    StateIn in(o.bytes(), "[fluid]");
    in(v);
    CHECK_THROWS_WITH(in.finish(), Contains("[fluid]") && Contains("bytes more than this build reads"));
  }
  SECTION("a value that must agree") {
    StateIn in(o.bytes(), "[solid]");
    in(v);
    CHECK_THROWS_WITH(in.expect(41, "the history size"), Contains("the history size differs"));
    (void)n;
  }
}

TEST_CASE("a checkpoint file is written whole and a damaged one is refused", "[checkpoint]") {
  const std::string dir = test::temp_dir("checkpoint-file");
  const std::filesystem::path f = dir + "/checkpoint.bin";
  CheckpointFile c;
  StateOut o;
  o(std::vector<double>{1, 2, 3});
  c.add("world", o.bytes());
  c.add("solid", "");
  c.write(f);
  CHECK_FALSE(std::filesystem::exists(dir + "/checkpoint.bin.partial"));
  const CheckpointFile r = CheckpointFile::read(f);
  CHECK(r.has("world"));
  CHECK(r.has("solid"));
  std::vector<double> v;
  StateIn in = r.section("world");
  in(v);
  in.finish();
  CHECK(v == std::vector<double>{1, 2, 3});
  CHECK_THROWS_WITH(r.section("fluid"), Contains("no state for [fluid]"));

  std::string bytes = test::slurp(f.string());
  bytes[bytes.size() / 2] ^= 1;  // one flipped bit
  test::write_file(f.string(), bytes);
  CHECK_THROWS_WITH(CheckpointFile::read(f), Contains(f.string()) && Contains("damaged"));
  test::write_file(f.string(), "a text file\n");
  CHECK_THROWS_WITH(CheckpointFile::read(f), Contains("not a liquefy checkpoint"));
  CHECK_THROWS_WITH(CheckpointFile::read(dir + "/none.bin"), Contains("cannot open the checkpoint"));
}

TEST_CASE("a CSV reopened at a checkpoint's length drops the rows written after it", "[checkpoint]") {
  const std::string dir = test::temp_dir("checkpoint-csv");
  const std::string f = dir + "/x.csv";
  std::uintmax_t at = 0;
  {
    TimeSeries ts(f);
    ts.columns({"a"});
    ts.row(0.0, {1});
    ts.flush();
    at = ts.bytes();
    ts.row(1.0, {2});  // after the checkpoint (a killed run's)
    ts.flush();
  }
  TimeSeries again(f);
  again.reopen({"a"}, at, 1);
  again.row(1.0, {3});
  again.flush();
  CHECK(test::slurp(f) == "t,a\n0,1\n1,3\n");
  TimeSeries shorter(f);
  CHECK_THROWS_WITH(shorter.reopen({"a"}, 1000, 1), Contains(f) && Contains("cut short"));
}

TEST_CASE("a plugin that cannot save its state refuses checkpoint_interval, naming it", "[checkpoint]") {
  const auto r = test::cli(std::string("--plugin-path ") + LIQUEFY_TEST_PLUGIN_DIR + " check " +
                           test::data("small-layer.ini") +
                           " --set diagnostic.boom.plugin=test-crashing --set run.checkpoint_interval=0.001");
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("[run] checkpoint_interval") || Contains("checkpoint_interval"));
  CHECK_THAT(r.out, Contains("[diagnostic.boom] test-crashing"));
  const auto ok = test::cli(std::string("--plugin-path ") + LIQUEFY_TEST_PLUGIN_DIR + " check " +
                            test::data("small-layer.ini") + " --set diagnostic.boom.plugin=test-crashing");
  CHECK(ok.status == 0);
  CHECK_THAT(ok.out, Contains("checkpoints     not possible: [diagnostic.boom] test-crashing"));
  const auto built_in = test::cli("check " + test::data("small-layer.ini") + " --set run.checkpoint_interval=0.001");
  CHECK(built_in.status == 0);
  CHECK_THAT(built_in.out, Contains("checkpoints     every 0.001 s of simulated time (3 in the run)"));
  // as many as the run writes (none at its end); a completed run keeps none
  const std::string dir = test::temp_dir("checkpoint-count");
  const auto run = test::cli("run " + test::data("small-layer.ini") + " --set run.checkpoint_interval=0.001 --out " +
                             dir + "/run --quiet");
  REQUIRE(run.status == 0);
  CHECK_THAT(test::slurp(dir + "/run/summary.json"), Contains("\"checkpoints_written\": 3"));
  CHECK_FALSE(std::filesystem::exists(dir + "/run/checkpoint.bin"));
}
