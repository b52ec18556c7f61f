"""The generated kernels as the runtime sees them: Jacobians, reductions, symmetry,
and the loader's refusal of stale or damaged output (fast: no SymPy)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from helpers import (
    default_params,
    fd_jacobian,
    jacobian_mismatch,
    random_params,
    random_state,
)

from railhunt.model import kernels
from railhunt.model.kernels import StaleKernelsError, check_manifest
from railhunt.model.sourcehash import DERIVATION_DIR, GENERATED_DIR

#: Polach's law is checked on the 6-DOF model here (its properties do not depend on the
#: model's size); tests/test_polach.py has its own tests and the 20-DOF check
MODELS = [(d, c, e) for e in kernels.EQUATIONS for d in kernels.DOFS for c in kernels.CREEPS
          if c != "polach"] + [(6, "polach", "paper")]
IDS = [kernels.module_name(d, c, e) for d, c, e in MODELS]
#: every model with every contact law; the profile law (with the S1002/60E1 table of
#: helpers.for_contact) on the 6-DOF models and the 20-DOF nonlinear ones
LAWS = [(d, c, e, contact) for d, c, e in MODELS for contact in kernels.CONTACTS
        if contact != "profile" or d == 6 or (d, c) == (20, "nonlinear")]
LAW_IDS = [f"{kernels.module_name(d, c, e)}-{contact}" for d, c, e, contact in LAWS]
FD_TOL = 1e-6


def fd_check(k, x, p, jacobian=None) -> float:
    J = np.empty((k.n_states, k.n_states))
    (jacobian or k.jacobian)(x, p, J)
    return jacobian_mismatch(J, fd_jacobian(k.residual, x, p))


def _beyond_some_clearances(k, x, p, rng) -> None:
    """Put about half the wheelsets of ``x`` beyond the flange clearance (1.2 to 3
    clearances, so a finite-difference stencil never crosses the kink)."""
    delta = p[k.param_names.index("delta")]
    for i, name in enumerate(k.state_names[:k.n_coords]):
        if name.startswith("y_w") and rng.random() < 0.5:
            x[i] = rng.choice((-1.0, 1.0)) * rng.uniform(1.2, 3.0) * delta


@pytest.mark.parametrize("dof,creep,equations,contact", LAWS, ids=LAW_IDS)
def test_jacobian_matches_finite_differences(dof, creep, equations, contact):
    k = kernels.load(dof, creep, equations, contact)
    rng = np.random.default_rng(dof)
    for n in range(10):
        x = random_state(k.state_names, rng)
        p = random_params(rng, tangent=(n % 3 == 0), contact=contact)
        _beyond_some_clearances(k, x, p, rng)
        assert fd_check(k, x, p) < FD_TOL


def test_finite_difference_check_catches_a_wrong_jacobian():
    k = kernels.load(20, "nonlinear")
    rng = np.random.default_rng(3)
    x, p = random_state(k.state_names, rng), random_params(rng)
    row = k.state_names.index("psi_w11") + k.n_coords  # yaw acceleration of wheelset 11
    col = k.state_names.index("y_w11")

    def perturbed(x, p, out):
        k.jacobian(x, p, out)
        out[row, col] *= 1.01  # a 1 % error in one entry

    assert fd_check(k, x, p) < FD_TOL
    assert fd_check(k, x, p, perturbed) > 10 * FD_TOL


@pytest.mark.parametrize("creep", kernels.CREEPS)
def test_jacobian_finite_where_creep_forces_vanish(creep):
    """Tangent track, f12 = 0, centred: every Kalker force is 0 and the norm is not
    differentiable; the Jacobian takes the zero subgradient instead of NaN."""
    k = kernels.load(20, creep)
    p = default_params(60.0)
    names = k.param_names
    p[names.index("kappa")] = p[names.index("phise")] = p[names.index("f12")] = 0.0
    x = np.zeros(k.n_states)
    J = np.empty((k.n_states, k.n_states))
    k.jacobian(x, p, J)
    assert np.isfinite(J).all()
    b = np.empty(len(k.creep_names))
    k.beta(x, p, b)
    assert np.all(b == 0.0)


def _embed(x_small, small, big):
    """Place the state of model ``small`` into that of ``big`` (other entries 0)."""
    x = np.zeros(big.n_states)
    for k, name in enumerate(small.state_names):
        x[big.state_names.index(name)] = x_small[k]
    return x


@pytest.mark.parametrize("equations", kernels.EQUATIONS)
@pytest.mark.parametrize("creep", [c for c in kernels.CREEPS if c != "polach"])
@pytest.mark.parametrize("small,big", [(20, 21), (14, 20), (6, 14)])
def test_reduction_consistency(small, big, creep, equations):
    """The reduced residual equals the larger one with the removed coordinates at 0
    (for 6 from 14 also the car body fixed), on the equations they share."""
    ks, kb = kernels.load(small, creep, equations), kernels.load(big, creep, equations)
    rng = np.random.default_rng(small * 100 + big)
    fs, fb = np.empty(ks.n_states), np.empty(kb.n_states)
    for _ in range(20):
        xs = random_state(ks.state_names, rng)
        p = random_params(rng)
        ks.residual(xs, p, fs)
        kb.residual(_embed(xs, ks, kb), p, fb)
        shared = [kb.state_names.index(n) for n in ks.state_names]
        np.testing.assert_allclose(fs, fb[shared], rtol=1e-13, atol=1e-13)


_MIRRORED = ("y", "phi", "psi")


@pytest.mark.parametrize("dof,creep,equations,contact", LAWS, ids=LAW_IDS)
def test_mirror_symmetry(dof, creep, equations, contact):
    """Flipping every lateral, roll and yaw coordinate and rate with kappa and phise
    flips the same components of f and leaves the others."""
    k = kernels.load(dof, creep, equations, contact)
    sign = np.array([-1.0 if n.split("_")[0] in _MIRRORED else 1.0 for n in k.state_names])
    assert -1.0 in sign
    rng = np.random.default_rng(dof + 1)
    f, fm = np.empty(k.n_states), np.empty(k.n_states)
    for _ in range(20):
        x, p = random_state(k.state_names, rng), random_params(rng, contact=contact)
        _beyond_some_clearances(k, x, p, rng)
        pm = p.copy()
        for name in ("kappa", "phise"):
            pm[k.param_names.index(name)] *= -1.0
        k.residual(x, p, f)
        k.residual(sign * x, pm, fm)
        # the profile table is mirror-symmetric to the geometry's tolerance, not exactly
        tol = 1e-9 if contact == "profile" else 1e-12
        np.testing.assert_allclose(fm, sign * f, rtol=tol, atol=tol)


def test_manifest_matches_sources():
    man = check_manifest()
    assert set(man["modules"]) == {kernels.module_name(d, c, e) for e in kernels.EQUATIONS
                                   for d in kernels.DOFS for c in kernels.CREEPS}
    for entry in man["modules"].values():
        assert entry["contacts"] == list(kernels.CONTACTS)
        names = [p["name"] for p in entry["params"]]
        assert names[-3:] == ["kappa", "phise", "V"]
        assert all({"unit", "default", "source"} <= set(p) for p in entry["params"])


def test_stale_sources_are_refused(tmp_path):
    derivation = tmp_path / "derivation"
    shutil.copytree(DERIVATION_DIR, derivation, ignore=shutil.ignore_patterns("__pycache__"))
    check_manifest(GENERATED_DIR, derivation)
    with open(derivation / "forces.py", "a") as fh:
        fh.write("\n# a change\n")
    with pytest.raises(StaleKernelsError, match="make generate"):
        check_manifest(GENERATED_DIR, derivation)


def test_edited_or_missing_generated_files_are_refused(tmp_path):
    generated = tmp_path / "generated"
    shutil.copytree(GENERATED_DIR, generated, ignore=shutil.ignore_patterns("__pycache__"))
    with open(generated / "dof6_linear.py", "a") as fh:
        fh.write("# hand edit\n")
    with pytest.raises(StaleKernelsError, match="make generate"):
        check_manifest(generated, DERIVATION_DIR)
    (generated / "manifest.json").unlink()
    with pytest.raises(StaleKernelsError, match="missing.*make generate"):
        check_manifest(generated, DERIVATION_DIR)


def test_unknown_model_is_a_value_error():
    with pytest.raises(ValueError, match="dof"):
        kernels.load(7, "linear")
    with pytest.raises(ValueError, match="creep"):
        kernels.load(20, "cubic")
    with pytest.raises(ValueError, match="contact"):
        kernels.load(20, "linear", contact="wedge")


def test_one_module_serves_every_contact_law():
    """Both laws of a model come from one module and share its compiled functions; the
    parameter vector is the same for both (the law is no entry of p)."""
    tread, flange = kernels.load(6, "nonlinear"), kernels.load(6, "nonlinear", contact="flange")
    assert tread.name == flange.name == "dof6_nonlinear"
    assert tread.param_names == flange.param_names
    assert tread.residual is not flange.residual
    module = kernels.importlib.import_module(f"generated.{tread.name}")
    assert module.CONTACTS == kernels.CONTACTS
    assert tread.residual.py_func.__globals__ is flange.residual.py_func.__globals__


@pytest.mark.parametrize("dof,creep", [(20, "nonlinear"), (21, "linear"), (6, "nonlinear")])
def test_block_eigenvalues_are_the_full_eigenvalues(dof, creep):
    """The Jacobian's block-triangular form (strongly connected components of its
    pattern) has the same eigenvalues as the full matrix."""
    k = kernels.load(dof, creep)
    assert sorted(np.concatenate(k.blocks)) == list(range(k.n_states))
    rng = np.random.default_rng(5)
    J = np.empty((k.n_states, k.n_states))
    k.jacobian(random_state(k.state_names, rng), random_params(rng), J)
    pattern = set(kernels.importlib.import_module(f"generated.{k.name}").JACOBIAN_PATTERN)
    assert {(int(r), int(c)) for r, c in zip(*np.nonzero(J))} <= pattern
    full = np.sort_complex(np.linalg.eigvals(J))
    blocks = np.sort_complex(np.concatenate([np.linalg.eigvals(J[np.ix_(b, b)])
                                             for b in k.blocks]))
    np.testing.assert_allclose(blocks, full, rtol=1e-8, atol=1e-8)
