"""The vehicle on wheel and rail profiles beside the paper's conical contact, on the same
model in the same run: the critical-speed search (target: profile at most 1.5 times the
tread search), the table's build (geometry, smoothing, spline fit), the cold compile of
a profile law's kernels beside the tread law's (the table's evaluator is one compiled
function shared by every model), and the 20-DOF profile bifurcation diagram, warm
(target at most 120 s)."""

from __future__ import annotations

import statistics
import time

from benchmarks.common import numba_cache, run_python

#: a search's kernels (residual, Jacobian, beta) and the Hopf forms (B, C) of one law
_KERNELS = (
    "from railhunt.model import kernels; from railhunt.model.params import Parameters; "
    "from railhunt.wheelrail.vehicle import ProfileContact; import numpy as np; "
    "k = kernels.load({dof}, 'nonlinear', contact='{contact}'); n = k.n_states; "
    "x = np.zeros(n); p = Parameters(profile=ProfileContact()).vector(50.0); "
    "k.residual(x, p, np.zeros(n)); k.jacobian(x, p, np.zeros((n, n))); "
    "k.beta(x, p, np.zeros(len(k.creep_names))); "
    "k.B(x, p, x, x, np.zeros(n)); k.C(x, p, x, x, x, np.zeros(n))")


def bench_profile(rep, quick: bool) -> None:
    print("profile contact (S1002 on 60E1) beside the tread contact: critical-speed search, "
          "table, cold compile, bifurcation diagram")
    from railhunt.linear.search import critical_speed
    from railhunt.model.params import Parameters
    from railhunt.nonlinear import diagram
    from railhunt.wheelrail import vehicle
    dof = 6 if quick else 20
    spec = vehicle.ProfileContact()
    t = time.perf_counter()
    vehicle._CACHE.clear()
    from railhunt.wheelrail import geometry
    geometry._CACHE.clear()
    Parameters(profile=spec).contact_table()
    rep.add("profile_table_s", time.perf_counter() - t, "s",
            "geometry on +-12 mm every 0.01 mm, smoothing, quintic spline (in the process)")
    # the profile law on the conical table of (35) finds the tread law's answer: the same
    # search, so their ratio is the profile law's own cost
    cases = {"tread": Parameters(), "profile": Parameters(profile=spec),
             "conical_table": Parameters(profile=vehicle.ProfileContact(conical=True))}
    law = {"tread": "tread", "profile": "profile", "conical_table": "profile"}
    results = {c: critical_speed(dof, "nonlinear", p, contact=law[c]) for c, p in cases.items()}
    samples = {c: [] for c in cases}
    for _ in range(3 if quick else 9):  # alternating, so a noisy machine slows both alike
        for case, params in cases.items():
            t = time.perf_counter()
            results[case] = critical_speed(dof, "nonlinear", params, contact=law[case])
            samples[case].append(time.perf_counter() - t)
    ms = {c: statistics.median(s) * 1e3 for c, s in samples.items()}
    for contact, r in results.items():
        rep.add(f"critical_{contact}_dof{dof}_ms", ms[contact], "ms",
                f"Vcr {r.vcr_kmh or float('nan'):.2f} km/h, {r.evaluations} eigen-analyses")
    rep.add(f"critical_conical_table_over_tread_dof{dof}", ms["conical_table"] / ms["tread"],
            "x", "target <= 1.5: the profile law on the table of (35), the same answer "
            f"({results['conical_table'].vcr_kmh:.2f} km/h) and search as tread")
    rep.add(f"critical_profile_over_tread_dof{dof}", ms["profile"] / ms["tread"], "x",
            "S1002/60E1 (the searches find different answers: "
            f"{_crossings(results['profile'])} and {_crossings(results['tread'])} crossings "
            "refined)")
    per = {c: ms[c] / max(results[c].evaluations, 1) for c in ("profile", "tread")}
    rep.add(f"critical_profile_over_tread_dof{dof}_per_analysis", per["profile"] / per["tread"],
            "x", f"per eigen-analysis: {per['profile']:.3f} against {per['tread']:.3f} ms")
    base = run_python("import numba, numpy, railhunt.model.kernels, railhunt.wheelrail.vehicle")
    cold = {}
    for contact in ("tread", "profile"):
        with numba_cache(quick) as env:
            cold[contact] = run_python(_KERNELS.format(dof=dof, contact=contact), env) - base
        rep.add(f"compile_cold_dof{dof}_{contact}_s", cold[contact], "s",
                "residual, jacobian, beta, B, C of one law (and the table for both)")
    rep.add(f"compile_cold_dof{dof}_profile_over_tread", cold["profile"] / cold["tread"], "x",
            "one model's kernels and the shared table evaluator")
    if quick:
        return
    speed_range = (10.0, 700.0)
    diagram.compute(dof, "nonlinear", cases["profile"], speed_range, contact="profile")
    t = time.perf_counter()
    d = diagram.compute(dof, "nonlinear", cases["profile"], speed_range, contact="profile")
    wall = time.perf_counter() - t
    points = sum(len(b.points) for b in d.branches)
    rep.add(f"bifurcation_profile_dof{dof}_warm_s", wall, "s",
            f"{len(d.branches)} branches, {points} cycles (target <= 120)")


def _crossings(result) -> int:
    """The crossings a search refined: each interval's onset and end."""
    return sum((i.onset is not None) + (i.end is not None) for i in result.intervals)
