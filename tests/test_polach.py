"""Polach's creep law (``--creep polach``): its derivation, its limits, its kernels, its
parameters and presets, and bad input.

Size-independent properties are checked on the 6-DOF model; the exact Jacobian once on
the 20-DOF model. The generic kernel tests (test_derivation, test_kernels,
test_derivatives) include the 6-DOF Polach model too.
"""

from __future__ import annotations

import json
import math

import mpmath
import numpy as np
import pytest
import sympy as sp
from helpers import (
    default_params,
    fd_jacobian,
    jacobian_mismatch,
    literal_signatures,
    random_params,
    random_state,
)

from derivation import audit, units
from derivation import forces as F
from derivation.forces import LIBRARY, resolve, sym
from derivation.lowering import print_expr
from derivation.model import (
    _wheelset_motions,
    alpha_symbol,
    creep_terms,
    motions,
)
from derivation.symbols import TRUCKS, WHEELSETS
from railhunt import critical, sample, sweep
from railhunt.linear.search import critical_speed
from railhunt.model import creepfn, kernels
from railhunt.model.params import FRICTION_PRESETS, ParameterError, Parameters, build

WHEELSET_KEYS = [(i, j) for i in TRUCKS for j in WHEELSETS]


def _expand(e: sp.Expr) -> sp.Expr:
    return sp.expand(resolve(e, frozenset(f"alpha_{i}{j}" for i, j in WHEELSET_KEYS)))


# --- the derivation --------------------------------------------------------------------

@pytest.mark.parametrize("i,j", WHEELSET_KEYS)
def test_alpha_terms_of_36_37_are_the_wheels_kalker_forces(i, j):
    """The alpha-terms of (36) are alpha (F*_Ly + F*_Ry), those of (37)
    alpha (-a (F*_Lx - F*_Rx) + M*_Lz + M*_Rz), given r_L + r_R = 2 r0, delta_L = delta_R."""
    alpha = alpha_symbol(i, j)
    with_alpha = _wheelset_motions(i, j, alpha, ("36", "37"))
    without = _wheelset_motions(i, j, sp.Integer(0), ("36", "37"))
    force, moment = creep_terms(i, j, alpha, alpha)
    for m_a, m_0, term in zip(with_alpha, without, (force, moment)):
        assert _expand(m_a.rhs - m_0.rhs - term) == 0
        assert _expand(term) != 0


def test_polach_with_both_factors_alpha_is_the_heuristic_model():
    polach, heuristic = motions("polach"), motions("nonlinear")
    swap = {sym(f"c_{k}{i}{j}"): alpha_symbol(i, j) for i, j in WHEELSET_KEYS for k in "LR"}
    for coord, m in polach.items():
        diff = (m.rhs.xreplace(swap) - heuristic[coord].rhs)
        assert _expand(diff) == 0, coord
        assert m.lhs == heuristic[coord].lhs


def test_polach_factor_differs_per_wheel():
    """The law acts per wheel: the lateral force is c_L F*_Ly + c_R F*_Ry."""
    rhs = motions("polach")["y_w11"].rhs
    assert {sym("c_L11"), sym("c_R11")} <= rhs.free_symbols
    assert sym("alpha_11") not in rhs.free_symbols


def _H_reference(n: int, z: float) -> float:
    mpmath.mp.dps = 40
    if z == 0.0:  # H = sum (-z)^m / (2m + 1): H^(n)(0) = (-1)^n n! / (2n + 1)
        return float((-1) ** n * mpmath.factorial(n) / (2 * n + 1))
    return float(mpmath.diff(lambda t: mpmath.atan(mpmath.sqrt(t)) / mpmath.sqrt(t),
                             mpmath.mpf(z), n))


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_atan_ratio_is_accurate_on_both_sides_of_the_switch(n):
    """The symbolic H^(n) of the derivation and the kernels' compiled function of it
    (railhunt.model.creepfn), against 40-digit differentiation."""
    z = sp.Symbol("z", nonnegative=True)
    symbolic = sp.lambdify(z, F.atan_ratio(n, z), modules="math")
    switch = float(F.POLACH_SERIES_BELOW)
    assert switch == creepfn.SERIES_BELOW
    for value in (0.0, 1e-9, 1e-3, 0.02, switch * (1 - 1e-12), switch, switch * 1.001,
                  0.3, 2.0, 50.0, 1e4):
        ref = _H_reference(n, value)
        for f in (symbolic, lambda v: creepfn.atan_ratio(n, v)):
            assert f(value) == pytest.approx(ref, rel=1e-11, abs=1e-300), value
            assert math.isfinite(f(value))


def test_atan_ratio_is_printed_as_a_call_and_differentiated_by_its_index():
    z = sp.Symbol("z", nonnegative=True)
    h = F.AtanRatio(sp.Integer(1), z)
    assert sp.diff(h, z) == F.AtanRatio(sp.Integer(2), z)
    # an int64 value, not a literal: numba would compile the function once per literal
    assert print_expr(h) == "atan_ratio(int64(1), z)"
    assert h.explicit() == F.atan_ratio(1, z)


def test_polach_factor_limits():
    s = sp.Symbol("s", nonnegative=True)
    kA, kS = F.kA, F.kS
    c = F.polach_factor(s)
    assert sp.simplify(c.subs(s, 0) - (kA + kS) / 2) == 0
    one = sp.lambdify(s, c.subs({kA: 1, kS: 1}), modules="math")
    assert one(0.0) == 1.0 and one(1e-10) == pytest.approx(1.0, abs=1e-9)  # Kalker's slope
    force = sp.lambdify((s, kA, kS), c * sp.sqrt(s) * 4 / sp.pi, modules="math")  # F / (mu Q)
    for k_a, k_s in ((1.0, 1.0), (1.0, 0.4), (0.3, 0.1)):
        ratios = [force(e * e, k_a, k_s) for e in (1e2, 1e3, 1e4)]
        assert ratios == sorted(ratios) and 1.0 - 1e-3 < ratios[-1] <= 1.0  # saturates at mu Q
        assert force(1e-6, k_a, k_s) < force(1e-4, k_a, k_s)


def test_polach_law_has_consistent_dimensions():
    named = {k: (item.eq, item.expr) for k, item in LIBRARY.items()}
    found = audit.dimension_findings(named, audit._model_equations("polach"),
                                     units.symbol_dims(False))
    assert [f.where for f in found] == ["(8) equation of motion of theta_c"]  # E8, as printed


# --- the kernels -----------------------------------------------------------------------

def _polach_params(k, rng=None, **values) -> np.ndarray:
    p = default_params(60.0) if rng is None else random_params(rng)
    for name, v in values.items():
        p[k.param_names.index(name)] = v
    return p


def test_slip_velocities_are_the_wheels():
    """creep_norms of the Polach model: each wheel's slip velocity V sqrt(nu_x^2 + nu_y^2)."""
    k = kernels.load(6, "polach")
    assert k.norm_names == ("w_L11", "w_R11", "w_L12", "w_R12")
    rng = np.random.default_rng(5)
    out = np.empty(4)
    for _ in range(10):
        x, p = random_state(k.state_names, rng), random_params(rng)
        k.creep_norms(x, p, out)
        P = dict(zip(k.param_names, p))
        V, a, r0, lam, kappa = P["V"], P["a"], P["r0"], P["lam"], P["kappa"]
        ref = []
        for ws in ("11", "12"):
            y, psi = x[k.state_names.index(f"y_w{ws}")], x[k.state_names.index(f"psi_w{ws}")]
            yd = x[k.state_names.index(f"y_w{ws}_dot")]
            psid = x[k.state_names.index(f"psi_w{ws}_dot")]
            for side in (1, -1):
                r = r0 + side * lam * y
                vx = V * (1 + side * a * kappa - r / r0) - side * a * psid
                vy = yd + r * lam * yd / a - V * psi
                ref.append(math.hypot(vx, vy))
        np.testing.assert_allclose(out, ref, rtol=1e-12)


def test_small_creepage_with_kA_kS_1_is_kalker():
    """kA = kS = 1 and a friction so large that every eps is tiny: Kalker's linear forces."""
    pol, lin = kernels.load(6, "polach"), kernels.load(6, "linear")
    rng = np.random.default_rng(17)
    f_p, f_l = np.empty(pol.n_states), np.empty(lin.n_states)
    J_p, J_l = np.empty((pol.n_states,) * 2), np.empty((lin.n_states,) * 2)
    for _ in range(10):
        x = random_state(pol.state_names, rng)
        p = _polach_params(pol, rng, kA=1.0, kS=1.0, mu=1e7)
        pol.residual(x, p, f_p)
        lin.residual(x, p, f_l)
        np.testing.assert_allclose(f_p, f_l, rtol=1e-9, atol=1e-12 * np.abs(f_l).max())
        pol.jacobian(x, p, J_p)
        lin.jacobian(x, p, J_l)
        assert jacobian_mismatch(J_p, J_l) < 1e-9
    big = Parameters({"mu": 1e7})
    assert (critical_speed(6, "polach", big, hopf_points=False).vcr_kmh
            == pytest.approx(critical_speed(6, "linear", big, hopf_points=False).vcr_kmh,
                             abs=0.02))


@pytest.mark.parametrize("ratio,decay", [(1.0, 0.0), (0.4, 0.6)])
def test_large_creepage_saturates_at_mu_Q(ratio, decay):
    """A yawed wheelset on tangent track (pure lateral creepage): each wheel's force tends
    to mu_k Q, mu_k the friction at its slip velocity V |psi|."""
    k = kernels.load(6, "polach")
    row = k.n_coords + k.state_names.index("y_w11")
    p = _polach_params(k, kappa=0.0, phise=0.0, f12=0.0, mu_ratio=ratio, mu_decay=decay)
    bare = p.copy()
    for name in ("f11", "f22", "f33"):
        bare[k.param_names.index(name)] = 0.0
    P = dict(zip(k.param_names, p))
    Q = P["W"] / 2  # N_kz of (20) on tangent track
    f, f0 = np.empty(k.n_states), np.empty(k.n_states)
    forces = []
    for psi in (0.05, 0.5):
        x = np.zeros(k.n_states)
        x[k.state_names.index("psi_w11")] = psi
        k.residual(x, p, f)
        k.residual(x, bare, f0)
        w = P["V"] * psi
        mu_w = P["mu"] * ((1 - ratio) * math.exp(-decay * w) + ratio)
        forces.append(P["mw"] * (f[row] - f0[row]) / (2 * mu_w * Q))
    assert 0.99 < forces[0] < forces[1] <= 1.0 and forces[1] > 1 - 1e-6


def test_jacobian_of_the_20_dof_model_matches_finite_differences():
    k = kernels.load(20, "polach")
    rng = np.random.default_rng(20)
    J = np.empty((k.n_states, k.n_states))
    for n in range(4):
        x = random_state(k.state_names, rng)
        p = random_params(rng, tangent=(n == 0))
        k.jacobian(x, p, J)
        assert jacobian_mismatch(J, fd_jacobian(k.residual, x, p)) < 1e-6


def test_jacobian_finite_at_zero_slip():
    """Tangent track, centred: every slip velocity is 0, where the friction law is not
    differentiable: the zero subgradient, never NaN; c is exact at F* = 0 too."""
    k = kernels.load(6, "polach")
    p = _polach_params(k, kappa=0.0, phise=0.0, f12=0.0, mu_ratio=0.4, mu_decay=0.6)
    x = np.zeros(k.n_states)
    w = np.empty(len(k.norm_names))
    k.creep_norms(x, p, w)
    assert np.all(w == 0.0)
    J, D = np.empty((k.n_states,) * 2), np.empty((k.n_states, len(k.param_names)))
    k.jacobian(x, p, J)
    k.dfdp(x, p, D)
    assert np.isfinite(J).all() and np.isfinite(D).all()
    # the kernels called H and H' with int64 orders: one compiled version of atan_ratio
    assert not literal_signatures(creepfn.atan_ratio)


# --- parameters, presets, commands -----------------------------------------------------

def test_presets_are_polachs_table_and_recorded():
    dry = Parameters(friction="dry")
    assert {n: dry.values[n] for n in FRICTION_PRESETS["dry"]} == FRICTION_PRESETS["dry"]
    assert dry.as_dict()["friction"] == "dry" and Parameters().as_dict()["friction"] is None
    wet = build(sets=["mu=0.25"], friction="wet")  # --set wins over the preset
    assert wet.values["mu"] == 0.25 and wet.values["kS"] == 0.1 and wet.friction == "wet"
    assert wet.given()["kA"] == 0.3 and wet.with_(Kpx=1e6).friction == "wet"
    defaults = Parameters().values
    assert (defaults["kA"], defaults["kS"], defaults["mu_ratio"]) == (1.0, 1.0, 1.0)


@pytest.mark.parametrize("overrides,message", [
    ({"kA": 1.5}, "kA"), ({"kA": 0.0}, "kA"), ({"kS": -0.1}, "kS"),
    ({"kA": 0.3, "kS": 0.5}, "must not exceed kA"), ({"mu_ratio": 0.0}, "mu_ratio"),
    ({"mu_ratio": 1.2}, "at most 1"), ({"mu_decay": -0.1}, "mu_decay"),
])
def test_bad_polach_parameters_are_refused(overrides, message):
    with pytest.raises(ParameterError, match=message):
        Parameters(overrides)


def test_unknown_preset_is_refused():
    with pytest.raises(ParameterError, match="unknown friction preset 'icy'"):
        Parameters(friction="icy")


@pytest.mark.parametrize("argv,message", [
    (["--set", "kA=2"], "kA"),
    (["--set", "kS=0.6", "--set", "kA=0.5"], "must not exceed kA"),
    (["--friction", "wet", "--set", "kS=0.5"], "must not exceed kA"),
    (["--set", "mu_ratio=0"], "mu_ratio"),
    (["--set", "mu_decay=-1"], "mu_decay"),
    (["--friction", "icy"], "--friction"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    code = critical.main(["--dof", "6", "--creep", "polach", *argv])
    out, err = capsys.readouterr()
    assert code == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]


@pytest.mark.parametrize("friction", ["dry", "wet"])
def test_critical_with_a_preset_records_it(friction, capsys):
    code = critical.main(["--dof", "6", "--creep", "polach", "--friction", friction, "--json"])
    out, _ = capsys.readouterr()
    d = json.loads(out)
    assert code == 0 and d["creep"] == "polach" and d["params"]["friction"] == friction
    assert all(d["params"][n] == v for n, v in FRICTION_PRESETS[friction].items())
    if friction == "dry":
        assert d["vcr_kmh"] is not None and d["criticality"] in ("subcritical", "supercritical")
    else:  # wet rail: the curving displacement exceeds the flange clearance at once
        assert "flange" in d["first_flagged_kmh"]


def test_the_text_of_a_result_names_the_preset(capsys):
    assert critical.main(["--dof", "6", "--creep", "polach", "--friction", "dry"]) == 0
    assert capsys.readouterr().out.startswith("6-DOF, polach creep (dry rail), R = ")
    assert critical.main(["--dof", "6", "--creep", "polach"]) == 0
    assert capsys.readouterr().out.startswith("6-DOF, polach creep, R = ")


def test_the_titles_of_the_plots_name_the_preset():
    """The plots' titles say what the text says: a sweep's and a scan's (from the values
    with their preset, as a study's record keeps them), and the modes' plots."""
    from types import SimpleNamespace

    from railhunt.report import modeplots, plotting
    dry, none = build(friction="dry"), build()
    title = plotting.case_title(["6-DOF, polach creep"], None, dry.as_dict())
    assert title.startswith("6-DOF, polach creep (dry rail); ")
    assert "rail)" not in plotting.case_title(["6-DOF, polach creep"], None, none.as_dict())
    for params, named in ((dry, "polach creep (dry rail), R = "), (none, "polach creep, R = ")):
        assert named in modeplots._title(SimpleNamespace(dof=6, creep="polach", params=params))


def test_sweep_refuses_a_point_with_kS_above_kA(tmp_path, capsys):
    code = sweep.main(["--vary", "kS=0.2,0.6", "--set", "kA=0.5", "--dof", "6", "--creep",
                       "polach", "--out", str(tmp_path / "s")])
    _, err = capsys.readouterr()
    assert code == 2 and "point 1 (kS = 0.6)" in err and "must not exceed kA" in err
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").iterdir())


@pytest.mark.parametrize("main,args,named", [
    (sweep.main, ["--vary", "kS=0.6,0.2"], "point 0 (kS = 0.6)"),
    (sample.main, ["--dist", "kS=uniform:0.6:0.9", "--n", "4"], "design 0 (kS = "),
])
def test_a_first_point_with_kS_above_kA_is_named_as_the_others(main, args, named, tmp_path,
                                                               capsys):
    """The first point is checked with the options (its values replace the defaults they
    would be checked with), and named as a later one is; an option wrong whatever the
    point is the option's."""
    code = main([*args, "--set", "kA=0.5", "--dof", "6", "--creep", "polach",
                 "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2 and named in err and "must not exceed kA" in err, err
    assert not (tmp_path / "s").exists()
    code = main([*args[:2], "--set", "kA=0.9", "--set", "Kpx=-5", "--dof", "6", "--creep",
                 "polach", "--out", str(tmp_path / "t")] + args[2:])
    err = capsys.readouterr().err
    assert code == 2 and "Kpx" in err and "point 0" not in err and "design 0" not in err, err
