"""Critical speeds along one parameter by continuation of the Hopf curves.

``python -m railhunt.sweep --method continuation`` computes each line of a sweep (one
model, the first varied parameter running, everything else fixed) from its first
point on: a full search there (:func:`railhunt.linear.search.traced_search`), then, from
point to point, each crossing followed on its Hopf curve in the parameter-speed plane
(:func:`railhunt.linear.hopf.follow`: pseudo-arclength continuation of the Hopf system,
which also finds where the curve folds), the fold where the equilibrium branch ends
followed on the fold system (:func:`railhunt.linear.fold.fold_point`), and the speed where
each validity flag is first raised followed by Brent's method in a window around the
previous one.

The guard: a continuation cannot see an interval open where no curve was followed.
At the full search, the *probes* are the speeds where the margin (the largest real
part) came closest to zero between and below the intervals (its local maxima over
each stable stretch, its local minima over each unstable one) and the lowest speed of
the range. At every later point each probe's margin is computed again (its
equilibrium continued in the parameter), and the point falls back to a full search
(which renews the probes) where

- a probe's margin has changed sign, is within ``BAND`` of zero, or moved by more than
  ``TREND`` of its distance towards zero since the previous point;
- a followed Hopf curve folds or its Newton iteration fails, two crossings change
  order or leave the speed range, or the next eigenvalue at a crossing (the largest
  real part of all but the crossing pair) does what a probe's margin may not; the one
  change followed is the highest crossing leaving through the top of the range, where
  the margin at the top changes sign with it (its interval closes, or loses its end;
  the top's margin is then only watched in the band);
- the equilibrium branch's end (or its existence at the top of the range) cannot be
  followed, a flag's first speed leaves its window, or a flag is raised that was not
  followed (at the lowest speed, a crossing or the top of the branch);
- the full search's answer cannot be continued at all: a crossing that is no Hopf point
  (a divergence, or where Newton's method failed), a vehicle unstable from the lowest
  speed, a fold not located exactly, a flag raised from the lowest speed.

The tests compare this with the point-by-point search on the default sweep and on
every sweep of the paper's figures: the same ``results.csv`` to 0.01 km/h and the
same statuses.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import brentq

from railhunt.linear import hopf, systems
from railhunt.linear.analysis import (
    EquilibriumError,
    Workspace,
    equilibrium,
    flags_at,
    flange_gap,
)
from railhunt.linear.fold import FoldError, fold_point
from railhunt.linear.hopf import Forms, HopfError, HopfPoint
from railhunt.linear.probes import probe_margin
from railhunt.linear.result import CriticalResult, Interval
from railhunt.linear.search import (
    XTOL,
    beta_max,
    flag_metric,
    newton_flag_onset,
    onset_interval,
    traced_search,
)
from railhunt.model import kernels
from railhunt.model.params import KMH, Parameters
from railhunt.wheelrail import vehicle

#: 1/s: a watched margin (at a probe, or of the next eigenvalue at a crossing) this
#: close to zero sends the point to a full search
BAND = 1e-3
#: ... and so does one that moved towards zero by more than this fraction of its
#: distance from it since the previous point (at this pace it would reach zero within
#: two more points)
TREND = 0.5
#: km/h: the window around the previous first speed of a flag searched for the next
FLAG_WINDOW = 5.0
#: how many times the window is doubled towards where the flag went
MAX_WIDEN = 4


class Fallback(Exception):
    """This point needs a full search (the reason is the message)."""


@dataclass
class _Probe:
    speed_kmh: float
    x: np.ndarray
    margin: float
    #: an extremum of the margin inside a stretch (it moves with the parameter and is
    #: followed), not an end of the speed range
    interior: bool = True


@dataclass
class _State:
    """What is followed from one point of a line to the next."""

    params: Parameters
    result: CriticalResult
    crossings: list[tuple[HopfPoint, bool, float]]  # (Hopf point, up, next eigenvalue)
    probes: list[_Probe]
    fold: tuple[float, np.ndarray] | None    # where the branch ends, or None
    top_x: np.ndarray | None                 # the equilibrium at the top of the range
    flags: dict[str, tuple[float, np.ndarray]]  # first speed and the state there


def kernel_index(k: kernels.Kernels, name: str) -> int:
    """The kernel parameter a user parameter sets (``R`` sets ``kappa = 1/R``)."""
    return k.param_names.index("kappa" if name == "R" else name)


def kernel_value(params: Parameters, name: str) -> float:
    return params.kappa if name == "R" else params.values[name]


def line(dof: int, creep: str, equations: str, points: list[Parameters], name: str,
         speed_range: tuple[float, float], contact: str = "tread"
         ) -> Iterator[tuple[CriticalResult | Exception, str]]:
    """The critical speed results of ``points`` (parameter sets differing only in
    ``name``), in order, each with how it was computed (``search`` or
    ``continuation``). A point whose full search fails yields its exception."""
    ws = Workspace(kernels.load(dof, creep, equations, contact))
    state: _State | None = None
    for params in map(lambda p: vehicle.for_contact(p, contact), points):
        if state is not None:
            try:
                result, state = _continue(ws, state, params, name, speed_range)
                yield result, "continuation"
                continue
            except (Fallback, HopfError, EquilibriumError):
                pass
        try:
            result, tr = traced_search(dof, creep, params, speed_range, equations,
                                       contact=contact)
        except EquilibriumError as exc:
            state = None
            yield exc, "search"
            continue
        state = _state(ws, params, result, tr)
        yield result, "search"


# --- from a full search ---------------------------------------------------------------

def _state(ws: Workspace, params: Parameters, result: CriticalResult, tr) -> _State | None:
    """What a full search gives the continuation, or None where it cannot continue."""
    lo, _ = result.speed_range
    crossings: list[tuple[HopfPoint, bool]] = []
    for iv in result.intervals:
        for c, up in ((iv.onset, True), (iv.end, False)):
            if c is None:
                if up or iv.end_kmh is not None:
                    return None  # unstable from the range start, or an unrefined end
                continue
            if not c.refined:
                return None
            crossings.append((c.point, up, hopf.next_eigenvalue(c.point)))
    if result.equilibrium_lost_kmh is not None and tr.fold is None:
        return None
    flags = {}
    for flag, v in result.first_flagged_kmh.items():
        if v <= lo:
            return None
        flags[flag] = (v, tr.nearest(v))
    top_x = None
    if result.equilibrium_lost_kmh is None:
        top = tr.equilibrium_at(result.speed_range[1])
        if top is None:
            return None
        top_x = top.x
    return _State(params, result, crossings, _probes(tr, result), tr.fold, top_x, flags)


def _probes(tr, result: CriticalResult) -> list[_Probe]:
    """The lowest speed, and the local extrema of the margin closest to zero over each
    stretch between crossings (maxima where stable, minima where unstable), away from
    the crossings themselves."""
    lo = result.speed_range[0]
    ends = sorted({lo, result.top_kmh}
                  | {iv.start_kmh for iv in result.intervals}
                  | {iv.end_kmh for iv in result.intervals if iv.end_kmh is not None})
    _sample_dips(tr, ends)
    speeds = sorted(v for v in tr.margins if tr.equilibrium_at(v) is not None)
    picked = {lo} if lo in tr.margins else set()
    if result.equilibrium_lost_kmh is None and speeds and speeds[-1] == result.speed_range[1]:
        picked.add(speeds[-1])  # the top of the range: an interval can open there
    for a, b in zip(ends, ends[1:]):
        inner = [v for v in speeds if a < v < b]
        m = np.array([tr.margins[v] for v in inner])
        d = np.abs(m)  # distance from zero, to be minimised
        # interior extrema only: towards a crossing the margin goes to zero anyway, and
        # the crossing itself is followed
        for i in range(1, len(inner) - 1):
            if d[i] <= d[i - 1] and d[i] <= d[i + 1]:
                picked.add(inner[i])
    ends_of_range = {lo, result.speed_range[1]}
    return [_Probe(v, tr.equilibrium_at(v).x, tr.margins[v], v not in ends_of_range)
            for v in sorted(picked)]


def _sample_dips(tr, ends) -> None:
    """Analyse the speed where the margin's Hermite cubic (its values and the march's
    exact derivatives at both ends of a step) comes closest to zero inside a step,
    where that is closer than both ends: the compiled march takes long steps where the
    margin is far from zero, so an extremum of the margin (a probe) can lie between
    the speeds it analysed (fig9, 6-DOF at Ksx = 3.9e5: a real eigenvalue that turns
    into the fold of the next grid point peaks near 472 km/h, between two steps)."""
    from railhunt.linear.march import DIP_SAMPLES, _hermite
    slopes = getattr(tr, "slopes", {})
    speeds = sorted(v for v in tr.margins if v in slopes)
    t = np.linspace(0.0, 1.0, DIP_SAMPLES + 2)[1:-1]
    for a, b in zip(speeds, speeds[1:]):
        if any(a < e < b for e in ends) or b - a <= 2 * XTOL:
            continue  # a crossing inside (followed itself), or no room
        ma, mb = tr.margins[a], tr.margins[b]
        if (ma > 0) != (mb > 0):
            continue
        w = b - a
        cubic = _hermite(t, ma, slopes[a], mb, slopes[b], w)
        i = int(np.argmin(np.abs(cubic)))
        if abs(cubic[i]) < min(abs(ma), abs(mb)) and 0 < i < len(t) - 1:
            try:
                tr.margin_at(a + t[i] * w)
            except EquilibriumError:
                pass  # no equilibrium there: the probes keep what they have


# --- one step of the continuation ------------------------------------------------------

def _continue(ws: Workspace, st: _State, params: Parameters, name: str,
              speed_range) -> tuple[CriticalResult, _State]:
    lo, hi = speed_range
    k = ws.k
    others = [n for n, v in params.values.items() if n != name and v != st.params.values[n]]
    if others:  # (R = inf sets phise = 0 too: a jump, not a curve to follow)
        raise Fallback(f"{', '.join(others)} changed with {name}")
    j = kernel_index(k, name)
    target = kernel_value(params, name)
    scale = max(abs(target), abs(kernel_value(st.params, name))) or 1.0

    # the end of the branch, or its top
    fold, top_x = None, None
    if st.fold is not None:
        v0, x0 = st.fold
        try:
            v_fold, x_fold = fold_point(Forms(k, params.vector(v0 * KMH)), x0)
        except FoldError as exc:
            raise Fallback(f"the fold was not followed: {exc}") from None
        if not lo < v_fold < hi:
            raise Fallback("the fold left the speed range")
        fold = (v_fold, x_fold)
        top = v_fold
    else:
        top_probe = _probe_at(ws, params, hi, st.top_x)
        top_x, top = top_probe.x, hi
    # a flag raised at the top of the branch that is not followed (the cheapest check)
    top_p = params.vector(top * KMH)
    raised = set(flags_at(ws, fold[1] if fold else top_x, top_p))
    if raised - set(st.flags):
        raise Fallback(f"flag(s) {', '.join(sorted(raised - set(st.flags)))} raised anew")
    top_before = next((pr.margin for pr in st.probes if fold is None and pr.speed_kmh == hi),
                      None)
    # where the margin at the top changed sign, the highest crossing must have left
    # through the top (then its interval closes, or loses its end); otherwise a new
    # interval opened there: searched
    top_flipped = top_before is not None and (top_probe.margin > 0) != (top_before > 0)
    if top_before is not None and not (top_flipped and st.crossings):
        _watch(top_before, top_probe.margin, f"the margin near {hi:.2f} km/h", trend=False)

    # the crossings, on their Hopf curves
    crossings = []
    last = lo
    for i, (pt, up, r2) in enumerate(st.crossings):
        new = hopf.follow(pt, j, target, scale, locate_fold=False)  # a fold: search
        if top_flipped and i == len(st.crossings) - 1 and new.speed_kmh > hi > last:
            top_before = top_probe.margin  # the new sign is explained: watched in the band
            break
        if not last < new.speed_kmh < top:
            raise Fallback("a crossing left the speed range or changed order")
        r2_new = hopf.next_eigenvalue(new)
        _watch(r2, r2_new, f"the next eigenvalue at the crossing at {new.speed_kmh:.2f} km/h",
               trend=False)
        crossings.append((new, up, r2_new))
        last = new.speed_kmh
    else:
        if top_flipped:
            raise Fallback(f"the margin near {hi:.2f} km/h changed sign: an interval "
                           "opened at the top")

    # the probes: no interval can have opened
    probes = []
    for pr in st.probes:
        if pr.speed_kmh > top:
            raise Fallback(f"the branch now ends below the probe at {pr.speed_kmh:.2f} km/h")
        if fold is None and pr.speed_kmh == hi:
            probe, before = top_probe, top_before  # (only the band, past an exit)
        else:
            probe, before = _probe_at(ws, params, pr.speed_kmh, pr.x), pr.margin
        probe.interior = pr.interior
        if pr.speed_kmh == lo and flags_at(ws, probe.x, params.vector(lo * KMH)):
            raise Fallback("a flag is raised at the lowest speed")
        if pr.interior:  # followed within its stretch between the crossings
            below = [c.speed_kmh for c, _, _ in crossings if c.speed_kmh < pr.speed_kmh]
            above = [c.speed_kmh for c, _, _ in crossings if c.speed_kmh > pr.speed_kmh]
            probe = _relocate(ws, params, probe, max(below, default=lo),
                              min(above, default=top))
        _watch(before, probe.margin, f"the margin near {pr.speed_kmh:.2f} km/h",
               trend=pr.interior)
        probes.append(probe)

    # the flags' first speeds
    flags = {}
    for flag, (v0, x0) in st.flags.items():
        if st.fold is not None and v0 == st.fold[0]:
            # raised at the fold only (as the search tells it): still so?
            at_fold = _at_fold_only(ws, params, flag, x0, top, fold)
            if at_fold is None:
                raise Fallback(f"the {flag} flag is no longer raised at the fold only")
            flags[flag] = at_fold
            continue
        try:
            flags[flag] = _flag_onset(ws, params, flag, v0, x0, lo, top)
        except Fallback:
            # not raised up to 2 XTOL below the fold: raised there only, or not at all
            at_fold = None if fold is None else _at_fold_only(ws, params, flag, x0, top,
                                                                fold)
            if at_fold is None:
                raise
            flags[flag] = at_fold

    result = _result(ws, st.result, params, crossings, fold, flags, beta_max)
    return result, _State(params, result, crossings, probes, fold, top_x, flags)


def _at_fold_only(ws: Workspace, params: Parameters, flag: str, x0: np.ndarray,
                  top: float, fold) -> tuple[float, np.ndarray] | None:
    """``(fold speed, state 2 XTOL below it)`` where ``flag`` is raised at the fold
    ``fold`` (speed ``top``) but not 2 XTOL below it (the search then reports the fold,
    or a speed less than 2 XTOL below it that its records bracket: the same to 0.01
    km/h; ``critical._flag_onsets``); otherwise None."""
    b = top - 2 * XTOL
    p = params.vector(b * KMH)
    try:
        eq = equilibrium(ws, p, x0)
    except EquilibriumError:
        return None
    if flag_metric(flag, eq, p, ws) > 0 or flag not in flags_at(
            ws, fold[1], params.vector(top * KMH)):
        return None
    return top, eq.x


#: km/h: the half width of the three speeds that follow an extremum of the margin
PROBE_STEP = 5.0
#: steps an extremum of the margin is followed beyond the three speeds around it
MAX_WALK = 8


def _relocate(ws: Workspace, params: Parameters, probe: _Probe, lo: float, top: float
              ) -> _Probe:
    """Follow an extremum of the margin as the parameter moves it, within its stretch
    ``(lo, top)`` between crossings: the margins at the probe and ``PROBE_STEP`` to
    either side; where a side is nearer zero the three walk that way until the
    extremum is bracketed; the probe moves to the vertex of their parabola (at most
    one step from the middle) and watches the parabola's value there. A sign change
    among them is reported as a margin at zero."""
    h = PROBE_STEP

    def at(u: float, x: np.ndarray) -> _Probe:
        return _probe_at(ws, params, u, x)

    if probe.speed_kmh - h <= lo or probe.speed_kmh + h >= top:
        return probe  # too near a crossing or an end to follow: watched where it is
    left, mid, right = at(probe.speed_kmh - h, probe.x), probe, at(probe.speed_kmh + h,
                                                                   probe.x)
    # where the extremum moved past a side, walk on that way until it is bracketed
    # (or the margin changes sign, which the watch then reports)
    for _ in range(MAX_WALK):
        a, b, c = abs(left.margin), abs(mid.margin), abs(right.margin)
        if b <= a and b <= c or (left.margin > 0) != (right.margin > 0):
            break
        if a < c:
            if left.speed_kmh - h <= lo:
                return left
            left, mid, right = at(left.speed_kmh - h, left.x), left, mid
        else:
            if right.speed_kmh + h >= top:
                return right
            left, mid, right = mid, right, at(right.speed_kmh + h, right.x)
    nearest = min((left, mid, right), key=lambda pr: abs(pr.margin))
    if (left.margin > 0) != (right.margin > 0) or (mid.margin > 0) != (left.margin > 0):
        return _Probe(nearest.speed_kmh, nearest.x, -math.copysign(BAND, probe.margin))
    a, b, c = abs(left.margin), abs(mid.margin), abs(right.margin)
    if not (b <= a and b <= c):
        return nearest
    curv = a - 2 * b + c  # the parabola's vertex, at most one step from the middle
    shift = 0.0 if curv <= 0 else float(np.clip(0.5 * (a - c) / curv, -1.0, 1.0))
    lowest = b - 0.25 * (a - c) * shift
    return _Probe(mid.speed_kmh + shift * h, mid.x, math.copysign(max(lowest, 0.0),
                                                                  probe.margin))


def _probe_at(ws: Workspace, params: Parameters, v: float, x0: np.ndarray) -> _Probe:
    """The equilibrium at ``v`` km/h continued from ``x0`` and its margin, in one
    compiled call (:func:`railhunt.linear.probes.probe_margin`: the march's Newton and
    the blocks' eigenvalues); a Fallback where there is none."""
    k = ws.k
    p = params.vector(v * KMH)
    x, m, status = systems.run(probe_margin, k, ("residual", "jacobian"),
                               np.ascontiguousarray(x0, dtype=float), p, k.n_coords,
                               float(p[ws.g_index]), 10, ws.flange, ws.block_index,
                               ws.block_offsets)
    if status != systems.OK:
        raise Fallback(f"no equilibrium (or no finite eigenvalues) at {v:.2f} km/h")
    return _Probe(v, x, float(m))


def _watch(before: float, now: float, what: str, trend: bool = True) -> None:
    """Fall back where a margin changed sign or came within ``BAND`` of zero, and
    with ``trend`` where it moved towards zero by more than ``TREND`` of its distance
    from it."""
    if (now > 0) != (before > 0) or abs(now) < BAND or trend and (
            abs(before) - abs(now) > TREND * abs(before)):
        raise Fallback(f"{what} heads for zero ({before:.4g} to {now:.4g} 1/s)")


def _flag_onset(ws: Workspace, params: Parameters, flag: str, v0: float, x0: np.ndarray,
                lo: float, top: float) -> tuple[float, np.ndarray]:
    """The first speed of ``flag``: where Newton's method on the equilibrium and the
    flag's condition (:func:`_flag_newton_onset`) converges near ``v0``, otherwise by
    Brent's method in a window around the previous one ``v0`` (``FLAG_WINDOW`` to
    either side, widened by doubling towards where the flag went, up to ``MAX_WIDEN``
    times), with equilibria continued from ``x0``."""
    found = _flag_newton_onset(ws, params, flag, v0, x0, lo, top)
    if found is not None:
        return found
    states = {}

    def metric(v):
        p = params.vector(v * KMH)
        near = min(states, key=lambda s: abs(s - v), default=None)
        eq = equilibrium(ws, p, x0 if near is None else states[near])
        states[v] = eq.x
        return flag_metric(flag, eq, p, ws)

    w = FLAG_WINDOW
    a, b = max(lo, v0 - w), min(top - 2 * XTOL, v0 + w)
    fa, fb = metric(a), metric(b)
    for _ in range(MAX_WIDEN):
        if fa < 0 < fb:
            break
        w *= 2
        if fa >= 0 and a > lo:  # raised already below the window: look lower
            a, b, fb = max(lo, a - w), a, fa
            fa = metric(a)
        elif fb <= 0 and b < top - 2 * XTOL:  # not yet raised: look higher
            a, fa, b = b, fb, min(top - 2 * XTOL, b + w)
            fb = metric(b)
        else:
            break
    if not fa < 0 < fb:
        raise Fallback(f"the first speed of the {flag} flag was not found near "
                       f"{v0:.2f} km/h")
    v = brentq(metric, a, b, xtol=XTOL, rtol=1e-12)
    near = min(states, key=lambda s: abs(s - v))
    return v, states[near]


def _flag_newton_onset(ws: Workspace, params: Parameters, flag: str, v0: float,
                       x0: np.ndarray, lo: float, top: float
                       ) -> tuple[float, np.ndarray] | None:
    """The speed where ``flag``'s measure vanishes within ``FLAG_WINDOW`` of the
    previous first speed ``v0`` and inside the range, by Newton's method from the state
    ``x0`` there (:func:`railhunt.linear.search.newton_flag_onset`, the search's), with the
    state there; None where it is not found so: the caller's bracket decides."""
    return newton_flag_onset(ws, params, flag, v0, x0, max(lo, v0 - FLAG_WINDOW),
                             min(top - 2 * XTOL, v0 + FLAG_WINDOW))


def _result(ws, before: CriticalResult, params: Parameters, crossings, fold, flags,
            beta) -> CriticalResult:
    """The result of a continued point, told as the search tells it."""
    lo, hi = before.speed_range
    result = CriticalResult(before.dof, before.creep, params, before.speed_range,
                            before.equations, contact=before.contact)
    intervals: list[Interval] = []
    for pt, up, _ in crossings:
        cross = hopf.crossing_at(pt)
        if up:
            intervals.append(onset_interval(ws, cross))
        else:
            intervals[-1] = replace(intervals[-1], end_kmh=pt.speed_kmh, end=cross)
    result.set_intervals(intervals)
    if fold is not None:
        v, x = fold
        result.equilibrium_lost_kmh = v
        result.equilibrium_lost_beta = beta(ws, x, params.vector(v * KMH))
        if ws.k.contact == "flange":
            result.equilibrium_lost_flange_gap = flange_gap(ws, x, params.vector(v * KMH))
    result.first_flagged_kmh = dict(sorted(((f, v) for f, (v, _) in flags.items()),
                                           key=lambda kv: kv[1]))
    return result
