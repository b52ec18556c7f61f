"""Polach's creep law beside the paper's heuristic one, on the same model in the same run:
the critical-speed search (target: polach at most 1.3 times the heuristic search) and the
cold compile of the kernels (target: no more than the heuristic model's)."""

from __future__ import annotations

import statistics
import time

from benchmarks.common import numba_cache, run_python

#: the kernels a critical-speed search compiles (residual, Jacobian, beta), then the
#: forms of its Hopf points (B, C)
_KERNELS = ("from railhunt.model import kernels; import numpy as np; k = kernels.load({dof}, "
            "'{creep}'); n = k.n_states; x = np.zeros(n); p = np.ones(len(k.param_names)); "
            "k.residual(x, p, np.zeros(n)); k.jacobian(x, p, np.zeros((n, n))); "
            "k.beta(x, p, np.zeros(len(k.creep_names)))")
_FORMS = "; k.B(x, p, x, x, np.zeros(n)); k.C(x, p, x, x, x, np.zeros(n))"


def bench_polach(rep, quick: bool) -> None:
    print("Polach's creep law beside the heuristic law: critical-speed search and cold "
          "compile, same model, same run")
    from railhunt.linear.search import critical_speed
    from railhunt.model.params import Parameters
    dof = 6 if quick else 20
    params = Parameters()
    results = {c: critical_speed(dof, c, params) for c in ("nonlinear", "polach")}  # warm
    samples = {c: [] for c in results}
    for _ in range(3 if quick else 9):  # alternating, so a noisy machine slows both alike
        for creep in results:
            t = time.perf_counter()
            results[creep] = critical_speed(dof, creep, params)
            samples[creep].append(time.perf_counter() - t)
    ms = {c: statistics.median(s) * 1e3 for c, s in samples.items()}
    for creep, label in (("nonlinear", "heuristic"), ("polach", "polach")):
        r = results[creep]
        rep.add(f"critical_{label}_dof{dof}_ms", ms[creep], "ms",
                f"Vcr {r.vcr_kmh or float('nan'):.2f} km/h, {r.evaluations} eigen-analyses, "
                "with the Hopf points' l1")
    rep.add(f"critical_polach_over_heuristic_dof{dof}", ms["polach"] / ms["nonlinear"], "x",
            "target <= 1.3")
    base = run_python("import numba, numpy, railhunt.model.kernels")
    for what, extra in (("search", ""),) + (() if quick else (("forms", _FORMS),)):
        cold = {}
        for creep in ("nonlinear", "polach"):
            with numba_cache(quick) as env:
                cold[creep] = run_python(_KERNELS.format(dof=dof, creep=creep) + extra,
                                         env) - base
        kernels = "residual, jacobian, beta" + (", B, C" if extra else "")
        rep.add(f"compile_cold_{what}_dof{dof}_heuristic_s", cold["nonlinear"], "s", kernels)
        rep.add(f"compile_cold_{what}_dof{dof}_polach_s", cold["polach"], "s", kernels)
        rep.add(f"compile_cold_{what}_dof{dof}_polach_over_heuristic",
                cold["polach"] / cold["nonlinear"], "x", "target <= 1")
