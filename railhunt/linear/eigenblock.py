"""The rightmost eigenvalue of the speed-dependent Jacobian, compiled (numba, cached
across runs): the eigenvalues of its changed diagonal blocks (LAPACK ``geev``), and the
rightmost one's derivative in speed along the equilibrium branch, for the march
(:mod:`railhunt.linear.march`).

The derivative of an eigenvalue ``lam`` of the diagonal block ``A`` holding the
rightmost one, with right and left eigenvectors ``A q = lam q``, ``w^T A = lam w^T``::

    dlam/dV = w^T (dA/dV) q / (w^T q)

where ``dA/dV`` is the total derivative along the equilibrium branch,
``dJ/dV = dJ/dV|_x + B(x; ., dx/dV)`` with ``J_qq dx/dV = -df/dV|_x`` (rates zero).
Both parts are taken together as a central difference of the generated Jacobian along
the branch tangent, ``(J(x + e dx/dV, V + e) - J(x - e dx/dV, V - e)) / 2e``, and
``df/dV`` as one of the residual (relative step 1e-6: truncation about 1e-12, below
what the step control needs by far). The generated ``dfdp`` and ``djvdp`` give the
same exactly (tests/test_march.py compares), but compiling them costs about 16 s per
model from an empty cache (20-DOF nonlinear), the whole budget of a cold sweep; the
Hopf and fold systems take their speed columns the same way (:mod:`railhunt.linear.hopf`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from railhunt.linear.newton import (
    I8V,
    _copy,
    _fill,
    _lu,
    _lu_solve,
    _lu_solve_transposed,
)
from railhunt.model.compiled import F8V, _jacobian, _on_first_call, _residual

SPEED_STEP = 1e-6  # relative step of the central differences in speed

# the outcome of an eigen-analysis
OK, BAD_JACOBIAN, BAD_EIGENVALUES = range(3)

#: LAPACK's job codes as numbers (``ord`` in compiled code costs a compile of its own)
_REAL, _NO_VECTORS = ord("d"), ord("N")
_geev = types.ExternalFunction("numba_ez_rgeev", types.intc(
    types.char, types.char, types.char, types.intp, types.CPointer(types.float64),
    types.intp, types.CPointer(types.float64), types.CPointer(types.float64),
    types.CPointer(types.float64), types.intp, types.CPointer(types.float64), types.intp))


@njit(cache=True)
def _block_eigvals(J, idx, wr, wi):
    """The eigenvalues of ``J[idx][:, idx]`` into ``wr``, ``wi``; False if LAPACK fails."""
    nb = idx.size
    a = np.empty(nb * nb)  # Fortran order
    for j in range(nb):
        for i in range(nb):
            a[i + j * nb] = J[idx[i], idx[j]]
    vl = np.empty(1)
    vr = np.empty(1)
    info = _geev(_REAL, _NO_VECTORS, _NO_VECTORS, nb, a.ctypes, nb, wr.ctypes, wi.ctypes,
                 vl.ctypes, 1, vr.ctypes, 1)
    _keep_alive(a, vl, vr)
    return info == 0


@njit(cache=True)
def _keep_alive(a, b, c):
    """Uses its arrays after a LAPACK call that received only their ``.ctypes``
    pointers: a ``.ctypes`` does not hold its array, so without a later use numba may
    free an array while LAPACK still writes into it (a call is never optimised away)."""
    return a.size + b.size + c.size


@njit(cache=True)
def _speed_derivative(residual, jacobian, x, p, n, J, lam, idx, xdot, f, Jp, Jm):
    """``dx/dV`` (per m/s, into ``xdot``) along the branch and ``dlam/dV`` (per m/s) of
    the eigenvalue ``lam`` of the block ``idx`` of ``J = J(x, p)``; nan where the
    coordinates' block is singular."""
    N = x.size
    V = p[-1]
    e = SPEED_STEP * max(1.0, abs(V))
    pp = np.empty(p.size)
    _copy(pp, p)
    pp[-1] = V + e
    fp = np.empty(N)
    residual(x, pp, fp)
    pp[-1] = V - e
    residual(x, pp, f)
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = -(fp[n + i] - f[n + i]) / (2 * e)
    _fill(xdot, 0.0)
    A = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            A[i, j] = J[n + i, j]
    piv = np.empty(max(n, idx.size), dtype=np.int64)
    if not _lu(A, piv):
        _fill(xdot, np.nan)
        return complex(np.nan, np.nan)
    _lu_solve(A, piv, rhs)
    for i in range(n):
        xdot[i] = rhs[i]
    xs = np.empty(N)
    _copy(xs, x)
    for i in range(n):
        xs[i] = x[i] + e * xdot[i]
    pp[-1] = V + e
    jacobian(xs, pp, Jp)
    for i in range(n):
        xs[i] = x[i] - e * xdot[i]
    pp[-1] = V - e
    jacobian(xs, pp, Jm)
    # right and left eigenvectors by one step of inverse iteration each
    nb = idx.size
    sigma = lam + 1e-10 * (1.0 + abs(lam))
    M = np.empty((nb, nb), dtype=np.complex128)
    for i in range(nb):
        for j in range(nb):
            M[i, j] = J[idx[i], idx[j]]
        M[i, i] -= sigma
    q = np.empty(nb, dtype=np.complex128)
    for i in range(nb):
        q[i] = 1.0 + 0.1 * i / nb  # not orthogonal to an eigenvector in practice
    w = np.empty(nb, dtype=np.complex128)
    _copy(w, q)
    if not _lu(M, piv):
        return complex(np.nan, np.nan)
    _lu_solve(M, piv, q)
    _lu_solve_transposed(M, piv, w)
    num = 0.0j
    den = 0.0j
    for i in range(nb):
        s = 0.0j
        for j in range(nb):
            s += (Jp[idx[i], idx[j]] - Jm[idx[i], idx[j]]) * q[j]
        num += w[i] * s
        den += w[i] * q[i]
    return num / (2 * e) / den


@njit(cache=True)
def _analyse(residual, jacobian, x, p, n, blocks, offsets, cache_vals, cache_lam,
             J, xdot, f, Jp, Jm):
    """The rightmost eigenvalue at the equilibrium ``x`` and its derivative in speed
    (both per m/s), from the diagonal blocks (a block equal to the one analysed before
    keeps its eigenvalues). Returns (outcome, lam, dlam): ``OK``, ``BAD_JACOBIAN`` or
    ``BAD_EIGENVALUES`` (not finite)."""
    jacobian(x, p, J)
    best = complex(-np.inf, 0.0)
    best_block = -1
    for b in range(offsets.size - 1):
        idx = blocks[offsets[b]:offsets[b + 1]]
        nb = idx.size
        k = 0  # block b's cached values follow those of the blocks before it
        for c in range(b):
            k += (offsets[c + 1] - offsets[c]) ** 2
        same = cache_lam[b].real == cache_lam[b].real  # a cached value exists
        for j in range(nb):
            for i in range(nb):
                v = J[idx[i], idx[j]]
                if not math.isfinite(v):
                    return BAD_JACOBIAN, best, best
                if same and cache_vals[k] != v:
                    same = False
                cache_vals[k] = v
                k += 1
        if not same:
            wr = np.empty(nb)
            wi = np.empty(nb)
            if not _block_eigvals(J, idx, wr, wi):
                return BAD_EIGENVALUES, best, best
            top = 0
            for i in range(nb):
                if not (math.isfinite(wr[i]) and math.isfinite(wi[i])):
                    return BAD_EIGENVALUES, best, best
                if wr[i] > wr[top]:
                    top = i
            cache_lam[b] = complex(wr[top], abs(wi[top]))
        if cache_lam[b].real > best.real:
            best = cache_lam[b]
            best_block = b
    idx = blocks[offsets[best_block]:offsets[best_block + 1]]
    d = _speed_derivative(residual, jacobian, x, p, n, J, best, idx, xdot, f, Jp, Jm)
    return OK, best, d


@njit(cache=True)
def _workspace(N, offsets):
    """Scratch arrays of an eigen-analysis: f, J, the Jacobians either side in speed,
    the blocks' cached values and their cached rightmost eigenvalues (none yet)."""
    nbk = offsets.size - 1
    size = 0
    for b in range(nbk):
        size += (offsets[b + 1] - offsets[b]) ** 2
    cache_lam = np.empty(nbk, dtype=np.complex128)
    _fill(cache_lam, complex(np.nan, np.nan))
    return (np.empty(N), np.empty((N, N)), np.empty((N, N)), np.empty((N, N)),
            np.empty(size), cache_lam)


@_on_first_call(types.Tuple((types.int64, types.complex128, types.complex128))(
    I8V, F8V, F8V, types.int64, I8V, I8V, F8V))
def rightmost(kern, x, p, n, blocks, offsets, xdot):
    """The rightmost eigenvalue at the equilibrium ``x`` (upper half plane) and its
    derivative in speed along the branch (per m/s); ``xdot`` gets ``dx/dV``."""
    residual, jacobian = _residual(kern), _jacobian(kern)
    ws = _workspace(x.size, offsets)
    return _analyse(residual, jacobian, x, p, n, blocks, offsets, ws[4], ws[5], ws[1], xdot,
                    ws[0], ws[2], ws[3])
