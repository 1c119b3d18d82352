// The laws' own closed-form tests, through the SDK: the registry loads this folder's libraries
// exactly as the CLI does, and builds each law from options as a scenario section would.
//   test_laws PLUGIN_DIR
// [law-test]
#include <cmath>
#include <iostream>

#include "liquefy/registry.hpp"

using namespace liquefy;

static int failures = 0;
static void check(bool ok, const std::string& what) {
  std::cout << (ok ? "pass  " : "FAIL  ") << what << "\n";
  failures += !ok;
}

// A head-on collision of a pair (effective mass m_eff) stepped by the law's normal force.
static double restitution(const ContactLaw& law, double m_eff) {
  ContactBatch b;
  b.ensure_capacity(1);
  double hist = 0;
  b.hist = &hist;
  b.stride = 1;
  b.n = 1;
  const double dt = law.collision_time(m_eff, 0.002) / 4000, v = 0.1;
  b.step.dt = dt;
  b.step.friction = law.friction();
  double overlap = 0, rate = v;
  do {
    b.set(0, 0, 1, 0, 1, 0, overlap, rate, 0, m_eff, 0.002);
    law.compute(b, 0, 1);
    rate -= dt * b.fn[0] / m_eff;
    overlap += dt * rate;
  } while (overlap > 0);
  return -rate / v;
}

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: test_laws PLUGIN_DIR\n";
    return 2;
  }
  PluginRegistry registry({argv[1]});

  auto perm = plugin_cast<PermeabilityLaw>(
      registry.make("power-law-permeability", {{"kappa0", "1e-10"}, {"n", "3"}}), "power-law");
  check(perm->at(0.434, 1e-6) == 1e-10, "kappa(phi0) = kappa0");
  check(std::abs(perm->at(0.5, 1e-6) / 1e-10 - std::pow(0.5 / 0.434, 3)) < 1e-12,
        "kappa(0.5) / kappa0 = (0.5 / phi0)^3");

  // The restitution is the one set, whatever the masses: 0.1 % (t_c / 4000 steps).
  for (double e : {0.2, 0.5, 0.9}) {
    auto law = plugin_cast<ContactLaw>(
        registry.make("hooke-restitution", {{"restitution", std::to_string(e)}}), "hooke");
    for (double m : {1e-4, 1e-2}) {
      const double measured = restitution(*law, m);
      check(std::abs(measured - e) < 1e-3 * e,
            "e = " + std::to_string(e) + " at m_eff = " + std::to_string(m) + " kg: measured " +
                std::to_string(measured));
    }
  }
  return failures ? 1 : 0;
}
// [law-test]
