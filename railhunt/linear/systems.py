"""The shared ground of the compiled Hopf, fold and flag systems and the continuation's
guard (:mod:`railhunt.linear.hopfsystem`, :mod:`railhunt.linear.foldsystem`,
:mod:`railhunt.linear.probes`): their entry points, status codes, LU factorisation and
small helpers.

Every entry point takes the generated kernels (by address, called as
:mod:`railhunt.model.compiled`'s function types) and is compiled with an explicit
signature at its first call and cached (:class:`railhunt.model.compiled._entry`), so it
compiles once per machine, only if used, and serves every generated module. Linear
algebra is LAPACK's ``getrf`` (numba's binding of scipy's LAPACK, single-threaded) with
the triangular solves written out; matrix-vector products are loops, never threaded
numpy.

The same source runs as plain Python on kernels that are not compiled (the tests'
normal forms, written in numpy): :func:`run` picks the compiled or the Python version
from the kernels it is given, so there is one algorithm, not two.

Each entry point returns a status code with its results (``OK`` and the failures
below); the callers turn failures into errors.

numba's cache checks only the source file of a cached function: the helpers here are
compiled into the entry points of the modules above, so after changing this file clear
their caches (``find railhunt -name __pycache__ -exec rm -r {} +``) before measuring.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg.lapack as lapack
from numba import types
from numba.core.errors import TypingError
from numba.extending import overload, register_jitable
from numba.np.linalg import F_INT_nbtype, F_INT_nptype

from railhunt.model.compiled import kernels_of

# the status of every entry point's result
OK = 0
NOT_FINITE = 1      # the residual is not finite
SINGULAR = 2        # the Newton matrix is singular (or not finite)
NOT_CONVERGED = 3   # no convergence in the iterations allowed
LEFT = 4            # the iterate left the valid region (V or w not positive)
JORDAN = 5          # the adjoint eigenvector is orthogonal to q
NO_ESTIMATE = 6     # no real eigenvector of J_qq nearest zero to start the fold from

#: a pivot below this times the largest is a singular matrix (a double crossing, or a
#: crossing where the equilibrium branch folds)
PIVOT_TOL = 1e-14

I8V = types.int64[::1]
C16V = types.complex128[::1]


# --- LU factorisation: LAPACK getrf, in compiled code and in Python --------------------

def lu_factor(a):
    """The LU factorisation of a square matrix (real or complex) as ``(lut, piv,
    info)``: ``lut`` holds L and U transposed (``lut[j, i]`` is entry ``(i, j)`` of the
    combined factors, as LAPACK leaves them in column-major order), ``piv`` the row
    interchanges (0-based), ``info`` LAPACK's (``> 0``: an exactly zero pivot)."""
    fn = lapack.zgetrf if np.iscomplexobj(a) else lapack.dgetrf
    lu, piv, info = fn(a)
    return np.ascontiguousarray(lu.T), piv.astype(np.int64), int(info)


#: LAPACK's type codes of getrf, by dtype
_GETRF_KIND = {types.float64: ord("d"), types.complex128: ord("z")}


def _getrf(dtype):
    """numba's binding of LAPACK's ``?getrf`` (the helper library's ``numba_xxgetrf``,
    which takes the type code first) for matrices of ``dtype``."""
    return types.ExternalFunction("numba_xxgetrf", types.intc(
        types.char, types.intp, types.intp, types.CPointer(dtype), types.intp,
        types.CPointer(F_INT_nbtype)))


@overload(lu_factor)
def _lu_factor_compiled(a):
    if a.dtype not in _GETRF_KIND:
        raise TypingError(f"lu_factor: float64 or complex128 matrices, not {a.dtype}")
    getrf, kind = _getrf(a.dtype), _GETRF_KIND[a.dtype]

    def impl(a):
        n = a.shape[0]
        buf = np.empty((n, n), dtype=a.dtype)
        for i in range(n):
            for j in range(n):
                buf[j, i] = a[i, j]
        ipiv = np.empty(n, dtype=F_INT_nptype)
        info = getrf(kind, n, n, buf.ctypes, n, ipiv.ctypes)
        piv = np.empty(n, dtype=np.int64)
        for i in range(n):
            piv[i] = ipiv[i] - 1
        return buf, piv, int(info)
    return impl


@register_jitable
def lu_singular(lut, info):
    """Whether a factorisation is singular: an exactly zero pivot, a non-finite one,
    or one below ``PIVOT_TOL`` times the largest."""
    if info != 0:
        return True
    n = lut.shape[0]
    lo, hi = np.inf, 0.0
    for i in range(n):
        d = abs(lut[i, i])
        if not np.isfinite(d):
            return True
        lo, hi = min(lo, d), max(hi, d)
    return lo <= PIVOT_TOL * hi


@register_jitable
def lu_solve(lut, piv, b):
    """``x`` with ``A x = b`` from :func:`lu_factor` of ``A`` (``b`` of the result's
    type: complex for a complex factorisation)."""
    n = lut.shape[0]
    x = b.copy()
    for i in range(n):
        k = piv[i]
        if k != i:
            x[i], x[k] = x[k], x[i]
    for k in range(n):  # L, unit lower: L[i, k] = lut[k, i]
        xk = x[k]
        for i in range(k + 1, n):
            x[i] -= lut[k, i] * xk
    for k in range(n - 1, -1, -1):  # U: U[i, k] = lut[k, i]
        x[k] /= lut[k, k]
        xk = x[k]
        for i in range(k):
            x[i] -= lut[k, i] * xk
    return x


@register_jitable
def lu_solve_transposed(lut, piv, b):
    """``y`` with ``A^T y = b`` (real) from :func:`lu_factor` of ``A = P L U``."""
    n = lut.shape[0]
    y = b.copy()
    for i in range(n):  # U^T w = b: (U^T)[i, k] = lut[i, k]
        s = y[i]
        for k in range(i):
            s -= lut[i, k] * y[k]
        y[i] = s / lut[i, i]
    for i in range(n - 1, -1, -1):  # L^T v = w
        s = y[i]
        for k in range(i + 1, n):
            s -= lut[i, k] * y[k]
        y[i] = s
    for i in range(n - 1, -1, -1):  # y = P v
        k = piv[i]
        if k != i:
            y[i], y[k] = y[k], y[i]
    return y


# --- small helpers -------------------------------------------------------------------

@register_jitable
def _max_abs(a):
    m = 0.0
    for v in a.ravel():
        if abs(v) > m:
            m = abs(v)
    return m


@register_jitable
def _all_finite(a):
    for v in a.ravel():
        if not np.isfinite(v):
            return False
    return True


@register_jitable
def _b_column(bilinear, x, p, j, v, out):
    """``B(e_j, v)``."""
    e = np.zeros(x.shape[0])
    e[j] = 1.0
    bilinear(x, p, e, v, out)


@register_jitable
def _speed_derivatives(residual, jacobian, x, p, qr, qi, df, dJqr, dJqi):
    """``df/dV`` and ``d(J q)/dV`` (``q = qr + i qi``) by central differences in the
    speed, relative step 1e-6 (``railhunt.linear.hopf.Forms.speed_derivatives``)."""
    n = x.shape[0]
    V = p[p.shape[0] - 1]
    h = 1e-6 * max(1.0, abs(V))
    up, down = p.copy(), p.copy()
    up[up.shape[0] - 1] = V + h
    down[down.shape[0] - 1] = V - h
    f1, f2 = np.empty(n), np.empty(n)
    residual(x, up, f1)
    residual(x, down, f2)
    J1, J2 = np.empty((n, n)), np.empty((n, n))
    jacobian(x, up, J1)
    jacobian(x, down, J2)
    for i in range(n):
        df[i] = (f1[i] - f2[i]) / (2 * h)
        a, b = 0.0, 0.0
        for j in range(n):
            d = (J1[i, j] - J2[i, j]) / (2 * h)
            a += d * qr[j]
            b += d * qi[j]
        dJqr[i], dJqi[i] = a, b


@register_jitable
def _at_rest(x0):
    """A copy of the state ``x0`` with its rates (the second half) zero."""
    x = x0.copy()
    m = x.shape[0] // 2
    x[m:] = 0.0
    return x


@register_jitable
def _step_coordinates(x, d, m):
    """``x[:m] -= d[:m]`` (a Newton step in the coordinates); whether the step was
    below 1e-12 of the coordinates' size (or of 1)."""
    dmax, xmax = 0.0, 0.0
    for i in range(m):
        x[i] -= d[i]
        dmax = max(dmax, abs(d[i]))
        xmax = max(xmax, abs(x[i]))
    return dmax <= 1e-12 * max(1.0, xmax)


# --- choosing the compiled or the Python version ----------------------------------------

def run(fn, k, kinds: tuple[str, ...], *args):
    """``fn`` (a compiled entry point, a :class:`railhunt.model.compiled._entry`) on the
    kernels ``kinds`` of ``k``: compiled for compiled kernels, its Python source
    otherwise."""
    kern = kernels_of(k, kinds)
    if isinstance(kern, tuple):
        return fn.py_func(kern, *args)
    return fn(kern, *args)
