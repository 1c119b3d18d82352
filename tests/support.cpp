#include "support.hpp"

#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace liquefy::test {

PluginRegistry& registry() {
  static PluginRegistry r;
  return r;
}

std::unique_ptr<Plugin> make_plugin(const std::string& name,
                                    const std::map<std::string, std::string>& kv) {
  // as if set by a scenario file in tests/data: relative paths resolve there
  return registry().make(name, kv, data("test.ini"));
}

std::string num(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

std::string data(const std::string& file) { return std::string(LIQUEFY_TEST_DATA_DIR) + "/" + file; }

std::string temp_dir(const std::string& tag) {
  fs::path p = fs::temp_directory_path() / ("liquefy-test-" + tag + "-" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

void write_file(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

Result cli(const std::string& args) {
  std::string cmd = std::string(LIQUEFY_CLI) + " " + args + " 2>&1";
  Result r{0, ""};
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) throw std::runtime_error("popen failed: " + cmd);
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) r.out += buf;
  r.status = WEXITSTATUS(::pclose(p));
  return r;
}

std::size_t Csv::col(const std::string& name) const {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return i;
  throw std::runtime_error("no column " + name);
}

Csv read_csv(const std::string& path) {
  Csv c;
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::string line, cell;
  std::getline(in, line);
  std::stringstream h(line);
  while (std::getline(h, cell, ',')) c.names.push_back(cell);
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream r(line);
    std::vector<double> row;
    while (std::getline(r, cell, ',')) row.push_back(std::stod(cell));
    c.rows.push_back(std::move(row));
  }
  return c;
}

}  // namespace liquefy::test
