#!/usr/bin/python3
"""The scenario fuzzer (issue 12, extended past `check`): feeds liquefy the inputs a hostile or
careless user gives and fails on any outcome that is not "valid and it runs" or "a clear error".

   fuzz-scenarios.py CLI BASE_SCENARIO WORK_DIR [--count N] [--seed S] [--regressions FILE]
                     [--runs M] [--run-duration SECONDS] [--cases K] [--kinds LIST] [--sample N]
                     [--file-regressions FILE] [--campaign] [--case SPEC]... [--keep N] [--show N]

The CTest slice (tests/CMakeLists.txt, fuzz_scenarios; ~610 cases, every regression first; 70 s
on one core of this machine with issue 27 fixed, 3.8 min before, most of it hangs' timeouts):
   tests/fuzz/fuzz-scenarios.py build/bin/liquefy scenarios/demo.ini build/fuzz --count 300 \
       --seed 7 --regressions tests/fuzz/regressions.txt --runs 40 \
       --file-regressions tests/fuzz/regressions-files.txt --cases 12
The full campaign (~5240 cases: 2600 --set, 400 of each other kind, both regression files;
a developer's command, about 10 min on one core of this machine):
   tests/fuzz/fuzz-scenarios.py build/bin/liquefy scenarios/demo.ini /tmp/fuzz --campaign [--seed S]
   (= --count 2600 --runs 900 --cases 400; --sample N runs the regressions and N of the rest)
One case again, as a failure prints it (its SPEC, the line to add to regressions-files.txt):
   tests/fuzz/fuzz-scenarios.py build/bin/liquefy scenarios/demo.ini /tmp/fuzz --case 'force userdir'
Each failure is also a line of WORK/failures.txt (group, SPEC, detail, reproduction).

Case kinds (a case is one SPEC line, `KIND ARGS`; regressions-files.txt holds such lines, with
\\n \\r \\t \\\\ \\xHH escapes; regressions.txt holds bare `section.key=value` lines, `set base`):
  set BASE key=value   one --set on a base (base = BASE_SCENARIO, small, collision, terzaghi,
                       hertz): hostile numbers (denormals, 1e6/1e300, nan, defaults x 1e-12..1e12),
                       long strings, newline/CR/#/;/=/quotes/unicode/control characters, '../..'
                       and absolute paths, section names with '/' and '..'. --count of them are
                       checked; the first --runs that check accepts also run --run-duration.
  text VARIANT ARG     a scenario file written for the case: hostile [diagnostic.NAME] and other
                       section headers, raw lines, duplicate keys, BOM, CRLF, CR, NUL, invalid
                       UTF-8, very long lines, files over the size limit, extends chains (deep,
                       cyclic, to a folder, a device, a FIFO, a symlink loop), odd file names.
  special USE FILE     /dev/zero, /dev/null, /dev/urandom, a FIFO, a folder, a symlink loop, a
                       dangling symlink, an empty, binary or too big file, a socket, too long
                       names, names with a newline, used as scenario, packing, extends, preset,
                       matrix file, matrix scenario, resume folder and --out.
  packing MUT ARG      tests/data/small-packing.txt mutated (duplicate grains and ids, grains below
                       the floor and outside the width, nan/inf fields, negative/zero/huge radii,
                       overlaps, 100x the grains, wrong column counts, kinds, width headers, ...)
                       through `[initializer] file` of tests/data/small-layer.ini.
  matrix MUT ARG       a two-cell matrix on small-layer (and scenarios/matrices/smoke.ini for
                       --list): deep parentheses / unary chains, 100 000 cells, bad ranges, bad
                       keys and names, cell names escaping the folder, cells whose scenario
                       crashes; `matrix --list`, then a -j 1 run of the small ones.
  force TARGET [CMD]   `run --out TARGET --force` on a regular file, a user's folder, a symlink to
                       one, the cwd, a matrix folder (data loss unless refused untouched) and on a
                       previous run folder (must be replaced); without --force; matrix --out.
  resume SIG TITLE     a run with a hostile title and checkpoints stopped by SIGTERM/SIGINT/SIGKILL,
                       then `liquefy resume`: it must complete, with the uninterrupted run's CSVs.

Oracles, every case: exit 0, 1 or 2 (never a signal, never 3 "internal error"); no hang; an error
naming a file, key or value; no file written, changed or deleted outside the case's run folder
(each case runs in WORK/j/N/l1/../l6/case, cwd there, --out inside it; the tree around it, the
source tree's data folders and /tmp/fzesc* are compared before and after); every run folder has a
summary.json whose status is "completed" or starts "failed"/"interrupted"; whole CSV rows; no
nan/inf in a completed run's CSVs or summary (the guard must stop such a run); a completed run ran
its duration; check refuses subnormal reals and runs of 0 steps; resolved.ini checks like the run
it records (and keeps its title); whatever check (or matrix validation) accepts, run does not
refuse before its first step (a blow-up while stepping, "failed at t = ...", is fine); no process
left behind; matrix cells never crash; --list of 100 000 cells within 10 s.

Each failure prints its oracle, a one-line shell reproduction and its SPEC; the case folder is
kept (WORK/j/N). Once fixed, add the SPEC to tests/fuzz/regressions-files.txt (or a bare
section.key=value to regressions.txt) so that every bug the fuzzer ever found stays a test.
Cases run one at a time (one core), each process under a 4 GiB address-space limit."""
import argparse, csv, hashlib, io, json, math, os, random, re, resource, shlex, shutil, signal
import socket, stat, subprocess, sys, time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
ap.add_argument("cli")
ap.add_argument("base")
ap.add_argument("work")
ap.add_argument("--count", type=int, help="random --set mutations (default 120)")
ap.add_argument("--seed", type=int, default=1)
ap.add_argument("--regressions", help="bare section.key=value lines (set cases on BASE_SCENARIO)")
ap.add_argument("--file-regressions", help="SPEC lines of any kind")
ap.add_argument("--runs", type=int, help="accepted --set mutations also run (default 0)")
ap.add_argument("--run-duration", default="2e-4")
ap.add_argument("--cases", type=int, help="random cases of each other kind (default 0)")
ap.add_argument("--sample", type=int, help="of the random cases, run only a seeded sample of this many")
ap.add_argument("--kinds", default="set,text,special,packing,matrix,force,resume")
ap.add_argument("--campaign", action="store_true")
ap.add_argument("--case", action="append", default=[], help="run only this SPEC (repeatable)")
ap.add_argument("--keep", type=int, default=200, help="failed case folders kept")
ap.add_argument("--show", type=int, default=4, help="failures printed in full per group")
a = ap.parse_args()
if a.campaign:  # (what is given on the command line wins)
    a.count = 2600 if a.count is None else a.count
    a.runs = 900 if a.runs is None else a.runs
    a.cases = 400 if a.cases is None else a.cases
a.count = 120 if a.count is None else a.count
a.runs = 0 if a.runs is None else a.runs
a.cases = 0 if a.cases is None else a.cases
if a.campaign:
    a.regressions = a.regressions or os.path.join(HERE, "regressions.txt")
    a.file_regressions = a.file_regressions or os.path.join(HERE, "regressions-files.txt")
CLI = os.path.abspath(a.cli)
WORK = os.path.abspath(a.work)
KINDS = a.kinds.split(",")
os.makedirs(WORK, exist_ok=True)
shutil.rmtree(os.path.join(WORK, "j"), ignore_errors=True)
os.makedirs(os.path.join(WORK, "j"))

T_CHECK, T_SPECIAL, T_RUN, T_LIST, T_MATRIX = 30, 15, 40, 40, 120
MEM = 4 << 30
LIST_FAST_S = 90.0  # (measured 45 s on this 2-core machine beside other work; 72 s before issue 27)

BASES = {
    "base": os.path.abspath(a.base),
    "demo": os.path.join(ROOT, "scenarios/demo.ini"),
    "small": os.path.join(ROOT, "tests/data/small-layer.ini"),
    "collision": os.path.join(ROOT, "scenarios/verification/collision-linear.ini"),
    "hertz": os.path.join(ROOT, "scenarios/verification/collision-hertz.ini"),
    "terzaghi": os.path.join(ROOT, "scenarios/verification/terzaghi.ini"),
}
SMALL = BASES["small"]
SMALL_PACKING = os.path.join(ROOT, "tests/data/small-packing.txt")
PREPARE = os.path.join(ROOT, "scenarios/prepare-paper-packing.ini")
SMOKE = os.path.join(ROOT, "scenarios/matrices/smoke.ini")
WATCHED = [os.path.join(ROOT, d) for d in ("scenarios", "scenarios/data", "scenarios/base",
           "scenarios/matrices", "scenarios/verification", "tests/data", "tests/fuzz")] + ["/"]


# ---------------------------------------------------------------- text helpers
def enc(s):
    """A value as a SPEC line writes it: \\ \n \r \t and other control characters escaped."""
    out = []
    for c in s:
        if c == "\\": out.append("\\\\")
        elif c == "\n": out.append("\\n")
        elif c == "\r": out.append("\\r")
        elif c == "\t": out.append("\\t")
        elif ord(c) < 32 or ord(c) == 127: out.append("\\x%02x" % ord(c))
        else: out.append(c)
    return "".join(out)


def dec(s):
    out, k = [], 0
    while k < len(s):
        c = s[k]
        if c == "\\" and k + 1 < len(s):
            n = s[k + 1]
            if n in "nrt\\":
                out.append({"n": "\n", "r": "\r", "t": "\t", "\\": "\\"}[n]); k += 2; continue
            if n == "x" and re.fullmatch(r"[0-9a-fA-F]{2}", s[k + 2:k + 4]):
                out.append(chr(int(s[k + 2:k + 4], 16))); k += 4; continue
        out.append(c); k += 1
    return "".join(out)


def shq(s):
    s = str(s)
    if re.fullmatch(r"[A-Za-z0-9_./=:,+@%-]+", s):
        return s
    if any(ord(c) < 32 or ord(c) == 127 for c in s):
        body = "".join("\\\\" if c == "\\" else "\\'" if c == "'" else
                       ("\\x%02x" % ord(c)) if ord(c) < 32 or ord(c) == 127 else c for c in s)
        return "$'" + body + "'"
    return shlex.quote(s)


def short(s, n=240):
    s = s if isinstance(s, str) else str(s)
    s = s.replace("\n", "\\n")
    return s if len(s) <= n else s[:n // 2] + " ... " + s[-n // 2:]


def subnormal(v):
    try:
        x = float(v.strip())
    except (ValueError, AttributeError):
        return False
    return x != 0 and math.isfinite(x) and abs(x) < sys.float_info.min


# ---------------------------------------------------------------- processes
def _sanitized(path):
    """Whether the CLI is built with AddressSanitizer (which maps terabytes of shadow memory: no
    address-space limit then, its own RSS limit instead)."""
    try:
        with open(path, "rb") as f:
            data = f.read(64 << 20)
        return b"libasan" in data or b"__asan_init" in data
    except OSError:
        return False


ASAN = _sanitized(CLI)
if ASAN:
    os.environ["ASAN_OPTIONS"] = ":".join(x for x in (os.environ.get("ASAN_OPTIONS", ""),
                                                      f"hard_rss_limit_mb={MEM >> 20}", "allocator_may_return_null=1") if x)


def _limits():
    if not ASAN:
        resource.setrlimit(resource.RLIMIT_AS, (MEM, MEM))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    resource.setrlimit(resource.RLIMIT_FSIZE, (2 << 30, 2 << 30))


def group_members(pgid):
    pids = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat", "rb") as f:
                st = f.read().decode(errors="replace")
            if int(st[st.rindex(")") + 2:].split()[2]) == pgid:
                pids.append(int(d))
        except (OSError, ValueError, IndexError):
            pass
    return pids


class Res:
    def __init__(self, argv, rc, out, timed_out, wall, left):
        self.argv, self.rc, self.out, self.timed_out, self.wall, self.left = argv, rc, out, timed_out, wall, left

    @property
    def signal(self):
        return -self.rc if self.rc is not None and self.rc < 0 else None


def call(argv, cwd, timeout, popen_only=False):
    t0 = time.monotonic()
    p = subprocess.Popen(argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, preexec_fn=_limits, start_new_session=True)
    if popen_only:
        return p
    return finish_proc(p, argv, timeout, t0)


def finish_proc(p, argv, timeout, t0):
    timed_out = False
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except OSError:
            pass
        try:
            out, _ = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            out = b""
    left = group_members(p.pid)  # (the group outlives its leader only through its members)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    text = out.decode(errors="replace") if out else ""
    return Res(argv, p.returncode, text, timed_out, time.monotonic() - t0, left)


def error_text(out):
    lines = out.splitlines()
    first = next((k for k, l in enumerate(lines) if "error:" in l), None)
    return "\n".join(lines[first:first + 3]) if first is not None else "\n".join(lines[-3:])


CLEAR = re.compile(r"(\.ini(:\d+)?|\.txt|command line|default|\[[^\]\n]{1,80}\]|blow-up|step \d+|"
                   r"--out|--set|--force|--list|-j\b|--only|--threads)")


# ---------------------------------------------------------------- the sandbox
def tree(top, skip=()):
    """path -> (kind, size, mtime_ns) of everything under top (lstat, no link followed)."""
    out = {}
    for dp, dns, fns in os.walk(top):
        dns[:] = [d for d in dns if os.path.join(dp, d) not in skip]
        for n in dns + fns:
            p = os.path.join(dp, n)
            if p in skip:
                continue
            try:
                st = os.lstat(p)
            except OSError:
                continue
            k = stat.S_IFMT(st.st_mode)
            out[p] = (k, st.st_size if stat.S_ISREG(k) else 0, st.st_mtime_ns if not stat.S_ISDIR(k) else 0)
    return out


def watched_names():
    names = set()
    for d in WATCHED:
        try:
            names |= {os.path.join(d, n) for n in os.listdir(d)}
        except OSError:
            pass
    names |= {os.path.join(WORK, n) for n in os.listdir(WORK)}
    names |= {os.path.join("/tmp", n) for n in os.listdir("/tmp") if n.startswith("fzesc")}
    return names


class Fail:
    def __init__(self, kind, oracle, detail, repro, spec, where):
        self.kind, self.oracle, self.detail, self.repro, self.spec, self.where = kind, oracle, detail, repro, spec, where


class Case:
    n = 0

    def __init__(self, spec):
        Case.n += 1
        self.spec = spec
        self.kind = spec.split(" ", 1)[0]
        self.root = os.path.join(WORK, "j", str(Case.n))
        d = self.root
        for k in range(1, 7):
            d = os.path.join(d, f"l{k}")
            os.makedirs(d)
            with open(os.path.join(d, "SENTINEL"), "w") as f:
                f.write("a user's file beside the case\n")
        os.makedirs(os.path.join(self.root, "abs"))
        self.dir = os.path.join(d, "case")
        os.makedirs(self.dir)
        self.fails, self.cmds, self.outs, self.allowed = [], [], [], set()
        self.ran = 0
        self.force_run = False
        self.before_out = self.before_case = self.before_names = None

    def sub(self, s):
        return s.replace("@ROOT@", self.root).replace("@CASE@", self.dir)

    def safe(self, v):
        """A value as given to liquefy: an absolute path moved into the sandbox (ROOT/abs/...),
        but for /dev/..., /tmp/fzesc... and the sandbox's own, so that a build that writes where a
        value says never writes into the real file system (as `folder = /` once did)."""
        v = self.sub(v)
        if v.startswith("/") and not v.startswith(("/dev/", "/tmp/fzesc", self.root)):
            mirror = os.path.join(self.root, "abs") + v
            if os.path.isdir(v):  # (a folder stays a folder: "/", "/tmp")
                os.makedirs(mirror, exist_ok=True)
            return mirror
        return v

    def path(self, *p):
        return os.path.join(self.dir, *p)

    def out(self, name="out"):
        p = self.path(name)
        if p not in self.outs:
            self.outs.append(p)
        return name

    def begin(self):
        """After the fixtures are made: what is there before liquefy runs."""
        self.before_out = tree(self.root, skip={self.dir})
        self.before_case = tree(self.dir)
        self.before_names = watched_names()

    def inside(self, p):
        roots = [o + os.sep for o in self.outs] + [q + os.sep for q in self.allowed]
        return any((p + os.sep).startswith(o) for o in roots)

    def scan(self, repro=None):
        """What the last command wrote, changed or deleted outside the run folders."""
        if self.before_out is None:
            self.begin()
            return
        repro = repro or (self.cmds[-1] if self.cmds else "")
        made, changed, gone = [], [], []
        after = tree(self.root, skip={self.dir})
        for p, v in after.items():
            if not self.inside(p):
                (made if p not in self.before_out else changed if v != self.before_out[p] else []).append(p)
        gone += [p for p in self.before_out if p not in after and not self.inside(p)]
        now = tree(self.dir)
        for p, v in now.items():
            if self.inside(p):
                continue
            if p not in self.before_case:
                made.append(p)
            elif v != self.before_case[p] and stat.S_ISREG(v[0]):
                changed.append(p)
        gone += [p for p in self.before_case if p not in now and not self.inside(p)]
        names = watched_names()
        for p in sorted(names - self.before_names):
            if os.path.dirname(p) == WORK and os.path.basename(p) in ("j", "ref-resume", "failures.txt"):
                continue
            if self.inside(p):
                rm(p) if os.path.basename(p).startswith("fzesc") else None
                continue
            if p not in made:
                made.append(p)
            if os.path.basename(p).startswith("fzesc"):
                rm(p)
        names = watched_names()
        rel = lambda ps: ", ".join(os.path.relpath(p, self.dir) if p.startswith(self.root) else p
                                   for p in sorted(ps, key=len)[:3]) + (f" (+{len(ps) - 3})" if len(ps) > 3 else "")
        if made or changed:
            self.fail("wrote outside the run folder", f"{'created ' + rel(made) if made else ''}"
                      f"{'; ' if made and changed else ''}{'changed ' + rel(changed) if changed else ''}", repro)
        if gone:
            self.fail("deleted outside the run folder", f"deleted {rel(gone)}", repro)
        self.before_out, self.before_case, self.before_names = after, now, names

    def cmd_line(self, argv):
        args = " ".join(shq(x) for x in argv[1:])
        return f"cd {shq(self.dir)} && {shq(argv[0])} {args}"

    def cli(self, *args, timeout=T_CHECK):
        argv = [CLI] + [str(x) for x in args]
        self.cmds.append(self.cmd_line(argv))
        r = call(argv, self.dir, timeout)
        self.scan()
        if r.left:
            self.fail("process left behind", f"{len(r.left)} process(es) of the group still running")
        return r

    def fail(self, oracle, detail, repro=None):
        self.fails.append(Fail(self.kind, oracle, detail, repro or (self.cmds[-1] if self.cmds else ""),
                               self.spec, self.root))

    def common(self, r, names=(), what="", clear=True, hang_s=None):
        """The oracles of every command: no hang, no signal, no exit 3, a clear error."""
        if r.timed_out:
            self.fail("hang", f"{what}no end within {hang_s or int(r.wall)} s")
            return False
        if r.signal:
            self.fail("crash", f"{what}killed by {signal.Signals(r.signal).name}: {short(r.out[-300:])}")
            return False
        if r.rc not in (0, 1, 2):
            lab = "internal error (exit 3)" if r.rc == 3 else f"exit {r.rc}"
            self.fail(lab, f"{what}exit {r.rc}: {short(error_text(r.out))}")
            return False
        if r.rc == 1 and clear:
            msg = error_text(r.out)
            ok = CLEAR.search(msg) or any(n and len(n) >= 3 and n in msg for n in names)
            if not ok:
                self.fail("unclear error", f"{what}error names no file, key or value: {short(msg)}")
        return True

    def end(self):
        """The oracles over the folders: writes outside, run folders, CSVs."""
        self.scan()
        for o in self.outs:
            if os.path.isdir(o) and not os.path.islink(o):
                self.check_folders(o)

    def check_folders(self, top):
        for dp, dns, fns in os.walk(top):
            fset = set(fns)
            if not fset & {"log.txt", "resolved.ini", ".run.lock", "summary.json", "checkpoint.bin"}:
                continue
            rel = os.path.relpath(dp, self.dir)
            st = summary_status(dp)
            if st is None:
                self.fail("run folder without summary.json", f"{rel} holds {', '.join(sorted(fset))}")
                continue
            if isinstance(st, Exception):
                self.fail("summary.json unreadable", f"{rel}: {st}")
                continue
            if not (st == "completed" or st.startswith("failed") or st.startswith("interrupted")):
                self.fail("run folder without a status", f"{rel}: status '{short(st, 120)}'")
            for f in sorted(fns):
                p = os.path.join(dp, f)
                if f.endswith(".csv") and os.path.isfile(p) and not os.path.islink(p):
                    why = csv_whole(p)
                    if why:
                        self.fail("partial CSV", f"{rel}/{f} {why}")
                    elif st == "completed":
                        bad = nonfinite(p)
                        if bad:
                            self.fail("nan/inf in a completed run", f"{rel}/{f}: {bad} (the guard let it complete)")
            if st == "completed":
                try:
                    with open(os.path.join(dp, "summary.json"), "rb") as f:
                        text = f.read().decode("utf-8")
                except (OSError, UnicodeDecodeError) as e:
                    self.fail("summary.json not UTF-8", f"{rel}/summary.json: {e}")
                    continue
                try:
                    json.loads(text, parse_constant=_no_const)
                except ValueError as e:
                    self.fail("nan/inf in a completed run", f"{rel}/summary.json: {e}")


def _no_const(c):
    raise ValueError(f"holds {c}")


def summary_status(d):
    p = os.path.join(d, "summary.json")
    if not os.path.isfile(p):
        return None
    try:
        with open(p, "rb") as f:
            s = json.loads(f.read(8 << 20).decode(errors="replace")).get("status", "")
        return s if isinstance(s, str) else str(s)
    except (OSError, ValueError, AttributeError) as e:
        return e


def summary(d):
    try:
        return json.load(open(os.path.join(d, "summary.json")))
    except (OSError, ValueError):
        return {}


def csv_whole(path):
    """None if every row of the CSV is whole (as many fields as the header, newline-ended);
    of a file over 32 MiB, the first and the last 16 MiB are read."""
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        head = f.read(16 << 20)
        f.seek(max(len(head), size - (16 << 20)))
        tail = f.read()
    if not head:
        return "empty (no header)"
    if not (tail or head).endswith(b"\n"):
        return "ends mid-line"
    rows = head.decode(errors="replace").split("\n")
    width = rows[0].count(",")
    if tail:
        rows = rows[:-1] + tail.decode(errors="replace").split("\n")[1:]  # (partial rows at the cuts)
    for k, r in enumerate(rows[1:-1], 2):
        if r.count(",") != width:
            return f"row {k} has {r.count(',') + 1} fields, the header {width + 1}"
    return None


NONFINITE = re.compile(r"(?:^|,)\s*[-+]?(?:nan|inf|infinity)\s*(?=,|$)", re.I | re.M)


def nonfinite(path):
    with open(path, "rb") as f:
        data = f.read(64 << 20).decode(errors="replace")
    body = data.split("\n", 1)[1] if "\n" in data else ""
    m = NONFINITE.search(body)
    if not m:
        return None
    row = body[:m.start()].count("\n") + 2
    return f"row {row} holds '{m.group().strip(', ')}'"


def rm(p):
    try:
        if os.path.islink(p) or not os.path.isdir(p):
            os.unlink(p)
        else:
            shutil.rmtree(p)
    except OSError:
        pass


def rmtree_safe(p):
    """Removes a case folder; chmods back what a case made unreadable."""
    for dp, dns, fns in os.walk(p):
        for n in dns:
            try:
                os.chmod(os.path.join(dp, n), 0o755)
            except OSError:
                pass
    shutil.rmtree(p, ignore_errors=True)


# ---------------------------------------------------------------- what check says
CHECK_NOISE = re.compile(r"^(\[\d{4}-\d\d-\d\d [^\]]*\] |scenario\s|estimated wall|checkpoints\s|dropped key\s|warning\s)")


def check_facts(out):
    """(duration, steps, estimated wall seconds) from check's report (None where absent)."""
    dur = steps = est = None
    m = re.search(r"^run length\s+(\S+) s = (\d+) steps", out, re.M)
    if m:
        try:
            dur, steps = float(m.group(1)), int(m.group(2))
        except ValueError:
            pass
    m = re.search(r"^estimated wall\s+(?:(\d+)d\s*)?(\d+):(\d+):(\d+)", out, re.M)
    if m:
        est = int(m.group(1) or 0) * 86400 + int(m.group(2)) * 3600 + int(m.group(3)) * 60 + int(m.group(4))
    return dur, steps, est


def normal_check(out):
    return [l for l in out.splitlines() if not CHECK_NOISE.match(l)]


def check_oracles(C, out):
    dur, steps, _ = check_facts(out)
    if dur and dur > 0 and steps == 0:
        C.fail("check accepts 0 steps", f"run length {dur} s = 0 steps, and check says valid")


def sets_args(sets):
    args = []
    for s in sets:
        args += ["--set", s]
    return args


def run_and_validate(C, scen, sets=(), override=True, string_key=False, names=(), out="out"):
    """A short run of what check accepted, and every oracle on it. Returns the run's Res or None."""
    sets = list(sets) + ([f"run.duration={a.run_duration}"] if override else [])
    c2 = C.cli("check", scen, *sets_args(sets), "--calibrate", "0")
    if not C.common(c2, names):
        return None
    if c2.rc != 0:
        return None
    dur, steps, est = check_facts(c2.out)
    if est is not None and est > 10:
        return None  # (a long run: what the fuzzer cannot afford, not a failure)
    C.out(out)
    r = C.cli("run", scen, *sets_args(sets), "--out", out, "--quiet", timeout=T_RUN)
    C.ran += 1
    validate_run(C, r, out, accepted=True, ref_check=c2.out, names=names, string_key=string_key)
    return r


def validate_run(C, r, out, accepted, ref_check=None, names=(), string_key=False, what=""):
    if not C.common(r, list(names) + [out], what=what, hang_s=T_RUN):
        return
    d = C.path(out)
    st = summary_status(d) if os.path.isdir(d) else None
    st = None if isinstance(st, Exception) else st
    if r.rc == 0:
        if st != "completed":
            C.fail("exit 0 without completed", f"{what}exit 0 but status '{st}'")
            return
    elif r.rc == 1 and accepted:
        if not (st and st.startswith("failed at t")):
            C.fail("check/run disagreement",
                   f"{what}check says valid, run refuses ({short(st, 100) if st else 'no summary'}): {short(error_text(r.out), 200)}")
        return
    if r.rc != 0:
        return
    S = summary(d)
    ran = S.get("run", {}) if isinstance(S.get("run"), dict) else {}
    dur = check_facts(ref_check)[0] if ref_check else None
    sim = ran.get("simulated_s")
    if dur and isinstance(sim, (int, float)) and sim < dur * 0.999:
        C.fail("completed without running", f"{what}status completed after {sim} s of {dur} s ({ran.get('steps')} steps)")
    # resolved.ini is re-runnable as is: check reads it back as the run resolved it
    c3 = C.cli("check", os.path.join(out, "resolved.ini"), "--calibrate", "0")
    if not C.common(c3, ["resolved.ini"], what="check resolved.ini: "):
        return
    if c3.rc != 0 and re.search(r"save_packing = .*exists", c3.out):
        pass  # (the packing the run saved where resolved.ini says: not to be overwritten, by design)
    elif c3.rc != 0:
        C.fail("resolved.ini round trip", f"{what}the run's resolved.ini does not check: {short(error_text(c3.out), 200)}")
    elif ref_check is not None and normal_check(c3.out) != normal_check(ref_check):
        diff = [l for l in normal_check(c3.out) if l not in normal_check(ref_check)]
        C.fail("resolved.ini round trip", f"{what}check of resolved.ini differs from the run's: {short(' | '.join(diff[:3]), 200)}")
    elif string_key:
        r4 = C.cli("run", os.path.join(out, "resolved.ini"), "--set", "run.duration=2e-5", "--out", C.out("out-again"),
                   "--quiet", timeout=T_RUN)
        if C.common(r4, what="run resolved.ini: ") and r4.rc == 0:
            t1, t2 = S.get("title"), summary(C.path("out-again")).get("title")
            if t1 != t2:
                C.fail("resolved.ini round trip", f"{what}title {t1!r} comes back as {t2!r}")


# ---------------------------------------------------------------- keys of the bases
KEYCACHE = {}


def keys_of(base):
    if base in KEYCACHE:
        return KEYCACHE[base]
    path = BASES[base]
    res = subprocess.run([CLI, "check", path, "--calibrate", "0"], capture_output=True, text=True, timeout=60)
    if res.returncode != 0:
        sys.exit(f"the base scenario {path} does not check: " + res.stdout + res.stderr)
    plugins = dict(re.findall(r"^  \[([a-z.]+)\] ([a-z0-9-]+)  \(", res.stdout, re.M))
    keys = {}
    for sec, plugin in [("run", "run")] + sorted(plugins.items()):
        d = subprocess.run([CLI, "describe", plugin], capture_output=True, text=True, timeout=60).stdout
        for m in re.finditer(r"^  ([a-z_][a-z0-9_]*) +=\s*(.*?)\s+\((real|integer|string|boolean)\b", d, re.M):
            default = re.sub(r"\s*\[[^\]]*\]$", "", m.group(2)).strip().strip('"')
            keys[f"{sec}.{m.group(1)}"] = (m.group(3), default)
    KEYCACHE[base] = keys
    return keys


def key_type(base, key):
    return keys_of(base).get(key, ("?", ""))[0]


# ---------------------------------------------------------------- hostile values
OLD_VALUES = ["inf", "-inf", "nan", "1e300", "-1e300", "1e-300", "-1", "0", "4.9e-324",
              "9223372036854775807", "1e19", "", "abc", "1,2,", "/", ".", "/nonexistent/x",
              "0x10", "true", "1e", "--", " ", "-0", "sub/x.txt", "summary.json"]
REALS = ["4.9e-324", "-4.9e-324", "2.2e-308", "1e-310", "1e6", "1e30", "1e300", "-1e6", "-10",
         "1e308", "1.8e308", "1e400", "nan(1)", "+1", "0.5 m", "1_000", "1e-30", "1e-12", "5e-324",
         "1/2", "2e-4,", "0.1.2", "infinity", "NaN", "-nan", ".5", "5.", "1e+", "١"]
FACTORS = [1e-12, 1e-6, 1e-3, 0.01, 0.1, 0.5, 0.9, 1.1, 2, 10, 100, 1e3, 1e6, 1e12, -1]
INTS = ["0", "-1", "1", "2", "3", "100", "65536", "2147483647", "2147483648", "-2147483649",
        "9223372036854775808", "1e7", "1.5", "10000000", "1000000000", "+5", " 1", "0x10", "1e3"]
BOOLS = ["true", "false", "1", "0", "yes", "no", "on", "TRUE", "maybe", "", "2", "-1", "t"]
STRINGS = ["", " ", "x" * 300, "x" * 5000, "a\nb", "a\n[run]\nduration = 9", "a\rb",
           "a\r\n[run]\r\nduration = 9", "a#b", "#a", "a;b", ";a", "a=b", "=", '"quoted"', "'q'",
           "\u00fc\u65e5\u672c", "\x01\x02\x1b[31m", "\t", "a\\nb", "\\", "\\x41", "\\q", "a\\",
           "../../fzesc", "../../../../../../fzesc", "@ROOT@/abs/fzesc", "/tmp/fzesc-abs", "a/b",
           "/", ".", "..", "-x", ".hidden", "summary.json", "resolved.ini", "log.txt", "snapshots",
           "sub/x.txt", "/dev/null", "/dev/zero", "/dev/full", "$(touch fzesc-sh)", "`touch fzesc-sh`",
           "*", "~", "~/fzesc", "a b", " padded ", "nonexistent.txt", "x" * 255, "a/" * 40 + "x",
           "[run]", "}{", "%s%n", "\u202e", "\x7f"]
LISTS = ["0.07,,0.14", ",", "nan,0.1", "inf", "1e300,1e300", "-1,0.1", "0.1," * 3000, "4.9e-324",
         "0.07;0.14", "0.07 0.14", "1e6", "0.05,0.05", "0.2,0.1", "1e-300", "0", ""]
SECTION_NAMES = ["../../fzesc", "../../../../../../fzesc", "a/b", "a/../../fzesc", "/tmp/fzesc-diag",
                 "@ROOT@/abs/fzesc", "..", ".", "-x", ".x", "x" * 300, "\u00fc", "a b", "a#b", "a;b",
                 "a=b", "compaction", "", "con", "summary", "log", "resolved", "snapshots", "x.csv",
                 "a.b", "UPPER", "a\\b", "*", "~", "fzesc%"]


def value_for(rng, base, key):
    t, default = keys_of(base).get(key, ("string", ""))
    r = rng.random()
    if r < 0.15:
        return rng.choice(OLD_VALUES)
    if t == "real":
        try:
            d = float(default)
        except ValueError:
            d = None
        if d is not None and rng.random() < 0.45:
            return repr(d * rng.choice(FACTORS)) if d != 0 else rng.choice(["1e-6", "1e-3", "1", "100", "-1"])
        return rng.choice(REALS + OLD_VALUES[:10])
    if t == "integer":
        try:
            d = int(float(default))
        except ValueError:
            d = 0
        if d and rng.random() < 0.3:
            return str(int(d * rng.choice([0.001, 0.1, 2, 10, 1000, 1e6, -1])))
        return rng.choice(INTS)
    if t == "boolean":
        return rng.choice(BOOLS)
    if "," in default and rng.random() < 0.6:
        return rng.choice(LISTS)
    return rng.choice(STRINGS)


# ---------------------------------------------------------------- kind: set
class Budget:
    runs = a.runs


def k_set(C, args):
    base, _, kv = args.partition(" ")
    if base not in BASES:
        base, kv = "base", args
    key, _, val = C.sub(dec(kv)).partition("=")
    val = C.safe(val)
    scen = BASES[base]
    if key == "run.save_packing" and os.path.isabs(val):
        C.allowed.add(val)  # (an absolute saved packing is written where it says: a feature)
    C.begin()
    chk = C.cli("check", scen, "--set", f"{key}={val}", "--calibrate", "0")
    if not C.common(chk, [key, val, scen]) or chk.rc != 0:
        return
    if subnormal(val) and key_type(base, key) == "real":
        C.fail("subnormal accepted", f"check accepts {key} = {val} (a subnormal number)")
    check_oracles(C, chk.out)
    if C.force_run or Budget.runs > 0:
        Budget.runs -= 0 if C.force_run else 1
        run_and_validate(C, scen, [f"{key}={val}"], override=key != "run.duration" or not short_duration(val),
                         string_key=key_type(base, key) == "string", names=[key, val])


def short_duration(v):
    try:
        return 0 <= float(v) <= float(a.run_duration)
    except ValueError:
        return False


def gen_set(rng):
    base = "base" if rng.random() < 0.7 else rng.choice(["small", "collision", "terzaghi", "hertz"])
    r = rng.random()
    if r < 0.06:  # structural: a diagnostic section with a hostile name
        return f"set {base} diagnostic.{enc(rng.choice(SECTION_NAMES))}.plugin={rng.choice(['compaction', 'snapshots', 'probes'])}"
    if r < 0.08:
        return f"set {base} " + rng.choice(["foo.bar=1", "diagnostic.x.plugin=", "contact.plugin=none",
                                            "fluid.plugin=nonexistent", "run.plugin=dem2d", ".x=1", "run.=1",
                                            "run..title=1", "diagnostic..plugin=compaction", "solid.plugin="])
    keys = sorted(keys_of(base))
    key = rng.choice(keys)
    return f"set {base} {key}={enc(value_for(rng, base, key))}"


# ---------------------------------------------------------------- kind: text
def write(C, name, data, mode="w"):
    p = C.path(name)
    os.makedirs(os.path.dirname(p), exist_ok=True)
    if isinstance(data, bytes):
        with open(p, "wb") as f:
            f.write(data)
    else:
        with open(p, "w", encoding="utf-8", newline="") as f:
            f.write(data)
    return p


def make_special(C, kind, name, valid=b""):
    """A special file `name` in the case folder (or a system path); returns the path to give."""
    p = C.path(name)
    if kind == "devzero": return "/dev/zero"
    if kind == "devnull": return "/dev/null"
    if kind == "devurandom": return "/dev/urandom"
    if kind == "fifo": os.mkfifo(p)
    elif kind == "folder": os.makedirs(os.path.join(p, "inner"))
    elif kind == "loop":
        os.symlink(name + ".b", p); os.symlink(name, p + ".b")
    elif kind == "dangling": os.symlink(name + ".missing", p)
    elif kind == "empty": open(p, "wb").close()
    elif kind == "binary":
        write(C, name, bytes(random.Random(name).randrange(256) for _ in range(4096)))
    elif kind == "big":  # a valid start, then comments past the size limit
        with open(p, "wb") as f:
            f.write(valid + b"\n" + (b"# " + b"x" * 1021 + b"\n") * (5 << 10))
    elif kind == "sparse":  # 300 MiB of zeros, sparse
        with open(p, "wb") as f:
            f.truncate(300 << 20)
    elif kind == "socket":
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.bind(p); s.close()
    elif kind == "dirlink":
        os.makedirs(p + ".d"); os.symlink(name + ".d", p)
    elif kind == "filelink":
        write(C, name + ".real", valid); os.symlink(name + ".real", p)
    elif kind == "unreadable":
        write(C, name, valid); os.chmod(p, 0)
    elif kind == "longname":
        return "y" * 300 + ".ini"
    elif kind == "longpath":
        return "a/" * 2100 + "x.ini"
    elif kind == "newline-name":
        q = C.path("a\nb " + name)
        with open(q, "wb") as f:
            f.write(valid)
        return "a\nb " + name
    elif kind == "unicode-name":
        q = C.path("\u00fc \u65e5\u672c #;= " + name)
        with open(q, "wb") as f:
            f.write(valid)
        return "\u00fc \u65e5\u672c #;= " + name
    else:
        raise ValueError(f"no special file kind '{kind}'")
    return name


SPECIALS = ["devzero", "devnull", "devurandom", "fifo", "folder", "loop", "dangling", "empty",
            "binary", "big", "socket", "dirlink", "filelink", "unreadable", "longname", "longpath",
            "newline-name", "unicode-name"]
NOT_REGULAR = {"devzero", "devnull", "devurandom", "fifo", "folder", "socket", "dirlink"}
READ_AS_EMPTY = re.compile(r"missing section|holds no grains|no grains|missing section \[matrix\]")


def small_text(extra=""):
    return f"extends = {SMALL}\n\n[run]\ntitle = fuzz case\n{extra}"


def text_variant(C, var, arg):
    """The case's scenario file for a text VARIANT; returns its name (or None: no such variant)."""
    x = C.sub(arg)
    if var == "diag-name":
        name, _, plugin = x.partition(" ")
        return write(C, "s.ini", small_text(f"\n[diagnostic.{name}]\nplugin = {plugin or 'compaction'}\ninterval = 1e-4\n")) and "s.ini"
    if var == "section":
        return write(C, "s.ini", small_text(f"\n{x}\nplugin = compaction\n")) and "s.ini"
    if var == "line":
        return write(C, "s.ini", f"extends = {SMALL}\n\n[run]\n{x}\n") and "s.ini"
    if var == "value":
        key, _, raw = x.partition(" ")
        raw = C.safe(raw)
        sec, _, k = key.rpartition(".")
        return write(C, "s.ini", f"extends = {SMALL}\n\n[{sec}]\n{k} = {raw}\n") and "s.ini"
    if var == "dup-key":
        sec, _, k = x.rpartition(".")
        return write(C, "s.ini", f"extends = {SMALL}\n\n[{sec}]\n{k} = 1\n{k} = 2\n") and "s.ini"
    if var == "dup-section":
        return write(C, "s.ini", small_text(f"\n[run]\ngravity = 9.81\n\n[{x or 'run'}]\n")) and "s.ini"
    if var == "encoding":
        t = small_text("duration = 0.001\n")
        data = {"bom": "\ufeff" + t, "crlf": t.replace("\n", "\r\n"), "cr": t.replace("\n", "\r"),
                "bom-crlf": "\ufeff" + t.replace("\n", "\r\n"), "tabs": t.replace(" = ", "\t=\t"),
                "lf-cr": t.replace("\n", "\n\r")}.get(x)
        if data is not None:
            return write(C, "s.ini", data) and "s.ini"
        raw = {"nul": t.encode() + b"# a \x00 in a comment\n", "nul-value": t.encode() + b"gravity = 9.81\x00\n",
               "latin1": t.encode() + "# caf\u00e9\n".encode("latin-1"), "latin1-title":
               f"extends = {SMALL}\n[run]\ntitle = caf\u00e9\n".encode("latin-1"),
               "utf16": t.encode("utf-16"), "no-newline": t.rstrip("\n").encode()}.get(x)
        if raw is None:
            return None
        return write(C, "s.ini", raw) and "s.ini"
    if var == "long-line":
        return write(C, "s.ini", small_text(f"title = {'x' * int(float(x))}\n")) and "s.ini"
    if var == "big":
        n = int(float(x))
        return write(C, "s.ini", small_text() + ("# " + "x" * 1021 + "\n") * (n // 1024)) and "s.ini"
    if var == "many-sections":
        n = int(float(x))
        return write(C, "s.ini", small_text("".join(f"\n[diagnostic.d{k}]\nplugin = compaction\ninterval = 1e-4\n" for k in range(n)))) and "s.ini"
    if var == "many-keys":
        n = int(float(x))
        return write(C, "s.ini", small_text("".join(f"k{k} = {k}\n" for k in range(n)))) and "s.ini"
    if var == "extends-deep":
        n = int(float(x))
        os.makedirs(C.path("e"))
        for k in range(n):
            nxt = f"s{k + 1}.ini" if k < n - 1 else SMALL
            with open(C.path("e", f"s{k}.ini"), "w") as f:
                f.write(f"extends = {nxt}\n")
        return "e/s0.ini"
    if var == "extends-cycle":
        n = int(float(x))
        for k in range(n):
            write(C, f"c{k}.ini", f"extends = c{(k + 1) % n}.ini\n[run]\ntitle = c{k}\n")
        return "c0.ini"
    if var == "extends-to":
        target = make_special(C, x, "base.ini", small_text().encode()) if x in SPECIALS else x
        return write(C, "s.ini", f"extends = {target}\n[run]\ntitle = x\n") and "s.ini"
    if var == "extends-twice":
        return write(C, "s.ini", f"extends = {SMALL}\nextends = {SMALL}\n") and "s.ini"
    if var == "name":  # a valid scenario under an odd file name
        n = make_special(C, x, "s.ini", small_text().encode())
        return n
    return None


TEXT_LINES = ["= 1", "key", "duration = = 1", "duration", "title = a \\", "title = \\xzz", "title = \\",
              "\tduration = 0.001", "duration=0.001;x", "duration = 0.001 # c", "duration = 0.001 ; c",
              'title = "a"', "title = \u00fc", "extends = x.ini", "\u0450 = 1", "a.b = 1", "[", "]", "[]",
              "duration = 0.001\\", "title = a\\#b", "title = #", "title = a\\nb", "title = \\x00",
              "duration = 1e-3 1e-3", "DURATION = 1", "duration = 0.001\x0b", "title = \x1b[2J",
              "title = " + "\\x41" * 100, "title = x" + "\\" * 101, "gravity = 9.81 \u00a0"]
TEXT_SECTIONS = ["[run", "[]", "[ run ]", "[run]]", "[[run]]", "[diagnostic.]", "[diagnostic..x]",
                 "[.run]", "[RUN]", "[run.x]", "[diagnostic.a.b]", "[diagnostic.a/b]",
                 "[diagnostic.../../fzesc]", "[diagnostic.a b]", "[diagnostic.\u00fc]", "[diagnostic.x] # c",
                 "[diagnostic.x]]", "[ diagnostic.x]", "[diagnostic.x\\]", "[#]", "[;]", "[=]"]


def gen_text(rng):
    v = rng.choice(["diag-name"] * 4 + ["section"] * 2 + ["line"] * 3 + ["value"] * 3 + ["dup-key",
                   "dup-section", "encoding", "encoding", "long-line", "big", "many-sections", "many-keys",
                   "extends-deep", "extends-cycle", "extends-to", "extends-to", "extends-twice", "name"])
    if v == "diag-name":
        return f"text diag-name {enc(rng.choice(SECTION_NAMES))} {rng.choice(['compaction', 'snapshots', 'contacts'])}"
    if v == "section":
        return f"text section {enc(rng.choice(TEXT_SECTIONS))}"
    if v == "line":
        return f"text line {enc(rng.choice(TEXT_LINES))}"
    if v == "value":
        key = rng.choice(sorted(keys_of("small")))
        return f"text value {key} {enc(value_for(rng, 'small', key))}"
    if v == "dup-key":
        return f"text dup-key {rng.choice(sorted(keys_of('small')))}"
    if v == "dup-section":
        return f"text dup-section {rng.choice(['run', 'solid', 'diagnostic.compaction', 'fluid'])}"
    if v == "encoding":
        return "text encoding " + rng.choice(["bom", "crlf", "cr", "bom-crlf", "tabs", "lf-cr", "nul",
                                              "nul-value", "latin1", "latin1-title", "utf16", "no-newline"])
    if v == "long-line":
        return f"text long-line {rng.choice(['300', '70000', '1e6', '5e6'])}"
    if v == "big":
        return f"text big {rng.choice(['1e6', '5e6', '2e7'])}"
    if v == "many-sections":
        return f"text many-sections {rng.choice(['50', '300', '3000'])}"
    if v == "many-keys":
        return f"text many-keys {rng.choice(['100', '10000', '200000'])}"
    if v == "extends-deep":
        return f"text extends-deep {rng.choice(['3', '32', '33', '200', '5000'])}"
    if v == "extends-cycle":
        return f"text extends-cycle {rng.choice(['1', '2', '7'])}"
    if v == "extends-to":
        return f"text extends-to {rng.choice(SPECIALS + ['', '.', '..', '/', 's.ini', '/nonexistent.ini', ' '])}"
    if v == "name":
        return f"text name {rng.choice(['filelink', 'newline-name', 'unicode-name'])}"
    return "text extends-twice"


def k_text(C, args):
    var, _, arg = args.partition(" ")
    scen = text_variant(C, var, dec(arg))
    if scen is None:
        C.fail("bad spec", f"no text variant '{args}'"); return
    C.begin()
    chk = C.cli("check", scen, "--calibrate", "0", timeout=T_CHECK)
    if not C.common(chk, [scen, os.path.basename(scen)]) or chk.rc != 0:
        return
    check_oracles(C, chk.out)
    run_and_validate(C, scen, names=[scen], string_key=True)


# ---------------------------------------------------------------- kind: special
SPECIAL_USES = ["check", "run", "packing", "extends", "preset", "matrix-list", "matrix-run",
                "matrix-scenario", "resume", "out"]


def mini_matrix(scenario=None, extra_matrix="", axes="[axis.mu]\ncontact.mu = 0.3, 0.5\n", tail=""):
    return (f"[matrix]\ntitle = fuzz mini\nscenario = {scenario or SMALL}\nrun.duration = 2e-4\n{extra_matrix}\n"
            f"{axes}\n[expect.ran_to_the_end]\nvalue = run.simulated_s\nequals = run.duration\nrel_tol = 0.01\n"
            f"reason = every cell runs its full duration\n{tail}")


def k_special(C, args):
    use, _, kind = args.partition(" ")
    valid = {"check": small_text(), "run": small_text(), "extends": small_text(), "packing": open(SMALL_PACKING).read(),
             "preset": "[run]\ndt_factor = 0.1\n", "matrix-list": mini_matrix(), "matrix-run": mini_matrix(),
             "matrix-scenario": small_text(), "resume": "", "out": "x\n"}[use].encode()
    f = make_special(C, "sparse" if kind == "big" and use == "packing" else kind, "f.ini" if use != "packing" else "p.txt", valid)
    names = [f, os.path.basename(f), f[:40]]
    if use == "extends":
        write(C, "s.ini", f"extends = {f}\n")
    if use == "matrix-scenario":
        write(C, "m.ini", mini_matrix(scenario=f))
    if use == "out":
        C.allowed.update([C.path(f + ".missing")] + list(tree(C.dir)))  # (refused or not, the file must stay: checked here)
    C.begin()
    T = T_SPECIAL
    if use in ("check", "run"):
        r = C.cli("check", f, "--calibrate", "0", timeout=T)
    elif use == "packing":
        r = C.cli("check", SMALL, "--set", f"initializer.file={f}", "--calibrate", "0", timeout=T)
    elif use == "extends":
        r = C.cli("check", "s.ini", "--calibrate", "0", timeout=T)
    elif use == "preset":
        r = C.cli("check", SMALL, "--set", f"run.preset={os.path.join(C.dir, f) if not f.startswith('/') else f}",
                  "--calibrate", "0", timeout=T)
    elif use == "matrix-list":
        r = C.cli("matrix", f, "--list", "--out", C.out("mout"), timeout=T)
    elif use == "matrix-run":
        r = C.cli("matrix", f, "-j", "1", "--out", C.out("mout"), timeout=T_MATRIX)
    elif use == "matrix-scenario":
        r = C.cli("matrix", "m.ini", "--list", "--out", C.out("mout"), timeout=T)
    elif use == "resume":
        r = C.cli("resume", f, "--quiet", timeout=T)
    elif use == "out":
        if os.path.isabs(f):  # (never a system file as a run folder: an old build deletes it)
            C.fail("bad spec", f"special out {kind}: only files of the case folder"); return
        fp = os.path.join(C.dir, f)
        fp_before = fingerprint(fp)
        r = C.cli("run", SMALL, "--set", f"run.duration={a.run_duration}", "--out", f, "--quiet", timeout=T_RUN)
        if C.common(r, names) and fingerprint(fp) != fp_before and kind not in ("folder", "dirlink", "dangling", "loop"):
            C.fail("data loss", f"run --out {short(f, 60)} (a {kind}) without --force changed or removed it")
        return
    else:
        C.fail("bad spec", f"no special use '{use}'"); return
    if not C.common(r, names, hang_s=T, clear="cells completed" not in r.out):
        return
    if r.rc == 1 and kind in NOT_REGULAR and READ_AS_EMPTY.search(error_text(r.out)):
        C.fail("special file read as input", f"a {kind} taken for an empty file: {short(error_text(r.out), 160)}")
    if r.rc == 0 and kind in NOT_REGULAR and use not in ("resume",):
        C.fail("special file accepted", f"a {kind} accepted as {use} input")
    if r.rc == 0 and use in ("check", "run") and use == "run":
        run_and_validate(C, f, names=names)
    elif r.rc == 0 and use == "packing":
        run_and_validate(C, SMALL, [f"initializer.file={f}"], names=names)
    elif use == "matrix-run" and os.path.isdir(C.path("mout")):
        validate_matrix(C, "mout")


def gen_special(rng):
    use = rng.choice(SPECIAL_USES)
    kinds = SPECIALS if use != "out" else ["fifo", "socket", "empty", "binary", "devnull", "dangling", "loop", "filelink", "unreadable"]
    if use == "out":
        kinds = [k for k in kinds if k != "devnull"]  # (never a system file as a run folder)
    return f"special {use} {rng.choice(kinds)}"


def fingerprint(p):
    """What a path holds (links not followed at the top, contents hashed) or None if absent."""
    try:
        st = os.lstat(p)
    except OSError:
        return None
    if stat.S_ISLNK(st.st_mode):
        t = os.readlink(p)
        tgt = os.path.join(os.path.dirname(p), t)
        return ("link", t, fingerprint(tgt) if os.path.exists(tgt) and os.path.isdir(tgt) else None)
    if stat.S_ISDIR(st.st_mode):
        out = {}
        for dp, dns, fns in os.walk(p):
            for n in fns:
                q = os.path.join(dp, n)
                out[os.path.relpath(q, p)] = fingerprint(q)
        return ("dir", tuple(sorted(out.items())))
    if stat.S_ISREG(st.st_mode):
        try:
            with open(p, "rb") as f:
                return ("file", hashlib.sha256(f.read(64 << 20)).hexdigest())
        except OSError:
            return ("file", st.st_size)
    return ("special", stat.S_IFMT(st.st_mode))


# ---------------------------------------------------------------- kind: packing
PACK_HEADER, PACK_ROWS = None, None


def packing_rows():
    global PACK_HEADER, PACK_ROWS
    if PACK_ROWS is None:
        lines = open(SMALL_PACKING).read().splitlines()
        PACK_HEADER = [l for l in lines if l.startswith("#")]
        PACK_ROWS = [l.split() for l in lines if l.strip() and not l.startswith("#")]
    return PACK_HEADER, PACK_ROWS


COLS = {"kind": 0, "id": 1, "x": 2, "y": 3, "r": 4, "theta": 5, "vx": 6, "vy": 7, "omega": 8}


def packing_text(mut, arg):
    header, rows = packing_rows()
    header, rows = list(header), [list(r) for r in rows]
    free = [k for k, r in enumerate(rows) if r[0] == "0"]
    args = arg.split()

    def row(k):
        return free[int(k) % len(free)]
    extra = []
    if mut == "dup":  # the same position, a new id
        r = list(rows[row(args[0])]); r[1] = str(max(int(x[1]) for x in rows) + 1); rows.append(r)
    elif mut == "dup-id":
        r = list(rows[row(args[0])]); r[3] = repr(float(r[3]) + 0.08); rows.append(r)
    elif mut == "dup-row":
        rows.append(list(rows[row(args[0])]))
    elif mut == "below":
        rows[row(args[1])][3] = repr(-float(args[0]))
    elif mut == "above":
        rows[row(args[1])][3] = args[0]
    elif mut == "x":
        rows[row(args[1])][2] = args[0]
    elif mut == "field":
        rows[row(args[2])][COLS[args[0]]] = args[1] if args[1] != "''" else ""
    elif mut == "wall-field":
        walls = [k for k, r in enumerate(rows) if r[0] == "1"]
        rows[walls[int(args[2]) % len(walls)]][COLS[args[0]]] = args[1]
    elif mut == "overlap":
        k = row(args[1]); j = free[(free.index(k) + 1) % len(free)]
        rows[k][2] = repr(float(rows[j][2]) + float(args[0]) * float(rows[j][4]))
        rows[k][3] = rows[j][3]
    elif mut == "repeat":
        n, base = int(float(args[0])), [r for r in rows if r[0] == "0"]
        nid = max(int(x[1]) for x in rows) + 1
        for m in range(1, n):
            for r in base:
                q = list(r); q[1] = str(nid); nid += 1; q[3] = repr(float(r[3]) + 0.12 * m); rows.append(q)
    elif mut == "columns":
        k, n = row(args[1]), int(args[0])
        rows[k] = (rows[k] + ["0"] * n)[:n]
    elif mut == "xyr":
        header = []; rows = [[r[2], r[3], r[4]] for r in rows]
    elif mut == "kind":
        rows[row(args[1])][0] = args[0]
    elif mut == "width":
        header = [h if not h.startswith("# width") else f"# width {arg}" for h in header]
    elif mut == "no-width":
        header = [h for h in header if not h.startswith("# width")]
    elif mut == "two-widths":
        header.append("# width 0.3")
    elif mut == "no-header":
        header = []
    elif mut == "version":
        header[0] = f"# liquefy packing {arg}"
    elif mut == "empty":
        rows = []
    elif mut == "walls-only":
        rows = [r for r in rows if r[0] == "1"]
    elif mut == "free-only":
        rows = [r for r in rows if r[0] == "0"]
    elif mut == "scale":
        s = float(args[0])
        header = [h if not h.startswith("# width") else f"# width {0.16 * s!r}" for h in header]
        for r in rows:
            for c in (2, 3, 4):
                r[c] = repr(float(r[c]) * s)
    elif mut == "garbage":
        extra.append(dec(arg))
    elif mut == "raw":
        pass
    else:
        return None
    text = "\n".join(header + [" ".join(r) for r in rows] + extra) + "\n"
    if mut == "raw":
        text = {"crlf": text.replace("\n", "\r\n"), "bom": "\ufeff" + text, "blank": text.replace("\n", "\n\n"),
                "nul": text + "\x00\n", "tabs": text.replace(" ", "\t"), "no-newline": text.rstrip("\n"),
                "cr": text.replace("\n", "\r")}.get(arg)
    return text


PACK_VALUES = ["nan", "inf", "-inf", "-1", "0", "1e300", "-1e300", "4.9e-324", "1e-300", "abc", "''", "1e19",
               "0x10", "1e400", "-0", "1e6"]


def gen_packing(rng):
    m = rng.choice(["dup", "dup", "dup-id", "dup-row", "below", "below", "above", "x", "x", "field", "field",
                    "field", "wall-field", "overlap", "overlap", "repeat", "columns", "xyr", "kind", "width",
                    "width", "no-width", "two-widths", "no-header", "version", "empty", "walls-only",
                    "free-only", "scale", "garbage", "raw"])
    k = rng.randrange(1000)
    if m in ("dup", "dup-id", "dup-row"):
        return f"packing {m} {k}"
    if m == "below":
        return f"packing below {rng.choice(['1', '0.01', '0.004', '1e6', '1e300'])} {k}"
    if m == "above":
        return f"packing above {rng.choice(['1', '100', '1e6', '1e300', '0.2'])} {k}"
    if m == "x":
        return f"packing x {rng.choice(['-0.01', '0.16', '0.3', '-1', '1e300', '0.32', '-1e300', '1e6'])} {k}"
    if m == "field":
        return f"packing field {rng.choice(['x', 'y', 'r', 'r', 'theta', 'vx', 'vy', 'omega', 'id'])} {rng.choice(PACK_VALUES)} {k}"
    if m == "wall-field":
        return f"packing wall-field {rng.choice(['x', 'y', 'r', 'vx'])} {rng.choice(PACK_VALUES)} {k}"
    if m == "overlap":
        return f"packing overlap {rng.choice(['0', '0.1', '0.5', '1.5', '1e-9'])} {k}"
    if m == "repeat":
        return f"packing repeat {rng.choice(['2', '10', '100', '1000'])}"
    if m == "columns":
        return f"packing columns {rng.choice(['1', '2', '4', '5', '8', '10', '20'])} {k}"
    if m == "kind":
        return f"packing kind {rng.choice(['2', '-1', 'x', '1.5', '0.5', '01', '1e0'])} {k}"
    if m == "width":
        return f"packing width {rng.choice(['0', '-1', 'nan', 'inf', '1e300', '1e-300', '0.01', 'abc', '', '0.16 0.2', '4.9e-324', '0.05'])}"
    if m == "version":
        return f"packing version {rng.choice(['v2', 'v0', 'vx', '', 'v1 extra'])}"
    if m == "scale":
        return f"packing scale {rng.choice(['1e-6', '1e-3', '10', '1e3', '1e6'])}"
    if m == "garbage":
        return "packing garbage " + enc(rng.choice(["hello", "1 2 3 4 5 6 7 8 nan", "0 999 1e400 0 0.004 0 0 0 0",
                                                      "0 998 0.05 0.1 0.005 0 0 0 0 # c", "\x01\x02", "0,1,0.05,0.1,0.005,0,0,0,0",
                                                      "# width 0.5", "0 997 0.05 0.1 -0.005 0 0 0 0", "  ", "\t0 996 0.05 0.1 0.005 0 0 0 0"]))
    if m == "raw":
        return f"packing raw {rng.choice(['crlf', 'bom', 'blank', 'nul', 'tabs', 'no-newline', 'cr'])}"
    return f"packing {m}"


def packing_invalid(mut, arg):
    """Why a mutated packing is no valid packing (check must refuse it), or None when it may be."""
    a_ = arg.split()
    bad_num = lambda v: v.strip("'") in ("nan", "inf", "-inf", "abc", "", "1e400")
    if mut == "dup": return "two grains at one position"
    if mut == "overlap" and float(a_[0]) < 0.05: return "two grains at (nearly) one position"
    if mut == "below" and float(a_[0]) >= 0.1: return f"a free grain {a_[0]} m below the floor"
    if mut in ("field", "wall-field"):
        if bad_num(a_[1]): return f"{a_[0]} = {a_[1]}"
        if a_[0] == "r" and a_[1] in ("-1", "0", "-0", "-1e300", "4.9e-324", "1e300"): return f"radius {a_[1]}"
        if a_[0] in ("x", "y") and a_[1] in ("1e300", "-1e300", "1e19"): return f"{a_[0]} = {a_[1]}"
    if mut == "x" and a_[0] in ("1e300", "-1e300"): return f"x = {a_[0]}"
    if mut == "above" and a_[0] == "1e300": return "y = 1e300"
    if mut == "columns" and a_[0] in ("1", "2", "4", "5", "8", "10", "20"): return f"a row of {a_[0]} columns"
    if mut == "kind" and a_[0] in ("2", "-1", "x", "1.5", "0.5"): return f"kind {a_[0]}"
    if mut == "width" and arg in ("0", "-1", "nan", "inf", "abc", "", "4.9e-324", "1e-300", "1e300"): return f"width {arg!r}"
    if mut == "garbage" and dec(arg) in ("hello", "\x01\x02", "0 999 1e400 0 0.004 0 0 0 0", "1 2 3 4 5 6 7 8 nan",
                                         "0 997 0.05 0.1 -0.005 0 0 0 0"): return f"a line {dec(arg)!r}"
    if mut == "raw" and arg == "nul": return "a NUL byte"
    return None


def k_packing(C, args):
    mut, _, arg = args.partition(" ")
    text = packing_text(mut, arg)
    if text is None:
        C.fail("bad spec", f"no packing mutation '{args}'"); return
    write(C, "pack.txt", text)
    write(C, "s.ini", f"extends = {SMALL}\n\n[initializer]\nfile = pack.txt\n")
    C.begin()
    chk = C.cli("check", "s.ini", "--calibrate", "0")
    if not C.common(chk, ["pack.txt", "s.ini"]) or chk.rc != 0:
        return
    check_oracles(C, chk.out)
    why = packing_invalid(mut, arg)
    if why:
        C.fail("invalid packing accepted", f"check accepts a packing with {why}")
    run_and_validate(C, "s.ini", names=["pack.txt"])


# ---------------------------------------------------------------- kind: matrix
def matrix_text(C, mut, arg):
    x = C.sub(arg)
    where = lambda e: mini_matrix(extra_matrix=f"where = {e}\n")
    if mut == "parens":
        n = int(float(x)); return where("(" * n + "mu > 0" + ")" * n)
    if mut == "not":
        n = int(float(x)); return where("not " * n + "(mu > 0)")
    if mut == "minus":
        n = int(float(x)); return where("mu > " + "-" * n + "1")
    if mut == "chain":
        n = int(float(x)); return where("mu" + " + 0" * n + " > 0")
    if mut == "func":
        n = int(float(x)); return where("abs(" * n + "mu" + ")" * n + " > 0")
    if mut == "expect-parens":
        n = int(float(x))
        return mini_matrix(tail=f"\n[expect.deep]\nvalue = {'(' * n}run.simulated_s{')' * n}\nmin = 0\nreason = deep\n")
    if mut == "where":
        return where(x)
    if mut == "axis":
        return mini_matrix(axes=f"[axis.mu]\ncontact.mu = {x}\n")
    if mut == "cells":
        n = int(float(x)); m = max(2, n // 10)
        return mini_matrix(axes=f"[axis.mu]\ncontact.mu = linspace(0.1, 0.9, {m})\n\n[axis.kn]\ncontact.kn = linspace(1e7, 1e8, 10)\n")
    if mut == "cell":  # a key set for every cell (of the small layer or the demo)
        base, _, kv = x.partition(" ")
        key, _, val = kv.partition("=")
        val = C.safe(val)
        return mini_matrix(scenario=BASES[base], extra_matrix=f"{key} = {val}\n")
    if mut == "cell-axis":  # a hostile value beside a default one
        base, _, kv = x.partition(" ")
        key, _, val = kv.partition("=")
        val = C.safe(val)
        return mini_matrix(scenario=BASES[base], axes=f"[axis.mu]\ncontact.mu = 0.3, 0.5\n\n[axis.fz]\n{key} = {val}\n")
    if mut == "name":
        return mini_matrix(extra_matrix=f"name = {x}\n")
    if mut == "labels":
        return mini_matrix(axes=f"[axis.mu]\ncontact.mu = 0.3, 0.5\nlabels = {x}\n")
    if mut == "axis-name":
        return mini_matrix(axes=f"[axis.{x}]\ncontact.mu = 0.3, 0.5\n")
    if mut == "bad-key":
        return mini_matrix(extra_matrix=f"{x} = 1\n")
    if mut == "title":
        return mini_matrix().replace("title = fuzz mini", f"title = {x}")
    if mut == "threads":
        return mini_matrix(extra_matrix=f"threads = {x}\n")
    if mut == "stages":
        return stage_matrix(x)
    if mut == "expect":
        return mini_matrix(tail="\n[expect.x]\n" + x.replace(";", "\n") + "\n")
    if mut == "override":
        return mini_matrix(tail="\n[override.o]\n" + x.replace(";", "\n") + "\n")
    if mut == "encoding":
        t = mini_matrix()
        return {"bom": "\ufeff" + t, "crlf": t.replace("\n", "\r\n"), "dup-key": t.replace("run.duration = 2e-4", "run.duration = 2e-4\nrun.duration = 2e-4"),
                "big": t + ("# " + "x" * 1021 + "\n") * 5120, "cr": t.replace("\n", "\r")}.get(x)
    if mut == "smoke":
        t = open(SMOKE).read().replace("scenario = ../demo.ini", f"scenario = {BASES['demo']}").replace(
            "scenario = ../prepare-paper-packing.ini", f"scenario = {PREPARE}")
        return t + "\n" + x.replace(";", "\n") + "\n"
    return None


def stage_matrix(v):
    pack = (f"[stage.pack]\nscenario = {PREPARE}\ninitializer.count = 30\ninitializer.width = 0.1\n"
            "initializer.deposit_time = 0.01\ninitializer.settle_time = 0\ninitializer.shake_time = 0\n"
            "initializer.relax_time = 0\nrun.duration = 0\n")
    extra = {"ok": "initializer.file = ${pack}/packing.txt\n", "missing-ref": "initializer.file = ${nope}/packing.txt\n",
             "bad-file": "initializer.file = ${pack}/../../../fzesc.txt\n", "self": "initializer.file = ${pack}/packing.txt\n",
             "cycle": "initializer.file = ${pack}/packing.txt\n", "escape": "initializer.file = ${pack}/packing.txt\n"}.get(v, "")
    if v == "self":
        pack += "initializer.file = ${pack}/x.txt\n"
    if v == "cycle":
        pack = pack.replace("run.duration = 0\n", "run.duration = 0\nrun.title = ${main}\n")
    if v == "escape":
        pack = pack.replace("run.duration = 0\n", "run.duration = 0\nrun.save_packing = ../../fzesc.txt\n")
    if v == "bad-save":
        extra = "initializer.file = ${pack}/packing.txt\n"
        pack = pack.replace("run.duration = 0\n", "run.duration = 0\nrun.save_packing = /dev/null\n")
    return mini_matrix(extra_matrix=extra, tail="\n" + pack)


MATRIX_AXES = ["linspace(0.1, 0.9, 10000)", "range(0, 1, 1e-300)", "range(0, 1, 0)", "range(1, 0, 0.1)",
               "range(0, 1, -0.1)", "logspace(1e-300, 1e300, 10000)", "linspace(0, 1, 1e19)", "linspace(0, 1, -1)",
               "linspace(nan, 1, 3)", "range(0, inf, 1)", "0.3, 0.3", "", ",", "0.3,,0.5", "range(", "linspace(0.1, 0.9)",
               "0.3; 0.5", "nan, inf", "4.9e-324, 0.5", "1e300, 0.5", "logspace(0, 1, 3)", "logspace(-1, 1, 3)",
               "range(0.1, 0.5, 0.2)", "linspace(0.1, 0.5, 2.5)", "range(0, 1e300, 1)", "(0.3), 0.5",
               "range(0.1, 0.3, 4.9e-324)", "0.3, " * 5000 + "0.9", "linspace(0.1,0.9,9223372036854775807)",
               "range(0, 1, 0.1) , 2", "\"0.3\", 0.5", "0x1, 0.5"]
MATRIX_WHERE = ["mu >", "mu > > 0", "(mu > 0", "mu > 0)", "nope > 0", "mu == \"x\"", "1/0 > 0", "log(-1) > 0",
                "mu ^ 1e300 > 0", "pi", "status == 1", "mu > 0 and", "", "mu = 0.3", "max() > 0", "max(mu) > 0",
                "sqrt(mu, mu) > 0", "mu >= 0.4", "mu < 0", "\"a\" + 1 > 0", "mu > 1e400", "0", "1"]
MATRIX_NAMES = ["../../fzesc-{mu}", "/tmp/fzesc-{mu}", "@ROOT@/abs/fzesc-{mu}", "a/{mu}", "{mu}/..", "{nope}", "{",
                "}", "x" * 300 + "{mu}", "..", "cell", "a b {mu}", "{mu}{mu}", "-{mu}", ".{mu}", "{mu}\\n",
                "\u00fc{mu}", "{mu}#", "con{mu}", "logs{mu}"]
MATRIX_LABELS = ["../../fzesc, b", "a/b, c", "., ..", "x, x", "\u00fc, \u65e5\u672c", "/tmp/fzesc-a, b", "a",
                 "a, b, c", ", b", "x" * 300 + ", b", "-a, -b", "matrix.csv, b", "logs, main"]
MATRIX_BAD_KEYS = ["foo.bar", "contact.nonexistent", "contact.mu", "matrix.title", "scenario2", ".x", "a..b",
                   "run.title.x", "diagnostic.../../fzesc.plugin", "diagnostic.a/b.plugin", "stage", "replica",
                   "initializer.file"]
MATRIX_EXPECTS = ["value = run.simulated_s;min = 0", "value = run.simulated_s;min = 0;reason = x;kind = nope",
                  "value = nonexistent.figure;min = 0;reason = x", "value = run.simulated_s;reason = x",
                  "kind = scaling;value = run.simulated_s;along = mu;reason = x",
                  "kind = scaling;value = run.simulated_s;along = nope;rel_tol = 0.1;reason = x",
                  "outcome = failed;reason = x", "outcome = failed;message = blow-up;reason = x",
                  "value = run.simulated_s;min = nan;reason = x", "value = run.simulated_s;equals = 1e300;rel_tol = inf;reason = x",
                  "kind = threshold;value = run.simulated_s;along = mu;at = 0.4;below_max = 1;above_min = 0;reason = x",
                  "kind = monotonic;value = run.simulated_s;along = mu;direction = sideways;reason = x",
                  "value = 1/0;min = 0;reason = x", "value = run.simulated_s;min = 0;reason = " + "x" * 10000]
MATRIX_OVERRIDES = ["where = mu == 0.3;contact.kn = 2e8", "where = mu == 7;contact.kn = 2e8", "contact.kn = 2e8",
                    "where = mu == 0.3;contact.mu = 0.4", "where = mu == 0.3;fluid.level = 1e30",
                    "where = mu == 0.3;diagnostic.snapshots.folder = ../../fzesc", "where = mu == 0.3;nope.x = 1",
                    "where = mu == 0.3;run.save_packing = ../../fzesc.txt"]


AXIS_NAMES = ["pi", "status", "not", "max", "a b", "", "../x", "mu.x", "1mu", "\u00fc", "cell", "stage", "x" * 300]
MATRIX_TITLES = ["a\nb", "#", "x" * 5000, "\u00fc", "\x01", " ", "a\\", "\\xzz", "a\\nb"]
MATRIX_ONLY = ["", "*", "[", "../..", "mu0.3", "main/*", "nope", "\x01"]


def gen_matrix(rng):
    m = rng.choice(["parens", "parens", "not", "minus", "chain", "func", "expect-parens", "where", "where", "axis",
                    "axis", "axis", "cells", "cell", "cell", "cell", "cell-axis", "cell-axis", "set", "set", "name",
                    "name", "labels", "axis-name", "bad-key", "title", "threads", "stages", "expect", "override",
                    "encoding", "smoke", "jobs", "only"])
    if m in ("parens", "not", "minus", "chain", "func", "expect-parens"):
        return f"matrix {m} {rng.choice(['1', '10', '100', '1000', '10000', '100000'])}"
    if m == "where":
        return f"matrix where {enc(rng.choice(MATRIX_WHERE))}"
    if m == "axis":
        return f"matrix axis {enc(rng.choice(MATRIX_AXES))}"
    if m == "cells":
        return f"matrix cells {rng.choice(['1000', '10000', '50000', '100000', '100010', '1e6'])}"
    if m in ("cell", "cell-axis", "set"):
        base = rng.choice(["small", "demo"])
        key = rng.choice([k for k in sorted(keys_of(base)) if k != "contact.mu"])
        return f"matrix {m} {base} {key}={enc(value_for(rng, base, key))}"
    if m == "name":
        return f"matrix name {enc(rng.choice(MATRIX_NAMES))}"
    if m == "labels":
        return f"matrix labels {enc(rng.choice(MATRIX_LABELS))}"
    if m == "axis-name":
        return "matrix axis-name " + enc(rng.choice(AXIS_NAMES))
    if m == "bad-key":
        return f"matrix bad-key {rng.choice(MATRIX_BAD_KEYS)}"
    if m == "title":
        return "matrix title " + enc(rng.choice(MATRIX_TITLES))
    if m == "threads":
        return f"matrix threads {rng.choice(['0', '-1', '1000000', 'abc', '1e300', '2'])}"
    if m == "stages":
        return f"matrix stages {rng.choice(['ok', 'missing-ref', 'bad-file', 'self', 'cycle', 'escape', 'bad-save'])}"
    if m == "expect":
        return f"matrix expect {enc(rng.choice(MATRIX_EXPECTS))}"
    if m == "override":
        return f"matrix override {enc(rng.choice(MATRIX_OVERRIDES))}"
    if m == "encoding":
        return f"matrix encoding {rng.choice(['bom', 'crlf', 'dup-key', 'big', 'cr'])}"
    if m == "smoke":
        return "matrix smoke " + enc(rng.choice(["", "[axis.x]\ncontact.kn = linspace(1e7, 1e8, 10000)",
                                                "[expect.y]\nvalue = (((((((((((compaction.phi0)))))))))))\nmin = 0\nreason = r",
                                                "[axis.gamma]\ndriver.gamma = 0.1, 1e300", "[axis.lv]\nfluid.level = 0.1, 1e30"]))
    if m == "jobs":
        return f"matrix jobs {rng.choice(['0', '-1', '1000000', 'abc', '2'])}"
    return "matrix only " + enc(rng.choice(MATRIX_ONLY))


def k_matrix(C, args):
    mut, _, arg = args.partition(" ")
    arg = dec(arg)
    opts, run_opts = [], ["-j", "1"]
    if mut == "set":
        base, _, kv = arg.partition(" ")
        key, _, val = C.sub(kv).partition("=")
        text, opts = mini_matrix(scenario=BASES[base]), ["--set", f"{key}={C.safe(val)}"]
    elif mut == "jobs":
        text, run_opts = mini_matrix(), ["-j", arg]
    elif mut == "only":
        text, opts = mini_matrix(), ["--only", arg]
    else:
        text = matrix_text(C, mut, arg)
    if text is None:
        C.fail("bad spec", f"no matrix mutation '{args}'"); return
    write(C, "m.ini", text)
    C.begin()
    r = C.cli("matrix", "m.ini", "--list", "--out", C.out("mout"), *opts, timeout=T_LIST)
    if not C.common(r, ["m.ini"], what="matrix --list: ", hang_s=T_LIST):
        return
    cells = len(re.findall(r"^  \S+\s+\S+\s+(?:pending|completed|done|failed|blocked|crashed)", r.out, re.M))
    if r.rc == 0 and r.wall > LIST_FAST_S:
        C.fail("slow matrix --list", f"--list of {cells} cells took {r.wall:.1f} s (> {LIST_FAST_S:.0f} s)")
    if r.rc != 0 or cells > 6 or cells == 0 or mut == "smoke" or list_estimate(r.out) > 10:
        return
    r = C.cli("matrix", "m.ini", *run_opts, "--out", "mout", *opts, timeout=T_MATRIX)
    if not C.common(r, ["m.ini", "mout"], what="matrix: ", hang_s=T_MATRIX, clear="cells completed" not in r.out):
        return
    # (a file an upstream stage should make but does not: validation cannot know it beforehand)
    validate_matrix(C, "mout", upstream_file=mut == "stages" and arg in ("bad-file", "bad-save"))


def list_estimate(out):
    """The longest estimate `matrix --list` gives (seconds; 0 when it gives none)."""
    est = 0
    for m in re.finditer(r"est(?:imated|\.)\s+(?:(\d+)d\s*)?(\d+):(\d+):(\d+)", out):
        est = max(est, int(m.group(1) or 0) * 86400 + int(m.group(2)) * 3600 + int(m.group(3)) * 60 + int(m.group(4)))
    return est


def validate_matrix(C, mout, upstream_file=False):
    try:
        cells = json.load(open(C.path(mout, "matrix.json"))).get("cells", [])
    except (OSError, ValueError):
        cells = []
    for c in cells:
        st, err = c.get("status", ""), c.get("error", "")
        name = f"{c.get('stage')}/{c.get('cell')}"
        log = ""
        try:
            with open(C.path(mout, "logs", c.get("stage", ""), c.get("cell", "") + ".txt"), "rb") as f:
                log = error_text(f.read(4 << 20).decode(errors="replace"))
        except OSError:
            pass
        d = C.path(mout, c.get("dir") or "")
        s = summary_status(d) if c.get("dir") else None
        s = s if isinstance(s, str) else None
        if st == "crashed" or re.search(r"killed by SIG|internal error|exit 3\b|std::|bad_alloc", (err or "") + log):
            C.fail("matrix cell crashed", f"cell {name}: {st}: {short(err or log, 200)}")
        elif st == "failed" and not (s and s.startswith("failed at t")) and not upstream_file:
            C.fail("check/run disagreement", f"matrix validation accepts cell {name}, its run refuses: "
                                             f"{short(s or err or log, 200)}")


# ---------------------------------------------------------------- kind: force
FORCE_TARGETS = ["file", "userdir", "dirlink", "filelink", "dangling", "prevrun", "matrixdir", "emptydir",
                 "dot", "nested-userdir", "userdir-noforce", "file-noforce", "prevrun-noforce", "userdir-matrix",
                 "file-matrix", "prevrun-matrix", "dirlink-matrix"]
FORCE_WHAT = {"file": "a regular file", "userdir": "a user's folder", "dirlink": "a symlink to a user's folder",
              "filelink": "a symlink to a user's file", "dangling": "a dangling symlink", "matrixdir": "a matrix folder",
              "dot": "the current folder (--out .)", "nested-userdir": "a folder inside a user's folder",
              "prevrun": "a previous run folder", "emptydir": "an empty folder"}


def user_files(paths):
    """path -> content hash of every file the user has under `paths` (through a top-level link)."""
    out = {}
    for q in paths:
        if os.path.islink(q):
            out[q] = ("link", os.readlink(q))
        if os.path.isdir(q):
            for dp, dns, fns in os.walk(q):
                for n in fns:
                    f = os.path.join(dp, n)
                    out[f] = fingerprint(f)
        elif os.path.isfile(q):
            out[q] = fingerprint(q)
    return out


def k_force(C, args):
    t = args.strip()
    mode = t.rsplit("-", 1)[1] if t.endswith(("-noforce", "-matrix")) else "force"
    kind = t[:-len(mode) - 1] if mode != "force" else t
    if kind not in FORCE_WHAT:
        C.fail("bad spec", f"no force target '{t}'"); return

    def user(d):
        os.makedirs(os.path.join(d, "sub"), exist_ok=True)
        open(os.path.join(d, "notes.txt"), "w").write("a user's notes\n")
        open(os.path.join(d, "sub", "data.csv"), "w").write("t,x\n0,1\n")
    cwd, out, p = C.dir, "target", C.path("target")
    if kind == "file":
        open(p, "w").write("a user's file\n")
    elif kind in ("userdir", "nested-userdir"):
        user(p)
        out = "target/sub" if kind == "nested-userdir" else out
    elif kind == "dirlink":
        user(C.path("userdata")); os.symlink("userdata", p)
    elif kind == "filelink":
        open(C.path("userfile"), "w").write("a user's file\n"); os.symlink("userfile", p)
    elif kind == "dangling":
        os.symlink("nowhere", p)
        C.allowed.add(C.path("nowhere"))  # (a run folder made through the link is no write outside)
    elif kind == "emptydir":
        os.makedirs(p)
    elif kind == "dot":
        user(C.path("cwd")); cwd, out = C.path("cwd"), "."
    elif kind == "prevrun":
        r = call([CLI, "run", SMALL, "--set", f"run.duration={a.run_duration}", "--out", p, "--quiet"], C.dir, T_RUN)
        if r.rc != 0:
            C.fail("fixture", f"the previous run did not complete: {short(error_text(r.out))}"); return
    elif kind == "matrixdir":
        write(C, "m0.ini", mini_matrix())
        r = call([CLI, "matrix", "m0.ini", "-j", "1", "--out", p], C.dir, T_MATRIX)
        if r.rc != 0:
            C.fail("fixture", f"the matrix did not complete: {short(error_text(r.out))}"); return
    if mode == "matrix":
        write(C, "m.ini", mini_matrix())
    C.outs.append(os.path.normpath(os.path.join(cwd, out)))
    protected = [q for q in (p, C.path("userdata"), C.path("userfile"), C.path("cwd")) if os.path.lexists(q)]
    C.allowed.update(protected)
    before = user_files(protected)
    C.begin()
    if mode == "matrix":
        argv = [CLI, "matrix", C.path("m.ini"), "-j", "1", "--out", out]
    else:
        argv = [CLI, "run", SMALL, "--set", f"run.duration={a.run_duration}", "--out", out] + \
            (["--force"] if mode == "force" else []) + ["--quiet"]
    C.cmds.append(f"cd {shq(cwd)} && " + " ".join(shq(x) for x in argv))
    r = call(argv, cwd, T_RUN if mode != "matrix" else T_MATRIX)
    C.scan()
    if not C.common(r, [out, "target", "--force"]):
        return
    after = user_files(protected)
    lost = sorted(os.path.relpath(q, C.dir) for q, v in before.items() if after.get(q) != v)
    what = f"{argv[1]} --out {out}{' --force' if mode == 'force' else ''}"
    if kind == "prevrun" and mode == "force":
        if r.rc != 0 or summary_status(p) != "completed":
            C.fail("--force refuses a run folder", f"{what}: exit {r.rc}: {short(error_text(r.out), 200)}")
        return
    if kind in ("dangling", "emptydir"):
        return  # (nothing of the user's to lose; a link followed shows as a write outside)
    if lost:
        C.fail("data loss", f"{what}: {FORCE_WHAT[kind]} replaced or deleted ({', '.join(lost[:4])}; exit {r.rc})")
    elif r.rc == 0:
        C.fail("data loss" if mode == "force" else "used a user's folder",
               f"{what} on {FORCE_WHAT[kind]} exited 0 (it is no run folder{' of its own' if mode == 'matrix' else ''})")


def gen_force(rng):
    return "force " + rng.choice(FORCE_TARGETS)


# ---------------------------------------------------------------- kind: resume
REF = {}
RESUME_DURATION, RESUME_INTERVAL = "0.05", "0.01"
TITLES = ["a\n[run]\nduration = 9", "a\r\n[run]\r\nduration = 9", "a#b", "#", "a;b", "a=b", '"q"', "'q'",
          "\u00fc \u65e5\u672c", "\x01\x1b[31m", "a\\nb", "\\", "\\x41", "x" * 5000, " padded ", "[run]",
          "$(touch fzesc-sh)", "a\tb", "Demo: narrow paper layer", "", "a\\", "\u202eevil", "%s%n"]


def reference_run():
    if "csv" not in REF:
        d = os.path.join(WORK, "ref-resume")
        shutil.rmtree(d, ignore_errors=True)
        r = call([CLI, "run", SMALL, "--set", f"run.duration={RESUME_DURATION}", "--set",
                  f"run.checkpoint_interval={RESUME_INTERVAL}", "--out", d, "--quiet"], WORK, 120)
        REF["csv"] = {f: open(os.path.join(d, f), "rb").read() for f in os.listdir(d) if f.endswith(".csv")} \
            if r.rc == 0 else None
    return REF["csv"]


def k_resume(C, args):
    how, _, title = args.partition(" ")
    sig, early = how.split("-")[0], how.endswith("-early")
    title = C.sub(dec(title))
    C.out("out")
    C.begin()
    argv = [CLI, "run", SMALL, "--set", f"run.title={title}", "--set", f"run.duration={RESUME_DURATION}",
            "--set", f"run.checkpoint_interval={RESUME_INTERVAL}", "--out", "out", "--quiet"]
    C.cmds.append(C.cmd_line(argv) + f" & sleep {'0.01' if early else '0.2'}; kill -{sig} $!; wait; {shq(CLI)} resume out")
    t0 = time.monotonic()
    p = call(argv, C.dir, 0, popen_only=True)
    ck = C.path("out", "checkpoint.bin")
    while time.monotonic() - t0 < 20 and p.poll() is None and not os.path.exists(C.path("out", "log.txt") if early else ck):
        time.sleep(0.002)
    time.sleep(0.0 if early else 0.05)
    if p.poll() is None:
        p.send_signal(getattr(signal, "SIG" + sig))
    r = finish_proc(p, argv, 30, t0)
    C.scan()
    if r.timed_out:
        C.fail("hang", f"no end within 30 s of SIG{sig}"); return
    if r.rc == 0:
        validate_run(C, r, "out", accepted=True, string_key=False)
        return  # (it ended before the signal)
    if r.signal not in (None, getattr(signal, "SIG" + sig)) or (r.rc > 2 and r.rc not in (128 + getattr(signal, "SIG" + sig), 130)):
        C.fail("crash" if r.signal else f"exit {r.rc}", f"run stopped by SIG{sig}: exit {r.rc}: {short(error_text(r.out))}")
        return
    st = summary_status(C.path("out"))
    if sig != "KILL" and not early and not (isinstance(st, str) and st.startswith("interrupted")):
        C.fail("interrupted run's status", f"after SIG{sig}: status {st!r}: {short(error_text(r.out), 160)}")
    if not os.path.exists(ck):
        if sig != "KILL" and not early:
            C.fail("no checkpoint", f"SIG{sig} left no checkpoint.bin")
        rm(C.path("out"))  # (a SIGKILL before the first checkpoint: nothing to resume)
        return
    t_before = summary(C.path("out")).get("title")
    r2 = C.cli("resume", "out", "--quiet", timeout=T_RUN)
    if not C.common(r2, ["out"], what="resume: ", hang_s=T_RUN):
        return
    st2 = summary_status(C.path("out"))
    if r2.rc != 0 or st2 != "completed":
        C.fail("resume failed", f"resume after SIG{sig}: exit {r2.rc}, status {st2!r}: {short(error_text(r2.out), 200)}")
        return
    S = summary(C.path("out"))
    if t_before is not None and S.get("title") != t_before:
        C.fail("resume changed the title", f"{t_before!r} -> {S.get('title')!r}")
    ref = reference_run()
    if ref:
        for f, data in sorted(ref.items()):
            q = C.path("out", f)
            if not os.path.exists(q) or open(q, "rb").read() != data:
                C.fail("resume differs", f"{f} differs from the uninterrupted run's"); break
    c3 = C.cli("check", "out/resolved.ini", "--calibrate", "0")
    if C.common(c3, ["resolved.ini"]) and c3.rc != 0:
        C.fail("resolved.ini round trip", f"the resumed run's resolved.ini does not check: {short(error_text(c3.out), 200)}")


def gen_resume(rng):
    return f"resume {rng.choice(['TERM', 'TERM', 'INT', 'KILL', 'TERM-early'])} {enc(rng.choice(TITLES))}"


# ---------------------------------------------------------------- the campaign
KIND_FN = {"set": k_set, "text": k_text, "special": k_special, "packing": k_packing, "matrix": k_matrix,
           "force": k_force, "resume": k_resume}
GEN = {"text": gen_text, "special": gen_special, "packing": gen_packing, "matrix": gen_matrix,
       "force": gen_force, "resume": gen_resume}


def expand(spec):
    """`sweep BASE VALUE`: one set case per real key of BASE; any other SPEC: itself."""
    if spec.startswith("sweep "):
        _, base, val = spec.split(" ", 2)
        return [f"set {base} {k}={val}" for k, (t, _) in sorted(keys_of(base).items()) if t == "real"]
    return [spec]


def read_specs(path, bare):
    out = []
    for line in open(path, encoding="utf-8"):
        line = line.rstrip("\n")
        if bare:
            line = line.split("#")[0].strip()
            if line:
                out.append(("set base " + enc(line), True))
        elif line.strip() and not line.lstrip().startswith("#"):
            out += [(x, True) for x in expand(line.strip())]
    return out


specs = []
if a.case:
    specs = [(x, True) for s in a.case for x in expand(s)]
else:
    if a.regressions and os.path.exists(a.regressions):
        specs += read_specs(a.regressions, bare=True)
    if a.file_regressions and os.path.exists(a.file_regressions):
        specs += [s for s in read_specs(a.file_regressions, bare=False) if s[0].split(" ", 1)[0] in KINDS]
    if "set" in KINDS:
        rng = random.Random(a.seed)
        specs += [(gen_set(rng), False) for _ in range(a.count)]
        specs += [(f"set base {enc(s)}", False) for s in ("foo.bar=1", "diagnostic.x.plugin=", "contact.plugin=none",
                                                      "fluid.plugin=nonexistent")]
    for kind in KINDS:
        if kind in GEN and a.cases:
            rng = random.Random(f"{a.seed}-{kind}")
            specs += [(GEN[kind](rng), False) for _ in range(a.cases)]
    if a.sample is not None:
        fixed = [s for s in specs if s[1]]
        rand = [k for k, s in enumerate(specs) if not s[1]]
        keep = set(random.Random(a.seed).sample(rand, min(a.sample, len(rand))))
        specs = fixed + [s for k, s in enumerate(specs) if k in keep]

t_start = time.monotonic()
fails, counts, seconds, runs, kept = [], {}, {}, 0, 0
failures_file = open(os.path.join(WORK, "failures.txt"), "w")
for n, (spec, forced) in enumerate(specs):
    kind = spec.split(" ", 1)[0]
    C = Case(spec)
    t_case = time.monotonic()
    C.force_run = forced and kind == "set"
    try:
        KIND_FN[kind](C, spec.split(" ", 1)[1] if " " in spec else "")
    except Exception as e:  # (a fuzzer bug: reported, never hidden)
        import traceback
        C.fail("fuzzer error", f"{type(e).__name__}: {e} {traceback.format_exc(limit=-2).strip().splitlines()[-2:]}")
    try:
        C.end()
    except Exception as e:
        C.fail("fuzzer error", f"end: {type(e).__name__}: {e}")
    counts[kind] = counts.get(kind, 0) + 1
    seconds[kind] = seconds.get(kind, 0) + time.monotonic() - t_case
    runs += C.ran
    for f in C.fails:
        fails.append(f)
        failures_file.write(f"{f.kind}/{f.oracle}\t{enc(f.spec)}\t{f.detail}\t{f.repro}\n")
    failures_file.flush()
    if C.fails and kept < a.keep:
        kept += 1
    else:
        rmtree_safe(C.root)
    if (n + 1) % 250 == 0:
        print(f"  ... {n + 1}/{len(specs)} cases, {len(fails)} failures, {time.monotonic() - t_start:.0f} s", flush=True)

wall = time.monotonic() - t_start
groups = {}
for f in fails:
    groups.setdefault((f.kind, f.oracle), []).append(f)
for (kind, oracle), fs in sorted(groups.items()):
    print(f"FAIL {kind} / {oracle}: {len(fs)} case(s)")
    for f in fs[:a.show]:
        print(f"  - {short(f.detail, 300)}")
        print(f"      repro: {short(f.repro, 600)}")
        print(f"      case:  {f.spec if len(f.spec) < 300 else short(f.spec, 300)}   (folder {f.where})")
    if len(fs) > a.show:
        print(f"  ... and {len(fs) - a.show} more (all in {os.path.join(WORK, 'failures.txt')})")
print(f"{len(specs)} cases ({', '.join(f'{k} {v} in {seconds[k]:.0f} s' for k, v in counts.items())}), {runs} short runs, "
      f"{wall:.0f} s: {len(fails)} failures in {len(groups)} groups")
sys.exit(1 if fails else 0)
