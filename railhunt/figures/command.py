"""The paper's Figures 4 to 11, computed, plotted and set beside the paper's claims.

    python -m railhunt.figures [--quick] [--out DIR] [--only fig5,fig7] [--jobs N]
        [--equations paper|consistent] [--contact tread|flange|profile]
        [--wheel NAME|FILE] [--rail NAME|FILE] [--smoothing MM] ... (with --contact profile)

For each figure: ``DIR/figN.csv`` (every point), ``DIR/figN.png`` (laid out like the
paper) and one ``DIR/report.md`` with the images inline and, beside each figure, the
claims Section 4 and the Conclusions make about it with our verdict and the numbers
that decide it. The axis ranges are ours (the text does not give them) and are
recorded in the report. ``--quick`` uses coarse grids (what CI runs).

The page ``nonlinear`` (:mod:`railhunt.figures.nonlinear`) sets beside each other the
eigenvalue and the nonlinear critical speeds of the 6, 14 and 20-DOF nonlinear curved
cases, each with tread and with flange contact (whatever ``--contact`` says), with
their bifurcation diagrams: ``DIR/nonlinear.csv``, ``.json``, ``.png`` and one
``DIR/nonlinear-<dof>dof-<contact>.png`` per case.

The page ``models`` (:mod:`railhunt.figures.models`) goes beyond the paper: the eigenvalue
critical speed, frequency and Hopf criticality of the 6, 14 and 20-DOF models with
Polach's creep law (constant friction, dry and wet rail) and on S1002/60E1 profiles
(1:40 and 1:20, gauges 1435 and 1437 mm) beside the paper's model, and Vcr against the
friction coefficient: ``DIR/models.csv``, ``.json`` and ``.png``.

Every file of a run is made in a hidden folder of DIR and moved in with the report
when all are done: an interruption (Ctrl-C, SIGTERM) leaves DIR as it was, stops the
worker processes at once and removes that folder. ``--jobs`` above the cores is
capped, with a warning.

The report covers every figure in DIR: ``--only`` merges the figures it computes into
DIR's report (its record ``DIR/report.json``) when that was made with the same grids,
equation set, contact (with ``--contact profile``, the same profiles, smoothing and
table range) and model, and is refused before computing when not.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

from railhunt import cli
from railhunt.figures import models, nonlinear, report
from railhunt.figures.cases import ALL, FIGURES, MODELS, NONLINEAR, PAGES, compute, compute_fig4
from railhunt.figures.claims import Data, claim_118, claims, fig4_claims
from railhunt.figures.plots import plot_fig4, plot_figure
from railhunt.figures.tables import write_csv, write_fig4_csv
from railhunt.model import kernels
from railhunt.model.params import ParameterError, Parameters, UnusedParameterWarning
from railhunt.studies import running, workers

DEFAULT_OUT = Path("results") / "paper"


#: local processes when --jobs is not given (fewer where there are fewer cores)
DEFAULT_JOBS = 2
#: the hidden folder in DIR where a run makes its files before moving them in; one left
#: by a run that was killed (SIGKILL) is removed by the next run into DIR
STAGE_PREFIX = ".figures-"
OLD_STAGES = (STAGE_PREFIX, ".nonlinear-")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m railhunt.figures", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="coarse grids (what CI runs)")
    cli.add_output_arg(ap, DEFAULT_OUT)
    ap.add_argument("--only", default=",".join(ALL), metavar="FIG[,FIG...]",
                    help="which figures: " + ", ".join(ALL) + " (default all); merged into "
                         "the folder's report")
    ap.add_argument("--jobs", type=int, default=None, metavar="N",
                    help=f"local processes (default {DEFAULT_JOBS}; at most the number of "
                         "cores)")
    ap.add_argument("--equations", choices=kernels.EQUATIONS, default="paper",
                    help="the equation set (default paper)")
    ap.add_argument("--contact", choices=kernels.CONTACTS, default="tread",
                    help="the contact model (default tread, the paper's; flange: with the "
                         "flange force beyond the clearance; profile: real profiles, S1002 "
                         "on 60E1 unless the options below say otherwise)")
    cli.add_profile_args(ap)
    return ap


def _jobs(requested: int | None) -> int:
    """``--jobs``, capped at the cores (with a warning); by default DEFAULT_JOBS, or
    fewer where there are fewer cores (silently: the user asked for nothing)."""
    if requested is None:
        return min(DEFAULT_JOBS, workers.available_cores())
    return cli.jobs(requested)


def _run(args) -> int:
    names = list(dict.fromkeys(s.strip() for s in args.only.split(",") if s.strip()))
    unknown = [n for n in names if n not in ALL]
    if unknown or not names:
        raise ParameterError(f"unknown figure {', '.join(unknown) or '(none)'}; choose from "
                             + ", ".join(ALL))
    args.jobs = _jobs(args.jobs)
    out = cli.output_folder(args.out)
    given = ([f"--contact {args.contact}"] if args.contact != "tread" else []) \
        + cli.profile_options_given(args)
    if given and all(n in PAGES for n in names):
        warnings.warn(UnusedParameterWarning(
            f"{', '.join(given)}: the {' and '.join(names)} "
            f"{'page has its' if len(names) == 1 else 'pages have their'} own contact "
            f"models; {'it applies' if len(given) == 1 else 'they apply'} to Figures 4 to "
            "11 only"), stacklevel=2)
    # the profiles read and their table computed with the Appendix values: errors now
    params = cli.with_profile_options(Parameters(), args)
    args.profile = params.profile
    now = report.settings(args.quick, args.equations, args.contact, params.profile_record())
    report.existing(out, names, now)  # refuses a report it cannot merge into, before all
    with cli.owned_folder(out, "figures"):
        old = report.existing(out, names, now)  # again: the folder is ours now
        for stale in (p for p in out.iterdir() if p.is_dir() and p.name.startswith(OLD_STAGES)):
            shutil.rmtree(stale, ignore_errors=True)  # left by a run that was killed
        with tempfile.TemporaryDirectory(dir=out, prefix=STAGE_PREFIX) as stage:
            return _figures(args, out, Path(stage), names, old, now)


def _figures(args, out: Path, stage: Path, names, old, now) -> int:
    """Every figure computed, its files made in ``stage`` and moved into ``out``
    together with the report (so an interruption leaves ``out`` as it was)."""
    command = " ".join(["python -m railhunt.figures", *args.argv])
    start = time.perf_counter()
    figs = [FIGURES[n] for n in names if n in FIGURES]
    page = None
    if NONLINEAR in names:
        page_start = time.perf_counter()
        results = nonlinear.compute(nonlinear.cases(), args.quick, args.jobs, args.equations,
                                    stage)
        page = (results, time.perf_counter() - page_start)
    beyond = models.run(args.quick, args.jobs, args.equations, stage) if MODELS in names \
        else None
    points = compute(figs, args.quick, args.jobs, args.equations, args.contact, args.profile)
    by_figure = {}
    if "fig4" in names:
        rows = compute_fig4(args.quick, args.equations, args.contact, args.profile)
        write_fig4_csv(stage / "fig4.csv", rows)
        plot_fig4(stage / "fig4.png", rows, args.equations, args.contact)
        by_figure["fig4"] = fig4_claims(rows)
    not_drawn = []
    for f in figs:
        write_csv(stage / f"{f.name}.csv", f, points, args.quick)
        not_drawn += [f"{f.name}.png: not drawn: {t}" for t in
                      plot_figure(stage / f"{f.name}.png", f, points, args.quick,
                                  args.equations, args.contact)]
    if page is not None:
        results, page_wall = page
        table = nonlinear.rows(results)
        nonlinear.publish(stage, stage, results)
    found = claims(Data(points, args.quick), {f.name for f in figs})
    for f in figs:
        by_figure[f.name] = [c for c in found if c.figure == f.name]
    across = [c for c in found if c.figure == "all"]
    note = claim_118(args.quick)
    wall = time.perf_counter() - start
    sections = {n: report.section(n, args.quick, by_figure[n], command, wall) for n in names
                if n not in PAGES}
    if page is not None:
        sections[NONLINEAR] = nonlinear.section(table, args.quick, command, wall, page_wall)
    if beyond is not None:
        model_rows, models_wall, not_drawn_models = beyond
        not_drawn += [f"{MODELS}.png: not drawn: {t}" for t in not_drawn_models]
        sections[MODELS] = models.section(model_rows, args.quick, command, wall, models_wall)
    record = report.merged(old, now, sections, across, command, wall, note)
    running.check_interrupted()  # a signal whose KeyboardInterrupt was swallowed
    with running.signals_held():  # every file, then the report, or none of them
        for made in sorted(stage.iterdir()):
            os.replace(made, out / made.name)
        path = report.write(out, record)
    for c in report.claims_of(record):
        print(f"{c.figure:>6}  {c.verdict:<10} {c.text}")
    for line in not_drawn:
        print(line)
    if page is not None:
        for r in table:
            print(f"{NONLINEAR}  {r['case']}: {nonlinear.summary_line(r)}")
    if beyond is not None:
        for line in models.summary_lines(beyond[0]):
            print(f"{MODELS}  {line}")
    kept = [n for n in record["figures"] if n not in names]
    print(f"wrote {path} and the figures' CSV and PNG files "
          f"({time.perf_counter() - start:.0f} s)"
          + (f"; the report keeps {', '.join(kept)} from the earlier run" if kept else ""))
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = _parser()
    ap.set_defaults(argv=argv)
    return cli.run(_run, ap, argv)
