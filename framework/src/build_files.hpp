#pragma once
// The framework's own libraries (libliquefy*.so beside the core library), sorted: part of a
// matrix cell's identity and of a checkpoint's build digest.
#include <filesystem>
#include <vector>

namespace liquefy {
const std::vector<std::filesystem::path>& core_libraries();
}  // namespace liquefy
