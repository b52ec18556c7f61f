"""The figures with --contact profile on profiles other than S1002/60E1: the profile
options reach every point, the report names the geometry, and a report of another
geometry is not merged into."""

from __future__ import annotations

import json

from railhunt import figures
from railhunt.figures import cases
from railhunt.model.params import Parameters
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
    assert not out.exists() or not any(out.iterdir())
