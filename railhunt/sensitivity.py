"""The command ``python -m railhunt.sensitivity``: ``dVcr/dp`` of every parameter at the
critical speed, ranked by elasticity (:mod:`railhunt.linear.sensitivity` computes them;
``railhunt.sensitivity.sensitivities`` and ``at_critical_speed`` name the same functions).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from railhunt.linear.sensitivity import (  # noqa: F401
    NoHopfPointError,
    Sensitivity,
    at_critical_speed,
    sensitivities,
)


def _parser() -> argparse.ArgumentParser:
    from railhunt import cli
    ap = cli.ArgumentParser(
        prog="python -m railhunt.sensitivity",
        description="dVcr/dp for every parameter at the critical speed, exact (implicit "
                    "function theorem on the Hopf system), ranked by elasticity "
                    "(p / Vcr) dVcr/dp.")
    cli.add_model_args(ap, multiple=False)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--plot", type=Path, metavar="FILE",
                    help="write a horizontal bar chart of the elasticities (PNG)")
    ap.add_argument("--top", type=int, default=0, metavar="N",
                    help="show only the N largest elasticities (default: all)")
    return ap


def _run(args) -> int:
    from railhunt import cli
    from railhunt.linear.search import critical_speed
    from railhunt.model.params import ParameterError
    if args.top < 0:
        raise ParameterError(f"--top must be 0 (every row) or a positive number of rows, "
                             f"got {args.top}")
    plot_path = None if args.plot is None else cli.check_plot_path(args.plot)
    params = cli.parameters(args)
    result = critical_speed(args.dof, args.creep, params,
                            speed_range=cli.speed_range(args.speed_range),
                            equations=args.equations, contact=args.contact)
    try:
        point = at_critical_speed(result)
    except NoHopfPointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    rows = sensitivities(point, params)
    # a parameter at zero has elasticity 0 whatever its derivative: listed apart, by
    # |dVcr/dp|, so that --top does not hide it
    at_zero = sorted((r for r in rows if r.value == 0.0), key=lambda r: -abs(r.dvcr_dp))
    ranked = [r for r in rows if r.value != 0.0]
    shown = ranked[:args.top] if args.top else ranked
    onset = result.onset
    case = result.summary().splitlines()[0].rstrip(":")
    warnings = _validity(result)
    if args.json:
        doc = {"dof": args.dof, "creep": args.creep, "equations": args.equations,
               "contact": args.contact, "status": result.status, "flags": list(result.flags),
               "first_flagged_kmh": result.as_dict()["first_flagged_kmh"],
               "warnings": warnings,
               "vcr_kmh": round(point.speed_kmh, 6), "omega": round(point.omega, 6),
               "l1": onset.l1, "criticality": onset.criticality,
               "params": params.as_dict(), "assumed": params.assumed(),
               "sensitivities": [r.as_dict() for r in shown],
               "at_zero": [r.as_dict() for r in at_zero]}
        print(json.dumps(doc, indent=1, allow_nan=False))
    else:
        print(f"{case}: Vcr = {point.speed_kmh:.4f} km/h "
              f"(Hopf point, {point.frequency_hz:.3f} Hz, {onset.criticality})")
        if args.contact == "profile":
            print("  " + params.contact_line())
        for w in warnings:
            print(f"  warning: {w}")
        print(f"{'parameter':>10} {'value':>12} {'unit':>8} {'dVcr/dp (km/h per unit)':>24}"
              f" {'elasticity':>11}")
        for r in shown:
            print(f"{r.name:>10} {r.value:>12.5g} {r.unit:>8} {r.dvcr_dp + 0.0:>24.6g} "
                  f"{r.elasticity + 0.0:>11.5f}" + ("  (assumed)" if r.assumed else ""))
        print("elasticity: the percentage change of Vcr for a 1 % increase of the parameter")
        if at_zero:
            print("parameters at zero (elasticity 0 by definition), by |dVcr/dp|:")
            for r in at_zero:
                print(f"{r.name:>10} {r.value:>12.5g} {r.unit:>8} {r.dvcr_dp + 0.0:>24.6g}"
                      + ("  (assumed)" if r.assumed else ""))
    if plot_path is not None:
        plot(plot_path, shown, args, point.speed_kmh)
        if not args.json:
            print(f"wrote {plot_path}")
    return 0


def _validity(result) -> list[str]:
    """What the result says about the model's validity at Vcr, as warnings."""
    from railhunt.linear.result import flag_text
    out = []
    if result.status == "outside-model":
        out.append(result.outside_model_text())
    for flag in result.flags:
        out.append(f"at Vcr {flag_text(flag, result.contact)}")
    return out


def plot(path, rows: list[Sensitivity], args, vcr_kmh: float) -> None:
    from railhunt.report.plotting import save, subplots
    rows = [r for r in rows if r.elasticity != 0.0] or rows
    rows = rows[::-1]  # largest at the top
    fig, ax = subplots(figsize=(7, max(3.0, 0.22 * len(rows) + 1.2)))
    vals = np.array([r.elasticity for r in rows])
    ax.barh(range(len(rows)), vals, color=np.where(vals >= 0, "tab:blue", "tab:red"))
    ax.set_yticks(range(len(rows)), [r.name for r in rows], fontsize=8)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel("elasticity (p / Vcr) dVcr/dp")
    from railhunt.model.params import friction_text
    preset = friction_text(getattr(args, "friction", None))
    ax.set_title(f"{args.dof}-DOF {args.creep}{preset}: sensitivities at Vcr = {vcr_kmh:.2f} km/h "
                 "(blue raises Vcr)", fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    save(fig, path)


def main(argv: list[str] | None = None) -> int:
    from railhunt import cli
    return cli.run(_run, _parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
