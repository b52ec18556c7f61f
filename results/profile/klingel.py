"""Klingel check of the conical (tread) model: the hunting frequency at low speed
against the kinematic frequency V / (2 pi) * sqrt(lam / (r0 a)) of a free wheelset.

For each lam it runs (tangent track, 6-DOF, nonlinear creep)

    python -m railhunt.modes --dof 6 --track tangent --speed-range 5:50 --step 5 \
        --set lam=LAM [--set Kpx=100 --set Kpy=100] --out /tmp/railhunt-klingel

once with the Appendix suspension and once with the primary suspension made soft
(Kpx = Kpy = 100 N/m: the wheelsets move freely, the case Klingel's formula is for),
takes the least damped mode named "wheelset hunting" at 5, 20 and 50 km/h, and writes
results/profile/klingel.csv. The column klingel_roll_hz divides Klingel's frequency by
sqrt(1 + r0 lam / a): the lateral creepage of (15b)-(16b) holds the roll rate,
ydot + r_k phidot_w with phidot_w = lam ydot / a, which Klingel's formula leaves out. Run from the repository root with PYTHONPATH=. set.
"""
import csv
import math
import subprocess
import sys
from pathlib import Path

R0, A = 0.43, 0.7175          # r0 and a of the parameter table (python -m railhunt.params)
OUT = Path("/tmp/railhunt-klingel")
rows = []
for primary, extra in (("Appendix", []), ("soft (Kpx = Kpy = 100 N/m)", ["--set", "Kpx=100", "--set", "Kpy=100"])):
    for lam in (0.05, 0.1, 0.2, 0.4):
        cmd = [sys.executable, "-m", "railhunt.modes", "--dof", "6", "--track", "tangent",
               "--speed-range", "5:50", "--step", "5", "--set", f"lam={lam}", *extra, "--out", str(OUT)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(OUT / "modes.csv") as fh:
            modes = [r for r in csv.DictReader(fh) if r["name"].startswith("wheelset hunting")]
        for v in (5, 20, 50):
            at = [r for r in modes if float(r["speed_kmh"]) == v and float(r["imag_part"]) > 0]
            best = max(at, key=lambda r: float(r["real_part"]))      # the least damped
            f = float(best["frequency_hz"])
            fk = v / 3.6 / (2 * math.pi) * math.sqrt(lam / (R0 * A))
            fr = fk / math.sqrt(1 + R0 * lam / A)
            rows.append(dict(primary=primary, lam=lam, speed_kmh=v, frequency_hz=round(f, 5),
                             klingel_hz=round(fk, 5), ratio=round(f / fk, 4),
                             klingel_roll_hz=round(fr, 5), ratio_roll=round(f / fr, 4), mode=best["name"]))
with open("results/profile/klingel.csv", "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
for r in rows:
    print(r)
