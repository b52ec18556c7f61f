"""The generated higher derivatives (B, C, dfdp, djvdp) against central differences of
the next lower kernel, their symmetry, the creep norms, and the complex forms.

Steps and tolerances. Directions u, v, w are drawn like states (their physical
scales) and the state is stepped by ``x +- H_STATE * w``; a parameter by the relative
step ``H_PARAM``. The error of the central differences is then truncation, about
``H^2`` times the next derivative: measured over the seeded points, at most 3e-7 of
the largest entry for B and C (it falls 100-fold per 10-fold smaller step, down to
1e-5) and 1e-9 per row for the parameter matrices. The checks allow ``RTOL = 1e-5``
and ``RTOL_PARAM = 1e-7``, far below the 1 % planted errors they must catch.

Points whose stencil could reach a non-smooth point are drawn again: beta within
``BETA_BAND`` of 3 (where C jumps and B is only Lipschitz), a creep norm within a
small fraction of the saturation force of 0 (where the norm is not differentiable) or
a wheelset within ``KINK_BAND`` of its flange clearance (where the flange force's
derivative jumps). Each wheelset of a point is either beyond the clearance (1.2 to 3
times it, half of them, so the flange law's force acts) or well inside it (at most
0.8 times); every check runs with both contact laws, on the same points.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import permutations
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import (
    default_params,
    for_contact,
    interpreted,
    jacobian_mismatch,
    random_params,
    random_state,
)

from railhunt.model import forms, kernels

#: Polach's law is checked on the 6-DOF model here (its properties do not depend on the
#: model's size); tests/test_polach.py has its own tests and the 20-DOF check
MODELS = [(d, c, e) for e in kernels.EQUATIONS for d in kernels.DOFS for c in kernels.CREEPS
          if c != "polach"] + [(6, "polach", "paper")]
IDS = [kernels.module_name(d, c, e) for d, c, e in MODELS]
#: every model with every contact law; the profile law on the 6-DOF models and the
#: 20-DOF nonlinear ones (where the wheelset roll of (28), and of the consistent set's
#: energy, is the profile's phi_w(y)), with the S1002/60E1 table (helpers.for_contact)
PROFILE_MODELS = [m for m in MODELS if m[0] == 6 or m[:2] == (20, "nonlinear")]
LAWS = [(d, c, e, contact) for d, c, e in MODELS for contact in kernels.CONTACTS
        if contact != "profile" or (d, c, e) in PROFILE_MODELS]
LAW_IDS = [f"{kernels.module_name(d, c, e)}-{contact}" for d, c, e, contact in LAWS]
#: the parameter derivatives: every model with tread contact, the other laws on the
#: 6-DOF models (a law's terms are the same in each wheelset's equations whatever the
#: size, and dfdp and djvdp are the heaviest kernels to compile)
PARAM_LAWS = [m for m in LAWS if m[3] == "tread" or m[0] == 6]
PARAM_LAW_IDS = [f"{kernels.module_name(d, c, e)}-{contact}" for d, c, e, contact in PARAM_LAWS]
#: the models whose dfdp and djvdp are checked compiled: the 6-DOF ones and the paper's
#: 14 and 20-DOF models, which the Hopf curve's continuation compiles in any run of the
#: suite (tests/test_hopfcurve.py). The others' (the consistent set's and the 21-DOF
#: model's) are checked on their generated source run by Python (helpers.interpreted),
#: the same expressions without 10-35 s of compiling per model;
#: test_interpreted_kernels_are_the_compiled_ones checks that the two agree.
COMPILED_PARAM = {m for m in MODELS if m[0] == 6} | {
    (d, c, "paper") for d in (14, 20) for c in ("linear", "nonlinear")}
#: the laws whose forms B and C (and the Jacobian their differences are taken of) are
#: checked on their generated source run by Python, as the parameter derivatives above:
#: the consistent set's 14 and 21-DOF models and its 20-DOF profile law, which no
#: command of the suite compiles (the audit's search compiles the 20-DOF consistent
#: model's tread forms; 5-12 s of compiling each)
INTERPRETED_FORMS = {m for m in LAWS if m[2] == "consistent"
                     and (m[0] in (14, 21) or (m[0] == 20 and m[3] == "profile"))}
N_POINTS = 50
H_STATE = 1e-5
H_PARAM = 1e-5
RTOL = 1e-5
RTOL_PARAM = 1e-7
BETA_BAND = 0.05
NORM_BAND = 1e-3  # of the saturation force mu W / 2
KINK_BAND = 0.1  # of the flange clearance delta
SLIP_BAND = 1e-3  # m/s: Polach's friction law is not smooth at zero slip velocity


def mismatch(a: np.ndarray, ref: np.ndarray) -> float:
    """Largest error relative to the largest entry of ``ref`` (0 when both are 0)."""
    scale = max(np.abs(ref).max(), np.abs(a).max())
    return 0.0 if scale == 0.0 else float(np.abs(a - ref).max() / scale)


def _smooth(k, x, p) -> bool:
    beta, norms = np.empty(len(k.creep_names)), np.empty(len(k.norm_names))
    k.beta(x, p, beta)
    k.creep_norms(x, p, norms)
    if k.creep == "polach":  # smooth but where a wheel's slip velocity (m/s) is 0
        return bool(np.all(norms > SLIP_BAND))
    saturation = p[k.param_names.index("mu")] * p[k.param_names.index("W")] / 2
    delta = p[k.param_names.index("delta")]
    lateral = np.abs(x[_lateral(k)])
    return bool(np.all(np.abs(beta - 3.0) > BETA_BAND)
                and np.all(norms > NORM_BAND * saturation)
                and np.all(np.abs(lateral - delta) > KINK_BAND * delta))


def _lateral(k) -> list[int]:
    return [i for i, n in enumerate(k.state_names[:k.n_coords]) if n.startswith("y_w")]


@lru_cache(maxsize=None)
def points(dof: int, creep: str, equations: str) -> tuple[tuple[np.ndarray, ...], ...]:
    """N_POINTS seeded (x, p, u, v, w) away from the non-smooth points; every fifth on
    tangent track."""
    k = kernels.load(dof, creep, equations)
    rng = np.random.default_rng(1000 + dof)
    out, drawn = [], 0
    while len(out) < N_POINTS:
        drawn += 1
        x = random_state(k.state_names, rng)
        p = random_params(rng, tangent=(len(out) % 5 == 0))
        delta = p[k.param_names.index("delta")]
        for i in _lateral(k):  # beyond the clearance or well inside it
            size = rng.uniform(1.2, 3.0) if rng.random() < 0.5 else rng.uniform(0.0, 0.8)
            x[i] = rng.choice((-1.0, 1.0)) * size * delta
        u, v, w = (random_state(k.state_names, rng) for _ in range(3))
        if _smooth(k, x, p):
            out.append((x, p, u, v, w))
    assert drawn < 2 * N_POINTS, "most random points are near a non-smooth point"
    return tuple(out)


def form_kernels(k):
    """``k``, or for the laws of INTERPRETED_FORMS its Jacobian, B and C interpreted
    (what B_of, C_of, fd_B and fd_C call)."""
    if (k.dof, k.creep, k.equations, k.contact) not in INTERPRETED_FORMS:
        return k
    return SimpleNamespace(n_states=k.n_states, jacobian=interpreted(k, "jacobian"),
                           B=interpreted(k, "B"), C=interpreted(k, "C"))


def B_of(k, x, p, u, v) -> np.ndarray:
    out = np.empty(k.n_states)
    k.B(x, p, u, v, out)
    return out


def C_of(k, x, p, u, v, w) -> np.ndarray:
    out = np.empty(k.n_states)
    k.C(x, p, u, v, w, out)
    return out


def Jv_of(k, x, p, v) -> np.ndarray:
    J = np.empty((k.n_states, k.n_states))
    k.jacobian(x, p, J)
    return J @ v


def f_of(k, x, p) -> np.ndarray:
    out = np.empty(k.n_states)
    k.residual(x, p, out)
    return out


def fd_B(k, x, p, u, v) -> np.ndarray:
    """(J(x + h v) u - J(x - h v) u) / 2h."""
    return (Jv_of(k, x + H_STATE * v, p, u) - Jv_of(k, x - H_STATE * v, p, u)) / (2 * H_STATE)


def fd_C(k, x, p, u, v, w, B=B_of) -> np.ndarray:
    """(B(x + h w)(u, v) - B(x - h w)(u, v)) / 2h."""
    return (B(k, x + H_STATE * w, p, u, v) - B(k, x - H_STATE * w, p, u, v)) / (2 * H_STATE)


def param_steps(p: np.ndarray) -> np.ndarray:
    return H_PARAM * np.where(p != 0.0, np.abs(p), 1e-3)


def kernel_params(p: np.ndarray, n_params: int) -> list[int]:
    """Where each kernel parameter is in ``p``: in order, but the speed last (after a
    profile table, if there is one)."""
    return list(range(n_params - 1)) + [len(p) - 1]


def fd_in_params(g, p: np.ndarray, n_params: int | None = None) -> np.ndarray:
    """Central differences of the vector function ``g(p)`` in every kernel parameter
    (``n_params`` of them; default all of ``p``)."""
    index = kernel_params(p, len(p) if n_params is None else n_params)
    steps = param_steps(p[index])
    cols = []
    for j, h in zip(index, steps):
        pp, pm = p.copy(), p.copy()
        pp[j] += h
        pm[j] -= h
        cols.append((g(pp) - g(pm)) / (2 * h))
    return np.array(cols).T


def param_mismatch(D: np.ndarray, D_ref: np.ndarray, p: np.ndarray) -> float:
    """Row-relative error of the matrices scaled by the parameter steps (so that every
    column is a change per relative step, comparable across units)."""
    s = param_steps(p[kernel_params(p, D.shape[1])]) / H_PARAM
    return jacobian_mismatch(D * s, D_ref * s)


def param_kernel(k, kind: str):
    """``k.dfdp`` or ``k.djvdp`` (``kind``): compiled for the models of COMPILED_PARAM,
    else interpreted."""
    if (k.dof, k.creep, k.equations) in COMPILED_PARAM:
        return getattr(k, kind)
    return interpreted(k, kind)


def dfdp_error(k, x, p, dfdp=None) -> float:
    D = np.empty((k.n_states, len(k.param_names)))
    (dfdp or param_kernel(k, "dfdp"))(x, p, D)
    return param_mismatch(D, fd_in_params(lambda q: f_of(k, x, q), p, D.shape[1]), p)


def djvdp_error(k, x, p, v, djvdp=None) -> float:
    D = np.empty((k.n_states, len(k.param_names)))
    (djvdp or param_kernel(k, "djvdp"))(x, p, v, D)
    return param_mismatch(D, fd_in_params(lambda q: Jv_of(k, x, q, v), p, D.shape[1]), p)


@pytest.mark.parametrize("dof,creep,equations,contact", LAWS, ids=LAW_IDS)
def test_B_matches_differences_of_the_jacobian(dof, creep, equations, contact):
    k = form_kernels(kernels.load(dof, creep, equations, contact))
    for n, (x, p, u, v, _) in enumerate(points(dof, creep, equations)):
        p = for_contact(p, contact)
        err = mismatch(B_of(k, x, p, u, v), fd_B(k, x, p, u, v))
        assert err < RTOL, (n, err)


@pytest.mark.parametrize("dof,creep,equations,contact", LAWS, ids=LAW_IDS)
def test_C_matches_differences_of_B(dof, creep, equations, contact):
    k = form_kernels(kernels.load(dof, creep, equations, contact))
    for n, (x, p, u, v, w) in enumerate(points(dof, creep, equations)):
        p = for_contact(p, contact)
        err = mismatch(C_of(k, x, p, u, v, w), fd_C(k, x, p, u, v, w))
        assert err < RTOL, (n, err)


@pytest.mark.parametrize("dof,creep,equations,contact", PARAM_LAWS, ids=PARAM_LAW_IDS)
def test_dfdp_matches_differences_of_the_residual(dof, creep, equations, contact):
    k = kernels.load(dof, creep, equations, contact)
    for n, (x, p, *_) in enumerate(points(dof, creep, equations)):
        err = dfdp_error(k, x, for_contact(p, contact))
        assert err < RTOL_PARAM, (n, err)


@pytest.mark.parametrize("dof,creep,equations,contact", PARAM_LAWS, ids=PARAM_LAW_IDS)
def test_djvdp_matches_differences_of_jv(dof, creep, equations, contact):
    k = kernels.load(dof, creep, equations, contact)
    for n, (x, p, _, v, _) in enumerate(points(dof, creep, equations)):
        err = djvdp_error(k, x, for_contact(p, contact), v)
        assert err < RTOL_PARAM, (n, err)


@pytest.mark.parametrize("dof,creep,equations,contact", LAWS, ids=LAW_IDS)
def test_forms_are_symmetric(dof, creep, equations, contact):
    k = form_kernels(kernels.load(dof, creep, equations, contact))
    for x, p, u, v, w in points(dof, creep, equations):
        p = for_contact(p, contact)
        assert mismatch(B_of(k, x, p, v, u), B_of(k, x, p, u, v)) < 1e-12
        ref = C_of(k, x, p, u, v, w)
        for a, b, c in permutations((u, v, w)):
            assert mismatch(C_of(k, x, p, a, b, c), ref) < 1e-12


@pytest.mark.parametrize("dof", kernels.DOFS)
def test_linear_creep_has_no_second_derivative(dof):
    """Linear creep: f is linear in the state (the Kalker forces enter only through
    alpha), so B and C vanish; the nonlinear model's do not."""
    lin, nl = kernels.load(dof, "linear"), kernels.load(dof, "nonlinear")
    x, p, u, v, w = points(dof, "nonlinear", "paper")[0]
    assert not B_of(lin, x, p, u, v).any() and not C_of(lin, x, p, u, v, w).any()
    assert np.abs(B_of(nl, x, p, u, v)).max() > 0 and np.abs(C_of(nl, x, p, u, v, w)).max() > 0


def test_planted_errors_are_caught():
    """Each check fails for a 1 % error in one entry, for a form taken at a slightly
    different state, and (C) for differences of a B with one term 1 % off."""
    k = kernels.load(20, "nonlinear")
    x, p, u, v, w = points(20, "nonlinear", "paper")[1]
    shifted = x + 1e-2 * random_state(k.state_names, np.random.default_rng(1))
    B, B_ref = B_of(k, x, p, u, v), fd_B(k, x, p, u, v)
    C, C_ref = C_of(k, x, p, u, v, w), fd_C(k, x, p, u, v, w)
    for form, ref, at_shifted in ((B, B_ref, B_of(k, shifted, p, u, v)),
                                  (C, C_ref, C_of(k, shifted, p, u, v, w))):
        assert mismatch(form, ref) < RTOL
        wrong = form.copy()
        wrong[np.argmax(np.abs(form))] *= 1.01
        assert mismatch(wrong, ref) > 100 * RTOL
        assert mismatch(at_shifted, ref) > 100 * RTOL
    row = int(np.argmax(np.abs(C)))

    def B_off(k_, x_, p_, u_, v_):
        out = B_of(k_, x_, p_, u_, v_)
        out[row] *= 1.01
        return out

    assert mismatch(C, fd_C(k, x, p, u, v, w, B=B_off)) > 100 * RTOL

    row, col = k.state_names.index("psi_w11_dot"), k.param_names.index("f11")

    def dfdp_off(x_, p_, out):
        k.dfdp(x_, p_, out)
        out[row, col] *= 1.01

    def djvdp_off(x_, p_, v_, out):
        k.djvdp(x_, p_, v_, out)
        out[row, col] *= 1.01

    assert dfdp_error(k, x, p) < RTOL_PARAM
    assert dfdp_error(k, x, p, dfdp_off) > 100 * RTOL_PARAM
    assert djvdp_error(k, x, p, v) < RTOL_PARAM
    assert djvdp_error(k, x, p, v, djvdp_off) > 100 * RTOL_PARAM


def _kalker_norms(k, x, p) -> np.ndarray:
    """The norms of (15a, b), (16a, b) with (35), written out again from the paper."""
    P = dict(zip(k.param_names, p))
    X = dict(zip(k.state_names, x))
    V, kappa, r0, a, lam = P["V"], P["kappa"], P["r0"], P["a"], P["lam"]
    f11, f12, f33 = P["f11"], P["f12"], P["f33"]
    out = []
    for name in k.norm_names:  # Fn_L11, Fn_R11, ...
        side, ij = name[3], name[4:]
        y, psi = X[f"y_w{ij}"], X[f"psi_w{ij}"]
        yd, psid = X[f"y_w{ij}_dot"], X[f"psi_w{ij}_dot"]
        phid = lam * yd / a
        if side == "L":
            r = r0 + lam * y
            fx = -f33 / V * (V * (1 + a * kappa - r / r0) - a * psid)
            fy = -f11 / V * (yd + r * phid - V * psi) - f12 / V * (psid - V * kappa - V / r0 * lam)
        else:
            r = r0 - lam * y
            fx = -f33 / V * (V * (1 - a * kappa - r / r0) + a * psid)
            fy = -f11 / V * (yd + r * phid - V * psi) - f12 / V * (psid - V * kappa + V / r0 * lam)
        out.append(np.hypot(fx, fy))
    return np.array(out)


@pytest.mark.parametrize("dof,creep,equations", [m for m in MODELS if m[1] != "polach"],
                         ids=[i for m, i in zip(MODELS, IDS) if m[1] != "polach"])
def test_creep_norms_are_the_kalker_force_norms(dof, creep, equations):
    k = kernels.load(dof, creep, equations)
    assert len(k.norm_names) == 2 * len(k.creep_names)
    norms, beta = np.empty(len(k.norm_names)), np.empty(len(k.creep_names))
    for x, p, *_ in points(dof, creep, equations)[:10]:
        k.creep_norms(x, p, norms)
        np.testing.assert_allclose(norms, _kalker_norms(k, x, p), rtol=1e-12)
        k.beta(x, p, beta)  # (18), (19): beta = (|F_L| + |F_R|) / (mu W)
        mu_W = p[k.param_names.index("mu")] * p[k.param_names.index("W")]
        np.testing.assert_allclose(beta, (norms[0::2] + norms[1::2]) / mu_W, rtol=1e-12)


@pytest.mark.parametrize("dof,creep,equations,contact",
                         [m for m in LAWS if m[3] != "profile"],
                         ids=[i for m, i in zip(LAWS, LAW_IDS) if m[3] != "profile"])
def test_derivatives_finite_where_creep_forces_vanish(dof, creep, equations, contact):
    """Tangent track, f12 = 0, centred: every Kalker force is 0 and the norm is not
    differentiable; every derivative kernel takes the zero subgradient, never NaN.
    (Not with the S1002 profiles: centred, each wheel rolls 0.055 mm above its tape
    circle, so the longitudinal creep forces do not vanish.)"""
    k = kernels.load(dof, creep, equations, contact)
    p = default_params(60.0)
    for name in ("kappa", "phise", "f12"):
        p[k.param_names.index(name)] = 0.0
    x = np.zeros(k.n_states)
    norms = np.empty(len(k.norm_names))
    k.creep_norms(x, p, norms)
    assert np.all(norms == 0.0)
    u, v, w = (random_state(k.state_names, np.random.default_rng(s)) for s in (1, 2, 3))
    D = np.empty((k.n_states, len(k.param_names)))
    assert np.isfinite(B_of(form_kernels(k), x, p, u, v)).all()
    assert np.isfinite(C_of(form_kernels(k), x, p, u, v, w)).all()
    param_kernel(k, "dfdp")(x, p, D)
    assert np.isfinite(D).all()
    param_kernel(k, "djvdp")(x, p, v, D)
    assert np.isfinite(D).all()


#: where both run: every law of the 6-DOF models and both conical laws of the 20-DOF one
BOTH_RUN = [m for m in LAWS if m[0] == 6] + [(20, "nonlinear", "paper", c)
                                             for c in ("tread", "flange")]


@pytest.mark.parametrize("dof,creep,equations,contact", BOTH_RUN,
                         ids=[f"{kernels.module_name(*m[:3])}-{m[3]}" for m in BOTH_RUN])
def test_interpreted_kernels_are_the_compiled_ones(dof, creep, equations, contact):
    """The generated source run by Python gives the compiled kernel's values (to rounding:
    no fast-math, so the same operations in the same order), for every kernel: what makes
    the interpreted checks of the parameter derivatives checks of the kernels."""
    k = kernels.load(dof, creep, equations, contact)
    n, n_p = k.n_states, len(k.param_names)
    shapes = {"residual": (n,), "jacobian": (n, n), "beta": (len(k.creep_names),),
              "creep_norms": (len(k.norm_names),), "B": (n,), "C": (n,),
              "dfdp": (n, n_p), "djvdp": (n, n_p)}
    for x, p, u, v, w in points(dof, creep, equations)[:5]:
        p = for_contact(p, contact)
        directions = {"B": (u, v), "C": (u, v, w), "djvdp": (v,)}
        for kind in kernels.KINDS:
            args = (x, p, *directions.get(kind, ()))
            got, ref = np.full(shapes[kind], np.nan), np.full(shapes[kind], np.nan)
            interpreted(k, kind)(*args, got)
            getattr(k, kind)(*args, ref)
            assert np.isfinite(ref).all() and mismatch(got, ref) < 1e-13, kind


def _tensor(kernel, x, p, n, order, shape):
    """The full derivative tensor from real calls on unit vectors."""
    eye = np.eye(n)
    T = np.empty(shape + (n,) * order)
    out = np.empty(shape)
    for idx in np.ndindex(*(n,) * order):
        kernel(x, p, *(eye[i] for i in idx), out)
        T[(...,) + idx] = out
    return T


def test_complex_forms_equal_the_tensor_contractions():
    """forms.* on complex vectors against the derivative tensors built from real unit
    directions: B(u, v) = H[k, i, j] u_i v_j, C likewise, d(J v)/dp linear in v."""
    k = kernels.load(6, "nonlinear")
    n, n_p = k.n_states, len(k.param_names)
    x, p, *_ = points(6, "nonlinear", "paper")[2]
    rng = np.random.default_rng(4)
    u, v, w = (random_state(k.state_names, rng) + 1j * random_state(k.state_names, rng)
               for _ in range(3))
    H = _tensor(k.B, x, p, n, 2, (n,))
    np.testing.assert_allclose(forms.bilinear(k, x, p, u, v),
                               np.einsum("kij,i,j->k", H, u, v), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(forms.bilinear(k, x, p, u, u.conj()),
                               np.einsum("kij,i,j->k", H, u, u.conj()), rtol=1e-12, atol=1e-12)
    T = _tensor(k.C, x, p, n, 3, (n,))
    np.testing.assert_allclose(forms.trilinear(k, x, p, u, v, w.conj()),
                               np.einsum("kijl,i,j,l->k", T, u, v, w.conj()),
                               rtol=1e-12, atol=1e-12)
    D = _tensor(k.djvdp, x, p, n, 1, (n, n_p))
    np.testing.assert_allclose(forms.jv_param_derivative(k, x, p, u),
                               np.einsum("kji,i->kj", D, u), rtol=1e-12, atol=1e-9)
    # real arguments give the real kernel's value
    np.testing.assert_array_equal(forms.bilinear(k, x, p, u.real, v.real),
                                  B_of(k, x, p, u.real, v.real))
