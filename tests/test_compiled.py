"""railhunt.model.compiled: an algorithm that takes generated kernels stays cached across runs."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

ALGORITHM = textwrap.dedent("""
    import numpy as np
    from numba import njit, types
    from railhunt.model.compiled import F8V, JACOBIAN, RESIDUAL

    @njit(types.float64(RESIDUAL, JACOBIAN, F8V, F8V), cache=True)
    def newton(residual, jacobian, x, p):
        n = x.size
        g = np.empty(n)
        J = np.empty((n, n))
        for _ in range(30):
            residual(x, p, g)
            jacobian(x, p, J)
            # J dx = g by Gaussian elimination with partial pivoting (np.linalg.solve
            # would take most of this test's compile)
            for k in range(n):
                m = k
                for i in range(k + 1, n):
                    if abs(J[i, k]) > abs(J[m, k]):
                        m = i
                for j in range(n):
                    J[k, j], J[m, j] = J[m, j], J[k, j]
                g[k], g[m] = g[m], g[k]
                for i in range(k + 1, n):
                    f = J[i, k] / J[k, k]
                    for j in range(k, n):
                        J[i, j] -= f * J[k, j]
                    g[i] -= f * g[k]
            for k in range(n - 1, -1, -1):
                for j in range(k + 1, n):
                    g[k] -= J[k, j] * g[j]
                g[k] /= J[k, k]
            x -= g
        residual(x, p, g)
        return np.abs(g).max()
""")

RUN = textwrap.dedent("""
    import numpy as np
    import algo
    from railhunt.model import kernels, params
    k = kernels.load(6, "linear")
    p = np.ascontiguousarray(params.build("curved").vector(300 / 3.6), dtype=float)
    print("residual", algo.newton(k.residual, k.jacobian, np.zeros(k.n_states), p))
""")


def _run(folder: Path) -> str:
    """RUN in a child; the algorithm's cache goes beside it in ``folder`` (numba's own
    place, new for each test), the kernels' is the repository's, as in make test."""
    env = dict(os.environ, NUMBA_DEBUG_CACHE="1", PYTHONPATH=f"{folder}{os.pathsep}{ROOT}")
    done = subprocess.run([sys.executable, "-c", RUN], env=env, capture_output=True,
                          text=True, timeout=300, check=True)
    return done.stdout


def test_kernel_argument_compiles_once_per_machine(tmp_path):
    (tmp_path / "algo.py").write_text(ALGORITHM)
    first = _run(tmp_path)
    second = _run(tmp_path)
    residual = float(second.split("residual")[-1])
    assert residual < 1e-8
    assert "algo.newton" in first and "data saved" in first
    newton_lines = [line for line in second.splitlines() if "algo.newton" in line]
    assert newton_lines and any("data loaded" in line for line in newton_lines)
    assert not any("data saved" in line for line in newton_lines), newton_lines
