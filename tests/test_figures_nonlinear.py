"""The figures report's page for the nonlinear critical speed: its rows are the
bifurcation diagram's values for the cases asked, and ``--only nonlinear`` merges into
an existing report."""

from __future__ import annotations

import json
import re

import pytest

from railhunt import figures
from railhunt.figures import nonlinear
from railhunt.linear.search import SPEED_RANGE
from railhunt.model.params import Parameters
from railhunt.nonlinear import diagram

SIX = nonlinear.cases(dofs=(6,))


@pytest.fixture(scope="module")
def six_dof(tmp_path_factory):
    """The page of the 6-DOF cases alone, as ``figures --only nonlinear`` writes it."""
    out = tmp_path_factory.mktemp("nonlinear")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(nonlinear, "DOFS", (6,))  # the 6-DOF cases only, to stay fast
        assert figures.main(["--quick", "--only", "nonlinear", "--out", str(out),
                             "--jobs", "1"]) == 0
    return out


def test_rows_are_the_diagrams_values(six_dof):
    out = six_dof
    table = json.loads((out / "nonlinear.json").read_text())["rows"]
    assert [(r["dof"], r["contact"]) for r in table] == [(6, "tread"), (6, "flange")]
    for case, r in zip(SIX, table):
        d = diagram.compute(6, "nonlinear", Parameters(), SPEED_RANGE, "paper",
                            nonlinear.mesh(True), case.contact).as_dict()
        assert d["model"]["contact"] == r["contact"] == case.contact
        for key in ("eigenvalue_vcr_kmh", "nonlinear_vcr_kmh", "nonlinear_vcr_note",
                    "amplitude_at_eigenvalue_vcr_m", "amplitude_at_nonlinear_vcr_m"):
            assert r[key] == d[key], key
        at_vcr = [h for h in d["hopf_points"] if h["speed_kmh"] == d["eigenvalue_vcr_kmh"]]
        assert len(at_vcr) == 1 and at_vcr[0]["criticality"] in ("subcritical", "supercritical")
        assert (r["criticality"], r["l1"]) == (at_vcr[0]["criticality"], at_vcr[0]["l1"])
        assert r["eigenvalue_vcr_kmh"] == pytest.approx(393.26, abs=0.01)
        for b in d["branches"]:  # every branch's stop is named on the page
            assert b["stop_reason"] in r["branch_stops"]
        if d["ramp"] is None:
            assert (r["ramp_die_out_kmh"], r["ramp_status"]) == (None, "not run")
        assert (out / case.plot_name).stat().st_size > 5000


def test_a_ramp_in_the_record_is_shown():
    r = {"ramp": {"status": "died out", "die_out_kmh": 301.5}}
    assert nonlinear.ramp_die_out(r) == (301.5, "died out")
    assert nonlinear.ramp_die_out({"ramp": None}) == (None, "not run")


def test_only_nonlinear_merges_into_a_report(tmp_path, capsys, monkeypatch):
    out = tmp_path / "report"
    assert figures.main(["--quick", "--only", "fig4", "--out", str(out)]) == 0
    before = json.loads((out / "report.json").read_text())
    capsys.readouterr()
    monkeypatch.setattr(nonlinear, "DOFS", (6,))  # the 6-DOF cases only, to stay fast
    assert figures.main(["--quick", "--only", "nonlinear", "--out", str(out),
                         "--jobs", "1"]) == 0
    printed = capsys.readouterr().out
    assert "keeps fig4" in printed and "6-DOF, flange contact: eigenvalue Vcr 393.26" in printed
    record = json.loads((out / "report.json").read_text())
    assert list(record["figures"]) == ["fig4", "nonlinear"]
    assert record["figures"]["fig4"] == before["figures"]["fig4"]
    page = record["figures"]["nonlinear"]
    assert [(r["dof"], r["contact"]) for r in page["rows"]] == [(6, "tread"), (6, "flange")]
    csv_rows = (out / "nonlinear.csv").read_text().splitlines()
    assert csv_rows[0].split(",")[:4] == ["case", "dof", "creep", "contact"]
    assert len(csv_rows) == 3
    assert json.loads((out / "nonlinear.json").read_text())["rows"] == page["rows"]
    assert (out / "nonlinear-6dof-flange.png").stat().st_size > 5000
    assert not list(out.glob(".nonlinear-*"))  # the staged plots moved, the stage gone
    report = (out / "report.md").read_text()
    assert "![fig4](fig4.png)" in report and "## The nonlinear critical speed" in report
    assert "![nonlinear](nonlinear.png)" in report
    table = [line for line in report.splitlines() if line.startswith("| 6-DOF, ")]
    assert len(table) == 2
    for line in table:  # a reason with |y| in it does not split the table's cells
        assert len(re.findall(r"(?<!\\)\|", line)) == 8, line
    # a later run of another figure keeps the page
    assert figures.main(["--quick", "--only", "fig4", "--out", str(out)]) == 0
    assert "keeps nonlinear" in capsys.readouterr().out
    assert json.loads((out / "report.json").read_text())["figures"]["nonlinear"] == page
    assert "## The nonlinear critical speed" in (out / "report.md").read_text()


def test_a_report_of_the_nonlinear_page_alone_says_it_decides_no_claim(six_dof):
    report = (six_dof / "report.md").read_text()
    assert "0 claims" not in report and "| figure | claim | verdict |" not in report
    assert "No claim of the paper is decided on the pages computed." in report
