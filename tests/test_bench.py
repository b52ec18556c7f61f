"""The benchmark harness runs, and the alternatives agree with railhunt's answers."""

from __future__ import annotations

import json

import pytest

from benchmarks.__main__ import main

pytestmark = pytest.mark.derivation


def test_quick_benchmarks(tmp_path):
    out = tmp_path / "results.json"
    assert main(["--quick", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    names = {m["name"]: m["value"] for m in doc["metrics"]}
    for key in ("generate_wall_s", "residual_us_railhunt", "jacobian_us_symengine_llvm",
                "residual_us_lambdify_cse", "critical_railhunt_ms", "critical_baseline_ms",
                "eigvals_12x12_us", "sweep_default_warm_jobs2_s", "ops_dof20_nonlinear"):
        assert key in names and names[key] > 0, key
    # the guard: the search found every crossing of the dense scan on the random designs
    assert names["guard_full_designs"] > 0 and names["guard_first_designs"] > 0
    assert names["guard_full_misses"] == 0 and names["guard_first_misses"] == 0
    # the baseline procedure agrees with railhunt to its 1 km/h resolution
    assert abs(names["critical_baseline_vcr_kmh"] - names["critical_railhunt_vcr_kmh"]) <= 1.0
    assert doc["machine"]["versions"]["numba"]
    assert (tmp_path / "results.md").read_text().startswith("`python -m benchmarks --quick`")
