"""Critical hunting speed: every interval of instability in a speed range.

The search marches up the speed range with continuation in speed, computing the
largest real part ``m(V)`` of the eigenvalues at each equilibrium and its derivative
in speed; the march runs compiled in one call (:mod:`railhunt.linear.march`, which states the
guard against missed crossings: a quadratic bound on the step from ``m``, ``m'`` and
the recent curvature, a Hermite check for dips inside a step, a mode-switch retake and
a predictor rule before folds). Each sign change it brackets is refined on the Hopf
system (:mod:`railhunt.linear.hopf`), or without Hopf points narrowed to ``XTOL``. The tests
compare the search with a dense 1 km/h scan on the paper's cases and on random designs.

If the equilibrium branch followed from the lowest speed ends (a fold: no equilibrium
near it above), the search stops there and says so, with the cause only where the last
equilibrium shows one (saturated creep); the speeds above are not analysed. (A cold start there can still find a far equilibrium, held
by the gravitational stiffness at lateral displacements of decimetres: its flags say
the tread-contact model does not hold, and the search does not jump to it.) With
``contact="flange"`` the flange force holds each wheelset beyond the clearance, and the
``flange`` flag means "in flange contact", inside the model.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from railhunt.linear import eigenblock, foldsystem, hopf, march, newton, systems
from railhunt.linear.analysis import (
    RESIDUAL_TOL,
    SATURATION_BETA,
    Equilibrium,
    EquilibriumError,
    MarchTooLongError,
    NonFiniteError,
    Stability,
    Workspace,
    equilibrium,
    flags_at,
    flags_of_rows,
    flange_gap,
    mode_shape,
    rightmost,
    stability_at,
)
from railhunt.linear.hopf import Crossing, Forms
from railhunt.linear.march import H_MAX, H_MIN, H_SWITCH, LOSS_TOL, SWITCH_BAND  # noqa: F401
from railhunt.linear.result import CriticalResult, Interval  # noqa: F401 (part of this API)
from railhunt.model import inputs, kernels
from railhunt.model.inputs import MIN_SPEED_KMH, SPEED_RANGE  # noqa: F401 (part of this API)
from railhunt.model.params import KMH, Parameters
from railhunt.wheelrail import vehicle

XTOL = 0.005   # km/h: each crossing is within this of the true one (to 0.01)
#: km/h: how finely the march narrows a crossing before Newton's method on the Hopf
#: system takes over (to 1e-9 km/h, in at most 4 iterations from this close), unless
#: the margin's Newton step at the best point is within NEWTON_TOL already; where
#: Newton's method fails, Brent's method goes on to XTOL
BRACKET_TOL = 0.5
NEWTON_TOL = 0.05


def _brentq(f, a: float, b: float, **kwargs) -> float:
    """scipy's brentq, imported at a search's first refinement: scipy.optimize is a
    quarter of railhunt's import time, which a command refusing its input would pay for
    nothing."""
    from scipy.optimize import brentq
    return brentq(f, a, b, **kwargs)


class _Tracer:
    """Equilibria and margins along the speed axis, with continuation."""

    def __init__(self, ws: Workspace, params: Parameters):
        self.ws, self.params = ws, params
        # the speeds solved, sorted, with their equilibria and the order they came in:
        # the nearest is found by bisection (a scan of 10^4 speeds stays linear)
        self._speeds: list[float] = []
        self._known: list[tuple[int, Equilibrium]] = []
        self.margins: dict[float, float] = {}  # Brent's method starts from known ends
        self.first_flagged: dict[str, float] = {}  # lowest solved speed with each flag
        self.throughout: set[str] | None = None  # flags of every equilibrium solved
        self.evaluations = 0
        self.records: list[tuple[float, Equilibrium, float, float]] = []
        self.slopes: dict[float, float] = {}  # the march's exact d(margin)/dV
        #: (speed, state) of the fold where the branch ends, where it was located exactly
        self.fold: tuple[float, np.ndarray] | None = None
        #: the last speed with an equilibrium where the march lost the branch (to
        #: LOSS_TOL), or None
        self.lost: float | None = None

    def remember(self, v: float, eq: Equilibrium) -> None:
        """Record the equilibrium solved at ``v`` (a speed solved again keeps its first)."""
        i = bisect_left(self._speeds, v)
        if i == len(self._speeds) or self._speeds[i] != v:
            self._speeds.insert(i, v)
            self._known.insert(i, (len(self._known), eq))
        for flag in eq.flags:
            if v < self.first_flagged.get(flag, np.inf):
                self.first_flagged[flag] = v
        self.throughout = set(eq.flags) if self.throughout is None \
            else self.throughout & set(eq.flags)

    def speeds_solved(self) -> list[float]:
        """The speeds solved so far, ascending."""
        return self._speeds

    def equilibrium_at(self, v: float) -> Equilibrium | None:
        """The equilibrium solved at exactly ``v``, if any."""
        i = bisect_left(self._speeds, v)
        if i < len(self._speeds) and self._speeds[i] == v:
            return self._known[i][1]
        return None

    def nearest(self, v: float) -> np.ndarray | None:
        """The state solved at the speed nearest ``v``; of equally near ones, the one
        solved first."""
        speeds = self._speeds
        if not speeds:
            return None
        i = bisect_left(speeds, v)
        best_d, best = np.inf, None
        # distances only shrink towards v from either side; walk out while they tie
        for j, step in ((i - 1, -1), (i, 1)):
            d_side = None
            while 0 <= j < len(speeds):
                d = abs(speeds[j] - v)
                if d_side is not None and d != d_side:
                    break
                d_side = d
                if d < best_d or (d == best_d and self._known[j][0] < best[0]):
                    best_d, best = d, self._known[j]
                j += step
        return best[1].x

    def adopt(self, run: "_MarchRun") -> None:
        """Take over the equilibria and margins the compiled march found."""
        for v, eq, m, _ in run.records:
            self.remember(v, eq)
            if m == m and v not in self.margins:  # analysed (not NaN)
                self.margins[v] = m
        self.records = run.records
        self.slopes = run.slopes
        self.evaluations += run.evaluations

    def solve(self, v: float, x0=None) -> Equilibrium:
        """The equilibrium at ``v``, from ``x0`` or the state solved nearest. With flange
        contact the nearest state can lie across flange kinks that Newton's method does
        not cross from there; then the nearest solved below and above are tried too."""
        p = self.params.vector(v * KMH)
        start = self.nearest(v) if x0 is None else x0
        try:
            eq = equilibrium(self.ws, p, start)
        except NonFiniteError:
            raise
        except EquilibriumError as exc:
            if x0 is not None or self.ws.k.contact != "flange":
                raise
            eq = self._from_neighbours(v, p, start, exc)
        self.remember(v, eq)
        return eq

    def _from_neighbours(self, v: float, p: np.ndarray, tried: np.ndarray,
                         error: EquilibriumError) -> Equilibrium:
        i = bisect_left(self._speeds, v)
        for j in (i - 1, i):
            if not 0 <= j < len(self._speeds) or self._known[j][1].x is tried:
                continue
            try:
                return equilibrium(self.ws, p, self._known[j][1].x)
            except NonFiniteError:
                raise
            except EquilibriumError as exc:
                error = exc
        raise error

    def margin(self, v: float, eq: Equilibrium) -> float:
        return self.rightmost(v, eq)[0]

    def rightmost(self, v: float, eq: Equilibrium) -> tuple[float, float]:
        """(largest real part, its frequency in Hz) at the equilibrium ``eq``."""
        self.evaluations += 1
        m, freq = rightmost(self.ws, eq, self.params.vector(v * KMH))
        self.margins[v] = m
        return m, freq

    def margin_at(self, v: float) -> float:
        if v in self.margins:
            return self.margins[v]
        return self.margin(v, self.solve(v))

    def crossing(self, a: float, b: float, xtol: float = XTOL) -> float:
        """The speed in ``[a, b]`` where the margin changes sign (Brent's method)."""
        if b - a <= xtol:
            return 0.5 * (a + b)
        return _brentq(self.margin_at, a, b, xtol=xtol, rtol=1e-12)

    def stability(self, v: float) -> Stability:
        eq = self.solve(v)
        return stability_at(self.ws, eq, self.params.vector(v * KMH))

    def hopf(self, a: float, b: float, near: int) -> Crossing:
        """The crossing in ``[a, b]``, refined on the Hopf system from the march's
        record ``near`` (its equilibrium and rightmost eigenvalue), with its
        criticality; where it is not a Hopf point or Newton's method fails, the speed
        bracketed to ``XTOL`` by Brent's method. With flange contact, a change of
        stability where a wheelset meets or leaves the flange is no Hopf point."""
        if self.ws.k.contact == "flange" and self._contacts(a) != self._contacts(b):
            jump = self._contact_jump(a, b)
            if jump is not None:
                return jump
        v, eq, m, freq = self.records[near]
        p = self.params.vector(v * KMH)
        cross = hopf.analyse(self.ws.k, p, eq.x, complex(m, 2 * math.pi * freq), v)
        if cross.refined and a - XTOL <= cross.speed_kmh <= b + XTOL:
            return cross
        if cross.refined:  # converged, but to another crossing than the bracket's
            cross = hopf.Crossing(v, cross.omega, None, hopf.UNREFINED,
                                  f"Newton's method on the Hopf system left the bracket "
                                  f"{a:.2f} to {b:.2f} km/h; the bracketed speed is kept")
        return replace(cross, speed_kmh=self.crossing(a, b))

    def _contacts(self, v: float) -> tuple[bool, ...]:
        """Which wheelsets are in flange contact (beyond the clearance) at ``v``."""
        x = self.solve(v).x
        return tuple(np.abs(x[self.ws.lateral]) > self.params.values["delta"])

    def _contact_jump(self, a: float, b: float) -> Crossing | None:
        """The crossing in ``[a, b]`` when it is where a wheelset meets (or leaves) the
        flange: the Jacobian, and with it the eigenvalues, jump there, so the margin
        changes sign without crossing zero (None if the crossing is elsewhere)."""
        v = self.crossing(a, b)
        lo, hi = max(a, v - 2 * XTOL), min(b, v + 2 * XTOL)
        if self._contacts(lo) == self._contacts(hi):
            return None
        return hopf.Crossing(v, None, None, hopf.NON_SMOOTH,
                             "the eigenvalues jump where a wheelset meets or leaves the "
                             "flange (|y| = delta): a non-smooth change of stability, not "
                             "a Hopf point")


def _fold_point(tr: _Tracer, v_ok: float, eq_ok: Equilibrium, v_bad: float
                ) -> tuple[float, np.ndarray] | None:
    """The speed and state of the fold where the branch ends, where the fold system
    converges to a fold between the last speed with an equilibrium and the first
    without (within ``LOSS_TOL``); otherwise None."""
    from railhunt.linear.fold import FoldError, fold_point
    try:
        v_fold, x = fold_point(Forms(tr.ws.k, tr.params.vector(v_ok * KMH)), eq_ok.x)
    except FoldError:
        return None
    return (v_fold, x) if v_ok - LOSS_TOL <= v_fold <= v_bad + LOSS_TOL else None


def beta_max(ws: Workspace, x: np.ndarray, p: np.ndarray) -> float:
    """The largest creep ``beta`` of the wheelsets at the state ``x``."""
    ws.k.beta(x, p, ws.b)
    return float(ws.b.max(initial=0.0))


def flag_metric(flag: str, eq: Equilibrium, p: np.ndarray, ws: Workspace) -> float:
    """A continuous function of the equilibrium that is positive where ``flag`` is
    raised: the largest lateral displacement beyond the flange clearance, or the
    largest beta beyond saturation."""
    if flag == "flange":
        return eq.y_max - p[ws.delta_index]
    return float(eq.beta.max(initial=0.0)) - SATURATION_BETA


#: km/h: the flag's measure must change sign across this interval around the speed
#: Newton's method gives, so that the answer is within it of the measure's root
FLAG_CHECK = 0.8 * XTOL


def newton_flag_onset(ws: Workspace, params: Parameters, flag: str, v0: float,
                      x0: np.ndarray, lo: float, hi: float
                      ) -> tuple[float, np.ndarray] | None:
    """The speed in ``(lo, hi)`` where ``flag``'s measure (:func:`flag_metric`)
    vanishes, by Newton's method in compiled code on the equilibrium and the measure of
    the wheelset that raises the flag at the state ``x0`` (at ``v0`` km/h)
    (:func:`railhunt.linear.foldsystem.flag_newton`), with the state there; None where it does
    not converge to a speed inside ``(lo, hi)`` by ``FLAG_CHECK``, or the measure (over
    every wheelset, on the equilibria ``FLAG_CHECK`` below and above, solved to the
    search's tolerance by :func:`railhunt.linear.foldsystem.flag_check`) does not change sign
    from below to above: then the caller's bracket decides."""
    k = ws.k
    p0 = params.vector(v0 * KMH)
    x0 = np.ascontiguousarray(x0, dtype=float)
    if flag == "flange":
        i = int(ws.lateral[np.argmax(np.abs(x0[ws.lateral]))])
        args = (foldsystem.FLANGE, i, float(np.sign(x0[i]) or 1.0), float(p0[ws.delta_index]))
    else:
        k.beta(x0, p0, ws.b)
        args = (foldsystem.SATURATED, int(np.argmax(ws.b)), 1.0, 0.0)
    kinds = ("residual", "jacobian", "beta")
    x, V, status = systems.run(foldsystem.flag_newton, k, kinds, x0, p0, *args,
                               len(k.creep_names), hopf.MAX_ITER, hopf.SPEED_TOL)
    v = V / KMH
    if status != systems.OK or not lo < v - FLAG_CHECK < v + FLAG_CHECK < hi:
        return None
    below, above = systems.run(foldsystem.flag_check, k, kinds, x, params.vector(v * KMH),
                               args[0], ws.lateral.astype(np.int64), float(p0[ws.delta_index]),
                               len(k.creep_names), FLAG_CHECK * KMH,
                               RESIDUAL_TOL * float(p0[ws.g_index]))
    if not below < 0 < above:
        return None
    return v, x


def _flag_onsets(tr: _Tracer, lo: float, newton: bool = True) -> dict[str, float]:
    """The speed where each flag is first raised along the branch, between the last
    speed solved without it and the first with it (a flag raised at the lowest speed
    starts there): with ``newton`` by Newton's method on the flag's condition
    (:func:`newton_flag_onset`) where it converges inside, else (and always for the
    plain search) by Brent's method to ``XTOL``."""
    out = {}
    for flag, first in tr.first_flagged.items():
        below = [v for v in tr.speeds_solved() if v < first]
        if first <= lo or not below:
            out[flag] = first
            continue

        def metric(v, flag=flag):
            return flag_metric(flag, tr.solve(v), tr.params.vector(v * KMH), tr.ws)
        a, b = max(below), first
        try:
            if tr.fold is not None and first == tr.fold[0]:
                # raised at the fold only: Newton's method is slow right beside it
                b = first - 2 * XTOL
                if b <= a or metric(b) <= 0.0:
                    out[flag] = first
                    continue
            elif newton and b - a > XTOL:
                found = newton_flag_onset(tr.ws, tr.params, flag, b,
                                          tr.equilibrium_at(b).x, a, b)
                if found is not None:
                    out[flag] = found[0]
                    continue
            out[flag] = _brentq(metric, a, b, xtol=XTOL, rtol=1e-12) if b - a > XTOL else b
        except EquilibriumError:
            out[flag] = first
    return dict(sorted(out.items(), key=lambda kv: kv[1]))


def search(dof: int, creep: str, params: Parameters,
           speed_range: tuple[float, float] = SPEED_RANGE,
           equations: str = "paper", hopf_points: bool = True,
           first: bool = False, contact: str = "tread") -> CriticalResult:
    """Every interval of instability of the model within ``speed_range`` (km/h), or
    with ``first`` only the first crossing to instability; see :func:`traced_search`."""
    return traced_search(dof, creep, params, speed_range, equations, hopf_points, first,
                         contact)[0]


def traced_search(dof: int, creep: str, params: Parameters,
                  speed_range: tuple[float, float] = SPEED_RANGE,
                  equations: str = "paper", hopf_points: bool = True,
                  first: bool = False, contact: str = "tread"
                  ) -> tuple[CriticalResult, "_Tracer"]:
    """Every interval of instability of the model within ``speed_range`` (km/h).

    The march runs compiled (:func:`railhunt.linear.march.march`); its equilibria and margins
    are handed to the tracer, which the refinements below and the continuation of
    :mod:`railhunt.linear.hopfcurve` use.

    With ``hopf_points`` (the default) each crossing is refined on the Hopf system and
    classified (:mod:`railhunt.linear.hopf`) and the end of the branch is located on the fold
    system (:mod:`railhunt.linear.fold`); without, crossings are bracketed to ``XTOL`` and the
    end by bisection to ``LOSS_TOL`` only, and nothing but ``residual``, ``jacobian``
    and ``beta`` is compiled (the search of earlier versions: the audit's table, and
    the benchmark that compares the two). With ``first`` the march stops at the first
    crossing to instability (the critical speed; ``result.first_only``).

    The arguments are taken as checked (:func:`critical_speed` checks them).

    Raises:
        EquilibriumError: if there is no equilibrium at the lower end of the range.
        NonFiniteError: (an EquilibriumError) if a kernel overflows at any speed.
    """
    lo, hi = speed_range
    params = vehicle.for_contact(params, contact)
    ws = Workspace(kernels.load(dof, creep, equations, contact))
    tr = _Tracer(ws, params)
    result = CriticalResult(dof, creep, params, (lo, hi), equations, contact=contact,
                            first_only=bool(first))
    run = _march(ws, params, lo, hi, first, hopf_points)
    tr.adopt(run)
    if run.lost is not None:
        lost, eq_lost = run.lost
        tr.lost = lost
        tr.fold = _fold_point(tr, lost, eq_lost, lost + LOSS_TOL) if hopf_points else None
        v_fold, x_fold = tr.fold or (lost, eq_lost.x)
        if tr.fold is not None:
            for flag in flags_at(ws, x_fold, params.vector(v_fold * KMH)):
                tr.first_flagged.setdefault(flag, v_fold)  # raised at the fold only
        result.equilibrium_lost_kmh = v_fold
        result.equilibrium_lost_beta = beta_max(ws, x_fold, params.vector(v_fold * KMH))
        if ws.k.contact == "flange":
            result.equilibrium_lost_flange_gap = flange_gap(
                ws, x_fold, params.vector(v_fold * KMH))
    _collect(tr, result, run.crossings, hopf_points)
    throughout = tr.throughout or ()  # before the onsets' refinement solves more speeds
    result.first_flagged_kmh = _flag_onsets(tr, lo, newton=hopf_points)
    result.flags_throughout = tuple(f for f in result.first_flagged_kmh if f in throughout)
    result.evaluations = tr.evaluations
    return result, tr


def follow_branch(ws: Workspace, params: Parameters, lo: float, hi: float) -> "_Tracer":
    """The equilibrium branch from ``lo`` to ``hi`` km/h as the search follows it (the
    compiled march, without refining its crossings), its end located on the fold system
    as the search locates it: a tracer holding every equilibrium solved (``tr.fold``,
    ``tr.lost``: where the branch ends, if it does). The equilibrium at ``hi`` is the
    search's at that speed (:mod:`railhunt.linear.branch`).

    Raises:
        EquilibriumError: no equilibrium at ``lo``, or a kernel overflow.
    """
    tr = _Tracer(ws, params)
    run = _march(ws, params, lo, hi, False, False)
    tr.adopt(run)
    if run.lost is not None:
        tr.lost, eq_lost = run.lost
        tr.fold = _fold_point(tr, tr.lost, eq_lost, tr.lost + LOSS_TOL)
    return tr


@dataclass
class _MarchRun:
    """What the compiled march found: every equilibrium solved (speed, equilibrium,
    margin and frequency where analysed), the crossings and where the branch ends."""

    records: list[tuple[float, Equilibrium, float, float]]
    #: (bracket low, high, becomes unstable, the record nearest it, estimated speed)
    crossings: list[tuple[float, float, bool, int, float]]
    lost: tuple[float, Equilibrium] | None
    evaluations: int
    #: d(margin)/dV (1/s per km/h) at each analysed speed, exact (the march's)
    slopes: dict[float, float]


def _march(ws: Workspace, params: Parameters, lo: float, hi: float, first: bool,
           hopf_points: bool) -> _MarchRun:
    """Run :func:`railhunt.linear.march.march` and read its records."""
    k = ws.k
    n = k.n_coords
    P = np.ascontiguousarray(params.vector(lo * KMH), dtype=float)
    rec = np.empty((march.MAX_RECORDS, march.RECORD_COLS))
    rec_x = np.empty((march.MAX_RECORDS, k.n_states))
    rec_beta = np.empty((march.MAX_RECORDS, len(k.creep_names)))
    cross = np.empty((march.MAX_CROSSINGS, march.CROSSING_COLS))
    info = np.empty(march.INFO_SIZE)
    tol, newton_tol = (BRACKET_TOL, NEWTON_TOL) if hopf_points else (XTOL, 0.0)
    status = march.march(newton.kernels(k), P, n, float(P[ws.g_index]),
                         float(lo), float(hi), bool(first), tol, newton_tol, ws.block_index,
                         ws.block_offsets, rec, rec_x, rec_beta, cross, info, ws.flange)
    if status == march.FAILED_START:
        raise EquilibriumError(lo, info[march.I_RES], info[march.I_BETA],
                               _REASONS[int(info[march.I_WHAT])])
    if status == march.NONFINITE:
        raise NonFiniteError(info[march.I_SPEED], _NONFINITE[int(info[march.I_WHAT])])
    if status == march.TOO_LONG:  # a guard against a silent hang
        raise MarchTooLongError(lo, hi, info[march.I_SPEED])
    records = []
    slopes = {}
    count = int(info[march.I_RECORDS])
    xs, betas = rec_x[:count].copy(), rec_beta[:count].copy()
    flags, y_max = flags_of_rows(ws, xs, P, betas)  # every record's at once
    for i, (v, m, f, res, it) in enumerate(rec[:count, :5].tolist()):
        if m == m:
            slopes[v] = float(rec[i, march.R_D])
        records.append((v, Equilibrium(xs[i], res, int(it), betas[i], flags[i],
                                       float(y_max[i])), m, f))
    crossings = [(float(a), float(b), bool(up), int(r), float(est))
                 for a, b, up, r, est in cross[:int(info[march.I_CROSSINGS])]]
    lost = None
    if status == march.LOST:
        lost = (float(info[march.I_LOST]), records[int(info[march.I_LOST_REC])][1])
    return _MarchRun(records, crossings, lost, int(info[march.I_EVALS]), slopes)


_REASONS = {newton.NO_DESCENT: "the line search found no descent",
            newton.NOT_CONVERGED: "Newton did not converge in 40 iterations"}
_NONFINITE = {newton.NONFINITE_RESIDUAL: "residual", newton.NONFINITE_JACOBIAN: "Jacobian",
              10 + eigenblock.BAD_JACOBIAN: "Jacobian at the equilibrium",
              10 + eigenblock.BAD_EIGENVALUES: "eigenvalues"}


def _collect(tr: _Tracer, result: CriticalResult, crossings, hopf_points: bool = True
             ) -> None:
    """Turn the crossings into intervals with the mode just above each start."""
    intervals: list[Interval] = []
    hi = result.equilibrium_lost_kmh or result.speed_range[1]
    for a, b, up, near, estimate in crossings:
        from_start = b == result.speed_range[0]
        cross = None if from_start or not hopf_points else tr.hopf(a, b, near)
        if cross is not None:
            speed = cross.speed_kmh
        else:
            speed = a if from_start else estimate
        if up and cross is not None and cross.refined:
            intervals.append(onset_interval(tr.ws, cross))
        elif up:
            probe = min(speed + 2 * XTOL, hi)
            st = tr.stability(probe)
            if st.max_real <= 0.0:  # refine window: use the crossing point itself
                st = tr.stability(speed)
            intervals.append(Interval(speed, None, st.frequency_hz, st.mode, st.mode_body,
                                      st.flags, from_range_start=from_start, onset=cross))
        elif intervals and intervals[-1].end_kmh is None:
            intervals[-1] = replace(intervals[-1], end_kmh=speed, end=cross)
    result.set_intervals(intervals)


def onset_interval(ws: Workspace, cross: Crossing) -> Interval:
    """The interval a refined crossing opens: its mode is the Hopf point's eigenvector
    and its flags the Hopf point's equilibrium's (no eigen-analysis needed)."""
    pt = cross.point
    mode, body = mode_shape(ws.k, pt.forms.p, pt.q)
    return Interval.from_onset(cross, mode, body, flags_at(ws, pt.x, pt.forms.p))


def critical_speed(dof: int = 20, creep: str = "nonlinear", params=None,
                   track: str | None = None,
                   speed_range: tuple[float, float] | None = SPEED_RANGE,
                   equations: str = "paper", hopf_points: bool = True,
                   first: bool = False, contact: str = "tread") -> CriticalResult:
    """The critical hunting speed and every interval of instability (with ``first``,
    the critical speed only).

    Args:
        dof: 6, 14, 20 or 21 (an integral float such as 20.0 is taken as 20).
        creep: "linear" or "nonlinear".
        params: a :class:`~railhunt.params.Parameters`, a dict of overrides by
            canonical name (``{"Kpx": 1.2e6, "R": 4000}``, numbers only), or None.
        track: "curved" (the Appendix curve; the default) or "tangent", the base that
            a dict's overrides change. A Parameters carries its own track: ``track``
            must then be omitted or the same, else it is refused.
        speed_range: (low, high) in km/h, from ``MIN_SPEED_KMH`` (1 km/h) to
            ``MAX_SPEED_KMH`` (1500 km/h);
            None for the default (10, 700).
        equations: "paper" (the printed suspension forces) or "consistent".
        hopf_points: refine each crossing on the Hopf system (with ``l1`` and its
            criticality) and the end of the branch on the fold system (the default);
            False for the plain search (see :func:`traced_search`).
        first: stop at the first crossing to instability (the paper's question: the
            critical speed, refined as always); the result says so (``first_only``)
            and has at most one interval, open, and nothing above it analysed.
        contact: "tread" (the paper's tread contact) or "flange" (with the flange
            force beyond the clearance: being there is then inside the model).

    Returns:
        A :class:`CriticalResult`.

    Raises:
        ParameterError: an argument the model cannot take, named as here.
        EquilibriumError: no equilibrium at the lower end of the range, or a kernel
            overflow (:class:`~railhunt.linear.analysis.NonFiniteError`).
    """
    dof, creep, equations = inputs.model(dof, creep, equations)
    contact = inputs.contact(contact)
    lo, hi = inputs.speed_range(speed_range)
    return search(dof, creep, inputs.parameters(params, track), (lo, hi), equations,
                  bool(hopf_points), bool(first), contact)


def iter_scan(dof: int = 20, creep: str = "nonlinear", params=None, track: str | None = None,
              speeds=None, equations: str = "paper", contact: str = "tread"
              ) -> Iterator[Stability | EquilibriumError]:
    """:func:`scan` one speed at a time (the arguments are checked before the first)."""
    dof, creep, equations = inputs.model(dof, creep, equations)
    contact = inputs.contact(contact)
    params = vehicle.for_contact(inputs.parameters(params, track), contact)
    speeds = np.arange(10.0, 701.0, 10.0) if speeds is None else inputs.speeds(speeds)
    tr = _Tracer(Workspace(kernels.load(dof, creep, equations, contact)), params)

    def run():
        for v in speeds:  # each solve starts from the nearest speed solved so far
            try:
                yield tr.stability(float(v))
            except EquilibriumError as exc:
                yield exc
    return run()


def scan(dof: int = 20, creep: str = "nonlinear", params=None, track: str | None = None,
         speeds=None, equations: str = "paper", contact: str = "tread"
         ) -> list[Stability | EquilibriumError]:
    """Stability at each speed (km/h) with continuation: the paper's Fig. 4.

    The arguments are those of :func:`critical_speed`; ``speeds`` (default 10 to 700
    km/h in steps of 10) are each from ``MIN_SPEED_KMH`` to ``MAX_SPEED_KMH``. Speeds at which
    no equilibrium exists (or a kernel overflows) give the :class:`EquilibriumError`
    instead.
    """
    return list(iter_scan(dof, creep, params, track, speeds, equations, contact))
