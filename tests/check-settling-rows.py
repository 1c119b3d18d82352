#!/usr/bin/python3
"""CTest settling_rows: tools/settling-rows on a constructed DPP run folder whose answers are
known by construction, and its refusals.

The folder: 7 profile rows (y = 0.01 .. 0.13 m, spacing 0.02), sampled every 0.01 s over
[0, 3] s with a jitter of -5e-9 s (as a run's clock: 0.4999999941), so the window [0.5, 2.5] s
holds 201 samples. Inside it the rows settle at 1.0, 0.6, 1.0, 1.2, 1.4, 1.5 and 3.0 u_sy
(u_sy = 1e-4 m/s, summary.json's Eq. 22) with grad_ratio 1, 0.6, 1, 1, 1, 1 and 0.5; outside it
every row is at rest, so a window not applied shows. The rows the fluid carries are rows 0, 2, 3
and 4 (row 1: grad_ratio 0.6; row 5 is one of the top two): 4 rows at 1.15 u_sy on average. The
cuts of the thirds (h = 0.13 m) average the 3 rows about 0.0433 m (0.6, 1.0, 1.2) and 0.0867 m
(1.2, 1.4, 1.5): 31 %, 14 %, 54 % of the top row's 3.0 (a single interpolated row would give
29 %). P' falls linearly, 9000 Pa/m; phi is 0.44 except the top row's 0.9, capped at the run's
phi_max 0.85: Darcy's speed is kappa(phi) / eta * dP'/dy with kappa(phi) from the summary's
kappa(phi0) = 7e-11 m^2 at phi0 0.45. The layer's <phi> falls at 2e-4 1/s inside the window only
(2.00x Eq. 21's 1e-4); its height at 1.1 u_sy inside it.

  check-settling-rows.py SOURCE_DIR WORK_DIR
"""
import json
import math
import os
import shutil
import subprocess
import sys

src, work = sys.argv[1], sys.argv[2]
tool = os.path.join(src, "tools", "settling-rows")
shutil.rmtree(work, ignore_errors=True)
run = os.path.join(work, "run")
os.makedirs(run)
U = 1e-4
ys = [0.01 + 0.02 * k for k in range(7)]
speed = [1.0, 0.6, 1.0, 1.2, 1.4, 1.5, 3.0]
grad = [1.0, 0.6, 1.0, 1.0, 1.0, 1.0, 0.5]
phis = [0.44] * 6 + [0.9]


def inside(t):
    return 0.5 <= t + 1e-6 and t - 1e-6 <= 2.5


with open(os.path.join(run, "profiles.csv"), "w") as f:
    f.write("t,y,usx,usy,phi,P,grad_ratio,usx_rms\n")
    for i in range(301):
        t = 0.01 * i - 5e-9
        for y, sp, g, ph in zip(ys, speed, grad, phis):
            usy = -sp * U if inside(t) else 0.0
            f.write(f"{t!r},{y!r},0,{usy!r},{ph!r},{9000 * (0.15 - y)!r},{g if inside(t) else 0.0!r},0\n")
with open(os.path.join(run, "compaction.csv"), "w") as f:
    f.write("t,phi,height\n")
    for i in range(301):
        t = 0.01 * i - 5e-9
        tc = min(max(t, 0.5), 2.5) - 0.5  # the time spent inside the window
        f.write(f"{t!r},{0.45 - 2e-4 * tc!r},{0.28 - 1.1 * U * tc!r}\n")
with open(os.path.join(run, "summary.json"), "w") as f:
    json.dump({"front": {"phi0": 0.45, "kappa0_m2": 7e-11,
                         "predicted": {"u_sy_m_per_s": U, "compaction_rate_per_s": -1e-4}}}, f)
with open(os.path.join(run, "resolved.ini"), "w") as f:
    f.write("[fluid]\nplugin = dpp\neta = 0.001    # [Pa s] default\n\n"
            "[driver]\ngamma = 0.25\namplitude = 0.000431\n\n"
            "[permeability]\nplugin = kozeny-carman\nkappa0 = 6.1e-11    # [m^2]\nphi0 = 0.434\nphi_max = 0.85\n")


def kappa(phi):
    return 7e-11 * (phi / 0.45) ** 3 * ((1 - 0.45) / (1 - phi)) ** 2


errors = []
p = subprocess.run([tool, run], capture_output=True, text=True)
out = p.stdout
if p.returncode != 0:
    errors.append(f"settling-rows exited {p.returncode}: {p.stderr}")
d_low = -kappa(0.44) / 1e-3 * 9000 * 1e3  # mm/s
d_top = -kappa(0.85) / 1e-3 * 9000 * 1e3
wants = [
    "means over [0.5, 2.5] s (201 samples); Eq. 22: u_sy = 0.1000 mm/s",
    "(fluid dpp, kappa0 6.1e-11, Γ 0.25, A 0.000431)",
    f"| 0.010 | -0.1000 | 1.00 | 0.4400 | +1.00 | {d_low:+.4f} |",
    f"| 0.030 | -0.0600 | 0.60 | 0.4400 | +0.60 | {d_low:+.4f} |",
    f"| 0.130 | -0.3000 | 3.00 | 0.9000 | +0.50 | {d_top:+.4f} |",
    "Rows the fluid carries (∇P′/∇σ0 ≥ 0.9, below the top two): 4, u_s,y / u_sy 1.15 on average (1.00 to 1.40).",
    f"Darcy's speeds over the measured, summed over the rows below the top two: {5 * d_low / -0.52:.2f}.",
    "Top row (the surface grains): 3.00 × u_sy; the mean surface height sinks at 1.10 × u_sy. "
    "The layer's d⟨φ⟩/dt: -0.0002 1/s, 2.00 × Eq. 21's -0.0001.",
    "(to 0.130 m) give 31 %, 14 %, 54 %.",
]
for w in wants:
    if w not in out:
        errors.append(f"expected '{w}' in:\n{out}")
# another window: only part of the shaking inside it, so the means are diluted by the rows at rest
p = subprocess.run([tool, run, "--window", "0,1"], capture_output=True, text=True)
if "| 0.010 | -0.0505 | 0.50 |" not in p.stdout:  # 51 of 101 samples inside [0.5, 2.5]
    errors.append(f"--window 0,1: expected u_s,y -0.0505 mm/s at the lowest row:\n{p.stdout}")
# --out writes the same text to a file
md = os.path.join(work, "rows.md")
p = subprocess.run([tool, run, "--out", md], capture_output=True, text=True)
if p.returncode != 0 or not os.path.exists(md) or open(md).read() != out:
    errors.append(f"--out did not write the tables: {p.returncode} {p.stderr}")
# refusals, each naming what is wrong
empty = os.path.join(work, "empty")
os.makedirs(empty)
for args, needle in (([empty], "no profiles.csv"), ([run, "--window", "3.5,4"], "no rows in the window"),
                     ([run, "--window", "2,1"], "T1 must exceed T0"), ([run, "--window", "a"], "expected T0,T1")):
    p = subprocess.run([tool] + args, capture_output=True, text=True)
    if p.returncode == 0 or needle not in p.stderr:
        errors.append(f"{' '.join(args)}: expected exit 1 with '{needle}', got {p.returncode}: {p.stderr}")
# broken folders: each refused naming the file and what is wrong
def broken(name, edit):
    d = os.path.join(work, name)
    shutil.copytree(run, d)
    edit(d)
    return d


def write(path, text):
    with open(path, "w") as f:
        f.write(text)


cases = [
    (broken("header-only", lambda d: write(os.path.join(d, "profiles.csv"), "t,y,usx,usy,phi,P,grad_ratio\n")),
     "profiles.csv: no rows after the header"),
    (broken("no-usy", lambda d: write(os.path.join(d, "profiles.csv"), "t,y,phi,P,grad_ratio\n0,0.01,0.44,0,1\n")),
     "profiles.csv: no column usy"),
    (broken("blank-field", lambda d: write(os.path.join(d, "profiles.csv"),
                                           "t,y,usx,usy,phi,P,grad_ratio\n0.5,0.01,0,,0.44,0,1\n")),
     "profiles.csv: line 2: expected numbers"),
    (broken("no-phi", lambda d: write(os.path.join(d, "compaction.csv"), "t,height\n0,0.28\n")),
     "compaction.csv: no column t or phi"),
    (broken("nan-usy", lambda d: write(os.path.join(d, "summary.json"),
                                       '{"front": {"predicted": {"u_sy_m_per_s": NaN}}}')),
     "front.predicted.u_sy_m_per_s is nan"),
]
for d, needle in cases:
    p = subprocess.run([tool, d], capture_output=True, text=True)
    if p.returncode == 0 or needle not in p.stderr:
        errors.append(f"{os.path.basename(d)}: expected exit 1 with '{needle}', got {p.returncode}: {p.stderr}{p.stdout[:200]}")
# the grid-scale noise and the cyclic dilatancy: a copy with profiles.csv's P_sd (row k: 100 + 10 k
# Pa) and div_rms (0.02 1/s in every sample) and a drive of 4 Hz, <phi> oscillating by 1e-4 at
# 4 Hz and 2e-5 at 8 Hz about its trend, phi_sub by 3e-5 at 8 Hz only (its 4 Hz part: round-off,
# not checked); sigma0 at the base from
# grad_sigma0 9000 Pa/m and height0 0.14 m (1260 Pa: the bottom row's 100 Pa is 0.079 of it)
noisy = broken("noise", lambda d: None)
with open(os.path.join(noisy, "profiles.csv"), "w") as f:
    f.write("t,y,usx,usy,phi,P,grad_ratio,usx_rms,P_sd,div_rms\n")
    for i in range(301):
        t = 0.01 * i - 5e-9
        for k, (y, sp, g, ph) in enumerate(zip(ys, speed, grad, phis)):
            usy = -sp * U if inside(t) else 0.0
            f.write(f"{t!r},{y!r},0,{usy!r},{ph!r},{9000 * (0.15 - y)!r},{g if inside(t) else 0.0!r},0,"
                    f"{100 + 10 * k!r},0.02\n")
W = 2 * 3.141592653589793 * 4
with open(os.path.join(noisy, "compaction.csv"), "w") as f:
    f.write("t,phi,height,phi_sub\n")
    for i in range(3001):
        t = 0.001 * i
        f.write(f"{t!r},{0.45 - 2e-4 * t + 1e-4 * math.sin(W * t) + 2e-5 * math.cos(2 * W * t)!r},"
                f"0.28,{0.44 + 3e-5 * math.sin(2 * W * t)!r}\n")
with open(os.path.join(noisy, "summary.json"), "w") as f:
    json.dump({"drive": {"frequency_hz": 4.0},
               "front": {"phi0": 0.45, "kappa0_m2": 7e-11, "grad_sigma0_pa_per_m": 9000, "height0_m": 0.14,
                         "predicted": {"u_sy_m_per_s": U, "compaction_rate_per_s": -1e-4}}}, f)
p = subprocess.run([tool, noisy], capture_output=True, text=True)
amp = lambda a, m, ph: f"{m * W * a / (1 - ph):.3g}"  # noqa: E731
for w in ("| 0.010 | -0.1000 | 1.00 | 0.4400 | +1.00 | " + f"{d_low:+.4f} | 100 | 0.02 |",
          "the bottom row's P′ across x 100 Pa (s.d., 0.079 of σ0 at the base), its rms ∇·u_s 0.02 1/s; "
          "the rows below the top two: P′ s.d. 120 Pa, rms ∇·u_s 0.02 1/s on average",
          f"oscillates about its trend by ±1.00e-04 at the drive's frequency and ±2.00e-05 at twice it: "
          f"(dφ/dt)/(1 − φ), a mean ∇·u_s, of ±{amp(1e-4, 1, 0.45 - 2e-4 * 1.5)} and ±{amp(2e-5, 2, 0.45 - 2e-4 * 1.5)} 1/s",
          "The sublayer's φ (below the surface rows) oscillates about its trend by ±",
          f"and ±3.00e-05 at twice it: (dφ/dt)/(1 − φ), a mean ∇·u_s, of ±", f" and ±{amp(3e-5, 2, 0.44)} 1/s"):
    if w not in p.stdout:
        errors.append(f"noise and cyclic dilatancy: expected '{w}' in:\n{p.stdout}{p.stderr}")
if errors:
    print("\n".join(errors))
    sys.exit(1)
print(f"settling-rows: {len(wants)} figures as constructed; --window, --out and {4 + len(cases)} refusals as expected; "
      "the noise and the cyclic dilatancy")
