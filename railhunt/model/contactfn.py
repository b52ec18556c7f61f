"""The profile contact's table as the generated kernels read it.

With ``--contact profile`` the contact functions of each wheelset (docs/contact.md, "The
vehicle on the profiles": the rolling radii less ``r0``, the contact angles, the wheelset roll) are
functions of its lateral displacement ``y``, computed from the profiles
(:mod:`railhunt.wheelrail.vehicle`) and passed to the kernels inside the parameter
vector: after every kernel parameter but the speed, which stays the last element. One
generated model serves every profile; this one compiled function evaluates every table.

Layout from ``base`` (the number of kernel parameters less one)::

    p[base]      m, the number of intervals (a float)
    p[base + 1]  y0, the first breakpoint (m)
    p[base + 2]  h, the breakpoint spacing (m)
    p[base + 3 + (k m + i) 6 + j]   coefficient j of function k on interval i

Each function is a quintic polynomial on each interval, in ``u = (y - y_i) / h``
(ascending powers): four times continuously differentiable (a quintic spline), so the
kernels' derivatives up to the trilinear form's are continuous. Beyond the table the
function continues as its tangent at the end (value and slope; higher derivatives 0):
a wheelset out there is outside the table's range, which the commands report.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: functions of a wheelset in the table, in the order of derivation.forces.PROFILE_FUNCTIONS
FUNCTIONS = ("r_L", "r_R", "delta_L", "delta_R", "phi_w")
#: polynomial degree on each interval
DEGREE = 5
HEADER = 3


@njit(cache=True)
def contact_function(p, base, k, n, y):
    """The ``n``-th derivative in ``y`` (m) of contact function ``k`` of the table that
    starts at ``p[base]``."""
    if p.shape[0] < base + HEADER + 2:
        return np.nan  # no table in p: a profile law called without one gives NaN
    m = int(p[base])
    y0 = p[base + 1]
    h = p[base + 2]
    t = (y - y0) / h
    outside = 0.0
    if t < 0.0:
        i, u, outside = 0, 0.0, y - y0
    elif t > m:
        i, u, outside = m - 1, 1.0, y - (y0 + m * h)
    else:
        i = min(int(t), m - 1)
        u = t - i
    c = base + HEADER + (k * m + i) * (DEGREE + 1)
    if outside != 0.0:
        if n >= 2:
            return 0.0
        slope = 0.0
        for j in range(DEGREE, 0, -1):
            slope = slope * u + j * p[c + j]
        slope /= h
        if n == 1:
            return slope
        value = 0.0
        for j in range(DEGREE, -1, -1):
            value = value * u + p[c + j]
        return value + slope * outside
    # d^n/du^n of sum_j c_j u^j by Horner, then divided by h^n
    total = 0.0
    for j in range(DEGREE, n - 1, -1):
        f = 1.0
        for r in range(n):
            f *= j - r
        total = total * u + f * p[c + j]
    return total / h**n


def pack(y0: float, h: float, coefficients: np.ndarray) -> np.ndarray:
    """The table's part of the parameter vector: ``coefficients`` of shape
    (len(FUNCTIONS), m, DEGREE + 1) on ``m`` intervals from ``y0`` every ``h`` (m)."""
    c = np.asarray(coefficients, dtype=float)
    if c.ndim != 3 or c.shape[0] != len(FUNCTIONS) or c.shape[2] != DEGREE + 1:
        raise ValueError(f"table coefficients of shape {c.shape}: expected "
                         f"({len(FUNCTIONS)}, m, {DEGREE + 1})")
    return np.concatenate([[float(c.shape[1]), float(y0), float(h)], c.ravel()])
