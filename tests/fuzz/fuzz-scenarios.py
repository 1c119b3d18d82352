#!/usr/bin/python3
"""A scenario fuzzer (issue 12): mutates one key of a base scenario at a time with the kinds of
bad values a hostile user gives, runs `liquefy check` on each, and fails on any outcome that is
not "valid" or "a clear error": a crash or signal, an internal error (exit 3), a hang, or an
error that names neither a file nor a key.

   fuzz-scenarios.py CLI BASE_SCENARIO WORK_DIR [--count N] [--seed S] [--regressions FILE]
                     [--runs M] [--run-duration SECONDS]

With --runs M, the first M mutations that `check` accepts are also run for --run-duration
simulated seconds (default 2e-4): a run must end with exit 0 and "status": "completed", or exit 1
with a clear error and, where its folder was made, a summary whose status says "failed: ..." —
never a crash, an exit 3, a hang, a folder without summary.json, or a CSV with a partial row.

Each failure is printed with the --set that reproduces it; add it to tests/fuzz/regressions.txt
(one `section.key=value` per line) once fixed, so that every bug the fuzzer ever found stays a
test. The suite runs a bounded, seeded sample (CTest fuzz_scenarios) and every regression."""
import argparse, json, os, random, re, subprocess, sys

ap = argparse.ArgumentParser()
ap.add_argument("cli")
ap.add_argument("base")
ap.add_argument("work")
ap.add_argument("--count", type=int, default=120)
ap.add_argument("--seed", type=int, default=1)
ap.add_argument("--regressions")
ap.add_argument("--runs", type=int, default=0)
ap.add_argument("--run-duration", default="2e-4")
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
          "0x10", "true", "1e", "--", " ", "-0", "sub/x.txt", "summary.json"]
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

bad, accepted = [], []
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
    elif p.returncode == 0:
        accepted.append(case)


def csv_whole(path):
    """None if every row of the CSV is whole (as many fields as the header, newline-ended)."""
    with open(path, "rb") as f:
        data = f.read()
    if not data:
        return "empty (no header)"
    if not data.endswith(b"\n"):
        return "ends mid-line"
    rows = data.decode(errors="replace").splitlines()
    width = rows[0].count(",")
    for k, r in enumerate(rows[1:], 2):
        if r.count(",") != width:
            return f"row {k} has {r.count(',') + 1} fields, the header {width + 1}"
    return None


def run_case(case, n):
    out = os.path.join(a.work, f"run-{n}")
    subprocess.run(["rm", "-rf", out])
    try:
        p = subprocess.run([a.cli, "run", a.base, "--set", case, "--set", f"run.duration={a.run_duration}",
                            "--out", out, "--quiet"], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return f"run --set '{case}': no end within 120 s"
    msg = (p.stdout + p.stderr).strip()[-300:]
    if p.returncode not in (0, 1):
        return f"run --set '{case}': exit {p.returncode}: {msg}"
    if p.returncode == 1 and not re.search(r"(\.ini(:\d+)?|command line|default|\[[a-z.]+\]|blow-up|step \d+)", msg):
        return f"run --set '{case}': error names no file, key or step: {msg}"
    if not os.path.isdir(out):
        return None if p.returncode == 1 else f"run --set '{case}': completed without a run folder"
    summary = os.path.join(out, "summary.json")
    if not os.path.isfile(summary):
        return f"run --set '{case}': exit {p.returncode}, the run folder has no summary.json"
    try:
        status = json.load(open(summary)).get("status", "")
    except (OSError, ValueError) as e:
        return f"run --set '{case}': summary.json unreadable: {e}"
    if p.returncode == 0 and status != "completed":
        return f"run --set '{case}': exit 0 but status '{status}'"
    if p.returncode == 1 and not status.startswith("failed"):
        return f"run --set '{case}': exit 1 but status '{status}'"
    for f in sorted(os.listdir(out)):
        if f.endswith(".csv"):
            why = csv_whole(os.path.join(out, f))
            if why:
                return f"run --set '{case}': {f} {why}"
    subprocess.run(["rm", "-rf", out])
    return None


to_run = accepted[:a.runs]
for n, case in enumerate(to_run):
    why = run_case(case, n)
    if why:
        bad.append(why)
ran = len(to_run)
print(f"{len(cases)} mutations of {len(keys)} keys, {ran} of the accepted ones run: {len(bad)} failures")
for b in bad:
    print("FAIL", b)
sys.exit(1 if bad else 0)
