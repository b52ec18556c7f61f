"""Re-derivation of the wheelset equations (10) and (11) and comparison with (36)-(39).

(10) and (11) are built from the creep forces and moments (12)-(16), the normal
forces (20)-(22), the contact positions (23) and the geometry (35), expanded to first
order in the wheelset's small quantities (``y, psi`` and their rates; the track
quantities ``kappa, phise`` and the saturation ``alpha`` are kept as they are, as the
printed equations keep them), and compared term by term with the printed equations.
The printed (11) is garbled (E6); it is read as

    I_wz psi'' = -I_wy V/r0 phi_w' + R_Rx F^n_Ry - R_Ry F^n_Rx + R_Lx F^n_Ly - R_Ly F^n_Lx
                 + (R_Rx N_Ry + R_Lx N_Ly) + M^n_Lz + M^n_Rz + M_sz.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derivation import forces as F
from derivation.forces import LIBRARY, resolve, sym
from derivation.model import motions
from derivation.symbols import PARAM, q, qd

_EPS = sp.Symbol("epsilon", positive=True)


@dataclass(frozen=True)
class Comparison:
    """A re-derived equation beside the printed one.

    Attributes:
        eq: the printed equation compared ("36"...).
        reading: which reading of the printed creep moment (16c) the derivation used.
        derived, printed: the right-hand sides, first order, expanded.
        differences: the terms of ``derived - printed`` (empty when identical).
    """

    eq: str
    wheelset: str
    reading: str
    derived: sp.Expr
    printed: sp.Expr
    differences: tuple[sp.Expr, ...]

    @property
    def identical(self) -> bool:
        return not self.differences


def first_order(expr: sp.Expr, small) -> sp.Expr:
    """The zeroth and first order terms of ``expr`` in the quantities ``small``."""
    scaled = expr.xreplace({s: _EPS * s for s in small})
    f0 = scaled.xreplace({_EPS: 0})
    f1 = sp.diff(scaled, _EPS).xreplace({_EPS: 0})
    return sp.expand(f0 + f1)


def _keep(ij: str) -> frozenset[str]:
    return frozenset({f"F_sy{ij}", f"M_sz{ij}", f"alpha_{ij}"})


def derived_rhs(i: int, j: int, printed_16c: bool = False) -> tuple[sp.Expr, sp.Expr]:
    """Right-hand sides of (10) and (11), resolved into states and parameters (the
    suspension force and moment kept as symbols), before expansion."""
    ij = f"{i}{j}"
    V, r0, kappa, g, phise = (PARAM[n] for n in ("V", "r0", "kappa", "g", "phise"))
    s = {k: sym(f"{k}{ij}") for k in (
        "Fnl_Lx", "Fnl_Ly", "Fnl_Rx", "Fnl_Ry", "Mnl_Lz", "Mnl_Rz", "N_Ly", "N_Ry",
        "R_Rx", "R_Ry", "R_Lx", "R_Ly", "phidot_w", "F_sy", "M_sz")}
    lateral = (s["Fnl_Ly"] + s["Fnl_Ry"] + s["N_Ly"] + s["N_Ry"] + s["F_sy"]
               + V**2 * kappa / g * F.W_ext - (F.W_ext + PARAM["mw"] * g) * phise)
    yaw = (-PARAM["Iwy"] * V / r0 * s["phidot_w"]
           + s["R_Rx"] * s["Fnl_Ry"] - s["R_Ry"] * s["Fnl_Rx"]
           + s["R_Lx"] * s["Fnl_Ly"] - s["R_Ly"] * s["Fnl_Lx"]
           + (s["R_Rx"] * s["N_Ry"] + s["R_Lx"] * s["N_Ly"])
           + s["Mnl_Lz"] + s["Mnl_Rz"] + s["M_sz"])
    moment = LIBRARY[f"Ms_Rz{ij}"]
    out = []
    for e in (lateral, yaw):
        e = resolve(e, _keep(ij) | {moment.key})
        if printed_16c:  # (16c) as printed: f12 in its second term (E2 reads f22)
            printed = moment.expr.xreplace({PARAM["f22"]: PARAM["f12"]})
            e = e.xreplace({moment.symbol: printed})
        out.append(resolve(e, _keep(ij)))
    return out[0], out[1]


def printed_rhs(i: int, j: int, creep: str) -> tuple[sp.Expr, sp.Expr]:
    """Right-hand sides of the printed (36)-(37) (nonlinear) or (38)-(39) (linear),
    moved into the form of (10)-(11): the lateral one with ``m_w V^2 kappa`` added."""
    ij = f"{i}{j}"
    m = motions(creep)
    lat, yaw = m[f"y_w{ij}"], m[f"psi_w{ij}"]
    V, kappa = PARAM["V"], PARAM["kappa"]
    lateral = resolve(lat.rhs, _keep(ij))
    return lateral, resolve(yaw.rhs, _keep(ij)), (lat.eq, yaw.eq), (V, kappa)


def compare(i: int = 1, j: int = 1) -> list[Comparison]:
    """(36), (37) with nonlinear and (38), (39) with linear creep, each against the
    derivation with the E2 reading of (16c) and with (16c) as printed."""
    ij = f"{i}{j}"
    small = [q(f"y_w{ij}"), q(f"psi_w{ij}"), qd(f"y_w{ij}"), qd(f"psi_w{ij}")]
    alpha = sp.Symbol(f"alpha_{ij}", real=True)
    out = []
    for printed_16c, reading in ((False, "E2: f22 in (16c)"), (True, "(16c) as printed")):
        d_lat, d_yaw = derived_rhs(i, j, printed_16c)
        for creep in ("nonlinear", "linear"):
            p_lat, p_yaw, eqs, _ = printed_rhs(i, j, creep)
            sub = {} if creep == "nonlinear" else {alpha: sp.Integer(1)}
            for eq, d, p in ((eqs[0], d_lat, p_lat), (eqs[1], d_yaw, p_yaw)):
                d1 = first_order(d.xreplace(sub), small)
                p1 = first_order(p, small)
                diff = sp.expand(d1 - p1)
                terms = tuple(sorted(sp.Add.make_args(diff), key=sp.default_sort_key)) \
                    if diff != 0 else ()
                out.append(Comparison(eq, ij, reading, d1, p1, terms))
    return out
