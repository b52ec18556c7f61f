"""Timing helpers shared by the benchmarks: medians of repeats, alternating sides."""

from __future__ import annotations

import contextlib
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def alternating_us(fns: dict, calls: dict, repeats: int = 7) -> dict:
    """Per-call medians of several functions measured in turn, repeat by repeat, so a
    noisy machine slows them alike."""
    samples = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            n = calls[name]
            t = time.perf_counter()
            for _ in range(n):
                fn()
            samples[name].append((time.perf_counter() - t) / n * 1e6)
    return {name: statistics.median(s) for name, s in samples.items()}


@contextlib.contextmanager
def numba_cache(quick: bool):
    """The environment of a cold compile: an empty numba cache folder of its own, removed
    after. With ``quick`` (the smoke run the test suite makes) numba's cache as it is:
    the harness and its code paths run, and the compiles are not paid again beside the
    suite's (the "cold" values of a quick run are then loads, where the cache is warm)."""
    if quick:
        yield {}
        return
    with tempfile.TemporaryDirectory() as cache:
        yield {"NUMBA_CACHE_DIR": cache}


def run_python(code: str, env_extra: dict | None = None) -> float:
    """Wall time of ``python -c code`` in a fresh process, in seconds."""
    env = dict(os.environ, **(env_extra or {}))
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, env=env,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def python_output(code: str, env_extra: dict | None = None) -> str:
    """What ``python -c code`` prints in a fresh process."""
    env = dict(os.environ, **(env_extra or {}))
    return subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, env=env,
                          stdout=subprocess.PIPE, text=True).stdout


def machine() -> dict:
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "versions": {n: version(n) for n in ("numpy", "scipy", "numba", "sympy")},
    }


def bench_dof(quick: bool) -> int:
    """The model the kernels, the critical speed and the march are timed on, against the
    alternatives: the 20-DOF nonlinear one (``--quick``: the 6-DOF, whose alternatives
    SymPy and SymEngine build in a few seconds)."""
    return 6 if quick else 20
