"""SymPy symbols of railhunt: coordinates, their rates and accelerations, parameters.

Coordinates follow MODEL.md, Table 1: truck ``i = 1`` front, ``2`` rear; wheelset
``j = 1`` front, ``2`` rear within its truck.
"""

from __future__ import annotations

import re

import sympy as sp

from derivation.params import KERNEL_PARAMS

TRUCKS = (1, 2)
WHEELSETS = (1, 2)

#: The 21 coordinates of the full model, in state order.
COORDINATES_21: tuple[str, ...] = (
    "y_w11", "psi_w11", "y_w12", "psi_w12",
    "y_w21", "psi_w21", "y_w22", "psi_w22",
    "y_t1", "z_t1", "phi_t1", "psi_t1",
    "y_t2", "z_t2", "phi_t2", "psi_t2",
    "y_c", "z_c", "phi_c", "theta_c", "psi_c",
)

_GREEK = {"psi": r"\psi", "phi": r"\phi", "theta": r"\theta"}


def coordinate_latex(name: str) -> str:
    """``psi_w11`` -> ``\\psi_{w11}``."""
    base, sub = name.split("_", 1)
    return f"{_GREEK.get(base, base)}_{{{sub}}}"


def _dotted(latex: str, dots: int) -> str:
    base, sub = re.match(r"(.*?)(_\{.*\})$", latex).groups()
    cmd = {1: r"\dot", 2: r"\ddot"}[dots]
    return f"{cmd}{{{base}}}{sub}"


class Coordinate:
    """A generalised coordinate with its rate and acceleration symbols."""

    def __init__(self, name: str):
        self.name = name
        self.q = sp.Symbol(name, real=True)
        self.qd = sp.Symbol(name + "_dot", real=True)
        self.qdd = sp.Symbol(name + "_ddot", real=True)
        self.latex = coordinate_latex(name)

    def latex_names(self) -> dict[sp.Symbol, str]:
        return {self.q: self.latex, self.qd: _dotted(self.latex, 1),
                self.qdd: _dotted(self.latex, 2)}


COORD: dict[str, Coordinate] = {n: Coordinate(n) for n in COORDINATES_21}

#: Parameter symbols by canonical name (all positive-real except where 0 is allowed).
PARAM: dict[str, sp.Symbol] = {p.name: sp.Symbol(p.name, real=True) for p in KERNEL_PARAMS}

LATEX_NAMES: dict[sp.Symbol, str] = {PARAM[p.name]: p.latex for p in KERNEL_PARAMS}
for _c in COORD.values():
    LATEX_NAMES.update(_c.latex_names())


def q(name: str) -> sp.Symbol:
    return COORD[name].q


def qd(name: str) -> sp.Symbol:
    return COORD[name].qd


def qdd(name: str) -> sp.Symbol:
    return COORD[name].qdd
