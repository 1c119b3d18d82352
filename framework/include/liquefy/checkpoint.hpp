#pragma once
// A checkpoint file (RUN/checkpoint.bin): named sections of state (liquefy/state.hpp), a text
// header line and a SHA-256 trailer, written whole or not at all (a temporary file, fsync,
// rename, fsync of the folder). Sections: "run", "world", "schedule", "summary", and one per
// plugin section ("solid", "fluid", "diagnostic.front", ...).
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "liquefy/state.hpp"

namespace liquefy {

class CheckpointFile {
 public:
  void add(const std::string& name, std::string bytes);
  // Atomic: a kill or a full disk leaves the previous checkpoint as it was. Throws naming the file.
  void write(const std::filesystem::path& file) const;
  // Verifies the header and the digest; throws naming the file and what is wrong.
  static CheckpointFile read(const std::filesystem::path& file);
  bool has(const std::string& name) const;
  // The section's reader; throws naming the section when the checkpoint has none.
  StateIn section(const std::string& name) const;
  const std::string& bytes_of(const std::string& name) const;  // a section's bytes, as written
  std::size_t bytes() const;

 private:
  std::filesystem::path file_;
  std::vector<std::pair<std::string, std::string>> sections_;
};

}  // namespace liquefy
