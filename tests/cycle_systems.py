"""Compiled test systems for the limit-cycle tests, called as the generated kernels are
(residual(x, p, out), jacobian(x, p, out), the parameter last) and, like them, compiled
when first called or passed to a compiled algorithm (not when imported).

- The Bautin normal form ``r' = r (mu + r^2 - r^4)``, ``theta' = 1`` in Cartesian form,
  with four stable linear states beside it, in coordinates ``X = Q z`` (``Q`` a seeded
  random orthogonal matrix, so <q, q> = 1 and l1 keep their planar values): a Hopf
  point at ``mu = 0`` with ``l1 = 2`` (subcritical), cycles at
  ``r^2 = (1 +- sqrt(1 + 4 mu)) / 2``, their fold at ``mu = -1/4``, ``r = 1/sqrt(2)``,
  period ``2 pi``, non-trivial radial multiplier ``exp(2 r^2 (1 - 2 r^2) 2 pi)``.
- A linear oscillator ``x'' + x = 0`` beside damped states ``w' = -d w``, mixed by a
  seeded random invertible matrix: every orbit of the oscillator has period ``2 pi``,
  multipliers 1 (twice) and ``exp(-2 pi d)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

N = 6
_rng = np.random.default_rng(11)
Q = np.linalg.qr(_rng.normal(size=(N, N)))[0]
QT = Q.T.copy()
DAMPING = np.array([0.0, 0.0, 0.7, 1.3, 2.1, 3.4])
MIX = np.eye(N) + 0.3 * _rng.normal(size=(N, N))
MIX_INV = np.linalg.inv(MIX)


@njit(cache=True)
def bautin_residual(X, p, out):
    z = QT @ X
    r2 = z[0] ** 2 + z[1] ** 2
    g = p[-1] + r2 - r2 * r2
    fz = -DAMPING * z
    fz[0] = z[0] * g - z[1]
    fz[1] = z[1] * g + z[0]
    out[:] = Q @ fz


@njit(cache=True)
def bautin_jacobian(X, p, out):
    z = QT @ X
    r2 = z[0] ** 2 + z[1] ** 2
    g = p[-1] + r2 - r2 * r2
    dg = 2.0 * (1.0 - 2.0 * r2)  # d g / d r, divided by r
    Jz = np.diag(-DAMPING)
    Jz[0, 0] = g + dg * z[0] * z[0]
    Jz[0, 1] = dg * z[0] * z[1] - 1.0
    Jz[1, 0] = dg * z[1] * z[0] + 1.0
    Jz[1, 1] = g + dg * z[1] * z[1]
    out[:, :] = Q @ Jz @ QT


class Bautin:
    n_states = N
    residual = bautin_residual
    jacobian = bautin_jacobian
    #: the Hopf point: x = 0 at mu = 0, omega = 1, q of <q, q> = 1, l1 = 2
    q = Q @ (np.array([1.0, -1.0j, 0, 0, 0, 0]) / math.sqrt(2))
    l1 = 2.0

    @staticmethod
    def radius(U: np.ndarray) -> np.ndarray:
        """r at each node of an orbit (rows of U)."""
        z = U @ Q  # (Q^T x) for each row
        return np.hypot(z[:, 0], z[:, 1])


_A = np.diag(-DAMPING)
_A[0, 1], _A[1, 0] = -1.0, 1.0
OSCILLATOR_A = MIX @ _A @ MIX_INV


@njit(cache=True)
def oscillator_residual(X, p, out):
    out[:] = OSCILLATOR_A @ X


@njit(cache=True)
def oscillator_jacobian(X, p, out):
    out[:, :] = OSCILLATOR_A


class Oscillator:
    n_states = N
    residual = oscillator_residual
    jacobian = oscillator_jacobian

    @staticmethod
    def orbit(s: np.ndarray, amplitude: float = 1.0) -> np.ndarray:
        """The orbit x = cos t, y = sin t (scaled time s = t / 2 pi) in mixed coordinates."""
        z = np.zeros((len(s), N))
        z[:, 0] = amplitude * np.cos(2 * np.pi * s)
        z[:, 1] = amplitude * np.sin(2 * np.pi * s)
        return z @ MIX.T


def check_bautin_points(points) -> None:
    """Every plain point of a Bautin branch: stable exactly outside r^2 = 1/2, the
    trivial multiplier 1, the radial one exp(2 r^2 (1 - 2 r^2) 2 pi) (the rest
    exp(-2 pi d)); at least three points on each side of the fold."""
    inner = outer = 0
    for pt in points:
        if pt.special:
            continue
        r2 = float(np.mean(Bautin.radius(pt.orbit.U) ** 2))
        assert pt.stable == (r2 > 0.5)
        inner += r2 < 0.5
        outer += r2 > 0.5
        radial = math.exp(2 * r2 * (1 - 2 * r2) * 2 * math.pi)
        assert abs(pt.multipliers[0] - 1) < 1e-8
        assert np.min(np.abs(pt.multipliers - radial)) < 1e-6 * max(1.0, radial)
    assert inner >= 3 and outer >= 3


#: a wall on the Bautin cycles: r' = r g(r^2) - WALL_K max(r - WALL_R, 0), a kink at
#: r = WALL_R crossed by the whole orbit at once (the flange's dead band in miniature)
WALL_K, WALL_R = 2.0, 0.5


@njit(cache=True)
def _wall(X):
    """The Bautin coordinates z, the radius r and the wall's stiffness factor s(r)
    (0 inside the wall)."""
    z = QT @ X
    r = math.hypot(z[0], z[1])
    return z, r, WALL_K * (1.0 - WALL_R / r) if r > WALL_R else 0.0


@njit(cache=True)
def wall_residual(X, p, out):
    bautin_residual(X, p, out)
    z, r, s = _wall(X)
    if r > WALL_R:
        fz = np.zeros(N)
        fz[0], fz[1] = -s * z[0], -s * z[1]
        out += Q @ fz


@njit(cache=True)
def wall_jacobian(X, p, out):
    bautin_jacobian(X, p, out)
    z, r, s = _wall(X)
    if r > WALL_R:
        ds = WALL_K * WALL_R / r ** 2
        Jz = np.zeros((N, N))
        for i in range(2):
            for j in range(2):
                Jz[i, j] = -ds * z[i] * z[j] / r
            Jz[i, i] -= s
        out += Q @ Jz @ QT


class BautinWall(Bautin):
    """The Bautin normal form with the wall: for r > WALL_R the cycles satisfy
    mu = WALL_K (r - WALL_R) / r - r^2 + r^4, and the branch turns at r = WALL_R
    (mu = -3/16) in a corner: a non-smooth fold."""
    residual = wall_residual
    jacobian = wall_jacobian


#: a circle r^2 = 1 + mu (born at a supercritical Hopf point at mu = -1, l1 = -2) with a
#: Moebius band around it: the transverse plane (p, q) turns by half a turn per period,
#: v' = [a I + b M(theta) + J / 2] v (a = (mu - 1) / 2, b = (mu + 1) / 2,
#: M = [[cos, sin], [sin, -cos]]), so its multipliers are -exp(2 pi mu) and
#: -exp(-2 pi): a period doubling at mu = 0. EPS regularises the angle at r = 0.
EPS = 1e-12


@njit(cache=True)
def _moebius_terms(X, mu):
    """The circle's growth g, the regularised radius rho, the angle's cos and sin and
    the band's a and b (see above)."""
    r2 = X[0] * X[0] + X[1] * X[1]
    rho = math.sqrt(r2 + EPS)
    return 1.0 + mu - r2, rho, X[0] / rho, X[1] / rho, (mu - 1.0) / 2, (mu + 1.0) / 2


@njit(cache=True)
def moebius_residual(X, p, out):
    x, y, a1, a2 = X[0], X[1], X[2], X[3]
    g, rho, c, s, a, b = _moebius_terms(X, p[-1])
    out[0] = -y + x * g
    out[1] = x + y * g
    out[2] = a * a1 + b * (c * a1 + s * a2) - a2 / 2
    out[3] = a * a2 + b * (s * a1 - c * a2) + a1 / 2


@njit(cache=True)
def moebius_jacobian(X, p, out):
    x, y, a1, a2 = X[0], X[1], X[2], X[3]
    g, rho, c, s, a, b = _moebius_terms(X, p[-1])
    r3 = rho ** 3
    cx, cy = (y * y + EPS) / r3, -x * y / r3
    sx, sy = -x * y / r3, (x * x + EPS) / r3
    out[:, :] = 0.0
    out[0, 0], out[0, 1] = g - 2 * x * x, -1.0 - 2 * x * y
    out[1, 0], out[1, 1] = 1.0 - 2 * x * y, g - 2 * y * y
    out[2, 0], out[2, 1] = b * (cx * a1 + sx * a2), b * (cy * a1 + sy * a2)
    out[2, 2], out[2, 3] = a + b * c, b * s - 0.5
    out[3, 0], out[3, 1] = b * (sx * a1 - cx * a2), b * (sy * a1 - cy * a2)
    out[3, 2], out[3, 3] = b * s + 0.5, a - b * c


class Moebius:
    n_states = 4
    residual = moebius_residual
    jacobian = moebius_jacobian
    q = np.array([1.0, -1.0j, 0.0, 0.0]) / math.sqrt(2)
    l1 = -2.0
