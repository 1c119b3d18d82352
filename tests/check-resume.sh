#!/usr/bin/env bash
# CTest run_resume: checkpoints and `liquefy resume`, with a real SIGKILL for each fluid model.
#   For dpp, drained and hpp: run A goes through uninterrupted with [run] checkpoint_interval;
#   run B, the same scenario, is killed with SIGKILL after its first checkpoint and resumed.
#   Every CSV, probes_smoothed.csv, every snapshot file and summary.json (without its
#   "performance" block: wall times, resumes) must be byte for byte A's.
# Also: SIGTERM writes a checkpoint and marks the summary interrupted, and the resumed HPP run
# equals a run that never had a checkpoint (a checkpoint changes nothing in the DEM); resume
# refuses a completed run, a damaged checkpoint and an edited resolved.ini, naming them.
# usage: check-resume.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$(cd "$2" && pwd) work=$3
rm -rf "$work" && mkdir -p "$work"
scenario="$src/scenarios/demo.ini"
base=(--set run.duration=0.06 --set run.checkpoint_interval=0.015 --set diagnostic.snapshots.interval=0.02)

same() {  # same RUN_A RUN_B: outputs equal, the summary's performance block aside
  /usr/bin/python3 - "$1" "$2" <<'PY'
import filecmp, json, os, sys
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
assert any(f.endswith(".csv") for f in fa), fa
for f in fa:
    assert filecmp.cmp(os.path.join(a, f), os.path.join(b, f), shallow=False), f"{f} differs"
sa, sb = (json.load(open(os.path.join(d, "summary.json"))) for d in (a, b))
assert sa["status"] == "completed" and sb["status"] == "completed", (sa["status"], sb["status"])
for s in (sa, sb):
    s.pop("performance")
    s.pop("scenario")  # (a resumed run's is its own; the figures are what must agree)
assert sa == sb, [k for k in sa if sa.get(k) != sb.get(k)]
print(f"  {b} = {a}: {len(fa)} files byte for byte, summary figures equal")
PY
}

for model in dpp drained hpp; do
  sets=("${base[@]}" --set fluid.plugin=$model)
  echo "$model:"
  "$cli" run "$scenario" "${sets[@]}" --out "$work/$model-A" --quiet 2> "$work/$model-A.err"
  [[ ! -e "$work/$model-A/checkpoint.bin" ]] || { echo "a completed run keeps its checkpoint"; exit 1; }
  "$cli" run "$scenario" "${sets[@]}" --out "$work/$model-B" --quiet 2> "$work/$model-B.err" &
  pid=$!
  for _ in $(seq 1 600); do
    [[ -s "$work/$model-B/checkpoint.bin" ]] && break
    sleep 0.02
  done
  [[ -s "$work/$model-B/checkpoint.bin" ]] || { cat "$work/$model-B.err"; echo "no checkpoint written"; exit 1; }
  sleep 0.3
  kill -KILL "$pid"
  rc=0
  wait "$pid" || rc=$?
  [[ $rc -eq 137 ]] || { echo "$model: the run ended ($rc) before SIGKILL; make it longer"; exit 1; }
  grep -q '"status": "started' "$work/$model-B/summary.json" || { echo "a killed run's summary is not 'started'"; exit 1; }
  "$cli" resume "$work/$model-B" --quiet 2> "$work/$model-B.resume.err" ||
    { cat "$work/$model-B.resume.err"; exit 1; }
  grep -q "resumed from .* at t = " "$work/$model-B/log.txt" || { echo "the log does not say it resumed"; exit 1; }
  /usr/bin/python3 -c 'import json,sys; s=json.load(open(sys.argv[1])); assert s["performance"]["resumes"] == 1, s["performance"]' \
    "$work/$model-B/summary.json"
  same "$work/$model-A" "$work/$model-B"
done

echo "SIGTERM (hpp, no checkpoint_interval):"
sets=(--set run.duration=0.2 --set diagnostic.snapshots.interval=0.05 --set fluid.plugin=hpp)
"$cli" run "$scenario" "${sets[@]}" --out "$work/term-A" --quiet 2> "$work/term-A.err"
/usr/bin/python3 -c 'import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])' \
  "$cli" run "$scenario" "${sets[@]}" --out "$work/term-B" --quiet 2> "$work/term-B.err" &
pid=$!
sleep 1.5  # (CSV rows reach the disk in chunks: the run is part way, its files may be headers only)
kill -TERM "$pid"
rc=0
wait "$pid" || rc=$?
[[ $rc -eq 143 ]] || { cat "$work/term-B.err"; echo "SIGTERM: exit $rc, expected 143"; exit 1; }
grep -q '"status": "interrupted at t = .* by SIGTERM"' "$work/term-B/summary.json" || { echo "not marked interrupted"; exit 1; }
[[ -s "$work/term-B/checkpoint.bin" ]] || { echo "SIGTERM wrote no checkpoint"; exit 1; }
"$cli" resume "$work/term-B" --quiet 2> "$work/term-B.resume.err" || { cat "$work/term-B.resume.err"; exit 1; }
same "$work/term-A" "$work/term-B"
echo "a run with checkpoints is the run without them (hpp):"
"$cli" run "$scenario" "${sets[@]}" --set run.checkpoint_interval=0.03 --out "$work/term-C" --quiet 2> "$work/term-C.err"
same "$work/term-A" "$work/term-C"

echo "refusals:"
expect_error() {  # expect_error PATTERN command...
  local pattern=$1; shift
  local out rc=0
  out=$("$@" 2>&1) || rc=$?
  [[ $rc -eq 1 ]] && grep -q -- "$pattern" <<< "$out" || { echo "expected exit 1 and '$pattern', got $rc: $out"; exit 1; }
  echo "  $(grep -m1 -- "$pattern" <<< "$out" | cut -c1-160)"
}
expect_error "nothing to resume, it completed" "$cli" resume "$work/dpp-A"
expect_error "no such run folder" "$cli" resume "$work/none"
/usr/bin/python3 -c 'import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])' \
  "$cli" run "$scenario" "${sets[@]}" --set run.checkpoint_interval=0.005 --out "$work/cut" --quiet 2>/dev/null &
pid=$!
for _ in $(seq 1 600); do [[ -s "$work/cut/checkpoint.bin" ]] && break; sleep 0.02; done
kill -KILL "$pid"; wait "$pid" || true
cp -r "$work/cut" "$work/edited"
head -c 1000 "$work/cut/checkpoint.bin" > "$work/cut/checkpoint.bin.short" && mv "$work/cut/checkpoint.bin.short" "$work/cut/checkpoint.bin"
expect_error "checkpoint is damaged" "$cli" resume "$work/cut"
echo "# edited" >> "$work/edited/resolved.ini"
expect_error "resolved.ini was changed after the checkpoint" "$cli" resume "$work/edited"
expect_error "checkpoint_interval" "$cli" check "$scenario" --set run.checkpoint_interval=1e-9
echo "resume ok"
