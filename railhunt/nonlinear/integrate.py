"""The time-domain integrator: Dormand-Prince 5(4), compiled, with switching surfaces.

``x' = f(x, p(t))`` with a generated ``residual(x, p, out)`` (or any njit function of
that signature), the speed ``p[-1]`` moving as ``V(t) = V0 + rate (t - t0)``.

The method (Dormand and Prince 1980; Hairer, Norsett and Wanner, *Solving ODEs I*,
II.4-II.6): the explicit embedded pair 5(4) with the first-same-as-last stage (six
evaluations of ``f`` a step), local extrapolation (the 5th-order solution is kept), the
4th-order continuous extension (scipy's ``RK45`` coefficients, taken from scipy so they
cannot be mistyped), Hairer's PI step-size controller (``beta = 0.04``) and his starting
step. Error norm: the root mean square over the states of ``err_i / (atol_i + rtol
max(|x_i|, |x_i,new|))``; a step is accepted when it is at most 1.

**Why explicit** (measured; docs/nonlinear.md has the numbers): the largest ``|lambda|`` of the
Jacobian of the 20-DOF nonlinear model is 1143 1/s (a real eigenvalue, the same at every
speed from 50 to 400 km/h on curve and tangent; 1207 at 10 km/h); the flange spring
``Kr = 1.617e7 N/m`` on every wheelset leaves it unchanged and adds oscillations of up
to 123 rad/s, which have to be resolved anyway. Dormand-Prince is stable to
``h |lambda| = 3.3`` on the negative real axis, so the step is at most 2.9 ms: about
3500 steps in 10 s, 30-75 % of them limited by stability below Vcr at rtol 1e-6 and
none when hunting on the flanges, at 0.4 us per evaluation of ``f``. A Rosenbrock step
would lengthen only the stability-limited steps, for the Jacobian (40 x 40) and an LU
decomposition every step.

**Switching surfaces** ``x[i] = c`` (the flange contact boundaries ``y_wij = +-delta``)
are where ``f`` has a kink. No step crosses one: after an accepted step the surfaces are
checked at the end and at three interior points of the continuous extension; where one
was crossed (by more than its tolerance ``event_tol = 1e-3 (atol_i + rtol |c|)``), the
crossing is found on the extension by bisection, the step is discarded and redone from
its start with the length that ends on the surface, until the step ends within
``event_tol`` of it (at most 8 times). So every step is computed on one side of every
surface, and the method keeps its order through the kinks (tested on a kinked
oscillator with an exact solution). The surfaces' crossings are recorded (time, number).

**Stops:** the state not finite, or ``|x[i]| > limit`` for a watched index (a wheelset
beyond ten times the flange clearance): the time and the state where it happened are
returned with what was sampled up to there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, types
from scipy.integrate import RK45

from railhunt.model.compiled import F8M, F8V, RESIDUAL, _on_first_call

I8V = types.int64[::1]

# the Dormand-Prince tableau and continuous extension (scipy.integrate.RK45)
_C = np.ascontiguousarray(RK45.C, dtype=np.float64)
_A = np.ascontiguousarray(RK45.A, dtype=np.float64)
_B = np.ascontiguousarray(RK45.B, dtype=np.float64)
_E = np.ascontiguousarray(RK45.E, dtype=np.float64)
_P = np.ascontiguousarray(RK45.P, dtype=np.float64)

#: the method's name in outputs
METHOD = "Dormand-Prince 5(4), 4th-order dense output, PI step control, surfaces located"

FINISHED, NOT_FINITE, BEYOND_LIMIT, STEP_TOO_SMALL, MAX_STEPS = 0, 1, 2, 3, 4
STATUS = {FINISHED: "finished", NOT_FINITE: "state not finite",
          BEYOND_LIMIT: "beyond the limit", STEP_TOO_SMALL: "step size too small",
          MAX_STEPS: "too many steps"}
#: surfaces are checked at these fractions of an accepted step (the end last)
_CHECKS = np.array([0.25, 0.5, 0.75, 1.0])
#: an event's tolerance, as a fraction of the error tolerance of its coordinate
EVENT_FRACTION = 1e-3
_MAX_LANDINGS = 8
# Hairer's controller
_SAFE, _FAC_MIN, _FAC_MAX, _BETA = 0.9, 0.2, 10.0, 0.04
#: h |lambda| estimate above which a step is counted as limited by stability
_STIFF_HL = 3.25

# counts[] written by the compiled loop
C_ACCEPTED, C_REJECTED, C_EVALS, C_EVENTS, C_SAMPLES, C_STIFF, C_UNLANDED = range(7)
N_COUNTS = 7


@njit(cache=True)
def _dense(K, x_old, h, theta, i):
    """Component ``i`` of the continuous extension at ``t + theta h``."""
    s = 0.0
    for j in range(7):
        q = 0.0
        tp = theta
        for m in range(4):
            q += _P[j, m] * tp
            tp *= theta
        s += K[j, i] * q
    return x_old[i] + h * s


@njit(cache=True)
def _dense_all(K, x_old, h, theta, out):
    n = x_old.size
    w = np.zeros(7)
    for j in range(7):
        tp = theta
        for m in range(4):
            w[j] += _P[j, m] * tp
            tp *= theta
    for i in range(n):
        s = 0.0
        for j in range(7):
            s += K[j, i] * w[j]
        out[i] = x_old[i] + h * s


@njit(cache=True)
def _set_speed(pp, v0, rate, t0, t):
    pp[pp.size - 1] = v0 + rate * (t - t0)


@njit(cache=True)
def _step(residual, x, t, h, pp, v0, rate, t0, K, xs, x_new):
    """One Dormand-Prince step from (t, x) with K[0] = f(t, x) given; fills K[1:7], the
    5th-order solution ``x_new`` and returns nothing (the error is taken from K)."""
    n = x.size
    for s in range(1, 6):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += _A[s, j] * K[j, i]
            xs[i] = x[i] + h * acc
        _set_speed(pp, v0, rate, t0, t + _C[s] * h)
        residual(xs, pp, K[s])
    for i in range(n):
        acc = 0.0
        for j in range(6):
            acc += _B[j] * K[j, i]
        x_new[i] = x[i] + h * acc
    _set_speed(pp, v0, rate, t0, t + h)
    residual(x_new, pp, K[6])


@njit(cache=True)
def _error_norm(K, x, x_new, h, atol, rtol):
    n = x.size
    acc = 0.0
    for i in range(n):
        e = 0.0
        for j in range(7):
            e += _E[j] * K[j, i]
        sc = atol[i] + rtol * max(abs(x[i]), abs(x_new[i]))
        r = h * e / sc
        acc += r * r
    return math.sqrt(acc / n)


@njit(cache=True)
def _initial_step(residual, x, f0, t, pp, v0, rate, t0, atol, rtol, direction_span, h_max):
    """Hairer's starting step (Solving ODEs I, II.4)."""
    n = x.size
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol[i] + rtol * abs(x[i])
        d0 += (x[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, direction_span, h_max)
    x1 = x + h0 * f0
    f1 = np.empty(n)
    _set_speed(pp, v0, rate, t0, t + h0)
    residual(x1, pp, f1)
    d2 = 0.0
    for i in range(n):
        sc = atol[i] + rtol * abs(x[i])
        d2 += ((f1[i] - f0[i]) / sc) ** 2
    d2 = math.sqrt(d2 / n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100.0 * h0, h1, direction_span, h_max)


@njit(cache=True)
def _first_crossing(K, x_old, h, surf_index, surf_level, surf_sign, surf_tol):
    """The earliest fraction theta of the step at which a surface is crossed by more
    than its tolerance, located on the continuous extension, and that surface; (2.0,
    -1) if none is."""
    best_theta = 2.0
    best = -1
    for j in range(surf_index.size):
        i = surf_index[j]
        sg = surf_sign[j]
        prev_theta = 0.0
        prev_val = (x_old[i] - surf_level[j]) * sg
        for c in range(_CHECKS.size):
            th = _CHECKS[c]
            if th >= best_theta:
                break
            val = (_dense(K, x_old, h, th, i) - surf_level[j]) * sg
            if val < -surf_tol[j]:
                # bisection for the crossing between prev_theta and th, on g * sign
                # (on g * sign + tol where the start was already on the surface)
                shift = 0.0 if prev_val > 0.0 else surf_tol[j]
                a, b = prev_theta, th
                for _ in range(60):
                    mid = 0.5 * (a + b)
                    if (_dense(K, x_old, h, mid, i) - surf_level[j]) * sg + shift > 0.0:
                        a = mid
                    else:
                        b = mid
                    if b - a <= 1e-15:
                        break
                if b < best_theta:
                    best_theta = b
                    best = j
                break
            prev_theta = th
            prev_val = val
    return best_theta, best


@njit(cache=True)
def _surface_signs(x, f, surf_index, surf_level, surf_tol, surf_sign):
    """Which side of each surface the state is on; on a surface (within its tolerance),
    the side it is moving to."""
    for j in range(surf_index.size):
        i = surf_index[j]
        g = x[i] - surf_level[j]
        if abs(g) <= surf_tol[j]:
            surf_sign[j] = 1.0 if f[i] > 0.0 else (-1.0 if f[i] < 0.0 else
                                                   (1.0 if g >= 0.0 else -1.0))
        else:
            surf_sign[j] = 1.0 if g > 0.0 else -1.0


@njit(cache=True)
def next_step(err, h, facold, expo):
    """The step after an accepted one: Hairer's PI controller."""
    fac = err ** expo / facold ** _BETA
    fac = max(1.0 / _FAC_MAX, min(1.0 / _FAC_MIN, fac / _SAFE))
    return h / fac


@njit(cache=True)
def rejected_step(err, h, expo):
    """The step that redoes a step rejected by the error test."""
    return h / min(1.0 / _FAC_MIN, err ** expo / _SAFE)


@njit(cache=True)
def landing(K, x_old, h, err, h_next, h_min, h_ok, landings, landed, surf_index,
            surf_level, surf_sign, surf_tol):
    """Whether the step crossed a surface and is to be redone to end on it: (redo, the
    step, the largest step an error-accepted try of this step proposed, the tries so
    far, the surface landed on or -1)."""
    theta, j = _first_crossing(K, x_old, h, surf_index, surf_level, surf_sign, surf_tol)
    if j < 0:
        return False, h, h_ok, landings, landed
    if err <= 1.0:
        h_ok = max(h_ok, h_next)
    return True, max(theta * h, h_min), h_ok, landings + 1, j


@_on_first_call(types.int64(RESIDUAL, F8V, F8V, types.float64, types.float64, types.float64,
                            F8V, F8M, F8V, types.float64, types.float64, types.float64, I8V,
                            F8V, I8V, types.float64, F8M, I8V, F8V, types.int64))
def dopri5(residual, x, p, t0, t_end, rate, samples, out, atol, rtol, h_fixed, h_max,
           surf_index, surf_level, limit_index, limit, events, counts, work, max_steps):
    """Integrate ``x' = residual(x, p(t))`` from ``t0`` to ``t_end``.

    Args:
        residual: ``f(x, p, out)``.
        x: the state at ``t0``; overwritten with the state where the run ended.
        p: the parameters at ``t0``; the speed ``p[-1]`` moves as ``p[-1] + rate (t - t0)``
            (p itself is not changed).
        samples: increasing output times in [t0, t_end]; ``out[k]`` gets the state at
            ``samples[k]`` (rows past ``counts[C_SAMPLES]`` untouched).
        atol, rtol: error tolerances (atol per state).
        h_fixed: a fixed step (no error control) where > 0, for convergence studies.
        h_max: the largest step (inf for none).
        surf_index, surf_level: the switching surfaces ``x[surf_index[j]] =
            surf_level[j]``.
        limit_index, limit: stop where ``|x[i]| > limit`` for an ``i`` in limit_index.
        events: (time, surface) of each surface reached, up to its number of rows.
        counts: out, see ``C_*``.
        work: in ``work[0]``, the first step (0: chosen); out, ``work[0]`` the next step
            proposed, ``work[1]`` the time reached.
        max_steps: stop after this many accepted steps.

    Returns:
        the status: FINISHED, NOT_FINITE, BEYOND_LIMIT, STEP_TOO_SMALL or MAX_STEPS.
    """
    n = x.size
    pp = p.copy()
    v0 = p[p.size - 1]
    K = np.empty((7, n))
    xs = np.empty(n)
    x_new = np.empty(n)
    n_surf = surf_index.size
    surf_tol = np.empty(n_surf)
    surf_sign = np.empty(n_surf)
    for j in range(n_surf):
        surf_tol[j] = EVENT_FRACTION * (atol[surf_index[j]] + rtol * abs(surf_level[j]))
    for c in range(N_COUNTS):
        counts[c] = 0
    t = t0
    _set_speed(pp, v0, rate, t0, t)
    residual(x, pp, K[0])
    counts[C_EVALS] += 1
    k_sample = 0
    while k_sample < samples.size and samples[k_sample] <= t0:
        out[k_sample, :] = x
        k_sample += 1
    counts[C_SAMPLES] = k_sample
    work[1] = t
    for i in range(n):
        if not math.isfinite(x[i]) or not math.isfinite(K[0, i]):
            return NOT_FINITE
    if h_fixed > 0.0:
        h = h_fixed
    elif work[0] > 0.0:
        h = work[0]
    else:
        h = _initial_step(residual, x, K[0], t, pp, v0, rate, t0, atol, rtol, t_end - t0,
                          h_max)
        counts[C_EVALS] += 1
    _surface_signs(x, K[0], surf_index, surf_level, surf_tol, surf_sign)
    facold = 1e-4
    expo = 0.2 - _BETA * 0.75
    last_nonfinite = False
    landings = 0       # re-done steps of this step, shortened to land on a surface
    landed = -1        # the surface the step was shortened to, if any
    h_ok = 0.0         # the largest step proposed by an error-accepted step of this round
    while t < t_end:
        if counts[C_ACCEPTED] >= max_steps:
            work[0] = h
            return MAX_STEPS
        h_min = 16.0 * 2.2e-16 * max(abs(t), 1.0)
        if h < h_min:
            work[0] = h
            return NOT_FINITE if last_nonfinite else STEP_TOO_SMALL
        h = min(h, h_max)
        last_step = False
        if t + h >= t_end or (t_end - (t + h)) < h_min:
            h = t_end - t
            last_step = True
        _step(residual, x, t, h, pp, v0, rate, t0, K, xs, x_new)
        counts[C_EVALS] += 6
        if h_fixed > 0.0:
            err = 0.0
            for i in range(n):
                if not math.isfinite(x_new[i]):
                    err = math.inf
        else:
            err = _error_norm(K, x, x_new, h, atol, rtol)
        if not math.isfinite(err):
            last_nonfinite = True
            counts[C_REJECTED] += 1
            if h_fixed > 0.0:
                work[0] = h
                return NOT_FINITE
            h *= 0.2
            continue
        last_nonfinite = False
        if h_fixed > 0.0:
            h_next = h_fixed
        else:
            h_next = next_step(err, h, facold, expo)
        # no step across a switching surface: a step that crossed one (accepted by the
        # error test or not: a kink inflates the error) is redone to end on it
        if n_surf > 0 and landings < _MAX_LANDINGS:
            redo, h, h_ok, landings, landed = landing(K, x, h, err, h_next, h_min, h_ok,
                                                      landings, landed, surf_index,
                                                      surf_level, surf_sign, surf_tol)
            if redo:
                continue
        elif n_surf > 0:
            theta, j = _first_crossing(K, x, h, surf_index, surf_level, surf_sign, surf_tol)
            if j >= 0 and err <= 1.0:
                counts[C_UNLANDED] += 1
        if err > 1.0:
            counts[C_REJECTED] += 1
            h = rejected_step(err, h, expo)
            continue
        if landed >= 0:
            last_step = False
            h_next = max(h_next, h_ok)
        # accept
        counts[C_ACCEPTED] += 1
        if h_fixed <= 0.0:
            facold = max(err, 1e-4)
        # stability-limited steps (Hairer's stiffness indicator, on stages 6 and 7)
        num = 0.0
        den = 0.0
        for i in range(n):
            num += (K[6, i] - K[5, i]) ** 2
            den += (x_new[i] - xs[i]) ** 2
        if den > 0.0 and h * math.sqrt(num / den) > _STIFF_HL:
            counts[C_STIFF] += 1
        t_new = t_end if last_step else t + h
        while k_sample < samples.size and samples[k_sample] <= t_new:
            s = samples[k_sample]
            if s >= t_new:
                out[k_sample, :] = x_new
            else:
                _dense_all(K, x, h, (s - t) / h, out[k_sample])
            k_sample += 1
        counts[C_SAMPLES] = k_sample
        if landed >= 0:
            i = surf_index[landed]
            if abs(x_new[i] - surf_level[landed]) <= surf_tol[landed]:
                ne = counts[C_EVENTS]
                if ne < events.shape[0]:
                    events[ne, 0] = t_new
                    events[ne, 1] = landed
                counts[C_EVENTS] = ne + 1
        landings = 0
        landed = -1
        h_ok = 0.0
        x[:] = x_new
        K[0, :] = K[6]
        t = t_new
        work[1] = t
        h = h_next
        work[0] = h
        for i in range(n):
            if not math.isfinite(x[i]):
                return NOT_FINITE
        for m in range(limit_index.size):
            if abs(x[limit_index[m]]) > limit:
                return BEYOND_LIMIT
        _surface_signs(x, K[0], surf_index, surf_level, surf_tol, surf_sign)
    return FINISHED


@dataclass
class Run:
    """The outcome of :func:`integrate`.

    Attributes:
        t: the sample times reached (s).
        x: the states there, one row per time.
        status: ``FINISHED`` or the reason it stopped (:data:`STATUS`).
        t_end: the time reached.
        x_end: the state there (where a run blew up: the state that did).
        events: (time, surface) of each switching surface reached.
        stats: steps accepted and rejected, evaluations of f, events, steps limited by
            stability, landings not converged.
        h_next: the step the controller proposes next (to continue a run).
    """

    t: np.ndarray
    x: np.ndarray
    status: int
    t_end: float
    x_end: np.ndarray
    events: np.ndarray
    stats: dict
    h_next: float

    @property
    def finished(self) -> bool:
        return self.status == FINISHED

    @property
    def message(self) -> str:
        return STATUS[self.status]


def integrate(residual, x0, p, t_span, samples, rtol=1e-6, atol=1e-9, rate=0.0,
              surfaces=(), limit_index=(), limit=math.inf, h_fixed=0.0, h_max=math.inf,
              h0=0.0, max_steps=50_000_000, max_events=100_000) -> Run:
    """Integrate from ``x0`` at ``t_span[0]`` to ``t_span[1]`` (see :func:`dopri5`).

    Args:
        residual: a generated ``residual`` (``Kernels.residual``) or any njit function
            ``f(x, p, out)`` compiled for float64 C-contiguous vectors.
        x0: the initial state.
        p: the kernel parameter vector at ``t_span[0]`` (speed last, m/s).
        t_span: (t0, t_end), s.
        samples: output times (s), increasing, within t_span.
        rtol, atol: tolerances (atol a scalar or one per state, in the states' units).
        rate: dV/dt (m/s^2): the speed is ``p[-1] + rate (t - t0)``.
        surfaces: pairs (state index, level) of switching surfaces.
        limit_index, limit: stop where ``|x[i]| > limit``.
        h_fixed: fixed step (s), no error control, where > 0.
        h_max: the largest step (s).
        h0: the first step (0: chosen by the integrator).
        max_steps, max_events: bounds on accepted steps and events recorded.

    Returns:
        :class:`Run`.
    """
    x = np.array(x0, dtype=np.float64, copy=True).ravel()
    n = x.size
    p = np.ascontiguousarray(p, dtype=np.float64)
    t0, t_end = float(t_span[0]), float(t_span[1])
    samples = np.ascontiguousarray(samples, dtype=np.float64)
    if samples.size and (np.any(np.diff(samples) < 0) or samples[0] < t0
                         or samples[-1] > t_end):
        raise ValueError("samples must be increasing and within t_span")
    if not t_end > t0:
        raise ValueError("t_span must increase")
    atol_v = np.array(np.broadcast_to(np.asarray(atol, dtype=np.float64), (n,)))  # writable
    surfaces = list(surfaces)
    s_index = np.array([int(i) for i, _ in surfaces], dtype=np.int64)
    s_level = np.array([float(c) for _, c in surfaces], dtype=np.float64)
    l_index = np.ascontiguousarray(np.asarray(limit_index, dtype=np.int64).ravel())
    out = np.full((samples.size, n), np.nan)
    events = np.zeros((max_events, 2))
    counts = np.zeros(N_COUNTS, dtype=np.int64)
    work = np.array([float(h0), t0])
    status = dopri5(residual, x, p, t0, t_end, float(rate), samples, out, atol_v, float(rtol),
                    float(h_fixed), float(h_max), s_index, s_level, l_index, float(limit),
                    events, counts, work, int(max_steps))
    m = int(counts[C_SAMPLES])
    ne = min(int(counts[C_EVENTS]), max_events)
    stats = {"steps": int(counts[C_ACCEPTED]), "rejected": int(counts[C_REJECTED]),
             "evaluations": int(counts[C_EVALS]), "events": int(counts[C_EVENTS]),
             "stability_limited_steps": int(counts[C_STIFF]),
             "landings_not_converged": int(counts[C_UNLANDED])}
    return Run(samples[:m].copy(), out[:m], int(status), float(work[1]), x,
               events[:ne].copy(), stats, float(work[0]))


def sample_times(t0: float, t_end: float, dt: float) -> np.ndarray:
    """``t0, t0 + dt, ...`` up to ``t_end`` (included when it falls on the grid, to
    round-off, and always as the last sample)."""
    count = int(math.floor((t_end - t0) / dt * (1 + 1e-12)))
    times = t0 + dt * np.arange(count + 1)
    if t_end - times[-1] > 1e-9 * dt:
        times = np.append(times, t_end)
    times[-1] = min(times[-1], t_end)
    return times
