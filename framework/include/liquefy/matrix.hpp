#pragma once
// Scenario matrices: a study as data. An INI file (the scenario syntax: `[section]`, `key = value`,
// `#` comments, a key given twice is an error) with
//   [matrix]          title, scenario (the base scenario of the main stage), name (cell-name
//                     template, e.g. "G{gamma}-{mode}"), threads (auto | N), and `section.key =
//                     value` lines applied to every main cell
//   [stage.NAME]      an earlier stage: scenario, name, `section.key = value` lines; a later stage
//                     reads its outputs through ${NAME}, the folder of the matching cell
//   [axis.NAME]       `section.key = v1, v2, ...` (several keys in one axis are zipped: equal
//                     lengths), lists or range(a, b, step) / linspace(a, b, n) / logspace(a, b, n);
//                     stage = NAME (default main), replica = true (a sample axis: expectations
//                     and plots aggregate over it), labels = l1, l2 (the values' names in cells)
//   [override.NAME]   where = EXPR over the cell's values, `section.key = value` lines
//   [expect.NAME]     value = EXPR, kind = cell | scaling | monotonic | threshold, with its
//                     tolerance and a mandatory reason (docs/user-guide.md, "Matrices")
// Axes of different sections multiply (cartesian product); a stage's cells also run over the
// axes of the stages it reads. Values set by an override win over an axis, which may not sweep
// a key that a stage sets.
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "liquefy/expression.hpp"
#include "liquefy/scenario.hpp"

namespace liquefy {

class PluginRegistry;

struct MatrixSet {
  std::string section, key;
  RawValue value;
};

struct MatrixAxis {
  std::string name;
  std::string stage = "main";
  bool replica = false;
  std::vector<std::string> keys;               // section.key, zipped
  std::vector<std::vector<RawValue>> values;   // values[key][i]
  std::vector<std::string> labels;             // one per value, for cell names
  Origin origin;
  std::size_t size() const { return values.empty() ? 0 : values.front().size(); }
};

struct MatrixOverride {
  std::string name, stage = "main";
  Expression where;  // empty: every cell of the stage
  std::vector<MatrixSet> sets;
  Origin origin;
};

struct MatrixStage {
  std::string name;
  std::filesystem::path scenario;
  std::vector<MatrixSet> sets;
  std::string name_template;
  int name_line = 0;               // of `name`, else of the section header (for messages)
  std::vector<std::string> needs;  // stages read through ${NAME}
  std::vector<std::size_t> axes;   // Matrix::axes entries its cells run over, in file order
  Expression where;                // empty: every combination of the axes is a cell; else only
                                   // those where it holds (one-at-a-time studies)
};

struct Expectation {
  std::string name, stage = "main";
  std::string kind = "cell";      // cell | scaling | monotonic | threshold
  std::string aggregate;           // each | mean | median | min | max over replicas
  std::string along;               // axis name (relations)
  std::string direction;           // monotonic: increasing | decreasing
  std::string reason;
  std::string outcome = "completed";  // failed: the cells must fail (stability tests), with
  std::string message;                // this text in their error when given
  Expression value, where, equals, min, max;
  std::optional<double> rel_tol, abs_tol, exponent, at, below_max, above_min;
  Origin origin;
};

struct MatrixCell {
  std::string stage, name;
  std::size_t index = 0;               // position within its stage (a SLURM array index)
  std::vector<std::size_t> choice;     // per Matrix::axes entry: value index, npos = not swept
  std::map<std::string, std::string> upstream;  // stage -> cell name
};

struct Matrix {
  std::filesystem::path file;
  std::string title;
  std::string threads = "auto";
  std::vector<MatrixStage> stages;  // run order: every stage after those it reads; main last
  std::vector<MatrixAxis> axes;
  std::vector<MatrixOverride> overrides;
  std::vector<Expectation> expectations;
  std::vector<MatrixCell> cells;  // by stage in run order, then in axis order
  // Command-line overrides ("section.key=value", `liquefy matrix --set`): applied last, to the
  // cells of every stage (a quick trial of a long matrix: --set run.duration=0.01).
  std::vector<std::string> sets;

  const MatrixStage& stage(const std::string& name) const;
  const MatrixCell* find_cell(const std::string& stage, const std::string& name) const;
  const MatrixAxis* find_axis(const std::string& name) const;
  // The folder of a cell under the matrix folder `out`: out/STAGE/NAME.
  std::filesystem::path cell_dir(const MatrixCell& c, const std::filesystem::path& out) const;
  // A cell's value on an axis (number when the first key's value reads as one, else its text);
  // nullopt when the cell does not run over that axis.
  std::optional<ExprValue> axis_value(const MatrixCell& c, const std::string& axis) const;
  // The cell's scenario: the stage's base file, then its keys, the axes' values and the
  // overrides that apply, each with the matrix file's line as its origin; ${STAGE} reads the
  // upstream cell's folder under `out`.
  RawScenario scenario(const MatrixCell& c, const std::filesystem::path& out) const;
};

// Reads and expands a matrix file. Throws liquefy::Error naming the file, line and key for
// syntax errors, unknown sections or settings, empty axes, zipped lists of unequal length,
// malformed ranges, duplicate cell names, a stage cycle, a ${STAGE} naming no stage, an
// expectation without reason or tolerance, and expressions that do not parse.
Matrix load_matrix(const std::filesystem::path& file);

// The framework's own top-level summary.json keys (figures every run has).
const std::vector<std::string>& summary_roots();

}  // namespace liquefy
