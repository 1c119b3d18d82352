#include "liquefy/output.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <mutex>
#include <iomanip>
#include <sstream>

#include "liquefy/error.hpp"
#include "liquefy/files.hpp"
#include "liquefy/file_lock.hpp"
#include "liquefy/state.hpp"
#include "liquefy/world.hpp"

namespace fs = std::filesystem;

namespace liquefy {

TimeSeries::TimeSeries(fs::path file) : file_(std::move(file)) {}

TimeSeries::~TimeSeries() {
  try {
    if (out_.is_open() && !pending_.empty()) write_pending();
  } catch (const std::exception&) {  // best effort here; flush() reports failures
  }
}

void TimeSeries::write_pending() {
  out_.write(pending_.data(), static_cast<std::streamsize>(pending_.size()));
  out_.flush();
  if (out_) {
    good_ += pending_.size();
    pending_.clear();
    return;
  }
  // A full disk took part of the chunk: cut the file back to its last whole row.
  out_.close();
  std::error_code ec;
  fs::resize_file(file_, good_, ec);
  pending_.clear();
  throw Error("cannot write " + file_.string() + " (disk full or removed?)");
}

void TimeSeries::columns(const std::vector<std::string>& names) {
  names_ = names;
  out_.open(file_);
  if (!out_) throw Error(file_.string() + ": cannot open for writing");
  out_ << "t";
  for (const auto& n : names_) out_ << "," << n;
  out_ << "\n";
  out_.flush();  // a run killed before its first flush still leaves a header
  if (!out_) throw Error("cannot write " + file_.string() + " (disk full or removed?)");
  good_ = static_cast<std::uintmax_t>(out_.tellp());
}

void TimeSeries::reopen(const std::vector<std::string>& names, std::uintmax_t bytes,
                        std::size_t rows) {
  names_ = names;
  rows_ = rows;
  pending_.clear();
  if (names.empty() && bytes == 0) return;  // (never opened)
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(file_, ec);
  if (ec || size < bytes)
    throw Error(file_.string() + ": " + (ec ? std::string("missing") : std::to_string(size) + " bytes") +
                ", the checkpoint expects at least " + std::to_string(bytes) +
                " (the file was removed or cut short after the checkpoint; the run cannot resume)");
  if (size > bytes) fs::resize_file(file_, bytes);  // rows written after the checkpoint
  out_.open(file_, std::ios::out | std::ios::app);
  if (!out_) throw Error(file_.string() + ": cannot open for appending");
  good_ = bytes;
}

void TimeSeries::row(double t, const std::vector<double>& values) {
  if (!out_.is_open()) return;
  if (values.size() != names_.size())
    throw Error(file_.string() + ": row of " + std::to_string(values.size()) + " values for " +
                std::to_string(names_.size()) + " columns");
  // Rows collect here and reach the file in whole-row chunks (at 64 KiB and at every flush):
  // a run killed between two flushes leaves its CSVs ending at a row boundary.
  line_.str(std::string());
  line_ << std::setprecision(10) << t;
  for (double v : values) line_ << "," << std::setprecision(10) << v;
  line_ << "\n";
  pending_ += line_.str();
  ++rows_;
  if (pending_.size() >= 65536) flush();
}

void TimeSeries::flush() {
  if (!out_.is_open()) return;
  write_pending();
}

// ------------------------------------------------------------------ summary

void Summary::set(const std::string& key, Scalar v) {
  for (auto& it : items_)
    if (it.key == key) {
      it.value = std::move(v);
      return;
    }
  items_.push_back({key, std::move(v)});
}

void Summary::set(const std::string& key, const std::vector<double>& v) {
  for (auto& it : items_)
    if (it.key == key) {
      it.value = v;
      return;
    }
  items_.push_back({key, v});
}

const Summary::Scalar* Summary::get(const std::string& key) const {
  for (const auto& it : items_)
    if (it.key == key) return std::get_if<Scalar>(&it.value);
  return nullptr;
}

const std::vector<double>* Summary::get_vector(const std::string& key) const {
  for (const auto& it : items_)
    if (it.key == key) return std::get_if<std::vector<double>>(&it.value);
  return nullptr;
}

void Summary::save(StateOut& out) const {
  out(items_.size());
  for (const auto& it : items_) {
    out(it.key, static_cast<std::uint8_t>(it.value.index()));
    if (const auto* v = std::get_if<std::vector<double>>(&it.value)) {
      out(*v);
      continue;
    }
    const Scalar& sc = std::get<Scalar>(it.value);
    out(static_cast<std::uint8_t>(sc.index()));
    std::visit([&](const auto& x) { out(x); }, sc);
  }
}

void Summary::load(StateIn& in) {
  std::size_t n = 0;
  in(n);
  items_.clear();
  for (std::size_t k = 0; k < n; ++k) {
    Item it;
    std::uint8_t kind = 0;
    in(it.key, kind);
    if (kind == 1) {
      std::vector<double> v;
      in(v);
      it.value = std::move(v);
    } else {
      std::uint8_t which = 0;
      in(which);
      switch (which) {
        case 0: { double d = 0; in(d); it.value = Scalar(d); break; }
        case 1: { long long d = 0; in(d); it.value = Scalar(d); break; }
        case 2: { bool d = false; in(d); it.value = Scalar(d); break; }
        case 3: { std::string d; in(d); it.value = Scalar(std::move(d)); break; }
        default: throw Error(in.what() + ": an unknown summary record type");
      }
    }
    items_.push_back(std::move(it));
  }
}

static std::string json_string(const std::string& in) {
  // JSON is UTF-8: bytes that are not (an error message quoting a file's line) become U+FFFD
  std::string s;
  if (valid_utf8(in)) {
    s = in;
  } else {  // each byte that starts no valid sequence: U+FFFD; valid sequences kept
    for (std::size_t k = 0; k < in.size();) {
      const unsigned char c = static_cast<unsigned char>(in[k]);
      const std::size_t len = c < 0x80 ? 1 : (c & 0xE0) == 0xC0 ? 2 : (c & 0xF0) == 0xE0 ? 3 : (c & 0xF8) == 0xF0 ? 4 : 0;
      if (len > 0 && k + len <= in.size() && valid_utf8(in.substr(k, len))) {
        s += in.substr(k, len);
        k += len;
      } else {
        s += "\xEF\xBF\xBD";
        ++k;
      }
    }
  }
  std::string o = "\"";
  for (char c : s) {
    switch (c) {
      case '"': o += "\\\""; break;
      case '\\': o += "\\\\"; break;
      case '\n': o += "\\n"; break;
      case '\t': o += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          o += buf;
        } else {
          o += c;
        }
    }
  }
  return o + "\"";
}

static std::string json_number(double d) {
  if (!std::isfinite(d)) return "null";
  std::ostringstream s;
  s << std::setprecision(10) << d;
  return s.str();
}

std::string Summary::to_json() const {
  // Keys "a.b.c" become nested objects; items keep their insertion order.
  struct Node {
    std::vector<std::pair<std::string, Node>> children;
    const Item* leaf = nullptr;
    Node& child(const std::string& k) {
      for (auto& [n, c] : children)
        if (n == k) return c;
      children.push_back({k, Node{}});
      return children.back().second;
    }
  };
  Node root;
  for (const auto& it : items_) {
    Node* n = &root;
    std::stringstream ss(it.key);
    std::string part;
    while (std::getline(ss, part, '.')) n = &n->child(part);
    n->leaf = &it;
  }
  std::ostringstream o;
  std::function<void(const Node&, int)> emit = [&](const Node& n, int depth) {
    if (n.leaf) {
      if (auto* s = std::get_if<Scalar>(&n.leaf->value)) {
        std::visit(
            [&](const auto& v) {
              using T = std::decay_t<decltype(v)>;
              if constexpr (std::is_same_v<T, double>) o << json_number(v);
              else if constexpr (std::is_same_v<T, long long>) o << v;
              else if constexpr (std::is_same_v<T, bool>) o << (v ? "true" : "false");
              else o << json_string(v);
            },
            *s);
      } else {
        const auto& vec = std::get<std::vector<double>>(n.leaf->value);
        o << "[";
        for (std::size_t i = 0; i < vec.size(); ++i) o << (i ? ", " : "") << json_number(vec[i]);
        o << "]";
      }
      return;
    }
    std::string pad(static_cast<std::size_t>(2 * (depth + 1)), ' ');
    o << "{\n";
    for (std::size_t i = 0; i < n.children.size(); ++i) {
      o << pad << json_string(n.children[i].first) << ": ";
      emit(n.children[i].second, depth + 1);
      o << (i + 1 < n.children.size() ? ",\n" : "\n");
    }
    o << std::string(static_cast<std::size_t>(2 * depth), ' ') << "}";
  };
  emit(root, 0);
  o << "\n";
  return o.str();
}

namespace {
bool write_all(int fd, const std::string& text) {
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::pwrite(fd, text.data() + done, text.size() - done, static_cast<off_t>(done));
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}
}  // namespace

void Summary::write(const fs::path& file) const {
  const std::string text = to_json();
  const int fd = ::open(file.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd >= 0) {
    struct stat st {};
    const bool fits = ::fstat(fd, &st) == 0 && static_cast<std::size_t>(st.st_size) >= text.size();
    // in place over the reserved blocks: no new space needed; the padding is cut off after
    const bool ok = fits && write_all(fd, text) && ::ftruncate(fd, static_cast<off_t>(text.size())) == 0 &&
                    ::fsync(fd) == 0;
    ::close(fd);
    if (ok) return;
  }
  write_file_atomic(file, text);
}

void Summary::reserve(const fs::path& file, std::size_t bytes) {
  std::string text =
      "{\n  \"status\": \"started: a run still going, or one killed before it could write its end "
      "(SIGKILL, power loss)\"\n}\n";
  if (text.size() < bytes) text.append(bytes - text.size(), ' ');
  write_file_atomic(file, text);
}

// ------------------------------------------------------------------ packings

static Packing parse_packing(const fs::path& file);

// Parsed packings, by name and the identity of the bytes on disk (device, inode, size, times in
// ns): a matrix of many cells on one packing parses it once; a file rewritten is read again.
Packing read_packing(const fs::path& file) {
  struct stat st {};
  if (::stat(file.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return parse_packing(file);
  std::ostringstream id;
  id << fs::absolute(file).string() << '\n' << st.st_dev << ' ' << st.st_ino << ' ' << st.st_size << ' '
     << st.st_mtim.tv_sec << '.' << st.st_mtim.tv_nsec << ' ' << st.st_ctim.tv_sec << '.' << st.st_ctim.tv_nsec;
  static std::mutex mutex;
  static std::map<std::string, Packing> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(id.str());
  if (it != cache.end()) return it->second;
  Packing p = parse_packing(file);
  if (cache.size() >= 16) cache.clear();  // (a bounded cache: a few packings per process)
  cache.emplace(id.str(), p);
  return p;
}

static Packing parse_packing(const fs::path& file) {
  std::istringstream in(read_input_file(file, "packing file", kMaxPackingBytes));
  Packing p;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos) continue;
    if (line[b] == '#') {
      p.comments.push_back(line.substr(b));
      std::istringstream c(line.substr(b + 1));
      std::string word;
      c >> word;
      if (word == "width") c >> p.width;
      auto lpos = line.find("L=");  // the peers' header: "... L=0.8"
      if (p.width == 0 && lpos != std::string::npos) p.width = std::atof(line.c_str() + lpos + 2);
      continue;
    }
    std::istringstream s(line);
    std::vector<double> v;
    double d;
    while (s >> d) v.push_back(d);
    if (!s.eof())
      throw Error(file.string() + ":" + std::to_string(n) + ": not a number in '" + line + "'");
    PackingRow row{};
    if (v.size() == 4) {  // type x y radius (peers' table: 1 free, 2 wall)
      if (v[0] != 1 && v[0] != 2)
        throw Error(file.string() + ":" + std::to_string(n) + ": type must be 1 (free) or 2 (wall)");
      row.kind = v[0] == 2 ? 1 : 0;
      row.x = v[1]; row.y = v[2]; row.r = v[3];
    } else if (v.size() == 9) {  // kind id x y r theta vx vy omega (liquefy: 0 free, 1 wall)
      if (v[0] != 0 && v[0] != 1)
        throw Error(file.string() + ":" + std::to_string(n) + ": kind must be 0 (free) or 1 (wall)");
      row.kind = static_cast<int>(v[0]);
      row.x = v[2]; row.y = v[3]; row.r = v[4]; row.theta = v[5];
      row.vx = v[6]; row.vy = v[7]; row.omega = v[8];
    } else {
      throw Error(file.string() + ":" + std::to_string(n) + ": expected 9 columns (kind id x y r " +
                  "theta vx vy omega) or 4 (type x y radius), found " + std::to_string(v.size()));
    }
    if (!(row.r > 0))
      throw Error(file.string() + ":" + std::to_string(n) + ": radius must be > 0");
    for (double x : v)
      if (std::fpclassify(x) == FP_SUBNORMAL)
        throw Error(file.string() + ":" + std::to_string(n) + ": a denormal number (below 2.2e-308 in magnitude) in '" +
                    line + "': no packing holds one");
    row.line = n;
    p.rows.push_back(row);
  }
  if (p.rows.empty()) throw Error(file.string() + ": packing file holds no grains");
  return p;
}

void write_packing(const fs::path& file, const World& w, const std::vector<std::string>& comments) {
  if (fs::exists(file))
    throw Error(file.string() + ": packing file exists; refusing to overwrite it");
  fs::path tmp = file;
  tmp += ".partial";
  {
    std::ofstream out(tmp);
    if (!out) throw Error(file.string() + ": cannot open packing file for writing");
    out << "# liquefy packing v1\n# width " << std::setprecision(17) << w.width << "\n";
    for (const auto& c : comments) out << "# " << c << "\n";
    out << "# kind(0 free,1 wall) id x y r theta vx vy omega   [SI]\n";
    for (std::size_t i = 0; i < w.size(); ++i)
      out << std::setprecision(15) << (w.kind[i] == GrainKind::Wall ? 1 : 0) << " " << w.id[i]
          << " " << w.x[i] << " " << w.y[i] << " " << w.r[i] << " " << w.theta[i] << " "
          << w.vx[i] << " " << w.vy[i] << " " << w.omega[i] << "\n";
    if (!out) throw Error(file.string() + ": write failed");
  }
  fs::rename(tmp, file);
}

std::string format_hms(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--:--";
  long s = std::lround(seconds);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%02ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  return buf;
}

}  // namespace liquefy
