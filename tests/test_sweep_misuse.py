"""Sweeps under misuse: one owner per folder, the default case kept, honest
resumes, refused nonsense, prompt interruption, no orphaned workers, capped --jobs,
strict JSON. Interruptions use real processes and signals; survivors are found by pid
(the /proc tree below the sweep), never by name."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from helpers import alive, descendants, record_pool_sizes, spawn

from railhunt import sweep

REPO = Path(__file__).resolve().parents[1]
# 20,000 6-DOF points: minutes of work at two jobs, so a sweep is still running (with
# almost all of its points queued) when a test's signal arrives
BIG = ["--vary", "Kpx=1e5:3e6:100", "--vary", "Csx=1e4:1e5:200", "--dof", "6",
       "--creep", "nonlinear"]
BIG_POINTS = 100 * 200
SMALL = ["--vary", "Kpx=4e5,8e5", "--vary", "Csx=2e4,6e4", "--dof", "6", "--creep", "linear",
         "--quiet"]
HANG_GUARD = 60.0  # s: a bound for waits that would otherwise hang a broken test
GONE_WITHIN = 10.0  # s: processes of an ended sweep must be gone by then


# --- processes, by pid (helpers.descendants) ------------------------------------------------

def _survivors(procs: dict[int, int]) -> list[int]:
    """The processes of ``procs`` still alive after GONE_WITHIN seconds (then killed, so a
    failing test leaves nothing behind)."""
    deadline = time.monotonic() + GONE_WITHIN
    while alive(procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = alive(procs)
    for p in left:
        os.kill(p, signal.SIGKILL)
    return left


def _start(argv: list[str], out: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    return spawn([sys.executable, "-m", "railhunt.sweep", *argv, "--out", str(out), "--quiet"],
                 cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                 start_new_session=True)


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _journal_lines(path: Path) -> int:
    try:
        return path.read_text().count("\n")
    except FileNotFoundError:
        return 0


def _wait_running(proc: subprocess.Popen, out: Path, workers: int = 0) -> dict[int, int]:
    """Wait until the sweep has saved a point (numba is warm) and has ``workers``
    processes below it; return those."""
    deadline = time.monotonic() + HANG_GUARD
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"the sweep ended early: {proc.stderr.read()}"
        procs = descendants(proc.pid)
        if _journal_lines(out / sweep.PARTIAL) >= 2 and len(procs) >= workers:
            return procs
        time.sleep(0.02)
    proc.kill()
    pytest.fail("the sweep did not start computing")


def _end(proc: subprocess.Popen) -> str:
    """Wait for the sweep to exit (killing its group if it hangs); its stderr."""
    try:
        _, err = proc.communicate(timeout=HANG_GUARD)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"the sweep was still running {HANG_GUARD:.0f} s after the signal "
                    "(computing its queued points?)")
    return err


def _check_journal(path: Path, err: str, total: int) -> int:
    """The interrupted message names this journal, which is whole; its row count."""
    assert f"points saved in {path}" in err
    text = path.read_text()
    assert text.endswith("\n")
    rows = _rows(path)
    header = text.splitlines()[0].split(",")
    assert header[:5] == ["dof", "creep", "contact", "Kpx", "Csx"]
    assert all(None not in r.values() and len(r) == len(header) for r in rows)
    assert f"interrupted: {len(rows)} of {total} points" in err
    assert 1 <= len(rows) < total
    return len(rows)


class _Counting:
    """compute_point counting its calls; raises KeyboardInterrupt (as Ctrl-C would) at
    call ``interrupt_at`` (never when None)."""

    def __init__(self, fn, interrupt_at=None):
        self.fn, self.interrupt_at, self.calls = fn, interrupt_at, 0

    def __call__(self, *args):
        if self.calls == self.interrupt_at:
            raise KeyboardInterrupt
        self.calls += 1
        return self.fn(*args)


# --- 1. one owner per output folder ---------------------------------------------------------

def test_second_sweep_into_a_busy_folder_is_refused_and_touches_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    first = _start(BIG, out)
    try:
        _wait_running(first, out)
        spec_before = (out / sweep.SPEC).read_bytes()
        listing = sorted(p.name for p in out.iterdir())
        assert sweep.main(SMALL + ["--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: ")
        assert "in use by another run" in err and f"pid {first.pid}" in err
        assert (out / sweep.SPEC).read_bytes() == spec_before
        assert sorted(p.name for p in out.iterdir()) == listing  # no results.csv, journal kept
        assert sweep.main(SMALL + ["--out", str(out), "--resume"]) == 2
        assert "in use by another run" in capsys.readouterr().err
        assert first.poll() is None and _journal_lines(out / sweep.PARTIAL) >= 2
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.communicate()
    # the kernel released the killed run's lock: the folder can be taken over
    assert sweep.main(SMALL + ["--out", str(out)]) == 0
    spec = json.loads((out / sweep.SPEC).read_text())
    assert list(spec["config"]["vary"]) == ["Kpx", "Csx"] and spec["points"] == 4
    assert len(_rows(out / sweep.RESULTS)) == 4 and not (out / sweep.PARTIAL).exists()


# --- 2. options that do not define the grid keep the default case ---------------------------

def _fake_point(point, names, *rest):
    """A results row for ``point`` without computing it (fast; any result columns)."""
    row = {"dof": str(point.dof), "creep": point.creep}
    row.update({n: repr(v) for n, v in zip(names, point.values)})
    row.update({c: "" for c in sweep.RESULT_COLUMNS})
    row["status"] = "stable"
    return row


def test_resume_alone_resumes_the_default_case(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    counting = _Counting(_fake_point, interrupt_at=3)
    monkeypatch.setattr(sweep, "compute_point", counting)
    assert sweep.main(["--quiet"]) == 130
    assert "--resume" in capsys.readouterr().err
    counting.interrupt_at = None
    assert sweep.main(["--resume", "--quiet", "--jobs", "1"]) == 0
    default = sweep._parser().parse_args(sweep.DEFAULT_CASE)
    out = Path(default.out)
    rows = _rows(out / sweep.RESULTS)
    kpx = sweep.parse_vary(default.vary[0], default.log).values
    assert len(rows) == 3 * 2 * len(kpx) == counting.calls  # 3, then only the missing ones
    spec = json.loads((out / sweep.SPEC).read_text())["config"]
    assert spec["dof"] == [6, 14, 20] and spec["creep"] == ["linear", "nonlinear"]
    assert spec["vary"] == {"Kpx": list(kpx)} and spec["params"]["Csx"] == 6e4


@pytest.mark.parametrize("extra", [[], ["--resume"], ["--jobs", "2"], ["--quiet"],
                                   ["--plot"], ["--out", "elsewhere"]])
def test_run_options_keep_the_default_case(extra):
    args = sweep._with_defaults(sweep._parser(given_only=True).parse_args(extra))
    default = sweep._parser().parse_args(sweep.DEFAULT_CASE)
    for dest in sweep.CASE_OPTIONS:
        assert getattr(args, dest) == getattr(default, dest), dest
    assert args.out == ("elsewhere" if "--out" in extra else default.out) and args.plot


def test_each_option_either_defines_the_grid_or_only_runs_it(capsys):
    dests = {a.dest for a in sweep._parser()._actions} - {"help"}
    assert dests == set(sweep.CASE_OPTIONS) | set(sweep.RUN_OPTIONS)
    assert not set(sweep.CASE_OPTIONS) & set(sweep.RUN_OPTIONS)
    assert sweep.main(["--dof", "6"]) == 2  # a grid option without --vary: not the default
    assert "give --vary" in capsys.readouterr().err


# --- 3. resume with the --vary options in another order; other journal columns -------------

def test_resume_with_the_vary_options_swapped_reuses_the_saved_rows(tmp_path, monkeypatch):
    swapped = SMALL[2:4] + SMALL[:2] + SMALL[4:]
    assert sweep.main(swapped + ["--out", str(tmp_path / "clean")]) == 0
    counting = _Counting(sweep.compute_point, interrupt_at=2)
    monkeypatch.setattr(sweep, "compute_point", counting)
    out = tmp_path / "resumed"
    assert sweep.main(SMALL + ["--out", str(out)]) == 130
    counting.interrupt_at = None
    assert sweep.main(swapped + ["--out", str(out), "--resume"]) == 0
    assert counting.calls == 4  # 2 before the interruption, 2 after: none recomputed
    assert (out / sweep.RESULTS).read_bytes() == (tmp_path / "clean" / sweep.RESULTS).read_bytes()


def test_resume_refuses_a_journal_of_other_columns(tmp_path, monkeypatch, capsys):
    counting = _Counting(sweep.compute_point, interrupt_at=2)
    monkeypatch.setattr(sweep, "compute_point", counting)
    assert sweep.main(SMALL + ["--out", str(tmp_path)]) == 130
    journal = tmp_path / sweep.PARTIAL
    lines = journal.read_text().splitlines(keepends=True)
    lines[0] = lines[0].replace(",message", ",note")  # a journal of another version
    journal.write_text("".join(lines))
    before = journal.read_bytes()
    counting.interrupt_at = None
    capsys.readouterr()
    assert sweep.main(SMALL + ["--out", str(tmp_path), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --resume:") and "cannot be reused" in err
    assert counting.calls == 2  # nothing recomputed
    assert journal.read_bytes() == before and not (tmp_path / sweep.RESULTS).exists()


# --- 4. refused combinations -------------------------------------------------------------

REFUSED = {
    "set and vary one name": (["--vary", "Kpx=4e5,8e5", "--set", "Kpx=1e6"],
                              "Kpx is given both by --set and by --vary"),
    "one value, two ends": (["--vary", "Kpx=1e6:2e6:1"], "NUM = 1 is one value"),
    "log of a list": (["--vary", "Kpx=4e5,8e5", "--log"], "--log spaces"),
    "log of two lists": (["--vary", "Kpx=4e5,8e5", "--vary", "Csx=2e4,6e4", "--log"],
                         "--log spaces"),
    "empty out": (["--vary", "Kpx=4e5,8e5", "--out", ""], "--out: an empty path"),
    "blank out": (["--vary", "Kpx=4e5,8e5", "--out", "  "], "--out: an empty path"),
}


@pytest.mark.parametrize("case", REFUSED, ids=list(REFUSED))
def test_refused_combinations_write_nothing(case, tmp_path, monkeypatch, capsys):
    argv, message = REFUSED[case]
    monkeypatch.chdir(tmp_path)
    out = [] if "--out" in argv else ["--out", "out"]
    assert sweep.main(argv + out + ["--dof", "6", "--creep", "linear", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err
    assert list(tmp_path.iterdir()) == []


def test_accepted_neighbours_of_the_refused(tmp_path, capsys):
    argv = ["--vary", "Kpx=1e6:1e6:1", "--vary", "Csx=2e4:6e4:2", "--log", "--dof", "6",
            "--creep", "linear", "--quiet", "--out", str(tmp_path)]
    assert sweep.main(argv) == 0  # a one-value range; --log spaces the Csx range
    assert [r["Csx"] for r in _rows(tmp_path / sweep.RESULTS)] == ["20000.0", "60000.0"]
    params = json.loads((tmp_path / sweep.SPEC).read_text())["config"]["params"]
    assert "Kpx" not in params and "Csx" not in params  # varied: not recorded as fixed


# --- 5, 6. signals: prompt exit, whole journal, no process left ---------------------------

def test_ctrl_c_with_two_jobs_cancels_the_queue_and_leaves_no_worker(tmp_path):
    out = tmp_path / "out"
    proc = _start(BIG + ["--jobs", "2"], out)
    procs = _wait_running(proc, out, workers=2)
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole group
    err = _end(proc)
    assert proc.returncode == 130, err
    _check_journal(out / sweep.PARTIAL, err, BIG_POINTS)
    assert "Traceback" not in err and not (out / sweep.RESULTS).exists()
    assert _survivors(procs) == []


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_no_worker_outlives_a_signalled_sweep(sig, tmp_path):
    out = tmp_path / "out"
    proc = _start(BIG + ["--jobs", "2"], out)
    procs = _wait_running(proc, out, workers=2)
    os.kill(proc.pid, sig)  # the parent only, as `kill PID` or `timeout` do
    err = _end(proc)
    assert _survivors(procs) == []
    if sig == signal.SIGTERM:  # handled as Ctrl-C is
        assert proc.returncode == 128 + signal.SIGTERM, err
        _check_journal(out / sweep.PARTIAL, err, BIG_POINTS)
    else:
        assert proc.returncode == -signal.SIGKILL
        assert _rows(out / sweep.PARTIAL)  # the journal survives a kill (see test_sweep)


def test_the_watchdog_alone_ends_workers_of_a_killed_parent(tmp_path):
    """Where the kernel cannot be asked to (PR_SET_PDEATHSIG), the workers' watchdog ends
    them once their parent is gone."""
    script = textwrap.dedent("""
        import time
        from railhunt.studies import workers
        workers._die_with_parent = lambda: None  # the fallback alone
        with workers.Pool(2) as pool:
            for _ in pool.unordered(time.sleep, [(60,), (60,)]):
                pass
    """)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = spawn([sys.executable, "-c", script], cwd=REPO, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + HANG_GUARD
        while len(procs := descendants(proc.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert len(procs) == 2
        time.sleep(0.5)  # let the initializers start their watchdogs
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert _survivors(procs) == []


# --- 7. --jobs capped at the cores ---------------------------------------------------------

def test_jobs_above_the_cores_are_capped_with_a_warning(tmp_path, monkeypatch, capsys):
    cores = len(os.sched_getaffinity(0))
    sizes = record_pool_sizes(monkeypatch)
    grid = ["--vary", f"Kpx=4e5:1.6e6:{2 * cores + 2}", "--dof", "6", "--creep", "linear",
            "--quiet", "--out", str(tmp_path)]
    assert sweep.main(grid + ["--jobs", str(cores + 3)]) == 0
    err = capsys.readouterr().err
    assert err == (f"warning: --jobs {cores + 3} is more than the {cores} cores available; "
                   f"using {cores}\n")
    assert sizes and max(sizes) <= cores
    assert len(_rows(tmp_path / sweep.RESULTS)) == 2 * cores + 2


# --- 16. strict JSON --------------------------------------------------------------------------

def _strict(text: str):
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    obj = json.loads(text, parse_constant=refuse)
    json.dumps(obj, allow_nan=False)
    return obj


def test_sweep_json_is_strict_json_with_an_infinite_radius(tmp_path):
    argv = ["--vary", "R=inf,6250", "--dof", "6", "--creep", "linear", "--quiet",
            "--out", str(tmp_path)]
    assert sweep.main(argv) == 0
    spec = _strict((tmp_path / sweep.SPEC).read_text())
    assert spec["config"]["vary"] == {"R": ["inf", 6250.0]}
    assert sweep.main(argv + ["--resume"]) == 0  # the saved settings compare equal
    assert [r["R"] for r in _rows(tmp_path / sweep.RESULTS)] == ["inf", "6250.0"]


# --- 17. a Ctrl-C swallowed on its way (a ctypes callback) still interrupts -----------------

def _swallowed_ctrl_c() -> None:
    """Ctrl-C arriving while a ctypes callback runs, as numba's cache loading does: the
    KeyboardInterrupt is raised inside the callback, where ctypes reports it ("Exception
    ignored on calling ctypes callback function") and drops it."""
    import ctypes
    callback = ctypes.CFUNCTYPE(ctypes.c_int)(lambda: signal.raise_signal(signal.SIGINT) or 0)
    callback()  # returns normally: the interruption is lost unless it was recorded


def _interrupted_line(out: Path, saved: int, total: int = 4) -> str:
    return (f"interrupted: {saved} of {total} points saved in {out / sweep.PARTIAL}; run the "
            "same command with --resume to finish\n")


@pytest.mark.parametrize("extra", [[], ["--jobs", "2"], ["--method", "continuation"],
                                   ["--method", "continuation", "--jobs", "2"]],
                         ids=["jobs1", "jobs2", "continuation", "continuation-jobs2"])
def test_a_swallowed_ctrl_c_stops_the_sweep_after_the_point(extra, tmp_path, monkeypatch,
                                                            capsys):
    from railhunt.studies import workers
    real = workers.Local.unordered

    def unordered(self, fn, calls):  # the Ctrl-C reaches this (the parent) process
        inner = real(self, fn, calls)
        try:
            for result in inner:
                _swallowed_ctrl_c()  # while the first result comes back
                yield result
        finally:
            inner.close()

    monkeypatch.setattr(workers.Local, "unordered", unordered)
    out = tmp_path / "out"
    assert sweep.main(SMALL + extra + ["--out", str(out)]) == 130
    err = capsys.readouterr().err
    saved = 2 if "continuation" in extra else 1  # the first point, or the first line
    assert err == _interrupted_line(out, saved)  # no "Exception ignored" traceback
    assert _check_journal(out / sweep.PARTIAL, err, 4) == saved
    assert not (out / sweep.RESULTS).exists()
    monkeypatch.setattr(workers.Local, "unordered", real)
    assert sweep.main(SMALL + extra + ["--out", str(out), "--resume"]) == 0
    assert len(_rows(out / sweep.RESULTS)) == 4


@pytest.mark.parametrize("method", ["search", "continuation"])
def test_an_error_after_a_swallowed_ctrl_c_is_the_interruption(method, tmp_path, monkeypatch,
                                                               capsys):
    """A KeyboardInterrupt dropped inside a compiled call leaves numba's dispatcher with
    an exception set: the call fails with a SystemError, which is the interruption (exit
    130, no traceback), not a crash."""
    name = "compute_point" if method == "search" else "compute_line"
    real = getattr(sweep, name)
    calls = []

    def interrupted_second(*args):
        calls.append(1)
        if len(calls) == 2:
            _swallowed_ctrl_c()
            raise SystemError("CPUDispatcher(<function _hopf_newton>) returned a result "
                              "with an exception set")
        return real(*args)

    monkeypatch.setattr(sweep, name, interrupted_second)
    out = tmp_path / "out"
    assert sweep.main(SMALL + ["--method", method, "--out", str(out)]) == 130
    err = capsys.readouterr().err
    saved = 1 if method == "search" else 2
    assert err == _interrupted_line(out, saved)
    assert _check_journal(out / sweep.PARTIAL, err, 4) == saved


def test_an_error_without_an_interruption_is_not_taken_for_one(tmp_path, monkeypatch):
    def failing(*args):
        raise SystemError("a bug")

    monkeypatch.setattr(sweep, "compute_point", failing)
    with pytest.raises(SystemError, match="a bug"):
        sweep.main(SMALL + ["--out", str(tmp_path)])


# --- 18. a new sweep leaves no plot of an old one ---------------------------------------------

def test_a_new_sweep_removes_the_old_plot_as_it_does_the_old_results(tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert sweep.main(SMALL + ["--out", str(out), "--plot"]) == 0
    assert (out / sweep.PLOT).exists()
    assert sweep.main(SMALL + ["--out", str(out), "--resume"]) == 0  # the same sweep:
    assert (out / sweep.PLOT).exists()  # its plot is still its results'
    other = ["--vary", "Kpx=4e5,8e5,1.2e6", "--dof", "6", "--creep", "linear", "--quiet"]
    assert sweep.main(other + ["--out", str(out)]) == 0  # another sweep, without --plot
    assert not (out / sweep.PLOT).exists()
    assert len(_rows(out / sweep.RESULTS)) == 3
    assert sweep.main(SMALL + ["--out", str(out), "--plot"]) == 0
    monkeypatch.setattr(sweep, "compute_point", _Counting(sweep.compute_point, interrupt_at=1))
    assert sweep.main(other + ["--out", str(out), "--plot"]) == 130  # interrupted: no plot
    assert sorted(p.name for p in out.iterdir()) == [".lock", ".owner", sweep.PARTIAL, sweep.SPEC]


# --- 19. a grid over the size limit is refused before it is made ----------------------------

LIMIT = 1_000_000  # points (README, --help)


class _Made(Exception):
    """The sweep went on to make its grid's points."""


def _refuse_making(monkeypatch):
    import numpy as np
    for name in ("linspace", "geomspace"):
        real = getattr(np, name)

        def spaced(start, stop, num, *args, _real=real, **kwargs):
            assert num <= LIMIT, f"{num} values made"
            return _real(start, stop, num, *args, **kwargs)
        monkeypatch.setattr(np, name, spaced)

    def made(*args):
        raise _Made
    monkeypatch.setattr(sweep, "Point", made)


OVERSIZE = {
    "range": (["--vary", "Kpx=1e5:1e6:100000000"],
              "--vary 'Kpx=1e5:1e6:100000000': NUM = 100,000,000 values, more than the "
              "1,000,000 points a sweep may have: use a smaller NUM"),
    "log range": (["--vary", "Kpx=1e5:1e6:1000001", "--log"],
                  "NUM = 1,000,001 values, more than the 1,000,000 points"),
    "grid": (["--vary", "Kpx=1e5:1e6:1000", "--vary", "Csx=1e4:1e5:501", "--dof", "6,14"],
             "the grid has 1,002,000 points (2 --dof x 1 --creep x 1000 Kpx x 501 Csx), more "
             "than the 1,000,000 a sweep may have: use fewer values"),
}


@pytest.mark.parametrize("case", OVERSIZE, ids=list(OVERSIZE))
def test_a_grid_over_the_limit_is_refused_before_it_is_made(case, tmp_path, monkeypatch,
                                                            capsys):
    argv, message = OVERSIZE[case]
    _refuse_making(monkeypatch)
    assert sweep.main(argv + ["--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err
    assert list(tmp_path.iterdir()) == []


def test_a_grid_at_the_limit_is_made(tmp_path, monkeypatch):
    _refuse_making(monkeypatch)
    with pytest.raises(_Made):  # accepted: its points are being made
        sweep.main(["--vary", "Kpx=1e5:1e6:1000", "--vary", "Csx=1e4:1e5:500", "--dof", "6,14",
                    "--out", str(tmp_path / "out"), "--quiet"])


def _first_refused(params, names, combos):
    """The first point Parameters refuses when each point is checked whole, as
    check_combinations names it (None: every point is taken)."""
    from railhunt.model.params import ParameterError, Parameters
    for n, values in enumerate(combos):
        try:
            Parameters(dict(params.given(), **dict(zip(names, values))), params.track)
        except ParameterError as exc:
            shown = ", ".join(f"{k} = {v:g}" for k, v in zip(names, values))
            return f"point {n} ({shown}): {exc}"
    return None


@pytest.mark.parametrize("names, axes", [
    (("Kpx", "kS", "kA"), [(1e6, 2e6), (0.2, 0.4, 0.6), (1.0, 0.5, 0.3)]),
    (("kA", "Kpx", "kS"), [(1.0, 0.5), (1e6, 2e6, 3e6), (0.2, 0.3, 0.7)]),
    (("flange_back", "Csx", "gauge"), [(1.36, 1.40), (1e4, 2e4), (1.435, 1.45, 1.38)]),
    (("Kpx", "Csx"), [(1e6, 2e6), (1e4, 2e4, -3.0)]),  # a bad value alone, late
    (("Kpx", "kS"), [(1e6, 2e6), (0.2, 0.5)]),  # none refused
])
def test_points_checked_by_what_is_new_in_them_refuse_the_first_bad_one(names, axes):
    """check_combinations checks a point whole only if a value of a parameter outside
    JOINT, or the combination of those in it, is new: it refuses the same first point as
    checking every point whole would."""
    from itertools import product

    from railhunt.model.params import ParameterError, Parameters
    from railhunt.studies.points import check_combinations
    params = Parameters()
    expected = _first_refused(params, names, product(*axes))
    if expected is None:
        check_combinations(params, names, product(*axes))
        return
    with pytest.raises(ParameterError) as info:
        check_combinations(params, names, product(*axes))
    assert str(info.value) == expected


def test_the_checks_of_a_whole_set_read_only_the_joint_parameters():
    from railhunt.model.params import JOINT, Parameters, check_polach, check_setup
    values = {k: v for k, v in Parameters().values.items() if k in JOINT}
    check_polach(values)  # a KeyError here: JOINT misses a parameter the check reads
    check_setup(values)


# --- 20. a resume names what differs ------------------------------------------------------------

@pytest.mark.parametrize("first, then", [("search", "continuation"), ("continuation", "search")])
def test_resume_refuses_another_method(first, then, tmp_path, monkeypatch, capsys):
    name = "compute_point" if first == "search" else "compute_line"
    monkeypatch.setattr(sweep, name, _Counting(getattr(sweep, name), interrupt_at=1))
    assert sweep.main(SMALL + ["--method", first, "--out", str(tmp_path)]) == 130
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    capsys.readouterr()
    assert sweep.main(SMALL + ["--method", then, "--out", str(tmp_path), "--resume"]) == 2
    assert capsys.readouterr().err == (
        f"error: --resume: the sweep in {tmp_path} was made with --method {first}, not "
        f"{then}; run the same command as before, or drop --resume\n")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # untouched
    assert json.loads(before[sweep.SPEC])["method"] == first


@pytest.mark.parametrize("first, then", [("search", "continuation"), ("continuation", "search")])
def test_resume_of_a_finished_sweep_refuses_another_method(first, then, tmp_path, capsys):
    """A finished folder too: its rows were made by the recorded method, and sweep.json
    is not rewritten to name the other one over them."""
    assert sweep.main(SMALL + ["--method", first, "--out", str(tmp_path)]) == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    capsys.readouterr()
    assert sweep.main(SMALL + ["--method", then, "--out", str(tmp_path), "--resume"]) == 2
    assert f"made with --method {first}, not {then}" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert json.loads(before[sweep.SPEC])["method"] == first


def test_resume_of_a_record_without_a_method_takes_it_for_search(tmp_path, capsys):
    assert sweep.main(SMALL + ["--out", str(tmp_path)]) == 0
    spec = json.loads((tmp_path / sweep.SPEC).read_text())
    del spec["method"]  # a sweep.json from before --method
    (tmp_path / sweep.SPEC).write_text(json.dumps(spec))
    assert sweep.main(SMALL + ["--out", str(tmp_path), "--resume", "--method", "continuation"]) == 2
    assert "made with --method search, not continuation" in capsys.readouterr().err
    assert sweep.main(SMALL + ["--out", str(tmp_path), "--resume"]) == 0


def _swap(argv: list[str], old: str, new: str) -> list[str]:
    return [new if a == old else a for a in argv]


BASE = SMALL + ["--set", "Ksx=1e5"]
OTHER_SETTINGS = {
    "set": (_swap(BASE, "Ksx=1e5", "Ksx=2e5"), "Ksx = 100000 (--set or --params), not 200000"),
    "set dropped": (BASE[:-2], "Ksx = 100000 (--set or --params), not 35000"),
    "vary values": (_swap(BASE, "Csx=2e4,6e4", "Csx=2e4,7e4"),
                    "Csx = 20000,60000 (--vary), not 20000,70000"),
    "vary range": (_swap(BASE, "Kpx=4e5,8e5", "Kpx=1e5:3e6:30"),
                   "Kpx = 400000,800000 (--vary), not 30 values from 100000 to 3000000"),
    "vary names": (_swap(BASE, "Csx=2e4,6e4", "Kpy=1e5,2e5"), "--vary Kpx, Csx, not Kpx, Kpy"),
    "speed range": (BASE + ["--speed-range", "10:600"], "--speed-range 10:700, not 10:600"),
    "dof": (_swap(BASE, "6", "6,14"), "--dof 6, not 6,14"),
    "creep": (_swap(BASE, "linear", "linear,nonlinear"), "--creep linear, not linear,nonlinear"),
    "contact": (BASE + ["--contact", "flange"], "--contact tread, not flange"),
    "equations": (BASE + ["--equations", "consistent"], "--equations paper, not consistent"),
    "track": (BASE + ["--track", "tangent"], "--track curved, not tangent"),  # not R, phise
    "track and R": (BASE + ["--track", "tangent", "--set", "R=5000"],
                    "--track curved, not tangent; R = 6250 (--set or --params), not 5000"),
    # the preset's parameters are named by --friction, not as --set values
    "friction": (BASE + ["--friction", "dry"], "--friction (none), not dry"),
    "friction and kS": (BASE + ["--friction", "dry", "--set", "kS=0.3"],
                        "kS = 1 (--set or --params), not 0.3; --friction (none), not dry"),
    "two": (BASE + ["--contact", "flange", "--speed-range", "10:600"],
            "--contact tread, not flange; --speed-range 10:700, not 10:600"),
    "six": (_swap(_swap(BASE, "6", "6,14"), "Ksx=1e5", "Ksx=2e5")
            + ["--contact", "flange", "--equations", "consistent", "--speed-range", "10:600",
               "--method", "continuation"],
            "--dof 6, not 6,14; --equations paper, not consistent; --contact tread, not "
            "flange; --speed-range 10:700, not 10:600; Ksx = 100000 (--set or --params), "
            "not 200000; and 1 more"),
}


@pytest.mark.parametrize("case", OTHER_SETTINGS, ids=list(OTHER_SETTINGS))
def test_resume_names_the_settings_that_differ(case, tmp_path, monkeypatch, capsys):
    argv, differ = OTHER_SETTINGS[case]
    monkeypatch.setattr(sweep, "compute_point", _Counting(sweep.compute_point, interrupt_at=1))
    assert sweep.main(BASE + ["--out", str(tmp_path)]) == 130
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    capsys.readouterr()
    assert sweep.main(argv + ["--out", str(tmp_path), "--resume"]) == 2
    assert capsys.readouterr().err == (
        f"error: --resume: the sweep in {tmp_path} was made with {differ}; run the same "
        "command as before, or drop --resume\n")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # untouched


# --- 21. an output folder that is a file ------------------------------------------------------

@pytest.mark.parametrize("inside", [False, True], ids=["file", "folder-in-a-file"])
def test_out_naming_a_file_says_it_is_a_file(inside, tmp_path, capsys):
    path = tmp_path / "somefile"
    path.write_text("kept\n")
    out = path / "sub" if inside else path
    assert sweep.main(SMALL + ["--out", str(out)]) == 2
    said = (f"cannot be written: {path} is a file, not a folder" if inside
            else "is a file, not a folder")
    assert capsys.readouterr().err == f"error: output folder {out} {said}\n"
    assert path.read_text() == "kept\n" and list(tmp_path.iterdir()) == [path]
