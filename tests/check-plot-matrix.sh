#!/usr/bin/env bash
# CTest plot_matrix: a tiny scenario matrix (2 Gammas x hpp/drained x 2 replicas of the small test
# layer, 0.002 s each) is run with `liquefy matrix`; tools/plot-matrix must draw a summary figure
# against Gamma (one line per mode) and the compaction curves as non-empty PNG and PDF files, and
# refuse an unknown figure with a message naming it; tools/compare-runs on two cells must label
# them by the key that differs (fluid.plugin), not by their shared title. tools/export-matrix must
# copy the completed cells' summaries and thinned series into a folder plot-matrix draws, and
# refuse a folder it did not write, and name input files so that an exported cell runs from any clone.
# usage: check-plot-matrix.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 src=$(cd "$2" && pwd) work=$3
if ! /usr/bin/python3 -c "import numpy, matplotlib" 2>/dev/null; then
  echo "python3-numpy / python3-matplotlib missing (tools/setup-deps installs them): skipped"
  exit 77
fi
rm -rf "$work" && mkdir -p "$work"
work=$(cd "$work" && pwd)
cat > "$work/tiny.ini" <<EOF
[matrix]
title = plot-matrix test
scenario = $src/tests/data/small-layer.ini
run.duration = 0.002
permeability.plugin = kozeny-carman
permeability.kappa0 = 3e-10
diagnostic.compaction.interval = 0.0001   # 21 rows: export-matrix thins them

[axis.gamma]
driver.gamma = 0.1, 0.25

[axis.mode]
fluid.plugin = hpp, drained

[axis.seed]
replica = true
run.title = r1, r2
EOF
"$cli" matrix "$work/tiny.ini" --out "$work/m" -j 2 > "$work/matrix.log" 2>&1 || { cat "$work/matrix.log"; exit 1; }
[[ -s "$work/m/matrix.json" ]] || { echo "liquefy matrix wrote no matrix.json"; exit 1; }

need() {  # need FILE...: each exists and is not empty
  for f in "$@"; do [[ -s "$f" ]] || { echo "missing or empty: $f"; exit 1; }; done
}

# a summary figure against Gamma, one line per mode, replicas aggregated
"$src/tools/plot-matrix" "$work/m" --y compaction.dphi_rel_end_mean --x gamma --lines mode
need "$work/m/figures/compaction.dphi_rel_end_mean.png" "$work/m/figures/compaction.dphi_rel_end_mean.pdf"
# the compaction curves: panels per mode, lines per Gamma
"$src/tools/plot-matrix" "$work/m" --curves --panels mode --lines gamma --out "$work/curves.png"
need "$work/curves.png" "$work/curves.pdf"
"$src/tools/plot-matrix" "$work/m" --curves
need "$work/m/figures/curves.png" "$work/m/figures/curves.pdf"
# the paper's Fig. 3 layout: one panel per model, Gamma by colour, another axis by line style
"$src/tools/plot-matrix" "$work/m" --curves --panels mode --lines gamma --styles seed --out "$work/styled.png"
need "$work/styled.png"
cmp -s "$work/curves.png" "$work/styled.png" && { echo "--styles changed nothing"; exit 1; }
if "$src/tools/plot-matrix" "$work/m" --curves --lines gamma --styles gamma 2>"$work/err.txt"; then
  echo "plot-matrix accepted --styles on the --lines axis"; exit 1
fi

# reference marks (a paper's values): drawn, so the chart differs from the one without them
"$src/tools/plot-matrix" "$work/m" --curves --panels mode --lines gamma --mark-y -1:"paper: 1 %" --mark-x 0.001 \
  --band-y -0.3,0.3:"paper: not significant" --out "$work/marked.png"
need "$work/marked.png" "$work/marked.pdf"
cmp -s "$work/curves.png" "$work/marked.png" && { echo "--mark-y/--mark-x/--band-y changed nothing in the chart"; exit 1; }
"$src/tools/plot-matrix" "$work/m" --y compaction.dphi_rel_end_mean --x gamma --lines mode --band-x 0.12,0.18:"paper: Gamma_c" \
  --out "$work/marked-fig.png"
need "$work/marked-fig.png"
for bad in "--mark-x abc" "--band-y 0.3,-0.3" "--band-x 0.1" "--mark-y inf"; do
  # shellcheck disable=SC2086  # the option and its value are two words
  if "$src/tools/plot-matrix" "$work/m" --curves $bad --out "$work/bad.png" 2>"$work/err.txt"; then
    echo "plot-matrix accepted $bad"; exit 1
  fi
  grep -q -- "${bad%% *}" "$work/err.txt" || { echo "error for $bad does not name the option:"; cat "$work/err.txt"; exit 1; }
done

# export-matrix: the small results into a folder to commit, thinned; plot-matrix draws it
"$src/tools/export-matrix" "$work/m" "$work/ex" --interval 0.0005 > "$work/export.log"
grep -q "exported 8/8 completed cells" "$work/export.log" || { cat "$work/export.log"; exit 1; }
/usr/bin/python3 - "$work/m" "$work/ex" 0.0005 <<'PYEOF'
import csv, json, os, re, sys
run, ex, step = sys.argv[1], sys.argv[2], float(sys.argv[3])
cells = [c for c in json.load(open(os.path.join(ex, "matrix.json")))["cells"] if c["status"] == "completed"]
assert len(cells) == 8, len(cells)
def resolved(text, d):  # an exported resolved.ini with its relative input paths made absolute again
    out = []
    for line in text.splitlines():
        m = re.match(r"^(\s*[A-Za-z0-9_.]+\s*=\s*)(\S+)(.*)$", line)
        if m and not m.group(2).startswith("/") and os.path.isfile(os.path.join(d, m.group(2))):
            line = m.group(1) + os.path.normpath(os.path.join(os.path.abspath(d), m.group(2))) + m.group(3)
        out.append(line)
    return out
for c in cells:
    a, b = open(os.path.join(run, c["dir"], "summary.json")).read(), open(os.path.join(ex, c["dir"], "summary.json")).read()
    assert a == b, f"{c['dir']}/summary.json differs from the run's"
    a, b = open(os.path.join(run, c["dir"], "resolved.ini")).read(), open(os.path.join(ex, c["dir"], "resolved.ini")).read()
    assert resolved(b, os.path.join(ex, c["dir"])) == a.splitlines(), f"{c['dir']}/resolved.ini names other inputs than the run's"
    full = list(csv.reader(open(os.path.join(run, c["dir"], "compaction.csv"))))
    thin = list(csv.reader(open(os.path.join(ex, c["dir"], "compaction.csv"))))
    assert thin[0] == full[0] and thin[1] == full[1] and thin[-1] == full[-1], "header, first or last row lost"
    assert all(r in full for r in thin), "a thinned row is not one of the run's rows"
    t = [float(r[0]) for r in thin[1:]]
    assert all(b - a >= step * (1 - 2e-3) for a, b in zip(t[:-2], t[1:-1])), f"rows closer than {step} s: {t}"
    assert len(thin) < len(full), f"{len(full)} rows were not thinned"
PYEOF
"$src/tools/plot-matrix" "$work/ex" --curves --panels mode --lines gamma --out "$work/ex-curves.png"
need "$work/ex-curves.png"
"$src/tools/export-matrix" "$work/m" "$work/ex" --interval 0.0005 > /dev/null   # again: updates in place
# a cell matrix.json lists as completed whose folder is being run again: not exported
cp -r "$work/m" "$work/m-rerun"
rerun=$(ls -d "$work/m-rerun/main"/*/ | head -n 1)
/usr/bin/python3 - "$rerun/summary.json" <<'PYEOF'
import json, sys
s = json.load(open(sys.argv[1])); s["status"] = "started"; json.dump(s, open(sys.argv[1], "w"))
PYEOF
"$src/tools/export-matrix" "$work/m-rerun" "$work/ex-rerun" > "$work/export.log" 2>&1
grep -q "exported 7/8 completed cells" "$work/export.log" || { cat "$work/export.log"; exit 1; }
[[ ! -e "$work/ex-rerun/main/$(basename "$rerun")" ]] || { echo "a cell being run again was exported"; exit 1; }
# --merge: a matrix run in parts. m-part ran only the hpp cells (the drained cells' folders are
# gone, as on a fresh machine); merged into a copy of the full export, all 8 cells stay, the
# drained ones as the earlier export had them; without --merge they are removed
cp -r "$work/m" "$work/m-part"
rm -rf "$work/m-part/main/"*modedrained*
"$cli" matrix "$work/tiny.ini" --out "$work/m-part" --gather > "$work/gather.log" 2>&1 || true
grep -q "4/8 cells completed" "$work/gather.log" || { cat "$work/gather.log"; exit 1; }
cp -r "$work/ex" "$work/ex-plain" && cp -r "$work/ex" "$work/ex-merge"
"$src/tools/export-matrix" "$work/m-part" "$work/ex-plain" --interval 0.0005 > "$work/export.log"
grep -q "exported 4/8 completed cells.*removed 4" "$work/export.log" || { cat "$work/export.log"; exit 1; }
# issue 27: a folder the export would remove, holding a file of the user's, is left with an error
# naming the file; a user's file in a cell folder it rewrites stays
cp -r "$work/ex" "$work/ex-user"
drained=$(ls -d "$work/ex-user/main/"*modedrained*/ | head -n 1)
kept=$(ls -d "$work/ex-user/main/"*modehpp*/ | head -n 1)
echo mine > "$drained/notes.md" && echo mine > "$kept/notes.md"
rc=0; "$src/tools/export-matrix" "$work/m-part" "$work/ex-user" --interval 0.0005 > "$work/export.log" 2>&1 || rc=$?
[[ $rc -ne 0 ]] && grep -q "notes.md: not a file this tool exports" "$work/export.log" ||
  { cat "$work/export.log"; echo "export-matrix removed a folder holding a user's file"; exit 1; }
[[ -f "$drained/notes.md" && -f "$kept/notes.md" ]] || { echo "export-matrix deleted a user's file"; exit 1; }
"$src/tools/export-matrix" "$work/m-part" "$work/ex-merge" --interval 0.0005 --merge > "$work/export.log"
grep -q "exported 8/8 completed cells.*4 kept" "$work/export.log" || { cat "$work/export.log"; exit 1; }
/usr/bin/python3 - "$work/ex" "$work/ex-merge" "$work/m-part" <<'PYEOF'
import csv, json, os, sys
full, merged, part = sys.argv[1:]
mj = json.load(open(os.path.join(merged, "matrix.json")))
assert [c["status"] for c in mj["cells"]] == ["completed"] * 8, [c["status"] for c in mj["cells"]]
rows = {r["cell"]: r for r in csv.DictReader(open(os.path.join(merged, "matrix.csv")))}
old = {r["cell"]: r for r in csv.DictReader(open(os.path.join(full, "matrix.csv")))}
new = {r["cell"]: r for r in csv.DictReader(open(os.path.join(part, "matrix.csv")))}
assert len(rows) == 8 and all(r["status"] == "completed" for r in rows.values()), rows.keys()
for c in mj["cells"]:
    n = c["cell"]
    src = old if "modedrained" in n else new  # kept rows from the earlier export, the rest from RUN_DIR
    assert all(rows[n][k] == v for k, v in src[n].items()), f"{n}: matrix.csv row not the expected one"
    for f in ("summary.json", "compaction.csv"):
        assert open(os.path.join(merged, c["dir"], f)).read() == open(os.path.join(full, c["dir"], f)).read(), f"{n}/{f}"
marker = json.load(open(os.path.join(merged, "export.json")))
assert marker["merged"] and len(marker["cells"]) == 8
assert all(e["commit"] for e in marker["cells"]), "a cell without its commit"
assert not os.path.exists(os.path.join(merged, "expectations.csv")), "a merged export kept one folder's expectations"
PYEOF
# a kept cell whose swept keys differ (the matrix changed): refused, naming the cell
/usr/bin/python3 - "$work/ex-merge/matrix.json" <<'PYEOF'
import json, sys
m = json.load(open(sys.argv[1]))
c = next(c for c in m["cells"] if "modedrained" in c["cell"]); c["keys"]["driver.gamma"] = "0.7"
json.dump(m, open(sys.argv[1], "w"))
PYEOF
if "$src/tools/export-matrix" "$work/m-part" "$work/ex-merge" --merge 2>"$work/err.txt"; then
  echo "export-matrix --merge kept a cell whose keys changed"; exit 1
fi
grep -q "modedrained.*swept keys" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }
if "$src/tools/export-matrix" "$work/m-part" "$work/ex-new" --merge 2>"$work/err.txt"; then
  echo "export-matrix --merge into a new folder"; exit 1
fi
grep -q "no earlier export" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }
mkdir -p "$work/foreign" && echo keep > "$work/foreign/notes.txt"
# an export committed in a checkout names its input files relative to the cell's folder: after
# the checkout moves (another clone, another machine), the exported resolved.ini still runs and
# gives the cell's series again
proj="$work/proj"
mkdir -p "$proj/scen" && git init -q "$proj"
cp "$src/tests/data/small-packing.txt" "$proj/scen/" && cp "$src/tests/data/small-packing.txt" "$proj/scen/untracked.txt"
git -C "$proj" add scen/small-packing.txt   # tracked: a clone has it
cat > "$proj/scen/m.ini" <<EOF
[matrix]
title = portable export
scenario = $src/tests/data/small-layer.ini
run.duration = 0.001
initializer.file = small-packing.txt   # relative to this file
solid.threads = 1

[axis.gamma]
driver.gamma = 0.2
EOF
"$cli" matrix "$proj/scen/m.ini" --out "$proj/runs/m" > "$work/portable.log" 2>&1 || { cat "$work/portable.log"; exit 1; }
"$src/tools/export-matrix" "$proj/runs/m" "$proj/docs/ex" --interval 0 > /dev/null
pcell=$(cd "$proj/docs/ex" && ls -d main/*/ | head -n 1)
grep -q "^file = ../../../../scen/small-packing.txt " "$proj/docs/ex/$pcell/resolved.ini" ||
  { grep -n "^file" "$proj/docs/ex/$pcell/resolved.ini"; echo "export-matrix left the packing's absolute path"; exit 1; }
# --merge rewrites a kept cell's absolute path (an export made before this rule) the same way:
# a part run that has not run the cell (pending, its folder gone) keeps DEST's copy
sed -i "s|^file = ../../../../scen/small-packing.txt |file = $proj/scen/small-packing.txt |" "$proj/docs/ex/$pcell/resolved.ini"
cp -r "$proj/runs/m" "$proj/runs/part" && rm -rf "$proj/runs/part/$pcell"
/usr/bin/python3 - "$proj/runs/part/matrix.json" <<'PYEOF'
import json, sys
m = json.load(open(sys.argv[1]))
for c in m["cells"]:
    c["status"] = "pending"
json.dump(m, open(sys.argv[1], "w"))
PYEOF
"$src/tools/export-matrix" "$proj/runs/part" "$proj/docs/ex" --interval 0 --merge > "$work/portable.log" 2>&1
grep -q "1 kept from the earlier export" "$work/portable.log" || { cat "$work/portable.log"; echo "the cell was not kept"; exit 1; }
grep -q "^file = ../../../../scen/small-packing.txt " "$proj/docs/ex/$pcell/resolved.ini" ||
  { grep -n "^file" "$proj/docs/ex/$pcell/resolved.ini"; echo "export-matrix --merge left a kept cell's absolute path"; exit 1; }
# a file git does not track (a clone would not have it) stays absolute, and the export says so
"$cli" matrix "$proj/scen/m.ini" --out "$proj/runs/u" --set initializer.file="$proj/scen/untracked.txt" > "$work/portable.log" 2>&1 ||
  { cat "$work/portable.log"; exit 1; }
"$src/tools/export-matrix" "$proj/runs/u" "$proj/docs/ex-u" --interval 0 > "$work/portable.log" 2>&1
grep -q "^file = $proj/scen/untracked.txt " "$proj/docs/ex-u/$pcell/resolved.ini" ||
  { grep -n "^file" "$proj/docs/ex-u/$pcell/resolved.ini"; echo "an untracked input was rewritten"; exit 1; }
grep -q "1 input path(s) left absolute in resolved.ini (not a file git tracks" "$work/portable.log" ||
  { cat "$work/portable.log"; echo "the export did not say it left a path absolute"; exit 1; }
mv "$proj" "$work/proj-moved"
"$cli" run "$work/proj-moved/docs/ex/$pcell/resolved.ini" --out "$work/proj-rerun" --quiet > "$work/portable.log" 2>&1 ||
  { cat "$work/portable.log"; echo "the exported resolved.ini does not run after its checkout moved"; exit 1; }
cmp "$work/proj-rerun/compaction.csv" "$work/proj-moved/docs/ex/$pcell/compaction.csv" ||
  { echo "the exported resolved.ini, run again, gave another series"; exit 1; }

if "$src/tools/export-matrix" "$work/m" "$work/foreign" 2>"$work/err.txt"; then
  echo "export-matrix wrote into a folder it did not make"; exit 1
fi
grep -q "export.json" "$work/err.txt" && [[ "$(cat "$work/foreign/notes.txt")" == keep ]] || { cat "$work/err.txt"; exit 1; }
if "$src/tools/export-matrix" "$work/m" "$work/ex" --interval -1 2>"$work/err.txt"; then
  echo "export-matrix accepted --interval -1"; exit 1
fi
grep -q -- "--interval" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }

# an unknown figure: refused, naming it (and a close name)
if "$src/tools/plot-matrix" "$work/m" --y compaction.dphi_rel_end_meen --x gamma 2>"$work/err.txt"; then
  echo "plot-matrix accepted an unknown figure"; exit 1
fi
grep -q "compaction.dphi_rel_end_meen" "$work/err.txt" || { echo "error does not name the figure:"; cat "$work/err.txt"; exit 1; }
grep -q "compaction.dphi_rel_end_mean" "$work/err.txt" || { echo "error lists no close name:"; cat "$work/err.txt"; exit 1; }
# an unknown axis likewise
if "$src/tools/plot-matrix" "$work/m" --y compaction.dphi_rel_end_mean --x gama 2>"$work/err.txt"; then
  echo "plot-matrix accepted an unknown axis"; exit 1
fi
grep -q "gama" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }

# compare-runs on two cells that differ only in the fluid model: labelled by fluid.plugin
mapfile -t pair < <(/usr/bin/python3 - "$work/m" <<'EOF'
import json, os, sys
cells = json.load(open(os.path.join(sys.argv[1], "matrix.json")))["cells"]
pick = lambda mode: next(c for c in cells if c["status"] == "completed" and c["values"]["mode"] == mode
                         and c["values"]["seed"] == "r1" and abs(c["values"]["gamma"] - 0.25) < 1e-12)
for mode in ("hpp", "drained"):
    print(os.path.join(sys.argv[1], pick(mode)["dir"]))
EOF
)
[[ ${#pair[@]} -eq 2 ]] || { echo "could not pick two cells from matrix.json"; exit 1; }
mapfile -t labels < <("$src/tools/compare-runs" --print-labels "${pair[@]}")
[[ ${#labels[@]} -eq 2 ]] || { echo "compare-runs printed ${#labels[@]} labels, expected 2"; exit 1; }
[[ "${labels[0]}" != "${labels[1]}" ]] || { echo "compare-runs labels collide: ${labels[0]}"; exit 1; }
for l in "${labels[@]}"; do
  [[ "$l" == *fluid.plugin=* ]] || { echo "label does not name the differing key: $l"; exit 1; }
done
"$src/tools/compare-runs" "${pair[@]}" --out "$work/compare.png"
need "$work/compare.png" "$work/compare.pdf"
echo "plot-matrix: figures drawn; compare-runs labels: ${labels[0]} | ${labels[1]}"
