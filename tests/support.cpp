#include "support.hpp"

#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <filesystem>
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
  const PluginEntry& e = registry().find(name);
  std::map<std::string, RawValue> raw;
  // as if set by a scenario file in tests/data: relative paths resolve there
  for (const auto& [k, v] : kv) raw[k] = RawValue{v, Origin{data("test.ini"), 0}};
  Params p = parse_section(to_string(e.manifest->role), e.options, raw, "test");
  PluginContext ctx;
  ctx.log = std::make_shared<spdlog::logger>(name, std::make_shared<spdlog::sinks::null_sink_mt>());
  ctx.instance = name;
  return registry().create(e, p, ctx);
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

}  // namespace liquefy::test
