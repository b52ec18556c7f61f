"""The generated higher derivatives: size, cold compile and cost per call."""

from __future__ import annotations

import json

import numpy as np

from benchmarks.common import REPO, alternating_us, numba_cache, run_python

KERNELS = ("B", "C", "dfdp", "djvdp")

_SETUP = ("from railhunt.model import kernels; import numpy as np; k = kernels.load({dof}, 'nonlinear');"
          "n, m = k.n_states, len(k.param_names); x = np.full(n, 1e-3); p = np.ones(m);"
          "u = np.ones(n); o = np.zeros(n); D = np.zeros((n, m));")
_CALL = {"B": "k.B(x, p, u, u, o)", "C": "k.C(x, p, u, u, u, o)", "dfdp": "k.dfdp(x, p, D)",
         "djvdp": "k.djvdp(x, p, u, D)"}


def bench_derivatives(rep, quick: bool) -> None:
    dof = 6 if quick else 20
    name = f"dof{dof}_nonlinear"
    print(f"higher derivatives, {dof}-DOF nonlinear: operations, numba compile (empty cache, "
          "fresh process), microseconds per call")
    ops = json.loads((REPO / "generated" / "manifest.json").read_text())["modules"][name][
        "operations"]
    for kind in KERNELS:
        rep.add(f"ops_{name}_{kind}", ops[kind], "operations")
    with numba_cache(quick) as env:
        base = run_python(_SETUP.format(dof=dof), env)
        for kind in KERNELS[:1] if quick else KERNELS:
            cold = run_python(_SETUP.format(dof=dof) + _CALL[kind], env) - base
            rep.add(f"compile_cold_{name}_{kind}_s", cold, "s", "first call, nothing cached")
    from railhunt.model import kernels
    from railhunt.model.params import Parameters
    k = kernels.load(dof, "nonlinear")
    n, m = k.n_states, len(k.param_names)
    rng = np.random.default_rng(0)
    x = rng.uniform(-1e-3, 1e-3, n)
    u, v, w = (rng.uniform(-1e-3, 1e-3, n) for _ in range(3))
    p = Parameters().vector(300 / 3.6)
    o, D = np.empty(n), np.empty((n, m))
    fns = {"B": lambda: k.B(x, p, u, v, o), "C": lambda: k.C(x, p, u, v, w, o),
           "dfdp": lambda: k.dfdp(x, p, D), "djvdp": lambda: k.djvdp(x, p, v, D)}
    for fn in fns.values():  # compiled (or loaded from the cache) before timing
        fn()
    calls = {kind: 200 if quick else 20000 for kind in fns}
    for kind, us in alternating_us(fns, calls, repeats=3 if quick else 9).items():
        rep.add(f"{kind}_us_{name}", us, "us")
