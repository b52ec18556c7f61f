"""The speed march of the critical-speed search, compiled (numba, cached across runs).

One call of :func:`march` runs the whole march up the speed range: the equilibrium
at each speed by damped Newton with the exact Jacobian (:mod:`railhunt.linear.newton`,
the solver of :func:`railhunt.linear.analysis.equilibrium`), its tangent ``dx/dV`` along
the branch, the rightmost eigenvalue of the Jacobian's changed diagonal blocks with its
derivative in speed (:mod:`railhunt.linear.eigenblock`), the step control, and each sign
change of the margin bracketed and narrowed. This module holds the step control, the
records and the entry points; Python only sets it up and reads its records
(:mod:`railhunt.linear.search`).

The guard against missed crossings (the step from a point with margin ``m``, its slope
``m'`` per km/h, between ``H_MIN`` and ``H_MAX``):

1. the longest step in which ``|m| + b s - K s^2 / 2`` stays positive (``b`` the slope
   away from zero, ``K`` twice the margin's largest curvature over the last
   ``RATE_MEMORY`` steps, measured from the change of slope and from each end's tangent
   against the secant); where ``m`` heads for zero, at least ``OVERSHOOT`` times the
   distance its tangent predicts, so the crossing is bracketed closely;
2. a step whose ends have the same sign but whose cubic Hermite interpolant crosses
   zero inside is retaken up to the dip (:func:`_dip`);
3. a step longer than ``H_SWITCH`` is retaken at that length where the eigenvalues at
   its ends do not fit one smooth path (:func:`_mode_switched`) and either end's
   margin is within ``SWITCH_BAND`` of zero;
4. the step shrinks where the tangent predictor misses the equilibrium by more than
   ``PREDICTOR_TOL`` (relative), as it does approaching a fold.

The entry points take the kernels as their compiled addresses
(:func:`railhunt.linear.newton.kernels`), so the march compiles once per machine,
serves every generated module and costs nothing to call from Python beyond its work.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from railhunt.linear.eigenblock import OK, _analyse, _block_eigvals, _workspace
from railhunt.linear.newton import (
    CONVERGED,
    I8V,
    NONFINITE_JACOBIAN,
    NONFINITE_RESIDUAL,
    _copy,
    _fill,
    _newton,
)
from railhunt.model.compiled import F8M, F8V, _beta, _jacobian, _on_first_call, _residual

KMH = 1.0 / 3.6  # m/s per km/h (railhunt.model.params.KMH)

# --- the march's constants (km/h, 1/s) ---------------------------------------------------
H_MAX = 30.0   # largest step
H_MIN = 1.0    # smallest step (near a crossing, or where Newton needs help)
H_SWITCH = 5.0  # largest step across which the rightmost eigenvalue changes mode ...
SWITCH_BAND = 1.5  # ... where the margin at either end is within this of zero
PREDICTOR_TOL = 0.03  # relative miss of the tangent predictor that keeps the step
RATE_MEMORY = 3  # steps over which the margin's curvature is remembered
#: how far past the crossing the margin's tangent predicts a step reaches (relative):
#: the step then brackets the crossing closely
OVERSHOOT = 1.1
LOSS_TOL = 0.02  # how finely the speed where the equilibrium is lost is located
DIP_SAMPLES = 16  # interior points where a step's Hermite cubic of the margin is checked
MAX_RECORDS = 4096  # equilibria a march may solve (each accepted step is >= H_MIN)
MAX_CROSSINGS = 256

# what march() returns
DONE, LOST, FAILED_START, NONFINITE, TOO_LONG = range(5)
# info[] fields
I_RECORDS, I_CROSSINGS, I_LOST, I_LOST_REC, I_EVALS, I_SPEED, I_WHAT, I_RES, I_BETA = range(9)
INFO_SIZE = 12
# columns of a crossing row: the bracket, up (1) or down (0), the record nearest the
# crossing and the crossing's speed estimated from the bracket's Hermite cubic
C_A, C_B, C_UP, C_REC, C_V = range(5)
CROSSING_COLS = 5
# columns of a record's scalars
R_V, R_M, R_FREQ, R_RES, R_ITER, R_D, R_DF = range(7)
RECORD_COLS = 7


# --- the march -------------------------------------------------------------------------------

@njit(cache=True)
def _solve(residual, jacobian, beta, x, p, v, n, g, max_iter, f, J, rec, rec_x, rec_beta,
           nrec, info, flange):
    """Newton at ``v`` km/h from ``x`` (in place); a converged equilibrium is recorded
    as record ``nrec``. Returns the outcome; a failure's speed, residual and largest
    beta go to ``info``."""
    p[-1] = v * KMH
    out, res, it = _newton(residual, jacobian, x, p, n, g, max_iter, f, J, flange)
    b = np.empty(rec_beta.shape[1])
    beta(x, p, b)
    if out != CONVERGED:
        info[I_SPEED], info[I_WHAT], info[I_RES] = v, out, res
        top = 0.0
        for i in range(b.size):
            top = max(top, b[i]) if i else b[i]
        info[I_BETA] = top
        return out
    if nrec >= rec.shape[0]:
        return -1
    rec[nrec, R_V], rec[nrec, R_RES], rec[nrec, R_ITER] = v, res, it
    rec[nrec, R_M] = rec[nrec, R_FREQ] = rec[nrec, R_D] = rec[nrec, R_DF] = np.nan
    for i in range(x.size):
        rec_x[nrec, i] = x[i]
    for i in range(b.size):
        rec_beta[nrec, i] = b[i]
    return CONVERGED


@njit(cache=True)
def _hermite(t, m0, d0, m1, d1, w):
    """The cubic Hermite interpolant of the margin on a step of ``w`` km/h at
    ``t`` in [0, 1] (margins and their derivatives per km/h at the ends)."""
    t2 = t * t
    t3 = t2 * t
    return ((2 * t3 - 3 * t2 + 1) * m0 + (t3 - 2 * t2 + t) * w * d0
            + (-2 * t3 + 3 * t2) * m1 + (t3 - t2) * w * d1)


@njit(cache=True)
def _hermite_root(m0, d0, m1, d1, w):
    """A zero in (0, 1) of the Hermite cubic of a step whose ends' margins differ in
    sign (bisection on the cubic)."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if (_hermite(mid, m0, d0, m1, d1, w) > 0) == (m0 > 0):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def _dip(m0, d0, m1, d1, w):
    """Where the Hermite cubic of a step whose ends' margins have the same sign crosses
    to the other sign inside it (the fraction of the step), or -1."""
    for i in range(1, DIP_SAMPLES):
        t = i / DIP_SAMPLES
        if (_hermite(t, m0, d0, m1, d1, w) > 0) != (m0 > 0):
            return t
    return -1.0


@njit(cache=True)
def _mode_switched(rec, k0, k1):
    """Whether the rightmost eigenvalues of records ``k0`` and ``k1`` belong to other
    modes: they and their derivatives do not fit one smooth path (the trapezoidal rule
    misses the change by more than a quarter of the change the derivatives predict,
    plus 0.05 1/s)."""
    w = rec[k1, R_V] - rec[k0, R_V]
    two_pi = 2 * math.pi
    re = rec[k1, R_M] - rec[k0, R_M] - 0.5 * (rec[k0, R_D] + rec[k1, R_D]) * w
    im = two_pi * (rec[k1, R_FREQ] - rec[k0, R_FREQ]
                   - 0.5 * (rec[k0, R_DF] + rec[k1, R_DF]) * w)
    scale = 0.5 * w * (math.hypot(rec[k0, R_D], two_pi * rec[k0, R_DF])
                       + math.hypot(rec[k1, R_D], two_pi * rec[k1, R_DF]))
    return not math.hypot(re, im) <= 0.25 * scale + 0.05


@njit(cache=True)
def _evaluate(residual, jacobian, x, p, n, blocks, offsets, ws, xdot, rec, k, info):
    """The eigen-analysis of record ``k`` (state ``x``): its margin, frequency and the
    margin's derivative per km/h into the record, ``dx/dV`` into ``xdot``."""
    v = rec[k, R_V]
    p[-1] = v * KMH
    out, lam, dlam = _analyse(residual, jacobian, x, p, n, blocks, offsets, ws[4], ws[5],
                              ws[1], xdot, ws[0], ws[2], ws[3])
    info[I_EVALS] += 1
    if out != OK:
        info[I_SPEED], info[I_WHAT] = v, 10 + out
        return out
    d = dlam.real * KMH
    rec[k, R_M] = lam.real
    rec[k, R_FREQ] = abs(lam.imag) / (2 * math.pi)
    rec[k, R_D] = d if math.isfinite(d) else 0.0  # a singular branch tangent: no slope
    df = dlam.imag * KMH / (2 * math.pi)
    rec[k, R_DF] = df if math.isfinite(df) else 0.0
    for i in range(xdot.size):
        if not math.isfinite(xdot[i]):
            _fill(xdot, 0.0)
            break
    return OK


@njit(cache=True)
def _add_crossing(cross, info, a, b, up, k, estimate):
    i = int(info[I_CROSSINGS])
    if i >= cross.shape[0]:
        return False
    cross[i, C_A], cross[i, C_B], cross[i, C_UP] = a, b, 1.0 if up else 0.0
    cross[i, C_REC], cross[i, C_V] = k, estimate
    info[I_CROSSINGS] = i + 1
    return True


@njit(cache=True)
def _next_step(m, d, curvature):
    """The step from a point with margin ``m`` and slope ``d`` (per km/h), the margin's
    curvature bounded by ``curvature``: the longest in which the quadratic bound
    ``|m| + b s - curvature s^2 / 2`` (``b`` the slope away from zero) stays positive,
    so that no crossing is expected within it; where the margin heads for zero, at
    least to ``OVERSHOOT`` times the distance its tangent predicts, so the step
    brackets the crossing closely instead of creeping up to it."""
    a = abs(m)
    b = d if m > 0 else -d
    if curvature > 0:
        s = (b + math.sqrt(b * b + 2 * curvature * a)) / curvature
    elif b >= 0:
        s = H_MAX
    else:
        s = a / -b
    if b < 0:
        s = max(s, OVERSHOOT * a / -b)
    if not s >= H_MIN:
        return H_MIN
    return min(s, H_MAX)


@njit(cache=True)
def _contacts(x, p, flange):
    """Which wheelsets are beyond the flange clearance, as bits (0 for tread contact)."""
    bits = 0
    for j in range(1, flange.size):
        if abs(x[flange[j]]) > p[flange[0]]:
            bits |= 1 << (j - 1)
    return bits


@njit(cache=True)
def _continuation_step(h, x, predicted):
    """Shrink the step where the tangent predictor misses the equilibrium (the branch
    bends, as it does approaching a fold), grow it where the predictor is good."""
    scale = 0.0
    off = 0.0
    for i in range(x.size):
        scale = max(scale, abs(x[i]))
        off = max(off, abs(x[i] - predicted[i]))
    miss = off / scale if scale > 0 else 0.0
    if miss <= 0.0:
        return H_MAX
    return min(max(h * math.sqrt(PREDICTOR_TOL / miss), H_MIN), H_MAX)


@njit(cache=True)
def _bracket(residual, jacobian, beta, p, n, g, blocks, offsets, ws, rec, rec_x, rec_beta,
             cross, info, ka, xda, kb, xdb, tol, newton_tol, flange):
    """Narrow the sign change of the margin between records ``ka`` < ``kb`` (in speed;
    ``xda``, ``xdb`` their ``dx/dV``) at the zeros of the margin's Hermite cubic (its
    values and exact derivatives at the ends), safeguarded by bisection, to ``tol`` or
    until the Newton step of the margin at the best point is within ``newton_tol``;
    then add the crossing. Returns 0, or ``NONFINITE`` / ``TOO_LONG``."""
    N = rec_x.shape[1]
    va, ma, da = rec[ka, R_V], rec[ka, R_M], rec[ka, R_D]
    vb, mb, db = rec[kb, R_V], rec[kb, R_M], rec[kb, R_D]
    up = mb > 0
    xa, xb, ta, tb = np.empty(N), np.empty(N), np.empty(N), np.empty(N)
    _copy(xa, rec_x[ka])
    _copy(xb, rec_x[kb])
    _copy(ta, xda)
    _copy(tb, xdb)
    xt = np.empty(N)
    xdt = np.empty(N)
    best = ka if abs(ma) * abs(db) <= abs(mb) * abs(da) else kb
    prev_w = np.inf
    for it in range(60):
        w = vb - va
        if w <= tol:
            break
        if it > 0 and abs(rec[best, R_M]) <= newton_tol * abs(rec[best, R_D]):
            break
        r = va + w * _hermite_root(ma, da, mb, db, w)
        if not math.isfinite(r) or w > 0.5 * prev_w:
            r = 0.5 * (va + vb)  # no progress: bisect
        keep = min(0.4 * tol, 0.25 * w)
        r = min(max(r, va + keep), vb - keep)
        prev_w = w
        if r - va <= vb - r:  # the tangent predictor from the nearer end
            for i in range(N):
                xt[i] = xa[i] + ta[i] * (r - va) * KMH
        else:
            for i in range(N):
                xt[i] = xb[i] + tb[i] * (r - vb) * KMH
        k = int(info[I_RECORDS])
        out = _solve(residual, jacobian, beta, xt, p, r, n, g, np.int64(10), ws[0], ws[1],
                     rec, rec_x, rec_beta, k, info, flange)
        if out == -1:
            return TOO_LONG
        if out == NONFINITE_RESIDUAL or out == NONFINITE_JACOBIAN:
            return NONFINITE
        if out != CONVERGED:
            break  # no equilibrium inside (a fold near): keep the bracket found
        info[I_RECORDS] = k + 1
        if _evaluate(residual, jacobian, xt, p, n, blocks, offsets, ws, xdt, rec, k,
                     info) != OK:
            return NONFINITE
        mr, dr = rec[k, R_M], rec[k, R_D]
        if (mr > 0) == (ma > 0):
            va, ma, da = r, mr, dr
            _copy(xa, xt)
            _copy(ta, xdt)
        else:
            vb, mb, db = r, mr, dr
            _copy(xb, xt)
            _copy(tb, xdt)
        if abs(mr) * abs(rec[best, R_D]) <= abs(rec[best, R_M]) * abs(dr):
            best = k
    estimate = va + (vb - va) * _hermite_root(ma, da, mb, db, vb - va)
    if not _add_crossing(cross, info, va, vb, up, best, estimate):
        return TOO_LONG
    return 0




MARCH_SIGNATURE = types.int64(
    I8V, F8V, types.int64, types.float64, types.float64, types.float64, types.boolean,
    types.float64, types.float64, I8V, I8V, F8M, F8M, F8M, F8M, F8V, I8V)


@_on_first_call(MARCH_SIGNATURE)
def march(kern, P, n, g, lo, hi, first, tol, newton_tol, blocks, offsets, rec, rec_x,
          rec_beta, cross, info, flange):
    """March from ``lo`` to ``hi`` km/h with the kernels ``kern``
    (:func:`railhunt.linear.newton.kernels`; the kernel parameters ``P``, speed last,
    are not changed). Each accepted step's end is
    an equilibrium with its rightmost eigenvalue; each sign change of the margin is
    narrowed to a bracket of at most ``tol`` km/h, or until the margin's Newton step at
    the best point is within ``newton_tol`` km/h. With ``first`` the march stops at the first crossing to
    instability.

    Records (``rec`` scalars, ``rec_x`` states, ``rec_beta`` beta) are every
    equilibrium solved, in order; ``cross`` rows the crossings (bracket, direction,
    the record nearest the crossing and the speed estimated there); ``info`` the
    counts, the speed where the branch ends (``LOST``) and a failure's details.
    ``flange``: ``Workspace.flange`` of the model (empty for tread contact).

    Returns:
        ``DONE``, ``LOST`` (the branch ends: ``info[I_LOST]`` is the last speed with an
        equilibrium, to ``LOSS_TOL``), ``FAILED_START`` (no equilibrium at ``lo``),
        ``NONFINITE`` (a kernel overflowed) or ``TOO_LONG`` (out of records).
    """
    residual, jacobian, beta = _residual(kern), _jacobian(kern), _beta(kern)
    N = rec_x.shape[1]
    ws = _workspace(N, offsets)
    p = np.empty(P.size)
    _copy(p, P)
    _fill(info, np.nan)
    info[I_RECORDS] = 0
    info[I_CROSSINGS] = 0
    info[I_EVALS] = 0
    x = np.zeros(N)
    # numba compiles a callee once per literal argument: the counts are typed int64
    zero, cold, warm = np.int64(0), np.int64(40), np.int64(10)
    out = _solve(residual, jacobian, beta, x, p, lo, n, g, cold, ws[0], ws[1], rec, rec_x,
                 rec_beta, zero, info, flange)
    if out == NONFINITE_RESIDUAL or out == NONFINITE_JACOBIAN:
        return NONFINITE
    if out != CONVERGED:
        return FAILED_START
    info[I_RECORDS] = 1
    xdot = np.empty(N)
    st = _evaluate(residual, jacobian, x, p, n, blocks, offsets, ws, xdot, rec, zero, info)
    if st != OK:
        return NONFINITE
    v, m, d, r0 = lo, rec[0, R_M], rec[0, R_D], zero
    if m > 0:
        if not _add_crossing(cross, info, lo, lo, m > 0, zero, lo):
            return TOO_LONG
        if first:
            return DONE
    h = H_MAX
    curv = np.zeros(RATE_MEMORY)
    steps = 0
    xn = np.empty(N)
    xdn = np.empty(N)
    while v < hi:
        steps += 1
        if steps > 100_000:
            return TOO_LONG
        vn = min(v + h, hi)
        for i in range(N):
            xn[i] = x[i] + xdot[i] * (vn - v) * KMH  # the tangent predictor
        pred = np.empty(N)
        _copy(pred, xn)
        k = int(info[I_RECORDS])
        out = _solve(residual, jacobian, beta, xn, p, vn, n, g, warm, ws[0], ws[1], rec,
                     rec_x, rec_beta, k, info, flange)
        if out == -1:
            return TOO_LONG
        if out == NONFINITE_RESIDUAL or out == NONFINITE_JACOBIAN:
            return NONFINITE
        if out != CONVERGED:
            if h > H_MIN:
                h = max(h / 4, H_MIN)
                continue
            # the branch ends between v and vn: bisect for the last speed with one
            v_ok, k_ok, v_bad = v, r0, vn
            xt = np.empty(N)
            while v_bad - v_ok > LOSS_TOL:
                mid = 0.5 * (v_ok + v_bad)
                _copy(xt, rec_x[k_ok])
                k = int(info[I_RECORDS])
                out = _solve(residual, jacobian, beta, xt, p, mid, n, g, warm, ws[0], ws[1],
                             rec, rec_x, rec_beta, k, info, flange)
                if out == -1:
                    return TOO_LONG
                if out == NONFINITE_RESIDUAL or out == NONFINITE_JACOBIAN:
                    return NONFINITE
                if out == CONVERGED:
                    info[I_RECORDS] = k + 1
                    v_ok, k_ok = mid, k
                else:
                    v_bad = mid
            goes_on = False
            if flange.size and v_ok > v:
                # with flange contact the branch can turn steeply at a kink, where Newton
                # from the step's start fails but from the bisection's last state does not
                _copy(xt, rec_x[k_ok])
                goes_on = _solve(residual, jacobian, beta, xt, p, vn, n, g, warm, ws[0],
                                 ws[1], rec, rec_x, rec_beta, int(info[I_RECORDS]), info,
                                 flange) == CONVERGED
            if not goes_on:
                info[I_LOST], info[I_LOST_REC] = v_ok, k_ok
            if v_ok > v:  # the last stretch of the branch: check it for a crossing too
                _copy(xt, rec_x[k_ok])
                if _evaluate(residual, jacobian, xt, p, n, blocks, offsets, ws, xdn, rec,
                             k_ok, info) != OK:
                    return NONFINITE
                if (m > 0) != (rec[k_ok, R_M] > 0):
                    st = _bracket(residual, jacobian, beta, p, n, g, blocks, offsets, ws,
                                  rec, rec_x, rec_beta, cross, info, r0, xdot, k_ok, xdn,
                                  tol, newton_tol, flange)
                    if st != OK:
                        return st
            if not goes_on:
                return LOST
            # march on from the bisection's last state
            v, m, d, r0, h = v_ok, rec[k_ok, R_M], rec[k_ok, R_D], k_ok, H_MIN
            _copy(x, rec_x[k_ok])
            _copy(xdot, xdn)
            continue
        if h > H_MIN and _contacts(x, p, flange) != _contacts(xn, p, flange):
            h = max(h / 4, H_MIN)  # a wheelset meets or leaves the flange: walk up to it
            continue
        info[I_RECORDS] = k + 1
        if _evaluate(residual, jacobian, xn, p, n, blocks, offsets, ws, xdn, rec, k,
                     info) != OK:
            return NONFINITE
        mn, dn = rec[k, R_M], rec[k, R_D]
        w = vn - v
        switched = _mode_switched(rec, r0, k)
        if h > H_SWITCH and min(abs(m), abs(mn)) < SWITCH_BAND and switched:
            h = H_SWITCH  # another mode took over: look in between, more finely
            continue
        crossed = (m > 0) != (mn > 0)
        if not crossed and not switched and w > H_MIN:
            t = _dip(m, d, mn, dn, w)
            if t > 0:  # the margin's cubic dips across zero inside: step to the dip
                h = max(t * w, H_MIN)
                continue
        if crossed:
            st = _bracket(residual, jacobian, beta, p, n, g, blocks, offsets, ws, rec,
                          rec_x, rec_beta, cross, info, r0, xdot, k, xdn, tol, newton_tol,
                          flange)
            if st != OK:
                return st
            if first and mn > 0:
                return DONE
        # the margin's curvature over this step: from the change of its derivative and
        # from the secant against each end's tangent (a kink where modes change shows)
        c = max(abs(dn - d) / w, 2 * abs(mn - m - d * w) / w ** 2,
                2 * abs(m - mn + dn * w) / w ** 2)
        top = c
        for i in range(RATE_MEMORY - 1):
            curv[i] = curv[i + 1]
            top = max(top, curv[i])
        curv[RATE_MEMORY - 1] = c
        h = min(_next_step(mn, dn, 2.0 * top), _continuation_step(w, xn, pred))
        v, m, d, r0 = vn, mn, dn, k
        _copy(x, xn)
        _copy(xdot, xdn)
    return DONE


@_on_first_call(types.int64(I8V, F8V, types.int64, types.float64, F8V, I8V, I8V, F8V,
                            I8V))
def margins(kern, P, n, g, speeds, blocks, offsets, out, flange):
    """The margin (largest real part of the eigenvalues) at each of ``speeds`` (km/h,
    ascending), each equilibrium continued from the one before (a cold start at the
    first): a dense scan at compiled speed, the reference the tests compare the search
    with. Returns how many speeds were analysed before the first without an
    equilibrium (or a non-finite kernel)."""
    residual, jacobian = _residual(kern), _jacobian(kern)
    N = 2 * n
    nbk = offsets.size - 1
    J = np.empty((N, N))
    f = np.empty(N)
    p = np.empty(P.size)
    _copy(p, P)
    x = np.zeros(N)
    for i in range(speeds.size):
        p[-1] = speeds[i] * KMH
        out_, _, _ = _newton(residual, jacobian, x, p, n, g, np.int64(40 if i == 0 else 10),
                             f, J, flange)
        if out_ != CONVERGED:
            return i
        jacobian(x, p, J)
        best = -np.inf
        for b in range(nbk):
            idx = blocks[offsets[b]:offsets[b + 1]]
            nb = idx.size
            wr = np.empty(nb)
            wi = np.empty(nb)
            if not _block_eigvals(J, idx, wr, wi):
                return i
            for j in range(nb):
                best = max(best, wr[j])
        out[i] = best
    return speeds.size
