"""The fold and flag systems in compiled code: Newton's method on the equilibrium and one
more condition, in the coordinates and the speed.

- The fold (:mod:`railhunt.linear.fold`): the equilibrium with a null vector of
  ``J_qq``, where the equilibrium branch turns back in speed.
- The flags (:func:`railhunt.linear.search.newton_flag_onset`): the equilibrium on one
  wheelset's flag condition (flange contact reached, creep saturated), where a validity
  flag is first raised.

The entry points, status codes and LU factorisation are
:mod:`railhunt.linear.systems`'s (shared with :mod:`railhunt.linear.hopfsystem`).
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import register_jitable

from railhunt.linear.systems import (
    I8V,
    LEFT,
    NO_ESTIMATE,
    NOT_CONVERGED,
    NOT_FINITE,
    OK,
    SINGULAR,
    _all_finite,
    _at_rest,
    _b_column,
    _max_abs,
    _speed_derivatives,
    _step_coordinates,
    lu_factor,
    lu_singular,
    lu_solve,
)
from railhunt.model.compiled import F8V, _beta, _bilinear, _entry, _jacobian, _residual

#: steps of inverse iteration for the fold's null vector: the ratio of the two smallest
#: eigenvalues of J_qq can be 1/6 at the last equilibrium the march finds
NULL_ITER = 30


# --- the fold system -------------------------------------------------------------------

@register_jitable
def _matvec(A, v, out):
    n, m = A.shape
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += A[i, j] * v[j]
        out[i] = s


@register_jitable
def _null_estimate(K):
    """The eigenvector of ``K`` for its eigenvalue nearest zero, by inverse iteration
    from the vector of ones (unit length, at most ``NULL_ITER`` steps), where that
    eigenvalue is real and the iteration has converged to it (``|K v - (v.K v) v| <=
    1e-6 |K v|``, relative to the size of ``K``); an empty vector otherwise (a complex
    pair nearest zero)."""
    m = K.shape[0]
    lut, piv, info = lu_factor(K)
    if info != 0:
        return np.zeros(0)
    v = np.ones(m) / np.sqrt(m)
    Kv = np.empty(m)
    for it in range(NULL_ITER):
        v = lu_solve(lut, piv, v)
        v /= np.sqrt(np.sum(v * v))
        if it < 5:
            continue
        _matvec(K, v, Kv)
        lam = np.sum(v * Kv)
        err = 0.0
        for i in range(m):
            err = max(err, abs(Kv[i] - lam * v[i]))
        if err <= 1e-6 * max(_max_abs(Kv), 1e-12 * _max_abs(K)):
            return v
    return np.zeros(0)


def _fold_newton(kern, nl, x0, v0, p, max_iter, speed_tol):
    """Newton's method on the fold system (``railhunt.linear.fold``) from the coordinates of
    ``x0`` (rates zero), the null vector estimate ``v0`` (also the normalisation;
    empty: found by :func:`_null_estimate`, status ``NO_ESTIMATE`` where it cannot be)
    and the speed of ``p``: ``(x, V, status)``."""
    residual, jacobian, bilinear = _residual(kern), _jacobian(kern), _bilinear(kern)
    n = x0.shape[0]
    m = n // 2
    x = _at_rest(x0)
    pz = p.copy()
    V = p[p.shape[0] - 1]
    J = np.empty((n, n))
    if v0.shape[0] == 0:  # the estimate: the real eigenvector of J_qq nearest zero
        jacobian(x, pz, J)
        v = _null_estimate(J[m:, :m].copy())
        if v.shape[0] == 0:
            return x, V, NO_ESTIMATE
    else:
        v = v0.copy()
    c = v.copy()
    f = np.empty(n)
    full_v = np.zeros(n)
    zero = np.zeros(n)
    r = np.empty(2 * m + 1)
    K = np.empty((2 * m + 1, 2 * m + 1))
    col = np.empty(n)
    df, dJv, unused = np.empty(n), np.empty(n), np.empty(n)
    for _ in range(max_iter):
        pz[pz.shape[0] - 1] = V
        residual(x, pz, f)
        jacobian(x, pz, J)
        for i in range(m):
            full_v[i] = v[i]
        cv = 0.0
        for i in range(m):
            s = 0.0
            for k in range(m):
                s += J[m + i, k] * v[k]
            r[i] = f[m + i]
            r[m + i] = s
            cv += c[i] * v[i]
        r[2 * m] = cv - 1.0
        if not _all_finite(r):
            return x, V, NOT_FINITE
        K[:, :] = 0.0
        _speed_derivatives(residual, jacobian, x, pz, full_v, zero, df, dJv, unused)
        for i in range(m):
            for k in range(m):
                K[i, k] = J[m + i, k]
                K[m + i, m + k] = J[m + i, k]
            K[i, 2 * m] = df[m + i]
            K[m + i, 2 * m] = dJv[m + i]
            K[2 * m, m + i] = c[i]
        for k in nl:
            if k < m:
                _b_column(bilinear, x, pz, k, full_v, col)
                for i in range(m):
                    K[m + i, k] = col[m + i]
        if not _all_finite(K):
            return x, V, SINGULAR
        lut, piv, info = lu_factor(K)
        if info != 0:
            return x, V, SINGULAR
        d = lu_solve(lut, piv, r)
        for i in range(m):
            v[i] -= d[m + i]
        V -= d[2 * m]
        if not (np.isfinite(V) and V > 0):
            break
        if _step_coordinates(x, d, m) and abs(d[2 * m]) <= speed_tol:
            return x, V, OK
    return x, V, NOT_CONVERGED


fold_newton = _entry(types.Tuple((F8V, types.float64, types.int64))(
    I8V, I8V, F8V, F8V, F8V, types.int64, types.float64),
    _fold_newton)


# --- where a validity flag is first raised ------------------------------------------------

FLANGE = 0     # g = |y_k| - delta, y_k = x[index] the wheelset's lateral displacement
SATURATED = 1  # g = beta_k - 3, beta_k = beta(x)[index] the wheelset's creep


@register_jitable
def _flag_value(beta, x, p, kind, index, sign, delta, tmp):
    if kind == FLANGE:
        return sign * x[index] - delta
    beta(x, p, tmp)
    return tmp[index] - 3.0


@register_jitable
def _flag_measure(beta, x, p, kind, lateral, delta, tmp):
    """The flag's measure over every wheelset (``railhunt.linear.search.flag_metric``):
    the largest ``|y|`` less the clearance, or the largest beta less 3."""
    out = -np.inf
    if kind == FLANGE:
        for i in lateral:
            out = max(out, abs(x[i]) - delta)
        return out
    beta(x, p, tmp)
    for v in tmp:
        out = max(out, v - 3.0)
    return out


@register_jitable
def _equilibrium_at(residual, jacobian, x0, p, tol):
    """The equilibrium at ``p`` by Newton's method from ``x0`` (rates zero) to
    ``max |f| <= tol``, for a start within a few thousandths of a km/h of it; an empty
    vector where six iterations do not reach it."""
    n = x0.shape[0]
    m = n // 2
    x = _at_rest(x0)
    f = np.empty(n)
    J = np.empty((n, n))
    for _ in range(6):
        residual(x, p, f)
        worst = 0.0
        for i in range(m, n):
            worst = max(worst, abs(f[i]))
        if worst <= tol:
            return x
        jacobian(x, p, J)
        lut, piv, info = lu_factor(J[m:, :m].copy())
        if info != 0:
            break
        d = lu_solve(lut, piv, f[m:].copy())
        for i in range(m):
            x[i] -= d[i]
    return np.zeros(0)


def _flag_check(kern, x, p, kind, lateral, delta, n_beta, dv, tol):
    """The flag's measure on the equilibria at the speed of ``p`` less and plus
    ``dv`` (m/s), continued from ``x`` (``nan`` where one is not found)."""
    residual, jacobian, beta = _residual(kern), _jacobian(kern), _beta(kern)
    tmp = np.empty(max(n_beta, 1))
    last = p.shape[0] - 1
    out = np.full(2, np.nan)
    for s in range(2):
        pz = p.copy()
        pz[last] = p[last] + (2 * s - 1) * dv
        xe = _equilibrium_at(residual, jacobian, x, pz, tol)
        if xe.shape[0] > 0:
            out[s] = _flag_measure(beta, xe, pz, kind, lateral, delta, tmp)
    return out


flag_check = _entry(F8V(I8V, F8V, F8V, types.int64, I8V, types.float64, types.int64,
                      types.float64, types.float64), _flag_check)


def _flag_newton(kern, x0, p, kind, index, sign, delta, n_beta, max_iter, speed_tol):
    """Newton's method on the equilibrium and one wheelset's flag condition ``g = 0``
    (``FLANGE`` or ``SATURATED``: ``railhunt.linear.search.flag_metric`` for that
    wheelset) in the coordinates and the speed, from ``x0`` at the speed of ``p``;
    ``g``'s derivatives and the speed column by central differences:
    ``(x, V, status)``."""
    residual, jacobian, beta = _residual(kern), _jacobian(kern), _beta(kern)
    n = x0.shape[0]
    m = n // 2
    x = _at_rest(x0)
    pz = p.copy()
    last = p.shape[0] - 1
    V = p[last]
    f, f1, f2 = np.empty(n), np.empty(n), np.empty(n)
    J = np.empty((n, n))
    tmp = np.empty(max(n_beta, 1))
    r = np.empty(m + 1)
    K = np.zeros((m + 1, m + 1))
    for _ in range(max_iter):
        pz[last] = V
        residual(x, pz, f)
        jacobian(x, pz, J)
        g = _flag_value(beta, x, pz, kind, index, sign, delta, tmp)
        for i in range(m):
            r[i] = f[m + i]
        r[m] = g
        if not _all_finite(r):
            return x, V, NOT_FINITE
        h = 1e-6 * max(1.0, abs(V))
        pz[last] = V + h
        residual(x, pz, f1)
        g1 = _flag_value(beta, x, pz, kind, index, sign, delta, tmp)
        pz[last] = V - h
        residual(x, pz, f2)
        g2 = _flag_value(beta, x, pz, kind, index, sign, delta, tmp)
        pz[last] = V
        for i in range(m):
            for k in range(m):
                K[i, k] = J[m + i, k]
            K[i, m] = (f1[m + i] - f2[m + i]) / (2 * h)
        K[m, m] = (g1 - g2) / (2 * h)
        for k in range(m):
            if kind == FLANGE:
                K[m, k] = sign if k == index else 0.0
            else:
                e = 1e-7 * max(1e-3, abs(x[k]))
                xk = x[k]
                x[k] = xk + e
                a = _flag_value(beta, x, pz, kind, index, sign, delta, tmp)
                x[k] = xk - e
                b = _flag_value(beta, x, pz, kind, index, sign, delta, tmp)
                x[k] = xk
                K[m, k] = (a - b) / (2 * e)
        if not _all_finite(K):
            return x, V, SINGULAR
        lut, piv, info = lu_factor(K)
        if lu_singular(lut, info):
            return x, V, SINGULAR
        d = lu_solve(lut, piv, r)
        small = _step_coordinates(x, d, m)
        V -= d[m]
        if not (np.isfinite(V) and V > 0):
            return x, V, LEFT
        if small and abs(d[m]) <= speed_tol:
            return x, V, OK
    return x, V, NOT_CONVERGED


flag_newton = _entry(types.Tuple((F8V, types.float64, types.int64))(
    I8V, F8V, F8V, types.int64, types.int64, types.float64, types.float64, types.int64,
    types.int64, types.float64), _flag_newton)
