"""Command line of the derivation: ``python -m derivation {generate,latex,audit}``.

    python -m derivation generate [--out DIR]
    python -m derivation latex --dof {6,14,20,21} --creep {linear,nonlinear} [--document]
        [--equations {paper,consistent}] [--contact {tread,flange}]
    python -m derivation audit [--out DIR] [--no-speeds]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from derivation.lowering import UnknownSymbolError
from derivation.model import CONTACTS, CREEPS, DOFS, EQUATIONS
from derivation.outline import WheelsetMismatchError


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m derivation", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="write the kernels, manifest and LaTeX")
    gen.add_argument("--out", type=Path, default=None,
                     help="output folder (default: generated/ of this repository)")
    lx = sub.add_parser("latex", help="print a model's equations in LaTeX")
    lx.add_argument("--dof", type=int, choices=DOFS, default=21)
    lx.add_argument("--creep", choices=CREEPS, default="nonlinear")
    lx.add_argument("--document", action="store_true",
                    help="print a complete, compilable LaTeX document")
    lx.add_argument("--equations", choices=EQUATIONS, default="paper")
    lx.add_argument("--contact", choices=CONTACTS, default="tread")
    au = sub.add_parser("audit", help="check the paper's equations; write audit.md/json")
    au.add_argument("--out", type=Path, default=None,
                    help="output folder (default: generated/ of this repository)")
    au.add_argument("--no-speeds", action="store_true",
                    help="leave out the critical speed table (no kernels needed)")
    return ap


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # argparse has printed the message
        return int(exc.code or 0)
    from railhunt.model.kernels import StaleKernelsError
    try:
        return {"latex": _latex, "generate": _generate, "audit": _audit}[args.command](args)
    except (UnknownSymbolError, StaleKernelsError, WheelsetMismatchError) as exc:
        print(f"error: {exc}", file=sys.stderr)
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
    return 2


def _latex(args) -> int:
    from derivation import latex
    text = latex.document(args.dof, args.creep, args.equations, args.contact) \
        if args.document else latex.fragment(args.dof, args.creep, args.equations, args.contact)
    sys.stdout.write(text)
    return 0


def _generate(args) -> int:
    from derivation.codegen import generate
    from railhunt.model.sourcehash import GENERATED_DIR
    out = args.out or GENERATED_DIR
    start = time.perf_counter()
    written = generate(out)
    print(f"wrote {len(written)} files to {out} in {time.perf_counter() - start:.1f} s")
    return 0


def _audit(args) -> int:
    from derivation import audit
    from railhunt.model.sourcehash import GENERATED_DIR
    findings = audit.run(speeds=not args.no_speeds)
    paths = audit.write(findings, args.out or GENERATED_DIR)
    print("\n".join(audit.summary(findings)))
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
