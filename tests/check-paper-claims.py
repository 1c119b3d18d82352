#!/usr/bin/python3
"""CTest paper_claims: tools/paper-claims on synthetic Fig. 3 and Fig. 4 matrix folders whose
answers are known by construction, so that every verdict is checked, both ways.

Fig. 3 folder: Gamma 0.05 .. 0.3 x A {0.0431, 0.431 cm} x {hpp, dpp}, 6 s each, phi0 = 0.45.
  - compaction at the end: 0.1 % below Gamma = 0.15, 2 % from it -> Gamma_c = 0.15: pass.
  - HPP from Gamma_c: phi(t) = phi0 (1 - c (1 - exp(-t / 1.5 s))): the rate falls: pass.
  - DPP from Gamma = 0.2: linear at -1e-3 1/s until 5 s (then flat); Eq. 21 says -1.05e-3
    (ratio 0.95): pass; the same rate in every cell: pass.
  - front: u_front 0.05 m/s against Eq. 25's 0.052 (0.96): pass; crossing 5.2 s: pass;
    episodes end as the model says: pass; P'(y) equal to the model: pass.
Fig. 4 folder: kappa0 at five values x Gamma x A, rates proportional to kappa0 (exponent 1,
collapse exact, Eq. 21 exact), the front as above: pass.
Then one folder per claim with that one thing broken (Gamma_c moved to 0.25, HPP linear, a DPP
rate doubling after 1.5 s, Eq. 21 off by 30 %, one cell's rate 1.5x, the front at 0.07 m/s, no
crossing, an episode ending late, a profile 20 % off; in Fig. 4 rates going as kappa0^0.5, one
Gamma's rates 1.3x, Eq. 21 off by 30 %, the front at 0.07 m/s): that claim must FAIL. A replica that compacts at
Gamma = 0.1 must fail the threshold; cells not completed make their claims pending, and a Fig. 4
run part way shows its figures so far (the exponent over the kappa0 of one Gamma and A) unjudged.

  check-paper-claims.py SOURCE_DIR WORK_DIR
"""
import json
import math
import os
import shutil
import subprocess
import sys

src, work = sys.argv[1], sys.argv[2]
tool = os.path.join(src, "tools", "paper-claims")
GAMMAS = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
AS = ["0.0431cm", "0.431cm"]
PHI0 = 0.45


def write_matrix(folder, title, axes, cells):
    os.makedirs(folder, exist_ok=True)
    rows = []
    for name, values, summary, compaction in cells:
        d = os.path.join("main", name)
        os.makedirs(os.path.join(folder, d), exist_ok=True)
        with open(os.path.join(folder, d, "summary.json"), "w") as f:
            json.dump(summary, f)
        with open(os.path.join(folder, d, "compaction.csv"), "w") as f:
            extra = len(compaction[0]) == 4 if compaction else False  # (t, phi, phi_bulk, height)
            f.write("t,phi,dphi_rel" + (",phi_bulk,height" if extra else "") + "\n")
            for row in compaction:
                t, phi = row[0], row[1]
                f.write(f"{t!r},{phi!r},{(phi - PHI0) / PHI0!r}" + (f",{row[2]!r},{row[3]!r}" if extra else "") + "\n")
        rows.append({"cell": name, "dir": d, "stage": "main", "status": "completed", "values": values})
    with open(os.path.join(folder, "matrix.json"), "w") as f:
        json.dump({"title": title, "axes": axes, "cells": rows, "matrix": "synthetic"}, f)


def front_summary(u_meas, u_pred, crossing, late_episode, profile_off):
    ys = [0.01 + 0.02 * k for k in range(14)]
    top, y0 = 0.28, 0.0
    model_end = [(y - y0) / u_pred for y in ys]
    ends = [m * (1.3 if late_episode else 1.0) for m in model_end]
    sig = [9000 * (top - y) for y in ys]
    prof = {"times_s": [1.0, 3.0], "sigma0_pa": sig}
    for k, t in enumerate((1.0, 3.0)):
        yf = y0 + u_pred * t
        model = [9000 * (top - max(y, yf)) for y in ys]
        prof[f"t{k}"] = {"time_s": t, "measured_pa": [m + profile_off * max(sig) for m in model],
                         "model_passed_pa": model}
    return {"phi0": PHI0, "height0_m": top,
            "predicted": {"u_front_passed_phi_m_per_s": u_pred, "u_front_phi_c_option_m_per_s": 0.03},
            "measured": {"u_front_m_per_s": u_meas, "u_front_se_m_per_s": 0.001, "phi0_bulk": 0.445,
                         "phi0_passed": 0.446, "phi_c_passed": 0.44, "crossing_time_s": crossing},
            "episodes": {"y_m": ys, "end_s": ends, "model_end_passed_s": model_end},
            "profiles": prof}


def fig3(folder, brk=""):
    """brk: the one thing broken (see the docstring), or '' for the good data."""
    cells = []
    gamma_c = 0.25 if brk == "threshold" else 0.15
    for g in GAMMAS:
        for a in AS:
            for mode in ("hpp", "dpp"):
                ts = [0.05 * k for k in range(121)]
                big = g >= gamma_c - 1e-9
                if mode == "hpp":
                    c = 0.02 if big else 0.001
                    if big and brk != "hpp_linear":
                        phi = [PHI0 * (1 - c * (1 - math.exp(-t / 1.5)) / (1 - math.exp(-4))) for t in ts]
                    else:
                        phi = [PHI0 * (1 - c * t / 6) for t in ts]
                else:
                    rate = -1e-3 if big else -PHI0 * 0.001 / 6
                    if brk == "same" and g == 0.3 and a == AS[1]:
                        rate *= 1.5
                    kink = brk == "dpp_kink" and g == 0.25
                    phi = [PHI0 + rate * min(t, 5) + (rate * max(0.0, min(t, 5) - 1.5) if kink else 0) for t in ts]
                end = [p for t, p in zip(ts, phi) if t >= 5.8]
                s = {"compaction": {"dphi_rel_end_mean": (sum(end) / len(end) - PHI0) / PHI0},
                     "performance": {"init_wall_s": 1.0, "run_wall_s": 99.0, "resumes": 1},
                     "liquefy": {"commit": "abcdef123456"}}
                if mode == "dpp":
                    s["front"] = front_summary(0.07 if brk == "front_speed" else 0.05, 0.052,
                                               -1 if brk == "crossing" else 5.2, brk == "episode",
                                               0.2 if brk == "profile" else 0.0)
                    s["front"]["predicted"]["compaction_rate_per_s"] = -1e-3 / (0.7 if brk == "eq21" else 1 / 1.05)
                cells.append((f"{mode}-G{g}-A{a}", {"gamma": g, "A": a, "mode": mode}, s, list(zip(ts, phi))))
    axes = [{"name": "gamma", "values": [str(g) for g in GAMMAS], "labels": [str(g) for g in GAMMAS]},
            {"name": "A", "values": ["0.0431e-2", "0.431e-2"], "labels": AS},
            {"name": "mode", "values": ["hpp", "dpp"], "labels": ["hpp", "dpp"]}]
    write_matrix(folder, "synthetic Fig. 3", axes, cells)


def fig4(folder, brk=""):
    cells = []
    kappas = [3.1e-12, 6.1e-12, 1.5e-11, 3.05e-11, 6.1e-11]
    for k in kappas:
        for g in (0.2, 0.25):
            for a in AS:
                rate = -1e-3 * (k / 6.1e-11) ** (0.5 if brk == "exponent" else 1.0)
                if brk == "collapse" and g == 0.25:
                    rate *= 1.3
                if brk == "dilate" and k == 1.5e-11 and g == 0.2 and a == AS[0]:
                    rate = 2e-4  # <phi> rises: the layer does not compact over the window
                ts = [0.05 * i for i in range(121)]
                phi = [PHI0 + rate * t for t in ts]
                # the bulk porosity as the layer's; the height sinking at the speed that gives the
                # same rate: (1 - phi0) / H0 |dH/dt| = |rate|
                H0 = 0.28
                comp = [(t, p, p, H0 + rate * t * H0 / (1 - PHI0)) for t, p in zip(ts, phi)]
                s = {"compaction": {"dphi_rel_end_mean": rate * 6 / PHI0},
                     "front": front_summary(0.07 if brk == "front4" else 0.05, 0.052, 5.2, False, 0.0)}
                s["front"]["predicted"]["compaction_rate_per_s"] = -1e-3 * k / 6.1e-11 * (1.3 if brk == "eq21_4" else 1)
                cells.append((f"k{k}-G{g}-A{a}", {"kappa": k, "gamma": g, "A": a}, s, comp))
    axes = [{"name": "kappa", "values": [str(k) for k in kappas], "labels": [str(k) for k in kappas]}]
    write_matrix(folder, "synthetic Fig. 4", axes, cells)


def claims(*args):
    p = subprocess.run([tool, *args], capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"paper-claims {' '.join(args)} exited {p.returncode}: {p.stderr}")
    rows = {}
    for line in p.stdout.splitlines():
        if line.startswith("| cell |"):
            break  # the table of cells, below the claims
        if line.startswith("| ") and not line.startswith("| claim") and not line.startswith("|---"):
            cols = [c.strip() for c in line.strip("|").split(" | ")]
            rows[cols[0]] = cols[-2]  # the verdict (the last column names the cells)
    return rows


shutil.rmtree(work, ignore_errors=True)
errors = []
F3, F4 = os.path.join(work, "good3"), os.path.join(work, "good4")
fig3(F3)
fig4(F4)
good = claims("--fig3", F3, "--fig4", F4)
shown = subprocess.run([tool, "--fig3", F3], capture_output=True, text=True).stdout
if "φ0 0.4460, φc 0.4400" not in shown:
    errors.append("the front row does not show the passed rows' φ0 and φc")
# the table of cells: the figures of a cell whose series are known (DPP: phi0 - 1e-3 t until
# 5 s, then flat; Delta phi / phi0 = -0.222 % per second), its wall time, resumes and build
row = [l for l in shown.splitlines() if l.startswith("| DPP Γ 0.25 A 0.0431cm |")]
want = "| DPP Γ 0.25 A 0.0431cm | -0.22, -0.44, -1.11, -1.11 % | -1.11 % | -1.00e-03 → "
if not row or not row[0].startswith(want) or not row[0].endswith("| 5.20 s | 100 s (1 resume) | abcdef1 |"):
    errors.append(f"the cells table's row: {row}, expected '{want}... | 5.20 s | 100 s (1 resume) | abcdef1 |'")
hpp = [l for l in shown.splitlines() if l.startswith("| HPP Γ 0.25 A 0.431cm |")]
d1 = -0.02 * (1 - math.exp(-1 / 1.5)) / (1 - math.exp(-4))
if not hpp or f"| {100 * d1:.2f}, " not in hpp[0] or "| — | 100 s" not in hpp[0]:
    errors.append(f"the cells table's HPP row: {hpp}, expected Δ at 1 s {100 * d1:.2f} % and no front")
if len(good) < 17:
    errors.append(f"expected 17 claims, got {len(good)}: {list(good)}")
for claim, verdict in good.items():
    if not verdict.startswith("pass"):
        errors.append(f"good data: '{claim}' is '{verdict}', expected pass")
# one thing broken per folder: that claim must fail
breaks3 = {"threshold": ["threshold Γc, HPP", "threshold Γc, DPP"], "hpp_linear": ["HPP: the rate falls"],
           "dpp_kink": ["DPP: the initial rate is constant"], "eq21": ["DPP: the initial rate is Eq. 21"],
           "same": ["DPP: the same initial rate"], "front_speed": ["front speed, Eq. 25 (Fig. 3"],
           "crossing": ["the front crosses the layer (Fig. 3"], "episode": ["episode ends at the probes' depths (Fig. 3"],
           "profile": ["P'(y) against Eq. 27 (Fig. 3"]}
breaks4 = {"exponent": ["Fig. 4: the rate scales"], "collapse": ["Fig. 4: the curves of one κ0 collapse"],
           "eq21_4": ["Fig. 4: the rate at each κ0"], "front4": ["front speed, Eq. 25 (Fig. 4"],
           "dilate": ["Fig. 4: the rate scales", "Fig. 4: the curves of one κ0 collapse", "Fig. 4: the rate at each κ0"]}
for brk, prefixes in list(breaks3.items()) + list(breaks4.items()):
    f3, f4 = F3, F4
    if brk in breaks3:
        f3 = os.path.join(work, "bad3-" + brk)
        fig3(f3, brk)
    else:
        f4 = os.path.join(work, "bad4-" + brk)
        fig4(f4, brk)
    rows = claims("--fig3", f3, "--fig4", f4)
    for prefix in prefixes:
        hit = [c for c in rows if c.startswith(prefix)]
        if not hit:
            errors.append(f"{brk}: no claim starting '{prefix}'")
        elif "FAIL" not in rows[hit[0]]:
            errors.append(f"{brk}: '{hit[0]}' is '{rows[hit[0]]}', expected FAIL")
# a front that never crossed (crossing_time_s = -1) reads so in the cells table
p = subprocess.run([tool, "--fig3", os.path.join(work, "bad3-crossing")], capture_output=True, text=True)
if not any(l.startswith("| DPP Γ 0.25 A 0.0431cm |") and "| not in the run |" in l for l in p.stdout.splitlines()):
    errors.append("the cells table does not say a front did not cross")
# a replica that compacts at Gamma = 0.1 (the second packing) breaks the threshold, and the row shows its range
rep = os.path.join(work, "replicas")
write_matrix(rep, "synthetic replicas", [], [
    ("hpp-G0.1-A0.0431cm", {"gamma": 0.1, "A": AS[0], "mode": "hpp"}, {"compaction": {"dphi_rel_end_mean": -0.005}},
     [(0.05 * k, PHI0) for k in range(121)])])
rows = claims("--fig3", F3, "--replicas", rep)
th = rows.get("threshold Γc, HPP (Fig. 3a)", "")
if "FAIL" not in th:
    errors.append(f"a replica compacting 0.5 % at Γ = 0.1: threshold '{th}', expected FAIL")
p = subprocess.run([tool, "--fig3", F3, "--replicas", rep], capture_output=True, text=True)
if "0.1: 0.10 % to 0.50 % (2)" not in p.stdout:
    errors.append("the threshold row does not show the replica range at Γ = 0.1")
# a folder that is not a matrix: refused naming it
p = subprocess.run([tool, "--fig3", os.path.join(work, "nowhere")], capture_output=True, text=True)
if p.returncode == 0 or "nowhere" not in p.stderr:
    errors.append(f"a missing --fig3 folder was not refused by name: {p.returncode} {p.stderr}")
# pending: the Gamma = 0.3 cells not completed: every claim that needs them says so
part = os.path.join(work, "part3")
shutil.copytree(F3, part)
with open(os.path.join(part, "matrix.json")) as f:
    m = json.load(f)
for c in m["cells"]:
    if c["values"]["gamma"] == 0.3:
        c["status"] = "pending"
with open(os.path.join(part, "matrix.json"), "w") as f:
    json.dump(m, f)
rows = claims("--fig3", part)
if "| HPP Γ 0.3 A 0.0431cm | pending |" not in subprocess.run([tool, "--fig3", part], capture_output=True, text=True).stdout:
    errors.append("the cells table does not list a pending cell as pending")
for claim in ("threshold Γc, HPP (Fig. 3a)", "HPP: the rate falls with time (Fig. 3a)",
              "DPP: the initial rate is constant (Fig. 3b)", "front speed, Eq. 25 (Fig. 3, Γ ≥ 0.2)"):
    if "pending" not in rows.get(claim, "") or "Γ 0.3" not in rows.get(claim, ""):
        errors.append(f"Γ = 0.3 not completed: '{claim}' is '{rows.get(claim)}', expected it pending on Γ 0.3")
# Fig. 4 part way (layer rates going as kappa0^0.5): completed, Gamma 0.25 A 0.0431cm at the
# lowest and highest kappa0, and Gamma 0.2 A 0.0431cm at the lowest and at 1.5e-11 with twice the
# layer rate (a fit mixing Gamma would have three kappa0 at Gamma 0.25). Their bulk porosity falls as kappa0 (Eq. 21's rate), their
# height sinks at 1.2x Eq. 21. No verdict yet; the rows show the figures so far: the exponents
# over the two points of Gamma 0.25, Eq. 21 at each kappa0 with its cell count, the collapse
# where a kappa0 has two cells
part4 = os.path.join(work, "part4")
shutil.copytree(os.path.join(work, "bad4-exponent"), part4)
with open(os.path.join(part4, "matrix.json")) as f:
    m = json.load(f)
keep = {(0.25, 3.1e-12): 1, (0.25, 6.1e-11): 1, (0.2, 3.1e-12): 2, (0.2, 1.5e-11): 2}  # -> layer-rate factor
for c in m["cells"]:
    v = c["values"]
    if not (v["A"] == AS[0] and (v["gamma"], v["kappa"]) in keep):
        c["status"] = "pending"
with open(os.path.join(part4, "matrix.json"), "w") as f:
    json.dump(m, f)
for (g, k), fac in keep.items():
    path = os.path.join(part4, "main", f"k{k}-G{g}-A{AS[0]}", "compaction.csv")
    with open(path, "w") as f:
        f.write("t,phi,dphi_rel,phi_bulk,height\n")
        for i in range(121):
            t = 0.05 * i
            phi = PHI0 - fac * 1e-3 * (k / 6.1e-11) ** 0.5 * t
            bulk = PHI0 - 1e-3 * k / 6.1e-11 * t
            height = 0.28 - 1.2e-3 * k / 6.1e-11 * t * 0.28 / (1 - PHI0)
            f.write(f"{t!r},{phi!r},{(phi - PHI0) / PHI0!r},{bulk!r},{height!r}\n")
rows = claims("--fig3", F3, "--fig4", part4)
out4 = subprocess.run([tool, "--fig3", F3, "--fig4", part4], capture_output=True, text=True).stdout
for claim in ("Fig. 4: the rate scales with κ0", "Fig. 4: the rate at each κ0 is Eq. 21's",
              "Fig. 4: the curves of one κ0 collapse"):
    if not rows.get(claim, "").startswith("pending"):
        errors.append(f"Fig. 4 part way: '{claim}' is '{rows.get(claim)}', expected pending")
want = f"so far at Γ 0.25 A {AS[0]}: exponent 0.50; bulk φ 1.00; height 1.00 over 2 κ0 (3.1e-12, 6.1e-11)"
if want not in out4:
    errors.append(f"Fig. 4 part way: the scaling row does not show '{want}'")
want = f"so far at Γ 0.2 A {AS[0]}: exponent 0.50; bulk φ 1.00; height 1.00 over 2 κ0 (3.1e-12, 1.5e-11)"
if want not in out4:
    errors.append(f"Fig. 4 part way: the scaling row does not show '{want}'")
r_k, p_k = 1e-3 * (3.1e-12 / 6.1e-11) ** 0.5 * 1.5, 1e-3 * 3.1e-12 / 6.1e-11  # the mean of 1x and 2x
want = (f"κ0 3.1e-12 so far: {r_k:.2e} against {p_k:.2e} 1/s ({r_k / p_k:.2f}; bulk φ 1.00; height 1.20; "
        "2 of 4 cells)")
if want not in out4:
    errors.append(f"Fig. 4 part way: the Eq. 21 row does not show '{want}'")
if "κ0 3.1e-12 so far: 100 % (2 of 4 cells)" not in out4:
    errors.append("Fig. 4 part way: the collapse row does not show κ0 3.1e-12's spread so far (100 %, 2 of 4 cells)")
# part way with a cell that dilates (kappa0 1.5e-11, Gamma 0.2 of the 'dilate' folder, with the
# others of its kappa0 pending): named, its kappa0 has no figure so far, the exponents leave it out
partd = os.path.join(work, "part4-dilate")
shutil.copytree(os.path.join(work, "bad4-dilate"), partd)
with open(os.path.join(partd, "matrix.json")) as f:
    m = json.load(f)
for c in m["cells"]:
    v = c["values"]
    if v["kappa"] == 1.5e-11 and not (v["gamma"] == 0.2 and v["A"] == AS[0]):
        c["status"] = "pending"
with open(os.path.join(partd, "matrix.json"), "w") as f:
    json.dump(m, f)
outd = subprocess.run([tool, "--fig3", F3, "--fig4", partd], capture_output=True, text=True).stdout
rows = claims("--fig3", F3, "--fig4", partd)
want = f"κ0 1.5e-11 so far: Γ 0.2 A {AS[0]} does not compact over [0.5, 2.5] s (d⟨φ⟩/dt +2.00e-04 1/s)"
if want not in outd:
    errors.append(f"Fig. 4 part way, a dilating cell: no '{want}'")
if f"so far at Γ 0.2 A {AS[0]}: exponent 1.00; bulk φ 1.00; height 1.00 over 4 κ0 (3.1e-12, 6.1e-12, 3.05e-11, 6.1e-11)" not in outd:
    errors.append("Fig. 4 part way, a dilating cell: the exponent at Γ 0.2 does not leave it out")
if not rows.get("Fig. 4: the rate scales with κ0", "").startswith("pending"):
    errors.append(f"Fig. 4 part way, a dilating cell: the scaling is '{rows.get('Fig. 4: the rate scales with κ0')}', expected pending")
# every cell completed (the good data): the judged exponent, and beside it the other measures'
good4 = subprocess.run([tool, "--fig3", F3, "--fig4", F4], capture_output=True, text=True).stdout
if "exponent 1.00 over 5 κ0; beside it, bulk φ 1.00, height 1.00" not in good4:
    errors.append("Fig. 4 completed: the scaling row does not show the bulk's and the height's exponents beside the judged one")
# every cell completed, one cell's surface rising (its phi and bulk still falling): the height's
# exponent is left out, not fitted through a mean pulled towards 0
rise = os.path.join(work, "good4-rising-surface")
shutil.copytree(F4, rise)
path = os.path.join(rise, "main", f"k1.5e-11-G0.2-A{AS[0]}", "compaction.csv")
with open(path, "w") as f:
    f.write("t,phi,dphi_rel,phi_bulk,height\n")
    for i in range(121):
        t, r = 0.05 * i, -1e-3 * 1.5e-11 / 6.1e-11
        f.write(f"{t!r},{PHI0 + r * t!r},{r * t / PHI0!r},{PHI0 + r * t!r},{0.28 + 1e-5 * t!r}\n")
risen = subprocess.run([tool, "--fig3", F3, "--fig4", rise], capture_output=True, text=True).stdout
if "exponent 1.00 over 5 κ0; beside it, bulk φ 1.00 |" not in risen:
    errors.append("Fig. 4 completed, a rising surface: the scaling row should show the bulk's exponent and not the height's")
# every cell completed, one of them dilating (the 'dilate' folder): the scaling fails, and beside
# it, unjudged, the exponent over the kappa0 whose cells all compact and at each Gamma and A
dil = subprocess.run([tool, "--fig3", F3, "--fig4", os.path.join(work, "bad4-dilate")],
                     capture_output=True, text=True).stdout
for want in ["unjudged, over the 4 κ0 whose cells all compact (3.1e-12, 6.1e-12, 3.05e-11, 6.1e-11): "
             "exponent 1.00 (bulk φ 1.00, height 1.00)",
             f"at Γ 0.2 A {AS[0]}: exponent 1.00; bulk φ 1.00; height 1.00 over 4 κ0 (3.1e-12, 6.1e-12, 3.05e-11, 6.1e-11)",
             f"at Γ 0.25 A {AS[1]}: exponent 1.00; bulk φ 1.00; height 1.00 over 5 κ0"]:
    if want not in dil:
        errors.append(f"Fig. 4 completed with a dilating cell: no '{want}'")
if "so far at" in dil:
    errors.append("Fig. 4 completed with a dilating cell: an exponent still says 'so far'")
# --insert fills a document's marked block; --check then passes, and fails once the data change
doc = os.path.join(work, "doc.md")
with open(doc, "w") as f:
    f.write("before\n<!-- BEGIN paper-claims -->\nstale\n<!-- END paper-claims -->\nafter\n")
check = lambda folder: subprocess.run([tool, "--fig3", folder, "--check", doc], capture_output=True, text=True)  # noqa: E731
if check(os.path.join(work, "good3")).returncode == 0:
    errors.append("--check passed on a stale table")
subprocess.run([tool, "--fig3", os.path.join(work, "good3"), "--insert", doc], check=True, capture_output=True)
text = open(doc).read()
if not (text.startswith("before\n<!-- BEGIN paper-claims --fig3 ") and text.endswith("<!-- END paper-claims -->\nafter\n")
        and "| threshold Γc, HPP (Fig. 3a) |" in text):
    errors.append(f"--insert wrote an unexpected document:\n{text[:300]}")
if check(os.path.join(work, "good3")).returncode != 0:
    errors.append("--check failed right after --insert")
p = check(os.path.join(work, "bad3-threshold"))
if p.returncode == 0 or "not current" not in p.stderr:
    errors.append(f"--check passed on other data: {p.stderr}")
if errors:
    print("\n".join(errors))
    sys.exit(1)
print(f"paper-claims: {len(good)} claims pass on the constructed data; each of {len(breaks3) + len(breaks4)} breaks fails its claim")
