"""The Hopf system in compiled code: Newton's method, the first Lyapunov
coefficient, the sensitivities' transposed solve and the continuation's corrector.

:mod:`railhunt.linear.hopf` states the system and decides what the answers mean; this
module only computes them. Every entry point takes the generated kernels (by address,
called as :mod:`railhunt.model.compiled`'s function types) and is compiled with an
explicit signature at its first call and cached, so it compiles once per machine, only
if used, and serves every generated module. The entry points, status codes and LU
factorisation are :mod:`railhunt.linear.systems`'s, shared with the fold and flag
systems (:mod:`railhunt.linear.foldsystem`) and the continuation's guard
(:mod:`railhunt.linear.probes`); the same source runs as plain Python on kernels that
are not compiled (:func:`railhunt.linear.systems.run`).
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import register_jitable

from railhunt.linear.systems import (
    I8V,
    JORDAN,
    LEFT,
    NOT_CONVERGED,
    NOT_FINITE,
    OK,
    SINGULAR,
    _all_finite,
    _b_column,
    _max_abs,
    _speed_derivatives,
    lu_factor,
    lu_singular,
    lu_solve,
    lu_solve_transposed,
)
from railhunt.model.compiled import (
    F8V,
    _bilinear,
    _dfdp,
    _djvdp,
    _entry,
    _jacobian,
    _residual,
    _trilinear,
)

# --- complex directions and eigenvectors ---------------------------------------------

@register_jitable
def _is_zero(v):
    for a in v:
        if a != 0.0:
            return False
    return True


@register_jitable
def _part(re, im, k):
    """Part ``k`` of a complex direction ``re + i im`` (0 the real part, 1 the
    imaginary) with its factor (``1`` or ``i``); factor 0 where the part is zero and
    its kernel call can be left out."""
    v = im if k else re
    if _is_zero(v):
        return v, 0j
    return v, (1j if k else 1.0 + 0j)


@register_jitable
def _cB(bilinear, x, p, ur, ui, vr, vi):
    """``B(u, v)`` for complex ``u = ur + i ui``, ``v = vr + i vi`` (bilinear, not
    sesquilinear), as a complex vector: the real kernel calls of each pair of parts
    summed with powers of ``i`` (``railhunt.model.forms``)."""
    n = x.shape[0]
    out = np.zeros(n, dtype=np.complex128)
    tmp = np.empty(n)
    for code in range(4):
        u, fu = _part(ur, ui, code & 1)
        v, fv = _part(vr, vi, (code >> 1) & 1)
        if fu * fv != 0:
            bilinear(x, p, u, v, tmp)
            out += (fu * fv) * tmp
    return out


@register_jitable
def _cC(trilinear, x, p, ur, ui, vr, vi, wr, wi):
    """``C(u, v, w)`` for complex directions (trilinear), as :func:`_cB`."""
    n = x.shape[0]
    out = np.zeros(n, dtype=np.complex128)
    tmp = np.empty(n)
    for code in range(8):
        u, fu = _part(ur, ui, code & 1)
        v, fv = _part(vr, vi, (code >> 1) & 1)
        w, fw = _part(wr, wi, (code >> 2) & 1)
        if fu * fv * fw != 0:
            trilinear(x, p, u, v, w, tmp)
            out += (fu * fv * fw) * tmp
    return out


@register_jitable
def _cdot(a, b):
    """``<a, b> = conj(a)^T b``."""
    s = 0j
    for i in range(a.shape[0]):
        s += np.conj(a[i]) * b[i]
    return s


@register_jitable
def _eigvec(A, lam, transpose, iterations):
    """The eigenvector of ``A`` (or ``A^T``) for its eigenvalue nearest ``lam``, by
    inverse iteration from the vector of ones, with ``<q, q> = 1`` (``railhunt.linear.hopf.
    eigenvector``); a zero vector if the shifted matrix is exactly singular."""
    n = A.shape[0]
    shift = lam + 1e-10 * (1.0 + abs(lam))
    M = np.empty((n, n), dtype=np.complex128)
    for i in range(n):
        for j in range(n):
            M[i, j] = A[j, i] if transpose else A[i, j]
        M[i, i] -= shift
    lut, piv, info = lu_factor(M)
    q = np.ones(n, dtype=np.complex128) / np.sqrt(n)
    if info != 0:
        return q * 0.0
    for _ in range(iterations):
        q = lu_solve(lut, piv, q)
        q /= np.sqrt(_cdot(q, q).real)
    return q


# --- the Hopf system -------------------------------------------------------------------

@register_jitable
def _hopf_residual(residual, jacobian, z, p, cr, ci, r, J):
    """The Hopf system at ``z = [x, qr, qi, w, V]`` into ``r`` (``p``'s speed is
    ``V``), the Jacobian into ``J``."""
    n = J.shape[0]
    x, qr, qi = z[:n].copy(), z[n:2 * n].copy(), z[2 * n:3 * n].copy()
    w = z[3 * n]
    f = np.empty(n)
    residual(x, p, f)
    jacobian(x, p, J)
    a, b = 0.0, 0.0
    for i in range(n):
        r[i] = f[i]
        s1, s2 = 0.0, 0.0
        for j in range(n):
            s1 += J[i, j] * qr[j]
            s2 += J[i, j] * qi[j]
        r[n + i] = s1 + w * qi[i]
        r[2 * n + i] = s2 - w * qr[i]
        a += cr[i] * qr[i] + ci[i] * qi[i]
        b += cr[i] * qi[i] - ci[i] * qr[i]
    r[3 * n] = a - 1.0
    r[3 * n + 1] = b


@register_jitable
def _hopf_matrix(residual, jacobian, bilinear, nl, z, p, cr, ci, J, G, speed_column):
    """The Jacobian of the Hopf system in ``z = (x, qr, qi, w, V)`` into ``G``
    (``J`` the Jacobian at ``x``); the speed column by central differences where
    ``speed_column``, otherwise left zero (for the caller to fill)."""
    n = J.shape[0]
    x, qr, qi = z[:n].copy(), z[n:2 * n].copy(), z[2 * n:3 * n].copy()
    w = z[3 * n]
    G[:, :] = 0.0
    for i in range(n):
        for j in range(n):
            G[i, j] = J[i, j]
            G[n + i, n + j] = J[i, j]
            G[2 * n + i, 2 * n + j] = J[i, j]
        G[n + i, 2 * n + i] = w
        G[2 * n + i, n + i] = -w
        G[n + i, 3 * n] = qi[i]
        G[2 * n + i, 3 * n] = -qr[i]
        G[3 * n, n + i], G[3 * n, 2 * n + i] = cr[i], ci[i]
        G[3 * n + 1, n + i], G[3 * n + 1, 2 * n + i] = -ci[i], cr[i]
    col = np.empty(n)
    for j in nl:  # d(J q)/dx: the columns of the states the Jacobian depends on
        _b_column(bilinear, x, p, j, qr, col)
        for i in range(n):
            G[n + i, j] = col[i]
        _b_column(bilinear, x, p, j, qi, col)
        for i in range(n):
            G[2 * n + i, j] = col[i]
    if speed_column:
        df, dr, di = np.empty(n), np.empty(n), np.empty(n)
        _speed_derivatives(residual, jacobian, x, p, qr, qi, df, dr, di)
        last = 3 * n + 1
        for i in range(n):
            G[i, last], G[n + i, last], G[2 * n + i, last] = df[i], dr[i], di[i]


@register_jitable
def _param_columns(dfdp, djvdp, z, p, n, out):
    """The derivatives of the Hopf system in every kernel parameter into ``out``
    (shape ``(3n + 2, len(p))``: the kernel parameters' columns first, then zeros for a
    profile table's entries)."""
    m = p.shape[0]
    x, qr, qi = z[:n].copy(), z[n:2 * n].copy(), z[2 * n:3 * n].copy()
    out[:, :] = 0.0
    tmp = np.empty((n, m))
    dfdp(x, p, tmp)
    out[:n] = tmp
    if not _is_zero(qr):
        djvdp(x, p, qr, tmp)
        out[n:2 * n] = tmp
    if not _is_zero(qi):
        djvdp(x, p, qi, tmp)
        out[2 * n:3 * n] = tmp


@register_jitable
def _block_solve(M, r, n, nl, e, strict):
    """``d`` with ``M d = r`` for a Newton matrix of the Hopf system (bordered or not),
    by block elimination: its first ``n`` rows are ``[J, 0, C]`` with ``J`` the
    Jacobian and ``C`` its last ``e`` columns (the speed, and the parameter of the
    continuation), and its other rows depend on the state only through the columns
    ``nl`` (``B(., q)``: the states the Jacobian depends on). One LU of ``J`` (n) and one
    of the rest (``2n + 2`` or ``2n + 3``) instead of one of the whole: about a third
    of the work. ``(d, singular)``: singular where a pivot vanishes, or (``strict``)
    falls below ``PIVOT_TOL`` of the largest."""
    N = M.shape[0]
    R = N - n
    d = np.zeros(N)
    J = M[:n, :n].copy()
    lut, piv, info = lu_factor(J)
    if info != 0 or strict and lu_singular(lut, info):
        return d, True
    a = lu_solve(lut, piv, r[:n].copy())
    cols = np.empty((e, n))
    for k in range(e):
        col = lu_solve(lut, piv, M[:n, N - e + k].copy())
        for j in range(n):  # not cols[k] = col: a slice assignment compiles its error text
            cols[k, j] = col[j]
    H = M[n:, n:].copy()
    rhs = r[n:].copy()
    for i in range(R):
        s = 0.0
        for j in nl:
            s += M[n + i, j] * a[j]
        rhs[i] -= s
        for k in range(e):
            s = 0.0
            for j in nl:
                s += M[n + i, j] * cols[k, j]
            H[i, R - e + k] -= s
    lut2, piv2, info2 = lu_factor(H)
    if info2 != 0 or strict and lu_singular(lut2, info2):
        return d, True
    y = lu_solve(lut2, piv2, rhs)
    for i in range(R):
        d[n + i] = y[i]
    for j in range(n):
        s = a[j]
        for k in range(e):
            s -= cols[k, j] * y[R - e + k]
        d[j] = s
    return d, False


@register_jitable
def _converged(r, J, dV, speed_tol, residual_tol):
    return abs(dV) <= speed_tol and _max_abs(r) <= residual_tol * max(1.0, _max_abs(J))


def _hopf_newton(kern, nl, z0, p, cr, ci, max_iter, speed_tol, residual_tol):
    """Newton's method on the Hopf system from ``z0 = [x, qr, qi, w, V]`` (``p`` the
    kernel parameters; its speed is replaced by ``V``): ``(z, iterations, status)``."""
    residual, jacobian, bilinear = _residual(kern), _jacobian(kern), _bilinear(kern)
    N = z0.shape[0]
    n = (N - 2) // 3
    z = z0.copy()
    pz = p.copy()
    r = np.empty(N)
    J = np.empty((n, n))
    G = np.empty((N, N))
    for it in range(1, max_iter + 1):
        pz[pz.shape[0] - 1] = z[N - 1]
        _hopf_residual(residual, jacobian, z, pz, cr, ci, r, J)
        if not _all_finite(r):
            return z, it, NOT_FINITE
        _hopf_matrix(residual, jacobian, bilinear, nl, z, pz, cr, ci, J, G, True)
        if not _all_finite(G):
            return z, it, SINGULAR
        dz, singular = _block_solve(G, r, n, nl, 1, True)
        if singular:
            return z, it, SINGULAR
        for i in range(N):
            z[i] -= dz[i]
        if _converged(r, J, dz[N - 1], speed_tol, residual_tol):
            return z, it, OK
        if not (np.isfinite(z[N - 1]) and z[N - 1] > 0 and z[3 * n] > 0):
            return z, it, LEFT
    return z, max_iter, NOT_CONVERGED


hopf_newton = _entry(types.Tuple((F8V, types.int64, types.int64))(
    I8V, I8V, F8V, F8V, F8V, F8V, types.int64, types.float64, types.float64),
    _hopf_newton)


def _eigenvector(kern, x, p, lam_re, lam_im, transpose, iterations):
    """The (complex) eigenvector of ``J(x, p)`` (or its transpose) nearest
    ``lam_re + i lam_im``, ``<q, q> = 1``, as ``(real part, imaginary part)``."""
    n = x.shape[0]
    A = np.empty((n, n))
    _jacobian(kern)(x, p, A)
    q = _eigvec(A, lam_re + 1j * lam_im, transpose, iterations)
    return np.ascontiguousarray(q.real), np.ascontiguousarray(q.imag)


eigenvector = _entry(types.UniTuple(F8V, 2)(I8V, F8V, F8V, types.float64, types.float64,
                                          types.boolean, types.int64),
                   _eigenvector)


def _lyapunov(kern, x, p, qr, qi, w):
    """The first Lyapunov coefficient at a Hopf point (``railhunt.linear.hopf.lyapunov``):
    ``(l1, status)``, status ``JORDAN`` where the adjoint eigenvector is orthogonal
    to ``q`` and ``SINGULAR`` where ``A`` or ``2 i w I - A`` is."""
    jacobian, bilinear, trilinear = _jacobian(kern), _bilinear(kern), _trilinear(kern)
    n = x.shape[0]
    A = np.empty((n, n))
    jacobian(x, p, A)
    q = qr + 1j * qi
    q = q / np.sqrt(_cdot(q, q).real)
    qr, qi = np.ascontiguousarray(q.real), np.ascontiguousarray(q.imag)
    padj = _eigvec(A, -1j * w, True, 3)
    s = _cdot(padj, q)
    if abs(s) < 1e-12:
        return 0.0, JORDAN
    padj = padj / np.conj(s)
    lut, piv, info = lu_factor(A)
    if info != 0:
        return 0.0, SINGULAR
    b11 = _cB(bilinear, x, p, qr, qi, qr, -qi)  # B(q, qb)
    h11 = lu_solve(lut, piv, b11)
    M = np.empty((n, n), dtype=np.complex128)
    for i in range(n):
        for j in range(n):
            M[i, j] = -A[i, j]
        M[i, i] += 2j * w
    lut2, piv2, info2 = lu_factor(M)
    if info2 != 0:
        return 0.0, SINGULAR
    h20 = lu_solve(lut2, piv2, _cB(bilinear, x, p, qr, qi, qr, qi))
    g = (_cdot(padj, _cC(trilinear, x, p, qr, qi, qr, qi, qr, -qi))
         - 2 * _cdot(padj, _cB(bilinear, x, p, qr, qi, np.ascontiguousarray(h11.real),
                               np.ascontiguousarray(h11.imag)))
         + _cdot(padj, _cB(bilinear, x, p, qr, -qi, np.ascontiguousarray(h20.real),
                           np.ascontiguousarray(h20.imag))))
    return g.real / (2 * w), OK


lyapunov = _entry(types.Tuple((types.float64, types.int64))(
    I8V, F8V, F8V, F8V, F8V, types.float64),
    _lyapunov)


def _speed_sensitivities(kern, nl, z, p, cr, ci, m):
    """``dV/dp_j`` for each of the ``m`` kernel parameters at the Hopf point ``z`` (``p``
    at its speed; the speed is parameter ``m - 1``, the last element of ``p``, after a
    profile table if there is one) by one solve of the transposed Hopf Jacobian with the
    generated speed column (``railhunt.linear.hopf.speed_sensitivities``):
    ``(dV, status)``."""
    residual, jacobian, bilinear = _residual(kern), _jacobian(kern), _bilinear(kern)
    dfdp, djvdp = _dfdp(kern), _djvdp(kern)
    N = z.shape[0]
    n = (N - 2) // 3
    J = np.empty((n, n))
    jacobian(z[:n].copy(), p, J)
    G = np.empty((N, N))
    _hopf_matrix(residual, jacobian, bilinear, nl, z, p, cr, ci, J, G, False)
    cols = np.empty((N, p.shape[0]))
    _param_columns(dfdp, djvdp, z, p, n, cols)
    for i in range(N):
        G[i, N - 1] = cols[i, m - 1]
    dV = np.zeros(m)
    if not _all_finite(G):
        return dV, SINGULAR
    lut, piv, info = lu_factor(G)
    if info != 0:
        return dV, SINGULAR
    e = np.zeros(N)
    e[N - 1] = 1.0
    y = lu_solve_transposed(lut, piv, e)
    for j in range(m - 1):
        s = 0.0
        for i in range(N):
            s += y[i] * cols[i, j]
        dV[j] = -s
    return dV, OK


speed_sensitivities = _entry(types.Tuple((F8V, types.int64))(
    I8V, I8V, F8V, F8V, F8V, F8V, types.int64),
    _speed_sensitivities)


# --- the Hopf curve: continuation in a parameter ---------------------------------------

@register_jitable
def _param_column(dfdp, djvdp, z, p, n, j, out):
    """Column ``j`` of :func:`_param_columns` into ``out`` (length ``3n + 2``)."""
    cols = np.empty((3 * n + 2, p.shape[0]))
    _param_columns(dfdp, djvdp, z, p, n, cols)
    for i in range(3 * n + 2):
        out[i] = cols[i, j]


def _hopf_tangent(kern, nl, z, p, cr, ci, j, scale):
    """The unnormalised tangent ``[-G^-1 G_pj scale, 1]`` of the Hopf curve in
    ``(z, p_j / scale)`` at ``z`` (``p`` at its parameter and speed): ``(t, status)``."""
    residual, jacobian, bilinear = _residual(kern), _jacobian(kern), _bilinear(kern)
    dfdp, djvdp = _dfdp(kern), _djvdp(kern)
    N = z.shape[0]
    n = (N - 2) // 3
    J = np.empty((n, n))
    jacobian(z[:n].copy(), p, J)
    G = np.empty((N, N))
    _hopf_matrix(residual, jacobian, bilinear, nl, z, p, cr, ci, J, G, True)
    gp = np.empty(N)
    _param_column(dfdp, djvdp, z, p, n, j, gp)
    t = np.zeros(N + 1)
    t[N] = 1.0
    if not (_all_finite(G) and _all_finite(gp)):
        return t, SINGULAR
    s, singular = _block_solve(G, gp, n, nl, 1, False)
    if singular:
        return t, SINGULAR
    for i in range(N):
        t[i] = -s[i] * scale
    return t, OK


hopf_tangent = _entry(types.Tuple((F8V, types.int64))(
    I8V, I8V, F8V, F8V, F8V, F8V, types.int64,
    types.float64), _hopf_tangent)


def _arclength_corrector(kern, nl, p, j, scale, cr, ci, Z0, t, weights, ds, max_iter,
                         speed_tol, residual_tol):
    """Newton's method on the Hopf system and the arclength condition
    ``t . weights (Z - Z0) = ds`` from the predictor ``Z0 + ds t``, over
    ``Z = [x, qr, qi, w, V, p_j / scale]``: ``(Z, status)``."""
    residual, jacobian, bilinear = _residual(kern), _jacobian(kern), _bilinear(kern)
    dfdp, djvdp = _dfdp(kern), _djvdp(kern)
    M1 = Z0.shape[0]
    N = M1 - 1
    n = (N - 2) // 3
    Z = np.empty(M1)
    for i in range(M1):
        Z[i] = Z0[i] + ds * t[i]
    pz = p.copy()
    r = np.empty(M1)
    J = np.empty((n, n))
    G = np.empty((N, N))
    M = np.empty((M1, M1))
    gp = np.empty(N)
    for _ in range(max_iter):
        pz[j] = Z[N] * scale
        pz[pz.shape[0] - 1] = Z[N - 1]
        z = Z[:N].copy()
        _hopf_residual(residual, jacobian, z, pz, cr, ci, r[:N], J)
        if not _all_finite(r[:N]):
            return Z, NOT_FINITE
        s = -ds
        for i in range(M1):
            s += t[i] * weights[i] * (Z[i] - Z0[i])
        r[N] = s
        _hopf_matrix(residual, jacobian, bilinear, nl, z, pz, cr, ci, J, G, True)
        _param_column(dfdp, djvdp, z, pz, n, j, gp)
        for a in range(N):
            for b in range(N):
                M[a, b] = G[a, b]
            M[a, N] = gp[a] * scale
        for b in range(M1):
            M[N, b] = weights[b] * t[b]
        if not _all_finite(M):
            return Z, SINGULAR
        dZ, singular = _block_solve(M, r, n, nl, 2, True)
        if singular:
            return Z, SINGULAR
        for i in range(M1):
            Z[i] -= dZ[i]
        if _converged(r[:N], J, dZ[N - 1], speed_tol, residual_tol) and abs(dZ[N]) <= 1e-12:
            return Z, OK
    return Z, NOT_CONVERGED


arclength_corrector = _entry(types.Tuple((F8V, types.int64))(
    I8V, I8V, F8V, types.int64, types.float64,
    F8V, F8V, F8V, F8V, F8V, types.float64, types.int64, types.float64, types.float64),
    _arclength_corrector)
