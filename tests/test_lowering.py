"""The chain rule of the lowering (derivation.lowering) on small chains: an intermediate
that is a function of one other is differentiated through it without assignments of
its own, with the derivatives SymPy gives the expanded expression; and no generated
kernel assigns a derivative that is a mere copy.

That whole models' kernels are their derivatives is checked against the symbolic
model (test_derivation) and finite differences (test_derivatives)."""

from __future__ import annotations

import re

import sympy as sp

from derivation import forces as F
from derivation.lowering import _propagate_copies, print_expr, tangent, total_derivatives
from derivation.model import Intermediate
from railhunt.model.sourcehash import GENERATED_DIR

x, y, u0, u1 = sp.symbols("x y u0 u1", real=True)
a, b, c, e, n, ninv = sp.symbols("a b c e n ninv", real=True)
# a of both variables; b and c functions of a alone (c through b and a); e of a and of
# x itself (not of one root); n a norm with its derivative rule, ninv of n alone by its
# rule
CHAIN = [
    Intermediate(a, x * y + x**2, "t"),
    Intermediate(b, sp.sin(a), "t"),
    Intermediate(c, b * a + sp.exp(a), "t"),
    Intermediate(e, sp.cos(a) + x, "t"),
    Intermediate(n, sp.sqrt(a**2 + y**2), "t", partials=((a, a * ninv), (y, y * ninv))),
    Intermediate(ninv, 1 / n, "t", partials=((n, -ninv**2),)),
]
OUTPUTS = [c * y + ninv, b + x, e * c]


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
    # a, e and n are assigned their derivatives; b, c (of a) and ninv (of n) are not
    assert names == {"d_a__x", "d_a__y", "d_e__x", "d_e__y", "d_n__x", "d_n__y"}
    point = _values(derivs)
    for k in entries:
        exact = sp.diff(_expanded(OUTPUTS[k.row], CHAIN), (x, y)[k.col])
        assert abs(float(k.expr.subs(point)) - float(exact.subs(point))) < 1e-12, k
    assert {(k.row, k.col) for k in entries} == {(r, col) for r in range(3) for col in range(2)}


def test_a_piecewise_function_of_one_intermediate_keeps_its_derivatives():
    """Its dm/dr is piecewise: written into other expressions CSE would evaluate a
    branch outside its condition (1/a at a = 0), so its derivatives stay
    intermediates of their own, which CSE leaves whole."""
    m = sp.Symbol("m", real=True)
    chain = CHAIN[:1] + [Intermediate(m, sp.Piecewise((1 / a, a > 0), (0, True)), "t")]
    derivs, entries = total_derivatives(chain, [m * y], (x, y))
    assert {d.symbol.name for d in derivs} >= {"d_m__x", "d_m__y"}
    assert all(d.expr.has(sp.Piecewise) for d in derivs if d.symbol.name.startswith("d_m"))
    direction = {x: u0, y: u1}
    tangents, _ = tangent(chain, [m * y], direction, "u", collapse=True)
    assert "du_m" in {t.symbol.name for t in tangents}


def test_a_copy_of_a_copy_leaves_no_dropped_name():
    """A shared term -d of an intermediate d that copies a parameter: both are dropped
    and what is printed names neither."""
    d, t0, t1, k = sp.symbols("d t0 t1 k", real=True)
    chosen = [Intermediate(d, k, "t")]
    expr_of = {d: k}
    rep_expr = {t0: -d, t1: x * t0}
    kept, expr_of, rep_expr, outs = _propagate_copies(chosen, expr_of, rep_expr,
                                                      [sp.sqrt(t0) + t1 * d], set())
    assert kept == [] and set(rep_expr) == {t1}
    printed = set().union(*(e.free_symbols for e in [*rep_expr.values(), *outs]))
    assert not printed & {d, t0} and outs == [sp.sqrt(-k) + t1 * k]
    assert rep_expr[t1] == -x * k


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


def test_generated_calls_pass_int64_not_literals():
    """numba compiles a called function once more for every literal argument value: the
    kernels pass the table reader's and H's integer arguments as int64 values (the
    compiled versions are checked after a call in test_polach and test_profile_contact,
    where the cache is cold)."""
    y_ = sp.Symbol("y", real=True)
    assert print_expr(F.ContactFunction(sp.Integer(2), sp.Integer(1), y_)).startswith(
        "contact_function(p, int64(")
    call = re.compile(r"\b(contact_function|atan_ratio)\(([^()]*(?:\([^()]*\))?[^()]*)")
    literal = re.compile(r"(^|, )\d+(,|$)")
    calls = 0
    for path in sorted(GENERATED_DIR.glob("*.py")):
        for name, args in call.findall(path.read_text()):
            calls += 1
            assert not literal.search(args), (path.name, name, args)
    assert calls > 1000
