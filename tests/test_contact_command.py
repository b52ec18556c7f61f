"""python -m railhunt.contact: its files, its JSON, the sheet, and bad input (one line,
exit code 2, nothing written)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from railhunt import contact

DATA = Path(__file__).resolve().parent / "data" / "en15302"


def _run(argv, capsys):
    code = contact.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_default_run_writes_the_table_and_the_record(tmp_path, capsys):
    out = tmp_path / "c"
    code, stdout, err = _run(["--out", str(out)], capsys)
    assert code == 0, err
    assert "wheels: S1002, radius 430 mm" in stdout and "inclination 1:40" in stdout
    line = next(l for l in stdout.splitlines() if l.startswith("tan(gamma_e) at 3 mm"))
    doc = json.loads((out / contact.JSON_NAME).read_text())
    assert f"{doc['tan_gamma_e_3mm']:.4f}" in line
    assert 0.1 < doc["tan_gamma_e_3mm"] < 0.3
    rows = doc["conicity"]
    assert len(rows) == 91 and rows[0]["amplitude_mm"] == 1.0 and rows[-1]["amplitude_mm"] == 10.0
    assert {"amplitude_mm", "tan_gamma_e", "tan_gamma_harmonic", "wavelength_m"} <= set(rows[0])
    g = doc["geometry"]
    assert g["rows"] == 2401 and g["roll"] is True and len(g["sha256"]) == 64
    assert doc["source"]["profiles"]["wheel_left"]["name"] == "S1002"
    # the CSV holds the table the JSON describes; dr is odd in y for this setup
    with open(out / contact.CSV_NAME, newline="") as fh:
        table = list(csv.reader(fh))
    assert table[0] == g["columns"] and len(table) == 2402
    data = np.array(table[1:], dtype=float)
    dr = data[:, table[0].index("dr_mm")]
    np.testing.assert_allclose(dr, -dr[::-1], atol=1e-8)
    assert not (out / contact.PLOT_NAME).exists()


def test_json_flag_prints_the_record_and_plot_writes_the_sheet(tmp_path, capsys):
    out = tmp_path / "c"
    code, stdout, err = _run(["--inclination", "1:20", "--gauge", "1437", "--range", "9",
                              "--out", str(out), "--json", "--plot"], capsys)
    assert code == 0, err
    doc = json.loads(stdout)
    assert doc == json.loads((out / contact.JSON_NAME).read_text())
    assert doc["setup"]["inclination_left_text"] == "1:20" and doc["setup"]["gauge_mm"] == 1437
    assert [r["amplitude_mm"] for r in doc["conicity"]][:3] == [1.0, 1.1, 1.2]
    png = out / contact.PLOT_NAME
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_dr_file_gives_the_standards_reference_conicity(tmp_path, capsys):
    out = tmp_path / "d"
    code, stdout, err = _run(["--dr", str(DATA / "dr_E1.txt"), "--radius", "460",
                              "--out", str(out), "--json"], capsys)
    assert code == 0, err
    doc = json.loads(stdout)
    ref = np.loadtxt(DATA / "tan_E1.txt")
    k = int(np.flatnonzero(np.isclose(ref[:, 0], 3.0))[0])
    assert doc["tan_gamma_e_3mm"] == pytest.approx(ref[k, 1], abs=1e-3)
    # the function reaches 6.8 mm: the default table stops there
    assert doc["conicity"][-1]["amplitude_mm"] == 6.8 and doc["amplitudes_not_held_mm"][0] == 6.9
    assert doc["setup"] == {"contact_distance_mm": 1500.0, "radius_mm": 460.0}
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [contact.JSON_NAME]


def test_left_and_right_may_differ_and_the_mirror_image_mirrors(tmp_path, capsys):
    docs = []
    for k, argv in enumerate((["--wheel-right", "cone:0.05", "--radius-right", "430.2"],
                              ["--wheel-left", "cone:0.05", "--radius-left", "430.2"])):
        code, stdout, err = _run([*argv, "--range", "8", "--out", str(tmp_path / str(k)),
                                  "--json"], capsys)
        assert code == 0, err
        docs.append(json.loads(stdout))
    a, b = (np.loadtxt(tmp_path / str(k) / contact.CSV_NAME, delimiter=",", skiprows=1)
            for k in range(2))
    cols = docs[0]["geometry"]["columns"]
    dr = cols.index("dr_mm")
    np.testing.assert_allclose(b[::-1, dr], -a[:, dr], atol=1e-8)
    assert docs[0]["setup"]["wheel_right"] == "cone:0.05"


def _bad(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("make, words", [
    (lambda t: ["--wheel", _bad(t, "e.txt", "")], "no points"),
    (lambda t: ["--rail", _bad(t, "n.txt", "0 0\n1 one\n")], "line 2: '1 one' is not two numbers"),
    (lambda t: ["--wheel", _bad(t, "m.txt", "".join(f"{v % 7} 0\n" for v in range(30)))],
     "must be strictly increasing"),
    (lambda t: ["--wheel", _bad(t, "s.txt", "".join(f"{-10 + v * 0.5} 0\n" for v in range(41)))],
     "no contact between the left wheel"),
    (lambda t: ["--wheel", "nosuch.txt"], "neither a built-in profile"),
    (lambda t: ["--wheel", ""], "--wheel: wheel profile: the name is empty"),
    (lambda t: ["--wheel-left", ""], "--wheel-left: wheel profile: the name is empty"),
    (lambda t: ["--rail-right", " "], "--rail-right: rail profile: the name is empty"),
    (lambda t: ["--gauge", "1350"], "does not fit the track"),
    (lambda t: ["--gauge", "1395"], "leave the flanges no room"),
    (lambda t: ["--flange-back", "-3"], "--flange-back must be a positive number"),
    (lambda t: ["--inclination", "1/40"], "expected 1:N"),
    (lambda t: ["--inclination-left", "1:2"], "between -1:5 and 1:5"),
    (lambda t: ["--step", "0.1"], "--step 0.1: from 0.0001 to 0.01 mm"),
    (lambda t: ["--amplitudes", "2:1"], "need 0 < LO <= HI"),
    (lambda t: ["--amplitudes", "1:15"], "needs dr beyond the function's range"),
    (lambda t: ["--dr", str(DATA / "dr_E1.txt"), "--amplitudes", "1:8"], "amplitude 6.9 mm"),
    (lambda t: ["--dr", str(DATA / "dr_E1.txt"), "--gauge", "1437"], "--gauge applies to profiles"),
    (lambda t: ["--dr", _bad(t, "d.txt", "0 0\n1 1\n2 x\n")], "line 3"),
    (lambda t: ["--dr", _bad(t, "f.txt", "".join(f"{v} {-0.1 * v}\n" for v in range(-9, 10)))],
     "never rises through zero"),
    (lambda t: ["--spacing", "1500"], "--spacing applies to --dr"),
    (lambda t: ["--radius", "0"], "--radius must be a positive number"),
])
def test_bad_input_one_error_line_nothing_written(make, words, tmp_path, capsys):
    out = tmp_path / "out"
    code, stdout, err = _run([*make(tmp_path), "--out", str(out)], capsys)
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert words in err, err
    assert "Traceback" not in err and not out.exists()


def test_output_folder_that_is_a_file_is_refused_before_computing(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("keep")
    code, _, err = _run(["--out", str(f)], capsys)
    assert code == 2 and "is a file, not a folder" in err and f.read_text() == "keep"


def test_module_runs_as_a_program(tmp_path):
    r = subprocess.run([sys.executable, "-m", "railhunt.contact", "--dr", str(DATA / "dr_E3.txt"),
                        "--out", str(tmp_path / "p")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "tan(gamma_e) at 3 mm: 0.24" in r.stdout
    assert "amplitudes above 6.8 mm need dr beyond its range" in r.stderr
