"""The kernels' decorators, ``njit`` and ``prange``, with a cache that follows their sources.

Numba's cache (``cache=True``) keys a compiled kernel on the source of its own file only
(numba issue #1833): a kernel that inlines or calls a function of another module, or reads one
of its constants (a global is frozen into the code), is loaded after that module changed with
the old code built in. The granfrac kernels are built that way across modules (the sweep's
rows from ``nscd.local``, the slices from ``granfrac.slices``…), so an edit of a contact law
would go unseen until the cache was emptied by hand.

Importing this module makes every cached kernel of the granfrac package carry a second stamp
beside Numba's own: a digest of the sources of every granfrac module that its file imports,
directly or through others (their package ``__init__`` files included). An edit of any of them
compiles the kernel again; an edit elsewhere leaves it cached. Where the cache lives is
Numba's choice, as before (``NUMBA_CACHE_DIR``, else ``__pycache__`` beside the file). Every
granfrac module takes its ``njit`` and ``prange`` from here, so that the stamp is in place
before its kernels are declared.
"""

from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path

from numba import njit, prange
from numba.core import caching

__all__ = ["njit", "prange", "depended_files", "follow_sources", "imported_files",
           "sources_digest"]

# The class that picks a kernel's cache locator (named _CacheImpl in older Numba releases):
# private to Numba, so a release without either name leaves the kernels to Numba's own stamp
# (tests/test_jit.py then fails) rather than stop granfrac at import.
_CACHE_IMPL = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
_PACKAGES: list[Path] = []  # the package folders whose kernels get the stamp


def _module_name(path: Path, root: Path) -> list[str]:
    """The dotted name of a module file of the package in folder ``root``, as parts."""
    parts = [root.name, *path.relative_to(root).with_suffix("").parts]
    return parts[:-1] if parts[-1] == "__init__" else parts


def _module_file(parts: list[str], root: Path) -> Path | None:
    """The file of the module or package of dotted name ``parts`` in ``root``'s package, if
    there is one."""
    if not parts or parts[0] != root.name:
        return None
    base = root.joinpath(*parts[1:])
    candidates = [base.with_suffix(".py")] if len(parts) > 1 else []
    return next((file for file in candidates + [base / "__init__.py"] if file.is_file()), None)


@functools.lru_cache(maxsize=None)
def imported_files(path: Path, root: Path) -> frozenset[Path]:
    """The files of the package in ``root`` that the module ``path`` imports itself (anywhere
    in its code), with the ``__init__`` of each package on the way: ``from a.b import c``
    counts a, a.b and a.b.c where they are modules."""
    own = _module_name(path, root)
    package = own if path.name == "__init__.py" else own[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_bytes(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name.split(".") for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = base + (node.module.split(".") if node.module else [])
            names = [module] + [module + [alias.name] for alias in node.names]
        else:
            continue
        for name in names:
            for end in range(1, len(name) + 1):
                file = _module_file(name[:end], root)
                if file is not None and file != path:
                    found.add(file)
    return frozenset(found)


def depended_files(path: Path, root: Path) -> set[Path]:
    """The files of ``root``'s package that ``path`` depends on through its imports
    (``imported_files`` followed to the end), the file itself left out."""
    seen: set[Path] = set()
    waiting = [path]
    while waiting:
        for file in imported_files(waiting.pop(), root):
            if file not in seen:
                seen.add(file)
                waiting.append(file)
    seen.discard(path)
    return seen


@functools.lru_cache(maxsize=None)
def sources_digest(path: Path, root: Path) -> str:
    """SHA-256 of the sources of the ``depended_files`` of ``path``, each with its place in
    the package (the file's own source is Numba's stamp)."""
    digest = hashlib.sha256()
    for file in sorted(depended_files(path, root)):
        digest.update(file.relative_to(root).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(file.read_bytes()).digest())
    return digest.hexdigest()


class _SourcesLocator(getattr(caching, "_CacheLocator", object)):
    """Numba's own locator for a kernel of a followed package, its stamp extended by the
    digest of the modules the kernel's file depends on."""

    def __init__(self, inner, digest: str) -> None:
        self._inner = inner
        self._digest = digest
        self._py_file = getattr(inner, "_py_file", None)  # Numba's warnings read it

    def ensure_cache_path(self):
        self._inner.ensure_cache_path()

    def get_cache_path(self):
        return self._inner.get_cache_path()

    def get_source_stamp(self):
        return self._inner.get_source_stamp(), self._digest

    def get_disambiguator(self):
        return self._inner.get_disambiguator()

    @classmethod
    def from_function(cls, py_func, py_file):
        path = Path(py_file).resolve()
        root = next((root for root in _PACKAGES if root in path.parents), None)
        if root is None:
            return None
        for locator_class in _CACHE_IMPL._locator_classes:
            if locator_class is not cls:
                inner = locator_class.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner, sources_digest(path, root))
        return None


def follow_sources(package_dir: Path) -> None:
    """Stamp the cached kernels declared from now on in the package of folder
    ``package_dir`` with the digest of the modules they depend on (see the module's text)."""
    root = Path(package_dir).resolve()
    if root not in _PACKAGES:
        _PACKAGES.append(root)
    if _CACHE_IMPL is not None and _SourcesLocator not in _CACHE_IMPL._locator_classes:
        _CACHE_IMPL._locator_classes.insert(0, _SourcesLocator)


follow_sources(Path(__file__).parent)
