#!/usr/bin/python3
"""CTest settling_rows: tools/settling-rows on a constructed DPP run folder whose answers are
known by construction, and its refusals.

The folder: 7 profile rows (y = 0.01 .. 0.13 m), sampled every 0.01 s over [0, 3] s. Inside the
window [0.5, 2.5] s the five lower rows settle at u_sy (1e-4 m/s, summary.json's Eq. 22) with
dP'/dy = grad sigma0 (grad_ratio 1), the sixth at 1.5 u_sy and the top row at 3 u_sy
(grad_ratio 0.5); outside it every row is at rest, so a window not applied shows. P' falls
linearly, 9000 Pa/m, at phi = 0.44: Darcy's speed is kappa(0.44) / eta * 9000 with the
Kozeny-Carman law of the run's [permeability] (kappa0 6.1e-11 m^2 at phi0 0.434). The layer's
<phi> falls at 2e-4 1/s against Eq. 21's 1e-4 (2.00x). Expected: the top row at 3.00 u_sy; 5 rows
carried, at 1.00 u_sy; the thirds of the height give 33 %, 0 %, 67 % of the top row's speed.

  check-settling-rows.py SOURCE_DIR WORK_DIR
"""
import json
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
speed = [1, 1, 1, 1, 1, 1.5, 3]
with open(os.path.join(run, "profiles.csv"), "w") as f:
    f.write("t,y,usx,usy,phi,P,grad_ratio,usx_rms\n")
    for i in range(301):
        t = 0.01 * i
        inside = 0.5 - 1e-9 <= t <= 2.5 + 1e-9
        for y, s in zip(ys, speed):
            usy = -s * U if inside else 0.0
            g = (1.0 if s == 1 else 0.5) if inside else 0.0
            f.write(f"{t!r},{y!r},0,{usy!r},0.44,{9000 * (0.15 - y)!r},{g!r},0\n")
with open(os.path.join(run, "compaction.csv"), "w") as f:
    f.write("t,phi\n")
    for i in range(301):
        t = 0.01 * i
        f.write(f"{t!r},{0.45 - 2e-4 * t!r}\n")
with open(os.path.join(run, "summary.json"), "w") as f:
    json.dump({"front": {"predicted": {"u_sy_m_per_s": U, "compaction_rate_per_s": -1e-4}}}, f)
with open(os.path.join(run, "resolved.ini"), "w") as f:
    f.write("[fluid]\nplugin = dpp\neta = 0.001    # [Pa s] default\n\n"
            "[driver]\ngamma = 0.25\namplitude = 0.000431\n\n"
            "[permeability]\nplugin = kozeny-carman\nkappa0 = 6.1e-11    # [m^2]\nphi0 = 0.434\n")

errors = []
p = subprocess.run([tool, run], capture_output=True, text=True)
out = p.stdout
if p.returncode != 0:
    errors.append(f"settling-rows exited {p.returncode}: {p.stderr}")
kappa = 6.1e-11 * (0.44 / 0.434) ** 3 * ((1 - 0.434) / (1 - 0.44)) ** 2
darcy = -kappa / 1e-3 * 9000 * 1e3
wants = [
    "means over [0.5, 2.5] s (201 samples); Eq. 22: u_sy = 0.1000 mm/s",
    "(fluid dpp, kappa0 6.1e-11, Γ 0.25, A 0.000431)",
    f"| 0.010 | -0.1000 | 1.00 | 0.4400 | +1.00 | {darcy:+.4f} |",
    f"| 0.130 | -0.3000 | 3.00 | 0.4400 | +0.50 | {darcy:+.4f} |",
    "Top row (the surface grains): 3.00 × u_sy. The layer's d⟨φ⟩/dt: -0.0002 1/s, 2.00 × Eq. 21's -0.0001.",
    "Rows the fluid carries (∇P′/∇σ0 ≥ 0.9, below the top two): 5, u_s,y / u_sy 1.00 on average (1.00 to 1.00).",
    "(to 0.130 m) give 33 %, 0 %, 67 %.",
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
if errors:
    print("\n".join(errors))
    sys.exit(1)
print(f"settling-rows: {len(wants)} figures as constructed; --window, --out and 4 refusals as expected")
