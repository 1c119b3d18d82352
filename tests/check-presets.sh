#!/usr/bin/env bash
# CTest presets: every shipped preset (scenarios/presets/*.ini) applies to the paper's DPP case it
# was measured on without a warning, lists the keys it sets, and warns, naming the bound and the
# value, on a scene outside its measured region (Gamma = 0.1); the commands in its header run.
# The presets were measured on the plain deposit (scenarios/data/paper-packing.txt), not on the
# paper scenarios' packing since issue 13: the checks name it.
# usage: check-presets.sh LIQUEFY_CLI SOURCE_DIR
set -euo pipefail
cli=$1 src=$(cd "$2" && pwd)
cd "$src"
plain=initializer.file=scenarios/data/paper-packing.txt
n=0
for p in scenarios/presets/*.ini; do
  out=$("$cli" check scenarios/paper-dpp-gamma0.25.ini --set run.preset="$p" --set "$plain" 2>&1) ||
    { echo "$out"; echo "check refused $p"; exit 1; }
  grep -q "^preset          $p: " <<<"$out" || { echo "$out"; echo "$p: no preset line"; exit 1; }
  grep -q "^  sets          " <<<"$out" || { echo "$out"; echo "$p: sets nothing"; exit 1; }
  if grep -q "^  warning       preset" <<<"$out"; then echo "$out"; echo "$p warns on the case it was measured on"; exit 1; fi
  grep -q "MEASURED" "$p" && { echo "$p: a placeholder left"; exit 1; }
  out=$("$cli" check scenarios/paper-dpp-gamma0.1.ini --set run.preset="$p" --set "$plain" 2>&1) ||
    { echo "$out"; echo "check refused $p on Gamma = 0.1"; exit 1; }
  grep -q "warning       preset $(basename "$p") was measured for driver.gamma = 0.25 .. 0.25.*this scenario has 0.1" <<<"$out" ||
    { echo "$out"; echo "$p: no warning outside its region"; exit 1; }
  n=$((n + 1))
done
[[ $n -ge 1 ]] || { echo "no presets found"; exit 1; }
# On the paper scenarios' own packing (denser, less permeable) `faster` couples past the grains'
# Darcy relaxation time: check refuses it, as docs/speed-accuracy.md says.
if out=$("$cli" check scenarios/paper-dpp-gamma0.25.ini --set run.preset=scenarios/presets/paper-dpp-faster.ini 2>&1); then
  echo "$out"; echo "paper-dpp-faster.ini must be refused on the default packing"; exit 1
fi
grep -q "exceeds the grains' Darcy relaxation time" <<<"$out" || { echo "$out"; echo "faster refused for another reason"; exit 1; }
echo "$n presets ok"
