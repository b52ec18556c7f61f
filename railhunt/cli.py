"""Shared command-line plumbing: model options, parameter options and error handling.

Every command has ``main(argv) -> int`` and runs through :func:`run`. Bad input of any
kind ends with one line ``error: ...`` on stderr and exit code 2, never a traceback:
argparse's own errors too (:class:`ArgumentParser`), and a single-valued option given
twice is refused rather than the last one silently kept. Errors of the Python API name
its arguments (``speed_range``); :func:`run` names the flag instead (``--speed-range``).
Warnings (:class:`~railhunt.params.CantWarning`,
:class:`~railhunt.model.params.UnusedParameterWarning`) are one ``warning: ...`` line
each, once per kind. An interruption ends every command the same way: Ctrl-C (SIGINT) and
SIGTERM are taken alike, the command cleans up what it had started, and a line
``interrupted`` (or ``interrupted: ...`` saying what was kept) ends with exit code
128 + the signal's number: 130 for SIGINT, 143 for SIGTERM.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import sys
import warnings
from pathlib import Path

import railhunt
from railhunt.model import kernels
from railhunt.model.params import (
    FRICTION_PRESETS,
    JOINT,
    CantWarning,
    ParameterError,
    Parameters,
    UnusedParameterWarning,
    build,
    point_error,
    to_float,
    unused_by_vehicle,
    unused_text,
)
from railhunt.studies.running import (  # noqa: F401 (the commands use them as cli.X)
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    LOCK_FILE,
    Interrupted,
    Received,
    RunError,
    check_interrupted,
    check_writable,
    folder_lock,
    interrupted_exit,
    interruptible,
    json_text,
    output_folder,
    owned_folder,
    unwritable,
)

#: the Python API's argument names and the flags that give them
API_FLAGS = {"dof": "--dof", "creep": "--creep", "equations": "--equations", "contact": "--contact",
             "track": "--track", "speed_range": "--speed-range"}


class UsageError(ValueError):
    """A command-line value that is malformed."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse with one line ``error: ...`` (no usage block) and exit code 2."""

    def error(self, message: str):
        _one_line_error(self, message)


def _one_line_error(ap: argparse.ArgumentParser, message: str):
    ap.exit(EXIT_BAD_INPUT, f"error: {message} (see {ap.prog} --help)\n")


class _StoreOnce(argparse._StoreAction):
    """A single-valued option that refuses to be given twice."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given_once", {})
        if self.dest in given:
            shown = [repr(v) if isinstance(v, str) else str(v) for v in (given[self.dest], values)]
            raise argparse.ArgumentError(
                self, f"given twice ({shown[0]}, then {shown[1]}): give it once")
        given[self.dest] = values
        super().__call__(parser, namespace, values, option_string)


#: an argument that starts with a minus sign and a digit (``-5:100``, ``-1e3``) is a
#: value, not an option: argparse itself takes only plain negative numbers (``-5``) so,
#: and would refuse ``--speed-range -5:100`` as "expected one argument"
_NEGATIVE_VALUE = re.compile(r"^-\.?\d")


def _strict(ap: argparse.ArgumentParser) -> None:
    """Make ``ap`` (any command's parser) report errors in one line, read a value that
    starts with a minus sign and a digit as a value, and refuse a repeated
    single-valued option (a plain ``store`` action; ``append`` and ``extend`` options
    are meant to repeat)."""
    if not isinstance(ap, ArgumentParser):
        ap.error = lambda message: _one_line_error(ap, message)
    ap._negative_number_matcher = _NEGATIVE_VALUE
    for action in ap._actions:
        if type(action) is argparse._StoreAction:
            action.__class__ = _StoreOnce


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
    """``--dof``, ``--creep``, ``--equations``, ``--contact``, ``--track``, ``--friction``,
    ``--set``, ``--params``, ``--speed-range``. With ``multiple``, ``--dof`` and ``--creep``
    take lists, and their defaults (applied by the command) are text for the help."""
    if multiple:
        ap.add_argument("--dof", type=_choice_list("--dof", kernels.DOFS, int), action="extend",
                        metavar="N[,N...]", help="model sizes: 6, 14, 20, 21 (repeatable; "
                                                 f"default {default_dof})")
        ap.add_argument("--creep", type=_choice_list("--creep", kernels.CREEPS, str),
                        action="extend", metavar="C[,C...]",
                        help="creep models: linear, nonlinear, polach (repeatable; default "
                             f"{default_creep})")
    else:
        ap.add_argument("--dof", type=int, choices=kernels.DOFS, default=default_dof,
                        help=f"model size (default {default_dof})")
        ap.add_argument("--creep", choices=kernels.CREEPS, default=default_creep,
                        help=f"creep model (default {default_creep})")
    ap.add_argument("--equations", choices=kernels.EQUATIONS, default="paper",
                    help="paper: the printed suspension forces (24)-(34) (default); "
                         "consistent: derived from the springs' energy (see the audit)")
    ap.add_argument("--contact", choices=kernels.CONTACTS, default="tread",
                    help="tread: the paper's tread contact only (default); flange: with the "
                         "flange force Kr beyond the clearance delta of each wheelset; "
                         "profile: on wheel and rail profiles (the options below, the setup "
                         "parameters gauge, rail_incl, flange_back; docs/contact.md)")
    add_profile_args(ap)
    ap.add_argument("--track", choices=("curved", "tangent"), default="curved",
                    help="curved: the Appendix curve R = 6250 m, phise = 0.0873 rad "
                         "(default); tangent: R = inf, phise = 0")
    ap.add_argument("--friction", choices=tuple(FRICTION_PRESETS), default=None,
                    help="Polach's dry or wet rail (his Table 2): sets kA, kS, mu_ratio, "
                         "mu_decay and mu, for --creep polach (mu also for nonlinear); "
                         "--params and --set override single values (default: none)")
    ap.add_argument("--params", type=Path, metavar="FILE",
                    help="TOML file of parameter overrides by canonical name")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override one parameter (repeatable, each name once), e.g. "
                         "--set Kpx=1.2e6 --set R=4000")
    ap.add_argument("--speed-range", default="10:700", metavar="LO:HI",
                    help="speed range in km/h (default 10:700)")


#: the options of the profile contact: (flag, destination, default, help)
PROFILE_OPTIONS = (
    ("--wheel", "wheel", "S1002", "the wheel profile: S1002, cone:LAM or a two-column file "
     "(default S1002)"),
    ("--wheel-left", "wheel_left", None, "the left wheel's (default --wheel)"),
    ("--wheel-right", "wheel_right", None, "the right wheel's (default --wheel)"),
    ("--rail", "rail", "60E1", "the rail profile: 60E1 (UIC60), circle:R or a two-column "
     "file (default 60E1)"),
    ("--rail-left", "rail_left", None, "the left rail's (default --rail)"),
    ("--rail-right", "rail_right", None, "the right rail's (default --rail)"),
    ("--smoothing", "smoothing", None, "the contact functions' smoothing length (Gaussian "
     "standard deviation), mm (default 0.5; 0.05 to 5)"),
    ("--table-range", "table_range", None, "the contact table's half range of lateral "
     "displacements, mm (default 12; 2 to 30)"),
)


def add_profile_args(ap: argparse.ArgumentParser) -> None:
    """The profile contact's options (used with ``--contact profile`` only)."""
    g = ap.add_argument_group("profile contact (with --contact profile)")
    for flag, dest, default, text in PROFILE_OPTIONS:
        g.add_argument(flag, dest=dest, default=None, help=text,
                       metavar="MM" if dest in ("smoothing", "table_range") else "NAME|FILE")
    g.add_argument("--conical-table", action="store_true",
                   help="the paper's conical geometry (35) as the table instead of the "
                        "profiles: the profile law's check against --contact tread "
                        "(default: the profiles)")


def read_profile(flag: str, spec: str, kind: str):
    """The ``kind`` ("wheel" or "rail") profile ``spec`` names (a built-in or a file).

    Raises:
        ParameterError: it cannot be read, naming ``flag`` and the reason.
    """
    from railhunt.wheelrail import profiles
    try:
        return profiles.profile(spec, kind)
    except profiles.ProfileError as exc:
        raise ParameterError(f"{flag}: {exc}") from None


def profile_contact(args):
    """The :class:`railhunt.wheelrail.vehicle.ProfileContact` the options describe.

    Raises:
        ParameterError: a bad number, naming its option.
    """
    from railhunt.wheelrail import vehicle
    kw = {}
    for flag, dest in (("--smoothing", "smoothing"), ("--table-range", "table_range")):
        text = getattr(args, dest, None)
        if text is not None:
            value = to_float(flag, text)
            if not math.isfinite(value):
                raise ParameterError(f"{flag}: a finite number of mm, got {text!r}")
            kw["smoothing_mm" if dest == "smoothing" else "range_mm"] = value
    for flag, dest, _, _ in PROFILE_OPTIONS[:6]:  # each profile given, read here so that
        text = getattr(args, dest, None)          # its errors name the option
        if text is not None:
            read_profile(flag, text, dest.split("_")[0])

    def given(dest, default):
        value = getattr(args, dest)
        return default if value is None else value

    wheel = given("wheel", vehicle.ProfileContact.wheel_left)  # the defaults: S1002, 60E1
    rail = given("rail", vehicle.ProfileContact.rail_left)
    try:
        return vehicle.ProfileContact(
            given("wheel_left", wheel), given("wheel_right", wheel), given("rail_left", rail),
            given("rail_right", rail), conical=bool(args.conical_table), **kw)
    except vehicle.ProfileContactError as exc:
        flag = "--smoothing" if "smoothing" in str(exc) else "--table-range"
        raise ParameterError(f"{flag}: {exc}") from None


def _options_naming(text: str, args) -> list[str]:
    """The options that gave the profiles an error ``text`` names ("the left wheel",
    "left rail circle:5"): a side's own option if given, else its pair's (none for a
    default profile)."""
    flags = []
    for lr in ("left", "right"):
        for kind in ("wheel", "rail"):
            if f"{lr} {kind}" in text:
                own, pair = f"{kind}_{lr}", kind
                dest = own if getattr(args, own, None) is not None else pair
                if getattr(args, dest, None) is not None:
                    flags.append("--" + dest.replace("_", "-"))
    return list(dict.fromkeys(flags))


def profile_options_given(args) -> list[str]:
    """The profile options given on the command line (their flags)."""
    given = [flag for flag, dest, _, _ in PROFILE_OPTIONS if getattr(args, dest, None) is not None]
    return given + (["--conical-table"] if getattr(args, "conical_table", False) else [])


def add_output_arg(ap: argparse.ArgumentParser, default: Path, more: str = "") -> None:
    """``--out DIR``, the output folder, read as text: :func:`output_folder` makes it
    a folder in the command's body, where an empty name is refused with the same
    message by every command. ``more``: said after the default in the help."""
    ap.add_argument("--out", default=str(default), metavar="DIR",
                    help=f"output folder (default {default}{more}; one run at a time, and "
                         "one command's results: a folder of another command's is refused)")


def stages(command: str):
    """A progress callback for a long run: each stage it is called with is one line
    ``command: text ...`` on stderr, with the seconds since the start (stdout stays
    the result's)."""
    import time
    start = time.perf_counter()

    def say(text: str) -> None:
        print(f"{command}: {text} ... ({time.perf_counter() - start:.0f} s)", file=sys.stderr,
              flush=True)
    return say


def add_executor_args(ap: argparse.ArgumentParser) -> None:
    """``--jobs`` and ``--scheduler``: where the points of a study run."""
    ap.add_argument("--jobs", type=int, default=None, metavar="N",
                    help="local processes, or the workers of --scheduler local (default 1; "
                         "at most the number of cores)")
    ap.add_argument("--scheduler", metavar="ADDRESS|local",
                    help="run on a Dask distributed cluster: the address of its scheduler "
                         "(tcp://host:8786), or local for a LocalCluster of --jobs workers "
                         "started for the run (default: local processes, no Dask)")


def jobs(requested: int) -> int:
    """``--jobs``, capped at the cores this process may use (with a warning)."""
    from railhunt.studies import workers
    if requested < 1:
        raise ParameterError(f"--jobs must be at least 1, got {requested}")
    cores = workers.available_cores()
    if requested > cores:
        print(f"warning: --jobs {requested} is more than the {cores} cores available; "
              f"using {cores}", file=sys.stderr)
    return min(requested, cores)


def executor(args):
    """The executor ``--jobs`` and ``--scheduler`` choose: local processes
    (:class:`railhunt.studies.workers.Local`), or a Dask cluster (:mod:`railhunt.studies.distributed`,
    imported only then), connected and checked now, before any file is written.

    Raises:
        ParameterError: a bad ``--jobs``, or ``--jobs`` with a cluster's address.
        RunError: the cluster cannot be reached or its workers have other kernels.
    """
    from railhunt.studies import workers
    scheduler = args.scheduler
    if scheduler is not None and not scheduler.strip():
        raise ParameterError("--scheduler: give the scheduler's address (tcp://host:8786) "
                             "or local")
    if scheduler not in (None, "local") and args.jobs is not None:
        raise ParameterError(f"--jobs sets local processes or --scheduler local workers; the "
                             f"cluster at {scheduler} has its own workers (drop --jobs)")
    n = jobs(1 if args.jobs is None else args.jobs)
    if scheduler is None:
        return workers.Local(n)
    try:
        from railhunt.studies import distributed
    except ImportError as exc:
        raise RunError(f"--scheduler needs the dask and distributed packages ({exc}); "
                       "run `make install`") from None
    return distributed.connect(scheduler.strip(), n)


def parameters(args, varied: dict | None = None, flag: str = "--vary") -> Parameters:
    """The parameters of ``--track``, ``--friction``, ``--params`` and ``--set``; a study
    passes its first point's ``varied`` values, so that the set is checked as a whole
    (Polach's ``kS <= kA``) as its points will be, not with defaults it replaces.

    A parameter the vehicle's ``--contact`` does not use (the wheel-rail setup, for the
    paper's idealised contact) is refused where it is varied (``flag``: ``--vary`` or
    ``--dist``), since every point would be the same, and warned about (one line) where
    it is set.
    """
    contact = getattr(args, "contact", None)
    varied_unused = unused_by_vehicle(varied or {}, contact)
    if varied_unused:  # the first is named, as a parser names its first bad option
        name = varied_unused[0]
        raise ParameterError(f"{flag} {name}: {unused_text([name], contact)}")
    friction = getattr(args, "friction", None)
    try:
        params = build(args.track, args.params, args.set, friction, varied)
    except ParameterError as exc:
        if not varied:
            raise
        if not JOINT.intersection(varied):  # the options' own fault, whatever the point
            build(args.track, args.params, args.set, friction)
        # else the first point's, named as check_combinations names a later one
        unit = "design" if flag == "--dist" else "point"
        raise point_error(unit, 0, varied, exc) from None
    unused = unused_by_vehicle(params.overrides, contact)
    if unused:
        warnings.warn(UnusedParameterWarning(
            f"{unused_text(unused, contact)}: the results are those without "
            f"{'it' if len(unused) == 1 else 'them'}"), stacklevel=2)
    return with_profile_options(params, args)


def with_profile_options(params: Parameters, args) -> Parameters:
    """``params`` with the geometry of the profile options where ``args.contact`` is
    "profile" (the profiles read and the contact table computed, so that errors come
    now); as they are for another contact, with one warning naming the profile options
    given (they change nothing there).

    Raises:
        ParameterError: a profile that cannot be read, a bad number or geometry.
    """
    contact = getattr(args, "contact", None)
    if contact == "profile":
        params = params.with_profile(profile_contact(args))
        try:  # the profiles read and the geometry computed: errors now
            params.contact_table()
        except ParameterError as exc:  # named by the options of the profiles it names
            flags = _options_naming(str(exc), args)
            if not flags:
                raise
            raise ParameterError(f"{', '.join(flags)}: {exc}") from None
        ignored = [f for f in profile_options_given(args)
                   if f not in ("--conical-table", "--smoothing", "--table-range")]
        if getattr(args, "conical_table", False) and ignored:
            warnings.warn(UnusedParameterWarning(
                f"{', '.join(ignored)}: --conical-table takes the paper's geometry (35) "
                "instead of the profiles; the results are those without "
                f"{'it' if len(ignored) == 1 else 'them'}"), stacklevel=2)
    elif given := profile_options_given(args):
        warnings.warn(UnusedParameterWarning(
            f"{', '.join(given)}: {'an option' if len(given) == 1 else 'options'} of "
            f"--contact profile; with --contact {contact} the results are those without "
            f"{'it' if len(given) == 1 else 'them'}"), stacklevel=2)
    return params


def speed_range(text: str) -> tuple[float, float]:
    """``--speed-range LO:HI`` (km/h), checked as the API checks ``speed_range``."""
    from railhunt.model import inputs
    lo, sep, hi = text.partition(":")
    if not sep:
        raise ParameterError(f"--speed-range {text!r}: expected LO:HI in km/h")
    return inputs.speed_range((to_float("--speed-range", lo), to_float("--speed-range", hi)))


def supported_plot_formats() -> dict[str, str]:
    """File extensions matplotlib can write (without the dot), with descriptions."""
    from matplotlib.backend_bases import FigureCanvasBase
    return FigureCanvasBase.get_supported_filetypes()


def check_plot_path(path: Path, label: str = "--plot") -> Path:
    """Check a figure's file name before anything is computed; return the path to write.

    The format comes from the extension and must be one matplotlib writes; a name
    without an extension gets ``.png`` (and a note on stderr says so); a folder, or a
    file in a folder that cannot be written, is refused.

    Raises:
        ParameterError: naming ``label`` (the flag), the path and the reason.
    """
    path = Path(path)
    if not path.name or path.is_dir():
        raise ParameterError(f"{label} {path} is a folder: give a file name, such as "
                             f"{path / 'figure.png'}")
    if not path.suffix:
        png = path.with_name(path.name + ".png")
        print(f"note: {label} {path} has no extension: writing PNG to {png}", file=sys.stderr)
        return check_plot_path(png, label)
    formats = supported_plot_formats()
    ext = path.suffix[1:].lower()
    if ext not in formats:
        raise ParameterError(f"{label} {path}: cannot write '.{ext}' figures; use one of "
                             + ", ".join(f".{e}" for e in sorted(formats)))
    check_writable(path.parent, create=False, label=f"{label} {path}")
    return path


def _in_flag_terms(exc: ParameterError) -> str:
    """The message of an API error, with the API's argument name replaced by its flag."""
    text, arg = str(exc), getattr(exc, "arg", None)
    if arg in API_FLAGS and text.startswith(arg):
        return API_FLAGS[arg] + text[len(arg):]
    return text


def _one_line_warnings():
    """A ``showwarning`` that prints ``warning: ...`` on one line, once per category."""
    shown: set[type] = set()

    def show(message, category, filename, lineno, file=None, line=None):
        if category not in shown:
            shown.add(category)
            print(f"warning: {message}", file=sys.stderr)
    return show


def run(body, ap: argparse.ArgumentParser, argv) -> int:
    """Parse ``argv`` and run ``body(args)``, turning every expected failure into a
    one-line message and an exit code."""
    from railhunt.linear.analysis import EquilibriumError
    _strict(ap)
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:  # --help (0), or the one-line argparse error (2)
        return int(exc.code or 0)
    args.__dict__.pop("_given_once", None)
    railhunt._command_started()  # from here a Ctrl-C is the command's (below)
    # SIGTERM (kill PID, timeout) raises KeyboardInterrupt as Ctrl-C does, so that every
    # command cleans up after it alike, and neither lands in numba's LLVM code
    # (running.interruptible); one that is ignored (nohup) stays so
    terms = tuple(s for s, default in ((signal.SIGINT, signal.default_int_handler),
                                       (signal.SIGTERM, signal.SIG_DFL))
                  if signal.getsignal(s) == default)
    from railhunt.model.compilenotice import first_compile_notice
    first_compile_notice()  # one line on stderr if this run compiles kernels
    try:
        with warnings.catch_warnings(), (interruptible(*terms) if terms
                                         else contextlib.nullcontext()):
            for kind in (CantWarning, UnusedParameterWarning):
                warnings.simplefilter("always", kind)  # shown: one per kind, below
            warnings.showwarning = _one_line_warnings()
            code = int(body(args) or 0)
            if code == 0:  # a success although a signal arrived: its interrupt was swallowed
                check_interrupted()
            return code
    except ParameterError as exc:
        print(f"error: {_in_flag_terms(exc)}", file=sys.stderr)
    except (UsageError, RunError, kernels.StaleKernelsError, EquilibriumError) as exc:
        print(f"error: {exc}", file=sys.stderr)
    except BrokenPipeError:  # the reader went away (| head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"error: cannot write or read{where}: {exc.strerror or exc}", file=sys.stderr)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (interruptible, above)
        print("interrupted", file=sys.stderr)
        return interrupted_exit(exc)
    return EXIT_BAD_INPUT

