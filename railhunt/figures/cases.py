"""The paper's figures as cases: what each varies, over which grid, with which fixed
values and curves; and every point of them computed."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from railhunt.linear.analysis import EquilibriumError
from railhunt.linear.search import SPEED_RANGE, critical_speed, scan
from railhunt.model.params import Parameters
from railhunt.studies import workers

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

    def grid_text(self, quick: bool) -> str:
        xs = self.values(quick)
        spacing = "geometric" if self.grid[3] else "linear"
        return f"{self.param} from {xs[0]:g} to {xs[-1]:g} ({len(xs)} points, {spacing})"

    def fixed_text(self) -> str:
        return ", ".join(f"{k} = {v:g}" for k, v in self.fixed.items()) or "Appendix values"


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
FIG4_TITLE = "Max real part of the eigenvalues against speed"
#: the report's page for the nonlinear critical speed (railhunt.figures.nonlinear)
NONLINEAR = "nonlinear"
#: the report's page beyond the paper: the model options (railhunt.figures.models)
MODELS = "models"
#: the pages of their own layout, computed beside the figures
PAGES = (NONLINEAR, MODELS)
ALL = ("fig4",) + tuple(FIGURES) + PAGES


def fig4_step(quick: bool) -> float:
    return 25.0 if quick else 5.0


def fig4_grid_text(quick: bool) -> str:
    return f"speed from 10 to 700 km/h in {fig4_step(quick):g} km/h steps"


# --- computing ---------------------------------------------------------------------

def solve_point(dof: int, creep: str, overrides: tuple[tuple[str, float], ...],
                equations: str = "paper", contact: str = "tread", profile=None) -> dict:
    """One critical speed search as plain data (a failed equilibrium is data too);
    ``profile``: the geometry of profile contact (None: S1002 on 60E1)."""
    try:
        params = Parameters(dict(overrides)).with_profile(profile)
        return critical_speed(dof, creep, params, equations=equations,
                              contact=contact).as_dict()
    except EquilibriumError as exc:
        return {"status": "failed", "message": str(exc), "vcr_kmh": None, "intervals": [],
                "mode_body": None, "frequency_hz": None, "flags": [],
                "equilibrium_lost_kmh": None, "interval_details": []}


def tasks(fig: Figure, quick: bool):
    """(panel, curve, x, overrides) of every point of ``fig``, in the CSV's order."""
    for panel, curves in fig.panels:
        for curve in curves:
            for x in fig.values(quick):
                overrides = {**fig.fixed, **dict(curve.fixed), fig.param: float(x)}
                yield panel, curve, float(x), tuple(sorted(overrides.items()))


def compute(figs: list[Figure], quick: bool, jobs: int, equations: str = "paper",
            contact: str = "tread", profile=None) -> dict:
    """Every point of every figure: {(fig, panel, curve, x): result}, computed on
    ``jobs`` local processes (:class:`railhunt.studies.workers.Local`: none outlives
    the call, an interruption stops them at once); ``profile`` as :func:`solve_point`'s."""
    todo = [(f.name, *t) for f in figs for t in tasks(f, quick)]
    unique = sorted({(c.dof, c.creep, o, equations, contact) for _, _, c, _, o in todo},
                    key=lambda t: (t[0], t[1], repr(t[2])))
    found = workers.Local(jobs).map(solve_point, [(*u, profile) for u in unique])
    results = dict(zip(unique, found))
    return {(fn, panel, c, x): results[(c.dof, c.creep, o, equations, contact)]
            for fn, panel, c, x, o in todo}


def compute_fig4(quick: bool, equations: str = "paper", contact: str = "tread",
                 profile=None) -> list[dict]:
    """Max real part against speed, 6/14/20 DOF, both creep models (NaN: no equilibrium;
    ``profile`` as :func:`solve_point`'s)."""
    speeds = np.arange(SPEED_RANGE[0], SPEED_RANGE[1] + 1e-9, fig4_step(quick))
    rows = []
    for d in FIG4_DOFS:
        for c in ("linear", "nonlinear"):
            res = scan(d, c, Parameters().with_profile(profile), speeds=speeds,
                       equations=equations, contact=contact)
            ys = [np.nan if isinstance(r, EquilibriumError) else r.max_real for r in res]
            rows += [{"dof": d, "creep": c, "speed_kmh": float(v), "max_real": y}
                     for v, y in zip(speeds, ys)]
    return rows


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
