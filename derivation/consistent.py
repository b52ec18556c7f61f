"""The `consistent` suspension forces: from the springs' potential energy and the
dampers' dissipation function, over an explicit geometry of attachment points.

Every spring and damper joins two bodies; its deflection is written from the
coordinates of both, and the generalised force on coordinate ``q`` is

    Q_q = -dV/dq - dD/dq',   V = sum 1/2 k d^2,   D = sum 1/2 c d'^2,

so the stiffness and damping matrices are symmetric by construction and each
element's forces on its two bodies are equal and opposite.

Geometry (MODEL.md E9): truck ``i`` at ``x = +Lc`` (front) or ``-Lc``; wheelset ``j``
at ``x = +L1`` (front) or ``-L1`` from its truck centre, the primary lateral dampers at
``+-L2``; primary longitudinal, yaw and vertical elements at ``+-b1`` laterally,
secondary longitudinal and vertical springs at ``+-b2``, dampers at ``+-b3``; the
primary lateral dampers' wheelset ends sit on an arm ``L2 - L1`` from the axle. The
primary lateral elements act ``hT`` below the truck's roll axis, the secondary
lateral elements ``hc - hT`` below the car body's (the arms of (24), (26), (28), (30),
(32)); the wheelset rolls with the rails, ``phi_w = lam y_w / a`` (35), or the profile
contact's roll ``phi_w(y_w)``: the roll and its rate are named quantities of
:mod:`derivation.forces` here, and the generalised force on ``y_w`` takes the roll's
part by the chain rule (``phip_w = dphi_w/dy_w``).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derivation.forces import resolve, sym
from derivation.symbols import COORDINATES_21, PARAM, TRUCKS, WHEELSETS, q, qd

P = PARAM


@dataclass(frozen=True)
class Element:
    """One spring (or damper) type between two bodies.

    Attributes:
        name: what it is, e.g. "primary lateral spring, wheelset 11".
        coefficient: its stiffness or damping symbol.
        deflections: the deflection (rate) of each of its units (one per side).
        kind: "spring" or "damper".
        eq: the printed equations that contain it.
    """

    name: str
    coefficient: sp.Symbol
    deflections: tuple[sp.Expr, ...]
    kind: str
    eq: str


def _rate(expr: sp.Expr) -> sp.Expr:
    """The time derivative of a deflection linear in the coordinates."""
    return expr.xreplace({q(c): qd(c) for c in COORDINATES_21})


def elements() -> list[Element]:
    b1, b2, b3, L1, L2, Lc = (P[n] for n in ("b1", "b2", "b3", "L1", "L2", "Lc"))
    hT, hc = P["hT"], P["hc"]
    out: list[Element] = []
    for i in TRUCKS:
        yt, zt, pht, pst = (q(f"{n}_t{i}") for n in ("y", "z", "phi", "psi"))
        for j in WHEELSETS:
            ij = f"{i}{j}"
            xj = L1 if j == 1 else -L1
            xd = L2 if j == 1 else -L2
            yw, psw = q(f"y_w{ij}"), q(f"psi_w{ij}")
            phw, phwd = sym(f"phi_w{ij}"), sym(f"phidot_w{ij}")
            lat = yt + xj * pst + hT * pht - yw
            # the damper acts at +-L2: its wheelset end sits on an arm L2 - L1 from the
            # axle, so it joins the same two material points under any rigid motion
            lat_d = _rate(yt + xd * pst + hT * pht - yw - (xd - xj) * psw)
            out += [
                Element(f"primary lateral spring, wheelset {ij}", P["Kpy"], (lat, lat), "spring",
                        "24, 26, 28, 29"),
                Element(f"primary lateral damper, wheelset {ij}", P["Cpy"], (lat_d, lat_d),
                        "damper", "24, 26, 28, 29"),
                Element(f"primary longitudinal spring, wheelset {ij}", P["Kpx"],
                        (b1 * (pst - psw), -b1 * (pst - psw)), "spring", "25, 29"),
                Element(f"primary longitudinal damper, wheelset {ij}", P["Cpx"],
                        (_rate(b1 * (pst - psw)), _rate(-b1 * (pst - psw))), "damper", "25, 29"),
                Element(f"primary vertical spring, wheelset {ij}", P["Kpz"],
                        (zt + b1 * (pht - phw), zt - b1 * (pht - phw)), "spring", "27, 28"),
                Element(f"primary vertical damper, wheelset {ij}", P["Cpz"],
                        (_rate(zt + b1 * pht) - b1 * phwd, _rate(zt - b1 * pht) + b1 * phwd),
                        "damper", "27, 28"),
            ]
        xi = Lc if i == 1 else -Lc
        yc, zc, phc, thc, psc = (q(f"{n}_c") for n in ("y", "z", "phi", "theta", "psi"))
        lat = yc + xi * psc + (hc - hT) * phc - yt
        vert = [zc - xi * thc + s * b * phc - zt - s * b * pht for s in (1, -1) for b in (b2,)]
        vert_d = [_rate(zc - xi * thc + s * b3 * phc - zt - s * b3 * pht) for s in (1, -1)]
        out += [
            Element(f"secondary lateral spring, truck {i}", P["Ksy"], (lat, lat), "spring",
                    "26, 30, 32, 34"),
            Element(f"secondary lateral damper, truck {i}", P["Csy"], (_rate(lat),) * 2, "damper",
                    "26, 30, 32, 34"),
            Element(f"secondary longitudinal spring, truck {i}", P["Ksx"],
                    (b2 * (psc - pst), -b2 * (psc - pst)), "spring", "29, 34"),
            Element(f"secondary longitudinal damper, truck {i}", P["Csx"],
                    (_rate(b3 * (psc - pst)), _rate(-b3 * (psc - pst))), "damper", "29, 34"),
            Element(f"secondary vertical spring, truck {i}", P["Ksz"], tuple(vert), "spring",
                    "27, 28, 31, 32, 33"),
            Element(f"secondary vertical damper, truck {i}", P["Csz"], tuple(vert_d), "damper",
                    "27, 28, 31, 32, 33"),
        ]
    return out


def potential_and_dissipation() -> tuple[sp.Expr, sp.Expr]:
    V = D = sp.Integer(0)
    for e in elements():
        total = sum(d**2 for d in e.deflections) * e.coefficient / 2
        if e.kind == "spring":
            V += total
        else:
            D += total
    return V, D


#: the printed suspension force or moment that enters each coordinate's equation
SUSPENSION_OF = {}
for _i in TRUCKS:
    for _j in WHEELSETS:
        SUSPENSION_OF[f"y_w{_i}{_j}"] = f"F_sy{_i}{_j}"
        SUSPENSION_OF[f"psi_w{_i}{_j}"] = f"M_sz{_i}{_j}"
    SUSPENSION_OF.update({f"y_t{_i}": f"F_syt{_i}", f"z_t{_i}": f"F_szt{_i}",
                          f"phi_t{_i}": f"M_sxt{_i}", f"psi_t{_i}": f"M_szt{_i}"})
SUSPENSION_OF.update({"y_c": "F_syc", "z_c": "F_szc", "phi_c": "M_sxc", "theta_c": "M_syc",
                      "psi_c": "M_szc"})


def generalized_forces(raw: bool = False) -> dict[str, sp.Expr]:
    """``Q_q = -dV/dq - dD/dq'`` for each of the 21 coordinates (expanded), the wheelset
    roll ``phi_w(y_w)`` and its rate ``phip_w(y_w) ydot_w`` differentiated by the chain
    rule. ``raw``: the roll, its slope and its rate left as their symbols (for a model
    that takes them from the profile table); otherwise those of (35) substituted."""
    V, D = potential_and_dissipation()
    out = {}
    for c in COORDINATES_21:
        Q = -sp.diff(V, q(c)) - sp.diff(D, qd(c))
        if c.startswith("y_w"):
            ij = c[3:]
            slope = sym(f"phip_w{ij}")
            Q += -sp.diff(V, sym(f"phi_w{ij}")) * slope - sp.diff(D, sym(f"phidot_w{ij}")) * slope
        out[c] = sp.expand(Q if raw else resolve(Q))
    return out
