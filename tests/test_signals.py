"""Every command under Ctrl-C and SIGTERM, by real signals to real processes: exit code
130 for SIGINT and 143 for SIGTERM, the one line ``interrupted`` (``interrupted: ...``
where a study kept its rows), no traceback, nothing half-written (a folder the run
created is gone again), and no worker process left (``figures --jobs``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import alive, descendants, record_pool_sizes, spawn

from railhunt.studies import running

REPO = Path(__file__).resolve().parents[1]
HANG_GUARD = 120.0  # s: a bound for waits that would otherwise hang a broken test
GONE_WITHIN = 10.0  # s: the processes of an interrupted command are gone by then
BODY_CPU_S = 2.5  # CPU s: a command that has used this much runs its body (imports: ~1)

# each command on a case that runs far longer than the test waits, and how the test
# knows the command is at work: its output folder owned, a study's first rows saved,
# the CPU time it has used, or (a search too quick to catch) its --params file being
# read from a pipe the test holds open and never writes
CASES = {
    "simulate": (["--dof", "6", "--speed", "300", "--disturb", "y_w11=0.003",
                  "--duration", "20000", "--dt", "0.1"], "folder"),
    "modes": (["--dof", "20", "--step", "0.05"], "folder"),
    "bifurcation": (["--dof", "20", "--contact", "flange", "--quiet"], "folder"),
    "figures": (["--quick", "--only", "nonlinear", "--jobs", "2"], "folder"),
    "sweep": (["--vary", "Kpx=1e5:3e6:100", "--vary", "Csx=1e4:1e5:200", "--dof", "6",
               "--quiet"], "study"),
    "sample": (["--n", "16384", "--dist", "Kpx=uniform:1e5:3e6", "--dof", "6", "--quiet"],
               "study"),
    "scan": (["--dof", "20", "--step", "0.01"], "cpu"),
    "critical": (["--dof", "6"], "pipe"),
    "sensitivity": (["--dof", "6"], "pipe"),
}
WRITES = {name for name, (_, kind) in CASES.items() if kind in ("folder", "study")}


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _pipe(out: Path) -> Path:
    return out.parent / "params.toml"


def _start(command: str, out: Path) -> subprocess.Popen:
    argv, kind = CASES[command]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    extra = ["--out", str(out)] if command in WRITES else []
    if kind == "pipe":
        os.mkfifo(_pipe(out))
        extra = ["--params", str(_pipe(out))]
    return spawn([sys.executable, "-m", f"railhunt.{command}", *argv, *extra], cwd=REPO,
                 env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                 start_new_session=True)


def _at_work(command: str, proc: subprocess.Popen, out: Path) -> int | None:
    """Wait until the command is past its start-up, at work in its body (for a pipe:
    the open end the test holds, returned; the command waits on it)."""
    kind = CASES[command][1]
    deadline = time.monotonic() + HANG_GUARD
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"{command} ended early: {proc.communicate()[1]}"
        if kind == "folder" and (out / running.OWNER_FILE).exists():
            if command != "figures" or len(descendants(proc.pid)) >= 2:
                return
        elif kind == "study":
            try:
                if (out / "results.partial.csv").read_text().count("\n") >= 2:
                    return
            except FileNotFoundError:
                pass
        elif kind == "cpu" and _cpu_s(proc.pid) >= BODY_CPU_S:
            return
        elif kind == "pipe":
            try:  # opens once the command has opened the other end: it reads its --params
                return os.open(_pipe(out), os.O_WRONLY | os.O_NONBLOCK)
            except OSError:
                pass
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail(f"{command} did not start its work")


def _end(proc: subprocess.Popen) -> tuple[str, str, float]:
    start = time.monotonic()
    try:
        stdout, err = proc.communicate(timeout=HANG_GUARD)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"still running {HANG_GUARD:.0f} s after the signal")
    return stdout, err, time.monotonic() - start


def _survivors(procs: dict[int, int]) -> list[int]:
    deadline = time.monotonic() + GONE_WITHIN
    while alive(procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = alive(procs)
    for p in left:
        os.kill(p, signal.SIGKILL)
    return left


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("command", CASES)
def test_an_interrupted_command_exits_128_plus_the_signal_in_one_line(command, sig,
                                                                      tmp_path):
    out = tmp_path / "out"
    proc = _start(command, out)
    held = _at_work(command, proc, out)
    procs = descendants(proc.pid)
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)  # a terminal's Ctrl-C reaches the whole group
    else:
        os.kill(proc.pid, sig)  # `kill PID`, `timeout`: the command's process only
    try:
        _, err, took = _end(proc)
    finally:
        if held is not None:
            os.close(held)
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    last = err.splitlines()[-1]
    assert _survivors(procs) == [], f"{command}'s workers outlived it"
    if CASES[command][1] == "study":  # its rows are kept, and it says where
        assert last.startswith("interrupted: ") and "saved in" in last, err
        assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == \
            ["results.partial.csv", f"{command}.json"]
    elif command == "scan":  # what it computed, printed
        assert last.startswith("interrupted: ") and "speeds computed" in last, err
    else:
        assert last == "interrupted", err
    if command in WRITES and CASES[command][1] == "folder":
        assert not out.exists(), sorted(p.name for p in out.iterdir())  # created: removed
    assert took < GONE_WITHIN + 20, f"{command} took {took:.1f} s to stop"


def test_figures_interrupted_in_a_user_folder_leaves_it_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    proc = _start("figures", out)
    _at_work("figures", proc, out)
    assert [p for p in out.iterdir() if p.name.startswith(".figures-")]  # its stage
    os.kill(proc.pid, signal.SIGTERM)
    _, err, _ = _end(proc)
    assert proc.returncode == 143, err
    assert sorted(p.name for p in out.iterdir()) == [running.LOCK_FILE, "notes.txt"]


def test_a_stage_left_by_a_killed_figures_run_is_removed_by_the_next(tmp_path):
    from railhunt import figures
    out = tmp_path / "out"
    proc = _start("figures", out)
    _at_work("figures", proc, out)
    os.killpg(proc.pid, signal.SIGKILL)  # no process can clean up after this
    proc.communicate()
    assert [p for p in out.iterdir() if p.name.startswith(".figures-")]
    assert figures.main(["--quick", "--only", "fig4", "--jobs", "1", "--out", str(out)]) == 0
    assert not [p for p in out.iterdir() if p.name.startswith((".figures-", ".nonlinear-"))]
    assert (out / "fig4.png").exists()


def test_figures_jobs_above_the_cores_are_capped_with_a_warning(tmp_path, monkeypatch, capsys):
    from railhunt import figures
    cores = len(os.sched_getaffinity(0))
    sizes = record_pool_sizes(monkeypatch)
    assert figures.main(["--quick", "--only", "fig5", "--jobs", str(cores + 10),
                         "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert err.startswith(f"warning: --jobs {cores + 10} is more than the {cores} cores "
                          f"available; using {cores}\n")
    assert sizes and max(sizes) <= cores
