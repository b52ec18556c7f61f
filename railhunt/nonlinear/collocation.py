"""Periodic orbits by orthogonal collocation, with Floquet multipliers (as AUTO-07p).

A periodic orbit ``x(t) = x(t + T)`` of ``x' = f(x, V)`` is written in the scaled
time ``s = t / T`` in ``[0, 1]``, so ``u' = T f(u, V)`` with ``u(0) = u(1)``. The
discretisation, stage by stage:

1. Mesh: ``N`` intervals of ``[0, 1]`` (lengths ``h_i``); on each, ``u`` is the
   polynomial of degree ``m`` through ``m + 1`` equally spaced nodes. Neighbouring
   intervals share their end node and the last interval's end node is node 0, so the
   ``N m`` node values ``U`` (each a state) are continuous and periodic by
   construction.
2. Collocation: at the ``m`` Gauss-Legendre points of each interval,
   ``u'(c) / h_i - T f(u(c), V) = 0``: ``N m n`` equations for the ``N m n`` node
   values. Gauss collocation is superconvergent: the error at the nodes and in ``T``
   falls as ``h^(2m)``, inside an interval as ``h^(m+1)``.
3. Phase: the integral condition ``int_0^1 <u(s) - u_ref(s), u_ref'(s)>_w ds = 0``
   (``u_ref`` the previous orbit) fixes the time shift; with ``T`` and ``V``
   unknown, one more equation closes the system (a fixed speed, or pseudo-arclength
   in :mod:`railhunt.nonlinear.cycles`).
4. Newton's method on the whole system with the exact Jacobian: the generated
   ``jacobian`` at each collocation point (assembled by :func:`_assemble`, compiled
   with the kernel types of :mod:`railhunt.model.compiled`), the ``T`` column ``-f`` and the
   speed column ``-T df/dV`` by central differences in ``V``; the sparse matrix is
   factorised by SuperLU (``scipy.sparse.linalg.splu``).
5. Floquet multipliers: on each interval the linearised collocation equations with
   ``T`` and ``V`` fixed map the first node's perturbation to the last node's,
   ``v_end = Phi_i v_start`` (eliminate the interior nodes: one dense solve of order
   ``m n`` per interval); the monodromy matrix is ``Phi_N ... Phi_1`` and the
   multipliers are its eigenvalues, one of them the trivial multiplier 1 (the
   orbit's own tangent), whose distance from 1 measures the discretisation error.

The right-hand side may be only piecewise smooth (the flange's dead band, the creep
saturation law): Newton's method uses the Jacobian of the side each collocation point
is on, and converges as long as the collocation points do not straddle a kink in a
way that changes from iteration to iteration (a finer mesh helps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import types

from railhunt.model.compiled import F8M, F8V, JACOBIAN, RESIDUAL, _on_first_call

#: default mesh: intervals and polynomial degree (Gauss points per interval)
INTERVALS = 16
DEGREE = 4
#: points at which an orbit is sampled for its extremes (see Orbit.sample)
SAMPLES = 512
#: Newton's method on the collocation system
MAX_ITER = 10
STEP_TOL = 1e-9     # weighted norm of the last Newton step
BACKTRACK = 4       # halvings of a Newton step that does not reduce the residual
#: relative speed step of the central difference for df/dV
SPEED_STEP = 1e-6


class CollocationError(RuntimeError):
    """Newton's method on the collocation system did not converge."""


@_on_first_call(types.void(RESIDUAL, JACOBIAN, F8M, F8V, F8V, F8M, F8M, F8V, F8V, F8V, F8V))
def _assemble(residual, jacobian, U, h, p, Lv, Ld, TdV, R, D, cols):
    """Collocation residual ``R`` (N m n), the Jacobian's blocks ``D`` in the order
    (interval, point, row, node, column) and the ``T`` and ``V`` columns, interleaved
    in ``cols``, at the node values ``U`` (N m, n); ``TdV = [T, speed step]``."""
    M, n = U.shape
    N = h.size
    m = Lv.shape[0]
    T, dV = TdV[0], TdV[1]
    u, ud = np.empty(n), np.empty(n)
    f, fp, fm = np.empty(n), np.empty(n), np.empty(n)
    J = np.empty((n, n))
    pp, pm = p.copy(), p.copy()
    pp[-1] += dV
    pm[-1] -= dV
    for i in range(N):
        for k in range(m):
            u[:] = 0.0
            ud[:] = 0.0
            for j in range(m + 1):
                node = (i * m + j) % M
                for r in range(n):
                    u[r] += Lv[k, j] * U[node, r]
                    ud[r] += Ld[k, j] * U[node, r]
            residual(u, p, f)
            jacobian(u, p, J)
            residual(u, pp, fp)
            residual(u, pm, fm)
            row = (i * m + k) * n
            for r in range(n):
                R[row + r] = ud[r] / h[i] - T * f[r]
                cols[2 * (row + r)] = -f[r]
                cols[2 * (row + r) + 1] = -T * (fp[r] - fm[r]) / (2.0 * dV)
            base = row * (m + 1) * n
            for r in range(n):
                for j in range(m + 1):
                    at = base + (r * (m + 1) + j) * n
                    for c in range(n):
                        D[at + c] = -T * Lv[k, j] * J[r, c]
                    D[at + r] += Ld[k, j] / h[i]


def _lagrange(nodes: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values and derivatives of the Lagrange basis on ``nodes`` at ``points``."""
    V = np.vander(nodes, increasing=True)
    C = np.linalg.inv(V)  # column j: coefficients of L_j
    powers = np.arange(len(nodes))
    vals = points[:, None] ** powers[None, :]
    ders = np.zeros_like(vals)
    ders[:, 1:] = powers[1:] * points[:, None] ** (powers[1:] - 1)
    return vals @ C, ders @ C


@dataclass(frozen=True)
class Mesh:
    """``N`` intervals of [0, 1] with degree-``m`` Gauss collocation."""

    h: np.ndarray
    m: int

    @classmethod
    def uniform(cls, intervals: int = INTERVALS, degree: int = DEGREE) -> "Mesh":
        if intervals < 2 or degree < 1:
            raise ValueError("a mesh needs at least 2 intervals and degree 1")
        return cls(np.full(intervals, 1.0 / intervals), degree)

    @property
    def N(self) -> int:
        return len(self.h)

    @property
    def nodes(self) -> int:
        return self.N * self.m

    @property
    def times(self) -> np.ndarray:
        """The scaled time of each node, in [0, 1)."""
        starts = np.concatenate([[0.0], np.cumsum(self.h)[:-1]])
        z = np.arange(self.m) / self.m
        return (starts[:, None] + self.h[:, None] * z[None, :]).ravel()

    def basis(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _lagrange(np.linspace(0.0, 1.0, self.m + 1), points)

    def gauss(self) -> tuple[np.ndarray, np.ndarray]:
        z, w = np.polynomial.legendre.leggauss(self.m)
        return (z + 1) / 2, w / 2

    def node_index(self) -> np.ndarray:
        """(N, m + 1): the node of each interval's local node j (periodic)."""
        return (np.arange(self.N)[:, None] * self.m + np.arange(self.m + 1)[None, :]) \
            % self.nodes


@dataclass(frozen=True)
class Orbit:
    """A periodic orbit: node values ``U`` (nodes, n) on ``mesh``, period ``T`` (s)
    and the parameter vector ``p`` (continuation parameter last)."""

    U: np.ndarray
    T: float
    p: np.ndarray
    mesh: Mesh

    @property
    def V(self) -> float:
        return float(self.p[-1])

    def sample(self, per_interval: int | None = None) -> np.ndarray:
        """The orbit at ``per_interval`` equally spaced points of every interval
        (the polynomials themselves, not only the nodes): shape (N per_interval, n).
        By default at least ``SAMPLES`` points in all, so that the extremes of a
        near-sinusoid are within about 2e-5 of their value."""
        if per_interval is None:
            per_interval = max(8, -(-SAMPLES // self.mesh.N))
        z = np.arange(per_interval) / per_interval
        L, _ = self.mesh.basis(z)
        idx = self.mesh.node_index()
        return np.einsum("kj,ijr->ikr", L, self.U[idx]).reshape(-1, self.U.shape[1])

    def at(self, s: np.ndarray) -> np.ndarray:
        """The orbit at the scaled times ``s`` (taken modulo 1): shape (len(s), n)."""
        s = np.mod(np.asarray(s, dtype=float), 1.0)
        edges = np.concatenate([[0.0], np.cumsum(self.mesh.h)])
        i = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, self.mesh.N - 1)
        z = (s - edges[i]) / self.mesh.h[i]
        idx = self.mesh.node_index()
        out = np.empty((len(s), self.U.shape[1]))
        for k, (ii, zz) in enumerate(zip(i, z)):
            L, _ = self.mesh.basis(np.array([zz]))
            out[k] = L[0] @ self.U[idx[ii]]
        return out

    def on(self, mesh: "Mesh") -> "Orbit":
        """The same orbit on another mesh (its polynomials evaluated at the new nodes)."""
        return Orbit(self.at(mesh.times), self.T, self.p, mesh)

    def peak_to_peak(self, index: int) -> float:
        y = self.sample()[:, index]
        return float(y.max() - y.min())

    def amplitude(self, index: int) -> float:
        """Half the peak-to-peak excursion of state ``index``."""
        return 0.5 * self.peak_to_peak(index)

    def peak(self, indices) -> float:
        """The largest ``|x_i(t)|`` over the orbit and the states ``indices``."""
        return float(np.max(np.abs(self.sample()[:, indices])))


class Collocation:
    """The collocation system of one model on one mesh.

    Args:
        k: kernels with ``residual(x, p, out)``, ``jacobian(x, p, out)`` (numba
            dispatchers of the :mod:`railhunt.model.compiled` signatures) and ``n_states``.
        mesh: the mesh.
        scale: the size of each state (the weights ``1 / scale^2`` of the phase
            condition and of the norms), and of the period and the speed.
    """

    def __init__(self, k, mesh: Mesh, state_scale: np.ndarray, period_scale: float,
                 speed_scale: float):
        self.k, self.mesh = k, mesh
        self.n = n = k.n_states
        m, N, M = mesh.m, mesh.N, mesh.nodes
        self.Lv, self.Ld = (np.ascontiguousarray(a) for a in mesh.basis(mesh.gauss()[0]))
        self.size = M * n
        self.R = np.empty(self.size)
        self.D = np.empty(N * m * n * (m + 1) * n)
        self.cols = np.empty(2 * self.size)
        idx = mesh.node_index()  # (N, m+1)
        row = np.arange(self.size).reshape(N, m, n)
        # entry order of _assemble: (i, k, r, j, c)
        self.rows = np.broadcast_to(row[:, :, :, None, None], (N, m, n, m + 1, n)).ravel()
        colnode = idx[:, None, None, :, None] * n + np.arange(n)[None, None, None, None, :]
        self.colidx = np.broadcast_to(colnode, (N, m, n, m + 1, n)).ravel()
        w = 1.0 / np.asarray(state_scale, dtype=float) ** 2
        self.state_weight = w
        #: weights of the norm on z = (U, T, V): a mean over the nodes
        self.weights = np.concatenate([np.tile(w, M) / M,
                                       [1.0 / period_scale ** 2, 1.0 / speed_scale ** 2]])

    # --- the system ------------------------------------------------------------------

    def pack(self, orbit: Orbit) -> np.ndarray:
        return np.concatenate([orbit.U.ravel(), [orbit.T, orbit.V]])

    def unpack(self, z: np.ndarray, p: np.ndarray) -> Orbit:
        q = p.copy()
        q[-1] = z[-1]
        return Orbit(z[:self.size].reshape(self.mesh.nodes, self.n).copy(), float(z[-2]), q,
                     self.mesh)

    def evaluate(self, z: np.ndarray, p: np.ndarray) -> None:
        """Residual, blocks and border columns at ``z`` (into self.R, D, cols)."""
        U = np.ascontiguousarray(z[:self.size].reshape(self.mesh.nodes, self.n))
        q = np.ascontiguousarray(p, dtype=float).copy()
        q[-1] = z[-1]
        dV = SPEED_STEP * max(1.0, abs(q[-1]))
        _assemble(self.k.residual, self.k.jacobian, U, self.mesh.h, q, self.Lv, self.Ld,
                  np.array([z[-2], dV]), self.R, self.D, self.cols)

    def phase_row(self, ref: np.ndarray) -> np.ndarray:
        """Coefficients over ``U`` of ``int <u, u_ref'>_w ds`` (Gauss quadrature)."""
        mesh, n = self.mesh, self.n
        idx = mesh.node_index()
        Uref = ref[:self.size].reshape(mesh.nodes, n)[idx]            # (N, m+1, n)
        dref = np.einsum("kj,ijr->ikr", self.Ld, Uref) / mesh.h[:, None, None]
        _, gw = mesh.gauss()
        # coefficient of node (i, j): sum_k gw_k h_i Lv[k, j] w * dref[i, k]
        local = np.einsum("k,i,kj,ikr->ijr", gw, mesh.h, self.Lv, dref) * self.state_weight
        row = np.zeros((mesh.nodes, n))
        np.add.at(row, idx, local)
        return row.ravel()

    def matrix(self, phase: np.ndarray, last: np.ndarray) -> sp.csc_matrix:
        """The Newton matrix: collocation blocks with the T and V columns, the phase
        row and ``last`` (the closing equation's row over all of z)."""
        S = self.size
        rows = np.concatenate([self.rows, np.arange(S), np.arange(S),
                               np.full(S, S), np.full(S + 2, S + 1)])
        cols = np.concatenate([self.colidx, np.full(S, S), np.full(S, S + 1),
                               np.arange(S), np.arange(S + 2)])
        data = np.concatenate([self.D, self.cols[0::2], self.cols[1::2], phase, last])
        keep = data != 0.0  # the kernels' Jacobians are sparse: SuperLU factors less
        return sp.csc_matrix((data[keep], (rows[keep], cols[keep])), shape=(S + 2, S + 2))

    def norm(self, dz: np.ndarray) -> float:
        return math.sqrt(float(dz @ (self.weights * dz)))

    def solve(self, z0: np.ndarray, p: np.ndarray, ref: np.ndarray, closing,
              max_iter: int = MAX_ITER) -> tuple[np.ndarray, int, object]:
        """Newton's method from ``z0``, phase against ``ref``; ``closing(z)`` returns
        the last equation's value and its row. Returns (z, iterations, factor).

        A step that does not reduce the residual (weighted like the states) is halved
        up to ``BACKTRACK`` times: where the right-hand side has a kink (the flange's
        dead band) and a collocation point lies close to it, the full step can carry
        the point across and back from one iteration to the next (a cycle of two
        iterates the full step never leaves); the shorter step breaks it."""
        phase = self.phase_row(ref)
        phase_value0 = phase @ ref[:self.size]
        row_weight = np.tile(self.state_weight, self.mesh.nodes) / self.mesh.nodes

        def residual_at(z):
            self.evaluate(z, p)
            value, last = closing(z)
            r = np.concatenate([self.R, [phase @ z[:self.size] - phase_value0, value]])
            ok = np.all(np.isfinite(r)) and np.all(np.isfinite(self.D))
            size = math.sqrt(float(r[:-2] ** 2 @ row_weight + r[-2] ** 2 + r[-1] ** 2)) \
                if ok else math.inf
            return r, last, size

        z = z0.copy()
        r, last, size = residual_at(z)
        if not math.isfinite(size):
            raise CollocationError("the model is not finite on the orbit")
        for it in range(1, max_iter + 1):
            try:
                lu = spla.splu(self.matrix(phase, last))
                dz = -lu.solve(r)
            except RuntimeError as exc:  # SuperLU: exactly singular
                raise CollocationError(f"the collocation system is singular ({exc})") from None
            if not np.all(np.isfinite(dz)):
                raise CollocationError("the Newton step is not finite")
            step = self.norm(dz)
            if step <= STEP_TOL * max(1.0, self.norm(z)):
                z = z + dz
                residual_at(z)  # leave the blocks evaluated at the solution
                return z, it, lu
            z, (r, last, size) = damped_step(residual_at, z, dz, size)
            if not math.isfinite(size):
                raise CollocationError("the model is not finite on the orbit")
        raise CollocationError(f"Newton's method did not converge in {max_iter} iterations")

    def tangent_from(self, lu) -> np.ndarray:
        """The unit tangent from the factors :meth:`solve` returned for an arclength
        condition along ``prev``: the same matrix as :meth:`tangent`'s, at the last
        Newton iterate (within the convergence tolerance of the solution), so no
        factorisation more."""
        rhs = np.zeros(self.size + 2)
        rhs[-1] = 1.0
        t = lu.solve(rhs)
        return t / self.norm(t)

    def tangent(self, z: np.ndarray, p: np.ndarray, ref: np.ndarray, prev: np.ndarray
                ) -> np.ndarray:
        """The unit tangent (weighted norm) of the branch at ``z`` (evaluated there),
        oriented along ``prev``."""
        phase = self.phase_row(ref)
        lu = spla.splu(self.matrix(phase, self.weights * prev))
        rhs = np.zeros(self.size + 2)
        rhs[-1] = 1.0
        t = lu.solve(rhs)
        return t / self.norm(t)

    def guess(self, x0: np.ndarray, q: np.ndarray, rho: float, T: float, V: float
              ) -> np.ndarray:
        """``z`` of the orbit the linearisation predicts near a Hopf point."""
        return np.concatenate([harmonic_guess(x0, q, rho, self.mesh).ravel(), [T, V]])

    def grow(self, orbit: Orbit) -> np.ndarray:
        """A direction in ``z`` that grows the orbit: its oscillating part."""
        return np.concatenate([(orbit.U - orbit.U.mean(axis=0)).ravel(), [0.0, 0.0]])

    # --- Floquet multipliers -----------------------------------------------------------

    def monodromy(self) -> np.ndarray:
        """The monodromy matrix of the orbit last evaluated (see module doc, 5.)."""
        N, m, n = self.mesh.N, self.mesh.m, self.n
        D = self.D.reshape(N, m * n, (m + 1) * n)
        out = np.eye(n)
        for i in range(N):
            # the blocks are as sparse as the kernels' Jacobian (about 12 % for the
            # 20-DOF model): sparse factors cost less than dense ones
            rest = sp.csc_matrix(D[i, :, n:])
            try:
                Phi = -spla.splu(rest).solve(np.ascontiguousarray(D[i, :, :n]))[-n:]
            except RuntimeError as exc:
                raise CollocationError(f"an interval's collocation block is singular "
                                       f"({exc})") from None
            out = Phi @ out
        return out

    def multipliers(self) -> np.ndarray:
        """Floquet multipliers, the trivial one (nearest 1) first, then by modulus."""
        mu = np.linalg.eigvals(self.monodromy())
        i = int(np.argmin(np.abs(mu - 1.0)))
        rest = np.delete(mu, i)
        return np.concatenate([[mu[i]], rest[np.argsort(-np.abs(rest))]])


def damped_step(evaluate, z: np.ndarray, dz: np.ndarray, size: float,
                backtrack: int = BACKTRACK):
    """The Newton step ``dz`` from ``z``, halved up to ``backtrack`` times until
    ``evaluate(trial)`` (a tuple whose last item is the residual's size) is smaller than
    ``size``. Returns (trial, evaluate(trial))."""
    lam = 1.0
    for _ in range(backtrack + 1):
        trial = z + lam * dz
        got = evaluate(trial)
        if got[-1] < size or lam <= 0.5 ** backtrack:
            break
        lam /= 2
    return trial, got


def harmonic_guess(x0: np.ndarray, q: np.ndarray, rho: float, mesh: Mesh) -> np.ndarray:
    """Node values of ``x0 + 2 rho Re(q exp(2 pi i s))``: the orbit the linearisation
    predicts near a Hopf point (``q`` the eigenvector of ``i omega``)."""
    s = mesh.times
    return x0[None, :] + 2 * rho * np.real(q[None, :] * np.exp(2j * np.pi * s)[:, None])
