#!/usr/bin/env bash
# The SDK end to end: `cmake --install` the build into a fresh prefix, build
# examples/out-of-tree-plugin against it with find_package(liquefy) (outside the project's
# tree), run its own tests (liquefy verify on both laws, their closed forms, a scenario), and
# check that the installed CLI shows and records the user's libraries like built-ins.
#   check-sdk.sh BUILD_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
build=$1 src=$2 work=$3
rm -rf "$work"
mkdir -p "$work"
prefix=$work/prefix
cmake --install "$build" --prefix "$prefix" >/dev/null
cp -r "$src/examples/out-of-tree-plugin" "$work/laws"   # a user's folder, not the project's
cmake -S "$work/laws" -B "$work/laws/build" -DCMAKE_PREFIX_PATH="$prefix" >/dev/null
cmake --build "$work/laws/build" -j2 >/dev/null
ctest --test-dir "$work/laws/build" --output-on-failure
cli=$prefix/bin/liquefy
plugins=$work/laws/build/liquefy-plugins

fail() { echo "FAIL: $*"; exit 1; }
out=$("$cli" plugins --plugin-path "$plugins")
grep -q "^hooke-restitution  *contact  *$plugins/liquefy-hooke-restitution.so" <<<"$out" || fail "plugins does not list the user's contact law: $out"
grep -q "^power-law-permeability  *permeability" <<<"$out" || fail "plugins does not list the user's permeability law"
grep -q "^dpp " <<<"$out" || fail "the installed built-ins are missing"
LIQUEFY_PLUGIN_PATH=$plugins "$cli" describe power-law-permeability | grep -q "kappa0 .*= 6.1e-11 \[m^2\]" \
  || fail "describe (through LIQUEFY_PLUGIN_PATH) does not show the options"

# Nothing is loaded by accident: without the path, the scenario names the missing plugin.
if (cd "$plugins" && "$cli" check "$work/laws/scenario.ini" >"$work/no-path.txt" 2>&1); then
  fail "a plugin in the working directory was loaded without --plugin-path"
fi
grep -q "unknown plugin 'hooke-restitution'" "$work/no-path.txt" || fail "no clear error: $(cat "$work/no-path.txt")"

# The run folder records which library served each role, with its SHA-256.
summary=$work/laws/build/run/summary.json
/usr/bin/python3 - "$summary" "$plugins" "$prefix" <<'PY'
import hashlib, json, sys
s = json.load(open(sys.argv[1]))
libs = s["libraries"]
want = {"contact": sys.argv[2] + "/liquefy-hooke-restitution.so",
        "permeability": sys.argv[2] + "/liquefy-power-law-permeability.so",
        "fluid": sys.argv[3] + "/lib/liquefy/plugins/liquefy-dpp.so"}
for sec, path in want.items():
    assert libs[sec]["path"] == path, (sec, libs[sec]["path"], path)
    digest = hashlib.sha256(open(path, "rb").read()).hexdigest()
    assert libs[sec]["sha256"] == digest, (sec, libs[sec]["sha256"], digest)
assert s["status"] == "completed", s["status"]
assert s["liquefy"]["plugin_abi"] >= 6
print("summary records", len(libs), "libraries with their SHA-256; status", s["status"])
PY
echo "SDK: install, out-of-tree build, verify, closed forms, run: ok"
