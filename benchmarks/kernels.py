"""Kernel benchmarks: make generate, numba compile and load, calls per microsecond.

    python -m benchmarks kernels
"""

from __future__ import annotations

import tempfile

import numpy as np

from benchmarks.common import alternating_us, run_python

_LOAD = ("from railhunt import kernels; import numpy as np; k = kernels.load({dof}, '{creep}');"
         "n = k.n_states; x = np.zeros(n); p = np.ones(len(k.param_names)); p[-1] = 50.0;"
         "k.residual(x, p, np.zeros(n)); k.jacobian(x, p, np.zeros((n, n)));"
         "k.beta(x, p, np.zeros(len(k.creep_names)))")


def generate_time() -> float:
    with tempfile.TemporaryDirectory() as tmp:
        return run_python(f"from pathlib import Path; from derivation.codegen import generate;"
                          f"generate(Path({tmp!r}), log=lambda *a: None)",
                          {"PYTHONHASHSEED": "0"})


def compile_and_load_times() -> dict:
    """Per module: first use from an empty numba cache, then from the warm cache, each in
    a fresh process (seconds, including interpreter start and imports)."""
    from railhunt.kernels import CREEPS, DOFS
    out = {}
    base = run_python("import numba, numpy, railhunt.kernels")
    with tempfile.TemporaryDirectory() as cache:
        env = {"NUMBA_CACHE_DIR": cache}
        for dof in DOFS:
            for creep in CREEPS:
                code = _LOAD.format(dof=dof, creep=creep)
                cold = run_python(code, env)
                warm = run_python(code, env)
                out[f"dof{dof}_{creep}"] = {"cold_s": cold - base, "warm_s": warm - base}
    out["interpreter_and_imports_s"] = base
    return out


def call_times(dof: int = 20, creep: str = "nonlinear") -> dict:
    """Microseconds per residual and Jacobian call: numba kernels beside SymPy lambdify
    (numpy) of the same expressions, measured alternately."""
    import sympy as sp

    from derivation.model import build_model
    from railhunt import kernels
    from railhunt.params import Parameters

    k = kernels.load(dof, creep)
    model = build_model(dof, creep)
    expanded = model.expanded(model.residual)
    f_l = sp.lambdify([model.states, model.params], expanded, modules="numpy", cse=True)
    J_l = sp.lambdify([model.states, model.params], sp.Matrix(expanded).jacobian(model.states),
                      modules="numpy", cse=True)
    p = Parameters().vector(60.0)
    rng = np.random.default_rng(0)
    x = rng.uniform(-1e-3, 1e-3, k.n_states)
    out, J = np.empty(k.n_states), np.empty((k.n_states, k.n_states))
    k.residual(x, p, out)
    k.jacobian(x, p, J)
    np.testing.assert_allclose(out, np.array(f_l(x, p), dtype=float), rtol=1e-9, atol=1e-12)
    fns = {"numba_residual": lambda: k.residual(x, p, out),
           "numba_jacobian": lambda: k.jacobian(x, p, J),
           "lambdify_cse_residual": lambda: f_l(x, p),
           "lambdify_cse_jacobian": lambda: J_l(x, p)}
    calls = {"numba_residual": 20000, "numba_jacobian": 20000,
             "lambdify_cse_residual": 200, "lambdify_cse_jacobian": 50}
    return alternating_us(fns, calls)
