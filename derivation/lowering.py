"""Lowering a :class:`~derivation.model.ModelDescription` to printable kernels.

Stages, each with its input and output:

1. :func:`check_symbols` -- ModelDescription -> None. Every free symbol of every
   output and intermediate must be a state, a parameter or an earlier intermediate;
   otherwise :class:`UnknownSymbolError` names the symbols.
2. Differentiation through the named intermediates (Kalker forces, their norms,
   ``beta`` and ``alpha``), never of the expanded residual, so the derivative of
   ``alpha`` through ``beta`` is exact and the norm's derivative follows its
   subgradient rule at zero:

   a. :func:`total_derivatives` -- (intermediates, outputs, variables) -> (derivative
      intermediates ``d_<m>__<var>``, sparse entries): every partial derivative by the
      chain rule; the Jacobian ``df/dx``, ``df/dp`` and ``d(J v)/dp``. An intermediate
      that is a function of one other, its root (Polach's ``z``, ``H(z)`` and ``c`` of
      ``s``, the friction of the slip velocity, alpha of beta), has no derivative
      intermediates: its derivatives are ``dm/dr`` times the root's.
   b. :func:`tangent` -- (intermediates, outputs, direction) -> (tangent intermediates
      ``d<u>_<m>``, directional derivatives): forward-mode propagation along a
      symbolic direction ``u``. Applied twice (``u``, then ``v``) it gives the
      bilinear form ``B(u, v)``, three times the trilinear form ``C(u, v, w)``, and
      once (``v``) the product ``J v`` that ``d(J v)/dp`` differentiates (there with
      the roots of 2a: written inline, a higher form's tangents of them would grow).
3. :func:`schedule` -- outputs -> :class:`KernelSource`. Prunes the intermediates to
   those the outputs need, runs one common subexpression elimination over them and
   the outputs with a fixed symbol prefix (piecewise intermediates are left whole, so
   no branch is evaluated outside its condition), substitutes the intermediates and
   shared terms that are then copies (a number, a symbol or its negation), and prints
   every assignment as a Python/numba statement, each shared subexpression just before
   its first use.
4. :func:`lower` -- ModelDescription -> :class:`LoweredModule`: plain strings and
   numbers (no SymPy objects) for the templates. It first splits the model
   (:func:`derivation.outline.split`): each wheelset's contact terms are lowered once,
   as the kernels of one wheelset that add into ``out`` at its state indices, and the
   model's kernels hold the rest and call them per wheelset; stages 2-3 run on both
   parts alike (:func:`_forms`).

A model that carries every contact law (``contact=None``) has one more input besides
the states and parameters: the law (:data:`derivation.model.LAW`), an argument of
every kernel. Its switches are piecewise-constant intermediates without derivatives,
so each law's Jacobian and higher derivatives are exactly those of a model of that
law alone.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from functools import lru_cache

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from derivation.model import Intermediate, ModelDescription
from derivation.params import KERNEL_PARAMS

#: where the profile contact's table starts in the parameter vector: after every kernel
#: parameter but the speed, which is always the last element (``p[p.shape[0] - 1]``),
#: so a vector without a table is the kernel parameters alone
TABLE_BASE = len(KERNEL_PARAMS) - 1


class UnknownSymbolError(ValueError):
    """An output contains a symbol that is neither a state nor a parameter."""


class KernelPrinter(PythonCodePrinter):
    """Prints scalar expressions for numba: float literals, ``math`` functions,
    ``Piecewise`` as conditional expressions. The integer arguments of the run-time
    functions are printed as ``int64`` values: numba compiles a called function once
    more for every literal value of an argument (eleven versions of contact_function
    for a profile model's residual and Jacobian, 3.7 s of its 7.5 s cold compile)."""

    def _print_ContactFunction(self, expr):
        k, n, y = expr.args
        return (f"contact_function(p, int64({TABLE_BASE}), int64({int(k)}), int64({int(n)}), "
                f"{self._print(y)})")

    def _print_AtanRatio(self, expr):
        n, z = expr.args
        return f"atan_ratio(int64({int(n)}), {self._print(z)})"

    def _print_Rational(self, expr):
        return repr(float(expr))

    def _print_Half(self, expr):
        return "0.5"

    def _print_Integer(self, expr):
        return f"{int(expr)}.0"

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 2 <= int(exp) <= 4:
            b = self.parenthesize(base, sp.printing.precedence.PRECEDENCE["Mul"] + 1)
            # parenthesised: the Mul printer places this after "/" as if it were a Pow
            return "(" + "*".join([b] * int(exp)) + ")"
        if exp == -1:
            return f"(1.0/{self.parenthesize(base, sp.printing.precedence.PRECEDENCE['Pow'])})"
        return super()._print_Pow(expr, rational=rational)


_PRINTER = KernelPrinter({"fully_qualified_modules": True, "standard": "python3"})


def print_expr(expr: sp.Expr) -> str:
    return _PRINTER.doprint(expr)


def check_symbols(model: ModelDescription) -> None:
    """Stage 1: every free symbol must be a state, a parameter or an intermediate.

    Raises:
        UnknownSymbolError: naming every offending symbol.
    """
    # walked in evaluation order instead of expanded: each intermediate may use the
    # states, the parameters and the intermediates before it
    allowed = set(model.states) | set(model.params) | set(model.inputs)
    unknown: set[sp.Symbol] = set()
    for m in model.intermediates:
        unknown |= m.expr.free_symbols - allowed
        allowed.add(m.symbol)
    for e in list(model.residual) + list(model.creep_outputs) + list(model.norm_outputs):
        unknown |= e.free_symbols - allowed
    if unknown:
        names = ", ".join(sorted(s.name for s in unknown))
        raise UnknownSymbolError(
            f"model {model.name}: residual contains symbol(s) that are neither states "
            f"nor parameters: {names}")


@lru_cache(maxsize=None)
def _diff(expr: sp.Expr, var: sp.Symbol) -> sp.Expr:
    """``d expr / d var``: the sum, product and power rules applied directly.

    Gives the same expression as ``sympy.diff`` (which it falls back to for other
    nodes, ``Piecewise`` for one) about ten times faster, because it skips SymPy's
    general ``Derivative`` machinery; remembered, as the 16 modules share terms.
    """
    if var not in expr.free_symbols:
        return sp.S.Zero
    if expr == var:
        return sp.S.One
    if expr.is_Add:
        return sp.Add(*[_diff(a, var) for a in expr.args])
    if expr.is_Mul:
        args, terms = expr.args, []
        for i, a in enumerate(args):
            da = _diff(a, var)
            if da != 0:
                terms.append(sp.Mul(*(args[:i] + (da,) + args[i + 1:])))
        return sp.Add(*terms)
    if expr.is_Pow and var not in expr.exp.free_symbols:
        base, exp = expr.args
        return exp * base ** (exp - 1) * _diff(base, var)
    return sp.diff(expr, var)


def _symbol_deps(expr: sp.Expr, candidates: dict[sp.Symbol, object]) -> list[sp.Symbol]:
    return sorted(expr.free_symbols & candidates.keys(), key=lambda s: s.name)


def _pieces(expr: sp.Expr, candidates: dict[sp.Symbol, object]
            ) -> list[tuple[sp.Symbol, sp.Expr]]:
    """``(s, d expr / d s)`` for each of ``candidates`` that ``expr`` depends on, by
    name: the terms of the chain rule through them."""
    return [(s, _diff(expr, s)) for s in _symbol_deps(expr, candidates)]


@dataclass(frozen=True)
class JacobianEntry:
    """One nonzero entry of a derivative matrix (df/dx, df/dp, d(J v)/dp)."""

    row: int
    col: int
    expr: sp.Expr


def total_derivatives(intermediates: list[Intermediate], outputs: list[sp.Expr],
                      wrt: tuple[sp.Symbol, ...]
                      ) -> tuple[list[Intermediate], list[JacobianEntry]]:
    """Stage 2a: ``d output_r / d wrt_c`` by the chain rule through ``intermediates``.

    Args:
        intermediates: in evaluation order; one with ``partials`` is differentiated by
            that rule (it depends on nothing else), any other by differentiating its
            expression in the earlier intermediates and in ``wrt``.
        outputs: expressions in ``wrt``, other constants and the intermediates.
        wrt: the variables (states or parameters).

    Returns:
        The derivative intermediates ``d_<m>__<var>`` (in evaluation order; none for an
        intermediate of one root, whose derivatives are written as ``dm/dr`` times the
        root's where they are used) and the nonzero entries, in row-major order.
    """
    wrt_set = set(wrt)
    inter = {m.symbol: m for m in intermediates}
    # derivative of each intermediate with respect to each variable: a symbol, or a
    # multiple of its root's (below)
    dsym: dict[sp.Symbol, dict[sp.Symbol, sp.Expr]] = {}
    # m -> (r, g): dm/dx = g dr/dx for every x, m a function of the intermediate r alone
    roots: dict[sp.Symbol, tuple[sp.Symbol, sp.Expr]] = {}
    derivs: list[Intermediate] = []
    for m in intermediates:
        if m.partials is not None:
            pieces = list(m.partials)
        else:
            pieces = _pieces(m.expr, inter)
        explicit = set() if m.partials is not None else (m.expr.free_symbols & wrt_set)
        dsym[m.symbol] = {}
        live = [(s, ds) for s, ds in pieces if dsym.get(s) or s in wrt_set]
        root = None if explicit or wrt_set.intersection(s for s, _ in live) \
            else _single_root(live, roots)
        if root is not None:
            # a function of one intermediate r (z = kS^2 s, H(z), mu(w)): its derivatives
            # are g dr/dx with g = dm/dr, not assignments of their own (CSE computes g
            # once), where each variable took one
            roots[m.symbol] = root
            r, g = root
            dsym[m.symbol] = {x: g * d for x, d in dsym[r].items()} if g != 0 else {}
            continue
        reached = explicit.union(*(dsym[s].keys() for s, _ in pieces if s in dsym),
                                 (s for s, _ in pieces if s in wrt_set))
        for x in wrt:
            if x not in reached:
                continue
            total = _diff(m.expr, x) if x in explicit else sp.Integer(0)
            for s, ds in pieces:
                if s in dsym and x in dsym[s]:
                    total += ds * dsym[s][x]
                elif s == x:
                    total += ds
            if total != 0:
                d = sp.Symbol(f"d_{m.symbol.name}__{x.name}", real=True)
                dsym[m.symbol][x] = d
                derivs.append(Intermediate(d, total, m.eq))
    entries = []
    for r, f in enumerate(outputs):
        deps = _symbol_deps(f, inter)
        partial = {s: _diff(f, s) for s in deps}
        explicit = f.free_symbols & wrt_set
        reached = explicit.union(*(dsym[s].keys() for s in deps))
        for c, x in enumerate(wrt):
            if x not in reached:
                continue
            total = _diff(f, x) if x in explicit else sp.Integer(0)
            for s in deps:
                if x in dsym[s]:
                    total += partial[s] * dsym[s][x]
            if total != 0:
                entries.append(JacobianEntry(r, c, total))
    return derivs, entries


def _single_root(pieces, roots):
    """``(r, dm/dr)`` if every argument ``s`` (with ``dm/ds``, ``pieces``) of an
    intermediate ``m`` is ``r`` or a function of ``r`` alone (``roots``), else None.

    None too where ``dm/dr`` is piecewise: written into other expressions it would go
    through CSE, which evaluates a branch outside its condition (1/b where b = 0); as
    an intermediate of its own it is left whole (:func:`schedule`)."""
    found, total = None, sp.S.Zero
    for s, ds in pieces:
        r, g = roots.get(s, (s, sp.S.One))
        if found is not None and r != found:
            return None
        found, total = r, total + ds * g
    return None if found is None or total.has(sp.Piecewise) else (found, total)


def direction_symbols(name: str, n: int) -> tuple[sp.Symbol, ...]:
    """``name0 .. name{n-1}``: the components of a direction argument of a kernel."""
    return tuple(sp.Symbol(f"{name}{i}", real=True) for i in range(n))


def tangent(intermediates: list[Intermediate], outputs: list[sp.Expr],
            direction: dict[sp.Symbol, sp.Symbol], tag: str, collapse: bool = False
            ) -> tuple[list[Intermediate], list[sp.Expr]]:
    """Stage 2b: the directional derivative ``d/ds`` at ``s = 0`` along ``x + s u``.

    Forward mode: the tangent of each intermediate ``m`` is the sum over its arguments
    of ``dm/darg * tangent(arg)`` (by its ``partials`` rule where it has one), and the
    tangent of a state is its component of the direction. Only the named
    intermediates and the outputs are differentiated, so the expressions stay small;
    applying this again to its own result gives the higher forms.

    Args:
        intermediates: in evaluation order (earlier tangents included).
        outputs: the expressions to differentiate.
        direction: state symbol -> direction component symbol.
        tag: the direction's name; the tangent of ``m`` is ``d<tag>_<m>``.
        collapse: the tangent of a function of one argument ``r`` is ``dm/dr`` times
            ``r``'s, written where it is used instead of assigned. Fewer statements for
            ``J v``; not for the bilinear and trilinear forms, whose next tangents
            would differentiate those products (the 20-DOF Polach C: 386 -> 413).

    Returns:
        The nonzero tangent intermediates (in evaluation order) and the tangents of
        ``outputs``.
    """
    tan: dict[sp.Symbol, sp.Expr] = dict(direction)

    def along(expr: sp.Expr) -> sp.Expr:
        return sp.Add(*[ds * tan[s] for s, ds in _pieces(expr, tan)])

    new: list[Intermediate] = []
    roots: dict[sp.Symbol, tuple[sp.Symbol, sp.Expr]] = {}
    for m in intermediates:
        if m.partials is not None:
            pieces = [(s, ds) for s, ds in m.partials if s in tan]
        else:
            pieces = _pieces(m.expr, tan)
        root = _single_root(pieces, roots) if collapse else None
        if root is not None:
            # a function of one argument r: its tangent g tan(r) (g = dm/dr) is written
            # where it is used, not assigned (as in total_derivatives)
            roots[m.symbol] = root
            tan[m.symbol] = root[1] * tan[root[0]]
            continue
        total = sp.Add(*[ds * tan[s] for s, ds in pieces])
        if total != 0:
            d = sp.Symbol(f"d{tag}_{m.symbol.name}", real=True)
            tan[m.symbol] = d
            new.append(Intermediate(d, total, m.eq))
    return new, [along(f) for f in outputs]


@dataclass(frozen=True)
class KernelSource:
    """One printed kernel: plain strings only.

    Attributes:
        inputs: ``name = x[i]`` / ``name = p[j]`` lines.
        intermediates: assignments of named intermediate terms (with their equations),
            each preceded by the common subexpressions it is the first to use.
        cse: assignments of the other common subexpressions (used by the outputs).
        outputs: ``out[...] = ...`` lines.
        n_ops: operation count of all assignments (SymPy ``count_ops``).
        zero_fill: the statement that zeroes ``out`` before the outputs (sparse
            outputs), or "".
    """

    inputs: tuple[str, ...]
    intermediates: tuple[str, ...]
    cse: tuple[str, ...]
    outputs: tuple[str, ...]
    n_ops: int
    zero_fill: str


def schedule(model: ModelDescription, targets: list[tuple[str, sp.Expr]],
             available: list[Intermediate], zero_fill: str = "",
             vectors: tuple[tuple[str, tuple[sp.Symbol, ...]], ...] = (),
             state_refs: tuple[str, ...] | None = None, assign: str = "=") -> KernelSource:
    """Stage 3: order, prune, CSE and print the assignments that compute ``targets``.

    Args:
        targets: (left-hand side text, expression) pairs, e.g. ``("out[3]", expr)``.
        available: intermediates (in evaluation order) the targets may use.
        zero_fill: the statement zeroing ``out`` first ("" for dense outputs).
        vectors: further array arguments (name, component symbols), e.g. directions.
        state_refs: the index of each state (and vector component) in its array as
            printed (the wheelset kernel's index arguments); None: its position.
        assign: the outputs' assignment operator ("+=" adds to ``out``).
    """
    by_symbol = {m.symbol: m for m in available}
    needed: set[sp.Symbol] = set()
    stack = [s for _, e in targets for s in e.free_symbols if s in by_symbol]
    while stack:
        s = stack.pop()
        if s in needed:
            continue
        needed.add(s)
        # a derivative rule (partials) is used only through the derivative
        # intermediates built from it, which name what they need
        stack.extend(d for d in by_symbol[s].expr.free_symbols if d in by_symbol)
    chosen = [m for m in available if m.symbol in needed]

    # One CSE over the intermediates and the outputs, so the many derivative
    # intermediates share their work too. A piecewise intermediate is left whole:
    # CSE would evaluate its branches (1/|F| where |F| = 0) unconditionally.
    shared = [m for m in chosen if not m.expr.has(sp.Piecewise)]
    replacements, reduced = sp.cse([m.expr for m in shared] + [e for _, e in targets],
                                   symbols=sp.numbered_symbols("t"), order="canonical")
    expr_of = {m.symbol: m.expr for m in chosen}
    expr_of.update(zip((m.symbol for m in shared), reduced))
    out_exprs = reduced[len(shared):]
    order = {s: i for i, (s, _) in enumerate(replacements)}
    rep_expr = dict(replacements)
    chosen, expr_of, rep_expr, out_exprs = _propagate_copies(
        chosen, expr_of, rep_expr, out_exprs, {m.symbol for m in model.intermediates})
    emitted: set[sp.Symbol] = set()

    def pending(expr: sp.Expr) -> list[sp.Symbol]:
        """The not yet printed subexpressions ``expr`` needs, in CSE order."""
        found, stack = set(), [s for s in expr.free_symbols if s in order]
        while stack:
            s = stack.pop()
            if s not in found and s not in emitted:
                found.add(s)
                stack.extend(d for d in rep_expr[s].free_symbols if d in order)
        emitted.update(found)
        return sorted(found, key=order.get)

    inter_lines: list[str] = []
    assigned: list[sp.Expr] = []
    for m in chosen:
        for s in pending(expr_of[m.symbol]):
            inter_lines.append(f"{s.name} = {print_expr(rep_expr[s])}")
            assigned.append(rep_expr[s])
        inter_lines.append(f"{m.symbol.name} = {print_expr(expr_of[m.symbol])}  # ({m.eq})")
        assigned.append(expr_of[m.symbol])
    cse_lines = []
    for s in pending(sp.Tuple(*out_exprs)):
        cse_lines.append(f"{s.name} = {print_expr(rep_expr[s])}")
        assigned.append(rep_expr[s])
    out_lines = tuple(f"{lhs} {assign} {print_expr(e)}"
                      for (lhs, _), e in zip(targets, out_exprs))
    assigned += out_exprs
    ops = sum(sp.count_ops(e) for e in assigned)

    used = set().union(*(e.free_symbols for e in assigned))
    refs = state_refs or tuple(str(i) for i in range(len(model.states)))
    inputs = []
    for i, s in enumerate(model.states):
        if s in used:
            inputs.append(f"{s.name} = x[{refs[i]}]")
    last = len(model.params) - 1
    for j, s in enumerate(model.params):
        if s in used:
            # the speed is the last element: a profile table sits before it
            inputs.append(f"{s.name} = p[p.shape[0] - 1]" if j == last else f"{s.name} = p[{j}]")
    for array, symbols in vectors:
        inputs += [f"{s.name} = {array}[{refs[i]}]" for i, s in enumerate(symbols) if s in used]
    return KernelSource(tuple(inputs), tuple(inter_lines), tuple(cse_lines), out_lines,
                        int(ops), zero_fill)


def _is_copy(expr: sp.Expr) -> bool:
    """A number, a symbol or a negated symbol: nothing to compute."""
    return expr.is_Atom or (expr.is_Mul and len(expr.args) == 2
                            and expr.args[0] is sp.S.NegativeOne and expr.args[1].is_Symbol)


def _propagate_copies(chosen, expr_of, rep_expr, out_exprs, named):
    """The intermediates (derivatives, tangents) and CSE symbols that are copies
    (:func:`_is_copy`: a number, a symbol or a negated symbol; after CSE most
    derivatives of the Kalker forces and creepages are a parameter or a shared term)
    replaced by what they copy and not assigned: every assignment is a statement numba
    types, and a kernel's cold compile grows with its statements. The model's named
    intermediates (``named``: Fs_Lx11, ...) keep their assignments, as a reader checks
    them against the paper's equations.

    A copy may copy another (a CSE symbol ``-d`` of an intermediate ``d`` that copies a
    parameter), so the copies are resolved until none names another before they are
    substituted: no dropped name is left in what is printed."""
    copies = {t: e for t, e in rep_expr.items() if _is_copy(e)}
    copies.update((m.symbol, expr_of[m.symbol]) for m in chosen
                  if m.symbol not in named and _is_copy(expr_of[m.symbol]))
    if not copies:
        return chosen, expr_of, rep_expr, out_exprs
    # each copies something defined before it, so this ends (at most len(copies) rounds)
    while any(e.free_symbols & copies.keys() for e in copies.values()):
        copies = {s: e.xreplace(copies) for s, e in copies.items()}
    return ([m for m in chosen if m.symbol not in copies],
            {s: e.xreplace(copies) for s, e in expr_of.items()},
            {s: e.xreplace(copies) for s, e in rep_expr.items() if s not in copies},
            [e.xreplace(copies) for e in out_exprs])


@dataclass(frozen=True)
class LoweredModule:
    """Stage 4 output: everything a template needs, as plain data."""

    name: str
    dof: int
    creep: str
    equations: str
    contact: str | None
    contacts: tuple[str, ...]
    state_names: tuple[str, ...]
    param_names: tuple[str, ...]
    creep_names: tuple[str, ...]
    norm_names: tuple[str, ...]
    residual: KernelSource
    jacobian: KernelSource
    beta: KernelSource
    creep_norms: KernelSource
    B: KernelSource
    C: KernelSource
    dfdp: KernelSource
    djvdp: KernelSource
    n_jacobian_nonzeros: int
    jacobian_pattern: tuple[tuple[int, int], ...]
    #: the wheelset kernel of each kernel but beta and creep_norms, by kernel name; None
    #: when lowered without it (``lower(..., wheelset=False)``, :func:`with_wheelset`)
    wheelset: dict[str, KernelSource] | None
    #: each wheelset's four state indices, as the wheelset kernel takes them
    wheelsets: tuple[tuple[int, int, int, int], ...]
    #: what the wheelset kernel is lowered from (its states, the parameters, its
    #: intermediates and contact terms), as the SHA-256 of their ``srepr``: two models
    #: with the same digest have the same wheelset kernels
    wheelset_digest: str
    #: the wheelset kernel's Jacobian entries (row of WHEELSET_ROWS, column of its four
    #: states), or None with ``wheelset`` None
    wheelset_cells: tuple[tuple[int, int], ...] | None


_ZERO_VECTOR = "out[:] = 0.0"
_ZERO_MATRIX = "out[:, :] = 0.0"


def _forms(model: ModelDescription, inter: list[Intermediate], outputs: list[sp.Expr],
           rows: tuple[str, ...] | None = None, state_refs: tuple[str, ...] | None = None
           ) -> tuple[dict[str, KernelSource], list[JacobianEntry]]:
    """The residual, jacobian, B, C, dfdp and djvdp kernels of ``outputs`` (one per row)
    in ``model.states``, and the Jacobian's entries.

    ``rows`` and ``state_refs`` None: the model's kernels (rows and columns by position,
    outputs written into a zeroed ``out``); else the printed index of each output row
    and state, and the outputs are added to ``out`` (the wheelset kernel,
    :mod:`derivation.outline`).
    """
    add = rows is not None
    rows = rows or tuple(str(r) for r in range(len(outputs)))
    refs = state_refs or tuple(str(c) for c in range(len(model.states)))
    zero_vector, zero_matrix = ("", "") if add else (_ZERO_VECTOR, _ZERO_MATRIX)
    opts = {"state_refs": state_refs, "assign": "+=" if add else "="}

    def by_state(entries):
        return [(f"out[{rows[e.row]}, {refs[e.col]}]", e.expr) for e in entries]

    def by_param(entries):
        return [(f"out[{rows[e.row]}, {e.col}]", e.expr) for e in entries]

    def vector(exprs):
        return [(f"out[{rows[k]}]", e) for k, e in enumerate(exprs) if e != 0 or not add]

    states = model.states
    out = {}
    derivs, entries = total_derivatives(inter, outputs, states)
    out["residual"] = schedule(model, vector(outputs), inter, **opts)
    out["jacobian"] = schedule(model, by_state(entries), inter + derivs,
                               zero_fill=zero_matrix, **opts)
    n = len(states)
    u, v, w = (direction_symbols(name, n) for name in "uvw")
    # forward mode through the intermediates: f -> f'[u] -> B(u, v) -> C(u, v, w)
    du, f_u = tangent(inter, outputs, dict(zip(states, u)), "u")
    dv, f_uv = tangent(inter + du, f_u, dict(zip(states, v)), "v")
    dw, f_uvw = tangent(inter + du + dv, f_uv, dict(zip(states, w)), "w")
    nonzero = [(lhs, e) for lhs, e in vector(f_uv) if e != 0]
    out["B"] = schedule(model, nonzero, inter + du + dv, zero_fill=zero_vector,
                        vectors=(("u", u), ("v", v)), **opts)
    nonzero = [(lhs, e) for lhs, e in vector(f_uvw) if e != 0]
    out["C"] = schedule(model, nonzero, inter + du + dv + dw, zero_fill=zero_vector,
                        vectors=(("u", u), ("v", v), ("w", w)), **opts)
    dp_inter, dp_entries = total_derivatives(inter, outputs, model.params)
    out["dfdp"] = schedule(model, by_param(dp_entries), inter + dp_inter,
                           zero_fill=zero_matrix, **opts)
    # J v is the tangent along v; its parameter derivatives go through the tangents too
    jv_inter, jv = tangent(inter, outputs, dict(zip(states, v)), "v", collapse=True)
    djv_inter, djv_entries = total_derivatives(inter + jv_inter, jv, model.params)
    out["djvdp"] = schedule(model, by_param(djv_entries), inter + jv_inter + djv_inter,
                            zero_fill=zero_matrix, vectors=(("v", v),), **opts)
    return out, entries


def terms_digest(states, params, outputs, intermediates: list[Intermediate]) -> str:
    """The SHA-256 of the ``srepr`` of what kernels are lowered from: their states and
    parameters (in order: the kernels index them by position), outputs and the
    intermediates they use (each with its equation and partial derivatives)."""
    return hashlib.sha256(sp.srepr(sp.Tuple(
        sp.Tuple(*states), sp.Tuple(*params), sp.Tuple(*outputs),
        *(sp.Tuple(m.symbol, m.expr, sp.Symbol(m.eq), sp.Tuple(*(
            sp.Tuple(s, ds) for s, ds in m.partials or ())), sp.true if m.partials is None
            else sp.false) for m in intermediates))).encode()).hexdigest()


def lower(model: ModelDescription, wheelset: bool = True,
          rests: dict[str, tuple] | None = None) -> LoweredModule:
    """Run stages 1-3 on ``model``: its kernels without the wheelsets' contact parts,
    which one wheelset kernel adds at each wheelset (:mod:`derivation.outline`).

    ``wheelset`` False: the wheelset kernels are not lowered (the module has their
    digest only); :func:`with_wheelset` takes them from a model lowered with them.
    Every size of a model has the same wheelset kernels, so ``make generate`` lowers
    them once per creep law, contact and equation set, where each model took as long
    again to lower its copy.

    ``rests``: the kernels of the rest (all but the wheelsets' contact parts, beta and
    the creep norms) lowered before, by :func:`terms_digest`; a rest lowered from the
    same terms is taken from it, else lowered and added. The heuristic and Polach laws
    differ in their wheelsets alone, so ``make generate`` lowers their rest once."""
    from derivation.outline import WHEELSET_ARGS, WHEELSET_ROWS, needed, split

    check_symbols(model)
    inter = list(model.intermediates)
    part = split(model)
    rest = list(part.residual)
    rest_inter = needed(inter, rest)
    if rests is None:
        kernels, entries = _forms(model, rest_inter, rest)
    else:
        key = terms_digest(model.states, model.params, rest, rest_inter)
        if key not in rests:
            rests[key] = _forms(model, rest_inter, rest)
        kernels, entries = rests[key]
    wheel = dataclasses.replace(model, states=part.states)
    wheel_inter = needed(list(part.intermediates), part.outputs)
    digest = terms_digest(wheel.states, model.params, part.outputs, wheel_inter)
    helpers, cells = None, None
    if wheelset:
        helpers, wheel_entries = _forms(wheel, wheel_inter, list(part.outputs),
                                        WHEELSET_ROWS, WHEELSET_ARGS)
        cells = tuple((e.row, e.col) for e in wheel_entries)
    beta = schedule(model, [(f"out[{k}]", e) for k, e in enumerate(model.creep_outputs)], inter)
    norms = schedule(model, [(f"out[{k}]", e) for k, e in enumerate(model.norm_outputs)], inter)
    pattern = tuple(sorted({(e.row, e.col) for e in entries}))
    lowered = LoweredModule(model.name, model.dof, model.creep, model.equations,
                            model.contact, model.contacts, model.state_names,
                            model.param_names, model.creep_names, model.norm_names,
                            kernels["residual"], kernels["jacobian"], beta, norms,
                            kernels["B"], kernels["C"], kernels["dfdp"], kernels["djvdp"],
                            len(pattern), pattern, None, part.wheelsets, digest, None)
    return _with_cells(lowered, helpers, cells) if wheelset else lowered


def with_wheelset(m: LoweredModule, source: LoweredModule) -> LoweredModule:
    """``m`` (lowered without its wheelset kernels) with those of ``source``.

    Raises:
        WheelsetMismatchError: if the two are lowered from different wheelset terms.
    """
    from derivation.outline import WheelsetMismatchError

    if source.wheelset is None or m.wheelset is not None:
        raise ValueError(f"{source.name} must be lowered with its wheelset kernels and "
                         f"{m.name} without")
    if m.wheelset_digest != source.wheelset_digest:
        contact = m.contact or "tread and flange"
        raise WheelsetMismatchError(
            f"the {m.dof}-DOF {m.creep} {m.equations} model's wheelset kernels ({contact}) "
            f"differ from its {source.dof}-DOF size's: a wheelset's contact must not depend "
            "on the model's size (derivation/model.py)")
    return _with_cells(m, source.wheelset, source.wheelset_cells)


def _with_cells(m: LoweredModule, helpers, cells) -> LoweredModule:
    """``m`` with the wheelset kernels ``helpers``, and their Jacobian entries ``cells``
    at each wheelset in its sparsity pattern (the rows are its rates', iyd and ipsid)."""
    pattern = set(m.jacobian_pattern)
    for ws in m.wheelsets:
        pattern |= {(ws[2 + row], ws[col]) for row, col in cells}
    return dataclasses.replace(m, wheelset=helpers, wheelset_cells=cells,
                               n_jacobian_nonzeros=len(pattern),
                               jacobian_pattern=tuple(sorted(pattern)))
