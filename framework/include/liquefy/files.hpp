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

// The run folder's own entries (summary.json, resolved.ini, log.txt, checkpoint.bin, the lock
// and the marker, the diagnostics' CSVs): no output a user names may be one of them.
bool run_folder_entry(const std::string& name);

// Names of the outputs a scenario gives (diagnostic section names, snapshot folders, a saved
// packing): letters, digits, '_', '-' and '.', at most 64 characters, not "." or "..", not
// starting with '.' or '-'. Empty when the name is safe, else why not.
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

// The scenario and matrix files' syntax, one line at a time: blank lines and comments ('#' or
// ';' first), `[section]`, `key = value`. An unquoted value runs to the first '#' (a comment)
// and is trimmed, backslashes and all taken as they stand. A value that starts with '"' is a
// quoted string up to its closing '"': '#' and blanks inside it are the value's, and '\' starts
// an escape (\\ \" \n \r \t \xHH, HH not 00). Throws an Error without a location (the
// reader adds file and line) on a malformed line, an unknown escape or a NUL byte.
struct IniLine {
  enum class Kind { Blank, Section, Key } kind = Kind::Blank;
  std::string name;   // the section's or the key's
  std::string value;  // a key's value, quotes and escapes resolved
};
// `quoted` = false: no quoted strings (matrix files: a value's quotes are its own, and the
// matrix reader explains them).
IniLine parse_ini_line(const std::string& line, bool quoted = true);
// A string value as resolved.ini writes it, for parse_ini_line to give back: the value itself
// when it reads back unchanged (no control character, no '#', no leading or trailing blank, no
// leading '"'), else a quoted string with escapes. A NUL byte cannot be written (the readers
// refuse it).
std::string quote_value(const std::string& s);
// Text for a comment or a message line: control characters as \n \r \t \xHH, '\' as \\.
std::string escape_value(const std::string& s);

// Whether `s` is valid UTF-8 (text a JSON file can hold as it is).
bool valid_utf8(const std::string& s);

}  // namespace liquefy
