#!/usr/bin/env bash
# CTest independence_tool: tools/independence on a synthetic independence matrix (5 replicas,
# a reference, a knob that moves the figure by 4 spreads and one that does not), then on the
# committed export of the narrow matrix (docs/data/independence-narrow) when it is there.
# usage: check-independence.sh SOURCE_DIR SCRATCH
set -euo pipefail
src=$(cd "$1" && pwd) tmp=$2
rm -rf "$tmp" && mkdir -p "$tmp/m"
/usr/bin/python3 - "$tmp/m" <<'PY'
import csv, json, sys, random
d = sys.argv[1]
random.seed(3)
labels = ["default", "moves", "stays"]
packs = [f"p{i}.txt" for i in range(5)]
base = {p: 1.0 + 0.1 * (i - 2) for i, p in enumerate(packs)}  # spread (s.d.) 0.158
cells, rows = [], []
for k in labels:
    for p in packs:
        v = base[p] + (0.6 if k == "moves" else 0.02 if k == "stays" else 0.0)
        name = f"{k}-{p[:-4]}"
        cells.append({"cell": name, "stage": "main", "status": "completed"})
        rows.append({"stage": "main", "cell": name, "status": "completed", "pack": "../data/" + p,
                     "knob": "bed", "compaction.rates.sublayer.ratio_self": v,
                     "front.measured.crossing_time_s": -1})
json.dump({"title": "synthetic", "axes": [{"name": "pack", "labels": packs, "replica": True},
                                           {"name": "knob", "labels": labels, "replica": False}],
           "cells": cells}, open(d + "/matrix.json", "w"))
with open(d + "/matrix.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
PY
out=$("$src/tools/independence" "$tmp/m" --figure compaction.rates.sublayer.ratio_self=rate \
      --figure front.measured.crossing_time_s=crossing --out "$tmp/chart.png" --table "$tmp/t.md")
echo "$out"
grep -Eq "^\| rate \| moves \| 5 \| 1.6 \| 0.158 \| \+0.6 ± [0-9e.-]+ \| MOVES \|$" <<<"$out" || { echo "no MOVES row for the moving knob"; exit 1; }
grep -Eq "^\| rate \| stays \| 5 \| 1.02 \| 0.158 \| \+0.02 ± [0-9e.-]+ \| within \|$" <<<"$out" || { echo "no within row"; exit 1; }
grep -q "| crossing | default | 0 | | | | no value |" <<<"$out" || { echo "a crossing time of -1 (none) must not count"; exit 1; }
grep -q "more than the replica spread: rate: moves$" <<<"$out" || { echo "wrong summary line"; exit 1; }
[[ -s "$tmp/chart.png" && -s "$tmp/t.md" ]] || { echo "no chart or table written"; exit 1; }
# errors name the cause
if "$src/tools/independence" "$tmp/none" 2>"$tmp/err"; then echo "a missing folder must fail"; exit 1; fi
grep -q "matrix.csv: no such file" "$tmp/err" || { cat "$tmp/err"; exit 1; }
if "$src/tools/independence" "$tmp/m" --knob nope 2>"$tmp/err"; then echo "an unknown axis must fail"; exit 1; fi
grep -q "no axis 'nope'" "$tmp/err" || { cat "$tmp/err"; exit 1; }
# the committed export, when present
exp="$src/docs/data/independence-narrow"
if [[ -f "$exp/matrix.csv" ]]; then
  out=$("$src/tools/independence" "$exp" --out "$tmp/narrow.png")
  grep -q "^| sublayer rate / Eq. 21 | default |" <<<"$out" || { echo "$out"; echo "the committed export does not read"; exit 1; }
fi
echo "independence tool: ok"
