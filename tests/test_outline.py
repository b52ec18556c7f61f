"""The wheelsets' contact terms as one kernel of a wheelset (derivation.outline): the
split, its check, the shared modules and their place in the compiled code's stamp.

That the model's kernels (the rest plus the wheelset kernel at each wheelset) are the
model's derivatives is checked where every kernel is: against the symbolic model
(test_derivation), finite differences and the interpreted forms (test_derivatives)."""

from __future__ import annotations

import dataclasses
import importlib
import json

import pytest
import sympy as sp

from derivation.lowering import lower, with_wheelset
from derivation.model import Intermediate, build_model
from derivation.outline import WheelsetMismatchError, split
from derivation.symbols import PARAM, q
from railhunt.model import jitcache
from railhunt.model.sourcehash import GENERATED_DIR


def test_the_contact_part_is_one_wheelsets_and_the_rest_keeps_the_other_terms():
    model = build_model(6, "nonlinear", contact=None)
    part = split(model)
    names = [s.name for s in part.states]
    assert names == ["y_w11", "psi_w11", "y_w11_dot", "psi_w11_dot"]
    assert part.wheelsets == ((0, 1, 6, 7), (2, 3, 8, 9))
    # the contact part uses wheelset 11's states and intermediates only
    own = set(part.states) | {m.symbol for m in part.intermediates}
    for e in part.outputs:
        assert e != 0
        assert e.free_symbols & set(model.states) <= set(part.states)
        assert e.free_symbols <= own | set(model.params)
    # each acceleration row of a wheelset is its rest plus its contact part, nothing lost
    for row in (6, 7):
        moved = sp.expand(model.residual[row] - part.residual[row])
        assert sp.expand(moved - part.outputs[row - 6]) == 0
    # the bodies' rows are not touched
    for row in range(10, 12):
        assert part.residual[row] == model.residual[row]


def test_a_wheelset_whose_contact_terms_differ_stops_the_generation():
    model = build_model(6, "nonlinear", contact=None)
    changed = tuple(dataclasses.replace(m, expr=2 * m.expr) if m.symbol.name == "Fs_Lx12"
                    else m for m in model.intermediates)
    with pytest.raises(WheelsetMismatchError,
                       match="dof6_nonlinear: wheelset 12: Fs_Lx12 is not Fs_Lx11"):
        split(dataclasses.replace(model, intermediates=changed))


def test_a_derivative_rule_naming_another_parameter_is_a_difference():
    model = build_model(6, "nonlinear", contact=None)
    y11, y12 = (q(f"y_w{ij}") for ij in ("11", "12"))
    rules = {"Fs_Lx11": ((y11, PARAM["Kpx"]),), "Fs_Lx12": ((y12, PARAM["Kpy"]),)}
    changed = tuple(dataclasses.replace(m, partials=rules[m.symbol.name])
                    if m.symbol.name in rules else m for m in model.intermediates)
    with pytest.raises(WheelsetMismatchError, match="wheelset 12: Fs_Lx12 is not Fs_Lx11"):
        split(dataclasses.replace(model, intermediates=changed))


def test_an_intermediate_no_kernel_uses_is_no_difference():
    model = build_model(6, "nonlinear", contact=None)
    extra = Intermediate(sp.Symbol("diag11", real=True), q("y_w11") ** 2, "x")
    part = split(dataclasses.replace(model, intermediates=model.intermediates + (extra,)))
    assert part.outputs == split(model).outputs


def test_a_size_lowered_without_its_wheelset_kernels_takes_those_of_the_smallest():
    small = lower(build_model(6, "linear", contact=None))
    full = lower(build_model(14, "linear", contact=None))
    bare = lower(build_model(14, "linear", contact=None), wheelset=False)
    assert bare.wheelset is None and bare.wheelset_digest == small.wheelset_digest
    assert bare.wheelset_cells is None and full.wheelset_cells == ((0, 0),)  # the flange
    assert with_wheelset(bare, small) == full
    # every wheelset's flange force doubled: the wheelsets agree, the sizes do not
    model = build_model(14, "linear", contact=None)
    changed = tuple(dataclasses.replace(m, expr=2 * m.expr) if m.symbol.name.startswith(
        "e_fl") else m for m in model.intermediates)
    other = lower(dataclasses.replace(model, intermediates=changed), wheelset=False)
    assert other.wheelset_digest != small.wheelset_digest
    with pytest.raises(WheelsetMismatchError,
                       match=r"14-DOF linear paper model's wheelset kernels \(tread and "
                             r"flange\) differ from its 6-DOF size's"):
        with_wheelset(other, small)
    with pytest.raises(ValueError, match="without"):  # already has its own
        with_wheelset(full, small)


def test_a_rest_lowered_from_the_same_terms_is_taken_and_another_is_not():
    """The heuristic and Polach laws share their rest: lowered after the heuristic model
    with its rests, the Polach model is what it is lowered alone; the linear law's rest
    (its creep forces are no wheelset terms) is lowered anew, and so is a rest changed."""
    rests: dict = {}
    lower(build_model(6, "nonlinear", contact=None), wheelset=False, rests=rests)
    assert len(rests) == 1
    polach = build_model(6, "polach", contact=None)
    assert lower(polach, rests=rests) == lower(polach)
    assert len(rests) == 1  # taken
    linear = build_model(6, "linear", contact=None)
    assert lower(linear, rests=rests) == lower(linear) and len(rests) == 2
    # a first row changed (a kinematic one, no wheelset term in it): another rest
    model = build_model(6, "nonlinear", contact=None)
    changed = dataclasses.replace(model, residual=(model.residual[0] + 1,) + model.residual[1:])
    other = lower(changed, wheelset=False, rests=rests)
    assert len(rests) == 3 and other.residual != lower(model, wheelset=False).residual


def test_a_wheelset_mismatch_is_one_error_line_of_the_generator(tmp_path, monkeypatch, capsys):
    from derivation import __main__ as cli
    from derivation import codegen

    def mismatch(out):
        raise WheelsetMismatchError("dof6_nonlinear: wheelset 12: its contact terms are not "
                                    "the first wheelset's renamed")
    monkeypatch.setattr(codegen, "generate", mismatch)
    assert cli.main(["generate", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: dof6_nonlinear: wheelset 12") and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_every_model_calls_the_shared_wheelset_kernels_of_its_law():
    manifest = json.loads((GENERATED_DIR / "manifest.json").read_text())
    shared = manifest["wheelsets"]
    for name, entry in manifest["modules"].items():
        cone, profile = entry["wheelsets"]
        assert cone == f"wheelset_{entry['creep']}"
        assert profile.startswith(f"wheelset_{entry['creep']}") and profile.endswith("_profile")
        assert name in shared[cone]["models"] and name in shared[profile]["models"]
    module = importlib.import_module("generated.dof20_polach")
    wheelsets = importlib.import_module("generated.wheelset_polach")
    assert module._wheelset_jacobian is wheelsets._wheelset_jacobian
    assert module.WHEELSETS.shape == (4, 4)


def test_a_change_to_a_wheelset_module_renews_the_cache_of_the_models_using_it(
        tmp_path, monkeypatch):
    """A model's compiled kernels hold its wheelset kernels' code: their stamp must
    change with the wheelset module even where the model's own file does not."""
    monkeypatch.setattr(jitcache, "GENERATED_DIR", tmp_path)
    monkeypatch.setattr(jitcache, "PACKAGE_DIR", tmp_path / "railhunt")
    (tmp_path / "wheelset_x.py").write_text("A = 1\n")
    model = tmp_path / "model_x.py"
    model.write_text("from generated.wheelset_x import (\n    A,\n)\n")
    jitcache.imports_hash.cache_clear()
    before = jitcache.imports_hash(str(model))
    (tmp_path / "wheelset_x.py").write_text("A = 2\n")
    jitcache.imports_hash.cache_clear()
    assert jitcache.imports_hash(str(model)) != before
    jitcache.imports_hash.cache_clear()
