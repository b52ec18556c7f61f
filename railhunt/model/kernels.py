"""The one place that loads generated kernels.

The manifest (``generated/manifest.json``) is checked once, before any generated
module is imported: the derivation sources must hash to the value the kernels were
generated from, and each module file must be the one the generator wrote. Anything
else is a :class:`StaleKernelsError` that says to run ``make generate``.

One generated module serves a model (size, creep, equations) with every contact law:
its kernels take the law as an argument, and each law has its own entry points
(``residual_tread``, ``residual_flange``, ...) with the calling convention below, so
the parameter vector ``p`` is the same whatever the contact, and a process that uses
both laws of a model compiles each kernel once.
"""

from __future__ import annotations

import importlib
import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np

from railhunt.model.sourcehash import (
    DERIVATION_DIR,
    GENERATED_DIR,
    file_hash,
    source_hash,
)

DOFS = (6, 14, 20, 21)
#: "linear": Kalker's forces; "nonlinear": the paper's heuristic saturation (17)-(19);
#: "polach": Polach's creep force law per wheel (docs/creep.md)
CREEPS = ("linear", "nonlinear", "polach")
EQUATIONS = ("paper", "consistent")
#: "tread": the paper's tread contact; "flange": with the dead-band lateral flange force
#: of each wheelset (docs/model.md, "Flange contact"); "profile": the contact functions
#: of real wheel and rail profiles, from a table in the parameter vector (docs/contact.md)
CONTACTS = ("tread", "flange", "profile")
#: the laws in which a wheelset beyond the flange clearance ``delta`` is inside the model
#: (the dead-band force or the profile's flange holds it)
FLANGE_INSIDE = ("flange", "profile")
REGENERATE = "run `make generate`"


class StaleKernelsError(RuntimeError):
    """generated/ is missing, damaged or out of date with derivation/."""


def check_manifest(generated_dir: Path = GENERATED_DIR,
                   derivation_dir: Path | None = DERIVATION_DIR) -> dict:
    """Read and verify the manifest of ``generated_dir``.

    Args:
        generated_dir: folder of the generated modules.
        derivation_dir: the derivation sources to compare with; skipped if None or
            absent (an installed copy without sources).

    Returns:
        The manifest.

    Raises:
        StaleKernelsError: with the reason and the fix.
    """
    path = generated_dir / "manifest.json"
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StaleKernelsError(f"{path} is missing: {REGENERATE}") from None
    except (OSError, ValueError) as exc:
        raise StaleKernelsError(f"{path} cannot be read ({exc}): {REGENERATE}") from None
    if derivation_dir is not None and derivation_dir.is_dir():
        current = source_hash(derivation_dir)
        if manifest.get("source_hash") != current:
            raise StaleKernelsError(
                "generated/ is stale: the derivation sources changed since the kernels "
                f"were generated (manifest {str(manifest.get('source_hash'))[:12]}, "
                f"sources {current[:12]}): {REGENERATE}")
    for name, entry in {**manifest.get("modules", {}), **manifest.get("wheelsets", {})}.items():
        module_path = generated_dir / entry["file"]
        if not module_path.is_file():
            raise StaleKernelsError(f"{module_path} is missing: {REGENERATE}")
        if file_hash(module_path) != entry["sha256"]:
            raise StaleKernelsError(
                f"{module_path} differs from what the generator wrote (edited by hand?): "
                f"{REGENERATE}")
    return manifest


@lru_cache(maxsize=1)
def manifest() -> dict:
    """The verified manifest of this repository's generated/ (checked once)."""
    return check_manifest()


@dataclass(frozen=True)
class Kernels:
    """The compiled kernels of one model and their descriptions.

    The kernels follow the calling convention of the generated modules (float64
    arrays; ``out`` is written, never allocated):

    - ``residual(x, p, out)``, ``jacobian(x, p, out)``, ``beta(x, p, out)``;
    - ``creep_norms(x, p, out)``: the norm of the Kalker forces of each wheel
      (:attr:`norm_names`); where one is 0 the model is not differentiable;
    - ``B(x, p, u, v, out)``, ``C(x, p, u, v, w, out)``: the second and third
      directional derivatives of f in the state (real directions; complex ones
      through :mod:`railhunt.model.forms`);
    - ``dfdp(x, p, out)``, ``djvdp(x, p, v, out)``: ``df/dp`` and ``d(J v)/dp``,
      shape (n_states, n_params), every kernel parameter.

    Numba compiles each kernel on its first call, so a caller pays only for the
    kernels it uses.
    """

    name: str
    dof: int
    creep: str
    equations: str
    state_names: tuple[str, ...]
    param_names: tuple[str, ...]
    creep_names: tuple[str, ...]
    norm_names: tuple[str, ...]
    residual: Callable
    jacobian: Callable
    beta: Callable
    creep_norms: Callable
    B: Callable
    C: Callable
    dfdp: Callable
    djvdp: Callable
    #: state indices of the diagonal blocks of the Jacobian's block-triangular form
    #: (its strongly connected components): the eigenvalues are those of the blocks
    blocks: tuple[np.ndarray, ...] = ()
    #: "tread", "flange" or "profile": with "flange" or "profile" a wheelset beyond the
    #: clearance is inside the model (the flange force or the profile's flange holds
    #: it), with "tread" it is outside it; "profile" reads its contact functions from
    #: the table that ``Parameters(profile=...)`` puts into ``p``
    contact: str = "tread"

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_coords(self) -> int:
        return len(self.state_names) // 2

    @property
    def kinematic_rows(self) -> int:
        """The leading rows of the residual that are ``dq/dt = qdot`` exactly: every
        model's state is ``[q; qdot]`` (derivation/model.py), so all of ``q``'s."""
        return self.n_coords


#: the kernels of a model, in the order of :class:`Kernels`' fields
KINDS = ("residual", "jacobian", "beta", "creep_norms", "B", "C", "dfdp", "djvdp")


def module_name(dof: int, creep: str, equations: str = "paper") -> str:
    """The generated module of a model (every contact law), e.g. ``dof20_nonlinear``."""
    return f"dof{dof}_{creep}" + ("" if equations == "paper" else f"_{equations}")


@lru_cache(maxsize=None)
def load(dof: int, creep: str, equations: str = "paper", contact: str = "tread") -> Kernels:
    """The kernels of the ``dof``-DOF model with ``creep`` creep, the ``equations``
    set ("paper": the printed suspension forces; "consistent": derived from energy) and
    the ``contact`` model ("tread": the paper's; "flange": with the flange force;
    "profile": on wheel and rail profiles, with the table in ``p``).

    Raises:
        ValueError: unknown ``dof``, ``creep``, ``equations`` or ``contact``.
        StaleKernelsError: generated/ is missing or stale.
    """
    if dof not in DOFS or isinstance(dof, bool):
        raise ValueError(f"unknown dof {dof!r}; choose from {', '.join(map(str, DOFS))}")
    if creep not in CREEPS:
        raise ValueError(f"unknown creep {creep!r}; choose from {', '.join(CREEPS)}")
    if equations not in EQUATIONS:
        raise ValueError(f"unknown equations {equations!r}; choose from {', '.join(EQUATIONS)}")
    if contact not in CONTACTS:
        raise ValueError(f"unknown contact {contact!r}; choose from {', '.join(CONTACTS)}")
    man = manifest()
    name = module_name(dof, creep, equations)
    entry = man["modules"].get(name)
    if entry is None or contact not in entry.get("contacts", ()):
        raise StaleKernelsError(f"generated/ has no module {name} with {contact} contact: "
                                f"{REGENERATE}")
    from railhunt.model import jitcache
    jitcache.install()  # numba's cache locators for the kernels, before the import
    module = importlib.import_module(f"generated.{name}")
    if (module.SOURCE_HASH != man["source_hash"] or list(module.STATE_NAMES) != entry["states"]
            or list(module.NORM_NAMES) != entry.get("creep_norms")
            or list(module.CONTACTS) != entry["contacts"]):
        raise StaleKernelsError(f"generated/{name}.py does not match the manifest: {REGENERATE}")
    kernels = [getattr(module, f"{kind}_{contact}") for kind in KINDS]
    pattern = module.JACOBIAN_PATTERN_PROFILE if contact == "profile" else module.JACOBIAN_PATTERN
    return Kernels(name, dof, creep, equations, tuple(module.STATE_NAMES), tuple(module.PARAM_NAMES),
                   tuple(module.CREEP_NAMES), tuple(module.NORM_NAMES), *kernels,
                   diagonal_blocks(pattern, module.N_STATES), contact)


def diagonal_blocks(pattern, n: int) -> tuple[np.ndarray, ...]:
    """The strongly connected components of the graph i -> j for each nonzero (i, j)."""
    # imported here: scipy.sparse is a fifth of railhunt's import time, which a command
    # refusing its input would pay for nothing
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    rows, cols = np.array(pattern, dtype=int).T
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    count, labels = connected_components(graph, directed=True, connection="strong")
    return tuple(np.flatnonzero(labels == c) for c in range(count))


def block_layout(blocks) -> tuple[np.ndarray, np.ndarray]:
    """The blocks' state indices end to end and where each block starts (with the total
    last), as compiled code takes the blocks (int64)."""
    index = np.ascontiguousarray(np.concatenate(blocks), dtype=np.int64)
    return index, np.cumsum([0] + [len(b) for b in blocks], dtype=np.int64)
