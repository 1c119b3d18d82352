#pragma once
// Running a matrix: cells as child processes on this machine (`liquefy matrix FILE -j N`) or as
// one SLURM job array per stage (`--submit slurm`), the same cells either way; results gathered
// into matrix.csv / matrix.json; expectations evaluated into a pass/fail table.
//
// A cell is done when its folder holds cell.json with status completed (or failed: a failed
// cell is not rerun unless --retry-failed) and the hash of the cell's resolved scenario and of
// the files it reads equals the current one. The matrix folder is locked: one local runner at
// a time (exclusive), SLURM array tasks share it; each cell has a lock of its own.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "liquefy/expression.hpp"
#include "liquefy/matrix.hpp"

namespace liquefy {

class PluginRegistry;
struct ResolvedScenario;

struct MatrixRunOptions {
  enum class Mode { Run, List, Gather, Submit, Cell };
  Mode mode = Mode::Run;
  std::filesystem::path out;  // empty: runs/<matrix file stem>
  int jobs = 0;               // cells at once; 0: as many as the cores allow
  int threads = 0;            // threads per cell; 0: [matrix] threads (auto: cores / jobs)
  bool retry_failed = false;
  bool quiet = false;
  double progress_interval = 10;  // wall seconds between progress lines
  std::filesystem::path self;     // this executable (cells run as its child processes)
  // Cell mode: one cell, by STAGE/NAME or by its index in a stage (a SLURM array task).
  std::string cell, stage;
  long cell_index = -1;
  bool under_runner = false;  // started by the local runner, which holds the matrix lock
  std::vector<std::string> sbatch_args;  // Submit: extra sbatch arguments
  std::vector<std::string> sets;         // --set section.key=value for every cell
  // --only PATTERN (repeatable): the local runner, --submit and --list's "cells to run" take
  // only the cells whose NAME or STAGE/NAME matches one of these shell patterns (fnmatch); a
  // pattern matching no cell is an error. Empty: every cell.
  std::vector<std::string> only;
};

// The command; returns the process exit code (0: every cell completed and every expectation
// holds). Bad input throws liquefy::Error before any cell runs.
int run_matrix(const std::filesystem::path& file, const MatrixRunOptions& opt,
               const PluginRegistry& registry);

// Identity of a cell: FNV-1a (64 bit, hex) over every resolved key but scheduling ones
// ([solid] threads, [run] progress_interval), the content of every file a string key names,
// and the bytes of the plugin libraries and of the framework's own libraries (a rebuild that
// changes no code changes no bytes, and reruns nothing).
std::string cell_hash(const ResolvedScenario& s);

struct CellResult {
  std::string status = "pending";  // completed failed crashed running pending blocked invalid
  std::string error;
  std::string hash;
  double wall_s = 0;
  double estimate_s = 0;  // `check`'s estimate (0: unknown before upstream stages ran)
  std::map<std::string, ExprValue> params;   // resolved scenario keys, section.key
  std::map<std::string, ExprValue> figures;  // summary.json scalars, flattened a.b.c
};

// Wall-time estimates of a matrix's cells (the runner's ETA, --list): `check`'s estimate (steps
// x grains at its rate, initialisation excluded) scaled by what the completed cells of the same
// stage and fluid model ([fluid] plugin) measured against their own estimates, so this machine's
// speed and the fluid's cost count; failing those, by the stage's completed cells; failing
// those, check's alone. A cell without an estimate (its inputs did not exist yet) takes the mean
// wall of those cells. A completed cell's wall is its process's (the record's) or, for a cell
// resumed from checkpoints, its initialisation and its stepping over all its runs (the
// summary's performance.init_wall_s + run_wall_s), whichever is longer. Only cells completed
// with the current inputs and build count (a rebuild that changes code reruns them).
class WallEstimates {
 public:
  WallEstimates(const Matrix& m, const std::vector<CellResult>& results);  // both outlive it
  void add(std::size_t cell);  // results[cell] completed: its wall calibrates the estimates
  double estimate(std::size_t cell) const;  // seconds; 0: unknown
  static double measured(const CellResult& r);
  std::size_t calibrated_on() const { return n_; }
  std::string origin() const;  // how the estimates were made, in words

 private:
  struct Sum {
    double measured = 0;                            // all completed cells' walls
    double measured_estimated = 0, estimated = 0;   // those of the cells with an estimate
    std::size_t n = 0;
  };
  static const Sum* find(const std::map<std::string, Sum>& sums, const std::string& key);
  std::string kind(std::size_t cell) const;
  const Matrix& m_;
  const std::vector<CellResult>& res_;
  std::map<std::string, Sum> by_kind_, by_stage_;
  std::size_t n_ = 0;
};

struct ExpectationRow {
  std::string expectation, subject, value, expected;
  bool pass = false;
  std::string detail;
};

// results[i] belongs to m.cells[i]. Cells that did not complete make their rows fail ("not
// evaluated"), so a broken cell can never pass an expectation.
std::vector<ExpectationRow> evaluate_expectations(const Matrix& m,
                                                  const std::vector<CellResult>& results);
std::string format_expectations(const std::vector<ExpectationRow>& rows);

}  // namespace liquefy
