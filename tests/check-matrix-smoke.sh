#!/usr/bin/env bash
# CTest matrix_smoke: the smoke matrix exactly as docs/user-guide.md and the README show it (into
# WORK_DIR instead of runs/smoke): run (its expectations are the test), --list, --gather, then
# the plots the guide draws from it (skipped without python3-numpy/matplotlib).
# usage: check-matrix-smoke.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$2 work=$3
fail() { echo "FAIL: $*"; exit 1; }
rm -rf "$work" && mkdir -p "$(dirname "$work")"
cd "$src"
"$cli" matrix scenarios/matrices/smoke.ini --out "$work" --progress 60 | tee "$work.log"
grep -q "6/6 cells completed, 0 not; 15/15 expectations hold" "$work.log" || fail "smoke matrix summary"
"$cli" matrix scenarios/matrices/smoke.ini --out "$work" --list | tee "$work.list"
[[ $(grep -c " completed  took " "$work.list") == 6 ]] || fail "--list does not show 6 completed cells with their wall times"
"$cli" matrix scenarios/matrices/smoke.ini --out "$work" --gather > "$work.gather"
grep -q "6/6 cells completed, 0 failed; 15/15 expectations hold" "$work.gather" || fail "--gather summary"
if ! /usr/bin/python3 -c "import numpy, matplotlib" 2>/dev/null; then
  echo "python3-numpy / python3-matplotlib missing: plots skipped"
  exit 0
fi
tools/plot-matrix "$work" --y compaction.dphi_rel_min --x friction --lines mode
tools/plot-matrix "$work" --curves --panels friction --lines mode
tools/compare-runs "$work/main/friction0.4_modedpp" "$work/main/friction1.0_modedpp" --out "$work/figures/compare.png"
for f in compaction.dphi_rel_min curves compare; do
  [[ -s "$work/figures/$f.png" && -s "$work/figures/$f.pdf" ]] || fail "missing figure $f"
done
echo "smoke matrix checks passed"
