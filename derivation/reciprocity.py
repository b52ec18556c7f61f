"""Reciprocity and action-reaction of the suspension forces.

With creep and gravity removed, the generalised suspension forces ``Q(q, q')`` of a
passive suspension have symmetric stiffness and damping matrices
``K = -dQ/dq``, ``C = -dQ/dq'`` (Maxwell-Betti). Action-reaction is checked by rigid
motions of the whole vehicle, under which no spring or damper is deflected: a lateral
translation and a yaw rotation about the car body centre (wheelsets at ``+-Lc +- L1``)
must leave every suspension force zero. The rigid motions are taken with flat wheels
(``lam = 0``): on conical wheels the wheelset rolls as it moves across the rails
(35), a motion the suspension rightly resists.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derivation.consistent import SUSPENSION_OF, generalized_forces
from derivation.forces import LIBRARY, resolve
from derivation.model import MODEL_COORDINATES
from derivation.symbols import COORDINATES_21, PARAM, q, qd


@dataclass(frozen=True)
class Asymmetry:
    """``M[i, j] != M[j, i]`` for the stiffness (K) or damping (C) matrix."""

    matrix: str
    row: str
    col: str
    m_ij: sp.Expr
    m_ji: sp.Expr
    eq_row: str
    eq_col: str


@dataclass(frozen=True)
class RigidMotionForce:
    """A suspension force that a rigid motion of the whole vehicle does not cancel."""

    motion: str
    coord: str
    force: sp.Expr
    eq: str


def paper_forces() -> dict[str, sp.Expr]:
    """The printed suspension force or moment of each coordinate, (24)-(34)."""
    return {c: resolve(LIBRARY[SUSPENSION_OF[c]].symbol) for c in COORDINATES_21}


def paper_eqs() -> dict[str, str]:
    return {c: LIBRARY[SUSPENSION_OF[c]].eq for c in COORDINATES_21}


def forces(equations: str) -> dict[str, sp.Expr]:
    return paper_forces() if equations == "paper" else generalized_forces()


def restrict(Q: dict[str, sp.Expr], coords) -> dict[str, sp.Expr]:
    """The forces of a reduced model: removed coordinates and rates at zero."""
    zero = {s: 0 for c in COORDINATES_21 if c not in coords for s in (q(c), qd(c))}
    return {c: Q[c].xreplace(zero) for c in coords}


def asymmetries(Q: dict[str, sp.Expr], eqs: dict[str, str] | None = None) -> list[Asymmetry]:
    """Every pair with ``K[i, j] != K[j, i]`` or ``C[i, j] != C[j, i]``."""
    coords = list(Q)
    eqs = eqs or {c: "" for c in coords}
    out = []
    for name, var in (("K", q), ("C", qd)):
        M = {(i, j): sp.expand(-sp.diff(Q[i], var(j))) for i in coords for j in coords}
        for a, i in enumerate(coords):
            for j in coords[a + 1:]:
                if sp.expand(M[i, j] - M[j, i]) != 0:
                    out.append(Asymmetry(name, i, j, M[i, j], M[j, i], eqs[i], eqs[j]))
    return out


def _positions() -> dict[str, sp.Expr]:
    Lc, L1 = PARAM["Lc"], PARAM["L1"]
    x = {"c": sp.Integer(0), "t1": Lc, "t2": -Lc}
    for i, xt in ((1, Lc), (2, -Lc)):
        x[f"w{i}1"], x[f"w{i}2"] = xt + L1, xt - L1
    return x


def rigid_motion_forces(Q: dict[str, sp.Expr], eqs: dict[str, str] | None = None
                        ) -> list[RigidMotionForce]:
    """Suspension forces left by a rigid lateral translation or yaw rotation of the whole
    vehicle (flat wheels); there should be none."""
    coords = list(Q)
    eqs = eqs or {c: "" for c in coords}
    d, th = sp.Symbol("d", real=True), sp.Symbol("theta", real=True)
    x = _positions()
    motions = {"lateral translation d": {}, "yaw rotation theta about the car body centre": {}}
    for c in COORDINATES_21:
        base, body = c.split("_", 1)
        shift = {"lateral translation d": d if base == "y" else 0,
                 "yaw rotation theta about the car body centre":
                     (x[body] * th if base == "y" else th if base == "psi" else 0)}
        for m, value in shift.items():
            motions[m][q(c)] = value
            motions[m][qd(c)] = value  # the same motion as a rate
    out = []
    for m, sub in motions.items():
        for c in coords:
            f = sp.expand(Q[c].xreplace({PARAM["lam"]: 0}).xreplace(sub))
            if f != 0:
                out.append(RigidMotionForce(m, c, f, eqs[c]))
    return out


def model_checks(equations: str) -> dict[int, dict]:
    """Asymmetries of every model size, and the rigid-motion forces of the 21-DOF one."""
    Q = forces(equations)
    eqs = paper_eqs() if equations == "paper" else {c: "V, D" for c in COORDINATES_21}
    out = {}
    for dof, coords in MODEL_COORDINATES.items():
        out[dof] = {"asymmetries": asymmetries(restrict(Q, coords), eqs)}
    out[21]["rigid_motions"] = rigid_motion_forces(Q, eqs)
    return out
