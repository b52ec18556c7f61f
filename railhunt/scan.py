"""The rightmost eigenvalue's real part against speed (the paper's Fig. 4).

    python -m railhunt.scan [--dof 6,14,20] [--creep nonlinear] [--step 5] [--plot FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from railhunt import cli
from railhunt.linear.analysis import EquilibriumError, NonFiniteError
from railhunt.linear.search import iter_scan
from railhunt.model import worksize
from railhunt.model.params import ParameterError, to_float


def _parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(
        prog="python -m railhunt.scan",
        description="Largest real part of the eigenvalues at the equilibrium against speed "
                    "(Fig. 4), one table per model.")
    cli.add_model_args(ap, multiple=True, default_dof="6,14,20")
    ap.add_argument("--step", default="5", help="speed step in km/h (default 5)")
    ap.add_argument("--plot", type=Path, metavar="FILE",
                    help="write a figure; the format follows the extension (PNG if none)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of tables")
    return ap


def row(v: float, r) -> dict:
    """One speed of a scan as plain data: max real part, frequency, mode, flags (or the
    failure)."""
    if isinstance(r, EquilibriumError):
        status = "failed" if isinstance(r, NonFiniteError) else "no-equilibrium"
        return {"speed_kmh": float(v), "max_real": None, "status": status,
                "message": str(r)}
    return {"speed_kmh": round(float(v), 4), "max_real": r.max_real,
            "frequency_hz": r.frequency_hz, "damping_ratio": r.damping_ratio,
            "mode_body": r.mode_body, "mode": list(r.mode), "flags": list(r.flags),
            "status": "unstable" if r.max_real > 0 else "stable"}


def rows(dof: int, creep: str, params, speeds, equations: str = "paper",
         contact: str = "tread") -> list[dict]:
    """One dict per speed (see :func:`row`)."""
    return [row(v, r) for v, r in
            zip(speeds, iter_scan(dof, creep, params, speeds=speeds, equations=equations,
                                  contact=contact))]


def record(results: dict[str, list[dict]], params, equations: str, contact: str) -> dict:
    """What ``--json`` prints: the case (the parameter values with their friction preset,
    those at a default the paper does not give, the equations and contact law) and each
    model's speeds (:func:`row`)."""
    return {"params": params.as_dict(), "assumed": params.assumed(), "equations": equations,
            "contact": contact, "models": results}


def _print(results: dict[str, list[dict]], args, params) -> None:
    if args.json:
        print(json.dumps(record(results, params, args.equations, args.contact), indent=1))
        return
    for name, table in results.items():
        print(f"# {name}")
        print(f"{'speed_kmh':>10} {'max_real':>11} {'freq_hz':>8}  mode")
        for r in table:
            if r["max_real"] is None:
                print(f"{r['speed_kmh']:>10.2f}  {r['status'].replace('-', ' ')}")
                continue
            flags = f" [{', '.join(r['flags'])}]" if r["flags"] else ""
            print(f"{r['speed_kmh']:>10.2f} {r['max_real']:>11.4f} {r['frequency_hz']:>8.3f}"
                  f"  {r['mode_body']}{flags}")


def _run(args) -> int:
    params = cli.parameters(args)
    lo, hi = cli.speed_range(args.speed_range)
    step = to_float("--step", args.step)
    if not np.isfinite(step) or step <= 0:
        raise ParameterError(f"--step must be a positive speed in km/h, got {args.step}")
    models = [(d, c) for d in (args.dof or [6, 14, 20]) for c in (args.creep or ["nonlinear"])]
    many = f" for each of the {len(models)} models" if len(models) > 1 else ""
    worksize.check_speeds((lo, hi), step, worksize.SCAN_SPEED * len(models), "speeds" + many,
                          label="--step")
    plot_path = cli.check_plot_path(args.plot) if args.plot else None
    speeds = np.arange(lo, hi + 1e-9 * step, step)
    results: dict[str, list[dict]] = {}
    try:
        for d, c in models:  # filled speed by speed, so that Ctrl-C keeps what is done
            contact = "" if args.contact == "tread" else f", {args.contact} contact"
            if args.contact == "profile":  # which profiles, and how smoothed
                contact += " " + params.contact_line()
            table = results.setdefault(f"{d}-DOF {c}{contact}", [])
            for v, r in zip(speeds, iter_scan(d, c, params, speeds=speeds,
                                              equations=args.equations,
                                              contact=args.contact)):
                table.append(row(v, r))
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM
        results = {name: table for name, table in results.items() if table}
        _print(results, args, params)
        done = sum(len(t) for t in results.values())
        print(f"interrupted: {done} of {len(speeds) * len(models)} speeds computed, printed "
              "above" + ("; no figure written" if plot_path else ""), file=sys.stderr)
        return cli.interrupted_exit(exc)
    _print(results, args, params)
    if plot_path:
        plot(plot_path, results, args.equations, params)
    return 0


def plot(path: Path, results: dict[str, list[dict]], equations: str | None = None,
         params=None) -> None:
    """The figure of :func:`rows` for each model, titled with the case (models,
    equations, track and every parameter not at its default, from ``params``)."""
    from railhunt.report import plotting as pl

    series = [(name, [r["speed_kmh"] for r in table],
               [np.nan if r["max_real"] is None else r["max_real"] for r in table],
               "nonlinear" in name) for name, table in results.items()]
    title = pl.case_title(list(results), equations,
                          None if params is None else params.as_dict())
    pl.save(pl.max_real_figure(series, title), path)


def main(argv: list[str] | None = None) -> int:
    return cli.run(_run, _parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
