"""The wheel-rail setup as canonical parameters: the table, --set and --params, the
contact command built from them (its mm options as shortcuts), and the vehicle
commands, whose idealised contact does not use them (warned about, refused when varied).
"""

from __future__ import annotations

import json
import math

import pytest

from railhunt import contact, critical, sample, sweep
from railhunt import params as paramtable
from railhunt.model import params as P
from railhunt.wheelrail import track

SETUP_DEFAULTS = {"gauge": 1.435, "gauge_depth": 0.014, "rail_incl": 0.025, "flange_back": 1.360}
TANGENT_6 = ["--dof", "6", "--creep", "linear", "--track", "tangent"]


def _run(main, argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


# --- the table ----------------------------------------------------------------------------

def test_the_table_has_the_setup_with_units_defaults_and_sources():
    t = P.table()
    assert P.SETUP == tuple(SETUP_DEFAULTS)
    for name, default in SETUP_DEFAULTS.items():
        info = t[name]
        assert info.default == default and not info.assumed and info.meaning
        assert info.unit == ("-" if name == "rail_incl" else "m")
    assert "EN 13848-1" in t["gauge"].source and "EN 13848-1" in t["gauge_depth"].source
    assert "EN 13260" in t["flange_back"].source and "1:40" in t["rail_incl"].source
    # the contact command's mm defaults are the same values
    assert (track.DEFAULT_GAUGE_MM, track.DEFAULT_GAUGE_DEPTH_MM, track.DEFAULT_FLANGE_BACK_MM,
            track.DEFAULT_INCLINATION) == (1435.0, 14.0, 1360.0, 0.025)
    rows = {r["name"]: r for r in paramtable.rows()}
    assert set(SETUP_DEFAULTS) <= set(rows)
    md = paramtable.markdown(paramtable.rows())
    assert "| `gauge` |" in md and "| `rail_incl` |" in md and "## The wheel-rail setup" in md


def test_the_kernel_vector_is_unchanged_by_the_setup():
    base, other = P.Parameters(), P.Parameters({"gauge": 1.437, "rail_incl": 0.05})
    assert other.values["gauge"] == 1.437 and other.as_dict()["rail_incl"] == 0.05
    assert (base.vector(30.0) == other.vector(30.0)).all()
    assert len(base.vector(30.0)) == len(P.kernels.load(6, "linear").param_names)


@pytest.mark.parametrize("text, words", [
    ("gauge=0", "gauge (track gauge"), ("gauge=-1.4", "must be positive"),
    ("gauge_depth=0", "gauge_depth"), ("flange_back=-1", "flange_back"),
    ("rail_incl=0.3", "rail_incl"), ("rail_incl=-0.25", "between -0.2 and 0.2"),
    ("gauge=inf", "gauge: must be finite"), ("gauge=one", "gauge: expected a number"),
])
def test_bad_values_are_refused_naming_the_parameter(text, words):
    with pytest.raises(P.ParameterError) as exc:
        P.parse_assignment(text)
    assert words in str(exc.value)


def test_an_outward_inclination_within_the_limits_is_taken():
    assert P.parse_assignment("rail_incl=-0.05") == ("rail_incl", -0.05)
    assert P.parse_assignment("rail_incl=0") == ("rail_incl", 0.0)


def test_a_wheelset_that_does_not_fit_is_refused():
    with pytest.raises(P.ParameterError, match="flange_back .* must be less than gauge"):
        P.Parameters({"flange_back": 1.44})


def test_toml_gives_them_as_any_parameter(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("gauge = 1.437\n[parameters]\nrail_incl = 0.05\n")
    p = P.build(params_file=f)
    assert (p.values["gauge"], p.values["rail_incl"]) == (1.437, 0.05)
    f.write_text('gauge = "1.437"\n')
    with pytest.raises(P.ParameterError, match="gauge: expected a number"):
        P.build(params_file=f)


# --- the contact command ------------------------------------------------------------------

def _contact(argv, tmp_path, capsys, name="c"):
    out = tmp_path / name
    code, stdout, err = _run(contact.main, [*argv, "--out", str(out)], capsys)
    assert code == 0, err
    return json.loads((out / contact.JSON_NAME).read_text()), stdout, err


def _same_geometry(a: dict, b: dict) -> None:
    assert a["tan_gamma_e_3mm"] == b["tan_gamma_e_3mm"]
    assert a["conicity"] == b["conicity"] and a["geometry"]["sha256"] == b["geometry"]["sha256"]
    assert a["setup"] == b["setup"] and a["parameters"] == b["parameters"]


def test_contact_defaults_record_the_setup_in_canonical_names(tmp_path, capsys):
    doc, _, err = _contact([], tmp_path, capsys)
    assert err == ""
    assert doc["parameters"] == {**SETUP_DEFAULTS, "r0": 0.43}
    assert f"{doc['tan_gamma_e_3mm']:.4f}" == "0.1770"
    assert doc["setup"]["gauge_mm"] == 1435.0 and doc["setup"]["radius_left_mm"] == 430.0


def test_contact_set_gauge_equals_the_gauge_option(tmp_path, capsys):
    by_set, _, _ = _contact(["--set", "gauge=1.437"], tmp_path, capsys, "s")
    by_flag, _, _ = _contact(["--gauge", "1437"], tmp_path, capsys, "f")
    _same_geometry(by_set, by_flag)
    assert by_set["parameters"]["gauge"] == 1.437 and by_set["setup"]["gauge_mm"] == 1437.0
    assert f"{by_set['tan_gamma_e_3mm']:.4f}" == "0.1444"


def test_contact_takes_a_parameter_file_and_r0(tmp_path, capsys):
    f = tmp_path / "setup.toml"
    f.write_text("rail_incl = 0.05\nr0 = 0.46\nflange_back = 1.358\n")
    by_file, stdout, _ = _contact(["--params", str(f)], tmp_path, capsys, "t")
    by_flags, _, _ = _contact(["--inclination", "1:20", "--radius", "460",
                               "--flange-back", "1358"], tmp_path, capsys, "o")
    _same_geometry(by_file, by_flags)
    assert "inclination 1:20" in stdout and "radius 460 mm" in stdout
    assert by_file["parameters"]["r0"] == 0.46


def test_contact_warns_once_of_vehicle_parameters(tmp_path, capsys):
    doc, _, err = _contact(["--set", "Kpx=1e6", "--set", "mw=1200"], tmp_path, capsys)
    assert err.count("\n") == 1 and err.startswith("warning: Kpx, mw: ")
    assert "uses only gauge, gauge_depth, rail_incl, flange_back, r0" in err
    assert "Kpx" not in doc["parameters"]


@pytest.mark.parametrize("argv, words", [
    (["--gauge", "1437", "--set", "gauge=1.437"], "--gauge 1437 and the parameter gauge"),
    (["--inclination", "1:20", "--set", "rail_incl=0.05"],
     "--inclination 1:20 and the parameter rail_incl"),
    (["--radius", "460", "--set", "r0=0.46"], "both give the nominal rolling radius"),
    (["--set", "gauge=0"], "gauge (track gauge"),
    (["--set", "rail_incl=0.5"], "rail_incl"),
    (["--set", "flange_back=1.44"], "flange_back (1.44 m) must be less than gauge"),
    (["--set", "gauge=1.437", "--set", "gauge=1.438"], "--set gauge is given twice"),
    (["--set", "gage=1.437"], "unknown parameter 'gage'"),
    (["--dr", "tests/data/en15302/dr_E1.txt", "--set", "gauge=1.437"],
     "gauge (--set or --params) applies to profiles"),
])
def test_contact_refuses_bad_or_doubled_setup(argv, words, tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = _run(contact.main, [*argv, "--out", str(out)], capsys)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, err
    assert words in err, err
    assert not out.exists()


def test_contact_file_and_flag_for_the_same_parameter_is_refused(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("flange_back = 1.358\n")
    code, _, err = _run(contact.main, ["--params", str(f), "--flange-back", "1358",
                                       "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "--flange-back 1358 and the parameter flange_back" in err


# --- the vehicle commands -----------------------------------------------------------------

def test_unused_setup_is_decided_in_one_place(monkeypatch):
    assert P.unused_by_vehicle(["gauge", "Kpx"], "tread") == ["gauge"]
    assert P.unused_by_vehicle(["rail_incl"], "flange") == ["rail_incl"]
    assert P.unused_by_vehicle(["gauge", "rail_incl"], "profile") == []  # profiles use them
    assert P.unused_by_vehicle(["lam", "Kr", "Kpx"], "profile") == ["lam", "Kr"]
    assert P.unused_text(["lam"], "profile") == (
        "lam is a parameter of the paper's conical contact; --contact profile takes the "
        "geometry from the profiles and does not depend on it")
    monkeypatch.setattr(P, "SETUP_CONTACTS", frozenset({"flange"}))
    assert P.unused_by_vehicle(["rail_incl"], "flange") == []
    assert P.unused_text(["gauge"], "tread") == (
        "gauge is a parameter of the wheel-rail profiles, used by python -m railhunt.contact "
        "and --contact profile; the vehicle's --contact tread|profile does not depend on it")


def test_sweep_vary_of_the_gauge_is_refused_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "sw"
    code, _, err = _run(sweep.main, ["--vary", "gauge=1.433,1.437", *TANGENT_6,
                                     "--out", str(out)], capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith("error: --vary gauge: gauge is a parameter of the wheel-rail "
                          "profiles, used by python -m railhunt.contact and --contact "
                          "profile; the vehicle's --contact tread|flange does not depend on it")
    assert not out.exists()


def test_sample_dist_of_the_inclination_is_refused_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "sa"
    code, _, err = _run(sample.main, ["--dist", "rail_incl=uniform:0.02:0.05", "--n", "2",
                                      *TANGENT_6, "--out", str(out)], capsys)
    assert code == 2 and err.startswith("error: --dist rail_incl: rail_incl is a parameter"), err
    assert not out.exists()


def test_a_vehicle_command_warns_once_and_gives_the_same_result(tmp_path, capsys):
    code, plain, err = _run(critical.main, [*TANGENT_6, "--json"], capsys)
    assert code == 0 and err == ""
    f = tmp_path / "p.toml"
    f.write_text("rail_incl = 0.05\n")
    code, with_setup, err = _run(critical.main, [*TANGENT_6, "--json", "--set", "gauge=1.437",
                                                 "--params", str(f)], capsys)
    assert code == 0
    assert err.count("\n") == 1 and err.startswith(
        "warning: rail_incl, gauge are parameters of the wheel-rail profiles"), err
    a, b = json.loads(plain), json.loads(with_setup)
    assert b["params"]["gauge"] == 1.437 and b["params"]["rail_incl"] == 0.05
    assert a["params"]["gauge"] == 1.435
    for d in (a, b):
        for key in ("params", "wall_s", "timing"):
            d.pop(key, None)
    assert a == b
    assert not math.isnan(b["vcr_kmh"])
