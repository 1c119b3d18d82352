#!/usr/bin/env bash
# CTest presets: every shipped preset (scenarios/presets/*.ini) applies to the paper's DPP case it
# was measured on, on the paper scenarios' own packing (issue 28 re-measured them there) and on
# the plain deposit of their first measurement, without a warning; lists the keys it sets; and
# warns, naming the bound and the value, on a scene outside its measured region (Gamma = 0.1).
# Where no coupling interval can meet the grains' Darcy relaxation time (faster at kappa0 =
# 3.1e-12 m^2) check refuses the scene.
# usage: check-presets.sh LIQUEFY_CLI SOURCE_DIR
set -euo pipefail
cli=$1 src=$(cd "$2" && pwd)
cd "$src"
plain=initializer.file=scenarios/data/paper-packing.txt
n=0
for p in scenarios/presets/*.ini; do
  for packing in "" "$plain"; do
    out=$("$cli" check scenarios/paper-dpp-gamma0.25.ini --set run.preset="$p" ${packing:+--set "$packing"} 2>&1) ||
      { echo "$out"; echo "check refused $p ${packing:-on the scenarios own packing}"; exit 1; }
    if grep -q "^  warning       preset" <<<"$out"; then echo "$out"; echo "$p warns on the case it was measured on"; exit 1; fi
  done
  grep -q "^preset          $p: " <<<"$out" || { echo "$out"; echo "$p: no preset line"; exit 1; }
  grep -q "^  sets          " <<<"$out" || { echo "$out"; echo "$p: sets nothing"; exit 1; }
  if grep -q "^  warning       preset" <<<"$out"; then echo "$out"; echo "$p warns on the case it was measured on"; exit 1; fi
  grep -q "MEASURED" "$p" && { echo "$p: a placeholder left"; exit 1; }
  out=$("$cli" check scenarios/paper-dpp-gamma0.1.ini --set run.preset="$p" --set "$plain" 2>&1) ||
    { echo "$out"; echo "check refused $p on Gamma = 0.1"; exit 1; }
  grep -q "warning       preset $(basename "$p") was measured for driver.gamma = .*this scenario has 0.1" <<<"$out" ||
    { echo "$out"; echo "$p: no warning outside its region"; exit 1; }
  n=$((n + 1))
done
[[ $n -ge 1 ]] || { echo "no presets found"; exit 1; }
# At kappa0 = 3.1e-12 m^2 the grains' Darcy relaxation time (5.2 us) is shorter than one of
# faster's steps (5.3 us): check refuses it, whatever the coupling interval.
if out=$("$cli" check scenarios/paper-dpp-gamma0.25.ini --set run.preset=scenarios/presets/paper-dpp-faster.ini \
           --set permeability.kappa0=3.1e-12 2>&1); then
  echo "$out"; echo "paper-dpp-faster.ini must be refused at kappa0 = 3.1e-12"; exit 1
fi
grep -q "even one solid step is longer" <<<"$out" || { echo "$out"; echo "faster refused for another reason"; exit 1; }
echo "$n presets ok"
