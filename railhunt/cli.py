"""Shared command-line plumbing: model options, parameter options and error handling.

Every command has ``main(argv) -> int``. Bad input of any kind ends with one line
``error: ...`` on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from railhunt import kernels
from railhunt.params import ParameterError, Parameters, build

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class UsageError(ValueError):
    """A command-line value that is malformed."""


def _choice_list(kind: str, allowed, cast):
    def parse(text: str):
        out = []
        for part in text.split(","):
            part = part.strip()
            try:
                value = cast(part)
            except ValueError:
                value = None
            if value not in allowed:
                raise argparse.ArgumentTypeError(
                    f"unknown {kind} {part!r}; choose from {', '.join(map(str, allowed))}")
            out.append(value)
        return out
    return parse


def add_model_args(ap: argparse.ArgumentParser, multiple: bool, default_dof=20,
                   default_creep="nonlinear") -> None:
    """``--dof``, ``--creep``, ``--track``, ``--set``, ``--params``, ``--speed-range``."""
    if multiple:
        ap.add_argument("--dof", type=_choice_list("--dof", kernels.DOFS, int), action="extend",
                        metavar="N[,N...]", help="model sizes: 6, 14, 20, 21 (repeatable)")
        ap.add_argument("--creep", type=_choice_list("--creep", kernels.CREEPS, str),
                        action="extend", metavar="C[,C...]",
                        help="creep models: linear, nonlinear (repeatable)")
    else:
        ap.add_argument("--dof", type=int, choices=kernels.DOFS, default=default_dof,
                        help=f"model size (default {default_dof})")
        ap.add_argument("--creep", choices=kernels.CREEPS, default=default_creep,
                        help=f"creep model (default {default_creep})")
    ap.add_argument("--equations", choices=kernels.EQUATIONS, default="paper",
                    help="paper: the printed suspension forces (24)-(34) (default); "
                         "consistent: derived from the springs' energy (see the audit)")
    ap.add_argument("--track", choices=("curved", "tangent"), default="curved",
                    help="curved: the Appendix curve R = 6250 m, phise = 0.0873 rad "
                         "(default); tangent: R = inf, phise = 0")
    ap.add_argument("--params", type=Path, metavar="FILE",
                    help="TOML file of parameter overrides by canonical name")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override one parameter (repeatable), e.g. --set Kpx=1.2e6 --set R=4000")
    ap.add_argument("--speed-range", default="10:700", metavar="LO:HI",
                    help="speed range in km/h (default 10:700)")


def check_writable(folder: Path, create: bool = True, label: str = "output folder") -> None:
    """Fail early, before anything is computed, if ``folder`` cannot take output: create
    it (or require it to exist) and write a probe file there.

    Raises:
        ParameterError: naming the folder and the reason.
    """
    folder = Path(folder) if str(folder) else Path(".")
    if not create and not folder.is_dir():
        raise ParameterError(f"{label}: folder {folder} does not exist or cannot be written")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test.tmp"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ParameterError(f"{label} {folder} cannot be written: "
                             f"{exc.strerror or exc}") from None


def parameters(args) -> Parameters:
    return build(args.track, args.params, args.set)


def speed_range(text: str) -> tuple[float, float]:
    from railhunt.critical import check_speed_range
    lo, sep, hi = text.partition(":")
    if not sep:
        raise ParameterError(f"--speed-range {text!r}: expected LO:HI in km/h")
    return check_speed_range((lo, hi))


def run(body, ap: argparse.ArgumentParser, argv) -> int:
    """Parse ``argv`` and run ``body(args)``, turning every expected failure into a
    one-line message and an exit code."""
    from railhunt.analysis import EquilibriumError
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:  # argparse printed usage and the message
        return int(exc.code or 0)
    try:
        return int(body(args) or 0)
    except (ParameterError, UsageError, kernels.StaleKernelsError, EquilibriumError) as exc:
        print(f"error: {exc}", file=sys.stderr)
    except BrokenPipeError:  # the reader went away (| head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"error: cannot write or read{where}: {exc.strerror or exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_BAD_INPUT
