#pragma once
// An advisory lock on a file (flock): held until the object dies or the process ends, so a
// killed holder never leaves a stale lock. Used for run folders and matrix folders.
#include <filesystem>
#include <string>

namespace liquefy {

class FileLock {
 public:
  FileLock() = default;
  // Opens (creating) `p` and tries the lock without waiting; ok() says whether it is held. An
  // exclusive holder writes its pid into the file. Throws liquefy::Error when `p` cannot be opened.
  FileLock(const std::filesystem::path& p, bool exclusive);
  FileLock(FileLock&& o) noexcept;
  FileLock& operator=(FileLock&& o) noexcept;
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  ~FileLock();
  bool ok() const { return ok_; }

 private:
  int fd_ = -1;
  bool ok_ = false;
};

// Writes a file through a temporary in the same folder and a rename: readers see the old or the
// new file, never half of one. Throws liquefy::Error naming the file.
void write_file_atomic(const std::filesystem::path& p, const std::string& text);

}  // namespace liquefy
