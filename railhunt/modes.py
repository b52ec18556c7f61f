"""The command ``python -m railhunt.modes``: arguments, files and the printed summary.

The numerical work is :mod:`railhunt.linear.modes`; the plots are :mod:`railhunt.report.modeplots`.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from pathlib import Path

from railhunt import cli
from railhunt.linear import modes
from railhunt.linear.modes import (
    COLUMNS,
    DEFAULT_STEP,
    SHAPE_MODES,
    ModesResult,
    check_step,
    conjugates,
    modes_at,
    shape_table,
)
from railhunt.model import worksize
from railhunt.model.params import ParameterError, to_float
from railhunt.studies import journal

CSV_NAME, JSON_NAME = "modes.csv", "modes.json"
PLOTS = {"frequency": "frequency.png", "damping": "damping.png", "root_locus": "root_locus.png"}
SHAPE_PLOT = "shape.png"
DEFAULT_OUT = Path("results") / "modes"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m railhunt.modes",
        description="Every mode's eigenvalue against speed, followed from speed to speed "
                    "by the MAC of its eigenvector and named from its kinetic energy: "
                    f"DIR/{CSV_NAME}, DIR/{JSON_NAME} and, with --plot, the frequency, "
                    "damping-ratio and root-locus plots.")
    cli.add_model_args(ap, multiple=False)
    ap.add_argument("--step", default=str(DEFAULT_STEP),
                    help=f"speed step in km/h (default {DEFAULT_STEP:g})")
    cli.add_output_arg(ap, DEFAULT_OUT)
    ap.add_argument("--plot", action="store_true",
                    help="write " + ", ".join(f"DIR/{f}" for f in PLOTS.values()))
    ap.add_argument("--shape", metavar="KMH",
                    help=f"write DIR/{SHAPE_PLOT}: amplitude and phase of each coordinate "
                         f"of the {SHAPE_MODES} least damped modes at this speed")
    ap.add_argument("--json", action="store_true", help=f"print DIR/{JSON_NAME} on stdout")
    return ap


def csv_text(result: ModesResult) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    cols = result.columns()
    w.writerows(zip(*(cols[c] for c in COLUMNS)))
    return buf.getvalue()


def summary(result: ModesResult, d: dict | None = None) -> str:
    """The text the command prints (``d``: ``result.as_dict()`` if already made)."""
    d = result.as_dict() if d is None else d
    v = result.params.values
    eqs = "" if result.equations == "paper" else f", {result.equations} equations"
    eqs += "" if result.contact == "tread" else f", {result.contact} contact"
    lines = [f"{result.dof}-DOF, {result.creep} creep{result.params.friction_text()}{eqs}, "
             f"R = {v['R']:g} m, "
             f"phise = {v['phise']:g} rad: {result.n_modes} modes tracked at "
             f"{len(result.speeds)} speeds, {result.speeds[0]:g} to {result.speeds[-1]:g} km/h "
             f"(step {result.step:g} km/h)"]
    if result.contact == "profile" and result.params.profile is not None:
        lines.append("  " + result.params.contact_line())
    if result.equilibrium_lost_kmh is not None:
        lines.append(f"  no equilibrium continued at {result.equilibrium_lost_kmh:g} km/h (a fold of "
                     "the branch followed from the lowest speed): higher speeds not analysed")
    if d["critical_speed_kmh"] is None:
        lines.append(f"  no mode unstable up to {result.speeds[-1]:g} km/h")
    for c in d["crossings"]:
        lines.append(f"  {c['speed_kmh']:8.2f} km/h  mode {c['mode_id']:>2} becomes "
                     f"{c['becomes']:<8}  {c['frequency_hz']:6.3f} Hz  {c['name']}")
    pairs = conjugates(result)
    upper = result.upper()
    lines.append(f"  {'mode':>7}  {'f (Hz) from':>11} {'to':>6}  {'least zeta':>10} {'at km/h':>8}  name")
    for m in d["modes"]:
        j = m["mode_id"] - 1
        if upper[:, j].mean() < 0.5:
            continue  # the other member of a conjugate pair
        ids = f"{j + 1}" + (f",{pairs[j] + 1}" if j in pairs else "")
        f0, f1 = result.frequency_hz()[[0, -1], j]
        lines.append(f"  {ids:>7}  {f0:11.3f} {f1:6.3f}  {m['least_damping_ratio']:10.4f} "
                     f"{m['least_damped_at_kmh']:8g}  {m['name']}")
    t = d["tracking"]
    lines.append(f"  tracking: MAC threshold {t['mac_threshold']}, {t['refinements']} steps "
                 f"refined, {len(t['unresolved'])} where two eigenvalues meet")
    assumed = result.params.assumed()
    if assumed:
        lines.append(f"  assumed values (not in the paper): {', '.join(assumed)}")
    return "\n".join(lines)


def _output_paths(out: Path, args) -> list[Path]:
    paths = [out / CSV_NAME, out / JSON_NAME]
    if args.plot:
        paths += [out / f for f in PLOTS.values()]
    if args.shape is not None:
        paths.append(out / SHAPE_PLOT)
    return paths


def _run(args) -> int:
    params = cli.parameters(args)
    lo, hi = cli.speed_range(args.speed_range)
    step = check_step(args.step)
    worksize.check_speeds((lo, hi), step, worksize.modes_speed_bytes(args.dof),
                          f"speeds for the {args.dof}-DOF model", label="--step")
    shape = None
    if args.shape is not None:
        shape = to_float("--shape", args.shape)
        if not (lo <= shape <= hi):
            raise ParameterError(f"--shape {args.shape} km/h is outside the speed range "
                                 f"{lo:g}:{hi:g}")
    out = cli.output_folder(args.out)
    paths = _output_paths(out, args)
    for path in paths:
        if path.exists() and not path.is_file():
            raise ParameterError(f"{path} exists and is not a file")
    with cli.owned_folder(out, "modes"):
        result = modes.modes_against_speed(args.dof, args.creep, params, (lo, hi), step,
                                           args.equations, contact=args.contact)
        snap = None if shape is None else modes_at(result, shape)
        doc = result.as_dict()
        doc["columns"] = list(COLUMNS)
        doc["files"] = [str(p) for p in paths]
        if snap is not None:
            doc["shape"] = {"speed_kmh": shape, "modes": shape_table(result, snap)}
        text = json.dumps(doc, indent=1)
        journal.publish(out, [(CSV_NAME, csv_text(result)), (JSON_NAME, text + "\n")],
                        _plots(args.plot, result, doc.get("shape")),
                        products=(*PLOTS.values(), SHAPE_PLOT))
    if args.json:
        print(text)
    else:
        print(summary(result, doc))
        print("wrote " + ", ".join(doc["files"]))
    return 0


def _plots(plot: bool, result: ModesResult, shape: dict | None) -> list:
    """The plots asked for, as ``(file name, draw(path))``."""
    from railhunt.report import modeplots
    plots = []
    if plot:
        plots += [(PLOTS["frequency"], lambda p: modeplots.frequency(p, result)),
                  (PLOTS["damping"], lambda p: modeplots.damping(p, result)),
                  (PLOTS["root_locus"], lambda p: modeplots.root_locus(p, result))]
    if shape is not None:
        plots.append((SHAPE_PLOT, lambda p: modeplots.shape(p, result, shape)))
    return plots


def main(argv: list[str] | None = None) -> int:
    return cli.run(_run, _parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
