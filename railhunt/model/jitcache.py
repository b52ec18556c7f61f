"""Where numba keeps railhunt's compiled code, and when that code is stale.

numba caches each compiled function beside its source (``__pycache__``) and renews it
when that one source file changes. railhunt's compiled algorithms take code and
constants from other files (``railhunt.linear.newton._newton`` is compiled into
the Hopf system's entry points, the tolerances of ``railhunt.linear.newton`` into the
march), and a
cache that checked only the defining file would keep the old code after an upgrade
that changed just one of them: wrong results, silently. So railhunt gives numba its
own cache locators (numba's ``NUMBA_CACHE_LOCATOR_CLASSES`` setting, for railhunt's
files only; every other file keeps numba's defaults):

- **stale code**: the stamp of a cached function of ``railhunt/`` is its file's
  content hash together with a hash of every railhunt source with compiled code and of
  the railhunt modules those import names from (:func:`compiled_sources`); a change to
  any of them recompiles the algorithms. A generated module's stamp is its file's
  together with a hash of the railhunt modules it imports names from (the profile law's
  table reader, :mod:`railhunt.model.contactfn`, is compiled into its kernels), and
  nothing else: a change to the algorithms leaves the kernels cached.
- **where**: ``NUMBA_CACHE_DIR`` if set and writable, else ``__pycache__`` beside the
  sources, else numba's user-wide cache folder (a read-only checkout), else, with one
  warning line on stderr, a temporary folder removed at exit: the code is then
  compiled again by every run, never wrong and never a traceback.

:func:`install` puts the locators in place; the modules with compiled code call it
before they define any (:mod:`railhunt.model.compiled`, and :func:`railhunt.model.kernels.load`
before it imports a generated module).
"""

from __future__ import annotations

import atexit
import hashlib
import os
import re
import shutil
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

from numba.core import caching, config

PACKAGE_DIR = Path(__file__).resolve().parents[1]
GENERATED_DIR = PACKAGE_DIR.parent / "generated"
#: numba's own locators, after railhunt's (for every file that is not railhunt's)
NUMBA_LOCATORS = ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator",
                  "IPythonCacheLocator", "ZipCacheLocator")
#: numba's names that define compiled code, as a source imports them
_DEFINERS = {"njit", "jit", "cfunc", "vectorize", "guvectorize", "register_jitable",
             "overload", "overload_method", "overload_attribute", "intrinsic", "jitclass"}
#: railhunt's own wrappers that compile the functions given to them (a file's entry points)
_OWN_DEFINERS = {"_entry", "_on_first_call"}
_NUMBA_IMPORT = re.compile(r"^[ \t]*from numba(?:\.\w+)* import (\([^)]*\)|[^\n]*)", re.M)
_IMPORTS = re.compile(r"^[ \t]*from (railhunt(?:\.\w+)*) import (\([^)]*\)|[^\n]*)", re.M)
_GENERATED_IMPORTS = re.compile(r"^[ \t]*from generated\.(\w+) import", re.M)


def _within(path: Path, folder: Path) -> bool:
    try:
        path.relative_to(folder)
        return True
    except ValueError:
        return False


def _module_file(name: str) -> Path | None:
    """The source of railhunt module ``name`` (``railhunt.linear.march``), if it is one."""
    parts = name.split(".")[1:]
    for candidate in (PACKAGE_DIR.joinpath(*parts).with_suffix(".py"),
                      PACKAGE_DIR.joinpath(*parts, "__init__.py")):
        if parts and candidate.is_file():
            return candidate
    return None


def _defines_compiled(text: str) -> bool:
    """Whether a source imports one of numba's decorators of compiled code, or one of
    railhunt's wrappers of them (:data:`_OWN_DEFINERS`: the functions of a file that
    uses one are compiled, by the wrapper's module); a file that only listens to numba's
    events or sets up its cache has none."""
    return (any(_DEFINERS & set(re.findall(r"\w+", names))
                for names in _NUMBA_IMPORT.findall(text))
            or any(_OWN_DEFINERS & set(re.findall(r"\w+", names))
                   for _, names in _IMPORTS.findall(text)))


@lru_cache(maxsize=1)
def compiled_sources() -> tuple[Path, ...]:
    """The railhunt sources whose content ends up in compiled code: every file of the
    package that defines compiled functions (imports ``njit``, ``overload``... from
    numba), and every railhunt module such a file imports names from (a constant
    imported from ``railhunt.linear.newton`` is compiled in as a value)."""
    files = [f for f in sorted(PACKAGE_DIR.rglob("*.py")) if "__pycache__" not in f.parts]
    found = {f for f in files if _defines_compiled(f.read_text(encoding="utf-8"))}
    for f in sorted(found):
        found |= _imported(f)
    return tuple(sorted(found))


def _imported(source: Path) -> set[Path]:
    """The railhunt files ``source`` imports names from (a module, or the module a name
    of ``from railhunt.x import name`` is), and the generated modules it imports names
    from (a model's wheelset kernels)."""
    found: set[Path] = set()
    text = source.read_text(encoding="utf-8")
    for module, names in _IMPORTS.findall(text):
        targets = [module] + [f"{module}.{n}" for n in re.findall(r"\w+", names)]
        found.update(t for t in map(_module_file, targets) if t is not None)
    found.update(path for path in (GENERATED_DIR / f"{name}.py"
                                   for name in _GENERATED_IMPORTS.findall(text))
                 if path.is_file())
    return found


def _hash(files) -> str:
    """One hash of railhunt's and generated ``files`` (names and contents)."""
    h = hashlib.sha256()
    for f in files:
        h.update(f.relative_to(PACKAGE_DIR.parent).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()


@lru_cache(maxsize=1)
def group_hash() -> str:
    """One hash of :func:`compiled_sources` (names and contents)."""
    return _hash(compiled_sources())


@lru_cache(maxsize=None)
def imports_hash(py_file: str) -> str:
    """One hash of the railhunt and generated modules ``py_file`` (a generated module)
    imports names from, and of those their own imports name (compiled into its kernels:
    the profile law's table reader, a model's wheelset kernels)."""
    found: set[Path] = set()
    todo = [Path(py_file)]
    while todo:
        new = _imported(todo.pop()) - found
        found |= new
        todo += sorted(new)
    return _hash(sorted(found))


def ours(py_file) -> bool:
    """Whether ``py_file`` is a railhunt source or a generated module."""
    path = Path(py_file).resolve()
    return _within(path, PACKAGE_DIR) or _within(path, GENERATED_DIR)


class _Railhunt:
    """What railhunt's locators add to numba's: only railhunt's files, and the stamp."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if not ours(py_file):
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self):
        own = super().get_source_stamp()
        path = Path(self._railhunt_file).resolve()
        if _within(path, PACKAGE_DIR):
            return own, group_hash()
        return own, imports_hash(str(path))

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._railhunt_file = py_file


class UserProvided(_Railhunt, caching.UserProvidedCacheLocator):
    """``NUMBA_CACHE_DIR``, where it is set and writable."""


class InTree(_Railhunt, caching.InTreeCacheLocator):
    """``__pycache__`` beside the source, where it is writable."""


class UserWide(_Railhunt, caching.UserWideCacheLocator):
    """numba's user-wide cache folder (``~/.cache/numba``), for a read-only checkout."""


_TEMPORARY: list[str] = []


def _temporary_root() -> str:
    if not _TEMPORARY:
        root = tempfile.mkdtemp(prefix="railhunt-numba-")
        _TEMPORARY.append(root)
        pid = os.getpid()
        # only the process that made it removes it (worker processes share it)
        atexit.register(lambda: os.getpid() == pid and shutil.rmtree(root, ignore_errors=True))
        user_wide = caching.UserWideCacheLocator(_probe, __file__).get_cache_path()
        # one line on stderr, as the commands' warnings: the locators are set up while
        # modules are imported, before a command's warning handling is in place
        print("warning: no folder for numba's cache can be written (NUMBA_CACHE_DIR, "
              f"__pycache__ beside the sources, {Path(user_wide).parent}): compiled code "
              "is kept for this run only, so every run compiles it again; set "
              "NUMBA_CACHE_DIR to a writable folder", file=sys.stderr, flush=True)
    return _TEMPORARY[0]


def _probe():
    """A function for naming numba's user-wide cache folder in a message."""


class Temporary(_Railhunt, caching.UserProvidedCacheLocator):
    """The last resort: a folder of this run, removed at exit (with a warning)."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._railhunt_path = os.path.join(_temporary_root(),
                                           self.get_suitable_cache_subpath(py_file))

    def get_cache_path(self):
        return self._railhunt_path

    @classmethod
    def from_function(cls, py_func, py_file):
        if not ours(py_file):
            return None
        try:
            self = cls(py_func, py_file)
            self.ensure_cache_path()
        except OSError:
            return None
        return self


LOCATORS = tuple(f"{__name__}.{c.__name__}" for c in (UserProvided, InTree, UserWide, Temporary))


def install() -> None:
    """Put railhunt's locators first in numba's list (idempotent; a list the user set
    with ``NUMBA_CACHE_LOCATOR_CLASSES`` follows them)."""
    from railhunt.model import compilenotice  # a command's notice, now numba is in
    compilenotice.listen()
    current = [c.strip() for c in (config.CACHE_LOCATOR_CLASSES or "").split(",") if c.strip()]
    if current[:len(LOCATORS)] == list(LOCATORS):
        return
    rest = [c for c in current if c not in LOCATORS] or list(NUMBA_LOCATORS)
    config.CACHE_LOCATOR_CLASSES = ",".join(list(LOCATORS) + rest)
