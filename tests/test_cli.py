"""Commands: output, parameters, and every kind of bad input (exit 2, one message)."""

from __future__ import annotations

import json
import math
import sys

import pytest

import railhunt
from railhunt import critical, scan, sweep
from railhunt.model.params import ParameterError, Parameters, build


def run(main, argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def test_critical_json(capsys):
    code, out, _ = run(critical.main, ["--dof", "6", "--creep", "linear", "--track", "tangent",
                                       "--json"], capsys)
    assert code == 0
    d = json.loads(out)
    assert d["dof"] == 6 and d["creep"] == "linear" and d["params"]["R"] == "inf"
    assert d["vcr_kmh"] > 100 and d["intervals"][0][0] == d["vcr_kmh"]
    assert isinstance(d["frequency_hz"], float) and d["mode"] and "flags" in d


def test_critical_text_names_assumed_values(capsys):
    code, out, _ = run(critical.main, ["--dof", "14", "--set", "Kpx=1.2e6"], capsys)
    assert code == 0
    assert "critical speed" in out and "assumed values (not in the paper): Icy, hc" in out


def test_critical_reports_stability_over_the_range(capsys):
    code, out, _ = run(critical.main, ["--dof", "6", "--speed-range", "10:150"], capsys)
    assert code == 0 and "no instability up to 150.00 km/h" in out


def test_scan_table_and_plot(tmp_path, capsys):
    png = tmp_path / "fig4.png"
    code, out, _ = run(scan.main, ["--dof", "6,20", "--speed-range", "100:400", "--step", "50",
                                   "--plot", str(png)], capsys)
    assert code == 0 and png.stat().st_size > 1000
    assert "# 6-DOF nonlinear" in out and "# 20-DOF nonlinear" in out
    assert out.count("\n") > 14


def test_scan_json_records_the_case(capsys):
    """Like every command's JSON, the scan's names the parameters it ran with and the
    friction preset they started from, beside each model's speeds."""
    code, out, _ = run(scan.main, ["--dof", "6", "--creep", "linear", "--friction", "wet",
                                   "--set", "Kpx=1.1e6", "--speed-range", "300:310",
                                   "--step", "10", "--json"], capsys)
    assert code == 0
    doc = json.loads(out)
    assert doc["params"]["friction"] == "wet" and doc["params"]["Kpx"] == 1.1e6
    assert doc["params"]["mu"] == Parameters(friction="wet").values["mu"]
    assert (doc["equations"], doc["contact"]) == ("paper", "tread")
    assert isinstance(doc["assumed"], list)
    assert [r["speed_kmh"] for r in doc["models"]["6-DOF linear"]] == [300.0, 310.0]


def test_api_example():
    r = railhunt.critical_speed(dof=20, creep="nonlinear", params={"Kpx": 1.2e6})
    assert r.vcr_kmh is not None and r.params.values["Kpx"] == 1.2e6
    assert r.as_dict()["vcr_kmh"] == round(r.vcr_kmh, 2)


def test_parameter_precedence(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[parameters]\nKpx = 1.0e6\nR = 4000\n")
    p = build("tangent", f, ["Kpx=2e6"])
    assert p.values["Kpx"] == 2e6 and p.values["R"] == 4000 and p.values["phise"] == 0.0
    assert math.isinf(Parameters(track="tangent").values["R"]) and Parameters().kappa == 1 / 6250
    assert "Icy" in Parameters().assumed() and "Icy" not in Parameters({"Icy": 1e5}).assumed()


BAD_CRITICAL = {
    "unknown parameter": (["--set", "Kxx=1"], "unknown parameter 'Kxx'"),
    "kappa is set as R": (["--set", "kappa=0.001"], "set the curve radius R"),
    "non-numeric": (["--set", "Kpx=stiff"], "Kpx: expected a number"),
    "not NAME=VALUE": (["--set", "Kpx"], "expected NAME=VALUE"),
    "NaN": (["--set", "Ksy=nan"], "NaN"),
    "infinite": (["--set", "Ksy=inf"], "must be finite"),
    "zero mass": (["--set", "mw=0"], "mw (wheelset mass) must be positive"),
    "negative mass": (["--set", "mc=-1"], "mc (car body mass) must be positive"),
    "zero inertia": (["--set", "Iwz=0"], "must be positive"),
    "zero radius": (["--set", "r0=0"], "r0 (nominal rolling radius) must be positive"),
    "negative half gauge": (["--set", "a=-0.7"], "a (half gauge) must be positive"),
    "zero conicity": (["--set", "lam=0"], "lam (wheel conicity) must be positive"),
    "zero friction": (["--set", "mu=0"], "mu (friction coefficient) must be positive"),
    "zero axle load": (["--set", "W=0"], "W (axle load) must be positive"),
    "negative stiffness": (["--set", "Kpy=-5"], "must not be negative"),
    "zero curve radius": (["--set", "R=0"], "radius of 0"),
    "decreasing range": (["--speed-range", "700:10"], "must be increasing"),
    "zero speed": (["--speed-range", "0:300"], "speeds must be >= 1 km/h"),
    "negative speed": (["--speed-range", "-5:100"], "speeds must be >= 1 km/h"),
    "negative speed with =": (["--speed-range=-5:100"], "speeds must be >= 1 km/h"),
    "beyond any railway": (["--speed-range", "10:1e6"], "speeds must be <= 1500 km/h"),
    "infinite top": (["--speed-range", "10:inf"], "speeds must be <= 1500 km/h"),
    "malformed range": (["--speed-range", "fast"], "expected LO:HI"),
    "non-numeric range": (["--speed-range", "10:fast"], "expected a number"),
    "missing file": (["--params", "/nonexistent/p.toml"], "does not exist"),
    "unknown dof": (["--dof", "7"], "invalid choice"),
    "unknown creep": (["--creep", "cubic"], "invalid choice"),
}


@pytest.mark.parametrize("case", BAD_CRITICAL, ids=list(BAD_CRITICAL))
def test_bad_input_to_critical(case, capsys):
    argv, message = BAD_CRITICAL[case]
    code, out, err = run(critical.main, argv, capsys)
    assert code == 2 and message in err and out == ""
    assert err.count("\n") == 1


def test_the_top_speed_bound_is_where_the_march_still_finishes(capsys):
    """The highest speed a range may reach is analysed like any other: the march of
    the 6-DOF curve to it ends with its result (no march running out of steps)."""
    from railhunt.model.inputs import MAX_SPEED_KMH
    code, out, err = run(critical.main, ["--dof", "6", "--creep", "linear",
                                         "--speed-range", f"10:{MAX_SPEED_KMH:g}"], capsys)
    assert code == 0 and err == "" and "critical speed" in out


@pytest.mark.parametrize("argv", [["--speed", "-5", "--duration", "1"],
                                  ["--ramp", "-5:100:1"], ["--ramp", "100:-5:1"],
                                  ["--speed", "2000", "--duration", "1"]])
def test_simulate_says_the_speed_bounds(argv, capsys, tmp_path):
    import railhunt.simulate as simulate_command
    code, out, err = run(simulate_command.main, ["--dof", "6", *argv, "--out",
                                                 str(tmp_path / "o")], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "speeds must be >= 1 km/h" in err or "speeds must be <= 1500 km/h" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("text,message", [
    ("Kpx = [", "not valid TOML"),
    ("Kpz = 'stiff'", "Kpz: expected a number"),
    ("Kzz = 1.0", "unknown parameter 'Kzz'"),
    ("[suspension]\nKpx = 1.0", "unexpected table"),
])
def test_bad_parameter_files(tmp_path, capsys, text, message):
    f = tmp_path / "p.toml"
    f.write_text(text)
    code, _, err = run(critical.main, ["--params", str(f)], capsys)
    assert code == 2 and message in err


BAD_SWEEP = {
    "empty range": (["--vary", "Kpx=1e5:1e6:0"], "the range is empty"),
    "malformed range": (["--vary", "Kpx=1e5:1e6"], "START:STOP:NUM"),
    "no value": (["--vary", "Kpx="], "expected NAME=START:STOP:NUM"),
    "fractional count": (["--vary", "Kpx=1e5:1e6:2.5"], "whole number"),
    "unknown name": (["--vary", "Kxx=1:2:3"], "unknown parameter 'Kxx'"),
    "non-numeric list": (["--vary", "Kpx=a,b"], "Kpx: expected a number"),
    "non-physical value": (["--vary", "mw=-1,1000"], "must be positive"),
    "log of negative": (["--vary", "Kpx=-1:1e6:3", "--log"], "--log needs positive"),
    "same parameter twice": (["--vary", "Kpx=1e5,2e5", "--vary", "Kpx=3e5,4e5"], "must differ"),
    "three axes": (["--vary", "Kpx=1e5,2e5", "--vary", "Kpy=1e5,2e5", "--vary", "Csx=1,2"],
                   "once or twice"),
    "unknown dof": (["--vary", "Kpx=1e5,2e5", "--dof", "6,8"], "unknown --dof '8'"),
    "unknown creep": (["--vary", "Kpx=1e5,2e5", "--creep", "cubic"], "unknown --creep"),
    "bad jobs": (["--vary", "Kpx=1e5,2e5", "--jobs", "0"], "--jobs must be at least 1"),
    "resume nothing": (["--vary", "Kpx=1e5,2e5", "--resume"], "no sweep to resume"),
}


@pytest.mark.parametrize("case", BAD_SWEEP, ids=list(BAD_SWEEP))
def test_bad_input_to_sweep_writes_nothing(case, tmp_path, capsys):
    argv, message = BAD_SWEEP[case]
    out_dir = tmp_path / "out"
    code, _, err = run(sweep.main, argv + ["--out", str(out_dir), "--quiet"], capsys)
    assert code == 2 and message in err
    assert not out_dir.exists()


def test_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, _, err = run(sweep.main, ["--vary", "Kpx=1e5,2e5", "--out", str(blocker / "x"),
                                    "--quiet"], capsys)
    assert code == 2 and "cannot be written" in err
    code, _, err = run(scan.main, ["--plot", str(blocker / "x" / "f.png")], capsys)
    assert code == 2 and "cannot be written" in err


def test_parameter_errors_are_value_errors():
    with pytest.raises(ParameterError):
        Parameters({"Kpx": float("nan")})


def test_consistent_equations_are_selectable(capsys):
    code, out, _ = run(critical.main, ["--dof", "20", "--equations", "consistent", "--json"],
                       capsys)
    assert code == 0
    d = json.loads(out)
    assert d["equations"] == "consistent"
    paper = railhunt.critical_speed(dof=20, creep="nonlinear")
    assert abs(d["vcr_kmh"] - paper.vcr_kmh) > 1.0  # the corrected suspension matters
    code, _, err = run(critical.main, ["--equations", "printed"], capsys)
    assert code == 2 and "invalid choice" in err


def test_a_march_that_runs_out_of_steps_is_one_error_line(monkeypatch, capsys):
    from railhunt.linear import march
    monkeypatch.setattr(march, "MAX_RECORDS", 8)  # the record arrays the march fills
    code, out, err = run(critical.main, ["--dof", "6", "--creep", "linear"], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("error: the speed march from 10 to 700 km/h did not finish")


class _SwallowsTheInterrupt:
    """Raises SIGTERM in its finalizer: the handler's KeyboardInterrupt is unraisable
    there (as in a ctypes callback or a finalizer numba runs), so it is swallowed."""

    def __del__(self):
        import signal
        signal.raise_signal(signal.SIGTERM)


def test_a_swallowed_sigterm_still_ends_the_command_as_interrupted(capsys):
    import argparse

    from railhunt import cli
    ran = []

    def body(args):
        _SwallowsTheInterrupt()  # dropped at once: the signal arrives in __del__
        ran.append(True)  # the body went on: the interruption was swallowed
        return 0

    assert cli.run(body, argparse.ArgumentParser(), []) == 143
    assert ran == [True]
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == "interrupted" and "Traceback" not in err


def _named_as(module_file: str, source: str, namespace: dict) -> dict:
    """``source`` compiled as if it were the file ``module_file`` (no file is written)."""
    exec(compile(source, module_file, "exec"), namespace)
    return namespace


@pytest.mark.parametrize("signals", [1, 2])
def test_a_signal_in_llvm_code_is_raised_once_that_code_has_returned(signals):
    """A signal that arrives in llvmlite's code (a ctypes callback from LLVM while numba
    loads a cached kernel) is raised at the next step of the first frame above it: that
    code finishes its steps, the caller goes no further, and tracing is off again; a
    second signal meanwhile (Ctrl-C twice) goes with the first."""
    import os
    import signal

    import llvmlite

    from railhunt.studies import running
    if sys.gettrace() is not None:
        pytest.skip("a tracer (debugger, coverage) is on: the signal is raised at once")
    where = os.path.join(os.path.dirname(llvmlite.__file__), "binding", "_callback.py")
    code = _named_as(where, "def callback(steps, signals):\n"
                            "    for i in range(signals):\n"
                            "        signal.raise_signal(signal.SIGTERM)\n"
                            "        steps.append(f'after signal {i}')\n", {"signal": signal})
    steps = []
    with pytest.raises(running.Interrupted) as caught, running.interruptible(signal.SIGTERM):
        code["callback"](steps, signals)
        steps.append("the caller went on")
    assert steps == [f"after signal {i}" for i in range(signals)]
    assert caught.value.signum == signal.SIGTERM and sys.gettrace() is None


def test_a_signal_in_numbas_callback_from_llvm_code_waits_for_that_code():
    """llvmlite calls back into numba between its own steps (the LLVM lock's callbacks,
    numba's events): a signal that arrives there is raised once llvmlite's code, the
    outermost of it on the stack, has returned."""
    import os
    import signal

    import llvmlite
    import numba.core.event

    from railhunt.studies import running
    if sys.gettrace() is not None:
        pytest.skip("a tracer (debugger, coverage) is on: the signal is raised at once")
    event = _named_as(numba.core.event.__file__, "def end_event(steps):\n"
                      "    signal.raise_signal(signal.SIGTERM)\n"
                      "    steps.append('the event ended')\n", {"signal": signal})
    where = os.path.join(os.path.dirname(llvmlite.__file__), "binding", "_ffi_call.py")
    llvm = _named_as(where, "def call(steps):\n"
                            "    end_event(steps)\n"
                            "    steps.append('the object detached')\n",
                     {"end_event": event["end_event"]})
    steps = []
    with pytest.raises(running.Interrupted), running.interruptible(signal.SIGTERM):
        llvm["call"](steps)
        steps.append("the caller went on")
    assert steps == ["the event ended", "the object detached"] and sys.gettrace() is None


def test_a_swallowed_sigterm_publishes_nothing(tmp_path):
    import signal

    from railhunt.studies import journal, running
    with pytest.raises(running.Interrupted), running.interruptible(signal.SIGTERM):
        _SwallowsTheInterrupt()
        journal.publish(tmp_path, [("a.json", "{}\n")])
    assert list(tmp_path.iterdir()) == []
