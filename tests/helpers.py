"""Shared helpers of the tests: seeded random states and parameters in physical ranges,
random designs and the dense scan the search is checked against (also used by
``benchmarks/guard.py``), :func:`spawn`, the start of every child process a test
signals, and :func:`descendants` and :func:`alive`, the processes below one."""

from __future__ import annotations

import importlib
import os
import signal
import subprocess
import types
from pathlib import Path

import numpy as np

from railhunt.linear import march, newton
from railhunt.linear.analysis import Workspace
from railhunt.model import kernels
from railhunt.model.params import KMH, Parameters


def _sigint_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def spawn(args, **kwargs) -> subprocess.Popen:
    """``subprocess.Popen(args, **kwargs)`` with SIGINT at its default in the child.

    A test run started with SIGINT ignored (``nohup make test &``, a background job of a
    non-interactive shell) passes "ignore" on to its children, and Python then installs
    no KeyboardInterrupt handler: a test's Ctrl-C would not reach the command at all.
    Every test that sends a signal to a child process starts it here."""
    return subprocess.Popen(args, preexec_fn=_sigint_default, **kwargs)


def _proc_table() -> dict[int, tuple[int, str, int]]:
    """pid -> (ppid, state, start time) for every process, from /proc/PID/stat."""
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) "
        table[int(entry)] = (int(fields[1]), fields[0], int(fields[19]))
    return table


def descendants(pid: int) -> dict[int, int]:
    """Every process below ``pid``: pid -> start time (so a reused pid is not mistaken).
    Processes are found by pid, never by name."""
    table = _proc_table()
    children: dict[int, list[int]] = {}
    for p, (ppid, _, _) in table.items():
        children.setdefault(ppid, []).append(p)
    found, stack = {}, [pid]
    while stack:
        for c in children.get(stack.pop(), []):
            found[c] = table[c][2]
            stack.append(c)
    return found


def alive(procs: dict[int, int]) -> list[int]:
    """The processes of ``procs`` (pid -> start time, from :func:`descendants`) still
    running (a zombie is not)."""
    table = _proc_table()
    return [p for p, start in procs.items()
            if p in table and table[p][2] == start and table[p][1] != "Z"]


_RANGES = {"y": 0.01, "z": 0.05, "phi": 0.01, "psi": 0.005, "theta": 0.005}


def random_state(state_names, rng: np.random.Generator) -> np.ndarray:
    """Displacements within their physical ranges, rates up to 0.2 of them per second."""
    x = np.empty(len(state_names))
    for k, name in enumerate(state_names):
        base = name.split("_")[0]
        scale = _RANGES[base]
        if name.endswith("_dot"):
            scale *= 20.0
        x[k] = rng.uniform(-scale, scale)
    return x


#: ranges of Polach's parameters for random points (kS is drawn up to kA's range)
POLACH_RANGES = {"kA": (0.3, 1.0), "kS": (0.05, 0.3), "mu_ratio": (0.3, 1.0),
                 "mu_decay": (0.0, 1.0)}


def param_table() -> list[dict]:
    man = kernels.manifest()
    first = next(iter(man["modules"].values()))
    return first["params"]


def profile_table() -> np.ndarray:
    """The profile contact's table of S1002 on 60E1 with the default parameters (the
    part of ``p`` before the speed that ``--contact profile`` reads)."""
    global _PROFILE_TABLE
    if _PROFILE_TABLE is None:
        from railhunt.wheelrail.vehicle import ProfileContact
        _PROFILE_TABLE = Parameters(profile=ProfileContact()).contact_table().packed
    return _PROFILE_TABLE


_PROFILE_TABLE = None


def for_contact(p: np.ndarray, contact: str) -> np.ndarray:
    """``p`` with the S1002/60E1 table before the speed where ``contact`` is "profile"."""
    if contact != "profile":
        return p
    return np.concatenate([p[:-1], profile_table(), p[-1:]])


def interpreted(k: kernels.Kernels, kind: str):
    """The ``kind`` kernel of ``k`` (same calling convention) with its generated source run
    by Python, not compiled: numba's ``py_func`` of the function that holds its
    expressions (``_<kind>`` called with the law's index; ``<kind>_profile`` for the
    profile law, whose contact functions stay compiled). The same code as the compiled
    kernel, checked against it where both run, without the compile (10-20 s per heavy
    kernel of a 14 to 21-DOF model)."""
    module = importlib.import_module(f"generated.{k.name}")
    if k.contact == "profile":
        return _run_by_python(module, f"{kind}_profile")
    shared, law = _run_by_python(module, f"_{kind}"), module.CONTACTS.index(k.contact)

    def kernel(x, p, *rest):
        return shared(x, p, law, *rest)
    return kernel


def _run_by_python(module, name: str):
    """The Python function of compiled function ``name`` of ``module``, calling the
    Python functions of the module's wheelset kernels (``_wheelset_*``) too."""
    fn = getattr(module, name).py_func
    scope = dict(fn.__globals__)
    scope.update((key, value.py_func) for key, value in vars(module).items()
                 if key.startswith("_wheelset_"))
    return types.FunctionType(fn.__code__, scope, fn.__name__, fn.__defaults__)


def random_params(rng: np.random.Generator, tangent: bool = False,
                  contact: str = "tread") -> np.ndarray:
    """Every parameter within 0.5 to 1.5 of its default; speed 10 to 200 m/s; with
    ``contact="profile"`` the S1002/60E1 table before the speed (:func:`for_contact`)."""
    return for_contact(_random_params(rng, tangent), contact)


def _random_params(rng: np.random.Generator, tangent: bool) -> np.ndarray:
    p = []
    for entry in param_table():
        name, default = entry["name"], entry["default"]
        if name == "V":
            p.append(rng.uniform(10.0, 200.0))
        elif name == "kappa":
            p.append(0.0 if tangent else rng.uniform(-1e-3, 1e-3))
        elif name == "phise":
            p.append(0.0 if tangent else rng.uniform(-0.15, 0.15))
        elif name in POLACH_RANGES:  # Polach's law: within its valid ranges
            p.append(rng.uniform(*POLACH_RANGES[name]))
        elif default == 0.0:
            p.append(rng.uniform(0.0, 2e4))
        else:
            p.append(default * rng.uniform(0.5, 1.5))
    return np.array(p)


def default_params(V: float = 50.0) -> np.ndarray:
    p = []
    for entry in param_table():
        p.append(V if entry["name"] == "V" else entry["default"])
    return np.array(p)


def literal_signatures(dispatcher) -> list:
    """The compiled versions of a numba function that took a literal argument (numba
    compiles a called function once per literal value of an argument)."""
    from numba.core import types
    return [sig for sig in dispatcher.signatures
            if any(isinstance(t, types.Literal) for t in sig)]


def fd_jacobian(residual, x, p, h=1e-7) -> np.ndarray:
    """Central finite differences of ``residual`` at ``x``."""
    n = len(x)
    J = np.empty((n, n))
    fp, fm = np.empty(n), np.empty(n)
    for j in range(n):
        step = h * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += step
        xm[j] -= step
        residual(xp, p, fp)
        residual(xm, p, fm)
        J[:, j] = (fp - fm) / (2 * step)
    return J


def jacobian_mismatch(J, J_ref) -> float:
    """Largest entry error, relative to the size of its row of the reference."""
    scale = np.maximum(np.abs(J_ref).max(axis=1, keepdims=True), 1e-12)
    return float(np.max(np.abs(J - J_ref) / scale))


def random_design(rng: np.random.Generator):
    """``(dof, creep, params)``: a suspension design over the figures' ranges (Kpx, Kpy,
    Csx, Ksx, Ksz, Csz), on the Appendix curve or (30 %) tangent track."""
    params = {"Kpx": float(rng.uniform(1e5, 3e6)), "Kpy": float(10 ** rng.uniform(4.7, 6.3)),
              "Csx": float(10 ** rng.uniform(3, 5)), "Ksx": float(10 ** rng.uniform(3.7, 5.7)),
              "Ksz": float(10 ** rng.uniform(4.7, 6.3)), "Csz": float(10 ** rng.uniform(3.7, 5.3))}
    if rng.random() < 0.3:
        params.update(R=float("inf"), phise=0.0)
    return int(rng.choice([6, 14, 20])), str(rng.choice(["linear", "nonlinear"])), params


def table_design(rng: np.random.Generator):
    """A design drawn across the vehicle's parameter table: every physical parameter
    log-uniform from half to twice its default (those whose default is 0 uniform to
    2e4 N s/m), a curve of 2000 to 10000 m with 0 to 0.15 rad of cant or a tangent."""
    from railhunt.model.params import SETUP, table
    params = {}
    for name, info in table().items():
        if name in ("R", "phise", "g", *SETUP):  # SETUP: not the vehicle's parameters
            continue
        if name in POLACH_RANGES:
            params[name] = float(rng.uniform(*POLACH_RANGES[name]))
        elif info.default == 0.0:
            params[name] = float(rng.uniform(0.0, 2e4))
        else:
            params[name] = float(info.default * 2.0 ** rng.uniform(-1.0, 1.0))
    if rng.random() < 0.3:
        params.update(R=float("inf"), phise=0.0)
    else:
        params.update(R=float(rng.uniform(2000.0, 10000.0)), phise=float(rng.uniform(0, 0.15)))
    return int(rng.choice(kernels.DOFS)), str(rng.choice(kernels.CREEPS)), params


def dense_compiled(dof, creep, params):
    """The margin's sign changes on a 1 km/h scan from 10 to 700 km/h, each equilibrium
    continued from the one before (railhunt.linear.march.margins, compiled): ``(crossings
    midway between the speeds, last speed analysed)``, or ``(None, None)`` where there
    is no equilibrium at 10 km/h."""
    ws = Workspace(kernels.load(dof, creep))
    P = np.ascontiguousarray(Parameters(params).vector(10.0 * KMH))
    speeds = np.arange(10.0, 701.0, 1.0)
    m = np.empty(speeds.size)
    count = march.margins(newton.kernels(ws.k), P, ws.k.n_coords, float(P[ws.g_index]),
                          speeds, ws.block_index, ws.block_offsets, m, ws.flange)
    if count == 0:
        return None, None
    up = np.flatnonzero((m[1:count] > 0) != (m[:count - 1] > 0))
    return list(speeds[up + 1] - 0.5), speeds[count - 1] if count < speeds.size else 700.0


def missed_crossings(r, dense_scan) -> list[float]:
    """The crossings of a dense scan (``(crossings, last speed analysed)``) below where
    either march lost the branch that are not within 0.51 km/h of one the search's
    result ``r`` found."""
    dense, last = dense_scan
    found = sorted([iv.start_kmh for iv in r.intervals if not iv.from_range_start]
                   + [iv.end_kmh for iv in r.intervals if iv.end_kmh is not None])
    top = min(last, r.equilibrium_lost_kmh or np.inf) - 1.0
    return [b for b in dense
            if b < top and min([abs(a - b) for a in found] or [np.inf]) > 0.51]


def record_pool_sizes(monkeypatch) -> list:
    """The ``max_workers`` of every ProcessPoolExecutor made from now on, in order."""
    from concurrent.futures import ProcessPoolExecutor
    sizes = []
    real_init = ProcessPoolExecutor.__init__

    def recording_init(self, max_workers=None, *args, **kwargs):
        sizes.append(max_workers)
        real_init(self, max_workers, *args, **kwargs)

    monkeypatch.setattr(ProcessPoolExecutor, "__init__", recording_init)
    return sizes
