"""How a run owns its output folder, takes signals and writes strict JSON.

Shared by the commands that write files and by the studies below them (the journal,
the Dask executor): one run and one command per folder (:func:`owned_folder`), a probe
that the folder can be written before anything is computed, SIGTERM taken like
Ctrl-C, exit codes 128 + the signal, and JSON with non-finite floats as strings.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

from railhunt.model.params import ParameterError

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class RunError(RuntimeError):
    """A run that cannot start or go on where it was sent (a Dask cluster that cannot
    be reached, or whose workers have other kernels): reported like bad input."""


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
        raise unwritable(folder, exc, label) from None


def unwritable(folder: Path, exc: OSError, label: str = "output folder") -> ParameterError:
    """The error for ``folder`` that could not be made or written (``exc``): a file in
    the way is named as a file, not reported as "File exists"."""
    folder = Path(folder)
    for path in (folder, *folder.parents):
        if path.exists() and not path.is_dir():
            if path == folder:
                return ParameterError(f"{label} {folder} is a file, not a folder")
            return ParameterError(f"{label} {folder} cannot be written: {path} is a file, "
                                  "not a folder")
    return ParameterError(f"{label} {folder} cannot be written: {exc.strerror or exc}")


LOCK_FILE = ".lock"
#: the file naming the command whose results a folder holds (see owned_folder)
OWNER_FILE = ".owner"
#: the record each command writes beside its results, by which a folder written before
#: the owner file existed is known as that command's (``python -m railhunt.<command>``)
RECORDS = {"simulate": "simulation.json", "modes": "modes.json",
           "bifurcation": "bifurcation.json", "sweep": "sweep.json", "sample": "sample.json",
           "figures": "report.json", "contact": "contact.json"}


def output_folder(text: str, flag: str = "--out") -> Path:
    """A folder named on the command line; an empty name is refused (``Path("")`` would
    silently be the current folder)."""
    if not str(text).strip():
        raise ParameterError(f"{flag}: an empty path is not a folder (use {flag} . for the "
                             "current folder)")
    return Path(text)


@contextmanager
def folder_lock(folder: Path, label: str = "output folder"):
    """Hold an exclusive lock on ``folder`` (an ``flock`` on ``folder/.lock``) for the
    duration of the block, creating the folder if needed. The kernel releases the lock
    when the process ends, however it ends, so a killed run leaves no stale lock.

    Raises:
        ParameterError: another process holds the folder (nothing in it is touched).
    """
    import fcntl
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(folder / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise unwritable(folder, exc, label) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 32, 0).decode(errors="replace").strip()
            who = f" (pid {owner})" if owner.isdigit() else ""
            raise ParameterError(f"{label} {folder} is in use by another run{who}; wait for "
                                 "it to end or write elsewhere") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield folder
    finally:
        os.close(fd)


def folder_owner(folder: Path) -> tuple[str, str] | None:
    """The command whose results ``folder`` holds and the file that says so (its
    :data:`OWNER_FILE`, or else a command's record of :data:`RECORDS`); None for a
    folder of no command (missing, empty, or the user's own files only)."""
    folder = Path(folder)
    try:
        name = (folder / OWNER_FILE).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        name = ""
    if name:
        return name, OWNER_FILE
    for command, record in RECORDS.items():
        if (folder / record).is_file():
            return command, record
    return None


def _check_owner(folder: Path, command: str, label: str) -> bool:
    """Refuse a folder of another command; whether it has no owner file yet."""
    owner = folder_owner(folder)
    if owner is not None and owner[0] != command:
        raise ParameterError(f"{label} {folder} holds the results of another command, "
                             f"python -m railhunt.{owner[0]} (see {folder / owner[1]}): "
                             f"write the {command} results elsewhere, or remove those first")
    return not (folder / OWNER_FILE).is_file()


def _results(folder: Path) -> set[str]:
    """The names in ``folder`` other than the lock and the owner file."""
    try:
        return {p.name for p in folder.iterdir()} - {LOCK_FILE, OWNER_FILE}
    except OSError:
        return set()


@contextmanager
def owned_folder(folder: Path, command: str, label: str = "output folder"):
    """Own ``folder`` for the block, as the one run of ``command`` (``"simulate"``,
    the name in ``python -m railhunt.simulate``) that writes there.

    - A folder that holds another command's results (its :data:`OWNER_FILE`, or one of
      the :data:`RECORDS`) is refused before anything in it is touched: one command's
      files are never mixed with, or replaced by, another's.
    - The folder is created and probed (:func:`check_writable`), locked against
      every other run (:func:`folder_lock`) and marked as ``command``'s.
    - A block that fails or is interrupted leaves no trace of the run where it wrote
      nothing: a folder it created is removed again, an owner file it added too.

    Raises:
        ParameterError: the folder is another command's, in use by another run, or
            cannot be written.
    """
    folder = Path(folder)
    existed = folder.is_dir()
    _check_owner(folder, command, label)  # before anything is touched
    before = _results(folder)
    try:
        check_writable(folder, label=label)
        with folder_lock(folder, label):
            marked = _check_owner(folder, command, label)  # again, now that it is ours
            if marked:
                (folder / OWNER_FILE).write_text(f"{command}\n", encoding="utf-8")
            try:
                yield folder
            except BaseException:
                if marked and _results(folder) <= before:
                    (folder / OWNER_FILE).unlink(missing_ok=True)
                raise
    except BaseException:
        if not existed and folder.is_dir() and not _results(folder):
            for name in (LOCK_FILE, OWNER_FILE):
                (folder / name).unlink(missing_ok=True)
            try:
                folder.rmdir()  # nothing was written: leave no empty folder behind
            except OSError:
                pass
        raise


class Interrupted(KeyboardInterrupt):
    """A terminating signal taken as an interruption, handled exactly like Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class Received:
    """The signals an :func:`interruptible` block has received: ``signum`` is the first
    one's number (None while none has arrived).

    The handler records the signal before it raises, so an interruption is not lost
    where the raised KeyboardInterrupt is: one that lands in a finalizer or a ctypes
    callback other than llvmlite's (those are deferred, :func:`_deferred`) is printed as
    "Exception ignored" and swallowed, and the code that called back goes on, or fails
    with another exception (a SystemError "... returned a result with an exception
    set"). A loop checks :meth:`check` after each step, and takes any exception while a
    signal is recorded for the interruption."""

    def __init__(self):
        self.signum: int | None = None

    def check(self) -> None:
        """Raise :class:`Interrupted` if a signal has arrived (its KeyboardInterrupt may
        have been swallowed)."""
        if self.signum is not None:
            raise Interrupted(self.signum)


#: the :class:`Received` of each :func:`interruptible` block now open, innermost last
_OPEN: list[Received] = []


def check_interrupted() -> None:
    """Raise :class:`Interrupted` if a signal has reached any open :func:`interruptible`
    block, even one whose KeyboardInterrupt was swallowed (in a finalizer, a ctypes
    callback): called before a run writes its results, so that an interrupted run never
    publishes them and then reports success."""
    for received in _OPEN:
        received.check()


def _llvm_code() -> tuple[str, ...]:
    """Where the code a KeyboardInterrupt must not land in lives, of the modules loaded:
    llvmlite (its ctypes callbacks from C++, its steps that hand an LLVM object from
    Python to C++) and numba's code generation that drives it."""
    places = []
    for name in ("llvmlite", "numba.core.codegen"):
        module = sys.modules.get(name)
        if module is not None and getattr(module, "__file__", None):
            path = module.__file__
            places.append(os.path.dirname(path) + os.sep if name == "llvmlite" else path)
    return tuple(places)


def _no_calls(frame, event, arg):
    return None  # no new frame traced: only the one _deferred chose


def _deferred(signum: int, frame) -> bool:
    """Whether the signal ``signum``, which arrived while ``frame`` ran, is raised later:
    if ``frame`` is in numba's LLVM code or called from it (a cached kernel being loaded,
    a kernel compiled), :class:`Interrupted` is raised at the next step of the frame that
    called the outermost of that code, once LLVM's objects are whole again; a second
    signal meanwhile goes with the first. Raised inside, it is swallowed (a
    ctypes callback prints "Exception ignored" and goes on), or it leaves an LLVM object
    that is freed twice: the process ends with SIGABRT or SIGSEGV, not with 128 + the
    signal. Not while a debugger or coverage traces the process (Python has one trace
    function a thread): then it is raised at once, as before."""
    if sys.gettrace() is _no_calls:
        return True  # one is deferred already: it is raised there, this one with it
    places = _llvm_code()
    if not places or frame is None or sys.gettrace() is not None:
        return False
    # the outermost frame of that code on the stack: llvmlite calls back into numba
    # (its LLVM lock's callbacks, numba's events) between its own steps
    outermost = None
    f = frame
    while f is not None:
        if f.f_code.co_filename.startswith(places):
            outermost = f
        f = f.f_back
    caller = None if outermost is None else outermost.f_back
    if caller is None:
        return False

    def deliver(at, event, arg):
        sys.settrace(None)
        caller.f_trace = None
        raise Interrupted(signum)

    caller.f_trace_opcodes = True  # at its next opcode, not its next line
    caller.f_trace = deliver
    sys.settrace(_no_calls)  # turns tracing on for this thread: caller.f_trace is called
    return True


@contextmanager
def interruptible(*signums: int):
    """Within the block each of ``signums`` (default SIGTERM) raises :class:`Interrupted`,
    so ``except KeyboardInterrupt`` cleans up after ``kill PID`` as after Ctrl-C. Yields
    a :class:`Received` that records the first signal (a KeyboardInterrupt swallowed by
    a finalizer is not lost; the "Exception ignored" report of one is not printed). One
    that arrives in numba's LLVM code is raised once that code has returned
    (:func:`_deferred`). The previous handlers are restored on leaving (no-op outside
    the main thread)."""
    signums = signums or (signal.SIGTERM,)
    received = Received()
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum, frame):
        if received.signum is None:
            received.signum = signum
        if not _deferred(signum, frame):
            raise Interrupted(signum)

    old_hook = sys.unraisablehook

    def unraisable(report):
        if isinstance(report.exc_value, Interrupted) and received.signum is not None:
            return  # recorded, and acted on by the caller: not lost, no traceback
        old_hook(report)

    old = {s: signal.signal(s, handler) for s in signums}
    sys.unraisablehook = unraisable
    _OPEN.append(received)
    try:
        yield received
    finally:
        _OPEN.remove(received)
        for s, h in old.items():
            signal.signal(s, h)
        sys.unraisablehook = old_hook


@contextmanager
def signals_held(*signums: int):
    """Hold back ``signums`` (default SIGINT and SIGTERM) for the block: one that
    arrives meanwhile is delivered when it ends (a few renames that must all happen).
    A no-op where signals cannot be masked, or outside the main thread."""
    signums = signums or (signal.SIGINT, signal.SIGTERM)
    if (not hasattr(signal, "pthread_sigmask")
            or threading.current_thread() is not threading.main_thread()):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, signums)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def interrupted_exit(exc: KeyboardInterrupt) -> int:
    """The exit code after an interruption: 128 + the signal number (130 for Ctrl-C)."""
    return 128 + exc.signum if isinstance(exc, Interrupted) else EXIT_INTERRUPTED


def _json_safe(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def json_text(obj, **kwargs) -> str:
    """Strict JSON (``allow_nan=False``): non-finite floats are written as the strings
    ``"inf"``, ``"-inf"`` and ``"nan"``, as :meth:`Parameters.as_dict` writes ``R``."""
    return json.dumps(_json_safe(obj), allow_nan=False, **kwargs)
