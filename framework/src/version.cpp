#include "liquefy/version.hpp"

#include "liquefy_commit.hpp"  // generated at build time (cmake/version.cmake)

namespace liquefy {
const char* version() { return LIQUEFY_VERSION; }
const char* commit() { return LIQUEFY_COMMIT; }
}  // namespace liquefy
