"""Modes against speed: every eigenvalue and eigenvector, followed and named.

    python -m railhunt.modes [--dof 20] [--creep nonlinear] [--step 1] [--out DIR]
                             [--plot] [--shape KMH] [--json]

At each speed of a grid the equilibrium is continued from the previous speeds (a
secant predictor, as ``railhunt.critical`` marches), and all eigenvalues of the
Jacobian there are computed with their eigenvectors. The modes are followed from
one speed to the next by the modal assurance criterion (MAC) of their eigenvectors
(:mod:`railhunt.linear.modetrack`, which states how), so a mode keeps its identity
through close frequencies and crossings.

Each mode is named from its kinetic-energy shares by the table in
:mod:`railhunt.linear.modenames`.
"""

from __future__ import annotations

import platform
from collections import Counter
from dataclasses import dataclass, field
from importlib.metadata import version

import numpy as np
from scipy.optimize import brentq

from railhunt.linear.analysis import EquilibriumError, Workspace, equilibrium
from railhunt.linear.modenames import Namer
from railhunt.linear.modetrack import (
    MAC_THRESHOLD,
    Snapshot,
    StopTracking,
    Track,
    track_modes,
)
from railhunt.model import kernels, worksize
from railhunt.model.params import KMH, ParameterError, Parameters, to_float
from railhunt.wheelrail import vehicle

DEFAULT_STEP = 1.0
CROSSING_XTOL = 0.005  # km/h: each crossing is within this of the true one (to 0.01)


# --- the model ------------------------------------------------------------------------

class _Continuation:
    """Equilibria along the speed axis: each solve starts from a secant prediction of
    the two nearest lower speeds solved (as ``railhunt.critical`` marches), or from the
    nearest speed solved when it lies between known ones (a refinement midpoint)."""

    KEEP = 8  # recent equilibria remembered (the march and its midpoints)

    def __init__(self, ws: Workspace, params: Parameters, namer: Namer, weights: np.ndarray):
        self.ws, self.params, self.namer, self.weights = ws, params, namer, weights
        self.known: list[tuple[float, np.ndarray]] = []
        self.flags: dict[str, float] = {}

    def start(self, v: float) -> np.ndarray | None:
        if not self.known:
            return None
        below = sorted((item for item in self.known if item[0] < v), key=lambda t: t[0])
        if len(below) >= 2 and all(s < v for s, _ in self.known):
            (v0, x0), (v1, x1) = below[-2], below[-1]
            return x1 + (x1 - x0) * ((v - v1) / (v1 - v0))
        return min(self.known, key=lambda item: abs(item[0] - v))[1]

    def __call__(self, v: float) -> Snapshot:
        p = self.params.vector(v * KMH)
        x0 = self.start(v)
        try:
            eq = equilibrium(self.ws, p, x0)
        except EquilibriumError as exc:
            if x0 is None or not self.known:
                raise
            try:  # the predictor may overshoot near a fold: start from the nearest
                eq = equilibrium(self.ws, p, min(self.known, key=lambda t: abs(t[0] - v))[1])
            except EquilibriumError:
                raise StopTracking(str(exc)) from None
        self.known = (self.known + [(v, eq.x)])[-self.KEEP:]
        for flag in eq.flags:
            self.flags[flag] = min(v, self.flags.get(flag, np.inf))
        self.ws.k.jacobian(eq.x, p, self.ws.J)
        lam, vec = np.linalg.eig(self.ws.J)
        return Snapshot(v, lam, vec, self.weights, extra=eq)


@dataclass
class ModesResult:
    """Every mode of one model against speed.

    Attributes:
        speeds: the grid speeds analysed (km/h), shape (m,).
        eigenvalues: shape (m, N), column j = tracked mode j (1/s).
        vectors: shape (m, N, N): ``vectors[k][:, j]`` is mode j's eigenvector.
        names: ``names[k][j]``, mode j's name at speed k.
        dominant: ``dominant[k][j]``, its dominant coordinates there.
        equilibria: the equilibrium state at each speed.
    """

    dof: int
    creep: str
    equations: str
    params: Parameters
    speed_range: tuple[float, float]
    step: float
    coords: tuple[str, ...]
    speeds: np.ndarray
    eigenvalues: np.ndarray
    vectors: np.ndarray
    names: list[list[str]]
    dominant: list[list[str]]
    equilibria: list[np.ndarray]
    track: Track
    first_flagged_kmh: dict[str, float]
    namer: Namer = field(repr=False, default=None)
    crossing_list: list[dict] = field(default_factory=list)
    contact: str = "tread"

    @property
    def n_modes(self) -> int:
        return self.eigenvalues.shape[1]

    @property
    def equilibrium_lost_kmh(self) -> float | None:
        """The first grid speed at which the equilibrium branch could not be continued."""
        return None if self.track.stopped is None else self.track.stopped[0]

    def frequency_hz(self) -> np.ndarray:
        return np.abs(self.eigenvalues.imag) / (2 * np.pi)

    def damping_ratio(self) -> np.ndarray:
        mag = np.abs(self.eigenvalues)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(mag > 0, -self.eigenvalues.real / np.where(mag > 0, mag, 1), 0.0)

    def upper(self) -> np.ndarray:
        """Where each mode is its conjugate pair's representative (imaginary part >= 0):
        plots and crossings use these, so each pair appears once."""
        return self.eigenvalues.imag >= 0.0

    def mode_name(self, j: int) -> str:
        """The name mode j holds at most of the speeds analysed."""
        return Counter(row[j] for row in self.names).most_common(1)[0][0]

    def crossings(self) -> list[dict]:
        """Every crossing of the imaginary axis by a tracked mode (one per conjugate
        pair), lowest speed first: ``speed_kmh`` (refined to :data:`CROSSING_XTOL`),
        ``mode_id``, ``name`` and ``frequency_hz`` there, and what it ``becomes``."""
        return self.crossing_list

    def unstable_intervals(self) -> list[tuple[float, float | None]]:
        """Intervals where some mode has a positive real part (between crossings)."""
        out, start, depth = [], None, 0
        if np.any(self.eigenvalues[0].real > 0):
            start, depth = float(self.speeds[0]), int(np.sum(
                (self.eigenvalues[0].real > 0) & self.upper()[0]))
        for c in self.crossings():
            depth += 1 if c["becomes"] == "unstable" else -1
            if c["becomes"] == "unstable" and depth == 1:
                start = c["speed_kmh"]
            elif depth == 0 and start is not None:
                out.append((start, c["speed_kmh"]))
                start = None
        if start is not None:
            out.append((start, None))
        return out

    def least_damped(self, k: int, count: int) -> list[int]:
        """The ``count`` least damped modes at speed index k, one per conjugate pair."""
        zeta = self.damping_ratio()[k]
        cand = [j for j in np.argsort(zeta, kind="stable") if self.upper()[k, j]]
        return [int(j) for j in cand[:count]]

    def columns(self) -> dict[str, list]:
        """The CSV's columns (:data:`COLUMNS`), one entry per speed and mode, speeds
        outer: numbers as text with 10 significant digits."""
        m, n = self.eigenvalues.shape

        def text(values) -> list[str]:
            return [f"{x:.10g}" for x in np.ravel(values).tolist()]

        lam = self.eigenvalues
        return {"speed_kmh": text(np.repeat(self.speeds, n)),
                "mode_id": list(range(1, n + 1)) * m,
                "name": [name for row in self.names for name in row],
                "real_part": text(lam.real), "imag_part": text(lam.imag),
                "frequency_hz": text(self.frequency_hz()),
                "damping_ratio": text(self.damping_ratio()),
                "dominant": [d for row in self.dominant for d in row]}

    def modes_summary(self) -> list[dict]:
        freq, zeta = self.frequency_hz(), self.damping_ratio()
        out = []
        for j in range(self.n_modes):
            k = int(np.argmin(zeta[:, j]))
            out.append({"mode_id": j + 1, "name": self.mode_name(j),
                        "names": _name_ranges(self.speeds, [row[j] for row in self.names]),
                        "frequency_hz_range": [round(float(freq[:, j].min()), 4),
                                               round(float(freq[:, j].max()), 4)],
                        "least_damping_ratio": round(float(zeta[k, j]), 5),
                        "least_damped_at_kmh": _g(self.speeds[k])})
        return out

    def as_dict(self) -> dict:
        cross = self.crossings()
        up = [c for c in cross if c["becomes"] == "unstable"]
        return {
            "dof": self.dof, "creep": self.creep, "equations": self.equations,
            "contact": self.contact,
            "speed_range_kmh": list(self.speed_range), "step_kmh": self.step,
            "speeds_analysed": len(self.speeds),
            "analysed_up_to_kmh": _g(self.speeds[-1]),
            "equilibrium_lost_kmh": self.equilibrium_lost_kmh,
            "critical_speed_kmh": up[0]["speed_kmh"] if up else None,
            "crossings": cross,
            "unstable_intervals_kmh": [list(iv) for iv in self.unstable_intervals()],
            "n_modes": self.n_modes, "state_names": list(self.coords),
            "modes": self.modes_summary(),
            "tracking": {"mac_threshold": self.track.threshold,
                         "min_step_kmh": self.track.min_step,
                         "refinements": self.track.refinements,
                         "smallest_step_mac": round(min(self.track.min_mac, default=1.0), 4),
                         "unresolved": [{"from_kmh": _g(a), "to_kmh": _g(b),
                                         "mac": round(m, 4), "mode_ids": ids}
                                        for a, b, m, ids in self.track.unresolved]},
            "first_flagged_kmh": self.first_flagged_kmh,
            "params": self.params.as_dict(), "assumed": self.params.assumed(),
            "model_hash": kernels.manifest()["source_hash"],
            "versions": {"python": platform.python_version(),
                         **{n: version(n) for n in ("railhunt", "numpy", "scipy", "numba")}},
        }


def _g(v) -> float:
    return float(f"{float(v):.10g}")


def _name_ranges(speeds, names) -> list[dict]:
    """Consecutive runs of one name: [{name, from_kmh, to_kmh}]."""
    out: list[dict] = []
    for v, name in zip(speeds, names):
        if out and out[-1]["name"] == name:
            out[-1]["to_kmh"] = _g(v)
        else:
            out.append({"name": name, "from_kmh": _g(v), "to_kmh": _g(v)})
    return out


def check_step(step) -> float:
    """The speed step in km/h as a positive number.

    Raises:
        ParameterError: a step that is not a positive finite number.
    """
    value = to_float("--step", step)
    if not (np.isfinite(value) and value > 0):
        raise ParameterError(f"--step must be a positive speed in km/h, got {step}")
    return value


def speed_grid(lo: float, hi: float, step: float) -> np.ndarray:
    """``lo, lo + step, ...`` up to ``hi`` (included when on the grid)."""
    return np.arange(lo, hi + 1e-9 * step, step)


def modes_against_speed(dof: int = 20, creep: str = "nonlinear", params=None,
                        speed_range: tuple[float, float] = (10.0, 700.0),
                        step: float = DEFAULT_STEP, equations: str = "paper",
                        track: str = "curved",
                        mac_threshold: float = MAC_THRESHOLD,
                        contact: str = "tread") -> ModesResult:
    """Every eigenvalue and eigenvector at each speed of the grid, tracked and named.

    The equilibrium branch is followed from the lowest speed; where it ends (a fold at
    high cant deficiency), the analysis stops (``equilibrium_lost_kmh``).

    Raises:
        EquilibriumError: if there is no equilibrium at the lowest speed.
        ParameterError: a step that is not positive, or so small that the modes
            would not fit in memory.
    """
    step = check_step(step)
    if not isinstance(params, Parameters):
        params = Parameters(dict(params or {}), track)
    params = vehicle.for_contact(params, contact)
    lo, hi = speed_range
    k = kernels.load(dof, creep, equations, contact)
    worksize.check_speeds((lo, hi), step, worksize.modes_speed_bytes(k.dof),
                          f"speeds for the {k.dof}-DOF model")
    ws = Workspace(k)
    p0 = params.vector(lo * KMH)
    namer = Namer.for_model(k.state_names, k.param_names, p0)
    solver = _Continuation(ws, params, namer, np.sqrt(namer.inertia))
    first = solver(lo)  # an EquilibriumError here is the caller's
    first = first.reordered(_initial_order(first.eigenvalues))
    tr = track_modes(solver, speed_grid(lo, hi, step), mac_threshold, first=first)
    return _result(dof, creep, equations, params, (lo, hi), step, k, namer, tr, solver)


def _initial_order(lam: np.ndarray) -> np.ndarray:
    """Mode ids at the lowest speed: least damped first, each conjugate pair together
    (positive imaginary part first)."""
    return np.lexsort((-lam.imag, np.round(-lam.real, 9)))


def _result(dof, creep, equations, params, speed_range, step, k, namer, tr, solver):
    n = k.n_coords
    snaps = tr.snapshots
    lam = np.array([s.eigenvalues for s in snaps])
    vec = np.array([s.vectors for s in snaps])
    names = [namer.names(s.eigenvalues, s.vectors[:n]) for s in snaps]
    dominant = [namer.dominant(s.vectors[:n]) for s in snaps]
    flagged = {f: _g(v) for f, v in sorted(solver.flags.items(), key=lambda kv: kv[1])}
    result = ModesResult(dof, creep, equations, params, speed_range, step,
                         tuple(k.state_names[:n]), np.array([s.speed for s in snaps]), lam,
                         vec, names, dominant, [s.extra.x for s in snaps], tr, flagged, namer,
                         contact=k.contact)
    result.crossing_list = _find_crossings(result)
    return result


def _followed_to(result: ModesResult, i: int, v: float) -> Snapshot:
    """The modes at speed ``v``, in ``result``'s order, followed from grid speed i."""
    start = Snapshot(float(result.speeds[i]), result.eigenvalues[i], result.vectors[i],
                     np.sqrt(result.namer.inertia))
    if v == start.speed:
        return start
    k = kernels.load(result.dof, result.creep, result.equations, result.contact)
    solver = _Continuation(Workspace(k), result.params, result.namer, start.weights)
    solver.known = [(start.speed, result.equilibria[i])]
    tr = track_modes(solver, [start.speed, v], result.track.threshold, result.track.min_step,
                     first=start)
    if tr.stopped is not None:
        raise StopTracking(tr.stopped[1])
    return tr.snapshots[-1]


def _find_crossings(result: ModesResult) -> list[dict]:
    """Each sign change of a tracked mode's real part between grid speeds, refined with
    Brent's method on that mode's real part, followed from the lower grid speed (by
    linear interpolation where the equilibrium cannot be solved in between)."""
    out = []
    re, up = result.eigenvalues.real, result.upper()
    n = len(result.coords)
    for k in range(len(result.speeds) - 1):
        for j in np.flatnonzero((re[k] > 0) != (re[k + 1] > 0)):
            if not (up[k, j] or up[k + 1, j]):
                continue  # the conjugate member of a pair: listed with the other
            v0, v1 = float(result.speeds[k]), float(result.speeds[k + 1])
            ends = {v0: re[k, j], v1: re[k + 1, j]}

            def real_part(v, k=k, j=j, ends=ends):
                return ends[v] if v in ends else _followed_to(result, k, v).eigenvalues[j].real
            try:
                v = brentq(real_part, v0, v1, xtol=CROSSING_XTOL)
                snap = _followed_to(result, k, v)
                lam = snap.eigenvalues[j]
                name = result.namer.names(snap.eigenvalues, snap.vectors[:n])[j]
            except StopTracking:
                v = v0 + (v1 - v0) * re[k, j] / (re[k, j] - re[k + 1, j])
                i = k if v - v0 <= v1 - v else k + 1
                lam, name = result.eigenvalues[i, j], result.names[i][j]
            out.append({"speed_kmh": round(float(v), 3), "mode_id": int(j + 1), "name": name,
                        "becomes": "unstable" if re[k + 1, j] > 0 else "stable",
                        "frequency_hz": round(abs(float(lam.imag)) / (2 * np.pi), 4)})
    return sorted(out, key=lambda c: c["speed_kmh"])


def modes_at(result: ModesResult, speed_kmh: float) -> Snapshot:
    """The modes at one speed in the range, in ``result``'s tracked order: followed from
    the nearest grid speed analysed.

    Raises:
        ParameterError: a speed outside the analysed range.
    """
    v = float(speed_kmh)
    lo, hi = float(result.speeds[0]), float(result.speeds[-1])
    if not (lo <= v <= hi):
        raise ParameterError(f"--shape {v:g} km/h is outside the analysed speeds "
                             f"{lo:g} to {hi:g} km/h")
    try:
        return _followed_to(result, int(np.argmin(np.abs(result.speeds - v))), v)
    except StopTracking as exc:
        raise ParameterError(f"--shape {v:g} km/h: {exc}") from None


def conjugates(result: ModesResult) -> dict[int, int]:
    """Mode j -> the mode that is its complex conjugate at most of the speeds where j is
    complex (a pair can split into two real eigenvalues at low speed)."""
    lam = result.eigenvalues
    gap = np.abs(lam[:, :, None] - np.conj(lam[:, None, :]))  # [k, i, j]: |lam_i - conj lam_j|
    idx = np.arange(result.n_modes)
    gap[:, idx, idx] = np.inf
    partner = np.argmin(gap, axis=1)  # [k, j]: the mode closest to conj(lam_j)
    out = {}
    for j in idx:
        found = partner[lam[:, j].imag != 0.0, j].tolist()
        if found:
            out[int(j)] = Counter(found).most_common(1)[0][0]
    return out


#: the columns of the CSV (:meth:`ModesResult.columns`)
COLUMNS = ("speed_kmh", "mode_id", "name", "real_part", "imag_part", "frequency_hz",
           "damping_ratio", "dominant")
SHAPE_MODES = 4  # least damped modes in the mode-shape table and plot


def shape_table(result: ModesResult, snap: Snapshot, count: int = SHAPE_MODES) -> list[dict]:
    """The ``count`` least damped modes at ``snap`` (one per conjugate pair): each
    coordinate's mass-weighted amplitude (largest 1) and phase (degrees, relative to
    the largest)."""
    n = len(result.coords)
    lam = snap.eigenvalues
    mag = np.abs(lam)
    zeta = np.where(mag > 0, -lam.real / np.where(mag > 0, mag, 1.0), 0.0)
    order = [j for j in np.argsort(zeta, kind="stable") if lam[j].imag >= 0.0][:count]
    names = result.namer.names(lam, snap.vectors[:n])
    out = []
    for j in order:
        q = snap.vectors[:n, j] * np.sqrt(result.namer.inertia)
        big = int(np.argmax(np.abs(q)))
        q = q / q[big]
        out.append({"mode_id": int(j) + 1, "name": names[j],
                    "real_part": _g(lam[j].real), "frequency_hz": _g(abs(lam[j].imag) / (2 * np.pi)),
                    "damping_ratio": _g(zeta[j]),
                    "amplitude": {c: round(float(abs(a)), 5) for c, a in zip(result.coords, q)},
                    "phase_deg": {c: round(float(np.degrees(np.angle(a))), 2)
                                  for c, a in zip(result.coords, q)}})
    return out
