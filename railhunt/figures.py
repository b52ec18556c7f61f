"""The paper's Figures 4 to 11, computed, plotted and set beside the paper's claims.

    python -m railhunt.figures [--quick] [--out DIR] [--only fig5,fig7] [--jobs N]

For each figure: ``DIR/figN.csv`` (every point), ``DIR/figN.png`` (laid out like the
paper) and one ``DIR/report.md`` with the images inline and, beside each figure, the
claims Section 4 and the Conclusions make about it with our verdict and the numbers
that decide it. The axis ranges are ours (the text does not give them) and are
recorded in the report. ``--quick`` uses coarse grids (what CI runs).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np

from railhunt import cli, kernels
from railhunt.analysis import EquilibriumError
from railhunt.critical import SPEED_RANGE, critical_speed, scan
from railhunt.params import ParameterError, Parameters

DEFAULT_OUT = Path("results") / "paper"
CSX = {"Csx": 6e4}
RADII = (2500.0, 4000.0, 6250.0, 10000.0)
TANGENT = {"R": math.inf, "phise": 0.0}


@dataclass(frozen=True)
class Curve:
    dof: int
    creep: str
    fixed: tuple[tuple[str, float], ...] = ()

    @property
    def label(self) -> str:
        extra = "".join(f", {k} = {v:g} m" for k, v in self.fixed if k == "R")
        return f"{self.dof}-DOF {self.creep}{extra}"


@dataclass(frozen=True)
class Figure:
    """One of the paper's figures: the varied parameter, its grid, fixed values, panels."""

    name: str
    title: str
    param: str
    grid: tuple[float, float, int, bool]        # start, stop, points, geometric
    quick_points: int
    fixed: dict
    panels: tuple[tuple[str, tuple[Curve, ...]], ...]

    def values(self, quick: bool) -> np.ndarray:
        start, stop, num, geometric = self.grid
        num = self.quick_points if quick else num
        vals = np.geomspace(start, stop, num) if geometric else np.linspace(start, stop, num)
        return np.array([float(f"{v:.6g}") for v in vals])


def _both(dofs, fixed=()) -> tuple[Curve, ...]:
    return tuple(Curve(d, c, fixed) for d in dofs for c in ("linear", "nonlinear"))


def _vs_20(name, title, param, grid, quick, fixed):
    return Figure(name, title, param, grid, quick, fixed,
                  (("(a) 6 and 20 DOF", _both((6, 20))), ("(b) 14 and 20 DOF", _both((14, 20)))))


def _all_dof(name, title, param, grid, quick, fixed):
    return Figure(name, title, param, grid, quick, fixed, (("", _both((6, 14, 20))),))


def _vertical(name, title, param, grid, quick):
    radii = tuple(Curve(20, "nonlinear", (("R", r),)) for r in RADII)
    return Figure(name, title, param, grid, quick, dict(CSX),
                  (("(a) 20 DOF, R = 6250 m", _both((20,))), ("(b) 20 DOF nonlinear", radii)))


FIGURES: dict[str, Figure] = {f.name: f for f in (
    _vs_20("fig5", "Kpx on the 6250 m curve", "Kpx", (1e5, 3e6, 30, False), 6, dict(CSX)),
    _vs_20("fig6", "Kpx on tangent track", "Kpx", (1e5, 3e6, 30, False), 6,
           {**CSX, **TANGENT}),
    _all_dof("fig7", "Kpy on the 6250 m curve", "Kpy", (5e4, 2e6, 20, True), 5, dict(CSX)),
    _vs_20("fig8", "Csx on the 6250 m curve", "Csx", (1e3, 1e5, 21, True), 5, {}),
    _all_dof("fig9", "Ksx on the 6250 m curve", "Ksx", (5e3, 5e5, 20, True), 5, dict(CSX)),
    _vertical("fig10", "Ksz: 20 DOF, and radii", "Ksz", (5e4, 2e6, 20, True), 5),
    _vertical("fig11", "Csz: 20 DOF, and radii", "Csz", (5e3, 2e5, 20, True), 5),
)}
FIG4_DOFS = (6, 14, 20)
ALL = ("fig4",) + tuple(FIGURES)


# --- computing ---------------------------------------------------------------------

def solve_point(dof: int, creep: str, overrides: tuple[tuple[str, float], ...],
                equations: str = "paper") -> dict:
    """One critical speed search as plain data (a failed equilibrium is data too)."""
    try:
        return critical_speed(dof, creep, dict(overrides), equations=equations).as_dict()
    except EquilibriumError as exc:
        return {"status": "failed", "message": str(exc), "vcr_kmh": None, "intervals": [],
                "mode_body": None, "frequency_hz": None, "flags": [],
                "equilibrium_lost_kmh": None, "interval_details": []}


def _tasks(fig: Figure, quick: bool):
    for panel, curves in fig.panels:
        for curve in curves:
            for x in fig.values(quick):
                overrides = {**fig.fixed, **dict(curve.fixed), fig.param: float(x)}
                yield panel, curve, float(x), tuple(sorted(overrides.items()))


def compute(figs: list[Figure], quick: bool, jobs: int, equations: str = "paper") -> dict:
    """Every point of every figure: {(fig, panel, curve, x): result}."""
    tasks = [(f.name, *t) for f in figs for t in _tasks(f, quick)]
    unique = sorted({(c.dof, c.creep, o, equations) for _, _, c, _, o in tasks},
                    key=lambda t: (t[0], t[1], repr(t[2])))
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = dict(zip(unique, pool.map(solve_point, *zip(*unique), chunksize=4)))
    else:
        results = {u: solve_point(*u) for u in unique}
    return {(fn, panel, c, x): results[(c.dof, c.creep, o, equations)]
            for fn, panel, c, x, o in tasks}


@dataclass
class Bound:
    """What a point says about Vcr: exact, or only a lower bound."""

    lo: float
    hi: float
    car_body: bool = False

    @property
    def exact(self) -> bool:
        return self.lo == self.hi


def bound(r: dict) -> Bound:
    if r["status"] == "unstable":
        return Bound(r["vcr_kmh"], r["vcr_kmh"], r["mode_body"] == "car body")
    if r["status"] == "unstable-below-range":  # Vcr is at most the range's lower end
        return Bound(0.0, r["vcr_kmh"], r["mode_body"] == "car body")
    if r["status"] == "stable":
        return Bound(SPEED_RANGE[1], math.inf)
    if r["status"] == "no-equilibrium":
        return Bound(r["equilibrium_lost_kmh"], math.inf)
    return Bound(math.nan, math.nan)


# --- claims ------------------------------------------------------------------------

@dataclass
class Claim:
    figure: str
    text: str
    verdict: str = ""
    evidence: str = ""


class Data:
    """Vcr bounds of the computed curves, by figure, DOF, creep and radius."""

    def __init__(self, points: dict, quick: bool):
        self.points, self.quick = points, quick

    def curve(self, fig: str, dof: int, creep: str, R: float | None = None):
        f = FIGURES[fig]
        for panel, curves in f.panels:
            for c in curves:
                if c.dof == dof and c.creep == creep and dict(c.fixed).get("R") == R:
                    xs = f.values(self.quick)
                    return xs, [bound(self.points[(fig, panel, c, float(x))]) for x in xs]
        raise KeyError((fig, dof, creep, R))


def _greater(a: Bound, b: Bound):
    if math.isnan(a.lo) or math.isnan(b.lo):
        return None
    if a.lo > b.hi:
        return True
    if a.hi < b.lo:
        return False
    return None  # both bounded below: undecided


def _same(a: Bound, b: Bound, tol=0.02):
    if a.exact and b.exact:
        return abs(a.lo - b.lo) <= max(2.0, tol * max(a.lo, b.lo))
    if math.isinf(a.hi) and math.isinf(b.hi):
        return None
    return False if (a.exact or b.exact) and (math.isinf(a.hi) or math.isinf(b.hi)) else None


def _tally(results: list, xs, quantifier: str, where_false: bool = True) -> tuple[str, str]:
    decided = [(x, r) for x, r in zip(xs, results) if r is not None]
    n_true = sum(1 for _, r in decided if r)
    n = len(decided)
    undecided = len(results) - n
    if n == 0:
        return "undecided", f"no decided points ({undecided} undecided)"
    frac = n_true / n
    if quantifier == "all":
        verdict = "agrees" if n_true == n else ("partly" if frac >= 0.5 else "disagrees")
    else:  # "most"
        verdict = "agrees" if frac >= 0.7 else ("partly" if frac >= 0.4 else "disagrees")
    false_at = [f"{x:.3g}" for x, r in decided if not r][:6] if where_false else []
    text = f"holds at {n_true} of {n} decided points"
    if false_at:
        text += f" (not at {', '.join(false_at)}{', ...' if n - n_true > 6 else ''})"
    if undecided:
        text += f"; {undecided} undecided (stable or equilibrium lost in the range)"
    return verdict, text


def compare(data: Data, fig: str, a: tuple, b: tuple, quantifier: str, relation="greater",
            where=None) -> tuple[str, str]:
    xs, A = data.curve(fig, *a)
    _, B = data.curve(fig, *b)
    rel = _greater if relation == "greater" else _same
    res = [rel(p, q) if (where is None or where(x)) else None for x, p, q in zip(xs, A, B)]
    keep = [i for i, x in enumerate(xs) if where is None or where(x)]
    return _tally([res[i] for i in keep], [xs[i] for i in keep], quantifier)


def compare_all_pairs(data, fig, pairs, quantifier, relation="greater", where=None):
    """Each pair of curves compared by :func:`compare`; the verdicts combined."""
    parts, verdicts = [], []
    for a, b in pairs:
        v, e = compare(data, fig, a, b, quantifier, relation, where)
        verdicts.append(v)
        parts.append(f"{_name(a)} vs {_name(b)}: {e}")
    return _combine(verdicts), "; ".join(parts)


def _name(c):
    return f"{c[0]}-DOF {c[1]}" + (f" R={c[2]:g}" if len(c) > 2 and c[2] else "")


def _combine(verdicts):
    if all(v == "agrees" for v in verdicts):
        return "agrees"
    if all(v in ("disagrees", "undecided") for v in verdicts):
        return "disagrees" if "disagrees" in verdicts else "undecided"
    return "partly"


def trend(data, fig, curves, shape: str) -> tuple[str, str]:
    """shape: 'increasing', 'decreasing', 'rise-fall' or 'fall-rise'."""
    verdicts, parts = [], []
    for c in curves:
        xs, B = data.curve(fig, *c)
        vals = [b.lo if b.exact else np.nan for b in B]
        finite = [(x, v) for x, v in zip(xs, vals) if np.isfinite(v)]
        if len(finite) < 3:
            verdicts.append("undecided")
            parts.append(f"{_name(c)}: too few unstable points")
            continue
        x, v = map(np.array, zip(*finite))
        d = np.diff(v)
        if shape in ("increasing", "decreasing"):
            good = np.mean(d > 0) if shape == "increasing" else np.mean(d < 0)
            verdict = "agrees" if good >= 0.9 else ("partly" if good >= 0.6 else "disagrees")
            parts.append(f"{_name(c)}: {100 * good:.0f} % of steps {shape[:-3]}e, "
                         f"{v[0]:.1f} to {v[-1]:.1f} km/h")
        else:
            k = int(np.argmax(v) if shape == "rise-fall" else np.argmin(v))
            first = d[:k] > 0 if shape == "rise-fall" else d[:k] < 0
            second = d[k:] < 0 if shape == "rise-fall" else d[k:] > 0
            interior = 0 < k < len(v) - 1
            ok = interior and (first.mean() if k else 1) >= 0.8 and \
                (second.mean() if len(second) else 1) >= 0.8
            verdict = "agrees" if ok else ("partly" if interior else "disagrees")
            word = "maximum" if shape == "rise-fall" else "minimum"
            parts.append(f"{_name(c)}: {word} {v[k]:.1f} km/h at {x[k]:.3g}"
                         + ("" if interior else " (at the end of the range)"))
        verdicts.append(verdict)
    return _combine(verdicts), "; ".join(parts)


def radius_order(data, fig) -> tuple[str, str]:
    """Vcr increases with the radius at each grid value."""
    curves = [data.curve(fig, 20, "nonlinear", r)[1] for r in RADII]
    xs = FIGURES[fig].values(data.quick)
    res = []
    for i in range(len(xs)):
        steps = [_greater(curves[k + 1][i], curves[k][i]) for k in range(len(RADII) - 1)]
        res.append(None if any(s is None for s in steps) else all(steps))
    return _tally(res, xs, "most")


def claims(data: Data, figs: set[str]) -> list[Claim]:
    L, N = "linear", "nonlinear"
    out: list[Claim] = []

    def add(fig, text, fn):
        if fig in figs or fig == "all" and figs >= set(FIGURES):
            c = Claim(fig, text)
            c.verdict, c.evidence = fn()
            out.append(c)

    lin_nl = lambda fig, dofs, q: compare_all_pairs(  # noqa: E731
        data, fig, [((d, L), (d, N)) for d in dofs], q)
    add("fig5", "Vcr first increases and then decreases as Kpx increases (in general)",
        lambda: trend(data, "fig5", [(d, c) for d in (6, 14, 20) for c in (L, N)], "rise-fall"))
    add("fig5", "linear creep gives higher Vcr than nonlinear creep, same DOF",
        lambda: lin_nl("fig5", (6, 14, 20), "most"))
    add("fig5", "(a) 6-DOF Vcr above 20-DOF at all Kpx, both creep models",
        lambda: compare_all_pairs(data, "fig5", [((6, L), (20, L)), ((6, N), (20, N))], "all"))
    add("fig5", "(b) 14-DOF Vcr above 20-DOF for most Kpx, both creep models",
        lambda: compare_all_pairs(data, "fig5", [((14, L), (20, L)), ((14, N), (20, N))],
                                  "most"))
    add("fig5", "(b) at higher Kpx, 20-DOF Vcr above 14-DOF",
        lambda: _high(data, "fig5", (20, N), (14, N), (20, L), (14, L)))
    add("fig6", "(a) 20-DOF and 6-DOF: linear and nonlinear Vcr virtually identical",
        lambda: compare_all_pairs(data, "fig6", [((6, L), (6, N)), ((20, L), (20, N))], "most",
                                  relation="same"))
    add("fig6", "(a) 20-DOF Vcr below 6-DOF at all Kpx",
        lambda: compare_all_pairs(data, "fig6", [((6, L), (20, L)), ((6, N), (20, N))], "all"))
    add("fig6", "(b) 14-DOF: linear Vcr noticeably above nonlinear beyond a critical Kpx",
        lambda: _high(data, "fig6", (14, L), (14, N)))
    add("fig6", "(b) at Kpx above 21e5 N/m, 20-DOF Vcr above 14-DOF",
        lambda: _where(data, "fig6", [((20, L), (14, L)), ((20, N), (14, N))],
                       lambda x: x > 2.1e6, "all"))
    add("fig7", "Vcr increases with Kpy irrespective of creep model and DOF",
        lambda: trend(data, "fig7", [(d, c) for d in (6, 14, 20) for c in (L, N)], "increasing"))
    add("fig7", "linear Vcr consistently above nonlinear", lambda: lin_nl("fig7", (6, 14, 20),
                                                                       "all"))
    add("fig7", "6-DOF and 14-DOF Vcr above 20-DOF, both creep models",
        lambda: compare_all_pairs(data, "fig7", [((6, L), (20, L)), ((6, N), (20, N)),
                                                 ((14, L), (20, L)), ((14, N), (20, N))], "most"))
    add("fig8", "Vcr increases as Csx increases (in general)",
        lambda: trend(data, "fig8", [(d, c) for d in (6, 14, 20) for c in (L, N)], "increasing"))
    add("fig8", "(a) nonlinear: 6-DOF Vcr consistently above 20-DOF",
        lambda: compare_all_pairs(data, "fig8", [((6, N), (20, N))], "all"))
    add("fig8", "(a) linear: little difference between 6 and 20 DOF above Csx ~ 5e3 N s/m",
        lambda: _where(data, "fig8", [((6, L), (20, L))], lambda x: x > 5e3, "most", "same"))
    add("fig8", "(a) 20-DOF: nonlinear Vcr above linear for Csx above ~ 5e3 N s/m",
        lambda: _where(data, "fig8", [((20, N), (20, L))], lambda x: x > 5e3, "most"))
    add("fig8", "(a) 6-DOF: linear Vcr consistently above nonlinear",
        lambda: lin_nl("fig8", (6,), "all"))
    add("fig8", "(b) nonlinear: 20-DOF Vcr above 14-DOF at all Csx above 6e3 N s/m",
        lambda: _where(data, "fig8", [((20, N), (14, N))], lambda x: x > 6e3, "all"))
    add("fig8", "(b) linear: 14 and 20 DOF virtually identical above Csx 7e3 N s/m",
        lambda: _where(data, "fig8", [((14, L), (20, L))], lambda x: x > 7e3, "most", "same"))
    add("fig8", "(b) 14-DOF: linear Vcr consistently above nonlinear",
        lambda: lin_nl("fig8", (14,), "all"))
    add("fig9", "Vcr increases monotonically with Ksx in every case",
        lambda: trend(data, "fig9", [(d, c) for d in (6, 14, 20) for c in (L, N)], "increasing"))
    add("fig9", "linear Vcr consistently above nonlinear", lambda: lin_nl("fig9", (6, 14, 20),
                                                                       "all"))
    add("fig9", "6-DOF and 14-DOF Vcr above 20-DOF, both creep models",
        lambda: compare_all_pairs(data, "fig9", [((6, L), (20, L)), ((6, N), (20, N)),
                                                 ((14, L), (20, L)), ((14, N), (20, N))], "most"))
    add("all", "Figs. 5-9, nonlinear creep: 14-DOF Vcr generally above 20-DOF (Vcr on curves "
        "overestimated without vertical and roll motions)",
        lambda: _across(data, [((14, N), (20, N))]))
    add("fig10", "(a) both creep models: Vcr first decreases and then increases with Ksz",
        lambda: trend(data, "fig10", [(20, L), (20, N)], "fall-rise"))
    add("fig10", "(a) linear Vcr consistently above nonlinear", lambda: lin_nl("fig10", (20,),
                                                                        "all"))
    add("fig10", "(b) for a given Ksz, Vcr increases with the track radius",
        lambda: radius_order(data, "fig10"))
    add("fig11", "(a) Vcr increases with Csz irrespective of creep model",
        lambda: trend(data, "fig11", [(20, L), (20, N)], "increasing"))
    add("fig11", "(a) linear Vcr generally above nonlinear", lambda: lin_nl("fig11", (20,),
                                                                      "most"))
    add("fig11", "(a) for low Csz the two creep models differ very little",
        lambda: _where(data, "fig11", [((20, L), (20, N))], lambda x: x <= 1e4, "most", "same"))
    add("fig11", "(b) for a given Csz, Vcr increases with the track radius",
        lambda: radius_order(data, "fig11"))
    add("fig11", "(b) for radii above 6250 m, Vcr decreases as Csz increases",
        lambda: trend(data, "fig11", [(20, N, 10000.0)], "decreasing"))
    add("all", "Conclusions: 6-DOF and 14-DOF Vcr above 20-DOF in the majority of cases",
        lambda: _across(data, [((6, L), (20, L)), ((6, N), (20, N)), ((14, L), (20, L)),
                               ((14, N), (20, N))]))
    add("all", "Conclusions: nonlinear creep gives generally lower Vcr than linear creep",
        lambda: _across(data, [((d, L), (d, N)) for d in (6, 14, 20)]))
    return out


def _where(data, fig, pairs, where, quantifier, relation="greater"):
    """:func:`compare_all_pairs` on the grid values where ``where(x)`` holds."""
    return compare_all_pairs(data, fig, pairs, quantifier, relation, where)


def _high(data, fig, *curves):
    """The upper third of the grid: the first curve of each pair above the second."""
    xs = FIGURES[fig].values(data.quick)
    cut = xs[int(len(xs) * 2 / 3)]
    pairs = [(curves[i], curves[i + 1]) for i in range(0, len(curves), 2)]
    return _where(data, fig, pairs, lambda x: x >= cut, "most")


def _across(data, pairs):
    res, n_fig = [], 0
    for fig in ("fig5", "fig6", "fig7", "fig8", "fig9"):
        n_fig += 1
        for a, b in pairs:
            xs, A = data.curve(fig, *a)
            _, B = data.curve(fig, *b)
            res += [_greater(p, q) for p, q in zip(A, B)]
    verdict, text = _tally(res, list(range(len(res))), "most", where_false=False)
    return verdict, text + f" (Figs. 5-9, {n_fig} figures)"


# --- output -------------------------------------------------------------------------

def write_csv(path: Path, fig: Figure, points: dict, quick: bool) -> None:
    cols = ["panel", "curve", "dof", "creep", "R", fig.param, "vcr_kmh", "frequency_hz",
            "mode_body", "first_instability", "intervals", "flags", "equilibrium_lost_kmh",
            "status"]
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        for panel, c, x, _ in _tasks(fig, quick):
            r = points[(fig.name, panel, c, x)]
            R = dict(c.fixed).get("R", fig.fixed.get("R", 6250.0))
            kind = "" if r["vcr_kmh"] is None else (
                "car body" if r["mode_body"] == "car body" else "bogie hunting")
            w.writerow([panel, c.label, c.dof, c.creep, R, repr(x), _v(r["vcr_kmh"]),
                        _v(r["frequency_hz"]), r["mode_body"] or "", kind,
                        ";".join(f"{a}-{'' if b is None else b}" for a, b in r["intervals"]),
                        "+".join(r["flags"]), _v(r["equilibrium_lost_kmh"]), r["status"]])
    os.replace(tmp, path)


def _v(v):
    return "" if v is None else repr(v)


def plot_figure(path: Path, fig: Figure, points: dict, quick: bool) -> None:
    from railhunt.plotting import save, subplots
    n = len(fig.panels)
    figure, axes = subplots(1, n, figsize=(6.2 * n, 4.4), squeeze=False)
    xs = fig.values(quick)
    for ax, (panel, curves) in zip(axes[0], fig.panels):
        for c in curves:
            rs = [points[(fig.name, panel, c, float(x))] for x in xs]
            ys = np.array([np.nan if r["vcr_kmh"] is None else r["vcr_kmh"] for r in rs])
            style = "-" if c.creep == "linear" else "--"
            line, = ax.plot(xs, ys, style, marker="o", ms=3, label=c.label)
            body = np.array([r["mode_body"] == "car body" for r in rs])
            if body.any():
                ax.plot(xs[body], ys[body], "x", ms=9, mew=2, color=line.get_color())
            flagged = np.array([bool(r["flags"]) for r in rs])
            if flagged.any():
                ax.plot(xs[flagged], ys[flagged], "^", ms=7, mfc="none",
                        color=line.get_color())
        if fig.grid[3]:
            ax.set_xscale("log")
        ax.set_xlabel(f"{fig.param} ({_unit(fig.param)})")
        ax.set_ylabel("critical speed Vcr (km/h)")
        ax.set_title(f"{fig.name[:3].title()}. {fig.name[3:]} {panel}".strip(), fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    figure.suptitle(f"{fig.title}\nx: first instability is a car-body mode; "
                    "triangle: flange or saturation flag at Vcr", fontsize=8)
    figure.tight_layout()
    save(figure, path)


def _unit(name):
    from railhunt.params import table
    return table()[name].unit


def fig4(out: Path, quick: bool, equations: str = "paper") -> list[dict]:
    """Max real part against speed, 6/14/20 DOF, both creep models; data, plot."""
    from railhunt.plotting import save, subplots
    step = 25.0 if quick else 5.0
    speeds = np.arange(SPEED_RANGE[0], SPEED_RANGE[1] + 1e-9, step)
    figure, ax = subplots(figsize=(7, 4.5))
    rows = []
    for d in FIG4_DOFS:
        for c in ("linear", "nonlinear"):
            res = scan(d, c, Parameters(), speeds=speeds, equations=equations)
            ys = [np.nan if isinstance(r, EquilibriumError) else r.max_real for r in res]
            rows += [{"dof": d, "creep": c, "speed_kmh": float(v), "max_real": y}
                     for v, y in zip(speeds, ys)]
            ax.plot(speeds, ys, "-" if c == "linear" else "--", label=f"{d}-DOF {c}")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("speed V (km/h)")
    ax.set_ylabel("max real part of eigenvalues (1/s)")
    ax.set_title("Fig. 4: Appendix values, 6250 m curve (gaps: no equilibrium)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    figure.tight_layout()
    save(figure, out / "fig4.png")
    tmp = out / "fig4.csv.tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["dof", "creep", "speed_kmh", "max_real"],
                           lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({**r, "max_real": "" if np.isnan(r["max_real"]) else repr(r["max_real"])})
    os.replace(tmp, out / "fig4.csv")
    return rows


def fig4_claims(rows) -> list[Claim]:
    out = []
    crossings = {}
    for d in FIG4_DOFS:
        for c in ("linear", "nonlinear"):
            sel = [r for r in rows if r["dof"] == d and r["creep"] == c]
            first = next((r["speed_kmh"] for r in sel if r["max_real"] > 0), None)
            crossings[(d, c)] = first
    text = ", ".join(f"{d}-DOF {c}: {'none' if v is None else f'{v:g} km/h'}"
                     for (d, c), v in crossings.items())
    found = sum(v is not None for v in crossings.values())
    verdict = "agrees" if found == len(crossings) else ("partly" if found else "disagrees")
    out.append(Claim("fig4", "the max real part changes sign from negative to positive, so "
                     "the margin of stability of 6, 14 and 20 DOF can be found", verdict,
                     f"first positive grid speed: {text}"))
    return out


def claim_118(quick: bool) -> str:
    """What the Appendix values give for the paper's 118 km/h statement, and what
    single changes of a parameter would give 118 km/h (a sensitivity, not a fit)."""
    from scipy.optimize import brentq
    r = critical_speed(6, "linear", track="tangent")
    lines = [f"The paper states that its 6-DOF tangent-track linear model gives 118 km/h, "
             f"identical to Ahmadian and Yang [19]. With the Appendix values railhunt gives "
             f"**{r.vcr_kmh:.2f} km/h** ({r.frequency_hz:.2f} Hz, {r.mode_body} mode): "
             "**disagrees**. The paper does not list the parameter set of [19]; checking "
             "the claim needs it."]
    if quick:
        return lines[0]

    def vcr_with(name, value):
        v = critical_speed(6, "linear", {name: value}, track="tangent").vcr_kmh
        return (v if v is not None else SPEED_RANGE[1]) - 118.0

    found = []
    for name, lo, hi in (("Kpx", 1e4, 9e5), ("lam", 0.05, 0.6), ("Kpy", 1e4, 3.9e5)):
        try:
            if vcr_with(name, lo) * vcr_with(name, hi) < 0:
                v = brentq(lambda s: vcr_with(name, s), lo, hi, xtol=1e-4 * hi)
                found.append(f"{name} = {v:.4g}")
            else:
                found.append(f"no {name} in [{lo:g}, {hi:g}]")
        except EquilibriumError:
            found.append(f"{name}: equilibrium fails in [{lo:g}, {hi:g}]")
    lines.append("For orientation only (the model is not adjusted): with every other value "
                 "as in Appendix A, 118 km/h would need " + "; or ".join(found) + ".")
    return " ".join(lines)


def _grid_text(fig: Figure, quick: bool) -> str:
    xs = fig.values(quick)
    spacing = "geometric" if fig.grid[3] else "linear"
    return f"{fig.param} from {xs[0]:g} to {xs[-1]:g} ({len(xs)} points, {spacing})"


def report(out: Path, figs: list[str], claim_list: list[Claim], quick: bool, wall: float,
           note_118: str, argv: list[str], equations: str = "paper") -> Path:
    man = kernels.manifest()
    lines = ["# railhunt and the paper's Figures 4 to 11", "",
             f"Made by `{' '.join(['python -m railhunt.figures', *argv])}`" +
             f" in {wall:.0f} s on {os.cpu_count()} cores "
             f"(Python {platform.python_version()}, numpy {version('numpy')}, "
             f"numba {version('numba')}; model hash `{man['source_hash'][:12]}`)."
             + (" **Quick mode: coarse grids.**" if quick else ""), "",
             f"Every value is what railhunt's model gives (MODEL.md, `{equations}` equations, "
             "Appendix A values except as each caption says; assumed values Icy, hc, Cpx, "
             "Cpy, g at their defaults). Vcr is the lowest speed in 10-700 km/h at which "
             "the largest real part of the eigenvalues becomes positive (the paper's "
             "rule). A point marked x has a car-body mode as its first instability "
             "(low-speed car-body instabilities come before bogie hunting there); a "
             "triangle marks a flange-clearance or creep-saturation flag at Vcr. Missing "
             "points: stable up to 700 km/h, or the equilibrium branch ends (creep "
             "saturation) before any instability. The verdicts compare the paper's words "
             "with our numbers: *agrees* (all, or for 'most'/'generally' at least 70 % of "
             "the decided points), *partly*, *disagrees*.", ""]
    counts = {v: sum(1 for c in claim_list if c.verdict == v)
              for v in ("agrees", "partly", "disagrees", "undecided")}
    lines += ["## Summary", "",
              f"{len(claim_list)} claims: " + ", ".join(f"{n} {v}" for v, n in counts.items()
                                                        if n) + ".", "",
              "| figure | claim | verdict |", "|---|---|---|"]
    lines += [f"| {c.figure} | {c.text} | {c.verdict} |" for c in claim_list]
    lines += ["", "## The 118 km/h statement (Section 4)", "", note_118, ""]
    for name in figs:
        if name == "fig4":
            title, grid = "Max real part of the eigenvalues against speed", \
                f"speed from 10 to 700 km/h in {25 if quick else 5} km/h steps"
            fixed = "Appendix values, 6250 m curve"
        else:
            f = FIGURES[name]
            title, grid = f.title, _grid_text(f, quick)
            fixed = ", ".join(f"{k} = {v:g}" for k, v in f.fixed.items()) or "Appendix values"
        lines += [f"## {name[:3].title()}. {name[3:]}: {title}", "",
                  f"![{name}]({name}.png)", "",
                  f"Axis range (ours): {grid}. Fixed: {fixed}. Data: [{name}.csv]({name}.csv).",
                  "", "| claim | verdict | evidence |", "|---|---|---|"]
        lines += [f"| {c.text} | {c.verdict} | {c.evidence} |"
                  for c in claim_list if c.figure == name]
        lines.append("")
    across = [c for c in claim_list if c.figure == "all"]
    if across:
        lines += ["## Across figures and the Conclusions", "",
                  "| claim | verdict | evidence |", "|---|---|---|"]
        lines += [f"| {c.text} | {c.verdict} | {c.evidence} |" for c in across]
        lines.append("")
    path = out / "report.md"
    tmp = path.with_name("report.md.tmp")
    tmp.write_text("\n".join(lines), encoding="utf-8")
    os.replace(tmp, path)
    return path


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m railhunt.figures", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="coarse grids (what CI runs)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT,
                    help=f"output folder (default {DEFAULT_OUT})")
    ap.add_argument("--only", default=",".join(ALL), metavar="FIG[,FIG...]",
                    help="which figures: " + ", ".join(ALL) + " (default all)")
    ap.add_argument("--jobs", type=int, default=2, help="local processes (default 2)")
    ap.add_argument("--equations", choices=kernels.EQUATIONS, default="paper",
                    help="the equation set (default paper)")
    return ap


def _run(args) -> int:
    names = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = [n for n in names if n not in ALL]
    if unknown or not names:
        raise ParameterError(f"unknown figure {', '.join(unknown) or '(none)'}; choose from "
                             + ", ".join(ALL))
    if args.jobs < 1:
        raise ParameterError(f"--jobs must be at least 1, got {args.jobs}")
    cli.check_writable(args.out)
    start = time.perf_counter()
    figs = [FIGURES[n] for n in names if n != "fig4"]
    points = compute(figs, args.quick, args.jobs, args.equations)
    claim_list: list[Claim] = []
    if "fig4" in names:
        claim_list += fig4_claims(fig4(args.out, args.quick, args.equations))
    for f in figs:
        write_csv(args.out / f"{f.name}.csv", f, points, args.quick)
        plot_figure(args.out / f"{f.name}.png", f, points, args.quick)
    claim_list += claims(Data(points, args.quick), {f.name for f in figs})
    note = claim_118(args.quick)
    path = report(args.out, names, claim_list, args.quick, time.perf_counter() - start, note,
                  args.argv, args.equations)
    for c in claim_list:
        print(f"{c.figure:>6}  {c.verdict:<10} {c.text}")
    print(f"wrote {path} and the figures' CSV and PNG files "
          f"({time.perf_counter() - start:.0f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = _parser()
    ap.set_defaults(argv=argv)
    return cli.run(_run, ap, argv)


if __name__ == "__main__":
    sys.exit(main())
