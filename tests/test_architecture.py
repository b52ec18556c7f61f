"""The package's layout: rooms by stage, arrows pointing down, no import circle.

Read from the sources with :mod:`ast` (every import, also those inside functions), so
the check needs no import of railhunt and cannot be fooled by lazy imports.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "railhunt"
#: the rooms, lowest first: a module imports only from its own room or rooms below it
ROOMS = ("model", "wheelrail", "linear", "nonlinear", "studies", "report", "figures")
#: modules of the command layer inside a room (``python -m railhunt.figures``: its
#: package, which offers ``main``, and the command)
ROOM_COMMANDS = {"railhunt.figures", "railhunt.figures.command", "railhunt.figures.__main__"}
#: lines: a module past this holds two jobs
MAX_LINES = 600


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The railhunt modules ``path`` imports (a name imported from a package counts as
    that submodule where one exists)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        found |= {n for n in names if n in modules}
    # a module's own packages are loaded before it whatever it imports: not an arrow
    name = _module_name(path).split(".")
    return found - {".".join(name[:i]) for i in range(1, len(name) + 1)}


def _room(name: str) -> str | None:
    """The room of a module, or None for the command layer (the top-level modules)."""
    if name in ROOM_COMMANDS:
        return None
    parts = name.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in ROOMS) else None


MODULES = _modules()
GRAPH = {name: _imports(path, MODULES) for name, path in MODULES.items()}


def test_every_subpackage_is_a_known_room():
    rooms = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert rooms <= set(ROOMS), f"a sub-package that is not a room of ROOMS: {rooms - set(ROOMS)}"


@pytest.mark.parametrize("name", sorted(n for n in GRAPH if _room(n)))
def test_a_room_imports_only_from_rooms_below_it(name):
    rank = ROOMS.index(_room(name))
    up = sorted(d for d in GRAPH[name] if _room(d) is None or ROOMS.index(_room(d)) > rank)
    assert not up, f"{name} (room {_room(name)}) imports from above it: {up}"


def test_commands_do_not_import_commands():
    commands = {n for n in GRAPH if _room(n) is None and n != "railhunt"}
    # the command-line plumbing, and the figures command's own package
    plumbing = {"railhunt.cli", "railhunt.figures", "railhunt.figures.command"}
    for name in sorted(commands):
        other = sorted(GRAPH[name] & (commands - plumbing - {name}))
        assert not other, f"the command {name} imports the command modules {other}"


def test_no_import_circle():
    state: dict[str, int] = {}

    def visit(name, path):
        state[name] = 1
        for dep in sorted(GRAPH[name]):
            if state.get(dep) == 1:
                cycle = path[path.index(dep):] + [dep] if dep in path else [name, dep]
                pytest.fail("import circle: " + " -> ".join(cycle))
            if dep not in state:
                visit(dep, path + [dep])
        state[name] = 2

    for name in sorted(GRAPH):
        if name not in state:
            visit(name, [name])


def test_the_graph_is_read():
    """The reader sees real imports (a check that finds nothing cannot fail)."""
    assert "railhunt.model.kernels" in GRAPH["railhunt.linear.analysis"]
    assert "railhunt.linear.search" in GRAPH["railhunt.critical"]


@pytest.mark.parametrize("name", sorted(GRAPH))
def test_no_module_is_too_long(name):
    lines = len(MODULES[name].read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{name} has {lines} lines (at most {MAX_LINES}: one job each)"


def test_the_python_api_is_listed_in_one_place_and_imports():
    import importlib

    import railhunt
    assert set(railhunt.__all__) == set(railhunt.API)
    for name, module in railhunt.API.items():
        obj = getattr(railhunt, name)
        assert obj is getattr(importlib.import_module(module), railhunt._ALIASES.get(name, name))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        railhunt.nothing  # noqa: B018
    # ``from railhunt import X`` takes the API's X over a module X: no name may be both
    modules = {n.split(".")[1] for n in GRAPH if n.count(".") >= 1}
    assert not set(railhunt.API) & modules, set(railhunt.API) & modules


def test_the_import_paths_the_readme_showed_keep_working():
    from railhunt.analysis import equilibrium, stability
    from railhunt.critical import critical_speed, scan
    from railhunt.hopf import Crossing
    from railhunt.linear import analysis, hopf, search
    from railhunt.model import params
    from railhunt.params import Parameters
    from railhunt.sensitivity import at_critical_speed, sensitivities
    assert (equilibrium, stability) == (analysis.equilibrium, analysis.stability)
    assert (critical_speed, scan) == (search.critical_speed, search.scan)
    assert Crossing is hopf.Crossing and Parameters is params.Parameters
    assert sensitivities.__module__ == at_critical_speed.__module__ == "railhunt.linear.sensitivity"
