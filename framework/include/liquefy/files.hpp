#pragma once
// The rules for the files liquefy reads from users and the folders it writes and replaces:
// inputs are regular files below a stated size, output names stay inside the run folder, and
// only a folder a run marked as its own is ever replaced.
#include <cstdint>
#include <filesystem>
#include <string>

namespace liquefy {

// Size limits of the text inputs (bytes): a scenario, preset or matrix file is a page of keys;
// a packing file holds a row of ~100 bytes per grain (2.5 million grains at the limit).
inline constexpr std::uintmax_t kMaxScenarioBytes = 4u << 20;
inline constexpr std::uintmax_t kMaxPackingBytes = 256u << 20;

// The whole text of an input file: `what` ("scenario file", "packing file") names it in the
// errors. Refused with an Error naming the path: anything but a regular file (a folder, a FIFO,
// a device such as /dev/zero, a socket), a file over `max_bytes`, a name the system cannot
// look up (too long, a symlink loop). A FIFO is never opened, so nothing blocks. A UTF-8 byte
// order mark at the start is dropped.
std::string read_input_file(const std::filesystem::path& p, const std::string& what,
                            std::uintmax_t max_bytes);

// A liquefy run folder carries this file, written right after the folder is made and before
// anything else: `--force` replaces a folder only when it holds it (and is a folder, not a
// symlink to one).
inline constexpr const char* kRunMarker = ".liquefy-run";
void write_run_marker(const std::filesystem::path& run_dir);
bool is_run_folder(const std::filesystem::path& dir);
// Throws an Error naming `dir` unless it may be replaced: `option` is what asked ("--force").
void check_replaceable(const std::filesystem::path& dir, const std::string& option);

// Names of the outputs a scenario gives (diagnostic section names, snapshot folders, a saved
// packing): letters, digits, '_', '-' and '.', at most 64 characters, not "." or "..", not
// starting with '.' or '-'. `what_failed` is empty when the name is safe, else why not.
std::string unsafe_name(const std::string& name);
// A relative output path inside the run folder: each '/'-separated part a safe name (above),
// no absolute path, no "..". Empty when safe, else why not.
std::string unsafe_relative_path(const std::string& path);
// After the run folder exists: `rel` (safe by the rule above) must resolve inside `run_dir`,
// following any symlink already there; throws an Error naming `key` and the path otherwise.
void check_inside(const std::filesystem::path& run_dir, const std::filesystem::path& rel,
                  const std::string& key);

// Free bytes where `dir` (or its nearest existing ancestor) lies; -1 when unknown.
long double free_bytes_at(const std::filesystem::path& dir);

// A string value as resolved.ini writes it and its reader gives it back: '\' starts an escape
// (\\ \n \r \t \# \xHH); control characters, '#' (a comment in the file) and leading or
// trailing blanks (trimmed by the reader) are escaped. unescape_value throws an Error (no
// location: the caller adds it) on an escape it does not know.
std::string escape_value(const std::string& s);
std::string unescape_value(const std::string& s);

}  // namespace liquefy
