"""Collect the four-setup results of docs/profile-results.md into tables.

Reads the outputs of the commands listed in docs/profile-results.md (section
"Four setups"): results/profile/contact-*/contact.json, results/profile/critical/*.json,
results/profile/bif-*/bifurcation.json and the wall times in results/profile/bif/*.err.
Prints markdown tables and writes results/profile/setups.csv.

Run from the repository root: .venv/bin/python results/profile/tables.py
"""
import csv
import json
from pathlib import Path

HERE = Path("results/profile")
SETUPS = [("1:40", 0.025, 1435), ("1:40", 0.025, 1437), ("1:20", 0.05, 1435), ("1:20", 0.05, 1437)]


def tag(incl, gauge):
    return f"1to{incl.split(':')[1]}-{gauge}"


def critical(name):
    return json.loads((HERE / "critical" / f"{name}.json").read_text())


def bogie_onset(d):
    """The first interval whose mode is a bogie mode (not the car body)."""
    for iv in d["interval_details"]:
        if "bogie" in (iv["mode_body"] or ""):
            return iv
    return None


def bif(name):
    p = HERE / name / "bifurcation.json"
    if not p.exists():
        return None
    d = json.loads(p.read_text())
    err = (HERE / "bif" / f"{name}.err").read_text().strip().splitlines()
    d["_wall"] = err[-1].split(" s wall")[0] if err and "s wall" in err[-1] else "?"
    return d


def first_fold(d, branch=1):
    folds = [f for f in d["folds"] if f["branch"] == branch]
    return folds[0] if folds else None


rows = []
print("| setup | tan_gamma_e 3 mm | DOF | Vcr km/h | f Hz | mode | l1 | bogie onset km/h (f Hz) |")
print("|---|---:|---:|---:|---:|---|---:|---:|")
for incl, tan, gauge in SETUPS:
    c = json.loads((HERE / f"contact-{tag(incl, gauge)}" / "contact.json").read_text())
    te = c["tan_gamma_e_3mm"]
    for dof in (6, 14, 20):
        d = critical(f"profile-{dof}-incl{tan}-gauge{gauge / 1000:.3f}")
        b = bogie_onset(d)
        row = dict(setup=f"{incl} {gauge}", incl=incl, gauge_mm=gauge, tan_gamma_e_3mm=round(te, 4),
                   dof=dof, vcr_kmh=d["vcr_kmh"], frequency_hz=d["frequency_hz"], mode_body=d["mode_body"],
                   l1=d["l1"], criticality=d["criticality"],
                   bogie_onset_kmh=b["start_kmh"] if b else None, bogie_frequency_hz=b["frequency_hz"] if b else None)
        rows.append(row)
        bo = "" if b is None or b["start_kmh"] == d["vcr_kmh"] else f"{b['start_kmh']:.2f} ({b['frequency_hz']:.2f})"
        print(f"| {incl}, {gauge} mm | {te:.4f} | {dof} | {d['vcr_kmh']:.2f} | {d['frequency_hz']:.3f} | "
              f"{d['mode_body']} | {d['l1']:.4g} ({d['criticality'][:5]}.) | {bo} |")
for dof in (6, 14, 20):
    d = critical(f"tread-{dof}")
    rows.append(dict(setup="conical lam=0.05", dof=dof, vcr_kmh=d["vcr_kmh"], frequency_hz=d["frequency_hz"],
                     mode_body=d["mode_body"], l1=d["l1"], criticality=d["criticality"]))
    print(f"| conical (tread), lam = 0.05 | (0.05) | {dof} | {d['vcr_kmh']:.2f} | {d['frequency_hz']:.3f} | "
          f"{d['mode_body']} | {d['l1']:.4g} ({d['criticality'][:5]}.) | |")

with open(HERE / "setups.csv", "w", newline="") as fh:
    keys = list(rows[0].keys())
    w = csv.DictWriter(fh, fieldnames=keys)
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k) for k in keys})

print()
print("| setup | DOF | eigenvalue Vcr | nonlinear Vcr | at | amplitude there mm | first fold of branch 1 km/h (amplitude mm) | branch 1: points, stable, undecided | wall time s |")
print("|---|---:|---:|---:|---|---:|---:|---|---:|")
names = [(f"{i}, {g} mm", f"bif-{{dof}}-{tag(i, g)}") for i, _, g in SETUPS]
names += [("conical, tread contact", "bif-{dof}-tread"), ("conical, flange contact", "bif-{dof}-flange")]
for dof in (6, 20):
    for label, pat in names:
        d = bif(pat.format(dof=dof))
        if d is None:
            continue
        nl = d["nonlinear_vcr_kmh"]
        amp = d["amplitude_at_nonlinear_vcr_m"]
        ff = first_fold(d)
        b1 = d["branches"][0] if d["branches"] else None
        nlt = f"{nl:.2f}" if nl is not None else "not found"
        ampt = f"{amp * 1000:.3f}" if amp is not None else ""
        fft = f"{ff['speed_kmh']:.2f} ({ff['amplitude_m'] * 1000:.2f})" if ff else "none"
        b1t = f"{b1['points']}, {b1['stable_points']}, {b1['unreliable_points']}" if b1 else ""
        print(f"| {label} | {dof} | {d['eigenvalue_vcr_kmh']:.2f} | {nlt} | {d['nonlinear_vcr_at'] or ''} | {ampt} | {fft} | {b1t} | {d['_wall']} |")

# --- the smoothing study (1:40, 1435 mm) ---------------------------------------
print()
print("| smoothing mm | 6-DOF Vcr km/h | f Hz | l1 | 20-DOF Vcr km/h | f Hz | l1 | 6-DOF nonlinear Vcr km/h (at) | branch 1: stable, undecided points | wall s |")
print("|---:|---:|---:|---:|---:|---:|---:|---|---|---:|")
for s in ("0", "0.1", "0.25", "0.5", "1.0", "2.0"):
    cells = []
    for dof in (6, 20):
        p = HERE / "smoothing" / f"critical-{dof}-s{s}.json"
        if not p.exists() or not p.read_text().strip():
            err = (HERE / "smoothing" / f"critical-{dof}-s{s}.err").read_text().strip().splitlines()[-1]
            cells.append(f"{err} | | ")
            continue
        d = json.loads(p.read_text())
        lost = f" (equilibrium lost at {d['equilibrium_lost_kmh']:.2f})" if d["equilibrium_lost_kmh"] else ""
        cells.append(f"{d['vcr_kmh']:.2f}{lost} | {d['frequency_hz']:.3f} | {d['l1']:.4g}")
    name = "bif-6-1to40-1435" if s == "0.5" else f"bif-6-1to40-1435-s{s}"
    b = bif(name) if s != "0" else None
    if b:
        b1 = b["branches"][0]
        bt = f"{b['nonlinear_vcr_kmh']:.2f} ({b['nonlinear_vcr_at']}) | {b1['stable_points']}, {b1['unreliable_points']} | {b['_wall']}"
    else:
        bt = "| |"
    print(f"| {s} | {cells[0]} | {cells[1]} | {bt} |")
