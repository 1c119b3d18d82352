#!/usr/bin/env bash
# CTest run_folder_safety (issue 27): nothing lost, nothing written outside the run folder.
#   --force replaces a run folder (its .liquefy-run marker) and nothing else: a regular file, a
#   user's folder, a home-like tree, a symlink to a folder and a symlink to a run folder are each
#   refused, named, and left byte for byte as they were; a matrix refuses a cell folder that is
#   not a run's.
#   Output names stay inside the run folder: [diagnostic.../../x], [diagnostic.a/b], a snapshots
#   folder of '../..', an absolute one, a save_packing path; a snapshots folder replaced by a
#   symlink that leads out before a resume. Each refused naming the key, nothing written outside.
#   Titles with newline, CR, '#', ';', '=', quotes, a backslash and unicode round-trip through
#   resolved.ini, a SIGTERM and `liquefy resume`; the resumed run completes with the title as given.
#   A set-up failure after the folder exists leaves a summary whose status names it.
# usage: check-safety.sh LIQUEFY_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$(realpath "$1") src=$(cd "$2" && pwd) work=$3
rm -rf "$work" && mkdir -p "$work/sandbox"
work=$(cd "$work" && pwd)
box=$work/sandbox
small="$src/tests/data/small-layer.ini"
short=(--set run.duration=0.0002 --quiet)
fail() { echo "FAIL: $*"; exit 1; }
listing() { (cd "$work" && find . -path ./sandbox/runs -prune -o -print0 | sort -z | xargs -0 ls -ld --time-style=+%s.%N | sed 's/^[^ ]* *[0-9]* //'); }
refused() {  # refused WHAT PATTERN CMD...: CMD exits 1 naming PATTERN
  local what=$1 pat=$2; shift 2
  local rc=0 out
  out=$("$@" 2>&1) || rc=$?
  [[ $rc -eq 1 ]] || { echo "$out"; fail "$what: exit $rc, expected 1"; }
  grep -qF -- "$pat" <<<"$out" || { echo "$out"; fail "$what: the message does not say '$pat'"; }
  echo "  refused: $what"
}

cd "$box"
# ---- --force --------------------------------------------------------------------------------
echo "keep me" > afile.txt
mkdir -p userdir/sub && echo '\documentclass{article}' > userdir/thesis.tex && echo 1,2 > userdir/sub/data.csv
mkdir -p home/.config home/Documents && echo 'export X=1' > home/.bashrc && echo notes > home/Documents/n.txt
"$cli" run "$small" "${short[@]}" --out oldrun
[[ -f oldrun/.liquefy-run ]] || fail "a run folder without its marker"
ln -s userdir link-to-user
ln -s oldrun link-to-run
before=$(listing)
refused "--force on a regular file" "afile.txt is not a folder" "$cli" run "$small" "${short[@]}" --out afile.txt --force
refused "--force on a user's folder" "userdir holds no .liquefy-run marker" "$cli" run "$small" "${short[@]}" --out userdir --force
refused "--force on a home-like tree" "home holds no .liquefy-run marker" "$cli" run "$small" "${short[@]}" --out home --force
refused "--force on a symlink to a folder" "link-to-user is a symlink" "$cli" run "$small" "${short[@]}" --out link-to-user --force
refused "--force on a symlink to a run folder" "link-to-run is a symlink" "$cli" run "$small" "${short[@]}" --out link-to-run --force
refused "no --force on a run folder" "exists; pass --force" "$cli" run "$small" "${short[@]}" --out oldrun
[[ "$(listing)" == "$before" ]] || { diff <(echo "$before") <(listing); fail "a refused --force changed something"; }
"$cli" run "$small" --set run.duration=0.0004 --quiet --out oldrun --force
grep -q '"simulated_s": 0.0004' oldrun/summary.json || fail "--force did not replace the run folder"
ls -d oldrun.replaced-* 2>/dev/null && fail "the replaced run was left aside"
echo "  replaced: a run folder"
# a matrix never removes a cell folder that is not a run's
cat > m.ini <<EOF
[matrix]
title = safety
scenario = $small
run.duration = 0.0002
[axis.a]
driver.gamma = 0.2
EOF
"$cli" matrix m.ini --out mat --quiet > mat.log 2>&1 || { cat mat.log; fail "the safety matrix did not run"; }
cell=$(ls -d mat/main/*/ | head -1)
[[ -f "$cell/.liquefy-run" ]] || fail "a matrix cell folder without the run marker"
# the cell folder becomes the user's (no marker, a file of theirs), and the cell goes stale
rm -rf "$cell" && mkdir -p "$cell" && echo mine > "$cell/mine.txt"
sed -i 's/^run.duration = 0.0002/run.duration = 0.0003/' m.ini
rc=0; "$cli" matrix m.ini --out mat --quiet > mat.log 2>&1 || rc=$?
grep -qF "holds no .liquefy-run marker" mat.log || { cat mat.log; fail "a matrix replaced a cell folder of the user's"; }
[[ "$(cat "$cell/mine.txt")" == mine ]] || fail "a matrix removed the user's file in a cell folder"
echo "  refused: a matrix cell folder of the user's"

# ---- outputs inside the run folder ----------------------------------------------------------
printf 'extends = %s\n[diagnostic.../../x]\nplugin = compaction\n' "$small" > dotdot.ini
printf 'extends = %s\n[diagnostic.a/b]\nplugin = compaction\n' "$small" > slash.ini
before=$(listing)
refused "[diagnostic.../../x]" "[diagnostic.../../x]: the name '../../x'" "$cli" run dotdot.ini "${short[@]}" --out r1
refused "[diagnostic.a/b]" "the name 'a/b' holds a character" "$cli" check slash.ini
refused "snapshots folder ../../x" "[diagnostic.snapshots] folder = ../../x" \
  "$cli" run "$small" "${short[@]}" --set diagnostic.snapshots.plugin=snapshots --set diagnostic.snapshots.folder=../../x --out r2
refused "snapshots folder /tmp/..." "an absolute path" \
  "$cli" run "$small" "${short[@]}" --set diagnostic.snapshots.plugin=snapshots --set "diagnostic.snapshots.folder=$work/abs" --out r3
refused "save_packing absolute" "[run] save_packing = $work/p.txt" "$cli" run "$small" "${short[@]}" --set "run.save_packing=$work/p.txt" --out r4
refused "save_packing ../p.txt" "save_packing = ../p.txt" "$cli" check "$small" --set run.save_packing=../p.txt
[[ "$(listing)" == "$before" ]] || { diff <(echo "$before") <(listing); fail "a refused output path wrote something"; }
ls r1 r2 r3 r4 2>/dev/null && fail "a refused scenario left a run folder"
# a symlink put in place of the snapshots folder before a resume is refused (it leads out)
start_bg() {  # start_bg OUT ARGS...
  local out=$1; shift
  /usr/bin/python3 -c 'import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])' \
    "$cli" "$@" --out "$out" --quiet 2>> "$out.err" &
  pid=$!
}
stop_after_checkpoint() {  # SIGTERM once $1 holds a checkpoint and the process is past it
  for _ in $(seq 1 3000); do [[ -s "$1/checkpoint.bin" ]] && break; sleep 0.01; done
  [[ -s "$1/checkpoint.bin" ]] || { cat "$1.err"; fail "no checkpoint written in $1"; }
  kill -TERM "$pid"; wait "$pid" || true
}
snap=(--set diagnostic.snapshots.plugin=snapshots --set diagnostic.snapshots.interval=0.002 --set run.checkpoint_interval=0.002)
start_bg sym run "$small" --set run.duration=2 "${snap[@]}"
stop_after_checkpoint sym
mkdir -p "$work/outside" && rm -rf sym/snapshots && ln -s "$work/outside" sym/snapshots
refused "a snapshots folder that became a symlink out" "outside the run folder" "$cli" resume sym --quiet
[[ -z "$(ls -A "$work/outside")" ]] || fail "a resume wrote through a symlink out of the run folder"

# ---- titles round-trip through resolved.ini, SIGTERM and resume ---------------------------------
title=$'line one\nline two\r# not a comment; a=b "quoted" \'single\' back\\slash é ✓ [run]\nduration = 9'
start_bg t1 run "$small" --set run.duration=0.01 --set run.checkpoint_interval=0.0005 --set "run.title=$title"
stop_after_checkpoint t1
grep -q '^duration = 9' t1/resolved.ini && fail "a title's newline became a scenario line in resolved.ini"
"$cli" check t1/resolved.ini --calibrate 0 > /dev/null 2>&1 || fail "resolved.ini of a run with a special title does not check"
grep -q '"status": "interrupted' t1/summary.json || fail "t1 was not interrupted: $(head -c 300 t1/summary.json)"
# resume to the end (0.01 s: seconds here, a minute under the sanitizers)
"$cli" resume t1 --quiet > t1.resume.log 2>&1 || { cat t1.resume.log; fail "the resume of a run with a special title failed"; }
/usr/bin/python3 - "$box/t1/summary.json" "$title" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
assert s["title"] == sys.argv[2], (s["title"], sys.argv[2])
assert s["status"] == "completed", s["status"]
assert s["performance"]["resumes"] >= 1, s["performance"]
print("  title round-trips through resolved.ini, SIGTERM and resume:", repr(s["title"][:40]), "...;", s["status"][:30])
PY

# ---- a set-up failure after the folder exists leaves a status --------------------------------
# (a bed the initializer deposits first: the fluid's set-up on it is checked when the run starts)
rc=0
"$cli" run "$src/scenarios/prepare-paper-packing.ini" --set initializer.count=20 --set initializer.width=0.1 \
  --set initializer.deposit_time=0.01 --set initializer.settle_time=0 --set initializer.shake_time=0 \
  --set initializer.relax_time=0 --set run.duration=0.001 --set run.save_packing= --set fluid.level=-10 \
  --out setup --quiet > setup.log 2>&1 || rc=$?
[[ $rc -eq 1 ]] || { cat setup.log; fail "a failing set-up exited $rc"; }
grep -q '"status": "failed before the first step: \[fluid\] hpp: level = -10' setup/summary.json ||
  { cat setup/summary.json; fail "a set-up failure after the folder exists left no status naming it"; }
grep -q 'the run failed before its first step: \[fluid\] hpp: level' setup/log.txt || fail "the log does not say what failed"
echo "  a set-up failure's folder: summary and log say what failed"
echo "run folder safety ok"
