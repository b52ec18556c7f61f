"""Critical speed over a grid of one or two parameters: ``python -m railhunt.sweep``.

With no arguments it runs the paper's Fig. 5 case: Vcr against Kpx on the 6250 m
curve, 6, 14 and 20 DOF, linear and nonlinear creep, Csx = 6e4 N s/m.

Nothing computed is lost (:mod:`railhunt.studies.journal`): each finished point is appended
to ``DIR/results.partial.csv`` and flushed as it completes; ``DIR/results.csv`` is
written (atomically, in grid order) only when every point is done. After an
interruption, the same command with ``--resume`` computes only the missing points and
ends with the same ``results.csv`` a clean run gives.

One run owns ``DIR`` at a time (a lock the kernel releases when the run ends, however
it ends); a second run into it is refused before it touches anything. Ctrl-C or
SIGTERM cancels the queued points, kills the workers and leaves the journal whole;
no worker outlives the sweep (see :mod:`railhunt.studies.workers`). With ``--scheduler`` the
points run on a Dask cluster instead (:mod:`railhunt.studies.distributed`).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import signal
import sys
from dataclasses import dataclass
from importlib.metadata import version
from itertools import product
from pathlib import Path

import numpy as np

from railhunt import cli
from railhunt.model import kernels, worksize
from railhunt.model.params import ParameterError, Parameters, parse_assignment, validate
from railhunt.studies import journal, warmup
from railhunt.studies.points import (  # noqa: F401
    RESULT_COLUMNS,
    Point,
    check_combinations,
    compute_line,
    compute_point,
    names_of,
    result_row,
)

DEFAULT_OUT = Path("results") / "sweep"
DEFAULT_CASE = ["--vary", "Kpx=1e5:3e6:30", "--dof", "6,14,20", "--creep", "linear,nonlinear",
                "--set", "Csx=6e4", "--plot", "--out", str(Path("results") / "fig5-kpx")]
RESULTS = journal.RESULTS
PARTIAL = journal.PARTIAL
SPEC = "sweep.json"
PLOT = "vcr.png"
# The options that define the grid (the case). When none of them is given, the case is
# DEFAULT_CASE's; the others only say how and where to run it.
CASE_OPTIONS = ("vary", "log", "dof", "creep", "equations", "contact", "track", "friction",
                "params", "set", "speed_range",
                *(dest for _, dest, _, _ in cli.PROFILE_OPTIONS), "conical_table")
RUN_OPTIONS = ("out", "plot", "jobs", "scheduler", "resume", "quiet", "method")
METHODS = ("search", "continuation")
#: the most points a sweep may have (models times grid values; see journal.MAX_ITEMS)
MAX_POINTS = journal.MAX_ITEMS


@dataclass(frozen=True)
class Axis:
    name: str
    values: tuple[float, ...]


def _is_range(text: str) -> bool:
    """Whether a ``--vary`` value is ``NAME=START:STOP:NUM`` (not a value list)."""
    return ":" in text.partition("=")[2]


def parse_vary(text: str, log: bool) -> Axis:
    """``NAME=START:STOP:NUM`` or ``NAME=V1,V2,...`` -> Axis (values validated)."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not name or not spec.strip():
        raise ParameterError(f"--vary {text!r}: expected NAME=START:STOP:NUM or NAME=V1,V2,...")
    validate(name, table_default(name))  # unknown names fail here, with the known list
    if _is_range(text):
        parts = spec.split(":")
        if len(parts) != 3:
            raise ParameterError(f"--vary {text!r}: a range is START:STOP:NUM")
        from railhunt.model.params import to_float
        start, stop = to_float(name, parts[0]), to_float(name, parts[1])
        try:
            num = int(parts[2])
        except ValueError:
            raise ParameterError(f"--vary {text!r}: NUM must be a whole number") from None
        if num < 1:
            raise ParameterError(f"--vary {text!r}: the range is empty (NUM = {num})")
        # refused before the values are made
        worksize.refuse_over(num, MAX_POINTS, f"--vary {text!r}: NUM =", "values",
                             "points a sweep may have", "use a smaller NUM")
        if num > 1 and start == stop:
            raise ParameterError(f"--vary {text!r}: START equals STOP")
        if num == 1 and start != stop:
            raise ParameterError(f"--vary {text!r}: NUM = 1 is one value, but START and STOP "
                                 f"differ (write {name}=VALUE)")
        if log:
            if start <= 0 or stop <= 0:
                raise ParameterError(f"--vary {text!r}: --log needs positive START and STOP")
            values = np.geomspace(start, stop, num)
        else:
            values = np.linspace(start, stop, num)
    else:
        items = [s.strip() for s in spec.split(",")]
        if any(not s for s in items):
            raise ParameterError(f"--vary {text!r}: empty value in the list")
        from railhunt.model.params import to_float
        values = [to_float(name, s) for s in items]
    values = tuple(float(f"{v:.12g}") for v in values)
    for v in values:
        validate(name, v)
    if len(set(values)) != len(values):
        raise ParameterError(f"--vary {text!r}: repeated values")
    return Axis(name, values)


def table_default(name: str) -> float:
    from railhunt.model.params import table
    info = table().get(name)
    return 1.0 if info is None else info.default


def _in_case(flag: str) -> str:
    """What DEFAULT_CASE gives ``flag`` (for the help)."""
    values = [DEFAULT_CASE[i + 1] for i, a in enumerate(DEFAULT_CASE[:-1]) if a == flag]
    return " ".join(values) or "none"


def _help(ap: argparse.ArgumentParser, flag: str, extra: str) -> None:
    """Add ``extra`` to the help of ``flag`` (an option of the shared model options)."""
    action = next(a for a in ap._actions if flag in a.option_strings)
    action.help += extra


def _parser(given_only: bool = False) -> argparse.ArgumentParser:
    """The command line; with ``given_only`` the namespace holds only the options given."""
    ap = argparse.ArgumentParser(
        prog="python -m railhunt.sweep",
        description="Critical speed over a grid of one or two parameters. With none of "
                    "the options that define the grid (only --out, --plot, --jobs, --scheduler, "
                    "--resume, --quiet, --method, or nothing): the paper's Fig. 5 case ("
                    + " ".join(DEFAULT_CASE) + "), whose values the defaults below name as "
                    "'Fig. 5 case'.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vary", action="append", default=[], metavar="NAME=START:STOP:NUM",
                    help="a varied parameter, NAME=START:STOP:NUM or NAME=V1,V2,... "
                         f"(once or twice; at most {MAX_POINTS:,} points in all, counting "
                         "every --dof and --creep; no default: required, except for the default "
                         f"Fig. 5 case: {_in_case('--vary')})")
    ap.add_argument("--log", action="store_true",
                    help="geometric spacing of START:STOP:NUM (default: linear)")
    cli.add_model_args(ap, multiple=True, default_dof=f"20; Fig. 5 case: {_in_case('--dof')}",
                       default_creep=f"nonlinear; Fig. 5 case: {_in_case('--creep')}")
    _help(ap, "--set", f" (default: none; Fig. 5 case: {_in_case('--set')})")
    _help(ap, "--params", " (default: none)")
    cli.add_output_arg(ap, DEFAULT_OUT, more=f"; Fig. 5 case: {_in_case('--out')}")
    ap.add_argument("--plot", action="store_true",
                    help=f"write DIR/{PLOT} (default: not written; the Fig. 5 case writes it)")
    cli.add_executor_args(ap)
    ap.add_argument("--resume", action="store_true",
                    help="compute only the points missing from an interrupted sweep in DIR "
                         "(default: a new sweep, replacing DIR's results)")
    ap.add_argument("--quiet", action="store_true",
                    help="no progress bar (default: a progress bar on stderr)")
    ap.add_argument("--method", choices=METHODS, default="search",
                    help="search: every point searched on its own (default); continuation: "
                         "each line along the first varied parameter followed on its Hopf "
                         "curves from a search at its first point (the same results to 0.01 "
                         "km/h)")
    if given_only:  # (set_defaults would not do: it sets parser-level defaults as well)
        for action in ap._actions:
            if action.dest in CASE_OPTIONS + RUN_OPTIONS:
                action.default = argparse.SUPPRESS
    return ap


def _with_defaults(given: argparse.Namespace) -> argparse.Namespace:
    """All options of a run: those given, the rest from DEFAULT_CASE when no option
    that defines the grid was given, else the parser's defaults."""
    case_given = any(hasattr(given, dest) for dest in CASE_OPTIONS)
    base = _parser().parse_args([] if case_given else DEFAULT_CASE)
    return argparse.Namespace(**{**vars(base), **vars(given)})


def _columns(axes: list[Axis]) -> list[str]:
    return ["dof", "creep", "contact"] + [a.name for a in axes] + RESULT_COLUMNS


def _spec(args, axes, dofs, creeps, params: Parameters, speed_range) -> dict:
    """Everything needed to reproduce the sweep (the part compared on --resume first)."""
    varied = {a.name for a in axes}  # their fixed values are not used: not recorded
    config = {
        "vary": {a.name: list(a.values) for a in axes},
        "dof": dofs, "creep": creeps, "equations": args.equations,
        "contact": args.contact, "track": args.track,
        "speed_range_kmh": list(speed_range),
        "params": {n: v for n, v in params.as_dict().items() if n not in varied},
        "assumed": [n for n in params.assumed() if n not in varied],
        "model_hash": kernels.manifest()["source_hash"],
    }
    radii = next((a.values for a in axes if a.name == "R"), ())
    if "phise" not in varied and any(math.isinf(v) for v in radii):
        # R = inf is tangent track: phise there is 0 unless set (the title says which)
        at_inf = Parameters(dict(params.overrides, R=math.inf), params.track)
        config["phise_at_R_inf"] = at_inf.values["phise"]
    return {
        "config": config,
        "points": len(dofs) * len(creeps) * math.prod(len(a.values) for a in axes),
        "versions": {"python": platform.python_version(),
                     **{n: version(n) for n in ("railhunt", "numpy", "scipy", "numba")}},
    }


def _axes(args) -> list[Axis]:
    """The varied parameters, checked against each other and against ``--log``/``--set``."""
    if not args.vary:
        raise ParameterError("give --vary NAME=START:STOP:NUM (or none of the options that "
                             "define the grid, for the default Fig. 5 case)")
    if len(args.vary) > 2:
        raise ParameterError("--vary is given once or twice")
    axes = [parse_vary(text, args.log) for text in args.vary]
    if len({a.name for a in axes}) != len(axes):
        raise ParameterError("the two --vary parameters must differ")
    if args.log and not any(_is_range(text) for text in args.vary):
        raise ParameterError("--log spaces a --vary NAME=START:STOP:NUM range geometrically; "
                             "a list of values is used as given (drop --log)")
    fixed = {parse_assignment(text)[0] for text in args.set}
    for a in axes:
        if a.name in fixed:
            raise ParameterError(f"{a.name} is given both by --set and by --vary; drop one")
    return axes


def _check_size(axes: list[Axis], dofs: list, creeps: list) -> None:
    """Refuse a grid of more than MAX_POINTS points, before its points are made."""
    sizes = [len(dofs), len(creeps), *(len(a.values) for a in axes)]
    parts = [f"{len(dofs)} --dof", f"{len(creeps)} --creep",
             *(f"{len(a.values)} {a.name}" for a in axes)]
    worksize.refuse_over(math.prod(sizes), MAX_POINTS, "the grid has",
                         f"points ({' x '.join(parts)})", "a sweep may have", "use fewer values")


def _run(given) -> int:
    args = _with_defaults(given)
    axes = _axes(args)
    params = cli.parameters(args, {a.name: a.values[0] for a in axes})
    dofs = list(dict.fromkeys(args.dof or [20]))
    creeps = list(dict.fromkeys(args.creep or ["nonlinear"]))
    _check_size(axes, dofs, creeps)  # before its points are checked one by one
    check_combinations(params, names_of(axes), product(*[a.values for a in axes]))
    speed_range = cli.speed_range(args.speed_range)
    out = cli.output_folder(args.out)
    recorded = json.loads(cli.json_text(_spec(args, axes, dofs, creeps, params, speed_range)))
    names = tuple(a.name for a in axes)
    study = journal.Study(out, SPEC, _columns(axes), ("dof", "creep", *names),
                          products=(PLOT,), compared={"method": "search"})
    if args.resume:
        study.require_record()
    executor = cli.executor(args)  # a cluster is reached before anything is written
    with executor, cli.owned_folder(out, "sweep"), \
            cli.interruptible(signal.SIGTERM, signal.SIGINT) as received:
        points = [Point(d, c, tuple(vals)) for d, c, *vals in
                  product(dofs, creeps, *[a.values for a in axes])]
        base = params.given()  # compute_point applies the track again
        items = [(p.key(), (p, names, base, args.track, speed_range, args.equations,
                            args.contact, params.profile))
                 for p in points]
        fn, batch = compute_point, None
        if args.method == "continuation":
            fn, batch = compute_line, _lines
        elif executor.describe()["scheduler"] is None:  # a first run compiles on every core
            warmup.prepare(warmup.search_tasks(
                [(d, c, args.equations, args.contact) for d in dofs for c in creeps]), args.jobs)
        rows, code = study.run(dict(recorded, executor=executor.describe(),
                                    method=args.method),
                               items, fn, executor, args.resume, args.quiet, batch=batch,
                               received=received)
        if rows is None:
            return code
        if args.plot:
            plot(out / PLOT, rows, axes, dofs, creeps)
    print(table(rows, axes, dofs, creeps))
    print(f"\nwrote {study.final}" + (f" and {out / PLOT}" if args.plot else "")
          + f"; {out / SPEC}")
    return 0


def _lines(pending: list[tuple[tuple, tuple]]) -> list[tuple]:
    """The pending points grouped into lines along the first varied parameter (one per
    model and value of the second), as calls of :func:`compute_line`."""
    lines: dict[tuple, list] = {}
    for _, (p, *rest) in pending:
        lines.setdefault((p.dof, p.creep, p.values[1:]), []).append((p, rest))
    return [([p for p, _ in line], *line[0][1]) for line in lines.values()]


def _label(dof, creep, extra=""):
    return f"{dof}-DOF {creep}{extra}"


def table(rows: list[dict], axes: list[Axis], dofs, creeps) -> str:
    """Vcr (km/h) by grid point, one column per (dof, creep)."""
    combos = [(str(d), c) for d in dofs for c in creeps]
    names = [a.name for a in axes]
    head = names + [_label(d, c) for d, c in combos]
    index = {(r["dof"], r["creep"], *(r[n] for n in names)): r for r in rows}
    contacts = sorted({r.get("contact") or "tread" for r in rows})
    lines = [] if contacts == ["tread"] else [f"({'/'.join(contacts)} contact)"]
    lines.append("  ".join(f"{h:>18}" for h in head))
    for vals in product(*[a.values for a in axes]):
        cells = [f"{v:>18.6g}" for v in vals]
        for d, c in combos:
            r = index[(d, c, *(repr(v) for v in vals))]
            if r["status"] == "outside-model":  # the numbers are not the vehicle's
                cell = "outside-model"
            elif r["vcr_kmh"]:
                cell = ("<=" if r["status"] == "unstable-below-range" else "") + r["vcr_kmh"] \
                    + ("*" if r["mode_body"] == "car body" else "")
            else:
                cell = {"stable": "stable", "no-equilibrium": "stable/no-eq"}.get(
                    r["status"], r["status"])
            cells.append(f"{cell:>18}")
        lines.append("  ".join(cells))
    lines.append("(* first instability is a car-body mode; <=: already unstable at the lower "
                 "end of the speed range; stable: no instability in the speed range; no-eq: "
                 "the equilibrium is lost before any instability; outside-model: a wheelset "
                 "beyond the flange clearance at every speed, see results.csv)")
    return "\n".join(lines)


def plot(path: Path, rows: list[dict], axes: list[Axis], dofs, creeps,
         spec: dict | None = None) -> list[str]:
    """Vcr against the first varied parameter, one curve per (dof, creep); with a
    second varied parameter, one per its value too, coloured by it (a colour bar,
    logarithmic when its values span a decade or more). Every point is drawn (stable
    ones on a dotted line at the top of the speed range, infinite values such as
    ``R = inf`` past a dotted line at the right) or listed as not drawable, in the plot
    and on stderr; the list is returned. ``spec``: the sweep's ``sweep.json`` (read from
    beside ``path`` when not given) for the speed range and the title."""
    from railhunt.report import plotting as pl
    from railhunt.report import vcrplot as vp

    if spec is None:
        try:
            spec = json.loads((Path(path).parent / SPEC).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            spec = {}
    config = spec.get("config", {}) if isinstance(spec, dict) else {}
    low, top = config.get("speed_range_kmh", (10.0, 700.0))
    names = [a.name for a in axes]

    def point(r):
        def num(key):
            return float(r[key]) if r.get(key) else None
        return vp.VcrPoint(float(r[names[0]]), num("vcr_kmh"), r["status"],
                           r.get("mode_body") == "car body", bool(r.get("flags")),
                           num("equilibrium_lost_kmh"),
                           r.get("message", "") if r["status"] == "failed" else "")

    seconds = axes[1].values if len(axes) > 1 else (None,)
    series = []
    for d in dofs:
        for c in creeps:
            by_second = {s: [point(r) for r in rows if r["dof"] == str(d) and r["creep"] == c
                             and (s is None or r[names[1]] == repr(s))] for s in seconds}
            series.append((_label(d, c), c != "linear", by_second))
    contact = config.get("contact", "tread")
    models = [f"{'/'.join(map(str, dofs))}-DOF, {'/'.join(creeps)} creep"
              + ("" if contact == "tread" else f", {contact} contact")]
    title = "critical hunting speed: " + pl.case_title(
        models, config.get("equations"), config.get("params"), names,
        phise_at_inf=config.get("phise_at_R_inf"))
    notes = vp.Notes(top=float(top), low=float(low), xname=names[0])
    fig = vp.vcr_figure(series, names[0], (names[1], axes[1].values) if len(axes) > 1 else None,
                        notes, title)
    pl.save(fig, path)
    for text in notes.not_drawn:
        print(f"{path}: not drawn: {text}", file=sys.stderr)
    return notes.not_drawn


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    return cli.run(_run, _parser(given_only=True), argv)


if __name__ == "__main__":
    sys.exit(main())
