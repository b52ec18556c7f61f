"""Shared helpers of the tests: seeded random states and parameters in physical ranges."""

from __future__ import annotations

import numpy as np

from railhunt import kernels

_RANGES = {"y": 0.01, "z": 0.05, "phi": 0.01, "psi": 0.005, "theta": 0.005}


def random_state(state_names, rng: np.random.Generator) -> np.ndarray:
    """Displacements within their physical ranges, rates up to 0.2 of them per second."""
    x = np.empty(len(state_names))
    for k, name in enumerate(state_names):
        base = name.split("_")[0]
        scale = _RANGES[base]
        if name.endswith("_dot"):
            scale *= 20.0
        x[k] = rng.uniform(-scale, scale)
    return x


def param_table() -> list[dict]:
    man = kernels.manifest()
    first = next(iter(man["modules"].values()))
    return first["params"]


def random_params(rng: np.random.Generator, tangent: bool = False) -> np.ndarray:
    """Every parameter within 0.5 to 1.5 of its default; speed 10 to 200 m/s."""
    p = []
    for entry in param_table():
        name, default = entry["name"], entry["default"]
        if name == "V":
            p.append(rng.uniform(10.0, 200.0))
        elif name == "kappa":
            p.append(0.0 if tangent else rng.uniform(-1e-3, 1e-3))
        elif name == "phise":
            p.append(0.0 if tangent else rng.uniform(-0.15, 0.15))
        elif default == 0.0:
            p.append(rng.uniform(0.0, 2e4))
        else:
            p.append(default * rng.uniform(0.5, 1.5))
    return np.array(p)


def default_params(V: float = 50.0) -> np.ndarray:
    p = []
    for entry in param_table():
        p.append(V if entry["name"] == "V" else entry["default"])
    return np.array(p)


def fd_jacobian(residual, x, p, h=1e-7) -> np.ndarray:
    """Central finite differences of ``residual`` at ``x``."""
    n = len(x)
    J = np.empty((n, n))
    fp, fm = np.empty(n), np.empty(n)
    for j in range(n):
        step = h * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += step
        xm[j] -= step
        residual(xp, p, fp)
        residual(xm, p, fm)
        J[:, j] = (fp - fm) / (2 * step)
    return J


def jacobian_mismatch(J, J_ref) -> float:
    """Largest entry error, relative to the size of its row of the reference."""
    scale = np.maximum(np.abs(J_ref).max(axis=1, keepdims=True), 1e-12)
    return float(np.max(np.abs(J - J_ref) / scale))
