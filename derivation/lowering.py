"""Lowering a :class:`~derivation.model.ModelDescription` to printable kernels.

Stages, each with its input and output:

1. :func:`check_symbols` -- ModelDescription -> None. Every free symbol of every
   output, once the intermediates are substituted, must be a state or a parameter;
   otherwise :class:`UnknownSymbolError` names the symbols.
2. :func:`jacobian_entries` -- ModelDescription -> (derivative intermediates,
   sparse Jacobian entries). The exact Jacobian by symbolic differentiation, with the
   chain rule taken through the named intermediates (Kalker forces, their norms,
   ``beta`` and ``alpha``), so the derivative of ``alpha`` through ``beta`` is exact
   and the norm's derivative follows its subgradient rule at zero.
3. :func:`schedule` -- outputs -> :class:`KernelSource`. Prunes the intermediates to
   those the outputs need, runs common subexpression elimination on the outputs with
   a fixed symbol prefix, and prints every assignment as a Python/numba statement.
4. :func:`lower` -- ModelDescription -> :class:`LoweredModule`: plain strings and
   numbers (no SymPy objects) for the templates.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from derivation.model import Intermediate, ModelDescription


class UnknownSymbolError(ValueError):
    """An output contains a symbol that is neither a state nor a parameter."""


class KernelPrinter(PythonCodePrinter):
    """Prints scalar expressions for numba: float literals, ``math`` functions,
    ``Piecewise`` as conditional expressions."""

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
    """Stage 1: every free symbol must be a state or a parameter.

    Raises:
        UnknownSymbolError: naming every offending symbol.
    """
    allowed = set(model.states) | set(model.params)
    exprs = model.expanded(list(model.residual) + list(model.creep_outputs))
    unknown = set().union(*(e.free_symbols for e in exprs)) - allowed
    if unknown:
        names = ", ".join(sorted(s.name for s in unknown))
        raise UnknownSymbolError(
            f"model {model.name}: residual contains symbol(s) that are neither states "
            f"nor parameters: {names}")


def _symbol_deps(expr: sp.Expr, candidates: dict[sp.Symbol, object]) -> list[sp.Symbol]:
    return sorted(expr.free_symbols & candidates.keys(), key=lambda s: s.name)


@dataclass(frozen=True)
class JacobianEntry:
    row: int
    col: int
    expr: sp.Expr


def jacobian_entries(model: ModelDescription) -> tuple[list[Intermediate], list[JacobianEntry]]:
    """Stage 2: the exact Jacobian ``df/dx`` through the intermediates.

    Returns:
        The derivative intermediates ``d_<m>__<x>`` (in evaluation order) and the
        nonzero Jacobian entries, in row-major order.
    """
    states = model.states
    state_set = set(states)
    inter = {m.symbol: m for m in model.intermediates}
    # derivative of each intermediate with respect to each state, as symbols
    dsym: dict[sp.Symbol, dict[sp.Symbol, sp.Symbol]] = {}
    derivs: list[Intermediate] = []
    for m in model.intermediates:
        if m.partials is not None:
            pieces = list(m.partials)
        else:
            pieces = [(s, sp.diff(m.expr, s)) for s in _symbol_deps(m.expr, inter)]
        explicit = set() if m.partials is not None else (m.expr.free_symbols & state_set)
        dsym[m.symbol] = {}
        for x in states:
            total = sp.diff(m.expr, x) if x in explicit else sp.Integer(0)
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
    for r, f in enumerate(model.residual):
        deps = _symbol_deps(f, inter)
        partial = {s: sp.diff(f, s) for s in deps}
        for c, x in enumerate(states):
            total = sp.diff(f, x)
            for s in deps:
                if x in dsym[s]:
                    total += partial[s] * dsym[s][x]
            if total != 0:
                entries.append(JacobianEntry(r, c, total))
    return derivs, entries


@dataclass(frozen=True)
class KernelSource:
    """One printed kernel: plain strings only.

    Attributes:
        inputs: ``name = x[i]`` / ``name = p[j]`` lines.
        intermediates: assignments of named intermediate terms (with their equations).
        cse: assignments of common subexpressions.
        outputs: ``out[...] = ...`` lines.
        n_ops: operation count of all assignments (SymPy ``count_ops``).
        zero_fill: whether ``out`` is zeroed before the outputs (sparse outputs).
    """

    inputs: tuple[str, ...]
    intermediates: tuple[str, ...]
    cse: tuple[str, ...]
    outputs: tuple[str, ...]
    n_ops: int
    zero_fill: bool


def schedule(model: ModelDescription, targets: list[tuple[str, sp.Expr]],
             available: list[Intermediate], zero_fill: bool = False) -> KernelSource:
    """Stage 3: order, prune, CSE and print the assignments that compute ``targets``.

    Args:
        targets: (left-hand side text, expression) pairs, e.g. ``("out[3]", expr)``.
        available: intermediates (in evaluation order) the targets may use.
    """
    by_symbol = {m.symbol: m for m in available}
    needed: set[sp.Symbol] = set()
    stack = [s for _, e in targets for s in e.free_symbols if s in by_symbol]
    while stack:
        s = stack.pop()
        if s in needed:
            continue
        needed.add(s)
        m = by_symbol[s]
        deps = set(m.expr.free_symbols)
        for sym_, part in m.partials or ():
            deps |= part.free_symbols | {sym_}
        stack.extend(d for d in deps if d in by_symbol)
    chosen = [m for m in available if m.symbol in needed]

    exprs = [e for _, e in targets]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), order="canonical")
    ops = sum(sp.count_ops(m.expr) for m in chosen)
    ops += sum(sp.count_ops(e) for _, e in replacements) + sum(sp.count_ops(e) for e in reduced)

    used = set()
    for m in chosen:
        used |= m.expr.free_symbols
    for _, e in replacements:
        used |= e.free_symbols
    for e in reduced:
        used |= e.free_symbols
    inputs = []
    for i, s in enumerate(model.states):
        if s in used:
            inputs.append(f"{s.name} = x[{i}]")
    for j, s in enumerate(model.params):
        if s in used:
            inputs.append(f"{s.name} = p[{j}]")
    inter_lines = tuple(
        f"{m.symbol.name} = {print_expr(m.expr)}  # ({m.eq})" for m in chosen)
    cse_lines = tuple(f"{s.name} = {print_expr(e)}" for s, e in replacements)
    out_lines = tuple(f"{lhs} = {print_expr(e)}" for (lhs, _), e in zip(targets, reduced))
    return KernelSource(tuple(inputs), inter_lines, cse_lines, out_lines, int(ops), zero_fill)


@dataclass(frozen=True)
class LoweredModule:
    """Stage 4 output: everything a template needs, as plain data."""

    name: str
    dof: int
    creep: str
    equations: str
    state_names: tuple[str, ...]
    param_names: tuple[str, ...]
    creep_names: tuple[str, ...]
    residual: KernelSource
    jacobian: KernelSource
    beta: KernelSource
    n_jacobian_nonzeros: int
    jacobian_pattern: tuple[tuple[int, int], ...]


def lower(model: ModelDescription) -> LoweredModule:
    """Run stages 1-3 on ``model``."""
    check_symbols(model)
    derivs, entries = jacobian_entries(model)
    residual = schedule(model, [(f"out[{r}]", e) for r, e in enumerate(model.residual)],
                        list(model.intermediates))
    jacobian = schedule(model, [(f"out[{e.row}, {e.col}]", e.expr) for e in entries],
                        list(model.intermediates) + derivs, zero_fill=True)
    beta = schedule(model, [(f"out[{k}]", e) for k, e in enumerate(model.creep_outputs)],
                    list(model.intermediates))
    return LoweredModule(model.name, model.dof, model.creep, model.equations, model.state_names,
                         model.param_names, model.creep_names, residual, jacobian, beta,
                         len(entries), tuple((e.row, e.col) for e in entries))
