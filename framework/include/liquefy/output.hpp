#pragma once
// Run outputs: time series (CSV) and summary.json.
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

namespace liquefy {

class StateOut;
class StateIn;

// One CSV file; the framework writes the time column, a diagnostic declares its own columns.
class TimeSeries {
 public:
  TimeSeries() = default;
  explicit TimeSeries(std::filesystem::path file);
  TimeSeries(TimeSeries&&) = default;
  TimeSeries& operator=(TimeSeries&&) = default;
  ~TimeSeries();  // writes the rows not yet written (best effort: flush() reports failures)
  void columns(const std::vector<std::string>& names);  // once, at start
  void row(double t, const std::vector<double>& values);
  const std::vector<std::string>& names() const { return names_; }
  std::size_t rows() const { return rows_; }
  void flush();
  // Checkpoints: the bytes on disk, ending at a row boundary (all of them after flush()).
  std::uintmax_t bytes() const { return good_; }
  // A resumed run: the file cut back to `bytes` (the checkpoint's length), opened to append, with
  // these columns; `rows` rows so far. Throws naming the file when it is missing or shorter.
  void reopen(const std::vector<std::string>& names, std::uintmax_t bytes, std::size_t rows);

 private:
  std::filesystem::path file_;
  std::ofstream out_;
  std::vector<std::string> names_;
  std::string pending_;      // whole rows not yet written
  std::ostringstream line_;  // one row being formatted (kept: no allocation per row)
  std::size_t rows_ = 0;
  std::uintmax_t good_ = 0;  // bytes on disk that end at a row boundary
  void write_pending();      // whole rows to the file; on failure the file is cut back to good_
};

// Ordered, nested key/value record written as JSON.
class Summary {
 public:
  using Scalar = std::variant<double, long long, bool, std::string>;
  void set(const std::string& key, Scalar v);  // "a.b.c" nests
  void set(const std::string& key, const std::vector<double>& v);
  std::string to_json() const;
  // Writes the JSON: over the space reserve() set aside when it fits (so it succeeds on a
  // disk that filled up since; only a crash during those few kilobytes could tear it), else to
  // a temporary file renamed over `file`, which a failure leaves as it was (then it throws).
  void write(const std::filesystem::path& file) const;
  // Writes a placeholder summary ("status": "started: ...") padded to `bytes`: the space the
  // final summary is written into at the end of a run.
  static void reserve(const std::filesystem::path& file, std::size_t bytes);
  const Scalar* get(const std::string& key) const;
  const std::vector<double>* get_vector(const std::string& key) const;
  // Checkpoints: every record, in order.
  void save(StateOut& out) const;
  void load(StateIn& in);

 private:
  struct Item {
    std::string key;
    std::variant<Scalar, std::vector<double>> value;
  };
  std::vector<Item> items_;
};

// Text packing file: "# liquefy packing v1", "# width W", then "kind id x y r theta vx vy omega".
// Also reads the 4-column "type x y radius" tables of ../shared/peers/lammps (1 free, 2 wall).
// Wall grains are written where they are: a loaded wall's drive reference is that position, so
// a run restarted from a packing saved mid-shake has no jump.
struct PackingRow {
  int kind;  // 0 free, 1 wall
  double x, y, r, theta, vx, vy, omega;
  int line;  // in the file, for error messages
};
struct Packing {
  double width = 0;  // 0 when the file does not say
  std::vector<PackingRow> rows;
  std::vector<std::string> comments;
};
Packing read_packing(const std::filesystem::path& file);

// Seconds as HH:MM:SS for progress lines ("--:--:--" when unknown or negative).
std::string format_hms(double seconds);
void write_packing(const std::filesystem::path& file, const struct World& w,
                   const std::vector<std::string>& comments);

}  // namespace liquefy
