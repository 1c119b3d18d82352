#!/usr/bin/env bash
# CTest full_disk: a run whose disk fills up part way (a 320 KiB tmpfs) stops with a message
# naming the file and the cause, keeps a summary.json whose status says so (its space was set
# aside before the first output), and CSVs cut back to their last whole row; a disk too small
# for that reserve is refused before the run folder is made (no folder without a status). Needs root (it
# mounts tmpfs on this machine only): skipped otherwise.
# usage: check-full-disk.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$(cd "$2" && pwd) work=$3
rm -rf "$work" && mkdir -p "$work/disk"
work=$(cd "$work" && pwd)
if [[ $(id -u) -ne 0 ]] || ! mount -t tmpfs -o size=320k tmpfs "$work/disk" 2>/dev/null; then
  echo "needs root and tmpfs mounts: skipped"; exit 77
fi
trap 'umount "$work/disk" 2>/dev/null || true' EXIT
rc=0
"$cli" run "$src/tests/data/small-layer.ini" --set run.duration=5 --set diagnostic.compaction.interval=2e-6 --out "$work/disk/run" --quiet \
  > "$work/full.log" 2>&1 || rc=$?
[[ $rc -ne 0 ]] || { cat "$work/full.log"; echo "a run on a full disk reported success"; exit 1; }
grep -q "cannot write $work/disk/run/compaction.csv (disk full" "$work/full.log" || { cat "$work/full.log"; exit 1; }
/usr/bin/python3 - "$work/disk/run" <<'PY'
import csv, glob, json, sys
d = sys.argv[1]
s = json.load(open(d + "/summary.json"))
assert s["status"].startswith("failed at t = ") and "disk full" in s["status"], s["status"]
for f in glob.glob(d + "/*.csv"):
    rows = list(csv.reader(open(f)))
    assert len({len(r) for r in rows}) == 1, (f, {len(r) for r in rows})
    assert open(f).read().endswith("\n"), f
assert not glob.glob(d + "/*.tmp*"), glob.glob(d + "/*.tmp*")
print("full disk: summary", s["status"][:60], "...; CSVs whole")
PY
umount "$work/disk"
mount -t tmpfs -o size=100k tmpfs "$work/disk"
rc=0
"$cli" run "$src/tests/data/small-layer.ini" --set run.duration=5 --out "$work/disk/run" --quiet \
  > "$work/small.log" 2>&1 || rc=$?
[[ $rc -ne 0 ]] || { cat "$work/small.log"; echo "a run on a disk without room for its summary started"; exit 1; }
grep -q "cannot start a run in $work/disk/run: .* KiB free on its disk, less than the 272 KiB a run sets aside first" "$work/small.log" ||
  { cat "$work/small.log"; exit 1; }
# refused before the folder is made: nothing there, no folder without a status
[[ ! -e "$work/disk/run" ]] || { ls -la "$work/disk/run"; echo "a run refused for room left its folder"; exit 1; }
echo "full disk ok"
