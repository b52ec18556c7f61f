"""Kernel types for compiled algorithms that take the generated kernels as arguments.

A numba function that receives a generated kernel as an ordinary argument is typed by
the kernel's dispatcher, which differs in every process: its disk cache misses on every
run and grows by one entry each time (numba 0.68, measured). Declaring the argument as
a first-class function type with the kernel's exact signature, and compiling the
algorithm eagerly with that signature, gives a stable cache key: the algorithm compiles
once per machine, and one compiled algorithm serves every generated module.

Use::

    from numba import njit, types
    from railhunt.compiled import F8V, F8M, RESIDUAL, JACOBIAN

    @njit(types.float64(RESIDUAL, JACOBIAN, F8V, F8V), cache=True)
    def newton(residual, jacobian, x, p): ...

    newton(k.residual, k.jacobian, x, p)    # k = railhunt.kernels.load(...)

Arrays passed in must match the signature: float64, C-contiguous
(``np.ascontiguousarray(a, dtype=float)``). The kernel is called through a pointer (it
is not inlined); the kernels are large, so the call costs nothing measurable.
"""

from __future__ import annotations

from numba import types

#: a C-contiguous float64 vector and matrix
F8V = types.float64[::1]
F8M = types.float64[:, ::1]

#: ``residual(x, p, out)``, ``beta(x, p, out)``, ``creep_norms(x, p, out)``
RESIDUAL = types.FunctionType(types.void(F8V, F8V, F8V))
#: ``jacobian(x, p, out)``, ``dfdp(x, p, out)``: out a matrix
JACOBIAN = types.FunctionType(types.void(F8V, F8V, F8M))
#: ``B(x, p, u, v, out)``
BILINEAR = types.FunctionType(types.void(F8V, F8V, F8V, F8V, F8V))
#: ``C(x, p, u, v, w, out)``
TRILINEAR = types.FunctionType(types.void(F8V, F8V, F8V, F8V, F8V, F8V))
#: ``djvdp(x, p, v, out)``: out a matrix
DJVDP = types.FunctionType(types.void(F8V, F8V, F8V, F8M))
