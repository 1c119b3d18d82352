#!/usr/bin/env bash
# CTest matrix_slurm: the same matrix file through a real single-node SLURM (tools/slurm-local:
# munged, slurmctld and slurmd started here as root, on 127.0.0.1 only) and through the local
# runner. A preparation stage feeds the main stage (two job arrays, the second after the first);
# the gathered results equal the local run's byte for byte; a second submission finds every cell
# done and submits nothing. Skipped (77) where SLURM cannot start (not root, packages missing).
# usage: check-matrix-slurm.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$2 work=$3
fail() { echo "FAIL: $*"; exit 1; }
rm -rf "$work" && mkdir -p "$work"
slurm_dir=$work/cluster
set +e
env_lines=$("$src/tools/slurm-local" start "$slurm_dir" 2>"$work/slurm-start.err")
rc=$?
set -e
if [[ $rc != 0 ]]; then
  cat "$work/slurm-start.err"
  echo "SLURM could not be started here (tools/slurm-local start exit $rc): skipped"
  exit 77
fi
trap '"$src/tools/slurm-local" stop "$slurm_dir" >/dev/null 2>&1 || true' EXIT
eval "$env_lines"

cat > "$work/m.ini" <<INI
[matrix]
title = SLURM backend check
scenario = $src/tests/data/small-layer.ini
run.duration = 0.02
initializer.file = \${pack}/packing.txt

[stage.pack]
scenario = $src/tests/data/small-layer.ini
run.duration = 0.004
run.save_packing = packing.txt

[axis.prep]
stage = pack
driver.gamma = 0.1, 0.2

[axis.gamma]
driver.gamma = 0.15, 0.25

[expect.ran]
value = run.simulated_s
equals = run.duration
rel_tol = 1e-4
reason = every cell runs to its end
INI

"$cli" matrix "$work/m.ini" --out "$work/slurm" --submit slurm | tee "$work/submit.log"
grep -q "stage pack: job [0-9]*, 2 array tasks" "$work/submit.log" || fail "pack stage not submitted as one array"
grep -q "stage main: job [0-9]*, 4 array tasks .*after:[0-9]" "$work/submit.log" || fail "main stage not submitted after pack"
for _ in $(seq 1 900); do
  [[ -z $(squeue -h 2>/dev/null) ]] && break
  sleep 0.2
done
[[ -z $(squeue -h) ]] || { squeue; fail "SLURM jobs still queued after 180 s"; }
"$cli" matrix "$work/m.ini" --out "$work/slurm" --gather | tee "$work/gather.log" || {
  for f in "$work"/slurm/logs/slurm/*.txt; do echo "== $f"; cat "$f"; done
  fail "gather after SLURM failed"
}
grep -q "6/6 cells completed, 0 failed; 4/4 expectations hold" "$work/gather.log" || fail "gather summary"

# the local runner gives the same bytes
"$cli" matrix "$work/m.ini" --out "$work/local" -j 2 > "$work/local.log"
for c in prep0.1_gamma0.15 prep0.2_gamma0.25; do
  cmp "$work/slurm/main/$c/compaction.csv" "$work/local/main/$c/compaction.csv" || fail "$c differs between SLURM and local"
done
# resume-aware: nothing left to submit
"$cli" matrix "$work/m.ini" --out "$work/slurm" --submit slurm | tee "$work/submit2.log"
grep -q "stage pack: every cell is done" "$work/submit2.log" || fail "pack resubmitted"
grep -q "stage main: every cell is done" "$work/submit2.log" || fail "main resubmitted"
grep -q "submitted 0 job array" "$work/submit2.log" || fail "something was submitted again"
echo "SLURM matrix checks passed"
