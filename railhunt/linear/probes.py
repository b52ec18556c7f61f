"""The continuation's guard in compiled code: the margin at a probe speed (the equilibrium
by the march's damped Newton and the eigenvalues of the Jacobian's diagonal blocks) and
the next eigenvalue beside a crossing pair.

The equilibrium solver is :func:`railhunt.linear.newton._newton` and the block
eigenvalues :func:`railhunt.linear.eigenblock._block_eigvals`, both compiled into this
module's entry points: after changing either, clear this module's numba cache too. The
entry points and status codes are :mod:`railhunt.linear.systems`'s.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import register_jitable

from railhunt.linear.eigenblock import _block_eigvals
from railhunt.linear.newton import CONVERGED as NEWTON_CONVERGED
from railhunt.linear.newton import NONFINITE_JACOBIAN as NEWTON_NONFINITE_JACOBIAN
from railhunt.linear.newton import NONFINITE_RESIDUAL as NEWTON_NONFINITE_RESIDUAL
from railhunt.linear.newton import _newton
from railhunt.linear.systems import (
    I8V,
    NOT_CONVERGED,
    NOT_FINITE,
    OK,
    _all_finite,
)
from railhunt.model.compiled import F8V, _entry, _jacobian, _residual


@register_jitable
def _block_spectrum(J, blocks, offsets):
    """The eigenvalues of the diagonal blocks of ``J`` (the block-triangular form's,
    :attr:`railhunt.model.kernels.Kernels.blocks`) as real and imaginary parts; empty where
    LAPACK fails or one is not finite."""
    N = blocks.shape[0]
    wr, wi = np.empty(N), np.empty(N)
    for b in range(offsets.shape[0] - 1):
        idx = blocks[offsets[b]:offsets[b + 1]]
        br, bi = np.empty(idx.shape[0]), np.empty(idx.shape[0])
        if not _block_eigvals(J, idx, br, bi):
            return np.zeros(0), np.zeros(0)
        for i in range(idx.shape[0]):
            wr[offsets[b] + i], wi[offsets[b] + i] = br[i], bi[i]
    if not (_all_finite(wr) and _all_finite(wi)):
        return np.zeros(0), np.zeros(0)
    return wr, wi


def _probe_margin(kern, x0, p, n, g, max_iter, flange, blocks, offsets):
    """The equilibrium at ``p`` by the march's damped Newton from ``x0`` (rates zero;
    :func:`railhunt.linear.newton._newton`, the steps of :func:`railhunt.linear.analysis.equilibrium`)
    and its margin, the largest real part of the eigenvalues (``margins`` of the
    march, without its scan): ``(x, margin, status)``; ``NOT_CONVERGED`` where no
    equilibrium is reached, ``NOT_FINITE`` where a kernel or an eigenvalue is not
    finite."""
    residual, jacobian = _residual(kern), _jacobian(kern)
    N = x0.shape[0]
    x = x0.copy()
    f = np.empty(N)
    J = np.empty((N, N))
    out, _, _ = _newton(residual, jacobian, x, p, n, g, max_iter, f, J, flange)
    if out == NEWTON_NONFINITE_RESIDUAL or out == NEWTON_NONFINITE_JACOBIAN:
        return x, np.nan, NOT_FINITE
    if out != NEWTON_CONVERGED:
        return x, np.nan, NOT_CONVERGED
    jacobian(x, p, J)
    if not _all_finite(J):
        return x, np.nan, NOT_FINITE
    wr, _ = _block_spectrum(J, blocks, offsets)
    if wr.shape[0] == 0:
        return x, np.nan, NOT_FINITE
    return x, np.max(wr), OK


def _next_eigenvalue(kern, x, p, omega, blocks, offsets):
    """The largest real part of the eigenvalues of ``J(x)`` other than the pair nearest
    ``+-i omega`` (``-inf`` where there is no other): ``(value, status)``."""
    jacobian = _jacobian(kern)
    N = x.shape[0]
    J = np.empty((N, N))
    jacobian(x, p, J)
    if not _all_finite(J):
        return np.nan, NOT_FINITE
    wr, wi = _block_spectrum(J, blocks, offsets)
    if wr.shape[0] == 0:
        return np.nan, NOT_FINITE
    pair = np.full(2, -1)
    for s in range(2):
        best = np.inf
        for i in range(wr.shape[0]):
            d = abs(complex(wr[i], wi[i]) - complex(0.0, (1 - 2 * s) * omega))
            if d < best:
                best, pair[s] = d, i
    out = -np.inf
    for i in range(wr.shape[0]):
        if i != pair[0] and i != pair[1]:
            out = max(out, wr[i])
    return out, OK


probe_margin = _entry(types.Tuple((F8V, types.float64, types.int64))(
    I8V, F8V, F8V, types.int64, types.float64, types.int64, I8V, I8V, I8V), _probe_margin)
next_eigenvalue = _entry(types.Tuple((types.float64, types.int64))(
    I8V, F8V, F8V, types.float64, I8V, I8V), _next_eigenvalue)
