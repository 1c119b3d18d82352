#include "liquefy/files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "liquefy/error.hpp"

namespace fs = std::filesystem;

namespace liquefy {

std::string read_input_file(const fs::path& p, const std::string& what, std::uintmax_t max_bytes) {
  if (p.empty()) throw Error("an empty name given as the " + what);
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) {
    const int err = errno;
    if (err == ENOENT) throw Error(p.string() + ": cannot open " + what + " (no such file)");
    throw Error(p.string() + ": cannot open " + what + " (" + std::strerror(err) + ")");
  }
  if (S_ISDIR(st.st_mode)) throw Error(p.string() + ": is a folder, not a " + what);
  if (!S_ISREG(st.st_mode))
    throw Error(p.string() + ": not a regular file (a FIFO, device or socket), so not a " + what +
                " (liquefy reads inputs from regular files only)");
  if (static_cast<std::uintmax_t>(st.st_size) > max_bytes)
    throw Error(p.string() + ": " + std::to_string(st.st_size) + " bytes, more than the " +
                std::to_string(max_bytes >> 20) + " MiB a " + what + " may hold");
  // O_NONBLOCK: had the name been swapped for a FIFO since the stat, the open does not wait
  const int fd = ::open(p.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) throw Error(p.string() + ": cannot open " + what + " (" + std::strerror(errno) + ")");
  struct stat st2 {};
  if (::fstat(fd, &st2) != 0 || !S_ISREG(st2.st_mode)) {
    ::close(fd);
    throw Error(p.string() + ": not a regular file, so not a " + what);
  }
  std::string text;
  char buf[65536];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      throw Error(p.string() + ": cannot read " + what + " (" + std::strerror(err) + ")");
    }
    if (n == 0) break;
    text.append(buf, static_cast<std::size_t>(n));
    if (text.size() > max_bytes) {  // (grew since the stat)
      ::close(fd);
      throw Error(p.string() + ": more than the " + std::to_string(max_bytes >> 20) + " MiB a " + what +
                  " may hold");
    }
  }
  ::close(fd);
  if (text.rfind("\xEF\xBB\xBF", 0) == 0) text.erase(0, 3);  // a UTF-8 byte order mark
  return text;
}

void write_run_marker(const fs::path& run_dir) {
  const fs::path m = run_dir / kRunMarker;
  std::ofstream out(m);
  out << "A liquefy run folder: `liquefy run --force` may replace this folder (and only folders "
         "holding this file).\n";
  out.flush();
  if (!out)
    throw Error("cannot write to the run folder " + run_dir.string() +
                " (permission denied or disk full; choose another with --out DIR)");
}

bool is_run_folder(const fs::path& dir) {
  std::error_code ec;
  return !fs::is_symlink(dir, ec) && fs::is_directory(fs::symlink_status(dir, ec)) &&
         fs::is_regular_file(fs::symlink_status(dir / kRunMarker, ec));
}

void check_replaceable(const fs::path& dir, const std::string& option) {
  std::error_code ec;
  const auto st = fs::symlink_status(dir, ec);
  if (fs::is_symlink(st))
    throw Error(option + ": " + dir.string() + " is a symlink; liquefy replaces only run folders "
                "themselves (remove the link or choose another --out DIR)");
  if (!fs::is_directory(st))
    throw Error(option + ": " + dir.string() + " is not a folder (a file or other entry); liquefy "
                "replaces only run folders it made: remove it yourself or choose another --out DIR");
  if (!is_run_folder(dir))
    throw Error(option + ": " + dir.string() + " holds no " + kRunMarker +
                " marker, so it is not a folder a liquefy run made (or a run of a version before "
                "the marker): it is left as it is; remove it yourself or choose another --out DIR");
}

std::string unsafe_name(const std::string& name) {
  if (name.empty()) return "an empty name";
  if (name.size() > 64) return "longer than 64 characters";
  if (name == "." || name == "..") return "'" + name + "' is not a name";
  if (name.front() == '.' || name.front() == '-') return "starts with '" + std::string(1, name.front()) + "'";
  for (unsigned char c : name)
    if (!(std::isalnum(c) || c == '_' || c == '-' || c == '.'))
      return "holds a character other than letters, digits, '_', '-' and '.'";
  return "";
}

std::string unsafe_relative_path(const std::string& path) {
  if (path.empty()) return "an empty path";
  if (path.size() > 255) return "longer than 255 characters";
  if (path.front() == '/') return "an absolute path (outputs stay inside the run folder)";
  std::size_t b = 0;
  for (;;) {
    const std::size_t e = path.find('/', b);
    const std::string part = path.substr(b, e == std::string::npos ? std::string::npos : e - b);
    if (part == "..") return "'..' leaves the run folder";
    if (const std::string why = unsafe_name(part); !why.empty()) return "its part '" + part + "': " + why;
    if (e == std::string::npos) break;
    b = e + 1;
  }
  return "";
}

void check_inside(const fs::path& run_dir, const fs::path& rel, const std::string& key) {
  std::error_code ec, ec2;
  const fs::path root = fs::weakly_canonical(fs::absolute(run_dir), ec);
  const fs::path full = fs::weakly_canonical(fs::absolute(run_dir / rel), ec2);
  if (ec || ec2 || root.empty())
    throw Error(key + " = " + rel.string() + ": cannot resolve it in " + run_dir.string() + ": " +
                (ec ? ec : ec2).message());
  const auto mis = std::mismatch(root.begin(), root.end(), full.begin(), full.end());
  if (mis.first != root.end())
    throw Error(key + " = " + rel.string() + ": resolves to " + full.string() + ", outside the run folder " +
                root.string() + " (a symlink there leads out); outputs stay inside the run folder");
}

long double free_bytes_at(const fs::path& dir) {
  std::error_code ec;
  fs::path p = fs::absolute(dir, ec);
  while (!p.empty() && !fs::exists(p, ec)) {
    if (p == p.parent_path()) break;
    p = p.parent_path();
  }
  struct statvfs v {};
  if (::statvfs(p.c_str(), &v) != 0) return -1;
  return static_cast<long double>(v.f_bavail) * static_cast<long double>(v.f_frsize);
}

bool valid_utf8(const std::string& s) {
  std::size_t k = 0;
  const std::size_t n = s.size();
  while (k < n) {
    const unsigned char c = static_cast<unsigned char>(s[k]);
    std::size_t len = 0;
    std::uint32_t cp = 0;
    if (c < 0x80) { ++k; continue; }
    if ((c & 0xE0) == 0xC0) { len = 2; cp = c & 0x1F; }
    else if ((c & 0xF0) == 0xE0) { len = 3; cp = c & 0x0F; }
    else if ((c & 0xF8) == 0xF0) { len = 4; cp = c & 0x07; }
    else return false;
    if (k + len > n) return false;
    for (std::size_t j = 1; j < len; ++j) {
      const unsigned char d = static_cast<unsigned char>(s[k + j]);
      if ((d & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (d & 0x3F);
    }
    // overlong forms, surrogates, beyond U+10FFFF
    if ((len == 2 && cp < 0x80) || (len == 3 && cp < 0x800) || (len == 4 && cp < 0x10000) ||
        (cp >= 0xD800 && cp <= 0xDFFF) || cp > 0x10FFFF)
      return false;
    k += len;
  }
  return true;
}

std::string escape_value(const std::string& s) {
  std::string o;
  for (unsigned char c : s) {
    if (c == '\\') o += "\\\\";
    else if (c == '\n') o += "\\n";
    else if (c == '\r') o += "\\r";
    else if (c == '\t') o += "\\t";
    else if (c < 0x20 || c == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      o += buf;
    } else {
      o += static_cast<char>(c);
    }
  }
  return o;
}

std::string quote_value(const std::string& s) {
  bool plain = s.empty() || (s.front() != '"' && s.front() != ' ' && s.front() != '\t' && s.back() != ' ' &&
                             s.back() != '\t');
  for (unsigned char c : s)
    if (c < 0x20 || c == 0x7f || c == '#') plain = false;
  if (plain) return s;
  std::string o = "\"";
  for (const char c : escape_value(s)) {  // (its only quotes are the value's own)
    if (c == '"') o += '\\';
    o += c;
  }
  return o + "\"";
}

namespace {
std::string trim_blanks(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}
}  // namespace

IniLine parse_ini_line(const std::string& line, bool quoted) {
  IniLine out;
  if (line.find('\0') != std::string::npos) throw Error("a NUL byte in the line");
  const std::size_t b = line.find_first_not_of(" \t\r");
  if (b == std::string::npos || line[b] == '#' || line[b] == ';') return out;
  const std::size_t hash = line.find('#'), eq = line.find('=');
  if (line[b] == '[') {
    const std::string s = trim_blanks(line.substr(0, hash));
    if (s.back() != ']' || s.size() < 3) throw Error("malformed section header '" + s + "' (expected [name])");
    out.kind = IniLine::Kind::Section;
    out.name = trim_blanks(s.substr(1, s.size() - 2));
    return out;
  }
  const std::string head = trim_blanks(line.substr(0, hash));
  if (eq == std::string::npos || (hash != std::string::npos && hash < eq) || trim_blanks(line.substr(0, eq)).empty())
    throw Error("expected 'key = value' or '[section]', found '" + head + "'");
  out.kind = IniLine::Kind::Key;
  out.name = trim_blanks(line.substr(0, eq));
  const std::string rest = line.substr(line.find_first_not_of(" \t", eq + 1) == std::string::npos
                                           ? line.size()
                                           : line.find_first_not_of(" \t", eq + 1));
  if (!quoted || rest.empty() || rest.front() != '"') {
    out.value = trim_blanks(rest.substr(0, rest.find('#')));
    return out;
  }
  // a quoted string
  std::size_t k = 1;
  bool closed = false;
  for (; k < rest.size(); ++k) {
    const char c = rest[k];
    if (c == '"') {
      closed = true;
      break;
    }
    if (c != '\\') {
      out.value += c;
      continue;
    }
    if (++k >= rest.size()) break;
    switch (const char e = rest[k]) {
      case '\\': out.value += '\\'; break;
      case '"': out.value += '"'; break;
      case 'n': out.value += '\n'; break;
      case 'r': out.value += '\r'; break;
      case 't': out.value += '\t'; break;
      case 'x': {
        auto hex = [](char h) {
          if (h >= '0' && h <= '9') return h - '0';
          if (h >= 'a' && h <= 'f') return h - 'a' + 10;
          if (h >= 'A' && h <= 'F') return h - 'A' + 10;
          return -1;
        };
        const int hi = k + 1 < rest.size() ? hex(rest[k + 1]) : -1, lo = k + 2 < rest.size() ? hex(rest[k + 2]) : -1;
        if (hi < 0 || lo < 0 || (hi == 0 && lo == 0))
          throw Error("a quoted value's '\\x' needs two hex digits, not 00 (e.g. \\x23 for '#')");
        out.value += static_cast<char>(hi * 16 + lo);
        k += 2;
        break;
      }
      default:
        throw Error(std::string("unknown escape '\\") + e + "' in a quoted value (escapes: \\\\ \\\" \\n \\r \\t \\xHH)");
    }
  }
  if (!closed)
    throw Error("a value starting with '\"' is a quoted string, and this one has no closing '\"'");
  const std::string after = trim_blanks(rest.substr(k + 1));
  if (!after.empty() && after.front() != '#')
    throw Error("text after a quoted value's closing '\"': '" + after + "' (a comment starts with '#')");
  return out;
}

bool run_folder_entry(const std::string& name) {
  return name == "summary.json" || name == "resolved.ini" || name == "log.txt" || name == "checkpoint.bin" ||
         name == ".run.lock" || name == kRunMarker || (name.size() > 4 && name.substr(name.size() - 4) == ".csv");
}

}  // namespace liquefy
