"""Time domain (``python -m railhunt.simulate``) beside scipy's LSODA on the same problem."""

from __future__ import annotations

import inspect
import statistics
import time

import numpy as np
from numba import njit, types

from generated import dof20_nonlinear
from railhunt.compiled import F8V

_NAMES = dof20_nonlinear.PARAM_NAMES
_KR, _DELTA, _MW = (_NAMES.index(n) for n in ("Kr", "delta", "mw"))
_N = dof20_nonlinear.N_STATES // 2
_LATERAL = np.array([i for i, s in enumerate(dof20_nonlinear.STATE_NAMES[:_N])
                     if s.startswith("y_w")], dtype=np.int64)


@njit(types.void(F8V, F8V, F8V), cache=True)
def flange20(x, p, out):
    """A stand-in for the flange kernels where this build has none: the tread residual
    plus the dead-band lateral spring of docs/model.md on each wheelset (the integrator
    sees the same kink at the same surfaces)."""
    dof20_nonlinear.residual(x, p, out)
    d = p[_DELTA]
    for i in _LATERAL:
        if x[i] > d:
            out[_N + i] -= p[_KR] * (x[i] - d) / p[_MW]
        elif x[i] < -d:
            out[_N + i] -= p[_KR] * (x[i] + d) / p[_MW]


def _lsoda(k, p, x0, duration, samples, rtol, atol, stand_in=False):
    from scipy.integrate import solve_ivp
    n = k.n_states
    f, J = np.empty(n), np.empty((n, n))

    def fun(t, x):
        k.residual(np.ascontiguousarray(x), p, f)
        return f.copy()

    def jac(t, x):
        k.jacobian(np.ascontiguousarray(x), p, J)
        if stand_in:  # the flange spring's (piecewise) derivative
            for i in _LATERAL:
                if abs(x[i]) > p[_DELTA]:
                    J[_N + i, i] -= p[_KR] / p[_MW]
        return J.copy()

    return solve_ivp(fun, (0.0, duration), x0, method="LSODA", jac=jac, rtol=rtol,
                     atol=atol, t_eval=samples)


def bench_simulate(rep, quick: bool) -> None:
    """20-DOF nonlinear on the Appendix curve, 10 simulated seconds, rtol 1e-6, atol
    1e-9, warm, one thread, beside LSODA (exact Jacobian, the same kernels and
    tolerances) alternately: tread contact at 340 km/h (below Vcr, lightly damped) from
    y_w11 = 3 mm; flange contact at 380 km/h (hunting on the flanges) from 8 mm, with the
    flange kernels where ``kernels.load`` has them, else with :func:`flange20`."""
    print("time domain, 20-DOF nonlinear, 10 simulated seconds, warm")
    import dataclasses

    from railhunt import kernels
    from railhunt.params import KMH, Parameters
    from railhunt.timedomain import DEFAULT_ATOL, DEFAULT_RTOL, simulate
    params = Parameters()
    tread = kernels.load(20, "nonlinear")
    if "contact" in inspect.signature(kernels.load).parameters:
        flange, stand_in = kernels.load(20, "nonlinear", contact="flange"), False
    else:
        flange, stand_in = dataclasses.replace(tread, residual=flange20), True
    duration = 10.0
    reps = 1 if quick else 7
    cases = (("tread", tread, 340.0, 3e-3, False), ("flange", flange, 380.0, 8e-3, stand_in))
    for contact, k, speed, size, proxy in cases:
        disturb = {"y_w11": size}
        s = simulate(k, params, speed, duration, disturb)  # warm
        p = params.vector(speed * KMH)
        lsoda_s = 1.0 if quick else duration  # LSODA's time in quick runs: 1 s simulated
        ref = _lsoda(k, p, s.x0, lsoda_s, s.t[s.t <= lsoda_s], DEFAULT_RTOL, DEFAULT_ATOL,
                     proxy)
        ours = s.x[s.t <= lsoda_s]
        diff = float(np.abs(ref.y.T[:, :8] - ours[:, :8]).max())  # the wheelsets
        assert ref.success and diff < 1e-4, diff
        t_ours, t_lsoda = [], []
        for _ in range(reps):
            t = time.perf_counter()
            s = simulate(k, params, speed, duration, disturb, start=s.start)
            t_ours.append(time.perf_counter() - t)
            t = time.perf_counter()
            _lsoda(k, p, s.x0, lsoda_s, s.t[s.t <= lsoda_s], DEFAULT_RTOL, DEFAULT_ATOL, proxy)
            t_lsoda.append(time.perf_counter() - t)
        wall, wall_l = statistics.median(t_ours), statistics.median(t_lsoda)
        st = s.run.stats
        what = (" (stand-in: tread kernels + dead-band spring; no flange kernels in this "
                "build)" if proxy else "")
        rep.add(f"simulate_{contact}_10s_wall_s", wall, "s",
                f"{speed:g} km/h, {st['steps']} steps, {st['stability_limited_steps']} "
                f"limited by stability, {st['rejected']} rejected, {st['events']} "
                f"clearance events{what} (target <= 0.2)")
        rep.add(f"simulate_{contact}_sim_s_per_s", duration / wall, "sim s/s", "railhunt")
        rep.add(f"simulate_{contact}_lsoda_sim_s_per_s", lsoda_s / wall_l, "sim s/s",
                f"scipy solve_ivp LSODA, exact Jacobian, {lsoda_s:g} s simulated; "
                f"wheelsets agree to {diff:.1e} m")
        rep.add(f"simulate_{contact}_speedup_over_lsoda",
                (duration / wall) / (lsoda_s / wall_l), "x")
