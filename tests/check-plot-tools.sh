#!/usr/bin/env bash
# CTest plot_tools: the plot tools on the small committed run folder (tests/data/run-small) must
# draw every figure its diagnostics support, as non-empty PNG and PDF files; compare-runs must
# overlay two runs; and the committed folder must still have the columns the current code writes
# (a fresh 0.2 s run of tests/data/run-small.ini, headers compared file by file).
# usage: check-plot-tools.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$2 work=$3
if ! /usr/bin/python3 -c "import numpy, matplotlib" 2>/dev/null; then
  echo "python3-numpy / python3-matplotlib missing (tools/setup-deps installs them): skipped"
  exit 77
fi
rm -rf "$work" && mkdir -p "$work"
run="$src/tests/data/run-small"
"$src/tools/plot-run" "$run" --out "$work/figures"
for f in fig3-compaction fig5-6-velocity-maps fig7-snapshots fig8-gradient-map fig9-probes \
         fig10-scatter fig11-profiles front contacts-maps; do
  for ext in png pdf; do
    [[ -s "$work/figures/$f.$ext" ]] || { echo "missing $f.$ext"; exit 1; }
  done
done
"$src/tools/compare-runs" "$run" "$run" --out "$work/compare.png"
[[ -s "$work/compare.png" && -s "$work/compare.pdf" ]] || { echo "compare-runs drew nothing"; exit 1; }
# a partial folder (a run stopped early, or one with fewer diagnostics): what can be drawn is,
# the rest is skipped with a reason, and the tool succeeds
mkdir -p "$work/partial"
cp "$run"/summary.json "$run"/compaction.csv "$run"/profiles.csv "$work/partial/"
head -1 "$run/contacts.csv" > "$work/partial/contacts.csv"
"$src/tools/plot-run" "$work/partial" 2>"$work/partial.err"
for f in fig3-compaction fig5-6-velocity-maps fig8-gradient-map; do
  [[ -s "$work/partial/figures/$f.png" ]] || { echo "partial: missing $f"; exit 1; }
done
grep -q "skipped contacts-maps: contacts.csv has no rows" "$work/partial.err" || { cat "$work/partial.err"; exit 1; }
# a run folder without diagnostics output is refused with a message
mkdir -p "$work/empty"
if "$src/tools/plot-run" "$work/empty" 2>"$work/err.txt"; then echo "empty folder accepted"; exit 1; fi
grep -q "holds no diagnostic output" "$work/err.txt"
# the committed folder matches what the code writes now
"$cli" run "$src/tests/data/run-small.ini" --out "$work/fresh" --quiet
for f in "$run"/*.csv; do
  name=$(basename "$f")
  if ! diff <(head -1 "$f") <(head -1 "$work/fresh/$name") >/dev/null; then
    echo "$name: columns changed; regenerate tests/data/run-small (see tests/data/run-small.ini)"
    exit 1
  fi
done
echo "plot tools: all figures drawn"
