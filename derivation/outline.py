"""The wheelsets' contact terms as one kernel of a wheelset, called once per wheelset.

Every wheelset of a model carries the same contact law: its creep forces, their
saturation, the flange force and the profile's geometry are the same expressions in its
own lateral displacement and yaw and their rates (its four states) and the parameters.
Written out for each wheelset, they are most of every kernel's code (four copies in the
14 to 21-DOF models), and the compiler's work grows with the code. So the lowering
takes from each wheelset's two acceleration rows the terms that depend on its own
states through its contact intermediates (the *contact part*), checks that every
wheelset's contact part and intermediates are those of the first wheelset with its
states and intermediates renamed, and lowers the first one's once, as a kernel of the
wheelset that adds its terms into the model kernel's output at the wheelset's indices
(:func:`split`; :func:`derivation.lowering.lower` lowers both parts with the same
stages). The rest of each row stays in the model's kernel.

The sum is the model: each kernel of the model is its rest's kernel plus the wheelset
kernel at each wheelset, and since a contact part depends on its wheelset's states
alone, so do its derivatives: the Jacobian's 2x4 block, the forms B and C along the
wheelset's components of the directions, and the parameter derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derivation.model import Intermediate, ModelDescription, wheelsets_of
from derivation.symbols import q, qd

#: the wheelset kernel's index arguments: where its four states are in the state vector
#: (y, psi, ydot, psidot); its two rows are those of the rates (the accelerations)
WHEELSET_ARGS = ("iy", "ipsi", "iyd", "ipsid")
#: the wheelset kernel's output rows, of its two accelerations (y, psi)
WHEELSET_ROWS = ("iyd", "ipsid")


class WheelsetMismatchError(ValueError):
    """Two wheelsets' contact terms are not the same expressions: the wheelset kernel
    would not be theirs."""


@dataclass(frozen=True)
class Split:
    """A model's kernels in two parts.

    Attributes:
        residual: the model's residual less every wheelset's contact part.
        states: the first wheelset's four states (y, psi, ydot, psidot).
        intermediates: the intermediates its contact part may use, in evaluation order.
        outputs: its contact part: the terms of its two accelerations (y, psi).
        wheelsets: each wheelset's four state indices (:data:`WHEELSET_ARGS`).
    """

    residual: tuple[sp.Expr, ...]
    states: tuple[sp.Symbol, ...]
    intermediates: tuple[Intermediate, ...]
    outputs: tuple[sp.Expr, ...]
    wheelsets: tuple[tuple[int, int, int, int], ...]


def needed(intermediates: list[Intermediate], exprs) -> list[Intermediate]:
    """The intermediates ``exprs`` use, directly or through other intermediates or
    their derivative rules, in evaluation order."""
    by_symbol = {m.symbol: m for m in intermediates}
    found: set[sp.Symbol] = set()
    stack = [s for e in exprs for s in e.free_symbols if s in by_symbol]
    while stack:
        s = stack.pop()
        if s in found:
            continue
        found.add(s)
        stack.extend(d for d in _uses(by_symbol[s]) if d in by_symbol)
    return [m for m in intermediates if m.symbol in found]


def _uses(m: Intermediate) -> set[sp.Symbol]:
    out = set(m.expr.free_symbols)
    for s, ds in m.partials or ():
        out |= {s} | ds.free_symbols
    return out


def _wheelset_states(ij: str) -> tuple[sp.Symbol, ...]:
    return (q(f"y_w{ij}"), q(f"psi_w{ij}"), qd(f"y_w{ij}"), qd(f"psi_w{ij}"))


def split(model: ModelDescription) -> Split:
    """The model's residual less its wheelsets' contact parts, and the first wheelset's
    contact part with what it needs.

    Raises:
        WheelsetMismatchError: if a wheelset's contact part or intermediates are not the
            first one's renamed.
    """
    states = set(model.states)
    inter = list(model.intermediates)
    # the states each intermediate depends on, through the intermediates before it
    deps: dict[sp.Symbol, frozenset] = {}
    for m in inter:
        used = _uses(m)
        deps[m.symbol] = frozenset(used & states).union(
            *(deps[s] for s in used if s in deps))
    index = {s: k for k, s in enumerate(model.states)}
    residual = list(model.residual)
    parts, locals_of, wheelsets = [], [], []
    for i, j in wheelsets_of(model.dof):
        own = _wheelset_states(f"{i}{j}")
        wheelsets.append(tuple(index[s] for s in own))
        mine = frozenset(own)
        # its own intermediates (those of no state, the law's switch, are everyone's)
        locals_of.append([m for m in inter if deps[m.symbol] and deps[m.symbol] <= mine])
        local = {m.symbol for m in locals_of[-1]}
        part = []
        for row in (index[own[2]], index[own[3]]):
            kept, moved = [], []
            for term in sp.Add.make_args(sp.expand(residual[row])):
                syms = term.free_symbols
                inner = syms & deps.keys()
                is_local = (inner and all(s in local or not deps[s] for s in inner)
                            and (syms & states) <= mine)
                (moved if is_local else kept).append(term)
            residual[row] = sp.Add(*kept)
            part.append(sp.Add(*moved))
        parts.append(part)
    first = locals_of[0]
    known = states | set(model.params) | set(deps)
    for (i, j), own_locals, part, idx in zip(wheelsets_of(model.dof), locals_of, parts,
                                             wheelsets):
        try:
            # what each contact part uses, in order (an intermediate no kernel needs is
            # no difference)
            _check_same(f"{i}{j}", needed(own_locals, part), part, needed(first, parts[0]),
                        parts[0], [model.states[k] for k in idx],
                        [model.states[k] for k in wheelsets[0]], known)
        except WheelsetMismatchError as exc:
            raise WheelsetMismatchError(
                f"{model.name}: {exc}: every wheelset must carry the same contact law, in "
                "its own states (derivation/forces.py, derivation/model.py)") from None
    shared = [m for m in inter if not deps[m.symbol]]
    keep = {m.symbol for m in first} | {m.symbol for m in shared}
    return Split(tuple(residual), tuple(model.states[k] for k in wheelsets[0]),
                 tuple(m for m in inter if m.symbol in keep), tuple(parts[0]),
                 tuple(wheelsets))


def _check_same(ij, own, part, first, first_part, own_states, first_states, known) -> None:
    if len(own) != len(first):
        raise WheelsetMismatchError(
            f"wheelset {ij} has {len(own)} contact intermediates, the first {len(first)}")
    rename = dict(zip(own_states, first_states))
    rename.update((a.symbol, b.symbol) for a, b in zip(own, first))
    # a rule's last derivative may name a symbol defined nowhere (``..._not_formed``):
    # paired as the intermediates are, and only such a symbol
    for a, b in zip(own, first):
        for (_, da), (_, db) in zip(a.partials or (), b.partials or ()):
            if (da.is_Symbol and db.is_Symbol and da not in rename
                    and da not in known and db not in known):
                rename[da] = db

    def same(a: sp.Expr, b: sp.Expr) -> bool:
        return a.xreplace(rename) == b

    for a, b in zip(own, first):
        rule_a = tuple((rename.get(s, s), ds.xreplace(rename)) for s, ds in a.partials or ())
        rule_b = tuple(b.partials or ())
        if not same(a.expr, b.expr) or rule_a != rule_b or (a.partials is None) != (
                b.partials is None):
            raise WheelsetMismatchError(
                f"wheelset {ij}: {a.symbol.name} is not {b.symbol.name} renamed")
    for a, b in zip(part, first_part):
        if not same(a, b):
            raise WheelsetMismatchError(f"wheelset {ij}: its contact terms are not the "
                                        "first wheelset's renamed")
