#pragma once
// The checks every contact or permeability law must pass, whoever wrote it and wherever it was
// built: the suite runs them on every registered law, and `liquefy verify NAME` runs them on any
// law on the plugin search path (a user's own included). Closed-form tests of a law's physics are
// the law's own (docs/plugin-guide.md); these are the contract the solid and the fluid rely on.
#include <string>
#include <vector>

#include "liquefy/roles.hpp"

namespace liquefy {

struct LawCheck {
  std::string name;    // what is checked
  bool passed = false;
  std::string detail;  // the measured values, or why it failed
};

// Batch contract: finite forces, F_n >= 0 on overlapping pairs, |F_t| <= step.friction F_n,
// step.friction = 0 gives F_t = 0, split ranges give the numbers of one call (threads),
// history written only through history(c) (the stride), torques finite when asked for; and a
// head-on collision of two grains: 0 < e <= 1, contact time within a factor two of
// collision_time(), positive stiffness_time().
std::vector<LawCheck> check_contact_law(const ContactLaw& law);
// Positive and finite over porosity 0.30-0.70 and radii 0.5-2 mm, evaluate() on a field equals
// at() per cell, not falling with porosity, kappa0() > 0, describe() not empty.
std::vector<LawCheck> check_permeability_law(const PermeabilityLaw& law);

}  // namespace liquefy
