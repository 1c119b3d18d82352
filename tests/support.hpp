#pragma once
// Shared helpers for the tests: the plugin registry (the build tree's plugins, loaded the same
// way the CLI loads them) and small factories that build plugin objects from key/value maps.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "liquefy/registry.hpp"
#include "liquefy/scenario.hpp"
#include "liquefy/stepper.hpp"

namespace liquefy::test {

PluginRegistry& registry();

// Creates plugin `name` with options `kv` (others at their defaults).
template <class T>
std::unique_ptr<T> make(const std::string& name, const std::map<std::string, std::string>& kv = {});

std::unique_ptr<Plugin> make_plugin(const std::string& name,
                                    const std::map<std::string, std::string>& kv);

template <class T>
std::unique_ptr<T> make(const std::string& name, const std::map<std::string, std::string>& kv) {
  return plugin_cast<T>(make_plugin(name, kv), name);
}

// A number as a scenario value, exactly (std::to_string rounds to 6 decimals).
std::string num(double v);
// Path of a file under tests/data.
std::string data(const std::string& file);
// A fresh, empty temporary directory for one test.
std::string temp_dir(const std::string& tag);
// Writes text to a file (creating parents).
void write_file(const std::string& path, const std::string& text);
// A whole file as a string ("" when missing).
std::string slurp(const std::string& path);

// The CLI run with `args` (stderr folded into out).
struct Result {
  int status;
  std::string out;
};
Result cli(const std::string& args);

// A CSV file with a header row: columns by name.
struct Csv {
  std::vector<std::string> names;
  std::vector<std::vector<double>> rows;
  std::size_t col(const std::string& name) const;  // throws when absent
};
Csv read_csv(const std::string& path);

}  // namespace liquefy::test

namespace liquefy::test {

// A bare DEM: solid + contact law stepping a world, walls fixed, no fluid or driver.
struct DemRig {
  std::unique_ptr<ContactLaw> law;
  std::unique_ptr<SolidModel> solid;
  World w;
  double dt = 0;
  DemRig(const std::string& law_name, const std::map<std::string, std::string>& law_kv,
         const std::map<std::string, std::string>& solid_kv = {})
      : law(make<ContactLaw>(law_name, law_kv)), solid(make<SolidModel>("dem2d", solid_kv)) {}
  std::unique_ptr<Stepper> stepper;  // the scheduler's own step (made by setup, with dt)
  void setup(FluidModel* fluid = nullptr, long long every = 1) {
    solid->setup(w, *law);
    stepper = std::make_unique<Stepper>(w, *solid, dt);
    stepper->set_fluid(fluid, every);
    solid->compute_forces(w, dt);
  }
  void step() { stepper->step(); }
  // Index of the grain with this id (the solid reorders grains).
  std::size_t index(std::int64_t id) const {
    for (std::size_t i = 0; i < w.size(); ++i)
      if (w.id[i] == id) return i;
    return w.size();
  }
};

}  // namespace liquefy::test
