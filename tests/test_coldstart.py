"""The first run and numba's cache: stale compiled code is never used, a cache folder
that cannot be written costs a recompile (one warning), never a wrong result or a
traceback, and the line announcing a compile appears only when something compiles.

Each check runs railhunt from a copy of the repository in a temporary folder, with its
own numba cache, in a child process, on the 6-DOF linear model (its kernels and the
equilibrium solver compile in a few seconds).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from railhunt.model import compilenotice, jitcache
from railhunt.studies import warmup

REPO = Path(__file__).resolve().parents[1]
NOTICE = compilenotice.NOTICE
#: the start of a child's script: the names of the functions numba compiles, in compiles
LISTEN = """
from numba.core import event
compiles = []
class L(event.Listener):
    def on_start(self, ev): compiles.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev): pass
event.register("numba:compile", L())
"""
#: prints the Newton iterations of the 6-DOF linear equilibrium at 100 km/h and the
#: functions numba compiled for it and for the march's compiled scan (comma-separated;
#: "-" for none)
EQUILIBRIUM = LISTEN + """
from railhunt.model import kernels
from railhunt.linear import march
from railhunt.linear.analysis import Workspace, equilibrium
from railhunt.model.params import KMH, Parameters
eq = equilibrium(Workspace(kernels.load(6, "linear")), Parameters().vector(100 * KMH))
march.margins.compile()
print(eq.iterations, ",".join(compiles) or "-")
"""
SCAN = ["-m", "railhunt.scan", "--dof", "6", "--creep", "linear", "--speed-range", "100:120",
        "--step", "10", "--json"]


def _copy(dst: Path) -> Path:
    for name in ("railhunt", "generated", "derivation"):
        shutil.copytree(REPO / name, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


@pytest.fixture
def copy(tmp_path) -> Path:
    """The repository's sources in ``tmp_path/repo`` (no caches)."""
    return _copy(tmp_path / "repo")


def _run(copy: Path, args, **env) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    base.update(PYTHONPATH=str(copy), **env)
    return subprocess.run([sys.executable, *args], cwd=copy, env=base, capture_output=True,
                          text=True, timeout=900)


def test_a_change_in_another_source_recompiles_the_code_it_went_into(copy, tmp_path):
    """The march's compiled scan (railhunt/linear/march.py) compiles in the Newton
    solver and its tolerances from railhunt/linear/newton.py; numba's own check looks
    only at march.py. With railhunt's cache locators a changed newton.py recompiles the
    scan."""
    cache = str(tmp_path / "cache")
    first = _run(copy, ["-c", EQUILIBRIUM], NUMBA_CACHE_DIR=cache)
    assert first.returncode == 0, first.stderr
    iterations, compiles = _equilibrium(first)
    assert iterations > 0 and {"newton", "margins"} <= compiles
    again = _run(copy, ["-c", EQUILIBRIUM], NUMBA_CACHE_DIR=cache)
    assert _equilibrium(again) == (iterations, set())  # all loaded from the cache
    analysis = copy / "railhunt" / "linear" / "newton.py"
    text = analysis.read_text()
    assert "\nRESIDUAL_TOL = 1e-10\n" in text
    analysis.write_text(text.replace("\nRESIDUAL_TOL = 1e-10\n", "\nRESIDUAL_TOL = 1e300\n"))
    changed = _run(copy, ["-c", EQUILIBRIUM], NUMBA_CACHE_DIR=cache)
    iterations_now, compiles_now = _equilibrium(changed)
    assert iterations_now == 0  # converged at the start: the new tolerance is used
    assert {"newton", "margins"} <= compiles_now
    # the generated kernels import nothing from newton.py: they stay cached
    assert not compiles_now & {"residual_tread", "jacobian_tread", "_residual", "_jacobian"}


#: whether the 6-DOF linear model's residual on the profile law is finite without a table
#: in p, and the functions numba compiled for it ("-" for none)
PROFILE_RESIDUAL = LISTEN + """
import numpy as np
from railhunt.model import kernels
from railhunt.model.params import KMH, Parameters
k = kernels.load(6, "linear", contact="profile")
out = np.empty(k.n_states)
k.residual(np.zeros(k.n_states), Parameters().vector(100 * KMH), out)
print(bool(np.isfinite(out).all()), ",".join(compiles) or "-")
"""


def test_a_change_in_a_module_the_kernels_import_recompiles_them(copy, tmp_path):
    """The profile law's kernels compile in the table reader of
    railhunt/model/contactfn.py; numba's own check looks only at the generated module.
    With railhunt's cache locators a changed contactfn.py recompiles them."""
    cache = str(tmp_path / "cache")
    first = _run(copy, ["-c", PROFILE_RESIDUAL], NUMBA_CACHE_DIR=cache)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split()[0] == "False"  # no table in p: NaN
    assert "residual_profile" in first.stdout
    again = _run(copy, ["-c", PROFILE_RESIDUAL], NUMBA_CACHE_DIR=cache)
    assert again.stdout.split() == ["False", "-"]  # loaded from the cache
    reader = copy / "railhunt" / "model" / "contactfn.py"
    text = reader.read_text()
    marker = "return np.nan  # no table in p"
    assert marker in text
    reader.write_text(text.replace(marker, "return 0.0  # no table in p"))
    changed = _run(copy, ["-c", PROFILE_RESIDUAL], NUMBA_CACHE_DIR=cache)
    assert changed.returncode == 0, changed.stderr
    finite, compiled = changed.stdout.split()
    assert finite == "True" and "residual_profile" in compiled.split(",")


def _equilibrium(run: subprocess.CompletedProcess) -> tuple[int, set[str]]:
    assert run.returncode == 0, run.stderr
    iterations, names = run.stdout.split()
    return int(iterations), set() if names == "-" else set(names.split(","))


def _unwritable_caches(copy: Path, tmp_path: Path) -> dict:
    """An environment in which no cache folder can be made, even by root: each
    ``__pycache__`` of the copy is a file, and the user-wide cache folder lies under one."""
    for folder in (copy / "railhunt", copy / "generated", *(copy / "railhunt").glob("*/"),
                   *(copy / "railhunt").glob("*/*/")):
        (folder / "__pycache__").write_text("not a folder")
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder")
    return {"HOME": str(blocker / "home"), "XDG_CACHE_HOME": str(blocker / "cache"),
            "NUMBA_CACHE_DIR": str(blocker / "numba")}


@pytest.fixture(scope="module")
def read_only_scans(tmp_path_factory):
    """The scan run twice from a read-only checkout (every ``__pycache__`` a file), with
    an empty user-wide cache: (first run, second run, the user-wide cache folder)."""
    base = tmp_path_factory.mktemp("read-only")
    copy = _copy(base / "repo")
    for folder in (copy / "railhunt", copy / "generated", *(copy / "railhunt").glob("*/")):
        (folder / "__pycache__").write_text("not a folder")
    env = {"XDG_CACHE_HOME": str(base / "user-cache"), "HOME": str(base)}
    first = _run(copy, SCAN, **env)
    second = _run(copy, SCAN, **env)
    assert first.returncode == second.returncode == 0, first.stderr + second.stderr
    return first, second, base / "user-cache"


def test_no_writable_cache_folder_compiles_for_the_run_with_one_warning(copy, tmp_path,
                                                                         read_only_scans):
    reference = read_only_scans[0]  # the same scan with a cache
    env = _unwritable_caches(copy, tmp_path)
    temporary = tmp_path / "tmp"  # where the run's own cache goes (tempfile's TMPDIR)
    temporary.mkdir()
    run = _run(copy, SCAN, TMPDIR=str(temporary), **env)
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr
    assert json.loads(run.stdout) == json.loads(reference.stdout)
    warnings = [line for line in run.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "numba's cache" in warnings[0]
    assert "NUMBA_CACHE_DIR" in warnings[0]
    assert sum(NOTICE in line for line in run.stderr.splitlines()) == 1  # it compiled
    # its temporary cache is removed at exit, and no other folder could be written: the
    # next run compiles again, as this one did
    assert list(temporary.iterdir()) == []


def test_a_read_only_checkout_uses_the_user_wide_cache(read_only_scans):
    first, second, user_cache = read_only_scans
    assert not any(line.startswith("warning:") for line in first.stderr.splitlines())
    assert any(user_cache.rglob("*.nbi"))
    assert NOTICE in first.stderr and NOTICE not in second.stderr  # the second loads


def test_the_notice_is_on_stderr_once_and_only_for_a_cold_cache(read_only_scans):
    cold, warm, _ = read_only_scans
    assert [NOTICE in line for line in cold.stderr.splitlines()].count(True) == 1
    assert NOTICE not in warm.stderr and NOTICE not in cold.stdout
    assert json.loads(cold.stdout) == json.loads(warm.stdout)  # --json stdout is clean


#: imports every module of railhunt and prints the functions numba compiled ("-": none)
IMPORT_ALL = LISTEN + """
import importlib, pkgutil, railhunt
for m in pkgutil.walk_packages(railhunt.__path__, "railhunt."):
    if not m.name.endswith("__main__"):
        importlib.import_module(m.name)
print(",".join(compiles) or "-")
"""


def test_importing_railhunt_compiles_nothing(copy, tmp_path):
    """Every compiled function of railhunt, those with an explicit signature included
    (the integrator, the shooting flow, the collocation assembly), compiles at its first
    call, so a command compiles only what it calls: importing every module compiles
    nothing, even with an empty cache."""
    run = _run(copy, ["-c", IMPORT_ALL], NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["-"]


#: compiles the 6-DOF linear residual by a call (as warmup's plan does: argv[1] "call")
#: or takes its address as the compiled algorithms do, printing what numba compiled
BY_CALL_OR_ADDRESS = LISTEN + """
import sys
import numpy as np
from railhunt.model import kernels
from railhunt.model.compiled import kernels_of
from railhunt.model.params import KMH, Parameters
k = kernels.load(6, "linear")
if sys.argv[1] == "call":
    k.residual(np.zeros(k.n_states), Parameters().vector(100 * KMH), np.empty(k.n_states))
else:
    kernels_of(k, ("residual",))
print(",".join(compiles) or "-")
"""


@pytest.mark.parametrize("first", ["call", "address"])
def test_a_kernel_compiled_one_way_is_loaded_the_other(copy, tmp_path, first):
    """numba caches a function under the key it was compiled with: by a call the
    argument types, for an address (a compiled algorithm's argument) the whole
    signature unless railhunt asks for the argument types. A kernel compiled by
    warmup's plan (by a call) must load where the search takes its address, and the
    other way round."""
    cache = str(tmp_path / "cache")
    other = {"call": "address", "address": "call"}[first]
    compiled = _run(copy, ["-c", BY_CALL_OR_ADDRESS, first], NUMBA_CACHE_DIR=cache)
    assert compiled.returncode == 0, compiled.stderr
    assert "residual_tread" in compiled.stdout
    loaded = _run(copy, ["-c", BY_CALL_OR_ADDRESS, other], NUMBA_CACHE_DIR=cache)
    assert loaded.returncode == 0, loaded.stderr
    assert loaded.stdout.split() == ["-"]


def test_the_compiled_sources_include_what_compiled_code_imports():
    names = {p.relative_to(jitcache.PACKAGE_DIR).as_posix() for p in jitcache.compiled_sources()}
    # files with njit, overload, register_jitable..., and those whose entry points
    # railhunt's wrappers compile (_entry, _on_first_call), and what they import from
    assert {"linear/march.py", "linear/newton.py", "linear/hopfsystem.py", "linear/probes.py",
            "linear/foldsystem.py", "model/compiled.py", "nonlinear/integrate.py"} <= names
    assert "cli.py" not in names and "sweep.py" not in names
    assert jitcache.ours(jitcache.PACKAGE_DIR / "linear" / "march.py")
    assert jitcache.ours(jitcache.GENERATED_DIR / "dof6_linear.py")
    assert not jitcache.ours(Path(np.__file__))


def test_a_prepared_plan_is_loaded_without_compiling():
    """After :func:`warmup.prepare` (in worker processes where there are cores) every
    task of the plan loads from the cache: nothing is cold."""
    tasks = warmup.search_tasks([(6, "nonlinear", "paper", "tread"), (6, "linear", "paper", "flange")])
    warmup.prepare(tasks, quiet=True)
    assert warmup.cold(tasks) == []


def test_the_search_plan_has_every_entry_point_once_and_the_march_apart():
    tasks = [t for t in warmup.search_tasks([(6, "linear", "paper", "tread")]) if t.entries]
    entries = [e for t in tasks for e in t.entries]
    assert sorted(entries) == sorted(warmup.SEARCH_ENTRIES) and len(set(entries)) == len(entries)
    (march,) = [t for t in tasks if ("railhunt.linear.march", "march") in t.entries]
    assert not any(module.endswith(("hopfsystem", "foldsystem")) for module, _ in march.entries)


@pytest.mark.parametrize("creep", ["linear", "nonlinear"])
def test_the_search_plan_compiles_only_kernels_a_search_calls(creep):
    """The kernels a search of the plan's model calls (in a fresh process: loaded or
    compiled there) are exactly the plan's."""
    code = ("from railhunt.model import kernels\n"
            "from railhunt.linear.search import critical_speed\n"
            f"critical_speed(6, {creep!r})\n"
            f"k = kernels.load(6, {creep!r})\n"
            "print(','.join(kind for kind in kernels.KINDS if getattr(k, kind).signatures))")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    (task,) = [t for t in warmup.search_tasks([(6, creep, "paper", "tread")]) if t.model]
    assert set(done.stdout.strip().split(",")) == set(task.kinds)
