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

}  // namespace liquefy
