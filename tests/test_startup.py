"""A Ctrl-C or SIGTERM while a command starts (``python -m railhunt.<command>``
importing numpy, scipy and numba, before its main() runs) ends it with one line and
exit code 130 or 143; the package imported as a library leaves the process's SIGINT
handling alone."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import spawn

import railhunt
from railhunt import cli

REPO = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(REPO))
HANG_GUARD = 60.0  # s


def _commands() -> list[str]:
    """Every ``python -m railhunt.<command>``: the modules whose ``if __name__ ==
    "__main__":`` block calls a main(), and the packages with a ``__main__.py``."""
    found = []
    for path in sorted((REPO / "railhunt").rglob("*.py")):
        name = ".".join(path.relative_to(REPO).with_suffix("").parts)
        if path.name == "__main__.py":
            found.append(name.removesuffix(".__main__"))
        elif re.search(r"^if __name__ == ['\"]__main__['\"]:.*\bmain\(", path.read_text(),
                       re.M | re.S):
            found.append(name)
    return found


COMMANDS = _commands()


def test_the_commands_are_found():
    assert {"railhunt.sweep", "railhunt.critical", "railhunt.sensitivity", "railhunt.params",
            "railhunt.figures"} <= set(COMMANDS)


def _interrupt_while_importing(argv: list[str], sig=signal.SIGINT) -> subprocess.Popen:
    """Start ``python argv``, and send it ``sig`` as soon as numpy's extension is loaded:
    the first of the command's heavy imports (the package railhunt, imported before the
    command's module, is in), with scipy, numba and railhunt's modules still to come."""
    proc = spawn([sys.executable, *argv], cwd=REPO, env=ENV, stdout=subprocess.PIPE,
                 stderr=subprocess.PIPE, text=True)
    maps = Path(f"/proc/{proc.pid}/maps")
    deadline = time.monotonic() + HANG_GUARD
    while "_multiarray_umath" not in maps.read_text():  # (not reaped before poll says so)
        assert proc.poll() is None, "the command ended before it imported numpy"
        assert time.monotonic() < deadline, "the command did not import numpy"
        time.sleep(0.001)
    proc.send_signal(sig)
    return proc


def _end(proc: subprocess.Popen) -> tuple[str, str]:
    try:
        return proc.communicate(timeout=HANG_GUARD)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail("the command was still running after the signal")


def test_ctrl_c_while_a_sweep_starts_is_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    proc = _interrupt_while_importing(["-m", "railhunt.sweep", "--vary", "Kpx=1e5:1e6:3",
                                       "--dof", "6", "--out", str(out)])
    stdout, err = _end(proc)
    assert proc.returncode == 130, err
    assert err == "interrupted\n" and stdout == ""
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", COMMANDS)
def test_ctrl_c_while_any_command_starts_is_one_line(command):
    proc = _interrupt_while_importing(["-m", command, "--help"])
    stdout, err = _end(proc)
    assert proc.returncode == 130, err
    assert err == "interrupted\n" and stdout == ""  # before main(): no help printed


@pytest.mark.parametrize("command", ["railhunt.sweep", "railhunt.modes", "railhunt.critical"])
def test_sigterm_while_a_command_starts_is_the_same_line_and_exit_143(command, tmp_path):
    out = tmp_path / "out"
    proc = _interrupt_while_importing(["-m", command, "--out", str(out)]
                                      if command != "railhunt.critical" else ["-m", command],
                                      signal.SIGTERM)
    stdout, err = _end(proc)
    assert proc.returncode == 143, err
    assert err == "interrupted\n" and stdout == ""
    assert list(tmp_path.iterdir()) == []


def test_cli_run_gives_sigterm_back_to_the_command():
    """Once the body runs, SIGTERM is taken like Ctrl-C (a KeyboardInterrupt), and left
    as it was after the command."""
    seen = []

    def body(args):
        seen.append(signal.getsignal(signal.SIGTERM))
        signal.raise_signal(signal.SIGTERM)

    old = signal.signal(signal.SIGTERM, railhunt._interrupted_at_start)
    try:
        assert cli.run(body, cli.ArgumentParser(), []) == 143
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    finally:
        signal.signal(signal.SIGTERM, old)
    assert seen and seen[0] not in (signal.SIG_DFL, railhunt._interrupted_at_start)


def test_cli_run_gives_ctrl_c_back_to_the_command(capsys):
    """Once a command's main() runs its body, a Ctrl-C is a KeyboardInterrupt the command
    handles itself (the sweep's names its journal), and cli.run ends it with 130;
    Python's own handler is back after it."""
    seen = []

    def body(args):
        seen.append(signal.getsignal(signal.SIGINT))
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            seen.append("KeyboardInterrupt")
            raise

    old = signal.signal(signal.SIGINT, railhunt._interrupted_at_start)
    try:
        assert cli.run(body, cli.ArgumentParser(), []) == 130
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, old)
    assert seen[0] is not railhunt._interrupted_at_start and seen[1:] == ["KeyboardInterrupt"]
    assert capsys.readouterr().err == "interrupted\n"


LIBRARY_USES = {
    "import railhunt": ["-c", "import railhunt"],
    "from railhunt.critical import critical_speed":
        ["-c", "from railhunt.critical import critical_speed"],
    "a script": ["SCRIPT"],
    "python -m of another package that imports railhunt": ["-m", "userpkg.tool"],
}


@pytest.mark.parametrize("use", LIBRARY_USES, ids=list(LIBRARY_USES))
def test_railhunt_as_a_library_leaves_sigint_alone(use, tmp_path):
    check = ("import signal; "
             "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)")
    (tmp_path / "userpkg").mkdir()
    (tmp_path / "userpkg" / "__init__.py").write_text("import railhunt.critical\n")
    (tmp_path / "userpkg" / "tool.py").write_text(check + "\n")
    (tmp_path / "script.py").write_text("import railhunt\nimport railhunt.sweep\n" + check + "\n")
    argv = [str(tmp_path / "script.py") if a == "SCRIPT" else a for a in LIBRARY_USES[use]]
    if argv[0] == "-c":
        argv[1] += "; " + check
    env = dict(ENV, PYTHONPATH=os.pathsep.join([str(REPO), str(tmp_path)]))
    proc = spawn([sys.executable, *argv], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                 stderr=subprocess.PIPE, text=True)  # SIGINT at its default, as Python had it
    stdout, err = _end(proc)
    assert proc.returncode == 0, err
    assert stdout.strip() == "True"
