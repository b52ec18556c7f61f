"""The critical-speed search at the cost floor: the full search and
``--first`` against the paper's procedure (``fsolve`` + ``eigvals`` at 1 km/h steps on
the fastest alternative kernels), measured alternately in one run, with each one's cost
in eigen-analyses and in units of one eigenvalue computation of its Jacobian (40 x 40;
``--quick``: the 6-DOF model, 12 x 12)."""

from __future__ import annotations

import statistics
import time

import numpy as np


def bench_march(rep, alts, quick: bool) -> None:
    from benchmarks.common import bench_dof
    dof = bench_dof(quick)
    print(f"critical-speed search, full and --first ({dof}-DOF nonlinear, curve, 0.01 km/h)")
    from benchmarks.alternatives import baseline_critical_speed
    from benchmarks.common import alternating_us
    from railhunt.linear import search as critical
    from railhunt.linear.analysis import Workspace, equilibrium
    from railhunt.model import kernels
    from railhunt.model.params import KMH, Parameters

    params = Parameters()
    fast = min((a for a in alts if a.name != "lambdify"),
               key=lambda a: rep.value(f"jacobian_us_{a.name}"))
    full = critical.critical_speed(dof, "nonlinear", params)  # warm
    first = critical.critical_speed(dof, "nonlinear", params, first=True)
    assert first.vcr_kmh == full.vcr_kmh and first.onset.speed_kmh == full.onset.speed_kmh
    lo = round(full.vcr_kmh) - 23.0 if quick else 10.0
    reps = 3 if quick else 15
    t_full, t_first, t_base, t_march = [], [], [], []
    ws = Workspace(kernels.load(dof, "nonlinear"))
    n = ws.k.n_states
    base_v = None
    for _ in range(reps):  # alternately, so the load on the machine slows all alike
        t = time.perf_counter()
        critical.critical_speed(dof, "nonlinear", params)
        t_full.append(time.perf_counter() - t)
        t = time.perf_counter()
        critical.critical_speed(dof, "nonlinear", params, first=True)
        t_first.append(time.perf_counter() - t)
        t = time.perf_counter()
        critical._march(ws, params, 10.0, 700.0, False, True)
        t_march.append(time.perf_counter() - t)
        t = time.perf_counter()
        base_v, _ = baseline_critical_speed(fast, params, dof, lo=lo)
        t_base.append(time.perf_counter() - t)
    full_ms, first_ms, base_ms, march_ms = (statistics.median(s) * 1e3 for s in
                                            (t_full, t_first, t_base, t_march))
    assert base_v is not None and abs(base_v - full.vcr_kmh) <= 1.0, (base_v, full.vcr_kmh)
    p_cr = params.vector(full.vcr_kmh * KMH)
    ws.k.jacobian(equilibrium(ws, p_cr).x, p_cr, ws.J)
    eig_us = alternating_us({"eig": lambda: np.linalg.eigvals(ws.J)}, {"eig": 200},
                            repeats=3 if quick else 9)["eig"]
    rep.add("march_full_ms", full_ms, "ms",
            f"Vcr {full.vcr_kmh:.2f} km/h, every interval to 700 km/h, Hopf points, l1, "
            f"fold, flags (target <= 3)")
    rep.add("march_full_evaluations", full.evaluations, "eigen-analyses")
    rep.add("march_compiled_part_ms", march_ms, "ms",
            "of it the compiled march (one call); the rest is the Hopf refinement, l1, "
            "the fold and the flags' speeds in Python")
    rep.add("march_first_ms", first_ms, "ms", "--first: the critical speed only, Hopf point "
            "and l1 (target <= 1.5)")
    rep.add("march_first_evaluations", first.evaluations, "eigen-analyses")
    rep.add("march_baseline_ms", base_ms, "ms",
            f"Vcr {base_v} km/h to 1 km/h from {lo:g} km/h: fsolve + eigvals on {fast.name}")
    if not quick:
        rep.add("march_full_ratio", base_ms / full_ms, "x", "baseline over the full search "
                "(target >= 30)")
        rep.add("march_first_ratio", base_ms / first_ms, "x", "baseline over --first "
                "(target >= 60)")
    rep.add(f"march_eigvals_{n}x{n}_us", eig_us, "us", "one eigenvalue computation, same run")
    rep.add("march_full_in_eigvals", full_ms * 1e3 / eig_us, "eigvals",
            f"the full search's cost in {n} x {n} eigenvalue computations "
            f"({full.evaluations} analyses)")
    rep.add("march_first_in_eigvals", first_ms * 1e3 / eig_us, "eigvals",
            f"--first's cost in {n} x {n} eigenvalue computations ({first.evaluations} "
            f"analyses)")
