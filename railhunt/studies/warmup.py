"""The first run: compile what a command will call once, on every core, and say so.

numba compiles each kernel and each compiled algorithm at its first call and keeps it
in its cache (:mod:`railhunt.model.jitcache`), so only a first run pays. Paid one function
after another that is about 70 s of CPU for the default sweep; most of it is
independent (each model's kernels, the march, the Hopf system's entry points), so a
command that knows what it will call compiles it up front in parallel processes, one
per core, and its work then loads everything from the cache:

1. :func:`cold` tries each :class:`Task` with compilation forbidden (a numba compile
   event raises before any work is done): what is cached is loaded, as the command
   would load it anyway, and the rest is the cold part. A warm cache costs nothing
   more.
2. :func:`prepare` prints one line to stderr (what is compiled, once, and about how
   long it takes) and runs the cold tasks in worker processes, the largest first; the
   workers write numba's cache, and the command goes on from it. A task that fails in
   a worker is left to the command, which compiles it where it is called (and reports
   a real error there).

:func:`railhunt.model.compilenotice.first_compile_notice` is the same line for commands
without a plan: printed at the first compile, if there is one.

The tasks of a critical-speed search (:func:`search_tasks`) are the kernels it calls
for each model (never ``dfdp`` or ``djvdp``, which only the sensitivities and the
continuation use), a task per model, and the compiled entry points a search with Hopf
points and flags uses, in two tasks: the march with its equilibrium solver, and the Hopf
and fold systems. They share compiled helpers (the march's Newton solver, numba's own
array functions), which two processes each compile; since the model kernels became
small (each wheelset's contact one compiled function), the entry points were the one
long task that the run waited for.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import railhunt
from railhunt.model import kernels
from railhunt.model.compilenotice import STATE, listener, notice
from railhunt.studies.workers import Pool, available_cores

#: the kernels a critical-speed search calls (march: residual, jacobian, beta; Hopf
#: point and l1: B, C; with nonlinear creep, the distance to its non-smooth points:
#: creep_norms)
SEARCH_KERNELS = ("residual", "jacobian", "beta", "B", "C")
NONLINEAR_SEARCH_KERNELS = SEARCH_KERNELS + ("creep_norms",)
#: the compiled entry points of a search: the march and its equilibrium solver, the Hopf
#: point, its eigenvectors and l1, the fold where the branch ends, the flags' onsets
MARCH_ENTRIES = (("railhunt.linear.march", "march"), ("railhunt.linear.newton", "newton"))
SEARCH_ENTRIES = MARCH_ENTRIES + (
    ("railhunt.linear.hopfsystem", "hopf_newton"),
    ("railhunt.linear.hopfsystem", "eigenvector"),
    ("railhunt.linear.hopfsystem", "lyapunov"),
    ("railhunt.linear.foldsystem", "fold_newton"),
    ("railhunt.linear.foldsystem", "flag_check"),
    ("railhunt.linear.foldsystem", "flag_newton"),
)
#: CPU seconds of a cold compile, measured on a 2-core x86_64 (numba 0.68): about
#: KERNEL_S per kernel and KERNEL_S_PER_OP per operation of it; the entry points with
#: the compiled helpers they pull in
KERNEL_S, KERNEL_S_PER_OP = 0.25, 0.003
ENTRY_S = {"march": 14.0, "newton": 2.0, "hopf_newton": 7.0, "eigenvector": 2.5,
           "lyapunov": 3.0, "fold_newton": 2.5, "flag_check": 1.5, "flag_newton": 1.5}


class _WouldCompile(Exception):
    """Raised by the listener of :func:`_loaded` where numba would compile."""


def _forbid():
    raise _WouldCompile()


@dataclass(frozen=True)
class Task:
    """Something a command will call, compiled in one process: the ``kinds`` of a
    model's kernels, or compiled entry points (``(module, name)`` each; together, as
    they share compiled helpers that one process compiles once)."""

    model: tuple | None = None  # (dof, creep, equations, contact)
    kinds: tuple[str, ...] = ()
    entries: tuple[tuple[str, str], ...] = ()

    @property
    def cost(self) -> float:
        """Estimated CPU seconds of a cold compile."""
        if self.model is None:
            return sum(ENTRY_S.get(name, 2.0) for _, name in self.entries)
        dof, creep, equations, _ = self.model
        ops = kernels.manifest()["modules"][kernels.module_name(dof, creep, equations)][
            "operations"]
        return sum(KERNEL_S + KERNEL_S_PER_OP * ops[kind] for kind in self.kinds)

    def run(self) -> None:
        """Compile (or load) everything of the task in this process."""
        if self.model is None:
            import importlib
            for module, name in self.entries:
                getattr(importlib.import_module(module), name).compile()
            return
        k = kernels.load(*self.model)
        n, m = k.n_states, len(k.param_names)
        x, p, u = np.zeros(n), np.ones(m), np.zeros(n)
        out = {"residual": np.zeros(n), "jacobian": np.zeros((n, n)), "beta": np.zeros(len(k.creep_names)),
               "creep_norms": np.zeros(len(k.norm_names)), "B": np.zeros(n), "C": np.zeros(n),
               "dfdp": np.zeros((n, m)), "djvdp": np.zeros((n, m))}
        directions = {"B": (u, u), "C": (u, u, u), "djvdp": (u,)}
        for kind in self.kinds:
            getattr(k, kind)(x, p, *directions.get(kind, ()), out[kind])


def search_tasks(models) -> list[Task]:
    """The tasks of critical-speed searches of ``models`` ((dof, creep, equations,
    contact) each): their kernels and the search's entry points."""
    tasks = [Task(model=m, kinds=NONLINEAR_SEARCH_KERNELS if m[1] == "nonlinear"
                  else SEARCH_KERNELS) for m in dict.fromkeys(map(tuple, models))]
    # two tasks: the march (the longest compile) and the Hopf and fold systems, which
    # share its Newton solver and numba's array functions: with one core they compile in
    # one process, once; on two, both compile those helpers but the run waits less
    # (the default sweep from an empty cache: 38.0 -> 34.4 s, three alternating runs)
    rest = tuple(e for e in SEARCH_ENTRIES if e not in MARCH_ENTRIES)
    return tasks + [Task(entries=MARCH_ENTRIES), Task(entries=rest)]


def _loaded(task: Task) -> bool:
    """Run ``task`` with compilation forbidden: True if everything came from the cache."""
    from numba.core import event
    refuse = listener(_forbid)
    event.register("numba:compile", refuse)
    STATE["probing"] = True  # a compile refused here is no compile to announce
    try:
        task.run()
        return True
    except _WouldCompile:
        return False
    finally:
        STATE["probing"] = False
        event.unregister("numba:compile", refuse)


def cold(tasks) -> list[Task]:
    """The tasks that are not (all) in numba's cache; the others are loaded."""
    return [t for t in tasks if not _loaded(t)]


def _run(task: Task) -> tuple[Task, bool]:
    try:
        task.run()
        return task, True
    except Exception:  # the command compiles it itself, and reports a real error there
        return task, False


def prepare(tasks, jobs: int | None = None, quiet: bool | None = None) -> float:
    """Compile the cold ``tasks`` in ``jobs`` processes (default: the cores available),
    with the notice unless ``quiet`` (by default: printed by a command's process,
    ``python -m railhunt.<command>``, not where a Python program calls it); the seconds
    it took (0 with a warm cache)."""
    if quiet is None:
        quiet = not railhunt.AS_COMMAND
    todo = cold(tasks)
    if not todo:
        return 0.0
    start = time.perf_counter()
    jobs = max(1, min(jobs or available_cores(), len(todo)))
    todo.sort(key=lambda t: -t.cost)
    # the longest task bounds the wall time from below; the rest shares the cores
    total = sum(t.cost for t in todo)
    if not quiet and not STATE["done"]:
        notice(max(todo[0].cost, total / jobs))
    STATE["done"] = True
    if jobs == 1:
        for t in todo:
            _run(t)
    else:
        with Pool(jobs) as pool:
            for _ in pool.unordered(_run, [(t,) for t in todo]):
                pass
    return time.perf_counter() - start
