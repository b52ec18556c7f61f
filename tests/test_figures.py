"""The paper's figures: the quick run writes everything; the claim logic decides right."""

from __future__ import annotations

import math

import pytest

from railhunt import figures
from railhunt.figures.cases import Bound
from railhunt.figures.claims import _greater, _same, _tally


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    # one job: under the suite's two workers a pool of two adds its processes' start-up
    # and kernel loads (6 CPU s) and no speed; the pool is the signal and --jobs tests'
    assert figures.main(["--quick", "--out", str(out), "--jobs", "1"]) == 0
    return out


def test_quick_run_writes_every_figure_and_the_report(quick_run):
    for name in figures.ALL:
        assert (quick_run / f"{name}.png").stat().st_size > 5000, name
        assert (quick_run / f"{name}.csv").read_text().count("\n") > 5, name
    report = (quick_run / "report.md").read_text()
    for name in figures.ALL:
        assert f"![{name}]({name}.png)" in report
    assert "Quick mode" in report and "118 km/h" in report and "449.06 km/h" in report
    assert report.count("| agrees |") + report.count("| partly |") + \
        report.count("| disagrees |") >= 30


def test_csv_marks_car_body_first_instabilities(quick_run):
    text = (quick_run / "fig5.csv").read_text()
    assert "car body" in text and "bogie hunting" in text
    header = text.splitlines()[0].split(",")
    assert header[:6] == ["panel", "curve", "dof", "creep", "R", "Kpx"]


def test_bad_figure_name_and_unwritable_folder(tmp_path, capsys):
    assert figures.main(["--only", "fig12", "--out", str(tmp_path / "x")]) == 2
    assert "unknown figure fig12" in capsys.readouterr().err
    blocker = tmp_path / "f"
    blocker.write_text("")
    assert figures.main(["--quick", "--only", "fig5", "--out", str(blocker / "x")]) == 2
    assert "cannot be written" in capsys.readouterr().err


def test_comparisons_of_bounds():
    exact = lambda v: Bound(v, v)  # noqa: E731
    stable = Bound(700.0, math.inf)
    assert _greater(exact(400), exact(300)) is True
    assert _greater(exact(300), exact(400)) is False
    assert _greater(stable, exact(500)) is True       # stable to 700 beats 500
    assert _greater(stable, stable) is None            # nothing decides
    assert _greater(Bound(420, math.inf), exact(450)) is None
    assert _same(exact(400), exact(404)) is True and _same(exact(400), exact(420)) is False


def test_tally_verdicts():
    xs = list(range(10))
    assert _tally([True] * 10, xs, "all")[0] == "agrees"
    assert _tally([True] * 9 + [False], xs, "all")[0] == "partly"
    assert _tally([True] * 9 + [False], xs, "most")[0] == "agrees"
    assert _tally([False] * 8 + [True] * 2, xs, "most")[0] == "disagrees"
    assert _tally([None] * 10, xs, "most")[0] == "undecided"
    assert "not at 9" in _tally([True] * 9 + [False], xs, "all")[1]
