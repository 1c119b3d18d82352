#pragma once
// SHA-256 of a file (FIPS 180-4), hex; the run folder records each plugin library's digest so
// that `sha256sum` on a machine can tell whether it holds the same build.
#include <filesystem>
#include <string>

namespace liquefy {
// Throws liquefy::Error naming the file when it cannot be read.
std::string sha256_file(const std::filesystem::path& file);
std::string sha256(const std::string& bytes);
}  // namespace liquefy
