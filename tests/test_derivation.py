"""The derivation: generated kernels against SymPy, bad models, LaTeX, up-to-date output."""

from __future__ import annotations

import dataclasses
import difflib
import filecmp
import hashlib
import os
import platform
import shutil
import subprocess
import warnings
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import symengine
import sympy as sp
from helpers import jacobian_mismatch, random_params, random_state

from derivation import latex
from derivation.__main__ import main as derivation_main
from derivation.codegen import generate
from derivation.lowering import UnknownSymbolError, lower
from derivation.model import CONTACTS, CREEPS, DOFS, EQUATIONS, build_model
from railhunt.model import kernels
from railhunt.model.sourcehash import GENERATED_DIR, REPO_ROOT, derivation_sources

TESTS = Path(__file__).resolve().parent

pytestmark = pytest.mark.derivation
#: every model with the paper's tread contact, and the 6-DOF models with every other
#: contact law: the generated kernels of a law against the SymPy model of that law
#: alone (not the run-time switch the kernels use). The flange law adds the same force
#: term to each wheelset's equation whatever the model's size; its kernels in every
#: model are checked against finite differences and the mirror symmetry
#: (tests/test_kernels.py, tests/test_derivatives.py). Polach's law is checked on the
#: 6-DOF model here (its properties do not depend on the model's size);
#: tests/test_polach.py has its own tests and the 20-DOF check
#: The profile law reads its contact functions from a run-time table, which the SymPy
#: model does not have: tests/test_profile_contact.py checks it (finite differences, the
#: conical table against tread, mirror symmetry); the tread and flange laws here check
#: the general form of (36)-(37) all laws share in the generated modules.
MODELS = [(d, c, e, contact) for e in EQUATIONS for d in DOFS for c in CREEPS
          for contact in CONTACTS
          if contact != "profile"
          and (contact == "tread" or d == 6) and (c != "polach" or (d, e) == (6, "paper"))]
N_POINTS = 50


#: where pytest's cache keeps the SymPy models' values at the tests' points (an .npz
#: file a model)
SYMBOLIC_VALUES = "railhunt-symbolic-values"
#: the seeds of the points of the residual and beta test and of the Jacobian test
RESIDUAL_SEED, JACOBIAN_SEED = 20261213, 7


@pytest.fixture(scope="module", params=MODELS, ids=lambda m: f"dof{m[0]}_{m[1]}_{m[2]}_{m[3]}")
def symbolic(request):
    """The model's kernels and its SymPy model's values at the tests' points."""
    k = kernels.load(*request.param)
    return k, _symbolic_values(request.config, request.param, k)


def _points(k, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The states and parameter vectors a test evaluates the model at, one per row."""
    rng = np.random.default_rng(seed)
    xs, ps = [], []
    for n in range(N_POINTS):
        xs.append(_state(k, rng, n))
        ps.append(random_params(rng, tangent=(n % 5 == 0)))
    return np.array(xs), np.array(ps)


def _symbolic_values(config, case, k) -> dict[str, np.ndarray]:
    """The SymPy model's names, residual, beta and Jacobian at the tests' points.

    Building and evaluating the symbolic models takes most of these tests' time (18 CPU s
    for the 22 models) and depends only on the inputs of the regeneration
    (:func:`_regeneration_inputs`: the derivation's sources, railhunt's modules, the
    generated files, the libraries' versions), SymEngine's version and these tests'
    sources. A run keeps the values in pytest's cache under a hash of those, and a later
    run with the same inputs compares the kernels with them (as the regeneration test
    skips a regeneration it has done); any change to an input computes them again, and
    so does a fresh clone or ``pytest --cache-clear``."""
    dof, creep, equations, contact = case
    key = _VALUES_KEY
    path = None
    cache = getattr(config, "cache", None)
    if cache is not None:
        try:
            path = cache.mkdir(SYMBOLIC_VALUES) / f"dof{dof}_{creep}_{equations}_{contact}.npz"
            with np.load(path) as saved:
                if str(saved["key"]) == key and _complete(saved, k):
                    return {name: saved[name] for name in saved.files}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            pass  # none yet, damaged, or no cache folder: computed again
    model = build_model(dof, creep, equations, contact)
    expanded = model.expanded(model.residual)
    args = [model.states, model.params]
    f = sp.lambdify(args, expanded, modules="numpy", cse=True)
    beta = sp.lambdify(args, model.expanded(model.creep_outputs), modules="numpy", cse=True)
    J = _symbolic_jacobian(model, expanded)
    xf, pf = _points(k, RESIDUAL_SEED)
    xj, pj = _points(k, JACOBIAN_SEED)
    values = {
        "state_names": np.array(model.state_names), "param_names": np.array(model.param_names),
        "x_f": xf, "p_f": pf, "x_J": xj, "p_J": pj,
        "f": np.array([np.array(f(x, q), dtype=float) for x, q in zip(xf, pf)]),
        "beta": np.array([np.array(beta(x, q), dtype=float) for x, q in zip(xf, pf)]),
        "J": np.array([np.array(J(x, q), dtype=float) for x, q in zip(xj, pj)]),
    }
    if path is not None and _values_inputs() == key:  # unchanged while it ran
        part = path.with_name(f"{path.stem}.{os.getpid()}.partial.npz")
        try:
            np.savez(part, key=np.array(key), **values)
            os.replace(part, path)  # whole or not at all, whatever runs beside it
        except OSError as exc:  # a full or read-only cache: the next run computes them
            warnings.warn(f"the symbolic values were not kept in pytest's cache: {exc}")
        finally:
            part.unlink(missing_ok=True)
    return values


#: what a kept file holds, and the leading size of its arrays of points
_KEPT = ("state_names", "param_names", "x_f", "p_f", "x_J", "p_J", "f", "beta", "J")


def _complete(saved, k) -> bool:
    """Whether a kept file has every array, one row per point, of the model's sizes."""
    if not set(_KEPT) <= set(saved.files):
        return False
    n = k.n_states
    shapes = {"x_f": (N_POINTS, n), "x_J": (N_POINTS, n), "f": (N_POINTS, n),
              "beta": (N_POINTS, len(k.creep_names)), "J": (N_POINTS, n, n)}
    return all(saved[name].shape == shape for name, shape in shapes.items()) and \
        len(saved["p_f"]) == len(saved["p_J"]) == N_POINTS


def _values_inputs() -> str:
    h = hashlib.sha256(_regeneration_inputs().encode())
    for path in (TESTS / "test_derivation.py", TESTS / "helpers.py"):
        h.update(path.read_bytes())
    h.update(metadata.version("symengine").encode())
    return h.hexdigest()



def _symbolic_jacobian(model, expanded):
    """The Jacobian of the expanded symbolic residual, differentiated and evaluated by
    SymEngine: a second computer algebra system beside the SymPy the kernels are derived
    with. (SymPy's diff of the expanded residual takes 5-7 s for a 20-DOF model and a
    quarter of an hour with Polach's law; SymEngine's a tenth of a second.)"""
    states = [symengine.sympify(s) for s in model.states]
    flat = states + [symengine.sympify(s) for s in model.params]
    jac = symengine.Matrix([symengine.sympify(e) for e in expanded]).jacobian(
        symengine.Matrix(states))
    fn = symengine.Lambdify(flat, jac, backend="lambda", cse=True)
    n = len(states)
    return lambda x, p: np.asarray(fn(np.concatenate((x, p))), dtype=float).reshape(n, n)


def _state(k, rng, n: int) -> np.ndarray:
    """A random state; every other point with about half the wheelsets beyond the flange
    clearance (where the flange law's force acts)."""
    x = random_state(k.state_names, rng)
    if n % 2:
        for i, name in enumerate(k.state_names[:k.n_coords]):
            if name.startswith("y_w") and rng.random() < 0.5:
                x[i] = rng.choice((-1.0, 1.0)) * rng.uniform(0.012, 0.03)
    return x


def test_kernel_matches_lambdify(symbolic):
    k, ref = symbolic
    assert list(k.state_names) == list(ref["state_names"])
    assert list(k.param_names) == list(ref["param_names"])
    out, b = np.empty(k.n_states), np.empty(len(k.creep_names))
    for x, p, f, beta in zip(ref["x_f"], ref["p_f"], ref["f"], ref["beta"], strict=True):
        k.residual(x, p, out)
        # relative to each entry, and to the vector's scale where an entry cancels
        np.testing.assert_allclose(out, f, rtol=1e-10, atol=1e-13 * np.abs(f).max())
        k.beta(x, p, b)
        np.testing.assert_allclose(b, beta, rtol=1e-10)


def test_jacobian_matches_symbolic_differentiation(symbolic):
    """The chain rule through alpha(beta) (or Polach's factor) agrees with SymEngine's
    diff of the expanded f."""
    k, ref = symbolic
    out = np.empty((k.n_states, k.n_states))
    for x, p, J in zip(ref["x_J"], ref["p_J"], ref["J"], strict=True):
        k.jacobian(x, p, out)
        assert jacobian_mismatch(out, J) < 1e-10


def test_the_points_are_the_tests_seeds(symbolic):
    """The values kept from an earlier run are at the points this run would take."""
    k, ref = symbolic
    for seed, x, p in ((RESIDUAL_SEED, "x_f", "p_f"), (JACOBIAN_SEED, "x_J", "p_J")):
        xs, ps = _points(k, seed)
        assert np.array_equal(xs, ref[x]) and np.array_equal(ps, ref[p])


def test_unknown_symbol_stops_generation():
    model = build_model(6, "linear")
    stray = sp.Symbol("K_typo")
    bad = dataclasses.replace(model, residual=(model.residual[0] + stray,) + model.residual[1:])
    with pytest.raises(UnknownSymbolError, match="K_typo"):
        lower(bad)


def test_latex_carries_equation_numbers(capsys):
    assert derivation_main(["latex", "--dof", "20", "--creep", "nonlinear"]) == 0
    text = capsys.readouterr().out
    for tag in ("1", "2", "3", "4; E1", "5", "6", "7", "9", "36", "37", "24", "25",
                "26; E3, E7", "27", "28; E3", "29; E4", "30; E5", "31", "32", "34; E7",
                "15a", "15b", "16a", "16b", "17", "18", "19", "35"):
        assert f"\\tag{{{tag}}}" in text, tag
    assert "\\tag{8" not in text  # no pitch equation in the 20-DOF model
    assert "\\ddot{\\psi}_{w22}" in text


def test_latex_linear_uses_38_39(capsys):
    assert derivation_main(["latex", "--dof", "6", "--creep", "linear"]) == 0
    text = capsys.readouterr().out
    assert "\\tag{38}" in text and "\\tag{39}" in text and "\\tag{36}" not in text
    assert "\\alpha" not in text


def test_latex_document_is_complete():
    doc = latex.document(21, "nonlinear")
    assert doc.startswith("\\documentclass") and doc.rstrip().endswith("\\end{document}")
    for env in ("equation", "multline", "cases"):
        assert doc.count(f"\\begin{{{env}}}") == doc.count(f"\\end{{{env}}}")
    assert doc.count("{") == doc.count("}")
    assert "\\tag{8; E8}" in doc and "\\tag{33; E8}" in doc
    assert (GENERATED_DIR / "equations21.tex").read_text() == doc


def test_bad_latex_arguments_exit_2():
    assert derivation_main(["latex", "--dof", "7"]) == 2
    assert derivation_main(["latex", "--creep", "quadratic"]) == 2


#: where pytest's cache keeps the inputs of the last regeneration that matched
REGENERATED = "railhunt/regenerated-inputs"


def _committed() -> list[str]:
    """The files of generated/ that the generator writes."""
    return sorted(p.name for p in GENERATED_DIR.iterdir()
                  if p.is_file() and p.suffix in (".py", ".json", ".tex")
                  and not p.name.startswith("audit."))  # written by the audit


def _regeneration_inputs() -> str:
    """A hash of everything the regeneration's outcome depends on: the derivation's
    sources and templates, every railhunt module (the derivation reads constants from
    some), the committed files it is compared with, and the versions of Python and of
    the libraries that derive and write the code."""
    h = hashlib.sha256()
    files = (derivation_sources() + sorted((REPO_ROOT / "railhunt").rglob("*.py"))
             + [GENERATED_DIR / name for name in _committed()])
    for path in files:
        h.update(path.relative_to(REPO_ROOT).as_posix().encode() + b"\0" + path.read_bytes())
    versions = [platform.python_version()] + [metadata.version(d) for d in
                                              ("sympy", "mpmath", "jinja2", "numpy")]
    h.update(" ".join(versions).encode())
    return h.hexdigest()


#: the inputs when this module was imported, with the derivation's modules it builds the
#: SymPy models with: a source changed later (the suite runs for minutes) is not in the
#: values kept under this key, as the check before saving finds
_VALUES_KEY = _values_inputs()


def test_generated_is_up_to_date(tmp_path, request):
    """Regenerate into a temporary folder and compare byte for byte.

    The regeneration takes two minutes of both cores. A run that regenerated from the
    same inputs (:func:`_regeneration_inputs`) and found generated/ equal records them
    in pytest's cache, and a later run with the same inputs says so and skips it: any
    change to them (a source, a committed file, a version) regenerates. A fresh clone
    has no cache; ``pytest --cache-clear`` (or ``-p no:cacheprovider``) regenerates."""
    cache = getattr(request.config, "cache", None)
    inputs = _regeneration_inputs()
    if cache is not None and cache.get(REGENERATED, None) == inputs:
        pytest.skip(f"generated/ was regenerated from these inputs ({inputs[:12]}) and "
                    "equal in an earlier run; --cache-clear regenerates")
    generate(tmp_path, log=lambda *_: None)
    fresh = sorted(p.name for p in tmp_path.iterdir())
    committed = _committed()
    assert fresh == committed, "generated/ has other files than the generator writes: " \
        "run `make generate`"
    stale = []
    for name in fresh:
        if not filecmp.cmp(tmp_path / name, GENERATED_DIR / name, shallow=False):
            diff = difflib.unified_diff(
                (GENERATED_DIR / name).read_text().splitlines(),
                (tmp_path / name).read_text().splitlines(),
                f"generated/{name}", f"regenerated/{name}", lineterm="", n=1)
            stale.append("\n".join(list(diff)[:40]))
    assert not stale, "generated/ is out of date: run `make generate`\n" + "\n".join(stale)
    if cache is not None and _regeneration_inputs() == inputs:  # unchanged while it ran
        cache.set(REGENERATED, inputs)


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex is not installed")
def test_latex_document_compiles(tmp_path):
    tex = tmp_path / "equations21.tex"
    tex.write_text((GENERATED_DIR / "equations21.tex").read_text())
    run = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", tex.name],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:]
    assert (tmp_path / "equations21.pdf").stat().st_size > 10000
