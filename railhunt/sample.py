"""Critical speed over random designs: ``python -m railhunt.sample``.

    python -m railhunt.sample --n 1024 --seed 1 --dist Kpx=normal:9e5:1e5 \\
        --dist lam=uniform:0.05:0.4 --threshold 300 --out results/sample

Draws ``--n`` designs of the ``--dist`` parameters (:mod:`railhunt.studies.designs`: Sobol',
Latin hypercube or random, truncated to each parameter's domain), computes each
design's critical speed as a sweep computes a point (:func:`railhunt.studies.points.compute_point`)
on the local processes or a Dask cluster (``--jobs``, ``--scheduler``), and writes
``DIR/results.csv`` (one row per design: its index, the sampled values, the result
columns), ``DIR/sample.json`` (all that reproduces it, and the summary) and
``DIR/sample.png``; it prints the summary (:mod:`railhunt.studies.vcrstats`). Nothing computed
is lost and ``--resume`` finishes an interrupted sample (:mod:`railhunt.studies.journal`).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import signal
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np

from railhunt import cli
from railhunt.model import kernels, worksize
from railhunt.model.params import ParameterError, parse_assignment
from railhunt.studies import designs, journal, vcrstats, warmup
from railhunt.studies.points import RESULT_COLUMNS, Point, check_combinations, compute_point

DEFAULT_OUT = Path("results") / "sample"
RECORD = "sample.json"
PLOT = "sample.png"


def compute_design(index: int, values: tuple[float, ...], names: tuple[str, ...], base: dict,
                   dof: int, creep: str, track: str, speed_range: tuple[float, float],
                   equations: str, contact: str = "tread", profile=None) -> dict:
    """One design: its row of results.csv (never raises for a failed equilibrium)."""
    row = compute_point(Point(dof, creep, values), names, base, track, speed_range, equations,
                        contact, profile)
    del row["dof"], row["creep"], row["contact"]  # one model per sample, in sample.json
    return {"design": str(index), **row}


def _positive_int(text: str, flag: str, zero: bool = False) -> int:
    try:
        number = float(text)  # 1e6 designs is a whole number too
        value = int(number) if number.is_integer() else None
    except (ValueError, OverflowError):
        value = None
    if value is None or value < (0 if zero else 1):
        kind = "a whole number >= 0" if zero else "a positive whole number"
        raise ParameterError(f"{flag} must be {kind}, got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m railhunt.sample",
        description="Critical speed over random designs of some parameters: the "
                    "distribution of Vcr, the share below a threshold, a plot.")
    ap.add_argument("--n", required=True, metavar="N",
                    help=f"number of designs (at most {journal.MAX_ITEMS:,})")
    ap.add_argument("--seed", default="0", metavar="S",
                    help="seed of the sequence (default 0): the same seed, the same designs")
    ap.add_argument("--dist", action="append", default=[], metavar="NAME=KIND:A:B",
                    help=f"a sampled parameter (repeatable): {designs.USAGE}; truncated to "
                         "the values the parameter can take")
    ap.add_argument("--design", choices=designs.DESIGNS, default="sobol",
                    help="sobol: scrambled Sobol' sequence (default; N a power of 2 keeps "
                         "its balance); lhs: Latin hypercube; random: pseudo-random")
    ap.add_argument("--threshold", type=float, metavar="KMH",
                    help="report the share of designs whose Vcr is below KMH, with its "
                         "confidence interval")
    ap.add_argument("--include-outside-model", action="store_true",
                    help="take the designs outside the tread-contact model (a wheelset "
                         "beyond the flange clearance at every speed) into the statistics; "
                         "by default they are counted apart and left out, as failed ones are")
    cli.add_model_args(ap, multiple=False)
    cli.add_output_arg(ap, DEFAULT_OUT)
    cli.add_executor_args(ap)
    ap.add_argument("--resume", action="store_true",
                    help="compute only the designs missing from an interrupted sample in DIR")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def _dists(args) -> list[designs.Dist]:
    if not args.dist:
        raise ParameterError(f"give at least one --dist {designs.USAGE}")
    dists = [designs.parse_dist(text) for text in args.dist]
    names = [d.name for d in dists]
    for name in names:
        if names.count(name) > 1:
            raise ParameterError(f"--dist {name} is given twice")
    fixed = {parse_assignment(text)[0] for text in args.set}
    for name in names:
        if name in fixed:
            raise ParameterError(f"{name} is given both by --set and by --dist; drop one")
    return dists


def _record(args, dists, n, seed, params, speed_range) -> dict:
    """Everything that reproduces the sample (``config`` is compared on --resume)."""
    sampled = {d.name for d in dists}
    return {
        "config": {
            "n": n, "seed": seed, "design": args.design,
            "dist": {d.name: d.describe() for d in dists},
            "dof": args.dof, "creep": args.creep, "equations": args.equations,
            "contact": args.contact,
            "track": args.track, "speed_range_kmh": list(speed_range),
            "params": {k: v for k, v in params.as_dict().items() if k not in sampled},
            "assumed": [k for k in params.assumed() if k not in sampled],
            "model_hash": kernels.manifest()["source_hash"],
        },
        "versions": {"python": platform.python_version(),
                     **{p: version(p) for p in ("railhunt", "numpy", "scipy", "numba")}},
    }


def _run(args) -> int:
    n = _positive_int(args.n, "--n")
    worksize.refuse_over(n, journal.MAX_ITEMS, f"--n {args.n} gives", "designs",
                         "a sample may have", "use a smaller --n")
    seed = _positive_int(args.seed, "--seed", zero=True)
    dists = _dists(args)
    names = tuple(d.name for d in dists)
    values = designs.designs(dists, n, seed, args.design)
    params = cli.parameters(args, dict(zip(names, values[0])) if len(values) else None,
                            "--dist")
    speed_range = cli.speed_range(args.speed_range)
    if args.threshold is not None and not speed_range[0] < args.threshold <= speed_range[1]:
        raise ParameterError(f"--threshold {args.threshold:g} km/h is not within the speed "
                             f"range {speed_range[0]:g} to {speed_range[1]:g} km/h (a design "
                             "stable over the range could not be counted)")
    check_combinations(params, names, values, "design")
    out = cli.output_folder(args.out)
    record = json.loads(cli.json_text(_record(args, dists, n, seed, params, speed_range)))
    study = journal.Study(out, RECORD, ["design", *names, *RESULT_COLUMNS],
                          ("design", *names), unit="design", products=(PLOT,))
    if args.resume:
        study.require_record()
    executor = cli.executor(args)  # a cluster is reached before anything is written
    with executor, cli.owned_folder(out, "sample"), \
            cli.interruptible(signal.SIGTERM, signal.SIGINT) as received:
        base = params.given()
        items = [((str(i), *(repr(v) for v in vals)),
                  (i, vals, names, base, args.dof, args.creep, args.track, speed_range,
                   args.equations, args.contact, params.profile))
                 for i, vals in enumerate(values)]
        record["executor"] = executor.describe()
        if record["executor"]["scheduler"] is None:  # a first run compiles on every core
            warmup.prepare(warmup.search_tasks([(args.dof, args.creep, args.equations,
                                                 args.contact)]), args.jobs)
        rows, code = study.run(record, items, compute_design, executor, args.resume,
                               args.quiet, received=received)
        if rows is None:
            return code
        summary = vcrstats.summarize(rows, speed_range, args.threshold,
                                     args.include_outside_model)
        study.write_record(dict(record, summary=summary))
        plot(out / PLOT, rows, dists, summary, f"{n} designs ({args.design}, seed {seed}), "
             f"{args.dof}-DOF {args.creep}, {args.track} track")
    for d in dists:
        if d.kept() < 1.0 - 1e-12:
            print(f"note: {d.text()} truncated to {d.lo:g} < {d.name} < {d.hi:g} "
                  f"({(1 - d.kept()) * 100:.3g} % of it lay outside)")
    print(vcrstats.text(summary))
    print(f"\nwrote {study.final}, {out / RECORD} and {out / PLOT}")
    return 0


def plot(path: Path, rows: list[dict], dists, summary: dict, title: str) -> None:
    """Histogram and empirical CDF of Vcr over the designs the statistics include, the
    summary, and Vcr against each sampled parameter, every design marked by status
    (triangles at the top: stable over the range; x: equilibrium lost; grey squares:
    outside the model, drawn at the model's number; red crosses at the bottom: failed)."""
    from railhunt.model.params import table
    from railhunt.report.plotting import save, subplots

    lo, hi = summary["speed_range_kmh"]
    statuses = summary.get("included_statuses", vcrstats.VALID)
    limits = [vcrstats.limit(r, (lo, hi)) for r in rows]
    kept = [v for r, v in zip(rows, limits) if r["status"] in statuses]
    finite = np.array([v for v in kept if math.isfinite(v)])
    ncols = 3
    nrows = 1 + math.ceil(len(dists) / ncols)
    fig, axes = subplots(nrows, ncols, figsize=(11, 3.4 * nrows), squeeze=False)
    hist, ecdf, note = axes[0]
    if len(finite):
        hist.hist(finite, bins=int(min(50, max(5, math.sqrt(len(finite))))), color="C0",
                  alpha=0.8)
    stable = len(kept) - len(finite)
    left_out = sum(summary.get("left_out", {}).values())
    hist.set_xlabel("Vcr (km/h)")
    hist.set_ylabel("designs")
    hist.set_title(f"Vcr histogram ({len(kept)} designs"
                   + (f"; {stable} stable up to {hi:g} km/h not shown" if stable else "")
                   + (f"; {left_out} left out" if left_out else "") + ")", fontsize=9)
    if kept:
        xs = np.sort(finite)
        ecdf.step(np.concatenate([[lo], xs, [hi]]),
                  np.arange(len(xs) + 2).clip(max=len(xs)) / len(kept), where="post", color="C0")
    ecdf.set_xlim(lo, hi)
    ecdf.set_ylim(0, 1)
    ecdf.set_xlabel("Vcr (km/h)")
    ecdf.set_ylabel("share of designs with a lower Vcr")
    ecdf.set_title("empirical CDF (stable designs: the gap at the top)", fontsize=9)
    if "threshold_kmh" in summary:
        for ax in (hist, ecdf):
            ax.axvline(summary["threshold_kmh"], color="C3", ls="--", lw=1)
    for ax in (hist, ecdf):
        ax.grid(alpha=0.3)
    note.axis("off")
    note.text(0, 1, "\n".join(_wrap(vcrstats.text(summary), 48)), va="top", fontsize=7.5,
              family="monospace", transform=note.transAxes)
    status = np.array([r["status"] for r in rows])
    # every design is drawn: a failed one (no limit) at the bottom of the range
    ys = np.array([lo if v is None else min(v, hi) for v in limits])
    outside = vcrstats.OUTSIDE + (" (in the statistics)" if vcrstats.OUTSIDE in statuses
                                  else " (left out)")
    marks = (("unstable", "o", "C0", "unstable", True),
             ("unstable-below-range", "v", "C1", f"unstable at {lo:g} km/h", True),
             ("stable", "^", "C2", f"stable to {hi:g} km/h", True),
             ("no-equilibrium", "x", "C3", "equilibrium lost", True),
             (vcrstats.OUTSIDE, "s", "0.55", outside.replace("-", " the ", 1), False),
             ("failed", "X", "red", f"failed: no equilibrium at {lo:g} km/h (left out)",
              True))
    for k, d in enumerate(dists):
        ax = axes[1 + k // ncols][k % ncols]
        xs = np.array([float(r[d.name]) for r in rows])
        for st, marker, color, label, filled in marks:
            sel = status == st
            if sel.any():
                ax.scatter(xs[sel], ys[sel], s=8 if filled else 14, marker=marker,
                           color=color if filled else "none",
                           edgecolors=None if filled else color, label=label,
                           alpha=0.7, linewidths=0.8)
        ax.set_xlabel(f"{d.name} ({table()[d.name].unit})")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
        ax.set_ylabel("Vcr (km/h)")
        ax.set_title(d.text(), fontsize=9)
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7, loc="best")
    for k in range(len(dists), ncols * (nrows - 1)):
        axes[1 + k // ncols][k % ncols].axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save(fig, path)


def _wrap(text: str, width: int) -> list[str]:
    import textwrap
    return [w for line in text.splitlines() for w in textwrap.wrap(line, width) or [""]]


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    return cli.run(_run, _parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
