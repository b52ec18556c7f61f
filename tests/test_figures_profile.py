"""The figures with --contact profile on profiles other than S1002/60E1: the profile
options reach every point, the report names the geometry, and a report of another
geometry is not merged into."""

from __future__ import annotations

import copy
import json

import pytest

from railhunt import figures
from railhunt.figures import cases, report
from railhunt.model.params import ParameterError, Parameters
from railhunt.wheelrail.vehicle import ProfileContact

#: the 20-DOF figure with the fewest points in quick mode
FIGURE = "fig10"
SMOOTHER = ["--contact", "profile", "--smoothing", "1"]


def test_a_point_is_computed_on_the_profiles_given():
    """One point of the figure on a smoother table: the search's parameters carry that
    geometry (the critical speed moves with it)."""
    point = (20, "nonlinear", (("Ksz", 350000.0),), "paper", "profile")
    default = cases.solve_point(*point)
    smoother = cases.solve_point(*point, ProfileContact(smoothing_mm=1.0))
    assert default["vcr_kmh"] is not None and smoother["vcr_kmh"] is not None
    assert smoother["vcr_kmh"] != default["vcr_kmh"]
    table = Parameters().with_profile(ProfileContact(smoothing_mm=1.0)).contact_table()
    assert table.describe()["smoothing_mm"] == 1.0


def test_the_report_names_the_geometry_and_refuses_another(tmp_path, capsys):
    out = tmp_path / "figs"
    assert figures.main(["--quick", "--only", FIGURE, "--out", str(out)] + SMOOTHER) == 0
    record = json.loads((out / "report.json").read_text())
    assert record["settings"]["contact"] == "profile"
    assert record["settings"]["profile"]["smoothing_mm"] == 1.0
    assert set(record["settings"]["profile"]["sha256"]) == {
        "wheel_left", "wheel_right", "rail_left", "rail_right"}
    text = (out / "report.md").read_text()
    assert "profile contact (S1002 on 60E1, smoothing 1 mm, table range 12 mm)" in text
    capsys.readouterr()
    # the default geometry's figures would mix with these: refused before computing
    assert figures.main(["--quick", "--only", "fig11", "--out", str(out),
                         "--contact", "profile"]) == 2
    err = capsys.readouterr().err
    assert "other settings" in err and "smoothing 1 mm" in err
    assert not (out / "fig11.csv").exists()


def test_bad_profile_options_are_refused_or_warned_about(tmp_path, capsys):
    out = tmp_path / "figs"
    assert figures.main(["--quick", "--only", FIGURE, "--out", str(out), "--contact",
                         "profile", "--wheel", str(tmp_path / "missing.txt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --wheel") and "Traceback" not in err
    assert figures.main(["--quick", "--only", FIGURE, "--out", str(out), "--contact",
                         "profile", "--smoothing", "9"]) == 2
    assert "smoothing 9 mm" in capsys.readouterr().err
    assert figures.main(["--quick", "--only", FIGURE, "--out", str(out), "--contact",
                         "profile", "--table-range", "nan"]) == 2
    assert capsys.readouterr().err == "error: --table-range: a finite number of mm, got 'nan'\n"
    # a profile that cannot make the geometry: the error names the option that gave it
    assert figures.main(["--quick", "--only", FIGURE, "--out", str(out), "--contact",
                         "profile", "--rail", "circle:5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --rail: profile contact: left rail circle:5:"), err
    assert figures.main(["--quick", "--only", FIGURE, "--out", str(out), "--contact",
                         "profile", "--rail-right", "circle:5"]) == 2
    assert capsys.readouterr().err.startswith("error: --rail-right: profile contact: right ")
    assert not out.exists() or not any(out.iterdir())


def _folder_of(tmp_path, settings: dict):
    """A folder whose report record was made with ``settings``."""
    out = tmp_path / "figs"
    out.mkdir(parents=True)
    (out / report.RECORD).write_text(json.dumps(
        {"format": report.FORMAT, "settings": settings, "figures": {FIGURE: {}}}))
    return out


def _settings(profile: ProfileContact) -> dict:
    """The report settings of a quick paper-equations run on ``profile``."""
    return report.settings(True, "paper", "profile",
                           Parameters(profile=profile).profile_record())


def test_a_geometry_is_compared_by_its_points_not_its_names(tmp_path):
    smoother = ProfileContact(smoothing_mm=1.0)
    then = _settings(smoother)
    out = _folder_of(tmp_path, then)
    # the same points by other names: 60E1 is UIC60, built-in names in any case
    same = ProfileContact("s1002", "S1002", "UIC60", "uic60", smoothing_mm=1.0)
    assert report.existing(out, ["fig11"], _settings(same))
    # the default geometry by other names records no geometry, as the default does
    assert "profile" not in _settings(ProfileContact(rail_left="UIC60"))
    # a file of another content under the same name: refused, saying so
    edited = copy.deepcopy(then)
    edited["profile"]["sha256"]["wheel_left"] = "0" * 64
    out2 = _folder_of(tmp_path / "b", edited)
    with pytest.raises(ParameterError, match="the points of the wheel left profile differ"):
        report.existing(out2, ["fig11"], then)


def test_the_table_range_of_a_conical_table_is_named():
    text = report.contact_text(_settings(ProfileContact(conical=True, range_mm=20.0)))
    assert text == ("profile contact (conical (35) as a table, smoothing 0.5 mm, table "
                    "range 20 mm)")
    sides = report.contact_text(_settings(ProfileContact(wheel_left="cone:0.1")))
    assert "cone:0.1 (left) / S1002 (right) on 60E1" in sides


def test_the_pages_alone_say_they_take_no_profile_options(tmp_path, capsys):
    """The nonlinear and models pages have their own contacts: profile options given to
    them alone are said to change nothing (here before the bad file stops the run)."""
    argv = ["--quick", "--only", "models", "--out", str(tmp_path / "figs"), "--contact",
            "profile", "--wheel", str(tmp_path / "missing.txt")]
    assert figures.main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == ("warning: --contact profile, --wheel: the models page has its own "
                      "contact models; they apply to Figures 4 to 11 only")
    assert err[1].startswith("error: --wheel")
