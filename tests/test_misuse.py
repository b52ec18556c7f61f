"""Misuse of the commands and the Python API: each test checks that one misuse is refused
or handled as the user would expect."""

from __future__ import annotations

import csv
import dataclasses
import sys
import warnings

import numpy as np
import pytest
from numba import njit

from railhunt import cli, critical, figures, scan, sweep
from railhunt.linear import search
from railhunt.linear.analysis import (
    EquilibriumError,
    NonFiniteError,
    Workspace,
    equilibrium,
    rightmost,
    stability_at,
)
from railhunt.model import kernels
from railhunt.model.params import (
    KMH,
    CantWarning,
    ParameterError,
    Parameters,
    build,
    load_toml,
)


def run(main, argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


# --- scan is linear in the number of speeds, and Ctrl-C keeps what is done -----------

class _FakeEquilibrium:
    flags = ()

    def __init__(self, v):
        self.x = np.array([v])


def _tracer_with(monkeypatch, speeds):
    monkeypatch.setattr(search, "equilibrium", lambda ws, p, x0: _FakeEquilibrium(p[-1] / KMH))
    tr = search._Tracer(None, Parameters())
    for v in speeds:
        tr.solve(float(v))
    return tr


def _lines_run(fn, *args) -> int:
    """Python lines executed by ``fn(*args)`` (a count of work, not a time)."""
    count = 0

    def trace(frame, event, arg):
        nonlocal count
        if event == "line":
            count += 1
        return trace

    sys.settrace(trace)
    try:
        fn(*args)
    finally:
        sys.settrace(None)
    return count


def test_nearest_solved_speed_costs_the_same_for_100_or_10000_speeds(monkeypatch):
    rng = np.random.default_rng(8)
    small = _tracer_with(monkeypatch, rng.uniform(10, 700, 100))
    large = _tracer_with(monkeypatch, rng.uniform(10, 700, 10_000))
    work_small = _lines_run(small.nearest, 355.5)
    work_large = _lines_run(large.nearest, 355.5)
    assert work_large <= 2 * work_small + 10, (work_small, work_large)


def test_nearest_solved_speed_is_the_same_as_a_search_of_all(monkeypatch):
    """Ties (two speeds equally near, or a speed solved twice) go to the first solved."""
    rng = np.random.default_rng(9)
    speeds = list(rng.choice(np.arange(10.0, 60.0, 2.5), 60))  # many repeats and ties
    order = []
    tr = _tracer_with(monkeypatch, [])
    for k, v in enumerate(speeds):
        eq = _FakeEquilibrium(k)  # x records the order it was solved in
        tr.remember(v, eq)
        order.append((v, eq))
    for q in list(np.arange(5.0, 65.0, 1.25)) + [11.25, 12.5]:
        expected = min(order, key=lambda item: abs(item[0] - q))[1].x
        assert tr.nearest(q) is expected, q


def _interrupt_stability_after(monkeypatch, n):
    real = search._Tracer.stability
    calls = {"n": 0}

    def stability(self, v):
        calls["n"] += 1
        if calls["n"] > n:
            raise KeyboardInterrupt
        return real(self, v)

    monkeypatch.setattr(search._Tracer, "stability", stability)


def test_ctrl_c_during_scan_prints_what_was_computed(monkeypatch, capsys):
    _interrupt_stability_after(monkeypatch, 4)
    code, out, err = run(scan.main, ["--dof", "6,20", "--creep", "linear",
                                     "--speed-range", "100:400", "--step", "50"], capsys)
    assert code == 130 and "interrupted: 4 of 14 speeds computed" in err
    assert "# 6-DOF linear" in out and "# 20-DOF" not in out
    assert [line.split()[0] for line in out.splitlines()[2:]] == ["100.00", "150.00", "200.00",
                                                                  "250.00"]


# --- the plot's file name is checked before anything is computed ---------------------

def _no_computing(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("computed before the plot path was checked")
    monkeypatch.setattr(search._Tracer, "stability", refuse)


@pytest.mark.parametrize("name,message", [("x.txt", "cannot write '.txt' figures"),
                                          ("fig.tmp", "cannot write '.tmp' figures"),
                                          ("DIR", "is a folder")])
def test_bad_plot_path_is_refused_before_computing(name, message, tmp_path, monkeypatch,
                                                   capsys):
    (tmp_path / "DIR").mkdir()
    _no_computing(monkeypatch)
    code, out, err = run(scan.main, ["--plot", str(tmp_path / name)], capsys)
    assert code == 2 and message in err and err.count("\n") == 1 and out == ""


def test_plot_without_extension_is_png(tmp_path, capsys):
    code, _, err = run(scan.main, ["--dof", "6", "--creep", "linear", "--speed-range",
                                   "100:300", "--step", "100", "--plot", str(tmp_path / "fig4")],
                       capsys)
    assert code == 0 and "writing PNG" in err
    assert (tmp_path / "fig4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_check_plot_path_is_shared(tmp_path):
    assert cli.check_plot_path(tmp_path / "a.PDF") == tmp_path / "a.PDF"
    assert cli.check_plot_path(tmp_path / "b") == tmp_path / "b.png"
    with pytest.raises(ParameterError, match="--out-plot .*cannot be written"):
        cli.check_plot_path(tmp_path / "missing" / "c.png", label="--out-plot")


# --- non-finite kernel output is a failed point with a reason -----------------------

def test_overflowing_jacobian_is_a_failed_point(capsys):
    # f12 = 1e308: the residual stays finite at the start, its Jacobian does not
    code, out, err = run(critical.main, ["--set", "f12=1e308"], capsys)
    assert code == 2 and out == ""
    assert err.startswith("error: the model's Jacobian is not finite") and err.count("\n") == 1
    with pytest.raises(NonFiniteError):
        critical.critical_speed(params={"f12": 1e308})


def test_eigenvalues_are_not_taken_of_a_non_finite_jacobian():
    """The equilibrium block is finite (Newton converges) but the full Jacobian is not."""
    k = kernels.load(20, "nonlinear")
    n = k.n_coords
    generated = k.jacobian

    @njit  # compiled, as the equilibrium solver takes kernels (by address)
    def jacobian(x, p, out):  # finite in the coordinates' block, not in the rates'
        generated(x, p, out)
        out[n:, n:] = np.inf

    ws = Workspace(dataclasses.replace(k, jacobian=jacobian))
    p = Parameters({}).vector(10 * KMH)
    eq = equilibrium(ws, p)
    with pytest.raises(NonFiniteError, match="Jacobian at the equilibrium"):
        rightmost(ws, eq, p)
    with pytest.raises(NonFiniteError, match="Jacobian at the equilibrium"):
        stability_at(ws, eq, p)
    assert isinstance(NonFiniteError(10.0, "residual"), EquilibriumError)


def test_sweep_records_an_overflow_as_failed_and_goes_on(tmp_path):
    assert sweep.main(["--vary", "f11=2.212e6,1e308", "--dof", "20", "--quiet",
                       "--out", str(tmp_path)]) == 0
    with open(tmp_path / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["status"] == "unstable" and rows[0]["vcr_kmh"] == "353.03"
    assert rows[1]["status"] == "failed" and "not finite" in rows[1]["message"]


# --- the Python API checks its arguments, in its own terms -------------------------

@pytest.mark.parametrize("kwargs,message", [
    ({"dof": "20"}, "dof must be one of 6, 14, 20, 21, got '20'"),
    ({"dof": 20.5}, "dof must be one of 6, 14, 20, 21, got 20.5"),
    ({"dof": True}, "dof must be one of"),
    ({"creep": "cubic"}, "creep must be one of 'linear', 'nonlinear', 'polach', got 'cubic'"),
    ({"equations": None}, "equations must be one of 'paper', 'consistent', got None"),
    ({"params": "Kpx=1e6"}, "params must be a Parameters, a dict of overrides"),
    ({"params": 5}, "params must be a Parameters, a dict of overrides"),
    ({"params": {"Kpx": "1e6"}}, "Kpx: expected a number, got '1e6'"),
    ({"speed_range": 5}, "speed_range must be two speeds"),
    ({"speed_range": "10:700"}, "speed_range must be two speeds"),
    ({"speed_range": (700, 10)}, "speed_range 700:10 km/h must be increasing"),
    ({"speed_range": (1e-7, 700)}, "speed_range 1e-07:700 km/h: speeds must be >= 1 km/h"),
    ({"track": "straight"}, "track must be one of 'tangent', 'curved'"),
    ({"params": Parameters(), "track": "tangent"}, "track 'tangent' conflicts with params"),
])
def test_api_arguments_are_checked(kwargs, message):
    with pytest.raises(ParameterError) as info:
        critical.critical_speed(**kwargs)
    assert message in str(info.value) and "--" not in str(info.value)


def test_api_accepts_integral_floats_none_and_a_consistent_track():
    ref = critical.critical_speed(6, "linear", track="tangent")
    assert critical.critical_speed(6.0, "linear", track="tangent").vcr_kmh == ref.vcr_kmh
    assert critical.critical_speed(np.int64(6), "linear", Parameters(track="tangent"),
                                   track="tangent", speed_range=None).vcr_kmh == ref.vcr_kmh


@pytest.mark.parametrize("speeds,message", [([0.0], "got 0"), ([-100], "got -100"),
                                            ([100, float("nan")], "got nan"),
                                            (["100"], "speeds must be speeds in km/h"),
                                            (100, "speeds must be a sequence")])
def test_scan_speeds_are_checked(speeds, message):
    with pytest.raises(ParameterError, match=message):
        critical.scan(6, "linear", speeds=speeds)


def test_kernels_loader_does_not_name_flags():
    with pytest.raises(ValueError) as info:
        kernels.load(7, "linear")
    assert "--" not in str(info.value) and "unknown dof 7" in str(info.value)


def test_command_line_names_its_flag_for_an_api_error(capsys):
    code, _, err = run(critical.main, ["--speed-range", "1e-7:700"], capsys)
    assert code == 2 and err.startswith("error: --speed-range 1e-07:700 km/h: speeds must be >= 1 km/h")


# --- statuses say what the model can and cannot tell -------------------------------

#: with mu = 0.001 a wheelset is beyond the flange clearance up to about 258 km/h; the
#: equilibrium's lateral displacement changes sign near 264 km/h and is inside the
#: clearance between about 258 and 268 km/h, so over the whole range the status depends
#: on whether the march lands there (the compiled march does, at 268.46 km/h)
OUTSIDE_RANGE = (10.0, 250.0)


def test_flange_contact_throughout_is_outside_the_model():
    r = critical.critical_speed(20, "nonlinear", {"mu": 0.001}, speed_range=OUTSIDE_RANGE)
    assert r.status == "outside-model" and r.flags_throughout == ("flange", "saturated")
    assert r.kind == "divergence" and r.intervals[0].kind == "divergence"
    d = r.as_dict()
    assert d["status"] == "outside-model" and d["kind"] == "divergence"
    assert d["interval_details"][0]["kind"] == "divergence"
    assert "outside the model" in r.summary() and "a divergence (a real eigenvalue" in r.summary()


def test_stable_at_an_invalid_equilibrium_is_not_plain_stable():
    r = critical.critical_speed(6, "nonlinear", {"phise": 1.5})
    assert r.vcr_kmh is None and r.status == "outside-model"
    assert r.first_flagged_kmh == {"flange": 10.0, "saturated": 10.0}


def test_every_sweep_row_carries_its_flags_kinds_and_status():
    point = sweep.Point(20, "nonlinear", (0.2,))
    row = sweep.compute_point(point, ("mu",), {}, "curved", (10.0, 700.0))
    assert set(sweep.RESULT_COLUMNS) <= set(row)
    assert row["status"] == "unstable" and row["kind"] == "hunting"
    # each flag's first speed refined to 0.005 km/h along the branch (Brent on its measure)
    assert row["first_flagged_kmh"] == "flange@413.2+saturated@424.03"
    bad = sweep.compute_point(sweep.Point(20, "nonlinear", (0.001,)), ("mu",), {}, "curved",
                              OUTSIDE_RANGE)
    assert bad["status"] == "outside-model" and bad["kind"] == "divergence"
    assert bad["first_flagged_kmh"] == "flange@10.0+saturated@10.0"
    assert "outside the model" in bad["message"]


def test_hunting_and_divergence_are_told_apart():
    iv = dict(start_kmh=10.0, end_kmh=None, mode=("y_c",), mode_body="car body", flags=())
    assert search.Interval(frequency_hz=0.0, **iv).kind == "divergence"
    assert search.Interval(frequency_hz=0.6, **iv).kind == "hunting"


# --- the end of the equilibrium branch: what was seen, and a cause only if shown ----

def _fold_line(r):
    return next(line for line in r.summary().splitlines() if "ends in a fold" in line)


def test_fold_without_saturated_creep_names_no_cause():
    """Kpx = 1e12: the branch ends in a true fold (the equilibrium block's smallest
    singular value falls to zero) at 424.73 km/h, with beta 2.81 there."""
    r = critical.critical_speed(20, "nonlinear", {"Kpx": 1e12})
    assert r.equilibrium_lost_kmh == pytest.approx(424.73, abs=0.05)
    assert r.equilibrium_lost_beta < 3.0 and r.loss_cause is None
    assert "saturat" not in _fold_line(r)
    assert r.as_dict()["equilibrium_lost_cause"] is None


def test_linear_creep_has_no_fold():
    """With linear creep the residual is affine in the state (its Jacobian is constant),
    so the equilibrium never ends; a fixed residual tolerance would report a fold at
    80039 km/h "where creep saturates" once round-off outgrew it (speeds the search no
    longer takes: the solver is checked there directly)."""
    from railhunt.model.inputs import MAX_SPEED_KMH
    r = critical.critical_speed(20, "linear", speed_range=(1, MAX_SPEED_KMH))
    assert r.equilibrium_lost_kmh is None and r.loss_cause is None
    assert "fold" not in r.summary()
    ws = Workspace(kernels.load(20, "linear"))
    for v in (80039.0, 100000.0):
        equilibrium(ws, Parameters().vector(v * KMH))  # converges: no fold there either


def test_fold_with_saturated_creep_says_so():
    r = critical.critical_speed(20, "nonlinear")
    assert r.equilibrium_lost_beta >= 3.0 and r.loss_cause == "saturated creep"
    assert "creep is saturated at the last equilibrium" in _fold_line(r)


# --- extreme finite values --------------------------------------------------------

def test_very_stiff_design_converges_with_a_tolerance_that_scales():
    r = critical.critical_speed(20, "nonlinear", {"Kpx": 1e12})
    assert r.status == "unstable" and r.vcr_kmh > 10.0
    ws = Workspace(kernels.load(20, "nonlinear"))
    p = Parameters({"Kpx": 1e12}).vector(100 * KMH)
    eq = equilibrium(ws, p)
    n = ws.k.n_coords
    ws.k.residual(eq.x, p, ws.f)
    ws.k.jacobian(eq.x, p, ws.J)
    terms = (np.abs(ws.J[n:, :n]) @ np.abs(eq.x[:n])).max()
    assert np.abs(ws.f[n:]).max() <= 1e-13 * terms  # small beside the terms balanced


# --- a negative R alone puts the cant on the outside --------------------------------

def test_opposite_signs_of_r_and_phise_warn():
    with pytest.warns(CantWarning, match="opposite signs"):
        Parameters({"R": -6250.0})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Parameters({"R": -6250.0, "phise": -0.0873})
        Parameters({"R": float("inf")})


def test_command_line_warns_once_in_one_line(tmp_path, capsys):
    code, _, err = run(sweep.main, ["--vary", "R=-6250,-4000", "--dof", "6", "--creep",
                                    "linear", "--quiet", "--out", str(tmp_path)], capsys)
    assert code == 0
    lines = [line for line in err.splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith("warning: R = -6250 m and phise = 0.0873 rad")


# --- one-line argparse errors, TOML, repeated flags --------------------------------

@pytest.mark.parametrize("main,argv", [
    (critical.main, ["--dof", "7"]), (critical.main, ["--bogus"]),
    (scan.main, ["--creep", "cubic"]), (sweep.main, ["--jobs", "two"]),
    (figures.main, ["--jobs", "two"]),
])
def test_argparse_errors_are_one_line(main, argv, capsys):
    code, out, err = run(main, argv, capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("error: ")


def test_help_still_works(capsys):
    code, out, _ = run(critical.main, ["--help"], capsys)
    assert code == 0 and "usage:" in out and "--speed-range" in out


@pytest.mark.parametrize("main,argv,flag", [
    (critical.main, ["--dof", "6", "--dof", "20"], "--dof"),
    (critical.main, ["--creep", "linear", "--creep", "nonlinear"], "--creep"),
    (critical.main, ["--speed-range", "10:100", "--speed-range", "10:200"], "--speed-range"),
    (scan.main, ["--step", "5", "--step", "10"], "--step"),
    (sweep.main, ["--vary", "Kpx=1e5,2e5", "--out", "a", "--out", "b"], "--out"),
])
def test_repeated_single_valued_flags_are_refused(main, argv, flag, capsys):
    code, _, err = run(main, argv, capsys)
    assert code == 2 and f"argument {flag}" in err and "given twice" in err
    assert err.count("\n") == 1


def test_repeated_params_file_is_refused(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("Kpx = 1e6\n")
    code, _, err = run(critical.main, ["--params", str(f), "--params", str(f)], capsys)
    assert code == 2 and "argument --params: given twice" in err


#: every command that takes --set, with the rest of a valid command line
SET_COMMANDS = {
    "critical": ["--dof", "6"], "scan": ["--dof", "6"], "sensitivity": ["--dof", "6"],
    "modes": ["--dof", "6"],
    "sweep": ["--vary", "Kpx=4e5,8e5", "--dof", "6", "--quiet", "--out", "out"],
    "sample": ["--n", "2", "--dist", "Kpx=uniform:4e5:8e5", "--dof", "6", "--quiet",
               "--out", "out"],
    "simulate": ["--speed", "100", "--duration", "1", "--dof", "6", "--out", "out"],
    "bifurcation": ["--dof", "6", "--out", "out"],
}


@pytest.mark.parametrize("command", SET_COMMANDS, ids=list(SET_COMMANDS))
def test_one_parameter_set_twice_is_refused(command, tmp_path, monkeypatch, capsys):
    import importlib
    module = importlib.import_module("railhunt." + command)
    monkeypatch.chdir(tmp_path)
    argv = SET_COMMANDS[command] + ["--set", "Csx=1e4", "--set", "Ksx=6e4", "--set", "Csx=2e4"]
    code, out, err = run(module.main, argv, capsys)
    assert code == 2 and out == ""
    assert err == "error: --set Csx is given twice (Csx=1e4, then Csx=2e4): give it once\n"
    assert list(tmp_path.iterdir()) == []  # refused before anything is written


def test_toml_refuses_a_quoted_number(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('Kpx = "1.2e6"\n')
    with pytest.raises(ParameterError, match=r"Kpx: expected a number, got '1.2e6' \(write"):
        load_toml(f)


def test_toml_top_level_keys_and_parameters_table_merge(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("Kpx = 1.2e6\n[parameters]\nCsx = 6.0e4\nR = 4000\n")
    assert load_toml(f) == {"Kpx": 1.2e6, "Csx": 6e4, "R": 4000.0}
    assert build("curved", f, ["R=5000"]).values["R"] == 5000.0
    f.write_text("Kpx = 1.2e6\n[parameters]\nKpx = 1.3e6\n")
    with pytest.raises(ParameterError, match="Kpx given both at the top level and in"):
        load_toml(f)



def test_sweep_table_says_the_contact(tmp_path, capsys):
    """The text table names flange contact (its Vcr are of another model than tread's)."""
    argv = ["--vary", "Kpx=5e5", "--dof", "6", "--creep", "linear", "--quiet"]
    assert sweep.main(argv + ["--contact", "flange", "--out", str(tmp_path / "f")]) == 0
    assert capsys.readouterr().out.splitlines()[0] == "(flange contact)"
    assert sweep.main(argv + ["--out", str(tmp_path / "t")]) == 0
    assert "contact" not in capsys.readouterr().out.splitlines()[0]


def test_sweep_table_does_not_show_an_outside_model_vcr(tmp_path, capsys):
    assert sweep.main(["--vary", "mu=0.001,0.2", "--dof", "20", "--quiet",
                       "--speed-range", "10:250", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("0.001"))
    assert "outside-model" in line
