"""The function of Polach's creep law the generated kernels call: ``H(z)`` and its
derivatives.

Polach's factor (docs/creep.md) is ``c = (kA / (1 + kA^2 s) + kS H(kS^2 s)) / 2`` with
``H(z) = arctan(sqrt(z)) / sqrt(z)`` (``H(0) = 1``), ``z >= 0``. The kernels of the
Polach models take ``H`` and its first three derivatives in ``z`` from
:func:`atan_ratio` (derivation.forces.AtanRatio, printed as a call of it), one compiled
function for every wheel of every kernel, where writing its two branches into each
kernel would make them a quarter larger to compile.

Below :data:`SERIES_BELOW` it sums ``H``'s series ``sum_m (-z)^m / (2m + 1)``
differentiated term by term (the closed form is 0/0 at ``z = 0`` and its n-th
derivative loses about ``z^-n`` of round-off near it); above, the closed form and the
recurrence from ``H + 2 z H' = 1 / (1 + z)``, differentiated n times::

    H^(n+1) = ((-1)^n n! (1 + z)^-(n+1) - (2n + 1) H^(n)) / (2 z)

The symbolic twin of this function is ``derivation.forces.atan_ratio`` (the same
switch and series, the closed form by SymPy), which the tests compare it with.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: below this z the series is summed
SERIES_BELOW = 0.05
#: terms of H's series kept (z^0 .. z^(N-1)): the first one left out is below 1e-17 of
#: the third derivative at the switch
SERIES_TERMS = 16
#: the highest derivative the kernels take (the trilinear form's)
ORDER = 3


def _series_coefficients() -> np.ndarray:
    """Row n: the coefficients of H^(n)'s series in ascending powers of z."""
    out = np.zeros((ORDER + 1, SERIES_TERMS))
    for n in range(ORDER + 1):
        for m in range(n, SERIES_TERMS):
            falling = math.perm(m, n)  # m (m - 1) ... (m - n + 1)
            out[n, m - n] = (-1) ** m * falling / (2 * m + 1)
    return out


COEFFICIENTS = _series_coefficients()


@njit(cache=True)
def atan_ratio(n, z):
    """The ``n``-th derivative (0 to 3) of ``H(z) = arctan(sqrt(z)) / sqrt(z)`` at
    ``z >= 0``."""
    if z < SERIES_BELOW:
        total = 0.0
        for j in range(SERIES_TERMS - n - 1, -1, -1):
            total = total * z + COEFFICIENTS[n, j]
        return total
    root = math.sqrt(z)
    h = math.atan(root) / root
    q = 1.0 / (1.0 + z)
    term = q  # (-1)^k k! (1 + z)^-(k+1)
    for k in range(n):
        h = (term - (2 * k + 1) * h) / (2.0 * z)
        term *= -(k + 1) * q
    return h
