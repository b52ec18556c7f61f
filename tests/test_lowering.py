"""The chain rule of the lowering (derivation.lowering) on small chains: an intermediate
that is a function of one other is differentiated through it without assignments of
its own, with the derivatives SymPy gives the expanded expression; and no generated
kernel assigns a derivative that is a mere copy.

That whole models' kernels are their derivatives is checked against the symbolic
model (test_derivation) and finite differences (test_derivatives)."""

from __future__ import annotations

import re

import sympy as sp

from derivation.lowering import tangent, total_derivatives
from derivation.model import Intermediate
from railhunt.model.sourcehash import GENERATED_DIR

x, y, u0, u1 = sp.symbols("x y u0 u1", real=True)
a, b, c, n, ninv = sp.symbols("a b c n ninv", real=True)
# a of both variables; b and c functions of a alone (c through b and a); n a norm with
# its derivative rule, ninv of n alone by its rule
CHAIN = [
    Intermediate(a, x * y + x**2, "t"),
    Intermediate(b, sp.sin(a), "t"),
    Intermediate(c, b * a + sp.exp(a), "t"),
    Intermediate(n, sp.sqrt(a**2 + y**2), "t", partials=((a, a * ninv), (y, y * ninv))),
    Intermediate(ninv, 1 / n, "t", partials=((n, -ninv**2),)),
]
OUTPUTS = [c * y + ninv, b + x]


def _expanded(expr, intermediates):
    """``expr`` in the variables alone: the intermediates substituted, latest first."""
    for m in reversed(intermediates):
        expr = expr.subs(m.symbol, m.expr)
    return expr


def _values(intermediates):
    """The intermediates' symbols -> their values at x = 0.7, y = -1.3 (ninv = 1 / n)."""
    point = {x: 0.7, y: -1.3, u0: 0.4, u1: -0.9}
    for m in CHAIN:
        point[m.symbol] = float(m.expr.subs(point))
    for m in intermediates:
        point[m.symbol] = float(m.expr.subs(point))
    return point


def test_a_function_of_one_intermediate_has_no_derivative_assignments():
    derivs, entries = total_derivatives(CHAIN, OUTPUTS, (x, y))
    names = {m.symbol.name for m in derivs}
    # a and n are assigned their derivatives; b, c (of a) and ninv (of n) are not
    assert names == {"d_a__x", "d_a__y", "d_n__x", "d_n__y"}
    point = _values(derivs)
    for e in entries:
        exact = sp.diff(_expanded(OUTPUTS[e.row], CHAIN), (x, y)[e.col])
        assert abs(float(e.expr.subs(point)) - float(exact.subs(point))) < 1e-12, e
    assert {(e.row, e.col) for e in entries} == {(0, 0), (0, 1), (1, 0), (1, 1)}


def test_a_collapsed_tangent_is_the_tangent():
    direction = {x: u0, y: u1}
    plain, f_plain = tangent(CHAIN, OUTPUTS, direction, "u")
    short, f_short = tangent(CHAIN, OUTPUTS, direction, "u", collapse=True)
    assert len(short) < len(plain)
    p_plain, p_short = _values(plain), _values(short)
    for e_plain, e_short, f in zip(f_plain, f_short, OUTPUTS):
        exact = sum(sp.diff(_expanded(f, CHAIN), v) * d for v, d in direction.items())
        assert abs(float(e_short.subs(p_short)) - float(e_plain.subs(p_plain))) < 1e-12
        assert abs(float(e_short.subs(p_short)) - float(exact.subs(p_short))) < 1e-12


def test_no_generated_kernel_assigns_a_copy():
    """A derivative that is a parameter, a shared term or its negation is written where
    it is used (every assignment is a statement numba types)."""
    copy = re.compile(r"^    (d_\w+__\w+|d[uvw]_\w+|t\d+) = -?[A-Za-z_]\w*(  #.*)?$")
    for path in sorted(GENERATED_DIR.glob("*.py")):
        lines = [line for line in path.read_text().splitlines() if copy.match(line)]
        assert not lines, (path.name, lines[:3])
