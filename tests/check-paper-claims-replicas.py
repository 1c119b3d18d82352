#!/usr/bin/python3
"""CTest paper_claims_replicas: tools/paper-claims --fig3 DIR --claims DIR --long DIR (issue 28: the
DPP claims with packings as replicas) on synthetic matrix folders whose answers are known by
construction, so that every verdict is checked, both ways.

Fig. 3 folder: the HPP cells only count (Gamma 0.05 .. 0.3 x A, 0.1 % below Gamma = 0.15, 2 %
from it, the rate falling as exp(-t / 1.5 s)): threshold and 'the rate falls' pass. Its DPP cells
are 'completed' without a summary or series: read, they would crash the tool.
Claims folder: the cells of scenarios/matrices/paper-claims.ini's `where` (fast: 5 kappa0 x
Gamma 0.2, 0.25 x A, plus Gamma 0.3 at 6.1e-11; production: 4 cells; faster: 2), each on 3
packings (replicas s12345, s777, s2026 at 1.03, 0.97, 1.00 of the rate: a 3 % spread). The
sublayer rate is 1.3e-3 kappa0 / 6.1e-11 1/s (+-1 % from cell to cell), against Eq. 21's
1.3e-3 kappa0 / 6.1e-11 (ratio_self = rate / Eq. 21); phi_sub linear in t; u_front 0.96 of Eq. 25
(0.052 m/s at 6.1e-11), inside its band [0.88, 1.15]; production 0.99 and faster 1.01 of fast's
rates (within the 3 % spread). Long folder (10 s, one axis pack): the same at 6.1e-11, phi_sub
linear to 5 s, crossings 5.15, 4.85, 5.0 s, episodes and P'(y) equal to their models.
Good data: all 13 claims pass, and the presets table says every figure is within the spread.
Then one folder per break, each failing its own claim(s) and leaving every other one passing:
  hpp_linear  HPP linear in t                        -> HPP: the rate falls
  eq21        Eq. 21 at 6.1e-11 1/1.3 of the rate    -> Eq. 21 (Fig. 3b) and Eq. 21 at each kappa0
  same        fast Gamma 0.3 A 0.431cm rate 1.5x (its own Eq. 21 too) -> the same rate across Gamma, A
  linear      phi_sub's rate doubling after 1.75 s at Gamma 0.2 A 0.0431cm -> the rate is constant
  long_kink   the 10 s runs' rate halving after 2.5 s                     -> the rate is constant
  band        u_front 1.2 of Eq. 25 at Gamma 0.25 A 0.0431cm (past the band, within 25 %) -> front speed
  crossing    no crossing in the s777 10 s run       -> the front crosses
  episode     the episodes of s2026 (10 s) end 30 % late -> episode ends
  profile     P'(y) of s12345 (10 s) 20 % of sigma0 off  -> P'(y)
  collapse    kappa0 1.5e-11 Gamma 0.2 rates 1.5x (its own Eq. 21 too) -> collapse across Gamma
  collapse_a  kappa0 1.5e-11 A 0.431cm rates 1.5x against the same Eq. 21 -> collapse across A, Eq. 21 per kappa0
  exponent    rates as kappa0^0.5                    -> the exponent, Eq. 21 per kappa0
  preset      fast's bulk rate at kappa0 3.1e-12 1.15x (5 spreads) -> that presets row '**no**', 19 of 20
  erupt       kappa0 6.1e-12's s777 layer rising 0.2 m/s from 1 s -> the Fig. 4 rows, naming the eruption
A claims cell running (no summary) makes its claims pending, naming its group; a 10 s cell running makes
the 10 s claims pending; no --long: the 10 s rows 'pending: no --long folder'; --long without
--claims and --claims with --fig4 are refused; --out writes the table; --insert / --check round trip.

  check-paper-claims-replicas.py SOURCE_DIR WORK_DIR
"""
import json
import math
import os
import shutil
import subprocess
import sys

src, work = sys.argv[1], sys.argv[2]
tool = os.path.join(src, "tools", "paper-claims")
PHI0, K0, UP = 0.45, 6.1e-11, 0.052
KAPPAS = [6.1e-11, 3.1e-12, 6.1e-12, 1.5e-11, 3.05e-11]
GAMMAS = [0.25, 0.2, 0.3]
AS = [(0.000431, "0.0431cm"), (0.00431, "0.431cm")]
PACKS = [("s12345", "../data/paper-packing-f0.4.txt", 1.03), ("s777", "../data/paper-packing-f0.4-s777.txt", 0.97),
         ("s2026", "../data/paper-packing-f0.4-s2026.txt", 1.0)]
PRESETS = {"production": 0.99, "fast": 1.0, "faster": 1.01}
HEAD = ["t", "phi", "dphi_rel", "phi_sub", "height"]


def axis(name, key, values, labels, replica=False):
    return {"name": name, "keys": [key], "labels": labels, "values": values, "replica": replica, "stage": "main"}


def write_matrix(folder, title, axes, cells):
    """cells: (name, values, summary or None, series rows (t, phi, dphi_rel[, phi_sub]) or None, status)."""
    rows = []
    for name, values, summary, series, status in cells:
        d = os.path.join("main", name)
        os.makedirs(os.path.join(folder, d), exist_ok=True)
        if summary is not None:
            with open(os.path.join(folder, d, "summary.json"), "w") as f:
                json.dump(summary, f)
        if series:
            with open(os.path.join(folder, d, "compaction.csv"), "w") as f:
                f.write(",".join(HEAD[:len(series[0])]) + "\n")
                f.writelines(",".join(repr(x) for x in r) + "\n" for r in series)
        rows.append({"cell": name, "dir": d, "stage": "main", "status": status, "values": values})
    with open(os.path.join(folder, "matrix.json"), "w") as f:
        json.dump({"title": title, "axes": axes, "cells": rows, "matrix": "synthetic"}, f)


def fig3(folder, brk=""):
    cells = []
    for g in [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]:
        for a, al in AS:
            ts = [0.05 * k for k in range(121)]
            c = 0.02 if g >= 0.15 - 1e-9 else 0.001
            if c > 0.01 and brk != "hpp_linear":
                phi = [PHI0 * (1 - c * (1 - math.exp(-t / 1.5)) / (1 - math.exp(-4))) for t in ts]
            else:
                phi = [PHI0 * (1 - c * t / 6) for t in ts]
            end = [p for t, p in zip(ts, phi) if t >= 5.8]
            s = {"compaction": {"dphi_rel_end_mean": (sum(end) / len(end) - PHI0) / PHI0},
                 "performance": {"init_wall_s": 1.0, "run_wall_s": 99.0}, "liquefy": {"commit": "abcdef123456"}}
            v = {"gamma": g, "A": a}
            cells.append((f"hpp-G{g}-A{al}", dict(v, mode="hpp"), s, [(t, p, (p - PHI0) / PHI0) for t, p in zip(ts, phi)],
                          "completed"))
            cells.append((f"dpp-G{g}-A{al}", dict(v, mode="dpp"), None, None, "completed"))
    write_matrix(folder, "synthetic Fig. 3", [
        axis("gamma", "driver.gamma", ["0.05", "0.1", "0.15", "0.2", "0.25", "0.3"], ["0.05", "0.1", "0.15", "0.2", "0.25", "0.3"]),
        axis("A", "driver.amplitude", ["0.0431e-2", "0.431e-2"], [al for _, al in AS]),
        axis("mode", "fluid.model", ["hpp", "dpp"], ["hpp", "dpp"])], cells)


def front(up, u, crossing=-1.0, late=1.0, off=0.0):
    ys = [0.01 + 0.02 * k for k in range(14)]
    top = 0.28
    model_end = [y / up for y in ys]
    sig = [9000 * (top - y) for y in ys]
    prof = {"times_s": [1.0, 3.0], "sigma0_pa": sig}
    for k, t in enumerate((1.0, 3.0)):
        model = [9000 * (top - max(y, up * t)) for y in ys]
        prof[f"t{k}"] = {"time_s": t, "measured_pa": [m + off * max(sig) for m in model], "model_passed_pa": model}
    return {"height0_m": top,
            "predicted": {"u_front_passed_phi_m_per_s": up, "u_front_band_m_per_s": [0.88 * up, 1.15 * up]},
            "measured": {"u_front_m_per_s": u, "u_front_threshold_range_m_per_s": [0.8 * u, u], "crossing_time_s": crossing},
            "episodes": {"y_m": ys, "end_s": [m * late for m in model_end], "model_end_passed_s": model_end},
            "profiles": prof}


def summary(rate, eq21, up, u, dur, bulk=1.0, **kw):
    part = lambda f: {"rate_per_s": -f * rate, "ratio_self": f * rate / eq21}  # noqa: E731
    return {"compaction": {"dphi_rel_end_mean": -0.8 * rate * min(dur, 5) / PHI0,
                           "rates": {"window_s": [0.5, 3.0], "sublayer": dict(part(1.0), ratio_nominal=1.1 * rate / eq21),
                                     "bulk": part(0.95 * bulk), "layer": part(1.2),
                                     "surface": {"rate_m_per_s": -0.3 * rate, "ratio_self": 0.97 * rate / eq21}}},
            "front": front(up, u, **kw),
            "performance": {"init_wall_s": 0.5, "run_wall_s": 119.5}, "liquefy": {"commit": "abcdef123456"}}


def series(rate, dur, flat=99.0, kink=None, erupt=False):
    """phi_sub = phi0 - rate t until flat; kink (t0, factor): the rate times factor after t0;
    the height 0.28 m, or (erupt) rising at 0.2 m/s from 1 s (past 1 cm in the sample at 1.10 s)."""
    rows = []
    for i in range(int(round(dur / 0.05)) + 1):
        t = 0.05 * i
        te = min(t, flat)
        s = PHI0 - rate * te - ((kink[1] - 1) * rate * max(0.0, te - kink[0]) if kink else 0.0)
        phi = PHI0 - 0.8 * rate * te
        rows.append((t, phi, (phi - PHI0) / PHI0, s, 0.28 + (0.2 * max(0.0, t - 1.0) if erupt else 0.0)))
    return rows


def exists(preset, k, g, a):  # paper-claims.ini's where
    return (k == K0 or g <= 0.25) and (preset == "fast" or (g == 0.25 and k == K0) or (
        preset == "production" and a == 0.000431 and ((k == 3.1e-12 and g == 0.25) or (k == 1.5e-11 and g == 0.2))))


def claims_matrix(folder, brk=""):
    cells = []
    for preset, pf in PRESETS.items():
        for k in KAPPAS:
            for g in GAMMAS:
                for a, al in AS:
                    if not exists(preset, k, g, a):
                        continue
                    for pl, path, f in PACKS:
                        eq21 = 1.3e-3 * k / K0
                        rate = 1.3e-3 * (k / K0) ** (0.5 if brk == "exponent" else 1.0) * f * pf * (
                            1 + 0.01 * (GAMMAS.index(g) - AS.index((a, al))))
                        if brk == "eq21" and k == K0:
                            eq21 /= 1.3
                        if (brk == "same" and k == K0 and g == 0.3 and al == "0.431cm") or (
                                brk == "collapse" and k == 1.5e-11 and g == 0.2):
                            rate, eq21 = 1.5 * rate, 1.5 * eq21
                        if brk == "collapse_a" and k == 1.5e-11 and al == "0.431cm":
                            rate *= 1.5
                        key = k == K0 and g == 0.25 and al == "0.0431cm"
                        u = (1.2 if brk == "band" and key else 0.96) * UP * k / K0 * f
                        bulk = 1.15 if brk == "preset" and preset == "fast" and k == 3.1e-12 else 1.0
                        kink = (1.75, 2.0) if brk == "linear" and k == K0 and g == 0.2 and al == "0.0431cm" else None
                        cells.append((f"{preset}-k{k}-G{g}-A{al}-{pl}", {"pack": path, "preset": preset, "kappa": k,
                                                                         "gamma": g, "A": a},
                                      summary(rate, eq21, UP * k / K0, u, 3.0, bulk),
                                      series(rate, 3.0, kink=kink, erupt=brk == "erupt" and k == 6.1e-12 and pl == "s777"),
                                      "completed"))
    write_matrix(folder, "synthetic claims", [
        axis("pack", "initializer.file", [p for _, p, _ in PACKS], [x for x, _, _ in PACKS], True),
        axis("preset", "run.title", list(PRESETS), list(PRESETS)),
        axis("kappa", "permeability.kappa0", [f"{k:g}" for k in KAPPAS], [f"{k:g}" for k in KAPPAS]),
        axis("gamma", "driver.gamma", [str(g) for g in GAMMAS], [str(g) for g in GAMMAS]),
        axis("A", "driver.amplitude", ["0.0431e-2", "0.431e-2"], [al for _, al in AS])], cells)


def long_matrix(folder, brk=""):
    cells = []
    for pl, path, f in PACKS:
        rate = 1.3e-3 * f
        s = summary(rate, 1.3e-3, UP, 0.96 * UP * f, 10.0, crossing=-1.0 if brk == "crossing" and pl == "s777" else 5 * f,
                    late=1.3 if brk == "episode" and pl == "s2026" else 1.0,
                    off=0.2 if brk == "profile" and pl == "s12345" else 0.0)
        kink = (2.5, 0.5) if brk == "long_kink" else None
        cells.append((f"fast-k6.1e-11-G0.25-A0.0431cm-10s-{pl}", {"pack": path}, s, series(rate, 10.0, 5.0, kink),
                      "completed"))
    write_matrix(folder, "synthetic 10 s runs",
                 [axis("pack", "initializer.file", [p for _, p, _ in PACKS], [x for x, _, _ in PACKS], True)], cells)


def run(*args):
    return subprocess.run([tool, *args], capture_output=True, text=True)


def claims(*args):
    """-> ({claim: verdict}, stdout)."""
    p = run(*args)
    if p.returncode != 0:
        sys.exit(f"paper-claims {' '.join(args)} exited {p.returncode}: {p.stderr}")
    rows = {}
    for line in p.stdout.splitlines():
        if line.startswith("| cell |"):
            break  # the presets table, below the claims
        if line.startswith("| ") and not line.startswith("| claim") and not line.startswith("|---"):
            cols = [c.strip() for c in line.strip("|").split(" | ")]
            rows[cols[0]] = cols[-2]
    return rows, p.stdout


def rows_like(rows, prefix):
    return [c for c in rows if c.startswith(prefix)]


def expect(what, rows, fails=(), pending=()):
    """Each claim starting with a prefix in fails must FAIL, in pending be pending, the others pass."""
    for prefix in list(fails) + list(pending):
        if len(rows_like(rows, prefix)) != 1:
            errors.append(f"{what}: not one claim starting '{prefix}' ({list(rows)})")
    for claim, verdict in rows.items():
        if any(claim.startswith(p) for p in fails):
            ok = "FAIL" in verdict
        elif any(claim.startswith(p) for p in pending):
            ok = "pending" in verdict and "FAIL" not in verdict
        else:
            ok = verdict.startswith("pass") and "pending" not in verdict
        if not ok:
            want = "FAIL" if any(claim.startswith(p) for p in fails) else (
                "pending" if any(claim.startswith(p) for p in pending) else "pass")
            errors.append(f"{what}: '{claim}' is '{verdict}', expected {want}")


EQ21, SAME, LIN = "DPP: the initial rate is Eq. 21's", "DPP: the same initial rate", "DPP: the initial rate is constant"
SPEED, CROSS = "front speed, Eq. 25 (Fig. 3", "the front crosses the layer"
EPI, PROF = "episode ends at the probes' depths", "P'(y) against Eq. 27"
COLL, COLL_A = "Fig. 4: one κ0's curves collapse (across Γ", "Fig. 4: one κ0's curves collapse (across A)"
EQ4, SC = "Fig. 4: the rate at each κ0 is Eq. 21's", "Fig. 4: the rate scales with κ0"
BREAKS = {"hpp_linear": ["HPP: the rate falls"], "eq21": [EQ21, EQ4], "same": [SAME], "linear": [LIN],
          "long_kink": [LIN], "band": [SPEED], "crossing": [CROSS], "episode": [EPI], "profile": [PROF],
          "collapse": [COLL], "collapse_a": [COLL_A, EQ4], "exponent": [SC, EQ4], "preset": [],
          "erupt": [COLL, COLL_A, EQ4, SC]}

shutil.rmtree(work, ignore_errors=True)
errors = []
F3, C, L = (os.path.join(work, x) for x in ("fig3", "claims", "long"))
fig3(F3)
claims_matrix(C)
long_matrix(L)
good, out = claims("--fig3", F3, "--claims", C, "--long", L)
if len(good) != 13:
    errors.append(f"expected 13 claims, got {len(good)}: {list(good)}")
expect("good data", good)
for want in ["Γ 0.25 A 0.0431cm: 1.30e-03 ± 3.90e-05 1/s, 1.00 ± 0.03 (nominal 1.10 ± 0.03)",  # Eq. 21, Fig. 3
             "Γ 0.25 A 0.0431cm: 5.00 ± 0.15 s (3 of 3 cross; 1.00)", "A 0.431cm: exponent 1.00 over 5 κ0",
             "Γ 0.25 A 0.0431cm, 10 s: 1.00 ± 0.00", "Γ 0.25 A 0.0431cm s777: 0.07 m: 4.04 / 4.04 s",
             "13 of 13 claims pass", "claims: 84/84; 10 s runs: 3/3",
             "fast: 20 of 20 figures within the packings' spread; faster: 10 of 10 figures within the packings' spread.",
             "| κ0 3.1e-12 Γ 0.25 A 0.0431cm | sublayer rate | 6.54e-05 ± 1.96e-06 | fast: 6.61e-05 ± 1.98e-06 | +1.0% | 3.0% | yes |",
             "| fast κ0 6.1e-11 Γ 0.25 A 0.0431cm, 10 s | 3/3 | 1.30e-03 ± 3.90e-05 |",
             "| fast κ0 3.1e-12 Γ 0.2 A 0.431cm | 3/3 |", "| HPP Γ 0.15 A 0.431cm |"]:
    if want not in out:
        errors.append(f"good data: no '{want}' in the output")
if "DPP Γ" in out:
    errors.append("the Fig. 3 folder's DPP cells appear in the output")
for brk, fails in BREAKS.items():
    f3, c, lg = F3, C, L
    if brk == "hpp_linear":
        f3 = os.path.join(work, "fig3-" + brk)
        fig3(f3, brk)
    elif brk in ("long_kink", "crossing", "episode", "profile"):
        lg = os.path.join(work, "long-" + brk)
        long_matrix(lg, brk)
    else:
        c = os.path.join(work, "claims-" + brk)
        claims_matrix(c, brk)
    rows, out = claims("--fig3", f3, "--claims", c, "--long", lg)
    expect(brk, rows, fails)
    if brk == "preset":
        row = [x for x in out.splitlines() if x.startswith("| κ0 3.1e-12 Γ 0.25 A 0.0431cm | bulk rate |")]
        others = [x for x in out.splitlines() if x.startswith("| κ0 ") and x.endswith("| **no** |")]
        if len(row) != 1 or not row[0].endswith("| **no** |") or others != row:
            errors.append(f"preset: the bulk rate at κ0 3.1e-12 should be the one '**no**': {others}")
        if "fast: 19 of 20 figures within the packings' spread" not in out:
            errors.append("preset: the presets' heading does not say 19 of 20")
    if brk == "erupt" and "κ0 6.1e-12 A 0.0431cm: the layer erupts in Γ 0.2 (s777: +0.40 m from 1.10 s)" not in out:
        errors.append("erupt: the Fig. 4 rows do not name the eruption (packing, rise, onset)")


def with_status(folder, copy, name, status):
    """copy of folder with cell name at status (its summary and series removed)."""
    shutil.copytree(folder, copy)
    with open(os.path.join(copy, "matrix.json")) as f:
        m = json.load(f)
    for cell in m["cells"]:
        if cell["cell"] == name:
            cell["status"] = status
            for x in ("summary.json", "compaction.csv"):
                os.remove(os.path.join(copy, cell["dir"], x))
    with open(os.path.join(copy, "matrix.json"), "w") as f:
        json.dump(m, f)


# a claims cell still running: every claim that needs it pending, naming its group and how many of its packings completed
part = os.path.join(work, "claims-running")
with_status(C, part, "fast-k6.1e-11-G0.25-A0.0431cm-s777", "running")
rows, out = claims("--fig3", F3, "--claims", part, "--long", L)
need = [EQ21, SAME, LIN, SPEED, COLL, COLL_A, EQ4, SC]
expect("a claims cell running", rows, pending=need)
for prefix in need:
    for claim in rows_like(rows, prefix):
        if "κ0 6.1e-11 Γ 0.25 A 0.0431cm fast (2/3 packings)" not in rows[claim]:
            errors.append(f"a claims cell running: '{claim}' is '{rows[claim]}', expected it to name the group")
if not rows.get(SC, "").startswith("pending") or "fast: pending" not in out or "| 2/3 |" not in out:
    errors.append("a claims cell running: the exponent should be pending, the presets pending, the group 2/3")
# a 10 s cell running: the claims that read the 10 s runs pending
part = os.path.join(work, "long-running")
with_status(L, part, "fast-k6.1e-11-G0.25-A0.0431cm-10s-s2026", "running")
rows, _ = claims("--fig3", F3, "--claims", C, "--long", part)
expect("a 10 s cell running", rows, pending=[LIN, SPEED, CROSS, EPI, PROF])
# no --long: the rows of the 10 s runs pending on it
rows, _ = claims("--fig3", F3, "--claims", C)
expect("no --long", rows, pending=[CROSS, EPI, PROF])
for prefix in (CROSS, EPI, PROF):
    for claim in rows_like(rows, prefix):
        if rows[claim] != "pending: no --long folder":
            errors.append(f"no --long: '{claim}' is '{rows[claim]}', expected 'pending: no --long folder'")
# refusals
for args, want in ((["--long", L], "--long needs --claims"), (["--claims", C, "--fig4", C], "--claims replaces --fig4")):
    p = run("--fig3", F3, *args)
    if p.returncode == 0 or want not in p.stderr:
        errors.append(f"{' '.join(args)}: expected a refusal '{want}', got {p.returncode} {p.stderr!r}")
# --out writes the table that would be printed
dest = os.path.join(work, "claims.md")
p = run("--fig3", F3, "--claims", C, "--long", L, "--out", dest)
if p.returncode != 0 or not os.path.exists(dest) or open(dest).read() != claims("--fig3", F3, "--claims", C, "--long", L)[1]:
    errors.append(f"--out did not write the table: {p.returncode} {p.stderr}")
# --insert fills the marked block; --check then passes, and fails once the data change
doc = os.path.join(work, "doc.md")
with open(doc, "w") as f:
    f.write("before\n<!-- BEGIN paper-claims -->\nstale\n<!-- END paper-claims -->\nafter\n")
check = lambda c: run("--fig3", F3, "--claims", c, "--long", L, "--check", doc)  # noqa: E731
if check(C).returncode == 0:
    errors.append("--check passed on a stale table")
p = run("--fig3", F3, "--claims", C, "--long", L, "--insert", doc)
text = open(doc).read()
if p.returncode != 0 or not (text.startswith(f"before\n<!-- BEGIN paper-claims --fig3 {F3} --claims {C} --long {L} -->\n")
                             and text.endswith("<!-- END paper-claims -->\nafter\n") and "| threshold Γc, HPP" in text):
    errors.append(f"--insert wrote an unexpected document ({p.returncode} {p.stderr}):\n{text[:300]}")
if check(C).returncode != 0:
    errors.append("--check failed right after --insert")
p = check(os.path.join(work, "claims-exponent"))
if p.returncode == 0 or "not current" not in p.stderr:
    errors.append(f"--check passed on other data: {p.stderr}")
if errors:
    print("\n".join(errors))
    sys.exit(1)
print(f"paper-claims --claims: {len(good)} claims pass on the constructed data; each of {len(BREAKS)} breaks fails "
      "its claims; pending, refusals, --out, --insert and --check as expected")
