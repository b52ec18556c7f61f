"""The figures report's page beyond the paper (``--only models``): every model and
setup in its CSV, its values those of ``critical_speed`` for each setup, and
``--only models`` merges into an existing report."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import re

import pytest

from railhunt import figures
from railhunt.figures import models
from railhunt.linear.search import critical_speed
from railhunt.linear.result import STATUSES
from railhunt.model.params import Parameters
from railhunt.wheelrail.vehicle import ProfileContact


@pytest.fixture(scope="module")
def merged(tmp_path_factory):
    """A quick fig4 report: (folder, fig4's section)."""
    out = tmp_path_factory.mktemp("models")
    assert figures.main(["--quick", "--only", "fig4", "--out", str(out)]) == 0
    before = json.loads((out / "report.json").read_text())["figures"]["fig4"]
    return out, before


def _rows(out) -> list[dict]:
    with open(out / "models.csv", newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def page(merged):
    """The quick page merged into the fig4 report: (folder, fig4's section before, the
    CSV's rows, the command's output)."""
    out, before = merged
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert figures.main(["--quick", "--only", "models", "--out", str(out),
                             "--jobs", "2"]) == 0
    return out, before, _rows(out), printed.getvalue()


def _table(rows) -> dict:
    return {(int(r["dof"]), r["setup"]): r for r in rows if r["part"] == "table"}


def test_the_csv_has_every_model_and_setup(page):
    _, _, rows, _ = page
    assert list(rows[0]) == models.COLUMNS
    table = _table(rows)
    assert sorted(table) == sorted((d, s.key) for d in models.DOFS for s in models.SETUPS)
    sweep = [(int(r["dof"]), r["setup"], float(r["mu"])) for r in rows if r["part"] == "mu sweep"]
    assert sorted(sweep) == sorted((d, k, float(mu)) for d in models.SWEEP_DOFS
                                   for k in models.SWEEP_SETUPS for mu in models.mu_values(True))
    assert len(models.mu_values(True)) < len(models.mu_values(False))
    assert len(rows) == len(table) + len(sweep)
    for (dof, key), r in table.items():
        s = models.BY_KEY[key]
        assert (r["creep"], r["contact"], r["friction"]) == (s.creep, s.contact, s.friction or "")
        assert r["status"] in STATUSES
        if s.profile:  # a conicity of its own geometry; none for the conical tread
            assert 0.0 < float(r["tan_gamma_e_3mm"]) < 0.5
        else:
            assert r["tan_gamma_e_3mm"] == ""
    # the setups' own values reach the parameters
    assert {float(table[(6, k)]["mu"]) for k in ("heuristic", "polach")} == {0.2}
    assert float(table[(6, "polach-dry")]["mu"]) == 0.55
    assert float(table[(6, "polach-wet")]["mu"]) == 0.3
    assert float(table[(6, "profile-1in20-1435")]["rail_incl"]) == 0.05
    assert float(table[(6, "profile-1in40-1437")]["gauge_mm"]) == 1437.0


def test_the_tread_column_is_the_papers_model(page):
    _, _, rows, _ = page
    table = _table(rows)
    for dof in models.DOFS:
        ref = critical_speed(dof, "nonlinear", Parameters())
        r = table[(dof, "heuristic")]
        assert float(r["vcr_kmh"]) == pytest.approx(ref.vcr_kmh, abs=1e-6)
        assert float(r["frequency_hz"]) == pytest.approx(ref.frequency_hz, abs=1e-4)
        assert r["criticality"] == ref.onset.criticality == "subcritical"
        assert float(r["l1"]) == pytest.approx(ref.onset.l1, rel=1e-5)
    # the paper's 20-DOF model, as the nonlinear page finds it
    assert float(table[(20, "heuristic")]["vcr_kmh"]) == pytest.approx(353.03, abs=0.01)


def test_the_other_columns_are_their_setups(page):
    _, _, rows, _ = page
    table = _table(rows)
    for key, creep, contact, params in (
            ("polach", "polach", "tread", Parameters()),
            ("polach-dry", "polach", "tread", Parameters(friction="dry")),
            ("profile-1in40-1437", "nonlinear", "profile",
             Parameters({"gauge": 1.437}, profile=ProfileContact()))):
        ref = critical_speed(6, creep, params, contact=contact)
        assert float(table[(6, key)]["vcr_kmh"]) == pytest.approx(ref.vcr_kmh, abs=1e-6), key
        assert table[(6, key)]["criticality"] == ref.onset.criticality, key
    # a wider gauge and the steeper rail both lower S1002/60E1's conicity (docs/contact.md)
    conicity = {k: float(table[(6, k)]["tan_gamma_e_3mm"])
                for k in ("profile-1in40-1435", "profile-1in20-1435", "profile-1in40-1437")}
    assert conicity["profile-1in40-1435"] == pytest.approx(0.1770, abs=5e-5)
    assert conicity["profile-1in20-1435"] < conicity["profile-1in40-1437"] \
        < conicity["profile-1in40-1435"]
    ref = Parameters({"rail_incl": 0.05}, profile=ProfileContact()).contact_table().describe()
    assert conicity["profile-1in20-1435"] == pytest.approx(ref["tan_gamma_e_3mm"], rel=1e-12)


def test_the_sweep_meets_the_table_at_the_papers_friction(page):
    _, _, rows, _ = page
    table = _table(rows)
    for r in (r for r in rows if r["part"] == "mu sweep" and float(r["mu"]) == 0.2):
        assert r["vcr_kmh"] == table[(int(r["dof"]), r["setup"])]["vcr_kmh"]
    # more friction, more creep force to spare: Vcr rises with mu on the 6-DOF model
    for key in models.SWEEP_SETUPS:
        speeds = [float(r["vcr_kmh"]) for r in rows if r["part"] == "mu sweep"
                  and r["dof"] == "6" and r["setup"] == key]
        assert speeds == sorted(speeds) and len(speeds) == len(models.mu_values(True))


def test_only_models_merges_into_a_report(page, capsys):
    out, before, _, printed = page
    assert "keeps fig4" in printed
    assert "models  heuristic: 6-DOF 393.26 km/h subcritical" in printed
    record = json.loads((out / "report.json").read_text())
    assert list(record["figures"]) == ["fig4", "models"]
    assert record["figures"]["fig4"] == before
    sec = record["figures"]["models"]
    assert sec["claims"] == [] and len(sec["rows"]) == len(models.DOFS) * len(models.SETUPS)
    doc = json.loads((out / "models.json").read_text())
    assert [r["setup"] for r in doc["rows"]] == [r["setup"] for r in sec["rows"]]
    assert all(r["profile"]["kept_from_the_paper"] for r in doc["rows"]
               if r["contact"] == "profile")
    assert (out / "models.png").stat().st_size > 5000
    assert not list(out.glob(".figures-*"))  # the stage moved in and gone
    report = (out / "report.md").read_text()
    assert report.startswith("# railhunt and the paper's Figures 4 to 11, and the model "
                             "options beyond the paper")
    assert "![fig4](fig4.png)" in report and "## Beyond the paper: the model options" in report
    assert "![models](models.png)" in report
    assert "constant Kalker coefficients, equal vertical loads" in report
    assert "smoothing 0.5 mm" in report
    lines = [line for line in report.splitlines() if line.startswith("| ")]
    for s in models.SETUPS:  # one row per setup, its seven cells unsplit
        row, = [line for line in lines if line.startswith(f"| {s.label} |")]
        assert len(re.findall(r"(?<!\\)\|", row)) == 8, row
    # a later run of another figure keeps the page
    assert figures.main(["--quick", "--only", "fig4", "--out", str(out)]) == 0
    assert "keeps models" in capsys.readouterr().out
    assert json.loads((out / "report.json").read_text())["figures"]["models"] == sec
    assert "## Beyond the paper: the model options" in (out / "report.md").read_text()


def test_a_report_of_other_grids_is_refused_before_computing(page, capsys):
    out, _, _, _ = page
    files = {p.name: p.read_bytes() for p in out.iterdir()}
    assert figures.main(["--only", "models", "--out", str(out)]) == 2  # full grids
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "other settings" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == files
