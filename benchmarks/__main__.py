"""``make bench``: railhunt beside the alternatives a user has, measured in one run.

    python -m benchmarks [--quick] [--out benchmarks/results.json]

Ratios, not absolute times, carry the claims: each ratio comes from one run with both
sides measured alternately, taking the median of repeats. ``--quick`` is the smoke
version CI runs: fewer repeats and smaller cases, the same checks that the
alternatives agree with railhunt's answers.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.bifurcation import bench_bifurcation
from benchmarks.common import (
    REPO,
    alternating_us,
    bench_dof,
    machine,
    numba_cache,
    python_output,
    run_python,
)
from benchmarks.contact import bench_contact
from benchmarks.distributed import bench_distributed
from benchmarks.figures_nonlinear import bench_figures_nonlinear
from benchmarks.flange_cycles import bench_flange_bifurcation
from benchmarks.guard import bench_guard
from benchmarks.hopf import bench_hopf
from benchmarks.march import bench_march
from benchmarks.modes import bench_modes
from benchmarks.polach import bench_polach
from benchmarks.profile import bench_profile
from benchmarks.scan import bench_scan
from benchmarks.simulate import bench_simulate
from benchmarks.sweep_interrupt import bench_sweep_interrupt

_LOAD = ("from railhunt.model import kernels; import numpy as np; k = kernels.load({dof}, '{creep}');"
         "n = k.n_states; x = np.zeros(n); p = np.ones(len(k.param_names)); "
         "k.residual(x, p, np.zeros(n)); k.jacobian(x, p, np.zeros((n, n)));"
         "k.beta(x, p, np.zeros(len(k.creep_names)))")


def _shown(value) -> str:
    return f"{value:.5g}" if isinstance(value, float) else str(value)


class Report:
    def __init__(self):
        self.metrics: list[dict] = []

    def add(self, name: str, value, unit: str, note: str = ""):
        self.metrics.append({"name": name, "value": value, "unit": unit, "note": note})
        print(f"  {name:<44} {_shown(value):>12} {unit:<10} {note}", flush=True)

    def value(self, name):
        return next(m["value"] for m in self.metrics if m["name"] == name)


def bench_generate(rep: Report, quick: bool) -> None:
    print("make generate")
    if quick:  # the full run is the derivation tests' (test_generated_is_up_to_date)
        t = run_python("from derivation.codegen import _lower_group; "
                       "_lower_group([('paper', 6, 'linear', None)], True)",
                       {"PYTHONHASHSEED": "0"})
        rep.add("generate_wall_s", t, "s", "--quick: derive and lower the 6-DOF linear "
                "module only (make bench: all of make generate, target <= 120)")
    else:
        _bench_generate_all(rep)
    man = json.loads((REPO / "generated" / "manifest.json").read_text())
    for name, entry in sorted(man["modules"].items()):
        ops = entry["operations"]
        rep.add(f"ops_{name}", ops["residual"] + ops["jacobian"], "operations",
                f"residual {ops['residual']}, jacobian {ops['jacobian']}")


def _bench_generate_all(rep: Report) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        t = run_python(f"from pathlib import Path; from derivation.codegen import generate;"
                       f"generate(Path({tmp!r}), log=lambda *a: None)", {"PYTHONHASHSEED": "0"})
        rep.add("generate_kernels_wall_s", t, "s", "24 modules (each with both contact laws), manifest and LaTeX")
        a = run_python(f"import sys; from derivation.__main__ import main;"
                       f"sys.exit(main(['audit', '--out', {tmp!r}]))", {"PYTHONHASHSEED": "0"})
        rep.add("generate_audit_wall_s", a, "s", "the audit, with its critical speed table")
        rep.add("generate_wall_s", t + a, "s", "all of make generate (target <= 120)")


def bench_compile(rep: Report, quick: bool) -> None:
    print("numba compile (empty cache) and load (warm cache), fresh processes, paper modules")
    from railhunt.model.kernels import CREEPS, DOFS
    models = [(6, "linear")] if quick else [(d, c) for d in DOFS for c in CREEPS]
    base = run_python("import numba, numpy, railhunt.model.kernels")
    with numba_cache(quick) as env:
        for dof, creep in models:
            code = _LOAD.format(dof=dof, creep=creep)
            cold = run_python(code, env) - base
            warm = run_python(code, env) - base
            rep.add(f"compile_cold_dof{dof}_{creep}_s", cold, "s")
            rep.add(f"load_warm_dof{dof}_{creep}_s", warm, "s")


def bench_kernels(rep: Report, alts, quick: bool) -> None:
    dof = bench_dof(quick)
    print(f"kernels, {dof}-DOF nonlinear, microseconds per call from Python")
    from railhunt.model import kernels
    from railhunt.model.params import Parameters
    k = kernels.load(dof, "nonlinear")
    p = Parameters().vector(300 / 3.6)
    x = np.random.default_rng(0).uniform(-1e-3, 1e-3, k.n_states)
    f, J = np.empty(k.n_states), np.empty((k.n_states, k.n_states))
    k.residual(x, p, f)
    k.jacobian(x, p, J)
    for a in alts:  # the alternatives must agree with railhunt before they are timed
        np.testing.assert_allclose(a.residual(x, p), f, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(a.jacobian(x, p), J, rtol=1e-9, atol=1e-9)
        rep.add(f"build_{a.name}_s", a.build_s, "s", "residual and Jacobian")
    reps = 3 if quick else 9
    for kind in ("residual", "jacobian"):
        fns = {"railhunt": (lambda: k.residual(x, p, f)) if kind == "residual"
               else (lambda: k.jacobian(x, p, J))}
        calls = {"railhunt": 2000 if quick else 20000}
        for a in alts:
            fn = getattr(a, kind)
            fns[a.name] = lambda fn=fn: fn(x, p)
            calls[a.name] = 2000 if a.name == "symengine_llvm" else (20 if quick else 100)
        us = alternating_us(fns, calls, repeats=reps)
        for name, t in us.items():
            rep.add(f"{kind}_us_{name}", t, "us")
        for a in alts:
            rep.add(f"{kind}_ratio_{a.name}_over_railhunt", us[a.name] / us["railhunt"], "x",
                    "target >= 1 (symengine), >= 50 (lambdify_cse)"
                    if a.name in ("symengine_llvm", "lambdify_cse") and not quick else "")


def bench_critical(rep: Report, alts, quick: bool) -> None:
    dof = bench_dof(quick)
    print(f"critical speed, {dof}-DOF nonlinear, 6250 m curve, Appendix values")
    from benchmarks.alternatives import baseline_critical_speed
    from railhunt.linear.analysis import Workspace, equilibrium
    from railhunt.linear.search import critical_speed
    from railhunt.model import kernels
    from railhunt.model.params import Parameters
    params = Parameters()
    r = critical_speed(dof, "nonlinear", params)  # warm
    reps = 3 if quick else 9
    fast = min((a for a in alts if a.name != "lambdify"),
               key=lambda a: rep.value(f"jacobian_us_{a.name}"))
    lo = round(r.vcr_kmh) - 23.0 if quick else 10.0
    samples_rh, samples_base = [], []
    base_v = None
    for i in range(reps if not quick else 1):
        t = time.perf_counter()
        r = critical_speed(dof, "nonlinear", params)
        samples_rh.append(time.perf_counter() - t)
        if i < (1 if quick else 3):
            t = time.perf_counter()
            base_v, tried = baseline_critical_speed(fast, params, dof, lo=lo)
            samples_base.append(time.perf_counter() - t)
    t_rh, t_base = statistics.median(samples_rh), statistics.median(samples_base)
    rep.add("critical_railhunt_ms", t_rh * 1e3, "ms",
            f"Vcr {r.vcr_kmh:.2f} km/h to 0.01, every interval to 700 km/h (target <= 10)")
    rep.add("critical_railhunt_evaluations", r.evaluations, "eigen-analyses")
    rep.add("critical_baseline_ms", t_base * 1e3, "ms",
            f"Vcr {base_v} km/h to 1 km/h from {lo:g} km/h: fsolve + eigvals on {fast.name}")
    rep.add("critical_baseline_vcr_kmh", base_v, "km/h")
    rep.add("critical_railhunt_vcr_kmh", round(r.vcr_kmh, 2), "km/h")
    if not quick:
        rep.add("critical_ratio_baseline_over_railhunt", t_base / t_rh, "x", "target >= 100")
    assert base_v is not None and abs(base_v - r.vcr_kmh) <= 1.0, (base_v, r.vcr_kmh)
    ws = Workspace(kernels.load(dof, "nonlinear"))
    n = ws.k.n_states
    # the floor: one eigenvalue computation of the n x n Jacobian at the equilibrium
    p_cr = params.vector(r.vcr_kmh / 3.6)
    ws.k.jacobian(equilibrium(ws, p_cr).x, p_cr, ws.J)
    us = alternating_us({"eig": lambda: np.linalg.eigvals(ws.J)}, {"eig": 200},
                        repeats=reps)["eig"]
    rep.add(f"eigvals_{n}x{n}_us", us, "us", "the floor: one eigenvalue computation")
    rep.add("critical_railhunt_in_eigvals", t_rh * 1e6 / us, "eigvals",
            f"railhunt's search costs this many eigenvalue computations "
            f"({r.evaluations} analyses)")


def bench_sweep(rep: Report, quick: bool) -> None:
    print("sweeps: the default python -m railhunt.sweep case, fresh processes")
    from railhunt.sweep import DEFAULT_CASE
    case, skip = [], False
    for a in DEFAULT_CASE:  # the case without its output options (each is given once)
        if skip or a == "--plot":
            skip = False
            continue
        if a == "--out":
            skip = True
            continue
        case.append(a)
    if quick:
        case = ["--vary", "Kpx=5e5,1e6", "--dof", "6", "--creep", "linear"]
    points = 2 if quick else 180
    # cold first, then warm from the same cache (--quick: numba's cache as it is)
    with tempfile.TemporaryDirectory() as tmp, numba_cache(quick) as env:
        out = Path(tmp) / "s"

        def run(jobs, env=None):
            argv = case + ["--out", str(out), "--quiet", "--jobs", str(jobs)]
            code = (f"import sys; from railhunt.sweep import main; "
                    f"sys.exit(main({argv!r}))")
            return run_python(code + "  # stdout shown", env)

        if not quick:  # --quick: numba's cache as it is, so a first run would be warm
            cold = run(1, env)
            rep.add("sweep_default_cold_s", cold, "s",
                    f"{points} points, --jobs 1 (compiled on every core), empty numba cache "
                    "(target <= 40)")
        for jobs in (1, 2):
            t = run(jobs, env)
            rep.add(f"sweep_default_warm_jobs{jobs}_s", t, "s", f"{points} points"
                    + (" (target <= 0.6)" if jobs == 1 and not quick else "")
                    + (", numba's cache as it is (--quick)" if quick else ""))
            rep.add(f"sweep_points_per_s_jobs{jobs}", points / t, "points/s")
        # the same sweep in a process that has run it once (kernels loaded, nothing
        # compiled): the search's cost at scale, without Python's start and the imports
        argv = case + ["--quiet", "--jobs", "1"]
        code = ("import sys, time; from railhunt.sweep import main\n"
                f"main({argv!r} + ['--out', {str(out) + '-a'!r}])\n"
                "t = time.perf_counter()\n"
                f"main({argv!r} + ['--out', {str(out) + '-b'!r}])\n"
                "print('SWEEP', time.perf_counter() - t)\n")
        inproc = float(python_output(code, env).split("SWEEP")[-1])
        rep.add("sweep_default_in_process_s", inproc, "s",
                f"{points} points, --jobs 1, in a process that ran it once "
                "(target <= 0.6)")
        start = run_python("import railhunt.sweep, railhunt.critical", env)
        rep.add("sweep_start_s", start, "s", "Python's start and railhunt's imports, which "
                "every fresh sweep pays before its first point")


def markdown(doc: dict) -> str:
    """The README's table of a run."""
    m = doc["machine"]
    lines = [f"`{doc['command']}` on {m['cpus']} cores, {m['processor']}, Python {m['python']}"
             f" (numpy {m['versions']['numpy']}, numba {m['versions']['numba']}), "
             f"{doc['wall_s']:.0f} s in all:", "",
             "| metric | value | unit | note |", "|---|---:|---|---|"]
    for e in doc["metrics"]:
        lines.append(f"| {e['name']} | {_shown(e['value'])} | {e['unit']} | {e['note']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the smoke version CI runs")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results.json")
    ap.add_argument("--fresh", action="store_true",
                    help="also a fresh clone's venv, make run and make test from an empty "
                         "numba cache (benchmarks/fresh.py; some 15 minutes more)")
    args = ap.parse_args(argv)
    from benchmarks.alternatives import build_all
    from benchmarks.derivatives import bench_derivatives
    rep = Report()
    start = time.perf_counter()
    bench_generate(rep, args.quick)
    bench_compile(rep, args.quick)
    alts = build_all(bench_dof(args.quick), plain=not args.quick)
    bench_kernels(rep, alts, args.quick)
    bench_derivatives(rep, args.quick)
    bench_critical(rep, alts, args.quick)
    bench_march(rep, alts, args.quick)
    bench_guard(rep, args.quick)
    bench_sweep(rep, args.quick)
    bench_sweep_interrupt(rep, args.quick)
    bench_scan(rep, args.quick)
    bench_modes(rep, args.quick)
    bench_distributed(rep, args.quick)
    bench_hopf(rep, args.quick)
    bench_simulate(rep, args.quick)
    bench_bifurcation(rep, args.quick)
    bench_flange_bifurcation(rep, args.quick)
    bench_polach(rep, args.quick)
    bench_figures_nonlinear(rep, args.quick)
    bench_contact(rep, args.quick)
    bench_profile(rep, args.quick)
    if args.fresh:
        from benchmarks.fresh import bench_fresh
        bench_fresh(rep)
    doc = {"quick": args.quick, "machine": machine(), "metrics": rep.metrics,
           "wall_s": time.perf_counter() - start,
           "command": "python -m benchmarks" + (" --quick" if args.quick else "")}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    shutil.move(tmp, args.out)
    md = args.out.with_suffix(".md")
    md.write_text(markdown(doc))
    print(f"wrote {args.out} and {md} ({doc['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
