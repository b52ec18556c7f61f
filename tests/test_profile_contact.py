"""The vehicle on wheel and rail profiles (``--contact profile``): the table the kernels
read, its limits, the conical table against the paper's tread law, mirror symmetry of
an asymmetric wheelset, and the commands with the profile options.

The kernels' derivatives with the S1002/60E1 table are checked against finite
differences in tests/test_kernels.py and tests/test_derivatives.py (their ``profile``
laws)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers import literal_signatures, random_params, random_state

from railhunt import critical, simulate, sweep
from railhunt.linear.search import critical_speed
from railhunt.model import kernels
from railhunt.model.contactfn import contact_function
from railhunt.model.params import ParameterError, Parameters
from railhunt.wheelrail import profiles
from railhunt.wheelrail.vehicle import (
    ProfileContact,
    ProfileContactError,
    vehicle_table,
)

BASE = len(kernels.load(6, "linear").param_names) - 1
#: the conical table against the tread law: the exact trigonometric forms (docs/model.md) differ
#: from the paper's small-angle ones at second order (about 0.003 km/h on the 20-DOF
#: curved case); 0.05 km/h is asked
CONICAL_TOL_KMH = 0.05


def _p(table) -> np.ndarray:
    p = Parameters().vector(50.0)
    return np.concatenate([p[:-1], table.packed, p[-1:]])


def test_the_table_reproduces_the_conical_functions_exactly():
    """The conical table of (35): r_L - r0 = lam y, delta = lam, phi_w = lam y / a, and
    their derivatives, at and between the breakpoints and beyond the range (tangents)."""
    v = Parameters().values
    lam, a = v["lam"], v["a"]
    p = _p(vehicle_table(ProfileContact(conical=True), v))
    for y in (-0.0123, -0.005, 0.0, 0.00037, 0.0099, 0.015):
        want = [(lam * y, lam, 0.0), (-lam * y, -lam, 0.0), (lam, 0.0, 0.0), (lam, 0.0, 0.0),
                (lam * y / a, lam / a, 0.0)]
        for k, values in enumerate(want):
            for n, w in enumerate(values):
                # round-off grows as 1/h^n (h = 0.1 mm)
                assert contact_function(p, BASE, k, n, y) == pytest.approx(w, abs=1e-9 * 1e3**n)


def test_the_table_derivatives_are_those_of_its_values():
    p = _p(vehicle_table(ProfileContact(), Parameters().values))
    h = 1e-7
    for y in (-0.00713, -0.00121, 0.000437, 0.00634, 0.01052):  # between breakpoints
        for k in range(5):
            for n in range(4):
                fd = (contact_function(p, BASE, k, n, y + h)
                      - contact_function(p, BASE, k, n, y - h)) / (2 * h)
                exact = contact_function(p, BASE, k, n + 1, y)
                assert fd == pytest.approx(exact, rel=1e-4, abs=1e-6 * max(1.0, abs(exact)))


def test_the_table_follows_the_smoothed_geometry():
    """Away from the contact-point jumps the spline is the geometry to within its
    smoothing; at y = 0 the wheels' contact angles are S1002's tread slope on 1:40."""
    t = vehicle_table(ProfileContact(), Parameters().values)
    p = _p(t)
    g = t.geometry
    r0 = Parameters().values["r0"]
    for y_mm in (-3.0, 2.0, 3.5):
        i = int(np.argmin(np.abs(g.y - y_mm)))
        assert contact_function(p, BASE, 0, 0, y_mm / 1e3) == pytest.approx(
            g.r_left[i] / 1e3 - r0, abs=2e-5)
    assert contact_function(p, BASE, 2, 0, 0.0) == pytest.approx(
        contact_function(p, BASE, 3, 0, 0.0), abs=1e-12)
    assert 0.0 < contact_function(p, BASE, 4, 1, 0.0) < 0.2  # the roll grows with y


def test_a_kernel_without_its_table_gives_nan_not_garbage():
    k = kernels.load(6, "nonlinear", contact="profile")
    f = np.empty(k.n_states)
    k.residual(np.zeros(k.n_states), Parameters().vector(40.0), f)
    assert np.isnan(f).any()
    # the kernel passes its table's base and the function's index and order as int64
    # values: one compiled version of contact_function, not one per literal
    assert not literal_signatures(contact_function)


def _worn(tmp_path) -> str:
    """An S1002 wheel worn hollow by up to 0.4 mm on its tread (a file)."""
    s = profiles.s1002()
    z = s.z - 0.4 * np.exp(-((s.y - 5.0) / 12.0) ** 2)
    path = tmp_path / "worn.txt"
    profiles.write_profile(path, profiles.Profile("worn", "wheel", s.y, z, "test"))
    return str(path)


@pytest.mark.parametrize("model", ["dof6_nonlinear"])
def test_an_asymmetric_wheelset_mirrors(model, tmp_path):
    """Wheels swapped left/right and the curve mirrored: the mirrored table, and the
    mirrored state derivative."""
    worn = _worn(tmp_path)
    v = Parameters().values
    t = vehicle_table(ProfileContact(wheel_left="S1002", wheel_right=worn), v)
    m = vehicle_table(ProfileContact(wheel_left=worn, wheel_right="S1002"), v)
    p, pm = _p(t), _p(m)
    for y in np.linspace(-0.011, 0.011, 23):
        for k, km, sign in ((0, 1, 1), (1, 0, 1), (2, 3, 1), (3, 2, 1), (4, 4, -1)):
            assert contact_function(pm, BASE, km, 0, -y) == pytest.approx(
                sign * contact_function(p, BASE, k, 0, y), abs=1e-9)
    k = kernels.load(6, "nonlinear", contact="profile")
    mirrored = ("y", "psi", "phi")
    sign = np.array([-1.0 if n.split("_")[0] in mirrored else 1.0 for n in k.state_names])
    rng = np.random.default_rng(5)
    f, fm = np.empty(k.n_states), np.empty(k.n_states)
    for _ in range(10):
        x = random_state(k.state_names, rng)
        q = random_params(rng)
        pt = np.concatenate([q[:-1], t.packed, q[-1:]])
        pmt = np.concatenate([q[:-1], m.packed, q[-1:]])
        for name in ("kappa", "phise"):
            pmt[k.param_names.index(name)] *= -1.0
        k.residual(x, pt, f)
        k.residual(sign * x, pmt, fm)
        np.testing.assert_allclose(fm, sign * f, rtol=1e-8, atol=1e-8 * np.abs(f).max())


@pytest.mark.parametrize("model,dof", [("dof6_nonlinear", 6), ("dof20_nonlinear", 20)])
def test_the_conical_table_gives_the_tread_critical_speed(model, dof):
    """The profile law on the table of (35) is the paper's tread model but for the exact
    trigonometric forms of docs/model.md (second order): Vcr within 0.05 km/h."""
    tread = critical_speed(dof, "nonlinear", Parameters())
    cone = critical_speed(dof, "nonlinear", Parameters(profile=ProfileContact(conical=True)),
                          contact="profile")
    assert tread.vcr_kmh is not None and cone.vcr_kmh is not None
    assert abs(cone.vcr_kmh - tread.vcr_kmh) < CONICAL_TOL_KMH
    assert abs(cone.frequency_hz - tread.frequency_hz) < 1e-3


@pytest.mark.parametrize("model", ["dof6_nonlinear"])
def test_the_api_takes_s1002_on_60e1_by_default(model):
    """contact="profile" without a geometry is S1002 on 60E1 at 1:40: a higher
    equivalent conicity (0.18 at 3 mm) than the paper's lam = 0.05, a lower Vcr."""
    tread = critical_speed(6, "nonlinear", Parameters())
    prof = critical_speed(6, "nonlinear", Parameters(), contact="profile")
    explicit = critical_speed(6, "nonlinear", Parameters(profile=ProfileContact()),
                              contact="profile")
    assert prof.vcr_kmh == explicit.vcr_kmh
    assert prof.vcr_kmh < tread.vcr_kmh
    assert prof.as_dict()["params"]["profile"]["wheel_left"] == "S1002"


@pytest.mark.parametrize("spec, words", [
    ({"smoothing_mm": -1.0}, "smoothing"), ({"smoothing_mm": 9.0}, "smoothing"),
    ({"range_mm": 1.0}, "range"), ({"smoothing_mm": math.nan}, "smoothing"),
    ({"smoothing_mm": 0.0}, "between 0.05 and 5 mm"),
])
def test_a_bad_profile_contact_is_refused(spec, words):
    with pytest.raises(ProfileContactError, match=words):
        ProfileContact(**spec)
    with pytest.raises(ParameterError, match=words):  # the API's error too
        ProfileContact(**spec)


def test_a_profile_that_is_not_a_profile_contact_is_refused():
    with pytest.raises(ParameterError, match="profile must be a .*ProfileContact"):
        Parameters(profile="S1002")


def test_a_setup_that_does_not_fit_is_a_parameter_error():
    params = Parameters({"flange_back": 1.420}, profile=ProfileContact())
    with pytest.raises(ParameterError, match="profile contact: .*flange"):
        params.vector(10.0)


def _run(main, argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


@pytest.mark.parametrize("argv, words", [
    (["--wheel", "no/such/wheel.txt"], "no/such/wheel.txt"),
    (["--rail", "UIC54"], "UIC54"),
    (["--wheel", ""], "--wheel: wheel profile: the name is empty"),  # not S1002
    (["--rail-left", " "], "--rail-left: rail profile: the name is empty"),
    (["--wheel-right", "no/such/wheel.txt"], "--wheel-right: wheel 'no/such/wheel.txt'"),
    (["--smoothing", "-2"], "--smoothing"),
    (["--smoothing", "x"], "--smoothing"),
    (["--table-range", "100"], "--table-range"),
    (["--set", "flange_back=1.43"], "flange"),
])
def test_bad_profile_options_exit_2_naming_them(argv, words, capsys, tmp_path):
    code, _, err = _run(critical.main, ["--dof", "6", "--contact", "profile", *argv], capsys)
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1


def test_profile_options_without_profile_contact_are_warned_about(capsys):
    code, out, err = _run(critical.main, ["--dof", "6", "--creep", "linear", "--wheel",
                                          "S1002", "--smoothing", "1", "--speed-range",
                                          "10:200"], capsys)
    assert code == 0 and "--wheel, --smoothing" in err and "--contact profile" in err


@pytest.mark.parametrize("model", ["dof6_nonlinear"])
def test_critical_on_profiles_reports_its_geometry(model, capsys):
    code, out, _ = _run(critical.main, ["--dof", "6", "--contact", "profile", "--json"], capsys)
    assert code == 0
    doc = json.loads(out)
    prof = doc["params"]["profile"]
    assert prof["smoothing_mm"] == 0.5 and prof["geometry"] == "profiles"
    # the profiles' contents: S1002's points on both wheels, 60E1's on both rails
    s1002, e60 = (profiles.profile(name, kind).digest() for name, kind in (("S1002", "wheel"),
                                                                          ("60E1", "rail")))
    assert prof["sha256"] == {"wheel_left": s1002, "wheel_right": s1002,
                              "rail_left": e60, "rail_right": e60}
    geo = doc["contact_geometry"]
    assert 0.1 < geo["tan_gamma_e_3mm"] < 0.3 and geo["jumps"]
    code, out, _ = _run(critical.main, ["--dof", "6", "--contact", "profile"], capsys)
    assert "on S1002/60E1 at 1:40, gauge 1435 mm" in out and "smoothing 0.5 mm" in out


@pytest.mark.parametrize("model", ["dof6_nonlinear"])
def test_a_sweep_varies_the_gauge_of_the_profiles(model, tmp_path, capsys):
    out = tmp_path / "s"
    code, text, err = _run(sweep.main, ["--dof", "6", "--contact", "profile", "--vary",
                                        "gauge=1.435,1.437", "--out", str(out)], capsys)
    assert code == 0, err
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 3
    vcr = [float(r.split(",")[rows[0].split(",").index("vcr_kmh")]) for r in rows[1:]]
    assert vcr[0] != vcr[1]  # the wider gauge changes the contact geometry


@pytest.mark.parametrize("model", ["dof6_nonlinear"])
def test_simulate_on_profiles_says_when_it_leaves_the_table(model, tmp_path, capsys):
    code, out, _ = _run(simulate.main, ["--dof", "6", "--contact", "profile", "--speed", "250",
                                        "--disturb", "y_w11=0.004", "--duration", "2",
                                        "--out", str(tmp_path / "x")], capsys)
    assert code == 0
    assert "on S1002/60E1" in out and "beyond the contact table's +-12 mm" in out


@pytest.mark.parametrize("model", ["dof6_nonlinear"])
def test_the_nonlinear_critical_speed_is_never_above_the_eigenvalue_vcr(model):
    """With 2 mm smoothing the onset (193.64 km/h) is subcritical and its branch's cycles
    cannot be decided on the default mesh, while a branch from a Hopf point far above has
    decided stable cycles: those are not the nonlinear critical speed, which is at most
    the eigenvalue Vcr (docs/model.md, "Hopf points")."""
    from railhunt.nonlinear import diagram
    d = diagram.compute(6, "nonlinear", Parameters(profile=ProfileContact(smoothing_mm=2.0)),
                        (10.0, 700.0), contact="profile")
    eig = d.eigenvalue_vcr_kmh
    assert eig is not None
    assert d.above_eigenvalue_vcr is not None and d.above_eigenvalue_vcr.V * 3.6 > eig
    assert d.nonlinear_vcr_kmh is None and d.as_dict()["nonlinear_vcr_kmh"] is None
    assert "lies above the eigenvalue Vcr" in d.nonlinear_note()


@pytest.mark.parametrize("model", ["dof6_nonlinear"])
@pytest.mark.parametrize("spec, tol", [(ProfileContact(conical=True), 1e-3),
                                       (ProfileContact(), 2e-2)])
def test_the_kinematic_frequency_is_klingels_at_low_speed(model, spec, tol):
    """Free wheelsets (primary stiffness 100 N/m) at 5 km/h on tangent track: the hunting
    frequency is Klingel's V/(2 pi) sqrt(lam_e / (r0 a)) with the equivalent conicity of
    the table's slope at the centre, lam_e = (r_L' - r_R') / 2, divided by
    sqrt(1 + r0 phi_w') for the roll rate in the lateral creepage (15b)-(16b)."""
    from railhunt.linear.analysis import Workspace
    from railhunt.linear.branch import equilibrium
    k = kernels.load(6, "nonlinear", contact="profile")
    params = Parameters({"Kpx": 100.0, "Kpy": 100.0, "lam": 0.2}, track="tangent",
                        profile=spec)
    V = 5.0 / 3.6
    p = params.vector(V)
    lam_e = 0.5 * (contact_function(p, BASE, 0, 1, 0.0) - contact_function(p, BASE, 1, 1, 0.0))
    roll = contact_function(p, BASE, 4, 1, 0.0)
    r0, a = params.values["r0"], params.values["a"]
    klingel = V / (2 * math.pi) * math.sqrt(lam_e / (r0 * a)) / math.sqrt(1 + r0 * roll)
    eq = equilibrium(Workspace(k), p)
    J = np.empty((k.n_states, k.n_states))
    k.jacobian(eq.x, p, J)
    freqs = [e.imag / (2 * math.pi) for e in np.linalg.eigvals(J) if e.imag > 0]
    assert freqs and min(abs(f / klingel - 1) for f in freqs) < tol


def test_a_result_records_the_profile_files_contents(tmp_path):
    """The record names a profile file and its points' SHA-256: the same file name with
    other points gives another digest; an unreadable file leaves the digest out (the
    table's build reports it)."""
    s1002 = profiles.profile("S1002", "wheel")
    path = tmp_path / "wheel.txt"

    def recorded(z):
        path.write_text("".join(f"{a:.17g} {b:.17g}\n" for a, b in zip(s1002.y, z)))
        return Parameters(profile=ProfileContact(wheel_left=str(path))).as_dict()["profile"]

    first = recorded(s1002.z)
    assert first["wheel_left"] == str(path)
    assert first["sha256"]["wheel_left"] == first["sha256"]["wheel_right"] == s1002.digest()
    worn = recorded(s1002.z + np.where(np.abs(s1002.y) < 5.0, 0.1, 0.0))
    assert worn["wheel_left"] == first["wheel_left"]
    assert worn["sha256"]["wheel_left"] != s1002.digest()
    assert worn["sha256"]["wheel_right"] == s1002.digest()
    path.unlink()
    assert "sha256" not in Parameters(profile=ProfileContact(wheel_left=str(path))).as_dict()[
        "profile"]


@pytest.mark.parametrize("model", ["dof6_linear"])
def test_a_resume_with_a_changed_profile_file_names_what_changed(model, tmp_path, capsys):
    """--resume refuses a sweep whose wheel file has other points now, in one short line
    that says so (the recorded digests), not the whole recorded profile."""
    s1002 = profiles.profile("S1002", "wheel")
    path, out = tmp_path / "wheel.txt", tmp_path / "sweep"
    path.write_text("".join(f"{a:.17g} {b:.17g}\n" for a, b in zip(s1002.y, s1002.z)))
    argv = ["--dof", "6", "--creep", "linear", "--contact", "profile", "--wheel", str(path),
            "--vary", "Kpx=5e5,1e6", "--speed-range", "10:300", "--out", str(out), "--quiet"]
    assert sweep.main(argv) == 0
    path.write_text("".join(f"{a:.17g} {b + (0.1 if abs(a) < 5 else 0.0):.17g}\n"
                            for a, b in zip(s1002.y, s1002.z)))
    capsys.readouterr()
    assert sweep.main(argv + ["--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and len(err) < 400, err
    assert f"the points of the wheel left profile (sha256 {s1002.digest()[:12]}, not" in err
    assert "wheel right" in err and "rail" not in err.split("made with")[1], err


def test_the_digests_are_those_of_the_points_the_table_was_built_from(tmp_path):
    """A file changed after the table was built does not change the recorded digest:
    the record is of what was computed."""
    s1002 = profiles.profile("S1002", "wheel")
    path = tmp_path / "wheel.txt"
    path.write_text("".join(f"{a:.17g} {b:.17g}\n" for a, b in zip(s1002.y, s1002.z)))
    params = Parameters(profile=ProfileContact(wheel_left=str(path)))
    params.contact_table()
    path.write_text("".join(f"{a:.17g} {b + 0.1:.17g}\n" for a, b in zip(s1002.y, s1002.z)))
    assert params.as_dict()["profile"]["sha256"]["wheel_left"] == s1002.digest()
    path.unlink()
    assert params.as_dict()["profile"]["sha256"]["wheel_left"] == s1002.digest()


def test_a_record_without_the_digests_is_named_as_such():
    """A study recorded before the digests were: --resume says what is missing."""
    from railhunt.studies.journal import config_differences
    now = {"params": {"profile": {"geometry": "profiles", "sha256": {"wheel_left": "ab"}}}}
    then = {"params": {"profile": {"geometry": "profiles"}}}
    assert config_differences(then, now) == [
        "the profiles' points (their digests not recorded then, recorded now)"]
