#!/usr/bin/python3
"""A scenario fuzzer (issue 12): mutates one key of a base scenario at a time with the kinds of
bad values a hostile user gives, runs `liquefy check` on each, and fails on any outcome that is
not "valid" or "a clear error": a crash or signal, an internal error (exit 3), a hang, or an
error that names neither a file nor a key.

   fuzz-scenarios.py CLI BASE_SCENARIO WORK_DIR [--count N] [--seed S] [--regressions FILE]

Each failure is printed with the --set that reproduces it; add it to tests/fuzz/regressions.txt
(one `section.key=value` per line) once fixed, so that every bug the fuzzer ever found stays a
test. The suite runs a bounded, seeded sample (CTest fuzz_scenarios) and every regression."""
import argparse, os, random, re, subprocess, sys

ap = argparse.ArgumentParser()
ap.add_argument("cli")
ap.add_argument("base")
ap.add_argument("work")
ap.add_argument("--count", type=int, default=120)
ap.add_argument("--seed", type=int, default=1)
ap.add_argument("--regressions")
a = ap.parse_args()
os.makedirs(a.work, exist_ok=True)

# The keys of the resolved base scenario (section.key), from check's own resolved form.
res = subprocess.run([a.cli, "check", a.base, "--calibrate", "0"], capture_output=True, text=True)
if res.returncode != 0:
    sys.exit("the base scenario does not check: " + res.stdout + res.stderr)
keys = []
# each section's plugin, as check lists them, and its keys, as describe lists them
plugins = dict(re.findall(r"^  \[([a-z.]+)\] ([a-z0-9-]+)  \(", res.stdout, re.M))
for sec, plugin in [("run", "run")] + sorted(plugins.items()):
    d = subprocess.run([a.cli, "describe", plugin], capture_output=True, text=True).stdout
    for k in re.findall(r"^  ([a-z_][a-z0-9_]*) +=", d, re.M):
        keys.append(f"{sec}.{k}")

VALUES = ["inf", "-inf", "nan", "1e300", "-1e300", "1e-300", "-1", "0", "4.9e-324",
          "9223372036854775807", "1e19", "", "abc", "1,2,", "/", ".", "/nonexistent/x",
          "0x10", "true", "1e", "--", " ", "-0"]
rng = random.Random(a.seed)
cases = []
if a.regressions and os.path.exists(a.regressions):
    for line in open(a.regressions):
        line = line.split("#")[0].strip()
        if line:
            cases.append(line)
for _ in range(a.count):
    cases.append(f"{rng.choice(keys)}={rng.choice(VALUES)}")
# structural mutations: unknown and empty sections, a removed plugin
cases += ["foo.bar=1", "diagnostic.x.plugin=", "contact.plugin=none", "fluid.plugin=nonexistent"]

bad = []
for n, case in enumerate(cases):
    try:
        p = subprocess.run([a.cli, "check", a.base, "--set", case, "--calibrate", "0"],
                           capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        bad.append(f"--set '{case}': no answer within 60 s")
        continue
    out = (p.stdout + p.stderr).strip()
    if p.returncode < 0 or p.returncode > 2:
        bad.append(f"--set '{case}': exit {p.returncode}: {out[-300:]}")
    elif p.returncode == 1:
        lines = out.splitlines()
        first = next((k for k, l in enumerate(lines) if "error:" in l), None)
        msg = "\n".join(lines[first:first + 3]) if first is not None else out[-300:]
        # a clear error names a file (scenario.ini:12, command line) or a [section] and key
        if not re.search(r"(\.ini(:\d+)?|command line|default|\[[a-z.]+\])", msg):
            bad.append(f"--set '{case}': error names no file or key: {msg[:300]}")
print(f"{len(cases)} mutations of {len(keys)} keys: {len(bad)} failures")
for b in bad:
    print("FAIL", b)
sys.exit(1 if bad else 0)
