"""The equilibrium solver, compiled (numba, cached across runs): damped Newton with the
exact Jacobian, its line search and the step across a flange kink.

:func:`newton` is the solver of :func:`railhunt.linear.analysis.equilibrium`; its
compiled core :func:`_newton` is also the march's (:mod:`railhunt.linear.march`) and
the continuation guard's (:mod:`railhunt.linear.probes`). The plain LU factorisation
here (:func:`_lu`, real or complex) serves the eigenvalue derivative of
:mod:`railhunt.linear.eigenblock` too.

The entry points of this module, :mod:`railhunt.linear.eigenblock` and
:mod:`railhunt.linear.march` take the kernels as their compiled addresses
(:func:`kernels`), so each compiles once per machine, serves every generated module and
costs nothing to call from Python beyond its work.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

# the kernels arrive as their compiled addresses and are cast to function types in
# compiled code (a dispatcher argument costs some 45 us per kernel and call in unboxing,
# the whole work of a converged Newton solve)
from railhunt.model.compiled import F8M, F8V, _jacobian, _on_first_call, _residual, kernels_of

I8V = types.int64[::1]
#: the kernels the entry points take (:func:`kernels`)
KINDS = ("residual", "jacobian", "beta")


def kernels(k):
    """The kernels of ``k`` (:class:`railhunt.model.kernels.Kernels`) as the entry points
    of this module, :mod:`railhunt.linear.eigenblock` and :mod:`railhunt.linear.march`
    take them: an int64 array of their compiled addresses (found once per model).

    Raises:
        TypeError: a kernel is not a numba function (the generated ones are).
    """
    kern = kernels_of(k, KINDS)
    if isinstance(kern, tuple):
        raise TypeError(f"the residual kernel of {k.name} is not compiled: the march and "
                        "the equilibrium solver take numba functions")
    return kern


# the outcome of newton()
CONVERGED, NO_DESCENT, NOT_CONVERGED, NONFINITE_RESIDUAL, NONFINITE_JACOBIAN = range(5)

#: equilibrium tolerance on max |f_i| / g (accelerations scaled by gravity) ...
RESIDUAL_TOL = 1e-10
#: ... or on max |f_i| relative to the largest terms being balanced, where those are so
#: large that round-off alone exceeds RESIDUAL_TOL (see :func:`railhunt.linear.analysis.equilibrium`)
RELATIVE_TOL = 1e-13
#: smallest damping factor of a Newton step before the solve is declared failed
MIN_STEP = 1.0 / 256


@njit(cache=True)
def _copy(dst, src):
    """``dst[:] = src`` for vectors (plain loops compile faster than array expressions:
    the march's cold compile is most of a cold search's)."""
    for i in range(src.size):
        dst[i] = src[i]


@njit(cache=True)
def _fill(dst, value):
    for i in range(dst.size):
        dst[i] = value


@njit(cache=True)
def _scaled(f, n, g):
    top = 0.0
    for i in range(n, f.size):
        a = abs(f[i])
        if a != a:
            return np.nan
        if a > top:
            top = a
    return top / g


@njit(cache=True)
def _lu(A, piv):
    """LU factorisation with partial pivoting of ``A`` in place (real or complex);
    False where a pivot is zero or not finite (a singular matrix)."""
    n = A.shape[0]
    for k in range(n):
        best, r = -1.0, k
        for i in range(k, n):
            a = abs(A[i, k])
            if a > best:
                best, r = a, i
        if not (best > 0.0 and math.isfinite(best)):
            return False
        piv[k] = r
        if r != k:
            for j in range(n):
                A[k, j], A[r, j] = A[r, j], A[k, j]
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            A[i, k] *= inv
            l = A[i, k]
            if l != 0:
                for j in range(k + 1, n):
                    A[i, j] -= l * A[k, j]
    return True


@njit(cache=True)
def _lu_solve(A, piv, b):
    """Solve ``A x = b`` in place in ``b`` from :func:`_lu`'s factors."""
    n = A.shape[0]
    for k in range(n):
        r = piv[k]
        if r != k:
            b[k], b[r] = b[r], b[k]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= A[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= A[i, j] * b[j]
        b[i] = s / A[i, i]


@njit(cache=True)
def _lu_solve_transposed(A, piv, b):
    """Solve ``A^T x = b`` in place in ``b`` from :func:`_lu`'s factors
    (``P A = L U``, so ``A^T = U^T L^T P``)."""
    n = A.shape[0]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= A[j, i] * b[j]
        b[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= A[j, i] * b[j]
        b[i] = s
    for k in range(n - 1, -1, -1):
        r = piv[k]
        if r != k:
            b[k], b[r] = b[r], b[k]


@njit(cache=True)
def _newton(residual, jacobian, x, p, n, g, max_iter, f, J, flange):
    """Damped Newton solve of ``f(x) = 0`` over the coordinates ``x[:n]`` (rates zero),
    in place, as :func:`railhunt.linear.analysis.equilibrium` states it (its convergence test,
    line search, flange kink step and failures): the one equilibrium solver. ``flange`` is
    empty for tread contact, else the index of ``delta`` in ``p`` followed by the
    wheelsets' lateral coordinates (``railhunt.linear.analysis.Workspace.flange``).

    Returns:
        (outcome, scaled residual, iterations): ``CONVERGED``, ``NO_DESCENT``,
        ``NOT_CONVERGED``, ``NONFINITE_RESIDUAL`` or ``NONFINITE_JACOBIAN``.
    """
    for i in range(n, x.size):
        x[i] = 0.0
    residual(x, p, f)
    res = _scaled(f, n, g)
    if not math.isfinite(res):
        return NONFINITE_RESIDUAL, res, 0
    trial = np.empty(x.size)
    _copy(trial, x)
    dq = np.empty(n)
    A = np.empty((n, n))
    piv = np.empty(n, dtype=np.int64)
    for it in range(max_iter + 1):
        converged = res <= RESIDUAL_TOL
        if not converged:
            jacobian(x, p, J)
            terms = 0.0
            for i in range(n):
                s = 0.0
                for j in range(n):
                    s += abs(J[n + i, j]) * abs(x[j])
                # non-finite exactly when a Jacobian entry is (inf * 0 is NaN)
                if not math.isfinite(s):
                    return NONFINITE_JACOBIAN, res, it
                if s > terms:
                    terms = s
            terms /= g
            converged = res <= RELATIVE_TOL * terms
        if converged:
            return CONVERGED, res, it
        if it == max_iter:
            break
        for i in range(n):
            for j in range(n):
                A[i, j] = J[n + i, j]
        for i in range(n):
            dq[i] = -f[n + i]
        if not _lu(A, piv):
            break  # singular
        _lu_solve(A, piv, dq)
        finite = True
        for i in range(n):
            finite = finite and math.isfinite(dq[i])
        if not finite:
            break
        new = _line_search(residual, x, p, n, g, dq, trial, res, f)
        if new < 0.0:
            if flange.size:
                new = _kink_step(residual, jacobian, x, p, n, g, dq, trial, res, f, J,
                                 flange, A, piv)
            if new < 0.0:
                residual(x, p, f)
                return NO_DESCENT, res, it
        for i in range(n):
            x[i] = trial[i]
        res = new
    return NOT_CONVERGED, res, max_iter


@njit(cache=True)
def _kink_step(residual, jacobian, x, p, n, g, dq, trial, res, f, J, flange, A, piv):
    """A step across the first flange kink ``|y| = delta`` that ``dq`` meets within its
    length: the point just past the kink (a wheelset on its way out that the step leaves
    on the boundary put strictly past it), else the damped Newton step from there with
    the Jacobian there, the far side's (the near side's Jacobian is close to singular
    where its branch would fold beyond the boundary, so its step says little about the
    far side). Written into ``trial``; its scaled residual returned, or -1 where ``dq``
    meets no kink or neither candidate descends."""
    delta = p[flange[0]]
    frac = np.inf
    for j in range(1, flange.size):
        i = flange[j]
        if dq[i] != 0.0:
            for edge in (delta, -delta):
                t = (edge - x[i]) / dq[i]
                if math.isfinite(t) and 0.0 <= t < 1.0 and t < frac:
                    frac = t
    if frac == np.inf:
        return -1.0
    step = frac * (1.0 + 1e-9)
    for i in range(x.size):
        trial[i] = x[i]
    for i in range(n):
        trial[i] = x[i] + step * dq[i]
    for j in range(1, flange.size):  # a wheelset leaving that the step leaves on the boundary
        i = flange[j]
        y = trial[i]
        if abs(y) >= delta * (1.0 - 1e-9) and y * dq[i] > 0.0:
            trial[i] = math.copysign(max(abs(y), delta * (1.0 + 1e-9)), y)
    residual(trial, p, f)
    new = _scaled(f, n, g)
    if math.isfinite(new) and new <= (1.0 - 1e-4 * step) * res:
        return new
    jacobian(trial, p, J)
    for i in range(n):
        for j in range(n):
            A[i, j] = J[n + i, j]
    dk = np.empty(n)
    for i in range(n):
        dk[i] = -f[n + i]
    if not _lu(A, piv):
        return -1.0
    _lu_solve(A, piv, dk)
    for i in range(n):
        if not math.isfinite(dk[i]):
            return -1.0
    return _line_search(residual, trial.copy(), p, n, g, dk, trial, res, f)


@njit(cache=True)
def _line_search(residual, x, p, n, g, dq, trial, res, f):
    """The longest of the steps ``x + s dq`` (coordinates), ``s = 1, 1/2, ... MIN_STEP``,
    whose scaled residual is at most ``(1 - 1e-4 s) res``: written into ``trial``, its
    residual returned (-1 if none descends; :func:`railhunt.linear.analysis._line_search`)."""
    s = 1.0
    while s >= MIN_STEP:
        for i in range(n):
            trial[i] = x[i] + s * dq[i]
        residual(trial, p, f)
        new = _scaled(f, n, g)
        if math.isfinite(new) and new <= (1.0 - 1e-4 * s) * res:
            return new
        s *= 0.5
    return -1.0


@_on_first_call(types.Tuple((types.int64, types.float64, types.int64))(
    I8V, F8V, F8V, types.int64, types.float64, types.int64, F8V, F8M, I8V))
def newton(kern, x, p, n, g, max_iter, f, J, flange):
    """:func:`_newton` with the kernels ``kern`` (:func:`kernels`): the equilibrium
    solver of :func:`railhunt.linear.analysis.equilibrium`, and of the march inside it."""
    return _newton(_residual(kern), _jacobian(kern), x, p, n, g, max_iter, f, J, flange)
