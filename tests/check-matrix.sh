#!/usr/bin/env bash
# CTest matrix_cli: the matrix runner through the CLI on the small test layer.
#  - cells that fail (an exception) or crash (SIGSEGV) are recorded with their reason, the others
#    complete, the runner exits 1; failed cells are not rerun unless --retry-failed;
#  - a runner killed with SIGKILL (its whole process group) resumes without redoing finished cells;
#  - a second runner on the same folder, and another matrix file's runner, are refused;
#  - a changed input reruns only the cells it affects;
#  - a cell is reproduced byte for byte from its own resolved.ini;
#  - --gather rebuilds matrix.csv and evaluates expectations (a failing one exits 1);
#  - --only runs the cells it matches and leaves the others; a pattern matching none is refused.
# usage: check-matrix.sh LIQUEFY_CLI SOURCE_DIR TEST_PLUGIN_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$2 plugdir=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
mkdir -p "$work/plugins" && cp "$plugdir/test-crashing.so" "$work/plugins/"  # not the broken test libraries
export LIQUEFY_PLUGIN_PATH=$work/plugins
fail() { echo "FAIL: $*"; exit 1; }
status_of() { awk -F, -v c="$2" 'NR > 1 && $2 == c { print $3 }' "$1/matrix.csv"; }

# ---- failures are recorded, the others go on
cat > "$work/crash.ini" <<INI
[matrix]
scenario = $src/tests/data/small-layer.ini
run.duration = 0.003
diagnostic.crash.plugin = test-crashing
diagnostic.crash.at = 0.001

[axis.how]
diagnostic.crash.how = none, throw, segv
INI
set +e
"$cli" matrix "$work/crash.ini" --out "$work/crash" -j 2 > "$work/crash.log" 2>&1
rc=$?
set -e
cat "$work/crash.log"
[[ $rc == 1 ]] || fail "a matrix with failed cells must exit 1 (got $rc)"
[[ $(status_of "$work/crash" hownone) == completed ]] || fail "hownone not completed"
[[ $(status_of "$work/crash" howthrow) == failed ]] || fail "howthrow not failed"
[[ $(status_of "$work/crash" howsegv) == crashed ]] || fail "howsegv not crashed"
# a blow-up (the runtime guard) is a failed cell with its reason
cat > "$work/blow.ini" <<INI
[matrix]
scenario = $src/tests/data/small-layer.ini
run.duration = 0.005
run.max_dt_ratio = 0.63
run.allow_unstable = true

[axis.dt]
run.dt = 2.6e-7, 3.2e-6
INI
"$cli" matrix "$work/blow.ini" --out "$work/blow" > "$work/blow.log" 2>&1 || true
[[ $(status_of "$work/blow" dt2.6e-7) == completed ]] || { cat "$work/blow.log"; fail "the stable step did not complete"; }
[[ $(status_of "$work/blow" dt3.2e-6) == failed ]] || { cat "$work/blow.log"; fail "the blow-up is not a failed cell"; }
grep -q "dt3.2e-6,.*blow-up at step" "$work/blow/matrix.csv" || fail "matrix.csv lacks the blow-up's reason"
grep -q "howthrow failed in .*deliberate failure at t = " "$work/crash.log" || fail "no reason for the failed cell"
grep -q "howsegv crashed in .*killed by SIGSEGV" "$work/crash.log" || fail "no reason for the crashed cell"
grep -q "deliberate failure" "$work/crash/matrix.csv" || fail "matrix.csv lacks the error"
"$cli" matrix "$work/crash.ini" --out "$work/crash" > "$work/crash2.log" 2>&1 || true
grep -q "3 cells, 3 done, 0 to run" "$work/crash2.log" || { cat "$work/crash2.log"; fail "failed cells rerun without --retry-failed"; }
"$cli" matrix "$work/crash.ini" --out "$work/crash" --retry-failed > "$work/crash3.log" 2>&1 || true
grep -q "3 cells, 1 done, 2 to run" "$work/crash3.log" || { cat "$work/crash3.log"; fail "--retry-failed did not rerun"; }

# ---- kill and resume
cat > "$work/long.ini" <<INI
[matrix]
scenario = $src/tests/data/small-layer.ini
run.duration = 0.04

[axis.gamma]
driver.gamma = 0.1, 0.15, 0.2, 0.25, 0.3

[expect.ran]
value = run.simulated_s
equals = run.duration
rel_tol = 1e-4
reason = every cell runs to its end

[expect.never]
value = compaction.phi0
max = 0.1
reason = a deliberately false expectation (the porosity is about 0.45): --gather must exit 1
INI
setsid "$cli" matrix "$work/long.ini" --out "$work/long" -j 1 > "$work/long1.log" 2>&1 &
pid=$!
trap 'kill -9 -- "-$pid" 2>/dev/null || true' EXIT  # never leave the runner behind
for _ in $(seq 1 600); do
  n=$(grep -c "completed in" "$work/long1.log" || true)
  (( n >= 2 )) && break
  sleep 0.1
done
(( n >= 2 )) || { cat "$work/long1.log"; fail "two cells did not complete in 60 s"; }
# a second runner on the same folder is refused while the first holds it
if "$cli" matrix "$work/long.ini" --out "$work/long" > "$work/second.log" 2>&1; then fail "a second runner was accepted"; fi
grep -q "is in use by another runner" "$work/second.log" || { cat "$work/second.log"; fail "no lock message"; }
kill -9 -- "-$pid"
wait "$pid" 2>/dev/null || true
sleep 0.2
done_cells=$(grep -l '"status": "completed"' "$work"/long/main/*/cell.json | xargs -n1 dirname | xargs -n1 basename)
# the cell that was running when the runner died: its CSV has its header and ends at a row boundary
for d in "$work"/long/main/*/; do
  [[ -e "$d/cell.json" || ! -e "$d/compaction.csv" ]] && continue
  head -1 "$d/compaction.csv" | grep -q "^t,phi," || fail "killed cell $d: compaction.csv without header"
  [[ $(tail -c1 "$d/compaction.csv" | od -An -c | tr -d ' ') == '\n' ]] || fail "killed cell $d: compaction.csv ends mid-row"
done
declare -A stamp
for c in $done_cells; do stamp[$c]=$(stat -c %Y.%y "$work/long/main/$c/cell.json"); done
"$cli" matrix "$work/long.ini" --out "$work/long" -j 2 > "$work/long2.log" 2>&1 || true
cat "$work/long2.log"
k=$(echo "$done_cells" | wc -w)
grep -q "5 cells, $k done, $((5 - k)) to run" "$work/long2.log" || fail "the resumed runner did not skip the $k finished cells"
for c in $done_cells; do
  [[ ${stamp[$c]} == $(stat -c %Y.%y "$work/long/main/$c/cell.json") ]] || fail "finished cell $c was redone"
done
grep -q "5/5 cells completed" "$work/long2.log" || fail "the resumed matrix did not complete"
grep -q "ran .*pass" "$work/long2.log" || fail "no expectation table"
grep -q "never .*FAIL" "$work/long2.log" || fail "the false expectation passed"
[[ $(awk 'END { print NR }' "$work/long/matrix.csv") == 6 ]] || fail "matrix.csv should have 5 rows"
grep -q '"cells"' "$work/long/matrix.json" || fail "no matrix.json"

# ---- Ctrl-C (SIGINT to the runner's process group): exit 130, the stopped cells rerun next time
setsid "$cli" matrix "$work/long.ini" --out "$work/int" -j 2 > "$work/int1.log" 2>&1 &
pid=$!
trap 'kill -9 -- "-$pid" 2>/dev/null || true' EXIT
for _ in $(seq 1 600); do
  grep -q "completed in" "$work/int1.log" && break
  sleep 0.1
done
kill -INT -- "-$pid"
set +e
wait "$pid"
rc=$?
set -e
cat "$work/int1.log"
[[ $rc == 130 ]] || fail "an interrupted matrix must exit 130 (got $rc)"
if grep -q '"status": "crashed"' "$work"/int/main/*/cell.json 2>/dev/null; then fail "an interrupted cell was recorded as crashed"; fi
"$cli" matrix "$work/long.ini" --out "$work/int" -j 2 --threads 2 > "$work/int2.log" 2>&1 || true
grep -q "5/5 cells completed" "$work/int2.log" || { cat "$work/int2.log"; fail "the interrupted matrix did not complete on resume"; }
# a cell stopped by SIGINT wrote a checkpoint and continued from it (another --threads is the same
# cell: threads are not physics); every cell equals the same
# cell of the matrix above (killed, rerun or never stopped): HPP resumes bit for bit
for log in "$work"/int/main/*/log.txt; do
  if grep -q "interrupted at t = .* by SIGINT" "$log"; then
    grep -q "resumed from .*checkpoint.bin at t = " "$log" || fail "the interrupted cell $(dirname "$log") did not resume from its checkpoint"
    echo "resumed: $(dirname "$log")"
  fi
done
for d in "$work"/long/main/*/; do
  cmp "$d/compaction.csv" "$work/int/main/$(basename "$d")/compaction.csv" || fail "cell $(basename "$d") differs between the two matrices"
done

# ---- a changed input reruns only the cells it affects
sed -i 's/driver.gamma = 0.1, 0.15, 0.2, 0.25, 0.3/driver.gamma = 0.1, 0.15, 0.2, 0.25, 0.35/' "$work/long.ini"
"$cli" matrix "$work/long.ini" --out "$work/long" > "$work/long3.log" 2>&1 || true
grep -q "5 cells, 4 done, 1 to run" "$work/long3.log" || { cat "$work/long3.log"; fail "a changed value reran other cells"; }
printf '\n[override.slow]\nwhere = gamma == 0.1\nrun.duration = 0.02\n' >> "$work/long.ini"
"$cli" matrix "$work/long.ini" --out "$work/long" > "$work/long4.log" 2>&1 || true
grep -q "5 cells, 4 done, 1 to run" "$work/long4.log" || { cat "$work/long4.log"; fail "an override reran other cells"; }

# ---- another matrix file cannot use the folder
cp "$work/long.ini" "$work/other.ini"
if "$cli" matrix "$work/other.ini" --out "$work/long" > "$work/other.log" 2>&1; then fail "another matrix file took the folder"; fi
grep -q "holds the cells of .*long.ini" "$work/other.log" || { cat "$work/other.log"; fail "no ownership message"; }

# ---- folders that are not this matrix's, and trials with --set, never replace cells
mkdir -p "$work/notmine/main/gamma0.1" && echo keep > "$work/notmine/main/gamma0.1/mydata.txt"
if "$cli" matrix "$work/long.ini" --out "$work/notmine" > "$work/notmine.log" 2>&1; then fail "a non-matrix folder was adopted"; fi
grep -q "exists and holds no matrix" "$work/notmine.log" || { cat "$work/notmine.log"; fail "no message for a non-matrix folder"; }
[[ -s "$work/notmine/main/gamma0.1/mydata.txt" ]] || fail "a user's file was deleted"
if "$cli" matrix "$work/long.ini" --out "$work/long" --set run.duration=0.01 > "$work/trial.log" 2>&1; then fail "a trial replaced the study's cells"; fi
grep -q "was made with no --set, not --set run.duration=0.01: a trial with other overrides needs its own --out" "$work/trial.log" || { cat "$work/trial.log"; fail "no trial message"; }
"$cli" matrix "$work/long.ini" --out "$work/trial-ok" --set run.duration=0.002 > "$work/trial-ok.log" 2>&1 || true
grep -q "5/5 cells completed" "$work/trial-ok.log" || { cat "$work/trial-ok.log"; fail "a trial in its own folder did not run"; }
grep -q "^main,gamma0.1,completed,0.1,.*0.00200" "$work/trial-ok/matrix.csv" || fail "the trial's cells did not run its duration"
if "$cli" matrix "$work/long.ini" --out "$work/trial" --set driver.gamma=0.5 > "$work/trial2.log" 2>&1; then fail "--set on a swept key accepted"; fi
grep -q "driver.gamma is swept by \[axis.gamma\]" "$work/trial2.log" || { cat "$work/trial2.log"; fail "no swept-key message"; }

# ---- an upstream stage that reruns reruns its downstream cells in the same invocation
cat > "$work/stages.ini" <<INI
[matrix]
scenario = $src/tests/data/small-layer.ini
run.duration = 0.002
initializer.file = \${pack}/packing.txt

[stage.pack]
scenario = $src/tests/data/small-layer.ini
run.duration = 0.002
run.save_packing = packing.txt

[axis.g]
driver.gamma = 0.1, 0.2
INI
"$cli" matrix "$work/stages.ini" --out "$work/stages" > "$work/stages1.log" 2>&1 || { cat "$work/stages1.log"; fail "stages run"; }
awk '/^\[stage.pack\]/ { s = 1 } s && /^run.duration/ { $0 = "run.duration = 0.003"; s = 0 } { print }' "$work/stages.ini" > "$work/stages2.ini"
mv "$work/stages2.ini" "$work/stages.ini"
"$cli" matrix "$work/stages.ini" --out "$work/stages" > "$work/stages2.log" 2>&1 || { cat "$work/stages2.log"; fail "stages rerun"; }
grep -q "3 cells, 0 done, 3 to run" "$work/stages2.log" || { cat "$work/stages2.log"; fail "the downstream cells of a changed stage were taken as done"; }
grep -q "3/3 cells completed" "$work/stages2.log" || fail "stages rerun incomplete"

# ---- a cell is reproduced from its own resolved.ini
"$cli" run "$work/long/main/gamma0.2/resolved.ini" --out "$work/again" --quiet
cmp "$work/long/main/gamma0.2/compaction.csv" "$work/again/compaction.csv" || fail "resolved.ini does not reproduce the cell"

# ---- gather: rebuilt results, expectations evaluated, exit 1 for the failing one
rm "$work/long/matrix.csv" "$work/long/expectations.csv"
if "$cli" matrix "$work/long.ini" --out "$work/long" --gather > "$work/gather.log" 2>&1; then fail "gather passed a failing expectation"; fi
grep -q "5/5 cells completed, 0 failed; 5/10 expectations hold" "$work/gather.log" || { cat "$work/gather.log"; fail "gather summary"; }
[[ -s "$work/long/matrix.csv" ]] || fail "gather wrote no matrix.csv"
[[ $(grep -c ',FAIL,' "$work/long/expectations.csv") == 5 ]] || { cat "$work/long/expectations.csv"; fail "gather wrote no expectations.csv with the 5 failing rows"; }
# ---- plain runs: a second run into the folder of a running one is refused, even with --force
"$cli" run "$src/tests/data/small-layer.ini" --set run.duration=0.5 --out "$work/busy" --quiet > /dev/null 2>&1 &
bpid=$!
for _ in $(seq 1 100); do [[ -e "$work/busy/.run.lock" ]] && break; sleep 0.05; done
if "$cli" run "$src/tests/data/small-layer.ini" --out "$work/busy" --force --quiet > "$work/busy.log" 2>&1; then fail "a second run took a running run's folder"; fi
grep -q "is in use by a running run" "$work/busy.log" || { cat "$work/busy.log"; fail "no message for a busy run folder"; }
kill -9 "$bpid" 2>/dev/null || true
wait "$bpid" 2>/dev/null || true
"$cli" run "$src/tests/data/small-layer.ini" --out "$work/busy" --force --quiet || fail "--force after the run ended"

# ---- a figure name no cell writes is warned about when the first cell completes
cat > "$work/typo.ini" <<INI
[matrix]
scenario = $src/tests/data/small-layer.ini
run.duration = 0.002

[axis.g]
driver.gamma = 0.1, 0.2

[expect.typo]
value = compaction.phi_fnal
max = 1
reason = a deliberate typo
INI
"$cli" matrix "$work/typo.ini" --out "$work/typo" -j 1 > "$work/typo.log" 2>&1 || true
head -5 "$work/typo.log" | grep -q "warning: .*'compaction.phi_fnal' is not in the summary of main/g0.1 (closest: compaction.phi_final)" ||
  { cat "$work/typo.log"; fail "no early warning for a figure no cell writes"; }

# ---- --only: a part of the matrix runs (a session's share of a long study), the rest is left
cat > "$work/only.ini" <<INI
[matrix]
scenario = $src/tests/data/small-layer.ini
run.duration = 0.001

[axis.g]
driver.gamma = 0.1, 0.2, 0.3
INI
"$cli" matrix "$work/only.ini" --out "$work/only" --only 'g0.[13]' --progress 0.001 -j 1 > "$work/only.log" 2>&1 ||
  { cat "$work/only.log"; fail "--only: the selected cells did not complete (or the exit code counts the others)"; }
grep -q "3 cells, 0 done, 2 to run, 1 left out by --only" "$work/only.log" || { cat "$work/only.log"; fail "--only plan"; }
grep -q -- "--only: 2/2 selected cells completed" "$work/only.log" || { cat "$work/only.log"; fail "--only summary"; }
grep -q "1 running, 1 waiting, 1 left out by --only, ETA" "$work/only.log" || { cat "$work/only.log"; fail "--only progress line"; }
[[ $(status_of "$work/only" g0.1) == completed && $(status_of "$work/only" g0.3) == completed ]] || fail "--only: selected cells"
[[ $(status_of "$work/only" g0.2) == pending ]] || fail "--only ran a cell it left out"
"$cli" matrix "$work/only.ini" --out "$work/only" --only main/g0.2 --list > "$work/only-list.log" 2>&1
grep -q "g0.1 .*completed.*(not in --only)" "$work/only-list.log" || { cat "$work/only-list.log"; fail "--list --only"; }
if "$cli" matrix "$work/only.ini" --out "$work/only" --only 'g0.9*' > "$work/only-bad.log" 2>&1; then fail "--only matching no cell accepted"; fi
grep -q -- "--only g0.9\* matches no cell" "$work/only-bad.log" || { cat "$work/only-bad.log"; fail "--only error names no pattern"; }
"$cli" matrix "$work/only.ini" --out "$work/only" > "$work/only2.log" 2>&1 || { cat "$work/only2.log"; fail "the rest of the matrix"; }
grep -q "3 cells, 2 done, 1 to run" "$work/only2.log" || { cat "$work/only2.log"; fail "the cells --only ran are not done"; }
echo "matrix CLI checks passed"
