#!/usr/bin/python3
"""Every command the README and docs/ show, run (CTest docs_commands), so that the docs cannot
drift from the CLI. In each fenced code block, a line starting with `build/bin/liquefy` or
`tools/` is a command (a trailing `# comment` is dropped; `A && B` is two commands):

  liquefy run S ...      run for 1 ms (--set run.duration=0.001) into a scratch folder; a
                         preparation scenario (prepare-*.ini, minutes of deposit) is checked
  liquefy matrix F ...   --list into a scratch folder (every cell validated; the runner itself
                         is tested by the matrix_* tests)
  liquefy resume RUN ...  on a run of the small test layer killed after its first checkpoint
  liquefy check/describe/plugins/verify/--version   as written
  a synopsis (SCENARIO, FILE, NAME, DIR, [...])     every --option it names exists in the usage
  tools/NAME ...         every --option it names exists in `tools/NAME --help` (the tools run
                         on real data in plot_tools, plot_matrix, work_precision, ...)

   check-doc-commands.py SOURCE_DIR CLI SCRATCH DOC..."""
import os, re, shlex, shutil, subprocess, sys, time

src, cli, scratch = sys.argv[1:4]
docs = sys.argv[4:]
shutil.rmtree(scratch, ignore_errors=True)  # (run folders of an earlier build: --force replaces only marked ones)
os.makedirs(scratch, exist_ok=True)
usage = subprocess.run([cli, "--help"], capture_output=True, text=True).stdout
fails, ran = [], 0
PLACEHOLDER = re.compile(r"\b(SCENARIO|FILE|NAME|DIR|ARG|N)\b|\[")


def options(cmd):
    cmd = re.sub(r"--sbatch\s+\S+", "--sbatch", cmd)  # what follows --sbatch is sbatch's
    return set(re.findall(r"(--[a-z][a-z-]*)", cmd))


def run(args, where):
    global ran
    ran += 1
    p = subprocess.run(args, cwd=src, capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        fails.append(f"{where}: {' '.join(args)}\n    exit {p.returncode}: {(p.stdout + p.stderr).strip()[-400:]}")


def liquefy(cmd, where):
    words = shlex.split(cmd)[1:]
    if not words:
        return
    if PLACEHOLDER.search(cmd):  # a synopsis: its options must exist
        for o in options(cmd) - options(usage):
            fails.append(f"{where}: {cmd}\n    {o} is not in liquefy's usage")
        return
    sub = words[0]
    out = os.path.join(scratch, f"c{ran}")
    if sub == "run":
        rest = words[1:]
        if "--out" in rest:
            k = rest.index("--out")
            del rest[k:k + 2]
        rest = [w for w in rest if w != "--force"]
        if os.path.basename(rest[0]).startswith("prepare-"):
            run([cli, "check"] + rest, where)
        else:
            run([cli, "run"] + rest + ["--set", "run.duration=0.001", "--out", out, "--force", "--quiet"], where)
    elif sub == "matrix":
        rest = [w for w in words[1:] if w not in ("--list",)]
        if "--out" in rest:
            k = rest.index("--out")
            del rest[k:k + 2]
        if "-j" in rest:
            k = rest.index("-j")
            del rest[k:k + 2]
        run([cli, "matrix"] + rest + ["--list", "--out", out], where)
    elif sub == "resume":
        # a run stopped part way to resume: the small test layer, SIGKILLed after its first
        # checkpoint, then the command as written with that folder
        d = os.path.join(scratch, f"resume{ran}")
        p = subprocess.Popen([cli, "run", os.path.join(src, "tests/data/small-layer.ini"), "--set",
                              "run.duration=0.1", "--set", "run.checkpoint_interval=0.002", "--out", d,
                              "--force", "--quiet"], stderr=subprocess.DEVNULL)
        while p.poll() is None and not os.path.exists(os.path.join(d, "checkpoint.bin")):
            time.sleep(0.005)
        p.kill()
        p.wait()
        run([cli, "resume", d] + [w for w in words[2:]], where)
    else:
        run([cli] + words, where)


def tool(cmd, where):
    name = shlex.split(cmd)[0]
    path = os.path.join(src, name)
    if not os.access(path, os.X_OK):
        fails.append(f"{where}: {name} is not an executable tool")
        return
    if name in ("tools/test", "tools/test-asan", "tools/demo", "tools/build", "tools/setup-deps"):
        return  # what CI itself runs (.ci/run)
    h = subprocess.run([path, "--help"], capture_output=True, text=True)
    for o in options(cmd) - options(h.stdout):
        fails.append(f"{where}: {cmd}\n    {o} is not an option of {name} (--help)")


for doc in docs:
    text = open(os.path.join(src, doc)).read()
    for block in re.finditer(r"```[a-z]*\n(.*?)```", text, re.S):
        start = text.count("\n", 0, block.start()) + 2
        for k, line in enumerate(block.group(1).split("\n")):
            line = re.sub(r"\s+#.*$", "", line.strip())
            for cmd in (c.strip() for c in line.split("&&")):
                where = f"{doc}:{start + k}"
                if cmd.startswith("build/bin/liquefy"):
                    liquefy(cmd, where)
                elif cmd.startswith("tools/"):
                    tool(cmd, where)

for f in fails:
    print("FAIL", f)
print(f"{ran} commands run, {len(fails)} failures")
sys.exit(1 if fails else 0)
