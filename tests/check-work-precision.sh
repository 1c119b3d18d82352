#!/usr/bin/env bash
# CTest work_precision: a tiny one-knob-at-a-time matrix on the small test layer (drained, a
# reference and two knobs, two replicas of the reference: the shaking amplitude perturbed in
# its tenth digit, which the chaotic DEM turns into a different sample within 0.02 s), 0.02 s
# each, then tools/work-precision: its table must hold every variant with a finite error
# against the reference and the reference's spread, the chart must exist, and an unknown knob
# axis or reference value is refused naming it.
# usage: check-work-precision.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$(cd "$2" && pwd) work=$3
if ! /usr/bin/python3 -c "import numpy, matplotlib" 2>/dev/null; then
  echo "python3-numpy / python3-matplotlib missing (tools/setup-deps installs them): skipped"
  exit 77
fi
rm -rf "$work" && mkdir -p "$work"
work=$(cd "$work" && pwd)
cat > "$work/wp.ini" <<MATRIX
[matrix]
title = work-precision test
scenario = $src/tests/data/small-layer.ini
name = {knob}-s{seed}
run.duration = 0.02
fluid.plugin = drained
permeability.plugin = kozeny-carman
permeability.kappa0 = 3e-10
diagnostic.compaction.interval = 0.0005
where = knob == "ref" or seed == 0.000431

[axis.knob]
labels = ref, dt0.2, every40
run.title = ref; dt0.2; every40
run.dt_factor = 0.1, 0.2, 0.1
fluid.every = 10, 10, 40

[axis.seed]
replica = true
driver.amplitude = 0.000431, 0.0004310000001
MATRIX
"$cli" matrix "$work/wp.ini" --out "$work/m" -j 2 > "$work/matrix.log" 2>&1 || { cat "$work/matrix.log"; exit 1; }
tool="$src/tools/work-precision"
/usr/bin/python3 "$tool" "$work/m" --rate-window 0.002,0.02 --times 0.01,0.02 --average 0.05 > "$work/wp.log" 2>&1 ||
  { cat "$work/wp.log"; exit 1; }
out="$work/m/work-precision"
for f in "$out/work-precision.csv" "$out/summary.md" "$out/figures/work-precision.png" \
         "$out/figures/work-precision.pdf"; do
  [[ -s "$f" ]] || { echo "missing or empty: $f"; cat "$work/wp.log"; exit 1; }
done
/usr/bin/python3 - "$out/work-precision.csv" <<'PY'
import csv, math, sys
rows = {r["variant"]: r for r in csv.DictReader(open(sys.argv[1]))}
assert set(rows) == {"ref", "dt0.2", "every40"}, rows.keys()
assert rows["ref"]["replicas"] == "2", rows["ref"]
for v in ("dt0.2", "every40"):
    e = float(rows[v]["err_rate"])
    assert math.isfinite(e) and e >= 0, (v, e)
    assert float(rows[v]["speedup"]) > 0
s = float(rows["ref"]["spread_rate"])
assert math.isfinite(s) and s > 0, s  # the perturbed replica differs: a spread, not 0
# half the steps: the wall time falls (measured 1.9x on these 0.02 s runs; 1.2x allows for load)
assert float(rows["dt0.2"]["speedup"]) > 1.2, rows["dt0.2"]["speedup"]
print("work-precision table ok:", {v: (rows[v]["err_rate"], rows[v]["speedup"]) for v in rows})
PY
if /usr/bin/python3 "$tool" "$work/m" --knob nope > "$work/bad.log" 2>&1; then
  echo "an unknown --knob was accepted"; exit 1
fi
grep -q "knob nope: not an axis of the main stage" "$work/bad.log" || { cat "$work/bad.log"; exit 1; }
if /usr/bin/python3 "$tool" "$work/m" --reference base > "$work/bad2.log" 2>&1; then
  echo "an unknown --reference was accepted"; exit 1
fi
grep -q "reference base: not a value of axis knob" "$work/bad2.log" || { cat "$work/bad2.log"; exit 1; }
echo "work-precision ok"
