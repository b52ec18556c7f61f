"""LaTeX of every equation of motion and every named force and moment of a model.

Each equation carries the paper's equation number as its tag, so a reader can set it
beside the paper. The equations of motion are printed with the named forces as
symbols (as the paper prints them); every named quantity they use follows, with the
removed coordinates of a reduced model already set to zero.
"""

from __future__ import annotations

import sympy as sp

from derivation.forces import LIBRARY
from derivation.model import MODEL_COORDINATES, build_model, motions
from derivation.symbols import COORDINATES_21, LATEX_NAMES, q, qd

#: symbol -> LaTeX for coordinates, parameters and named quantities
SYMBOL_NAMES = dict(LATEX_NAMES)
SYMBOL_NAMES.update({item.symbol: item.latex for item in LIBRARY.values()})

_LINE = 95  # characters of LaTeX source per displayed line


def latex(expr: sp.Expr) -> str:
    return sp.latex(expr, symbol_names=SYMBOL_NAMES)


def _split_terms(expr: sp.Expr) -> list[str]:
    """The terms of a sum as LaTeX, each with its sign: ``['a', '+ b', '- c']``.

    The sum is not expanded, so each term stays as the paper groups it."""
    terms = sp.Add.make_args(expr)
    out = []
    for term in sorted(terms, key=sp.default_sort_key):
        text = latex(term)
        if out:
            text = text if text.startswith("-") else "+ " + text
            text = "- " + text[1:].lstrip() if text.startswith("-") else text
        out.append(text)
    return out


def display(lhs: str, rhs: sp.Expr, tag: str) -> str:
    """A tagged display equation, broken into lines of about ``_LINE`` characters."""
    lines, current = [], f"{lhs} = "
    for term in _split_terms(rhs):
        if len(current) + len(term) > _LINE and current.strip() not in ("", f"{lhs} ="):
            lines.append(current.rstrip())
            current = "\\quad "
        current += term + " "
    lines.append(current.rstrip())
    body = " \\\\\n".join(lines)
    env = "multline" if len(lines) > 1 else "equation"
    return f"\\begin{{{env}}}\n{body}\n\\tag{{{tag}}}\n\\end{{{env}}}"


def _named_in(expr: sp.Expr) -> list[str]:
    """Keys of the named quantities ``expr`` uses, directly or through others."""
    by_symbol = {item.symbol: key for key, item in LIBRARY.items()}
    seen: list[str] = []
    stack = [expr]
    while stack:
        e = stack.pop()
        for s in sorted(e.free_symbols, key=lambda s: s.name):
            key = by_symbol.get(s)
            if key and key not in seen:
                seen.append(key)
                stack.append(LIBRARY[key].expr)
    return seen


def _eq_sort_key(eq: str) -> tuple:
    """The paper's numbers in order; quantities beyond the paper (no number) last."""
    number = "".join(ch for ch in eq if ch.isdigit() or ch == ".")
    return (float(number) if number else float("inf"), eq)


def model_equations(dof: int, creep: str, equations: str = "paper",
                    contact: str = "tread") -> list[tuple[str, str]]:
    """(section, LaTeX block) of every equation of the model, in the paper's order.

    With the `consistent` equations the suspension forces appear expanded in the
    equations of motion (they have no printed counterpart to name). With the `flange`
    contact the lateral wheelset equations carry the flange force, defined last."""
    model = build_model(dof, creep, equations, contact)  # validates the options
    coords = MODEL_COORDINATES[dof]
    zero = {s: sp.Integer(0) for c in COORDINATES_21 if c not in coords
            for s in (q(c), qd(c))}
    blocks: list[tuple[str, str]] = []
    used: list[str] = []
    eoms = motions(model.creep, equations, contact)
    for c in coords:
        m = eoms[c]
        tag = m.eq + (f"; {m.note}" if m.note else "")
        blocks.append(("Equations of motion",
                       display(latex(m.lhs), m.rhs.xreplace(zero), tag)))
        used += [k for k in _named_in(m.rhs) if k not in used]
    for key in sorted(used, key=lambda k: (_eq_sort_key(LIBRARY[k].eq), k)):
        item = LIBRARY[key]
        tag = item.eq + (f"; {item.note}" if item.note else "")
        expr = item.expr.xreplace(zero)
        if isinstance(expr, sp.Piecewise):
            cases = " \\\\ ".join(f"{latex(e)} & \\text{{if }} {latex(cond)}"
                                  if cond is not sp.true else f"{latex(e)} & \\text{{otherwise}}"
                                  for e, cond in expr.args)
            text = (f"\\begin{{equation}}\n{item.latex} = \\begin{{cases}} {cases} "
                    f"\\end{{cases}}\n\\tag{{{tag}}}\n\\end{{equation}}")
        else:
            text = display(item.latex, expr, tag)
        blocks.append(("Forces, moments and kinematics", text))
    return blocks


def _sectioned(dof: int, creep: str, equations: str, contact: str, heading) -> list[str]:
    """The model's blocks, each section introduced by ``heading(section)``."""
    out, section = [], None
    for sec, block in model_equations(dof, creep, equations, contact):
        if sec != section:
            out.append(heading(sec))
            section = sec
        out.append(block)
    return out


def fragment(dof: int, creep: str, equations: str = "paper", contact: str = "tread") -> str:
    """All equations of the model as LaTeX display blocks, with section comments."""
    return "\n\n".join(_sectioned(dof, creep, equations, contact,
                                   lambda s: f"% --- {s} ---")) + "\n"


def document(dof: int = 21, creep: str = "nonlinear", equations: str = "paper",
             contact: str = "tread") -> str:
    """A complete, compilable LaTeX document of the model's equations."""
    body = _sectioned(dof, creep, equations, contact, lambda s: f"\\section*{{{s}}}")
    title = f"railhunt: the {dof}-DOF model, {creep} creep, {equations} equations"
    if contact != "tread":
        title += f", {contact} contact"
    return "\n".join([
        r"\documentclass[10pt]{article}",
        r"\usepackage[a4paper,margin=1.8cm]{geometry}",
        r"\usepackage{amsmath,amssymb}",
        r"\allowdisplaybreaks",
        rf"\title{{{title}}}",
        r"\date{}",
        r"\begin{document}",
        r"\maketitle",
        r"Generated by \texttt{make generate} from \texttt{derivation/}; do not edit.",
        r"Tags are the paper's equation numbers; E1--E9 name the readings of",
        r"\texttt{MODEL.md} applied to the printed equation; \emph{flange} tags the",
        r"flange contact terms, which are beyond the paper.",
        "",
        "\n\n".join(body),
        r"\end{document}",
        "",
    ])
