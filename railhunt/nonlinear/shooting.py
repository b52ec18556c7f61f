"""Periodic orbits by single shooting on the compiled event-aware integrator, with the
monodromy matrix from the variational equations.

A periodic orbit of ``x' = f(x, V)`` is a fixed point of the flow over one period:
``x(T; x0, V) = x0``. Stage by stage:

1. The flow and its derivatives: Dormand-Prince 5(4) (the tableau, error norm, step
   controller, starting step and switching-surface location of
   :mod:`railhunt.nonlinear.integrate`) on the state together with the variational equations
   ``Phi' = J(x) Phi`` (``Phi(0) = I``) and ``w' = J(x) w + df/dV`` (``w(0) = 0``),
   all with the same stages (internal differentiation: ``Phi`` and ``w`` are the exact
   derivatives of the computed flow, so Newton's method converges quadratically). The
   step size is controlled on ``x``. ``J`` is the generated exact Jacobian;
   ``df/dV`` a central difference in the speed.
2. Kinks: no step crosses a switching surface ``x_i = c`` (the flange contact
   boundaries ``y_wij = +-delta``): a step that does is redone to end on it, as in
   :mod:`railhunt.nonlinear.integrate`. Each step is then computed on one side, and at a landing
   the next step's first stage takes the Jacobian of the side the orbit moves into.
   The flange force is continuous across the surface (only its derivative jumps), so
   the flow's derivative has no saltation jump: the monodromy ``Phi(T)`` is the exact
   one to the integration tolerance.
3. Newton's method on ``z = (x0, T, V)``: ``x(T) - x0 = 0``, a phase condition
   ``<x0 - x0_ref, f(x0_ref)>_w = 0`` (the start on a hyperplane through the previous
   orbit's start, normal to its flow) and one closing equation (a fixed speed, or the
   pseudo-arclength condition of :mod:`railhunt.nonlinear.cycles`); the Jacobian is
   ``[[M - I, f(x(T)), w(T)], [w f_ref, 0, 0], [closing row]]``.
4. Floquet multipliers: the eigenvalues of ``M = Phi(T)``; the trivial one (the orbit's
   own tangent) is 1 up to the integration error and measures it.

The orbit is handed on as a :class:`railhunt.nonlinear.collocation.Orbit`: the state sampled at
the nodes of a fine uniform mesh (a second, plain integration over one period), so
sampling, amplitudes and ``Orbit.at`` serve both correctors.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from numba import njit, types

from railhunt.model.compiled import F8M, F8V, JACOBIAN, RESIDUAL, _on_first_call
from railhunt.nonlinear import integrate
from railhunt.nonlinear.collocation import CollocationError, Mesh, Orbit, damped_step
from railhunt.nonlinear.integrate import (
    _A,
    _B,
    _BETA,
    _MAX_LANDINGS,
    EVENT_FRACTION,
    I8V,
    _error_norm,
    _initial_step,
    _surface_signs,
    landing,
    next_step,
    rejected_step,
)

#: integration tolerance of the shooting flow (relative; atol = RTOL * state scale)
RTOL = 1e-9
MAX_ITER = 8
BACKTRACK = 4
#: from the third iteration, a Newton step longer than this times the one before means
#: no convergence: stop (the continuation then halves its step: a failed solve costs
#: few integrations)
DIVERGING = 1.0
#: relative speed step of the central difference for df/dV
SPEED_STEP = 1e-6
#: the mesh the solved orbit is sampled on (nodes = intervals * degree)
SAMPLE_MESH = Mesh.uniform(128, 4)
MAX_STEPS = 2_000_000

# work[] of the compiled flow
W_STEPS, W_REJECTED, W_LANDINGS = 0, 1, 2


class ShootingError(CollocationError):
    """Newton's method on the shooting system did not converge (a CollocationError, so
    the continuation treats both correctors' failures alike)."""


@njit(cache=True)
def _derivs(residual, jacobian, x, P, w, p, pp, pm, dV, J, f1, f2, K, KP, KW, s, kin):
    """Stage ``s``: ``K = f(x)``, ``KP = J(x) P``, ``KW = J(x) w + df/dV``. The first
    ``kin`` rows of ``f`` are ``x[kin + i]`` (a mechanical model's ``dq/dt = qdot``):
    their rows of ``J P`` are rows of ``P``, and only the others are multiplied."""
    n = x.size
    residual(x, p, K[s])
    jacobian(x, p, J)
    residual(x, pp, f1)
    residual(x, pm, f2)
    if kin > 0:
        for i in range(kin):
            for j in range(n):
                KP[s, i, j] = P[kin + i, j]
        KP[s, kin:] = np.dot(J[kin:], P)
    else:
        KP[s] = np.dot(J, P)
    for i in range(n):
        acc = (f1[i] - f2[i]) / (2.0 * dV)
        for j in range(n):
            acc += J[i, j] * w[j]
        KW[s, i] = acc


@njit(cache=True)
def _combine(out, base, KP, a, h, count):
    """``out = base + sum_j (h a[j]) KP[j]`` over ``j < count``, added in that order: the
    values of ``out[:, :] = base; out += (h a[j]) KP[j]``, in one pass without the
    temporary arrays (the variational stages of 20-DOF orbits: 6.3 -> 0.7 us for five
    terms, a third of the flow's time)."""
    rows, cols = base.shape
    for r in range(rows):
        for c in range(cols):
            acc = base[r, c]
            for j in range(count):
                acc += (h * a[j]) * KP[j, r, c]
            out[r, c] = acc


@njit(cache=True)
def _first_stage(residual, jacobian, x, P, w, p, pp, pm, dV, J, f1, f2, K, KP, KW,
                 surf_index, surf_level, surf_tol, surf_sign, kin):
    """Stage 0 at ``x``; on a surface (within its tolerance) the Jacobian is taken just
    on the side the orbit moves into (the flow is continuous there, its Jacobian not)."""
    residual(x, p, K[0])
    _surface_signs(x, K[0], surf_index, surf_level, surf_tol, surf_sign)
    xe = x.copy()
    for j in range(surf_index.size):
        i = surf_index[j]
        if abs(x[i] - surf_level[j]) <= surf_tol[j]:
            xe[i] = surf_level[j] + surf_sign[j] * 4.0 * surf_tol[j]
    f0 = K[0].copy()
    _derivs(residual, jacobian, xe, P, w, p, pp, pm, dV, J, f1, f2, K, KP, KW, 0, kin)
    K[0] = f0


@_on_first_call(types.int64(RESIDUAL, JACOBIAN, F8V, F8V, types.float64, F8V, types.float64,
                            I8V, F8V, F8M, F8V, F8V, types.int64, types.int64))
def flow(residual, jacobian, x, p, T, atol, rtol, surf_index, surf_level, Phi, w, work,
         max_steps, kin):
    """Integrate ``x`` over ``[0, T]`` at the fixed parameters ``p`` with the
    variational equations (module doc, 1. and 2.).

    Args:
        x: the start; overwritten with ``x(T)``.
        Phi: out, ``dx(T)/dx0``; w: out, ``dx(T)/dV`` (V = ``p[-1]``).
        work: in ``work[0]`` a first step (0: chosen); out the counts ``W_*``.
        kin: the first ``kin`` rows of the right-hand side are ``x[kin + i]`` (0: none
            known).

    Returns:
        an :data:`railhunt.nonlinear.integrate.STATUS` code.
    """
    n = x.size
    K = np.empty((7, n))
    KP = np.empty((7, n, n))
    KW = np.empty((7, n))
    J = np.empty((n, n))
    f1 = np.empty(n)
    f2 = np.empty(n)
    xs = np.empty(n)
    Ps = np.empty((n, n))
    ws = np.empty(n)
    x_new = np.empty(n)
    P_new = np.empty((n, n))
    w_new = np.empty(n)
    pp = p.copy()
    pm = p.copy()
    dV = SPEED_STEP * max(1.0, abs(p[p.size - 1]))
    pp[p.size - 1] += dV
    pm[p.size - 1] -= dV
    for i in range(n):
        for j in range(n):
            Phi[i, j] = 1.0 if i == j else 0.0
        w[i] = 0.0
    n_surf = surf_index.size
    surf_tol = np.empty(n_surf)
    surf_sign = np.empty(n_surf)
    for j in range(n_surf):
        surf_tol[j] = EVENT_FRACTION * (atol[surf_index[j]] + rtol * abs(surf_level[j]))
    _first_stage(residual, jacobian, x, Phi, w, p, pp, pm, dV, J, f1, f2, K, KP, KW,
                 surf_index, surf_level, surf_tol, surf_sign, kin)
    for i in range(n):
        if not math.isfinite(x[i]) or not math.isfinite(K[0, i]):
            return integrate.NOT_FINITE
    if work[0] > 0.0:
        h = work[0]
    else:
        h = _initial_step(residual, x, K[0], 0.0, p.copy(), p[p.size - 1], 0.0, 0.0, atol,
                          rtol, T, math.inf)
    work[W_STEPS] = 0.0
    work[W_REJECTED] = 0.0
    work[W_LANDINGS] = 0.0
    facold = 1e-4
    expo = 0.2 - _BETA * 0.75
    landings = 0
    landed = -1
    h_ok = 0.0
    t = 0.0
    steps = 0
    while t < T:
        if steps >= max_steps:
            return integrate.MAX_STEPS
        h_min = 16.0 * 2.2e-16 * max(abs(t), 1.0)
        if h < h_min:
            return integrate.STEP_TOO_SMALL
        last_step = False
        if t + h >= T or (T - (t + h)) < h_min:
            h = T - t
            last_step = True
        for s in range(1, 6):
            for i in range(n):
                acc = 0.0
                accw = 0.0
                for j in range(s):
                    acc += _A[s, j] * K[j, i]
                    accw += _A[s, j] * KW[j, i]
                xs[i] = x[i] + h * acc
                ws[i] = w[i] + h * accw
            _combine(Ps, Phi, KP, _A[s], h, s)
            _derivs(residual, jacobian, xs, Ps, ws, p, pp, pm, dV, J, f1, f2, K, KP, KW, s,
                    kin)
        for i in range(n):
            acc = 0.0
            accw = 0.0
            for j in range(6):
                acc += _B[j] * K[j, i]
                accw += _B[j] * KW[j, i]
            x_new[i] = x[i] + h * acc
            w_new[i] = w[i] + h * accw
        _combine(P_new, Phi, KP, _B, h, 6)
        _derivs(residual, jacobian, x_new, P_new, w_new, p, pp, pm, dV, J, f1, f2, K, KP,
                KW, 6, kin)
        err = _error_norm(K, x, x_new, h, atol, rtol)
        if not math.isfinite(err):
            work[W_REJECTED] += 1
            h *= 0.2
            continue
        h_next = next_step(err, h, facold, expo)
        if n_surf > 0 and landings < _MAX_LANDINGS:
            redo, h, h_ok, landings, landed = landing(K, x, h, err, h_next, h_min, h_ok,
                                                      landings, landed, surf_index,
                                                      surf_level, surf_sign, surf_tol)
            if redo:
                continue
        if err > 1.0:
            work[W_REJECTED] += 1
            h = rejected_step(err, h, expo)
            continue
        if landed >= 0:
            last_step = False
            h_next = max(h_next, h_ok)
            work[W_LANDINGS] += 1
        steps += 1
        facold = max(err, 1e-4)
        t = T if last_step else t + h
        x[:] = x_new
        Phi[:, :] = P_new
        w[:] = w_new
        if landed >= 0:
            _first_stage(residual, jacobian, x, Phi, w, p, pp, pm, dV, J, f1, f2, K, KP, KW,
                         surf_index, surf_level, surf_tol, surf_sign, kin)
        else:
            K[0] = K[6]
            KP[0] = KP[6]
            KW[0] = KW[6]
            _surface_signs(x, K[0], surf_index, surf_level, surf_tol, surf_sign)
        landings = 0
        landed = -1
        h_ok = 0.0
        h = h_next
        for i in range(n):
            if not math.isfinite(x[i]):
                return integrate.NOT_FINITE
    work[W_STEPS] = steps
    return integrate.FINISHED


class Shooting:
    """The shooting system of one model: the corrector interface of
    :class:`railhunt.nonlinear.collocation.Collocation` (``solve``, ``tangent``,
    ``tangent_from``, ``unpack``, ``multipliers``, ``weights``, ``norm``, ``guess``,
    ``grow``) on ``z = (x0, T, V)``.

    Args:
        k: kernels (``residual``, ``jacobian``, ``n_states``).
        state_scale: each state's size (weights ``1 / scale^2``; atol ``rtol scale``).
        period_scale, speed_scale: the period's and the speed's unit in the norm.
        surfaces: switching surfaces ``(index, level)`` of the right-hand side.
        rtol: the integration tolerance.
    """

    def __init__(self, k, state_scale: np.ndarray, period_scale: float, speed_scale: float,
                 surfaces=(), rtol: float = RTOL, sample_mesh: Mesh = SAMPLE_MESH):
        self.k = k
        self.n = n = k.n_states
        self.mesh = sample_mesh
        scale = np.asarray(state_scale, dtype=float)
        self.state_weight = 1.0 / scale ** 2
        self.weights = np.concatenate([self.state_weight,
                                       [1.0 / period_scale ** 2, 1.0 / speed_scale ** 2]])
        self.rtol = float(rtol)
        self.atol = np.ascontiguousarray(self.rtol * scale)
        self.surfaces = list(surfaces)
        self.s_index = np.array([int(i) for i, _ in self.surfaces], dtype=np.int64)
        self.s_level = np.array([float(c) for _, c in self.surfaces], dtype=np.float64)
        #: Newton's convergence test: a step this small (weighted norm) is the last
        self.step_tol = max(1e-9, 100 * self.rtol)
        #: the leading rows of the right-hand side that are ``dq/dt = qdot`` (every
        #: generated model: its state is ``[q; qdot]``); 0 for other systems
        self.kinematic = int(getattr(k, "kinematic_rows", 0))
        self.Phi = np.eye(n)
        self._orbits: dict[bytes, Orbit] = {}
        self.last_stats = {}

    # --- the flow ----------------------------------------------------------------------

    def params(self, p: np.ndarray, V: float) -> np.ndarray:
        q = np.ascontiguousarray(p, dtype=float).copy()
        q[-1] = V
        return q

    def integrate(self, x0: np.ndarray, T: float, q: np.ndarray):
        """``(x(T), Phi(T), w(T))`` from ``x0`` at the parameters ``q``."""
        x = np.ascontiguousarray(x0, dtype=float).copy()
        Phi = np.empty((self.n, self.n))
        w = np.empty(self.n)
        work = np.zeros(3)
        if not (T > 0 and math.isfinite(T)):
            raise ShootingError(f"the period is not positive ({T:g} s)")
        status = flow(self.k.residual, self.k.jacobian, x, q, float(T), self.atol, self.rtol,
                      self.s_index, self.s_level, Phi, w, work, MAX_STEPS, self.kinematic)
        if status != integrate.FINISHED:
            raise ShootingError(f"the flow over one period: {integrate.STATUS[status]}")
        self.last_stats = {"steps": int(work[W_STEPS]), "rejected": int(work[W_REJECTED]),
                           "landings": int(work[W_LANDINGS])}
        return x, Phi, w

    def f(self, x: np.ndarray, q: np.ndarray) -> np.ndarray:
        out = np.empty(self.n)
        self.k.residual(np.ascontiguousarray(x, dtype=float), q, out)
        return out

    # --- Newton's method -------------------------------------------------------------

    def norm(self, dz: np.ndarray) -> float:
        return math.sqrt(float(dz @ (self.weights * dz)))

    def _system(self, z, p, phase, phase_value, closing):
        n = self.n
        q = self.params(p, z[-1])
        xT, Phi, w = self.integrate(z[:n], z[-2], q)
        value, last = closing(z)
        r = np.concatenate([xT - z[:n], [phase @ z[:n] - phase_value, value]])
        A = np.zeros((n + 2, n + 2))
        A[:n, :n] = Phi - np.eye(n)
        A[:n, n] = self.f(xT, q)
        A[:n, n + 1] = w
        A[n, :n] = phase
        A[n + 1] = last
        self.Phi = Phi
        size = math.sqrt(float(r[:n] ** 2 @ self.state_weight + r[n] ** 2 + r[n + 1] ** 2))
        return r, A, size if np.all(np.isfinite(r)) and np.all(np.isfinite(A)) else math.inf

    def _phase(self, ref: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
        n = self.n
        row = self.state_weight * self.f(ref[:n], self.params(p, ref[-1]))
        return row, float(row @ ref[:n])

    def solve(self, z0: np.ndarray, p: np.ndarray, ref: np.ndarray, closing,
              max_iter: int = MAX_ITER) -> tuple[np.ndarray, int, object]:
        """Newton's method from ``z0``, phase against ``ref``; ``closing(z)`` returns the
        last equation's value and its row. Returns (z, iterations, LU factors of the
        last matrix); a step that does not reduce the residual is halved up to
        ``BACKTRACK`` times."""
        phase, phase_value = self._phase(ref, p)

        def system(zz):
            try:
                return self._system(zz, p, phase, phase_value, closing)
            except ShootingError:  # the flow failed: no smaller residual there
                return None, None, math.inf

        z = np.array(z0, dtype=float)
        r, A, size = self._system(z, p, phase, phase_value, closing)
        if not math.isfinite(size):
            raise ShootingError("the model is not finite on the orbit")
        previous = math.inf
        for it in range(1, max_iter + 1):
            try:
                lu = sla.lu_factor(A, check_finite=True)
                dz = -sla.lu_solve(lu, r)
            except (ValueError, sla.LinAlgError) as exc:
                raise ShootingError(f"the shooting system is singular ({exc})") from None
            if not np.all(np.isfinite(dz)):
                raise ShootingError("the Newton step is not finite")
            step = self.norm(dz)
            if step <= self.step_tol * max(1.0, self.norm(z)):
                z = z + dz
                self._system(z, p, phase, phase_value, closing)  # Phi at the solution
                return z, it, lu
            if it > 2 and step > DIVERGING * previous:
                raise ShootingError(f"Newton's method diverges (step {step:.3g} after "
                                    f"{previous:.3g})")
            previous = step
            z, (r, A, size) = damped_step(system, z, dz, size, BACKTRACK)
            if not math.isfinite(size):
                raise ShootingError("the model is not finite on the orbit")
        raise ShootingError(f"Newton's method did not converge in {max_iter} iterations")

    def tangent_from(self, lu) -> np.ndarray:
        """The unit tangent from the factors :meth:`solve` returned (arclength closing)."""
        rhs = np.zeros(self.n + 2)
        rhs[-1] = 1.0
        t = sla.lu_solve(lu, rhs)
        return t / self.norm(t)

    def tangent(self, z: np.ndarray, p: np.ndarray, ref: np.ndarray, prev: np.ndarray
                ) -> np.ndarray:
        """The unit tangent at ``z`` oriented along ``prev``."""
        phase, phase_value = self._phase(ref, p)
        W = self.weights

        def closing(zz):
            return 0.0, W * prev
        _, A, _ = self._system(z, p, phase, phase_value, closing)
        return self.tangent_from(sla.lu_factor(A))

    # --- the orbit -------------------------------------------------------------------

    def unpack(self, z: np.ndarray, p: np.ndarray) -> Orbit:
        """The orbit of ``z`` sampled at the nodes of the sample mesh."""
        key = np.asarray(z, dtype=float).tobytes()
        got = self._orbits.get(key)
        if got is not None:
            return got
        n, T = self.n, float(z[-2])
        q = self.params(p, z[-1])
        times = self.mesh.times * T
        run = integrate.integrate(self.k.residual, z[:n], q, (0.0, T), times,
                                  rtol=self.rtol, atol=self.atol, surfaces=self.surfaces)
        if not run.finished or run.x.shape[0] != times.size:
            raise ShootingError(f"sampling the orbit: {run.message}")
        orbit = Orbit(run.x.copy(), T, q, self.mesh)
        if len(self._orbits) > 64:
            self._orbits.clear()
        self._orbits[key] = orbit
        return orbit

    def pack(self, orbit: Orbit) -> np.ndarray:
        return np.concatenate([orbit.U[0], [orbit.T, orbit.V]])

    def monodromy(self) -> np.ndarray:
        return self.Phi

    def multipliers(self) -> np.ndarray:
        """Floquet multipliers of the orbit last solved, the trivial one (nearest 1)
        first, then by modulus."""
        mu = np.linalg.eigvals(self.Phi)
        i = int(np.argmin(np.abs(mu - 1.0)))
        rest = np.delete(mu, i)
        return np.concatenate([[mu[i]], rest[np.argsort(-np.abs(rest))]])

    def guess(self, x0: np.ndarray, q: np.ndarray, rho: float, T: float, V: float
              ) -> np.ndarray:
        """The start ``x0 + 2 rho Re(q)`` the linearisation predicts near a Hopf point."""
        return np.concatenate([x0 + 2 * rho * np.real(q), [T, V]])

    def grow(self, orbit: Orbit) -> np.ndarray:
        """A direction in ``z`` that grows the orbit: its start minus its mean."""
        return np.concatenate([orbit.U[0] - orbit.U.mean(axis=0), [0.0, 0.0]])
