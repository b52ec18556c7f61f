"""Vcr against the equivalent conicity: S1002/60E1 over gauge x rail inclination beside
the conical (tread) model over lam. Reads, in results/profile/,

  conicity.csv                       tan(gamma_e) of each setup (conicity.sh)
  sweep-gauge-incl/results.csv       the profile sweep on the 6250 m curve
  sweep-gauge-incl-tangent/results.csv   the same on tangent track
  sweep-lam-curved/results.csv, sweep-lam-tangent/results.csv   the tread sweeps over lam

and writes vcr-conicity.png and vcr-conicity.csv, and prints the table of
docs/profile-results.md. Run from the repository root: .venv/bin/python results/profile/plot_conicity.py
"""
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path("results/profile")
INCL = {"0.0": "level (0)", "0.025": "1:40", "0.0333": "1:30", "0.05": "1:20"}
COLOURS = {"0.0": "tab:purple", "0.025": "tab:blue", "0.0333": "tab:green", "0.05": "tab:orange"}


def read(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def key(gauge, incl):
    return (round(float(gauge), 4), round(float(incl), 4))


con = {key(r["gauge_m"], r["rail_incl"]): r for r in read(HERE / "conicity.csv")}


def vcr(r):
    """(speed or None, label): None where no crossing, 'body' where a car-body mode is first."""
    if r["status"] != "unstable" or not r["vcr_kmh"]:
        return None, r["status"] if r["status"] != "unstable" else "?"
    return float(r["vcr_kmh"]), ("body" if r["mode_body"] == "car body" else "bogie")


prof = {}
for track, folder in (("curved", "sweep-gauge-incl"), ("tangent", "sweep-gauge-incl-tangent")):
    for r in read(HERE / folder / "results.csv"):
        prof[(track, int(r["dof"]), key(r["gauge"], r["rail_incl"]))] = r
tread = {track: read(HERE / f"sweep-lam-{track}" / "results.csv") for track in ("curved", "tangent")}

fig, axes = plt.subplots(2, 2, figsize=(11, 9), sharey=True)
for row, track in enumerate(("curved", "tangent")):
    for col, amp in enumerate(("3mm", "1mm")):
        ax = axes[row, col]
        for dof, style in ((6, "-"), (20, "--")):
            pts = [(float(r["lam"]), vcr(r)) for r in tread[track] if int(r["dof"]) == dof]
            xs = [x for x, (v, kind) in pts if v is not None and kind == "bogie"]
            ys = [v for x, (v, kind) in pts if v is not None and kind == "bogie"]
            ax.plot(xs, ys, style, color="black", lw=1.2, label=f"conical (tread), Vcr against lam, {dof}-DOF")
        for incl, colour in COLOURS.items():
            for dof, marker in ((6, "o"), (20, "s")):
                xs, ys, xb, yb = [], [], [], []
                for (tr, d, k), r in prof.items():
                    if tr != track or d != dof or abs(k[1] - float(incl)) > 1e-6:
                        continue
                    v, kind = vcr(r)
                    if v is None:
                        continue
                    x = float(con[k][f"tan_gamma_e_{amp}"])
                    (xb if kind == "body" else xs).append(x)
                    (yb if kind == "body" else ys).append(v)
                face = colour if dof == 6 else "none"
                ax.scatter(xs, ys, marker=marker, facecolors=face, edgecolors=colour, s=36,
                           label=f"S1002/60E1 {INCL[incl]}, {dof}-DOF")
                if xb:
                    ax.scatter(xb, yb, marker="x", color=colour, s=36,
                               label=f"S1002/60E1 {INCL[incl]}, {dof}-DOF, car-body mode first")
        ax.set_xlim(0, 0.45)
        ax.set_ylim(0, 720)
        ax.grid(alpha=0.3)
        ax.set_xlabel(f"tan(gamma_e) at {amp[0]} mm (profiles); lam (conical)")
        ax.set_title(f"{'6250 m curve' if track == 'curved' else 'tangent track'}: against tan(gamma_e) at {amp[0]} mm",
                     fontsize=10)
    axes[row, 0].set_ylabel("eigenvalue Vcr (km/h)")
seen = {}
for ax in axes.flat:
    for h, lab in zip(*ax.get_legend_handles_labels()):
        seen.setdefault(lab, h)
labels, handles = list(seen), list(seen.values())
fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7.5)
fig.suptitle("Critical speed against equivalent conicity: S1002/60E1, gauge 1432 to 1440 mm (smoothing 0.5 mm), "
             "and conical wheels", fontsize=10)
fig.tight_layout(rect=(0, 0.13, 1, 0.97))
fig.savefig(HERE / "vcr-conicity.png", dpi=110)

rows = []
for k in sorted(con, key=lambda k: (k[1], k[0])):
    out = dict(gauge_mm=round(k[0] * 1000), rail_incl=k[1], tan_gamma_e_3mm=con[k]["tan_gamma_e_3mm"],
               tan_gamma_e_1mm=con[k]["tan_gamma_e_1mm"])
    for track in ("curved", "tangent"):
        for dof in (6, 20):
            r = prof.get((track, dof, k))
            v, kind = vcr(r) if r else (None, "")
            out[f"vcr_{track}_{dof}dof_kmh"] = "" if v is None else v
            out[f"mode_{track}_{dof}dof"] = kind if v is not None else (r["status"] if r else "")
            out[f"equilibrium_lost_{track}_{dof}dof_kmh"] = r["equilibrium_lost_kmh"] if r else ""
    rows.append(out)
with open(HERE / "vcr-conicity.csv", "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)


def cell(r, track, dof):
    v, m = r[f"vcr_{track}_{dof}dof_kmh"], r[f"mode_{track}_{dof}dof"]
    if v == "":
        if m == "no-equilibrium":
            return f"equilibrium lost at {float(r[f'equilibrium_lost_{track}_{dof}dof_kmh']):.1f}"
        if m == "unstable-below-range":
            return "below 30*"
        return m
    return f"{v:.1f}" + ("*" if m == "body" else "")


print("| inclination | gauge mm | tan_gamma_e 3 mm | 1 mm | curve 6-DOF | curve 20-DOF | tangent 6-DOF | tangent 20-DOF |")
print("|---|---:|---:|---:|---:|---:|---:|---:|")
for r in rows:
    print(f"| {INCL[str(r['rail_incl']) if r['rail_incl'] else '0.0']} | {r['gauge_mm']} | {float(r['tan_gamma_e_3mm']):.4f} | "
          f"{float(r['tan_gamma_e_1mm']):.4f} | {cell(r, 'curved', 6)} | {cell(r, 'curved', 20)} | "
          f"{cell(r, 'tangent', 6)} | {cell(r, 'tangent', 20)} |")
