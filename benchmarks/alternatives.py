"""The alternatives a user has, built from the same SymPy expressions as railhunt's
kernels: SymPy ``lambdify`` (numpy) with and without CSE, and SymEngine ``Lambdify``
with its LLVM backend. Each takes ``(x, p)`` and returns the residual or Jacobian."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass
class Alternative:
    name: str
    residual: Callable
    jacobian: Callable
    build_s: float


def build_all(dof: int = 20, creep: str = "nonlinear",
              plain: bool = True) -> list[Alternative]:
    """The alternatives on one model; ``plain=False`` leaves out ``lambdify`` without CSE
    (``--quick``: printing its uncommoned Jacobian is most of the build, 3 of 7.5 s for
    the 6-DOF model, and the same call as the one with CSE)."""
    import symengine
    import sympy as sp

    from derivation.model import build_model

    model = build_model(dof, creep)
    expanded = model.expanded(model.residual)
    jac = sp.Matrix(expanded).jacobian(model.states)
    args = [model.states, model.params]
    out = []
    for name, cse in (("lambdify", False),) * plain + (("lambdify_cse", True),):
        t = time.perf_counter()
        f = sp.lambdify(args, expanded, modules="numpy", cse=cse)
        J = sp.lambdify(args, jac, modules="numpy", cse=cse)
        out.append(Alternative(name, lambda x, p, f=f: np.asarray(f(x, p), dtype=float),
                               lambda x, p, J=J: np.asarray(J(x, p), dtype=float),
                               time.perf_counter() - t))
    t = time.perf_counter()
    flat = list(model.states) + list(model.params)
    fse = symengine.Lambdify(flat, [symengine.sympify(e) for e in expanded],
                             backend="llvm", cse=True)
    Jse = symengine.Lambdify(flat, symengine.sympify(jac), backend="llvm", cse=True)
    build = time.perf_counter() - t
    n = len(model.states)
    out.append(Alternative(
        "symengine_llvm",
        lambda x, p: fse(np.concatenate((x, p))),
        lambda x, p: np.asarray(Jse(np.concatenate((x, p)))).reshape(n, n), build))
    return out


def baseline_critical_speed(alt: Alternative, params, n_coords: int, lo: float = 10.0,
                            hi: float = 700.0, step: float = 1.0):
    """The paper's procedure as a user would code it: raise the speed in 1 km/h steps,
    ``scipy.optimize.fsolve`` for the equilibrium (from the previous one), eigenvalues
    with ``numpy.linalg.eigvals``, stop at the first positive real part.

    Returns:
        The first unstable speed (km/h) or None, and the number of speeds tried.
    """
    from scipy.optimize import fsolve

    from railhunt.model.params import KMH
    n = 2 * n_coords
    x = np.zeros(n)
    tried = 0
    for v in np.arange(lo, hi + 1e-9, step):
        p = params.vector(v * KMH)
        x = fsolve(lambda z: alt.residual(z, p), x, fprime=lambda z: alt.jacobian(z, p),
                   xtol=1e-12)
        tried += 1
        if np.linalg.eigvals(alt.jacobian(x, p)).real.max() > 0:
            return float(v), tried
    return None, tried
