#include "liquefy/checkpoint.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>

#include "sha256.hpp"

namespace fs = std::filesystem;

namespace liquefy {

namespace {
constexpr const char* kHeader = "liquefy checkpoint v1\n";
constexpr std::size_t kDigest = 64;  // hex SHA-256 of everything before it

void put_size(std::string& s, std::uint64_t n) { s.append(reinterpret_cast<const char*>(&n), sizeof n); }

bool fsync_path(const fs::path& p, int flags) {
  const int fd = ::open(p.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return false;
  const bool ok = ::fsync(fd) == 0;
  return ::close(fd) == 0 && ok;
}
}  // namespace

void CheckpointFile::add(const std::string& name, std::string bytes) {
  sections_.emplace_back(name, std::move(bytes));
}

std::size_t CheckpointFile::bytes() const {
  std::size_t n = 0;
  for (const auto& [name, b] : sections_) n += name.size() + b.size() + 16;
  return n;
}

void CheckpointFile::write(const fs::path& file) const {
  std::string text = kHeader;
  text.reserve(bytes() + 128);
  for (const auto& [name, b] : sections_) {
    put_size(text, name.size());
    text += name;
    put_size(text, b.size());
    text += b;
  }
  text += sha256(text);
  fs::path tmp = file;
  tmp += ".partial";
  {
    std::ofstream o(tmp, std::ios::binary | std::ios::trunc);
    o.write(text.data(), static_cast<std::streamsize>(text.size()));
    o.flush();
    const int err = errno;
    if (o) o.close();
    if (!o) {
      std::error_code rm;
      fs::remove(tmp, rm);  // the previous checkpoint stays
      throw Error("cannot write the checkpoint " + tmp.string() + ": " + std::strerror(err) +
                  " (the previous checkpoint stays)");
    }
  }
  if (!fsync_path(tmp, O_RDONLY)) {  // (on disk before it replaces the previous one)
    const int err = errno;
    std::error_code rm;
    fs::remove(tmp, rm);
    throw Error("cannot sync the checkpoint " + tmp.string() + ": " + std::strerror(err) +
                " (the previous checkpoint stays)");
  }
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) {
    std::error_code rm;
    fs::remove(tmp, rm);
    throw Error("cannot write the checkpoint " + file.string() + ": " + ec.message());
  }
  fsync_path(file.parent_path().empty() ? fs::path(".") : file.parent_path(), O_RDONLY | O_DIRECTORY);
}

CheckpointFile CheckpointFile::read(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(file.string() + ": cannot open the checkpoint (no such file or unreadable)");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string header = kHeader;
  if (text.compare(0, header.size(), header) != 0)
    throw Error(file.string() + ": not a liquefy checkpoint (expected the header '" +
                header.substr(0, header.size() - 1) + "')");
  if (text.size() < header.size() + kDigest || sha256(text.substr(0, text.size() - kDigest)) !=
                                                   text.substr(text.size() - kDigest))
    throw Error(file.string() + ": the checkpoint is damaged (its SHA-256 does not match; a copy cut short?)");
  CheckpointFile c;
  c.file_ = file;
  std::size_t pos = header.size();
  const std::size_t end = text.size() - kDigest;
  auto size = [&] {
    std::uint64_t n = 0;
    if (end - pos < sizeof n) throw Error(file.string() + ": the checkpoint's sections are damaged");
    std::memcpy(&n, text.data() + pos, sizeof n);
    pos += sizeof n;
    if (n > end - pos) throw Error(file.string() + ": the checkpoint's sections are damaged");
    return static_cast<std::size_t>(n);
  };
  while (pos < end) {
    const std::size_t nn = size();
    std::string name = text.substr(pos, nn);
    pos += nn;
    const std::size_t nb = size();
    c.sections_.emplace_back(std::move(name), text.substr(pos, nb));
    pos += nb;
  }
  return c;
}

bool CheckpointFile::has(const std::string& name) const {
  for (const auto& s : sections_)
    if (s.first == name) return true;
  return false;
}

const std::string& CheckpointFile::bytes_of(const std::string& name) const {
  for (const auto& s : sections_)
    if (s.first == name) return s.second;
  throw Error(file_.string() + ": the checkpoint has no state for [" + name + "]");
}

StateIn CheckpointFile::section(const std::string& name) const {
  for (const auto& s : sections_)
    if (s.first == name) return StateIn(s.second, "[" + name + "] in " + file_.string());
  throw Error(file_.string() + ": the checkpoint has no state for [" + name +
              "] (the scenario's sections differ from the run's?)");
}

}  // namespace liquefy
