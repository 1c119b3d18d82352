#!/usr/bin/env bash
# CTest run_resume: checkpoints and `liquefy resume`, with a real SIGKILL for each fluid model.
#   For dpp, drained and hpp: run A goes through uninterrupted with [run] checkpoint_interval;
#   run B, the same scenario, is killed with SIGKILL after its first checkpoint and resumed
#   (dpp: killed twice, resumed twice). Every CSV, probes_smoothed.csv, every snapshot file and
#   summary.json (without its "performance" block: wall times, resumes) must be byte for byte A's.
#   A full-precision parameter (17 digits) must survive resolved.ini.
# SIGTERM: writes a checkpoint and marks the summary interrupted; the resumed HPP run equals a
# run that never had a checkpoint (a checkpoint changes nothing in the DEM), and a dpp run with
# periodic checkpoints keeps its last one (a checkpoint restarts CVODE) and resumes to A's bytes.
# Refusals: a completed run, a damaged checkpoint, an edited resolved.ini, a cut CSV, a changed
# packing, each named.
# usage: check-resume.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$(cd "$2" && pwd) work=$3
rm -rf "$work" && mkdir -p "$work"
scenario="$src/tests/data/run-small.ini"  # 150 grains, dpp, every diagnostic
base=(--set run.duration=0.05 --set run.checkpoint_interval=0.01 --set diagnostic.snapshots.plugin=snapshots
      --set diagnostic.snapshots.interval=0.02 --set driver.amplitude=0.00043123456789012345)

same() {  # same RUN_A RUN_B: outputs equal; summary.json equal as text but its performance block
  /usr/bin/python3 - "$1" "$2" <<'PY'
import collections, filecmp, json, os, sys
a, b = sys.argv[1:]
def files(d):
    out = []
    for root, _, names in os.walk(d):
        for n in names:
            rel = os.path.relpath(os.path.join(root, n), d)
            if rel.endswith((".csv", ".vtp", ".vti", ".pvd")):
                out.append(rel)
    return sorted(out)
fa, fb = files(a), files(b)
assert fa == fb, ("different files", set(fa) ^ set(fb))
assert any(f.endswith(".vtp") for f in fa) and any(f.endswith(".csv") for f in fa), fa
for f in fa:
    assert filecmp.cmp(os.path.join(a, f), os.path.join(b, f), shallow=False), f"{f} differs"
def text(d):
    s = json.load(open(os.path.join(d, "summary.json")), object_pairs_hook=collections.OrderedDict)
    assert s["status"] == "completed", s["status"]
    s.pop("performance")
    return json.dumps(s, indent=1)
assert text(a) == text(b), "summary.json differs"
print(f"  {b} = {a}: {len(fa)} files byte for byte, summary.json too (but its performance block)")
PY
}

start() {  # start OUT ARGS...: a run in the background (SIGINT not ignored), its pid in $pid
  local out=$1; shift
  /usr/bin/python3 -c 'import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])' \
    "$cli" "$@" --out "$out" --quiet 2>> "$out.err" &
  pid=$!
}
kill_after_checkpoint() {  # kill_after_checkpoint RUN: SIGKILL once RUN has written a new checkpoint
  local run=$1 before=${2:-}
  for _ in $(seq 1 1500); do
    if [[ -s "$run/checkpoint.bin" ]] && [[ "$(stat -c %i "$run/checkpoint.bin" 2>/dev/null)" != "$before" ]]; then break; fi
    sleep 0.01
  done
  [[ -s "$run/checkpoint.bin" ]] || { cat "$run.err"; echo "no checkpoint written"; exit 1; }
  kill -KILL "$pid"
  local rc=0
  wait "$pid" 2>/dev/null || rc=$?
  [[ $rc -eq 137 ]] || { cat "$run.err"; echo "$run: the run ended ($rc) before SIGKILL; make it longer"; exit 1; }
}

# LIQUEFY_RESUME_MODELS narrows the SIGKILL cycle (tools/test-asan: dpp, the most state; the
# release pass runs all three)
for model in ${LIQUEFY_RESUME_MODELS:-dpp drained hpp}; do
  sets=("${base[@]}" --set fluid.plugin=$model)
  echo "$model:"
  "$cli" run "$scenario" "${sets[@]}" --out "$work/$model-A" --quiet 2> "$work/$model-A.err"
  [[ ! -e "$work/$model-A/checkpoint.bin" ]] || { echo "a completed run keeps its checkpoint"; exit 1; }
  grep -q "amplitude = 0.00043123456789012345\|amplitude = 0.0004312345678901234[0-9]" "$work/$model-A/resolved.ini" ||
    { grep amplitude "$work/$model-A/resolved.ini"; echo "resolved.ini rounds a parameter"; exit 1; }
  start "$work/$model-B" run "$scenario" "${sets[@]}"
  kill_after_checkpoint "$work/$model-B"
  grep -q '"status": "started' "$work/$model-B/summary.json" || { echo "a killed run's summary is not 'started'"; exit 1; }
  if [[ $model == dpp ]]; then  # killed again, part way through its resumed run
    stamp=$(stat -c %i "$work/$model-B/checkpoint.bin")
    pid=0
    /usr/bin/python3 -c 'import os, sys; os.execv(sys.argv[1], sys.argv[1:])' "$cli" resume "$work/$model-B" --quiet \
      2>> "$work/$model-B.err" &
    pid=$!
    kill_after_checkpoint "$work/$model-B" "$stamp"
  fi
  "$cli" resume "$work/$model-B" --quiet 2> "$work/$model-B.resume.err" || { cat "$work/$model-B.resume.err"; exit 1; }
  grep -q "resumed from .* at t = " "$work/$model-B/log.txt" || { echo "the log does not say it resumed"; exit 1; }
  want=1; [[ $model == dpp ]] && want=2
  /usr/bin/python3 -c 'import json,sys; s=json.load(open(sys.argv[1])); assert s["performance"]["resumes"] == int(sys.argv[2]), s["performance"]' \
    "$work/$model-B/summary.json" "$want"
  same "$work/$model-A" "$work/$model-B"
done

echo "SIGTERM, dpp with periodic checkpoints: the last periodic one stays"
start "$work/dpp-T" run "$scenario" "${base[@]}"
for _ in $(seq 1 1500); do [[ -s "$work/dpp-T/checkpoint.bin" ]] && break; sleep 0.01; done
sleep 0.2
kill -TERM "$pid"
rc=0; wait "$pid" || rc=$?
[[ $rc -eq 143 ]] || { cat "$work/dpp-T.err"; echo "SIGTERM: exit $rc, expected 143"; exit 1; }
grep -q "the checkpoint at t = .* stays" "$work/dpp-T/log.txt" || { echo "dpp wrote a checkpoint at the signal"; exit 1; }
"$cli" resume "$work/dpp-T" --quiet 2> "$work/dpp-T.resume.err" || { cat "$work/dpp-T.resume.err"; exit 1; }
same "$work/dpp-A" "$work/dpp-T"

echo "SIGTERM, hpp without checkpoint_interval:"
sets=(--set run.duration=0.15 --set diagnostic.snapshots.plugin=snapshots --set diagnostic.snapshots.interval=0.05 --set fluid.plugin=hpp)
"$cli" run "$scenario" "${sets[@]}" --out "$work/term-A" --quiet 2> "$work/term-A.err"
start "$work/term-B" run "$scenario" "${sets[@]}" --set run.progress_interval=0.02
for _ in $(seq 1 3000); do  # stepping: rows reach the CSV (flushed with each progress line)
  [[ -s "$work/term-B/compaction.csv" ]] && [[ $(wc -l < "$work/term-B/compaction.csv") -ge 4 ]] && break
  sleep 0.01
done
kill -TERM "$pid"
rc=0; wait "$pid" || rc=$?
[[ $rc -eq 143 ]] || { cat "$work/term-B.err"; echo "SIGTERM: exit $rc, expected 143 (did the run end first?)"; exit 1; }
grep -q '"status": "interrupted at t = .* by SIGTERM"' "$work/term-B/summary.json" || { echo "not marked interrupted"; exit 1; }
[[ -s "$work/term-B/checkpoint.bin" ]] || { echo "SIGTERM wrote no checkpoint"; exit 1; }
"$cli" resume "$work/term-B" --quiet 2> "$work/term-B.resume.err" || { cat "$work/term-B.resume.err"; exit 1; }
same "$work/term-A" "$work/term-B"
echo "a packing named through '..' (as a matrix names it from its folder) resumes:"
dotted=(--set run.duration=0.08 --set run.checkpoint_interval=0.02 --set fluid.plugin=hpp
        --set "initializer.file=$src/tests/data/../data/small-packing.txt")
"$cli" run "$scenario" "${dotted[@]}" --out "$work/dots-A" --quiet 2> "$work/dots-A.err"
start "$work/dots-B" run "$scenario" "${dotted[@]}"
kill_after_checkpoint "$work/dots-B"
"$cli" resume "$work/dots-B" --quiet 2> "$work/dots-B.resume.err" || { cat "$work/dots-B.resume.err"; exit 1; }
same "$work/dots-A" "$work/dots-B"
echo "a run with checkpoints is the run without them (hpp, drained, dpp restart = true):"
"$cli" run "$scenario" "${sets[@]}" --set run.checkpoint_interval=0.03 --out "$work/term-C" --quiet 2> "$work/term-C.err"
same "$work/term-A" "$work/term-C"
for v in "fluid.plugin=drained" "fluid.restart=true"; do
  exact=(--set run.duration=0.04 --set diagnostic.snapshots.plugin=snapshots --set diagnostic.snapshots.interval=0.02 --set "$v")
  "$cli" run "$scenario" "${exact[@]}" --out "$work/exact-$v" --quiet 2> "$work/exact.err"
  "$cli" run "$scenario" "${exact[@]}" --set run.checkpoint_interval=0.01 --out "$work/exact-$v-c" --quiet 2> "$work/exact.err"
  same "$work/exact-$v" "$work/exact-$v-c"
done

echo "refusals:"
expect_error() {  # expect_error PATTERN command...
  local pattern=$1; shift
  local out rc=0
  out=$("$@" 2>&1) || rc=$?
  [[ $rc -eq 1 ]] && grep -q -- "$pattern" <<< "$out" || { echo "expected exit 1 and '$pattern', got $rc: $out"; exit 1; }
  echo "  $(grep -m1 -- "$pattern" <<< "$out" | cut -c1-170)"
}
expect_error "nothing to resume, it completed" "$cli" resume "$work/dpp-A"
expect_error "no such run folder" "$cli" resume "$work/none"
cp "$src/tests/data/small-packing.txt" "$work/packing.txt"
start "$work/cut" run "$scenario" "${base[@]}" --set fluid.plugin=hpp --set initializer.file="$work/packing.txt"
kill_after_checkpoint "$work/cut"
for k in edited short csv packing; do cp -r "$work/cut" "$work/$k"; done
head -c 1000 "$work/short/checkpoint.bin" > "$work/short/c" && mv "$work/short/c" "$work/short/checkpoint.bin"
expect_error "checkpoint is damaged" "$cli" resume "$work/short"
echo "# edited" >> "$work/edited/resolved.ini"
expect_error "resolved.ini was changed after the checkpoint" "$cli" resume "$work/edited"
: > "$work/csv/compaction.csv"
expect_error "compaction.csv: 0 bytes, the checkpoint expects" "$cli" resume "$work/csv"
echo "# one more comment" >> "$work/packing.txt"
expect_error "packing.txt changed after the checkpoint" "$cli" resume "$work/packing"
rm "$work/packing.txt"
expect_error "packing.txt: packing file not found" "$cli" resume "$work/packing"  # before any checkpoint check
expect_error "checkpoint_interval" "$cli" check "$scenario" --set run.checkpoint_interval=1e-9
echo "resume ok"
