"""The figures report's page for the nonlinear critical speed (``--only nonlinear``),
warm: the bifurcation diagrams of its cases (6, 14, 20-DOF nonlinear curved, tread and
flange contact) on one process, each case's time and the page's, against the budget of
all of ``make figures`` (10 min). ``--quick``: the 6-DOF cases on the quick mesh."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path


def bench_figures_nonlinear(rep, quick: bool) -> None:
    print("figures: the nonlinear critical speed page, one process, "
          + ("numba's cache as it is (--quick)" if quick else "warm"))
    from railhunt.figures import nonlinear
    todo = nonlinear.cases(dofs=(6,) if quick else None)
    if not quick:  # --quick (a smoke run): the cases once, loads included
        nonlinear.compute(todo, quick=True, jobs=1)  # compile the kernels, warm the caches
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        results = nonlinear.compute(todo, quick=quick, jobs=1, out=Path(tmp))
        nonlinear.write_tables(Path(tmp), results)
        nonlinear.plot_summary(Path(tmp) / "nonlinear.png", nonlinear.rows(results))
        wall = time.perf_counter() - t
    mesh = nonlinear.mesh(quick)
    for case, (_, case_wall) in results.items():
        rep.add(f"figures_nonlinear_dof{case.dof}_{case.contact}_s", case_wall, "s",
                f"diagram.compute, mesh {mesh.N} x {mesh.m}")
    rep.add("figures_nonlinear_page_s", wall, "s",
            f"{len(todo)} cases with their plots and tables, --jobs 1"
            + ("" if quick else " (all of make figures: target <= 600)"))
