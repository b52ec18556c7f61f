"""Hopf points of the equilibrium branch: exact location, criticality, sensitivities.

At a crossing of the imaginary axis by a complex pair, the equilibrium ``x``, the
speed ``V``, the frequency ``w`` and an eigenvector ``q`` of the Jacobian solve the
*Hopf system* (real and imaginary parts written out)::

    f(x, V)                  = 0      equilibrium                     (n)
    J(x, V) qr + w qi        = 0      J q = i w q, real part           (n)
    J(x, V) qi - w qr        = 0      imaginary part                   (n)
    cr.qr + ci.qi - 1        = 0      Re <c, q> = 1 (normalisation)    (1)
    cr.qi - ci.qr            = 0      Im <c, q> = 0                    (1)

with ``c`` a fixed vector (the eigenvector estimate at the start). Its Jacobian in
``(x, qr, qi, w, V)`` needs the second derivative of ``f`` in the state (the
generated bilinear form ``B``) and the derivative of ``f`` and ``J q`` in the speed
(central differences, relative step 1e-6: the point located is exact regardless, and
a search then compiles only ``residual``, ``jacobian``, ``B`` and ``C``), so Newton's
method converges quadratically from the bracket the speed march found.

The numerical work (Newton's method, ``l1``, the sensitivities' solve, the
continuation's corrector) runs in compiled code, :mod:`railhunt.linear.hopfsystem`; this
module states the systems and tells what their answers mean.

At the Hopf point the first Lyapunov coefficient (Kuznetsov, *Elements of Applied
Bifurcation Theory*, the n-dimensional formula; ``A = J(x, V)``)::

    l1 = Re( <p, C(q,q,qb)> - 2 <p, B(q, A^-1 B(q,qb))>
             + <p, B(qb, (2iw I - A)^-1 B(q,q))> ) / (2 w)

with ``A q = i w q``, ``A^T p = -i w p``, ``<q, q> = 1``, ``<p, q> = 1`` and
``<u, v> = conj(u)^T v``, over the full state in SI units, decides the criticality:
``l1 < 0`` supercritical (a small stable limit cycle grows above the crossing),
``l1 > 0`` subcritical (an unstable limit cycle exists on the stable side, so a large
enough disturbance starts hunting below the crossing).

The sensitivity of the crossing speed to every parameter ``p_j`` follows from the
implicit function theorem on the Hopf system: ``dz/dp = -G_z^-1 G_p``, one
factorisation of the Jacobian already used by Newton's method.

The model is not smooth everywhere (the creep norm (19) at zero, the saturation law
(17) at ``beta = 3``, whose third derivative jumps, Polach's friction at zero slip): at
an equilibrium on such a point ``l1`` is not defined and is reported as ``non-smooth``;
within round-off of one it is reported as unreliable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from railhunt.linear import hopfsystem as hs
from railhunt.linear import probes, systems
from railhunt.model import forms
from railhunt.model.kernels import block_layout
from railhunt.model.params import KMH

#: Newton iterations allowed on the Hopf system before the bracket is kept instead
MAX_ITER = 8
#: convergence: the speed step (m/s) and the scaled residual of the Hopf system
SPEED_TOL = 1e-9 * KMH
RESIDUAL_TOL = 1e-9
#: a crossing eigenvalue with |Im| below this (rad/s) is real: divergence, no Hopf point
REAL_EIGENVALUE = 1e-6
#: relative distance to a non-smooth point of the creep law within which l1 is
#: unreliable (the equilibrium is solved to ~1e-10 relative), and on which undefined
UNRELIABLE_BAND = 1e-8
ON_POINT = 1e-13
SATURATION_BETA = 3.0

SUPERCRITICAL = "supercritical"
SUBCRITICAL = "subcritical"
NON_SMOOTH = "non-smooth"
DEGENERATE = "degenerate"  # l1 = 0: a model without nonlinear terms (linear creep)


class HopfError(RuntimeError):
    """The Hopf system could not be solved (or is singular) at a crossing."""


# --- multilinear forms on complex vectors ------------------------------------------

class Forms:
    """The generated kernels of one model at a parameter vector, on real and complex
    vectors: ``f``, ``J``, the bilinear and trilinear forms ``B`` and ``C`` and the
    parameter derivatives ``df/dp`` and ``d(J v)/dp``.

    Args:
        k: an object with the kernels ``residual(x, p, out)``, ``jacobian``,
            ``B(x, p, u, v, out)``, ``C(x, p, u, v, w, out)``, ``dfdp(x, p, out)``,
            ``djvdp(x, p, v, out)`` and ``n_states`` (a
            :class:`~railhunt.model.kernels.Kernels`, or a test's normal form).
        p: the kernel parameter vector (speed last, in m/s).
    """

    def __init__(self, k, p: np.ndarray):
        self.k, self.p = k, np.array(p, dtype=float)
        self.n = k.n_states
        self._out = np.empty(self.n)

    @property
    def V(self) -> float:
        return float(self.p[-1])

    def at_speed(self, V: float) -> "Forms":
        return self.with_param(-1, V)

    def with_param(self, j: int, value: float) -> "Forms":
        """The forms with kernel parameter ``j`` set to ``value``."""
        p = self.p.copy()
        p[j] = value
        return Forms(self.k, p)

    def f(self, x) -> np.ndarray:
        out = np.empty(self.n)
        self.k.residual(x, self.p, out)
        return out

    def J(self, x) -> np.ndarray:
        out = np.empty((self.n, self.n))
        self.k.jacobian(x, self.p, out)
        return out

    def B(self, x, u, v) -> np.ndarray:
        """``B(u, v)`` for real or complex ``u``, ``v`` (bilinear, not sesquilinear)."""
        return forms.bilinear(self.k, x, self.p, u, v)

    def C(self, x, u, v, w) -> np.ndarray:
        return forms.trilinear(self.k, x, self.p, u, v, w)


_NONLINEAR: dict[int, tuple[object, tuple[int, ...]]] = {}


def nonlinear_states(k, p: np.ndarray) -> tuple[int, ...]:
    """The states the Jacobian of ``k`` depends on (those entering ``f``
    nonlinearly): where a state enters linearly, its row and column of every second
    derivative vanish. Found once per model by changing each state at two seeded
    random points and comparing the Jacobians exactly (a state whose change leaves
    them bitwise equal at both does not enter them)."""
    cached = _NONLINEAR.get(id(k))
    if cached is not None and cached[0] is k:
        return cached[1]
    n = k.n_states
    rng = np.random.default_rng(1)
    J0, J1 = np.empty((n, n)), np.empty((n, n))
    found = set()
    for _ in range(2):
        x = rng.uniform(-1e-2, 1e-2, n)
        k.jacobian(x, p, J0)
        for j in range(n):
            y = x.copy()
            y[j] += 1e-3 * (1.0 + abs(x[j]))
            k.jacobian(y, p, J1)
            if not np.array_equal(J0, J1):
                found.add(j)
    out = tuple(sorted(found))
    _NONLINEAR[id(k)] = (k, out)
    return out


# --- the Hopf system -----------------------------------------------------------------

@dataclass(frozen=True)
class HopfPoint:
    """A Hopf point of the equilibrium branch.

    Attributes:
        speed_kmh: the crossing speed (to about 1e-9 km/h when converged).
        omega: the frequency of the crossing pair (rad/s).
        x: the equilibrium there.
        q: the eigenvector of ``i omega``, ``<q, q> = 1``.
        iterations: Newton iterations taken from the bracket.
        forms: the model's forms at the Hopf point's speed.
    """

    speed_kmh: float
    omega: float
    x: np.ndarray
    q: np.ndarray
    iterations: int
    forms: Forms

    @property
    def frequency_hz(self) -> float:
        return self.omega / (2 * math.pi)


def _split(z: np.ndarray, n: int):
    """``z = [x, qr, qi, w, V]`` -> its parts."""
    return z[:n], z[n:2 * n], z[2 * n:3 * n], z[3 * n], z[3 * n + 1]


def _nl(F: Forms) -> np.ndarray:
    """The states the Jacobian depends on, as the compiled code takes them."""
    return np.array(nonlinear_states(F.k, F.p), dtype=np.int64)


def _c(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.ascontiguousarray(c.real, dtype=float), np.ascontiguousarray(c.imag, dtype=float)


def eigenvector(F: Forms, x: np.ndarray, lam: complex, transpose: bool = False,
                iterations: int = 3) -> np.ndarray:
    """The eigenvector of ``J(x)`` (of its transpose if ``transpose``) for its
    eigenvalue nearest ``lam``, by inverse iteration (a complex LU of ``A - lam I``),
    with ``<q, q> = 1``."""
    qr, qi = systems.run(hs.eigenvector, F.k, ("jacobian",), np.ascontiguousarray(x, dtype=float),
                         F.p, float(lam.real), float(lam.imag), bool(transpose), int(iterations))
    return qr + 1j * qi


def _phased(q: np.ndarray) -> np.ndarray:
    """``q`` with ``<q, q> = 1`` and its largest component real."""
    q = q / np.linalg.norm(q)
    return q * np.exp(-1j * np.angle(q[np.argmax(np.abs(q))]))


#: what the compiled Newton iterations' failures mean
_FAILED = {systems.NOT_FINITE: "the Hopf system is not finite",
           systems.SINGULAR: "the Hopf system is singular (a double crossing, or a crossing "
                        "where the equilibrium branch folds)"}


def _point(F: Forms, z: np.ndarray, iterations: int) -> HopfPoint:
    n = F.n
    x, qr, qi, w, V = _split(z, n)
    if not (w > 0 and V > 0):
        raise HopfError("Newton's method converged to a non-positive frequency or speed")
    return HopfPoint(float(V) / KMH, float(w), x.copy(), _phased(qr + 1j * qi), iterations,
                     F.at_speed(float(V)))


def _pack(x, q, w, V) -> np.ndarray:
    return np.concatenate([x, q.real, q.imag, [w, V]])


def refine(F: Forms, x0: np.ndarray, lam0: complex, max_iter: int = MAX_ITER,
           q0: np.ndarray | None = None) -> HopfPoint:
    """Newton's method on the Hopf system from an equilibrium ``x0`` at the speed of
    ``F`` and an estimate ``lam0`` of the crossing eigenvalue there (and of its
    eigenvector ``q0``; by inverse iteration if not given), in compiled code
    (:func:`railhunt.linear.hopfsystem.hopf_newton`).

    Raises:
        HopfError: the eigenvalue is real (a divergence, not a Hopf point), the
            system is singular or Newton's method does not converge.
    """
    if abs(lam0.imag) < REAL_EIGENVALUE:
        raise HopfError("the crossing eigenvalue is real (divergence): no Hopf point")
    x = np.array(x0, dtype=float)
    q = _phased(eigenvector(F, x, complex(lam0.real, abs(lam0.imag))) if q0 is None
                else q0)
    k = F.k
    z, it, status = systems.run(hs.hopf_newton, k, ("residual", "jacobian", "B"), _nl(F),
                                _pack(x, q, abs(lam0.imag), F.V), F.p, *_c(q), int(max_iter),
                                SPEED_TOL, RESIDUAL_TOL)
    if status == systems.OK:
        return _point(F, z, int(it))
    raise HopfError(_FAILED.get(status, f"Newton's method on the Hopf system did not "
                                        f"converge in {max_iter} iterations"))


# --- the Hopf curve: continuation in a parameter ---------------------------------------

class HopfCurveFold(HopfError):
    """The Hopf curve turns back in the parameter (two crossings merge and vanish)."""

    def __init__(self, value: float, speed_kmh: float):
        self.value, self.speed_kmh = value, speed_kmh
        super().__init__(f"the Hopf curve folds at parameter {value:.6g}, "
                         f"{speed_kmh:.3f} km/h: the crossing vanishes beyond it")


#: Newton iterations allowed from the tangent's prediction at the next value before
#: the curve is followed by arclength steps instead
DIRECT_ITER = 6
#: largest pseudo-arclength step, in the scaled (parameter, speed) plane
MAX_ARC = 0.25
#: bisections of the arclength step that locate a fold of the Hopf curve (to 1/4096
#: of the step: the fold is reported, the sweep then searches the point afresh)
FOLD_BISECTIONS = 12


def follow(point: HopfPoint, j: int, target: float, scale: float,
           speed_scale: float = 100.0, max_steps: int = 40, locate_fold: bool = True
           ) -> HopfPoint:
    """Follow the Hopf curve from ``point`` to kernel parameter ``j`` = ``target`` by
    pseudo-arclength continuation of the Hopf system in (state, eigenvector, w, V,
    p_j), with the arclength measured in the plane of ``p_j / scale`` and
    ``V / speed_scale`` (m/s), then close on ``p_j = target`` exactly.

    Raises:
        HopfCurveFold: the curve turns back before reaching ``target``; located by
            bisection (``locate_fold``), otherwise reported at the last point before
            the turn.
        HopfError: Newton's method fails.
    """
    F = point.forms
    n = F.n
    c = point.q
    z = _pack(point.x, point.q, point.omega, F.V)
    u = F.p[j] / scale
    goal = target / scale
    weights = np.zeros(len(z) + 1)
    weights[-2], weights[-1] = 1.0 / speed_scale ** 2, 1.0
    t_prev = Z_prev = None
    ds_prev = 0.0
    for _ in range(max_steps):
        Fz = F.at_speed(float(z[-1]))
        if abs(goal - u) <= 1e-12 * max(1.0, abs(goal)):
            break
        t = _tangent(Fz, j, scale, c, z)
        t /= math.sqrt(t @ (weights * t))
        if t_prev is None:
            t *= math.copysign(1.0, (goal - u) * t[-1])
        elif t @ (weights * t_prev) < 0:
            t = -t
        if t_prev is not None and t[-1] * t_prev[-1] < 0:
            if not locate_fold:  # where the curve was last seen before it turned
                raise HopfCurveFold(float(Z_prev[-1] * scale), float(Z_prev[-2] / KMH))
            raise _locate_fold(F, j, scale, c, Z_prev, t_prev, weights, ds_prev)
        if t_prev is None and abs(t[-1]) > 1e-3:
            # first the tangent's prediction at the goal, corrected there: one step
            # where the curve is smooth between the two values (the common case)
            Zg = np.append(z, u) + ((goal - u) / t[-1]) * t
            x, qr, qi, w, V = _split(Zg[:-1], n)
            if w > 0 and V > 0:
                try:
                    return refine(F.with_param(j, target).at_speed(float(V)), x,
                                  complex(0.0, w), q0=qr + 1j * qi, max_iter=DIRECT_ITER)
                except HopfError:
                    pass  # a turn of the curve, or too far: follow it by arclength
        # a step that lands on the goal if the curve is straight, at most MAX_ARC,
        # halved where the corrector fails (too long a step past a turn of the curve)
        ds = min(MAX_ARC, (goal - u) / t[-1]) if t[-1] * (goal - u) > 0 else MAX_ARC
        Z0 = np.append(z, u)
        while True:
            Z = _arclength_corrector(F, j, scale, c, Z0, t, weights, ds)
            if Z is not None:
                break
            ds /= 2
            if ds < 1e-6:
                raise HopfError("pseudo-arclength continuation of the Hopf curve did not "
                                "converge")
        F = F.with_param(j, Z[-1] * scale)
        Z_prev, ds_prev = Z0, ds
        z, u, t_prev = Z[:-1], Z[-1], t
        if (goal - u) * t[-1] <= 0:  # at or past the goal: close on it below
            break
    # close on p_j = target exactly (natural parameter), from the last point
    F = F.with_param(j, target).at_speed(float(z[-1]))
    x, qr, qi, w, V = _split(z, n)
    return refine(F, x, complex(0.0, w), q0=qr + 1j * qi)


def _locate_fold(F, j, scale, c, Z0, t0, weights, ds) -> HopfCurveFold:
    """Bisect on the arclength from ``Z0`` (tangent ``t0``) for the point where the
    tangent's parameter component changes sign: the fold of the Hopf curve."""
    lo, hi = 0.0, ds
    best = Z0
    for _ in range(FOLD_BISECTIONS):
        mid = 0.5 * (lo + hi)
        Z = _arclength_corrector(F, j, scale, c, Z0, t0, weights, mid)
        if Z is None:
            hi = mid
            continue
        Fz = F.with_param(j, Z[-1] * scale).at_speed(float(Z[-2]))
        t = _tangent(Fz, j, scale, c, Z[:-1])
        if t @ (weights * t0) < 0:
            t = -t
        if t[-1] * t0[-1] > 0:
            lo, best = mid, Z
        else:
            hi = mid
        if hi - lo < 1e-7:
            break
    return HopfCurveFold(float(best[-1] * scale), float(best[-2] / KMH))


#: the kernels of the continuation and the sensitivities
_CONTINUATION = ("residual", "jacobian", "B", "dfdp", "djvdp")


def _tangent(F: Forms, j: int, scale: float, c: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The tangent ``[-G^-1 G_pj scale, 1]`` (unnormalised) of the Hopf curve at ``z``
    in ``(z, p_j / scale)``, ``F`` at its parameter and speed."""
    k = F.k
    t, status = systems.run(hs.hopf_tangent, k, _CONTINUATION, _nl(F), np.ascontiguousarray(z), F.p, *_c(c), int(j), float(scale))
    if status != systems.OK:
        raise HopfError(_FAILED[systems.SINGULAR])
    return t


def _arclength_corrector(F, j, scale, c, Z0, t, weights, ds):
    """Newton's method on the Hopf system and the arclength condition from the
    predictor ``Z0 + ds t`` (compiled: :func:`railhunt.linear.hopfsystem.arclength_corrector`);
    None if it does not converge."""
    k = F.k
    Z, status = systems.run(hs.arclength_corrector, k, _CONTINUATION, _nl(F), F.p, int(j), float(scale), *_c(c),
                            np.ascontiguousarray(Z0), np.ascontiguousarray(t),
                            np.ascontiguousarray(weights), float(ds), MAX_ITER, SPEED_TOL,
                            RESIDUAL_TOL)
    return Z if status == systems.OK else None


# --- criticality -------------------------------------------------------------------

def lyapunov(F: Forms, x: np.ndarray, omega: float, q: np.ndarray) -> float:
    """The first Lyapunov coefficient in the normalisation of docs/model.md (module
    doc), in compiled code (:func:`railhunt.linear.hopfsystem.lyapunov`: the complex forms
    ``B`` and ``C`` from real kernel calls, the adjoint eigenvector by inverse
    iteration, the two solves by LU)."""
    k = F.k
    l1, status = systems.run(hs.lyapunov, k, ("jacobian", "B", "C"),
                             np.ascontiguousarray(x, dtype=float), F.p, *_c(np.asarray(q)),
                             float(omega))
    if status == systems.JORDAN:
        raise HopfError("the adjoint eigenvector is orthogonal to q (a Jordan block)")
    if status != systems.OK:
        raise sla.LinAlgError("the Jacobian at the Hopf point is singular")
    return float(l1)


@dataclass(frozen=True)
class Criticality:
    """``l1`` (None where undefined) and its verdict."""

    l1: float | None
    criticality: str
    note: str = ""


def smoothness(k, x: np.ndarray, p: np.ndarray) -> tuple[float, str]:
    """The smallest relative distance of the equilibrium to a non-smooth point of the
    creep law or, with flange contact, of the flange force (``| |y| - delta | / delta``
    over the wheelsets), and which one ("" for a model without one, distance inf)."""
    found = [(math.inf, "")]
    if getattr(k, "contact", "tread") == "flange":
        from railhunt.linear.analysis import Workspace, flange_gap
        found.append((flange_gap(Workspace(k), x, p),
                      "the flange contact boundary |y| = delta, where the flange force's "
                      "derivative jumps"))
    found.append(_creep_smoothness(k, x, p))
    return min(found, key=lambda item: item[0])


def _creep_smoothness(k, x: np.ndarray, p: np.ndarray) -> tuple[float, str]:
    if getattr(k, "creep", "nonlinear") == "polach":
        # smooth but where a wheel's slip velocity (creep_norms) is 0 and friction varies
        names, slip = k.param_names, np.empty(len(k.norm_names))
        if p[names.index("mu_ratio")] == 1.0 or p[names.index("mu_decay")] == 0.0:
            return math.inf, ""
        k.creep_norms(x, p, slip)
        return (float(np.min(slip)) / p[names.index("V")],
                "a wheel without slip, where the friction falling with slip is not smooth")
    if getattr(k, "creep", "nonlinear") != "nonlinear" or not hasattr(k, "creep_norms"):
        return math.inf, ""
    beta = np.empty(len(k.creep_names))
    k.beta(x, p, beta)
    norms = np.empty(2 * len(k.creep_names))  # two wheels per wheelset
    k.creep_norms(x, p, norms)
    mu_n = p[k.param_names.index("mu")] * p[k.param_names.index("W")] / 2
    d_beta = float(np.min(np.abs(beta - SATURATION_BETA))) / SATURATION_BETA
    d_norm = float(np.min(norms)) / mu_n
    if d_beta <= d_norm:
        return d_beta, "the creep saturation point beta = 3 of (17)"
    return d_norm, "a wheel with vanishing creep forces, where the norm (19) is not smooth"


def criticality(point: HopfPoint) -> Criticality:
    """``l1`` and the word at a Hopf point (see module doc)."""
    F = point.forms
    dist, where = smoothness(F.k, point.x, F.p)
    if dist <= ON_POINT:
        return Criticality(None, NON_SMOOTH, f"the equilibrium sits on {where}")
    l1 = lyapunov(F, point.x, point.omega, point.q)
    note = ""
    if dist <= UNRELIABLE_BAND:
        note = f"unreliable: the equilibrium is within round-off of {where}"
    if l1 == 0.0 or not nonlinear_states(F.k, F.p):  # no second or third derivatives
        return Criticality(0.0 if l1 == 0.0 else l1, DEGENERATE,
                           "the model has no nonlinear terms here: no limit cycles "
                           "are born at this crossing")
    return Criticality(l1, SUBCRITICAL if l1 > 0 else SUPERCRITICAL, note)


# --- sensitivities -------------------------------------------------------------------

def speed_sensitivities(point: HopfPoint) -> np.ndarray:
    """``dV/dp_j`` (m/s per unit of each kernel parameter; the speed's own entry is
    zero) at the Hopf point, from the implicit function theorem: one solve of the
    transposed Hopf Jacobian, ``G_z^T y = e_V``, then ``dV/dp = -y^T G_p``, with the
    generated speed column (compiled: :func:`railhunt.linear.hopfsystem.speed_sensitivities`).

    The normalisation ``c = q`` fixes only the scale and phase of ``q``, which do not
    move ``V``, and does not depend on the parameters.
    """
    F = point.forms
    q = point.q
    k = F.k
    dV, status = systems.run(hs.speed_sensitivities, k, _CONTINUATION, _nl(F), _pack(point.x, q, point.omega, F.V), F.p, *_c(q), len(k.param_names))
    if status != systems.OK:
        raise sla.LinAlgError("the Hopf system is singular at the Hopf point")
    return dV


# --- a crossing of the speed march -----------------------------------------------------

#: what results show: the speed to 1e-6 km/h and omega to 1e-6 rad/s (Newton's method
#: gets both to about 1e-12), l1 to 6 significant digits; rounded so that round-off
#: (which differs with the BLAS threads of a process) does not reach a written file
SPEED_DIGITS = 6
OMEGA_DIGITS = 6


def shown_l1(l1: float | None) -> float | None:
    return None if l1 is None else float(f"{l1:.6g}")


DIVERGENCE = "divergence"  # a real eigenvalue crosses: no oscillation, no Hopf point
UNREFINED = "unrefined"    # Newton's method failed: the bracketed speed is kept


@dataclass(frozen=True)
class Crossing:
    """A crossing of the imaginary axis found by the speed march, refined to a Hopf
    point where it is one.

    Attributes:
        speed_kmh: the Hopf point's speed where Newton's method converged, otherwise
            the speed bracketed by the march (to its tolerance).
        omega: the crossing pair's frequency (rad/s), None for a real eigenvalue.
        l1: the first Lyapunov coefficient, None where undefined.
        criticality: ``supercritical``, ``subcritical``, ``degenerate`` (l1 = 0),
            ``non-smooth``, ``divergence`` (a real eigenvalue) or ``unrefined``.
        note: why a value is missing or unreliable.
        iterations: Newton iterations on the Hopf system (0 if not refined).
        point: the Hopf point (None if not refined).
    """

    speed_kmh: float
    omega: float | None
    l1: float | None
    criticality: str
    note: str = ""
    iterations: int = 0
    point: HopfPoint | None = None

    @property
    def refined(self) -> bool:
        return self.point is not None

    def as_dict(self) -> dict:
        return {"speed_kmh": round(self.speed_kmh, SPEED_DIGITS),
                "omega": None if self.omega is None else round(self.omega, OMEGA_DIGITS),
                "l1": shown_l1(self.l1), "criticality": self.criticality,
                "refined": self.refined,
                "newton_iterations": self.iterations, "note": self.note}


def analyse(k, p: np.ndarray, x: np.ndarray, lam: complex, bracket_kmh: float) -> Crossing:
    """Refine one crossing of the march (equilibrium ``x`` at the kernel parameters
    ``p``, rightmost eigenvalue ``lam`` there) and decide its criticality."""
    if abs(lam.imag) < REAL_EIGENVALUE:
        return Crossing(bracket_kmh, None, None, DIVERGENCE,
                        "a real eigenvalue crosses zero: a divergence (non-oscillatory "
                        "loss of stability), not hunting")
    try:
        point = refine(Forms(k, p), x, lam)
    except HopfError as exc:
        return Crossing(bracket_kmh, abs(lam.imag), None, UNREFINED,
                        f"{exc}; the bracketed speed is kept")
    return crossing_at(point)


def next_eigenvalue(point: HopfPoint) -> float:
    """The largest real part of the eigenvalues at a Hopf point other than its pair
    (from the diagonal blocks of the Jacobian's block-triangular form, where the
    kernels give them; compiled: :func:`railhunt.linear.probes.next_eigenvalue`):
    negative where the pair is the rightmost, so that the Hopf point is where the
    margin (the largest real part) crosses zero."""
    F = point.forms
    n = len(point.x)
    index, offsets = block_layout(getattr(F.k, "blocks", ()) or (np.arange(n),))
    value, status = systems.run(probes.next_eigenvalue, F.k, ("jacobian",),
                                np.ascontiguousarray(point.x, dtype=float), F.p,
                                float(point.omega), index, offsets)
    if status != systems.OK:
        raise HopfError("the Jacobian or its eigenvalues at the Hopf point are not finite")
    return float(value)


def crossing_at(point: HopfPoint) -> Crossing:
    """The crossing a Hopf point is, with its criticality."""
    crit = criticality(point)
    return Crossing(point.speed_kmh, point.omega, crit.l1, crit.criticality, crit.note,
                    point.iterations, point)
