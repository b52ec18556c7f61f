"""Shared set-up of the tests: their helpers on the path, and how ``make test`` shares
them out between its worker processes (``pytest -n auto --dist loadgroup``).

Each test whose id names a model (``dof20_nonlinear``, ``dof6_linear_consistent``, as the
parametrised tests of the kernels do) is grouped with every other test of that model,
whatever its file, so one worker compiles the model (the workers share numba's cache
on disk, and a model compiled by two workers at once would cost twice); every other
test is grouped with the tests of its file, so tests that share a fixture or a resource
of their module never run at the same time. Without xdist the markers do nothing.

The groups run in the order of the items (``make test`` passes ``--no-loadscope-reorder``;
xdist would order them by their number of tests, which put the benchmarks' single test,
3.5 minutes from an empty cache, last, with the other worker idle): the groups of
:data:`FIRST` (35 s to 3.5 min each from an empty cache) first, then the others by
their number of tests, so that what is left at the end is small.

Each test and each fixture function runs above a frame that holds a large chunk of
CPython's frame stack (:func:`_reserved`): CPython 3.11 maps a 16 KiB chunk for the
frames beyond the current one and unmaps it as soon as the frame at its base returns,
so a loop that calls across a chunk's boundary maps and unmaps one on every call
(CPython gh-142183, fixed in 3.13). Under pytest's frames numba's compiles did so:
790,000 pairs of mmap and munmap to compile one 14-DOF model's kernels, a third of the
kernel tests' CPU time spent in the operating system.
"""

import contextlib
import functools
import inspect
import re
import sys
from collections import Counter
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

_MODEL = re.compile(r"dof(\d+)[_-](linear|nonlinear|polach)([_-]consistent)?")


#: the groups that take longest from an empty cache, longest first (seconds of one worker,
#: a fresh clone's make test on 2 cores: 210, 75, 70, 55, 55, 50, 45, 35)
FIRST = ("tests/test_bench.py", "tests/test_audit.py", "tests/test_coldstart.py",
         "dof6_polach", "tests/test_derivation.py", "tests/test_distributed.py",
         "tests/test_figures.py", "tests/test_flange_cycles.py")


def pytest_collection_modifyitems(config, items):
    groups = []
    for item in items:
        found = _MODEL.search(item.nodeid.partition("[")[2])
        group = (f"dof{found[1]}_{found[2]}{'_consistent' if found[3] else ''}" if found
                 else item.nodeid.partition("::")[0])
        item.add_marker(pytest.mark.xdist_group(group))
        groups.append(group)
    if not getattr(config.option, "loadgroup", False):  # not an xdist worker of make test
        return
    size = Counter(groups)
    rank = {g: k for k, g in enumerate(FIRST)}
    order = sorted(range(len(items)), key=lambda i: (rank.get(groups[i], len(FIRST)),
                                                     -size[groups[i]], groups[i], i))
    items[:] = [items[i] for i in order]


#: frame-stack slots the reserving frame takes: 131,100 of 8 bytes make CPython allocate
#: it a chunk of 2 MiB (the size doubles from 16 KiB), with about 1 MiB left above it
_RESERVED_SLOTS = 131_100
_namespace: dict = {}
exec(compile("def _reserve(call):\n    if False:\n        "
             + " = ".join(f"v{i}" for i in range(_RESERVED_SLOTS)) + " = None\n"
             "    return call()\n", "<frame-stack reserve>", "exec"), _namespace)
_reserve = _namespace["_reserve"]


def _reserved(function):
    """``function`` called above the reserving frame (a generator function as it is:
    its body runs where pytest resumes it)."""
    if inspect.isgeneratorfunction(function) or inspect.iscoroutinefunction(function):
        return function

    @functools.wraps(function)
    def call(*args, **kwargs):
        return _reserve(lambda: function(*args, **kwargs))
    return call


@contextlib.contextmanager
def _reserving(owner, name: str):
    """``owner.name`` (the function pytest is about to call) reserved while it runs."""
    original = getattr(owner, name)
    setattr(owner, name, _reserved(original))
    try:
        yield
    finally:
        setattr(owner, name, original)


@pytest.hookimpl(wrapper=True)
def pytest_pyfunc_call(pyfuncitem):
    with _reserving(pyfuncitem, "obj"):
        return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_fixture_setup(fixturedef, request):
    with _reserving(fixturedef, "func"):
        return (yield)
