#pragma once
// The one exception type users see. Messages name the file, section, key or value at fault
// and what was expected, so that the error points to the fix.
#include <stdexcept>
#include <string>

namespace liquefy {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A plugin that cannot serve this scenario as composed (a diagnostic that reads the pressure
// grid under a fluid model without one). Thrown from Diagnostic::check; the scenario chooses:
// [diagnostic.NAME] unavailable = skip (the default: skipped with a logged reason) or fail.
class Unavailable : public Error {
 public:
  using Error::Error;
};

}  // namespace liquefy
