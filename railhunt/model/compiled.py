"""Kernel types for compiled algorithms that take the generated kernels as arguments.

A numba function that receives a generated kernel as an ordinary argument is typed by
the kernel's dispatcher, which differs in every process: its disk cache misses on every
run and grows by one entry each time (numba 0.68, measured). Declaring the argument as
a first-class function type with the kernel's exact signature, and compiling the
algorithm eagerly with that signature, gives a stable cache key: the algorithm compiles
once per machine, and one compiled algorithm serves every generated module.

Use::

    from numba import njit, types
    from railhunt.model.compiled import F8V, F8M, RESIDUAL, JACOBIAN

    @njit(types.float64(RESIDUAL, JACOBIAN, F8V, F8V), cache=True)
    def newton(residual, jacobian, x, p): ...

    newton(k.residual, k.jacobian, x, p)    # k = railhunt.model.kernels.load(...)

Arrays passed in must match the signature: float64, C-contiguous
(``np.ascontiguousarray(a, dtype=float)``). The kernel is called through a pointer (it
is not inlined); the kernels are large, so the call costs nothing measurable.

Passing the dispatchers themselves costs 10 to 60 us per kernel and call in unboxing,
more than a Newton solve. So the compiled entry points of :mod:`railhunt.linear`
(``newton``, ``eigenblock``, ``march``; ``hopfsystem``, ``foldsystem``, ``probes``) take
the kernels as one int64 array of their compiled addresses (:func:`kernels_of`, found
once per model) and cast each to its function type in compiled code
(``_residual(kern)``, ...).

numba's cache checks only the source file of a cached function, not those of the
compiled functions it calls in other modules: the casts below are compiled into every
one of those entry points; ``railhunt.linear.newton``'s solver and LU into the
eigenvalue work of ``eigenblock``, the march and the probes; ``eigenblock``'s block
eigenvalues into the march and the probes; ``railhunt.linear.systems``'s helpers into
the Hopf, fold and flag systems and the probes. After changing this file or one of
those, clear the numba cache (``find . -name __pycache__ -exec rm -r {} +``) before
measuring.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.core.dispatcher import Dispatcher
from numba.experimental.function_type import _get_jit_address, _get_wrapper_address
from numba.extending import intrinsic, overload

from railhunt.model import jitcache

# before any compiled function is defined: railhunt's cache locators (stale code, folders)
jitcache.install()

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


# --- entry points: compiled with their signature at the first call ---------------------

class _entry:
    """An entry point: ``py_func`` compiled with the explicit signature ``sig`` (and
    cached on disk) at its first call, not at import, so a process compiles (or loads
    from numba's cache) only the entry points it uses: a cold ``critical`` run does not
    compile the continuation's, a test process that imports the shooting method but
    does not call it compiles none of it."""

    def __init__(self, sig, py_func):
        self.sig, self.py_func, self._compiled = sig, py_func, None
        functools.update_wrapper(self, py_func)

    def compile(self):
        """Compile (or load from numba's cache) now, without calling; the dispatcher."""
        if self._compiled is None:
            self._compiled = njit(self.sig, cache=True)(self.py_func)
        return self._compiled

    def __call__(self, *args):
        return (self._compiled if self._compiled is not None else self.compile())(*args)


def _on_first_call(signature):
    """:class:`_entry` as a decorator: ``@_on_first_call(signature)``."""
    return lambda fn: _entry(signature, fn)


# --- the kernels: passed as addresses, called as first-class functions ----------------
# (why: the module's docstring; measured 185 us of unboxing for three dispatchers)

_FTYPES = (RESIDUAL, JACOBIAN, BILINEAR, TRILINEAR, JACOBIAN, DJVDP, RESIDUAL)


def _function_cast(ftype):
    @intrinsic
    def cast(typingctx, c_addr, jit_addr):
        def codegen(context, builder, signature, args):
            sfunc = cgutils.create_struct_proxy(ftype)(context, builder)
            voidptr = context.get_value_type(types.voidptr)
            sfunc.c_addr = builder.inttoptr(args[0], voidptr)
            sfunc.py_addr = cgutils.get_null_value(voidptr)
            sfunc.jit_addr = builder.inttoptr(args[1], voidptr)
            return sfunc._getvalue()
        return ftype(types.int64, types.int64), codegen
    return cast


def _accessor(i: int):
    cast = _function_cast(_FTYPES[i])

    def get(kern):
        """Kernel ``i`` of the kernels ``kern`` (Python: a tuple of callables)."""
        return kern[i]

    @overload(get)
    def _get_compiled(kern):
        def impl(kern):
            return cast(kern[2 * i], kern[2 * i + 1])
        return impl
    return get


_residual, _jacobian, _bilinear, _trilinear, _dfdp, _djvdp, _beta = (
    _accessor(i) for i in range(7))


# --- the kernels of a model as addresses ------------------------------------------------

def compiled(k) -> bool:
    """Whether the kernels of ``k`` are numba functions (the generated ones are)."""
    return isinstance(k.residual, Dispatcher)


_KINDS = ("residual", "jacobian", "B", "C", "dfdp", "djvdp", "beta")
_ADDRESSES: dict[int, tuple[object, np.ndarray]] = {}


def kernels_of(k, kinds: tuple[str, ...]):
    """The kernels ``kinds`` of ``k`` as this module's entry points take them: for
    compiled kernels an int64 array of the addresses of each one's compiled code (two
    per kernel, in the order of ``_KINDS``; zero where not asked for, so a kernel no
    entry point needs is never compiled); for Python kernels a tuple of them.

    Raises:
        TypeError: compiled kernels of which one asked for is not a numba function.
    """
    if not compiled(k):
        return tuple(getattr(k, name, None) for name in _KINDS)
    cached = _ADDRESSES.get(id(k))
    if cached is None or cached[0] is not k:
        cached = (k, np.zeros(2 * len(_KINDS), dtype=np.int64))
        _ADDRESSES[id(k)] = cached
    addr = cached[1]
    for name in kinds:
        i = _KINDS.index(name)
        if addr[2 * i] == 0:
            sig = _FTYPES[i].signature
            fn = getattr(k, name)
            if not isinstance(fn, Dispatcher):
                raise TypeError(f"the {name} kernel of {k.name} is not compiled: compiled "
                                "code takes numba functions")
            # compiled (or loaded) under the key of a call from Python, the argument
            # types: given the whole signature numba compiles and caches it under
            # another key, so a kernel compiled by a call (warmup's plan, a Python
            # caller) would compile again in the next process that takes its address
            fn.compile(sig.args)
            addr[2 * i] = _get_wrapper_address(fn, sig)
            addr[2 * i + 1] = _get_jit_address(fn, sig)
    return addr
