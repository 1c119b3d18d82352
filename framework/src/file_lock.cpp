#include "liquefy/file_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <string>
#include <utility>

#include "liquefy/error.hpp"

namespace fs = std::filesystem;

namespace liquefy {

FileLock::FileLock(const fs::path& p, bool exclusive) {
  fd_ = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error("cannot open the lock file " + p.string() + ": " + std::strerror(errno));
  ok_ = ::flock(fd_, (exclusive ? LOCK_EX : LOCK_SH) | LOCK_NB) == 0;
  if (ok_ && exclusive) {
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd_, 0) == 0) (void)!::write(fd_, pid.data(), pid.size());
  }
}

FileLock::FileLock(FileLock&& o) noexcept : fd_(o.fd_), ok_(o.ok_) { o.fd_ = -1; }

FileLock& FileLock::operator=(FileLock&& o) noexcept {
  std::swap(fd_, o.fd_);
  std::swap(ok_, o.ok_);
  return *this;
}

FileLock::~FileLock() {
  if (fd_ >= 0) ::close(fd_);
}

void write_file_atomic(const fs::path& p, const std::string& text) {
  fs::path tmp = p;
  tmp += ".tmp" + std::to_string(::getpid());
  {
    std::ofstream o(tmp, std::ios::binary);
    o << text;
    o.flush();
    if (!o) {
      o.close();
      std::error_code rm;
      fs::remove(tmp, rm);  // no partial file left behind; what was at p stays
      throw Error("cannot write " + p.string() + " (permission denied or disk full)");
    }
  }
  std::error_code ec;
  fs::rename(tmp, p, ec);
  if (ec) {
    std::error_code rm;
    fs::remove(tmp, rm);
    throw Error("cannot write " + p.string() + ": " + ec.message());
  }
}

}  // namespace liquefy
