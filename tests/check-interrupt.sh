#!/usr/bin/env bash
# CTest run_interrupt: SIGTERM and SIGINT stop a run between two steps; the summary is written
# with "status": "interrupted at t = ... by SIGTERM|SIGINT", every CSV holds its header and whole
# rows, the log says so, and the process still ends by that signal (exit 128 + signal number in
# a shell), so a batch system or the matrix runner sees what it sent.
# usage: check-interrupt.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$(cd "$2" && pwd) work=$3
rm -rf "$work" && mkdir -p "$work"
for sig in TERM INT; do
  out="$work/$sig"
  # started from Python: a shell's background job would inherit SIGINT as ignored (which the run
  # respects, as nohup'ed runs respect SIGHUP)
  /usr/bin/python3 -c 'import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])' "$cli" run \
    "$src/tests/data/small-layer.ini" --set run.duration=100 --out "$out" --quiet 2> "$work/$sig.err" &
  pid=$!
  # wait until the run is stepping (its first CSV rows exist), then signal it
  for _ in $(seq 1 200); do
    [[ -s "$out/compaction.csv" ]] && [[ $(wc -l < "$out/compaction.csv") -ge 3 ]] && break
    sleep 0.05
  done
  kill -"$sig" "$pid"
  rc=0
  wait "$pid" || rc=$?
  want=$((128 + $(kill -l "$sig")))
  [[ $rc -eq $want ]] || { cat "$work/$sig.err"; echo "SIG$sig: exit $rc, expected $want (ended by the signal)"; exit 1; }
  grep -q "\"status\": \"interrupted at t = .* by SIG$sig\"" "$out/summary.json" ||
    { cat "$out/summary.json"; echo "SIG$sig: the summary is not marked interrupted"; exit 1; }
  grep -q "interrupted at t = .* by SIG$sig: outputs in" "$out/log.txt" || { echo "SIG$sig: the log does not say so"; exit 1; }
  /usr/bin/python3 - "$out" <<'PY'
import csv, glob, json, sys
d = sys.argv[1]
s = json.load(open(d + "/summary.json"))
assert 0 < s["run"]["simulated_s"] < 100, s["run"]
for f in glob.glob(d + "/*.csv"):
    rows = list(csv.reader(open(f)))
    assert rows and rows[0][0] == "t", (f, rows[:1])
    widths = {len(r) for r in rows}
    assert len(widths) == 1, (f, widths)  # whole rows only
    assert open(f).read().endswith("\n"), f
print(d, "ok:", s["status"])
PY
done
echo "interrupt ok"
