"""The kernels' cache follows the sources they were built from (granfrac.jit).

A small package of two modules, a helper inlined into a cached kernel of the other, is run in
fresh interpreters: an edit of the helper must reach the kernel (Numba alone would load the
old code from its cache), an edit of a module the kernel does not import must leave it cached.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import granfrac
from granfrac import jit
from granfrac.nscd import solver

PACKAGE = Path(granfrac.__file__).parent

RUN = """
import sys
from pathlib import Path
sys.path.insert(0, {folder!r})
from granfrac.jit import follow_sources
follow_sources(Path({folder!r}) / "toy")
from toy.kernel import doubled
print(doubled(), sum(doubled.stats.cache_hits.values()))
"""


def _write(path: Path, source: str) -> None:
    path.write_text(textwrap.dedent(source))


@pytest.fixture
def toy(tmp_path):
    """A package ``toy``: kernel.doubled() = 2 * helper.value(), inlined; other.py unused."""
    package = tmp_path / "toy"
    package.mkdir()
    _write(package / "__init__.py", "")
    _write(package / "helper.py", """
        from numba import njit

        @njit(inline="always")
        def value():
            return 1
    """)
    _write(package / "kernel.py", """
        from numba import njit

        from toy.helper import value

        @njit(cache=True)
        def doubled():
            return 2 * value()
    """)
    _write(package / "other.py", "LIMIT = 1\n")
    return tmp_path


def _doubled(folder: Path) -> tuple[int, int]:
    """doubled() in a new interpreter, and how many of its versions came from the cache."""
    env = {**os.environ, "PYTHONPATH": str(PACKAGE.parent),
           "NUMBA_CACHE_DIR": str(folder / "cache")}
    out = subprocess.run([sys.executable, "-c", RUN.format(folder=str(folder))], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    return int(out[0]), int(out[1])


def test_an_edit_of_an_inlined_helper_reaches_the_cached_kernel(toy):
    assert _doubled(toy) == (2, 0)  # compiled, then cached
    assert _doubled(toy) == (2, 1)  # from the cache
    helper = toy / "toy" / "helper.py"
    helper.write_text(helper.read_text().replace("return 1", "return 5"))
    assert _doubled(toy) == (10, 0)  # compiled again: Numba's own stamp would give (2, 1)
    assert _doubled(toy) == (10, 1)


def test_an_edit_of_a_module_the_kernel_does_not_import_keeps_it_cached(toy):
    assert _doubled(toy) == (2, 0)
    (toy / "toy" / "other.py").write_text("LIMIT = 2\n")
    assert _doubled(toy) == (2, 1)


def test_the_imports_followed_are_those_of_the_code_relative_ones_too(tmp_path):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    for name in ("__init__.py", "sub/__init__.py", "sub/a.py", "sub/b.py", "c.py", "d.py"):
        (package / name).write_text("")
    (package / "sub" / "a.py").write_text(
        "from . import b\nfrom ..c import X\n\ndef f():\n    import pkg.d\n")
    found = jit.imported_files(package / "sub" / "a.py", package)
    assert found == {package / n for n in ("__init__.py", "sub/__init__.py", "sub/b.py", "c.py",
                                           "d.py")}


def test_the_digest_of_the_solver_covers_the_rows_it_inlines_and_not_the_report():
    solver_file = Path(solver.__file__).resolve()
    closure = jit.depended_files(solver_file, PACKAGE.resolve())
    assert PACKAGE.resolve() / "nscd" / "local.py" in closure
    assert PACKAGE.resolve() / "nscd" / "bonds.py" in closure
    assert not any("report" in file.parts for file in closure)


def test_every_cached_kernel_of_the_package_carries_the_digest():
    locator = solver.solve_interactions._cache._impl.locator
    numba_stamp, digest = locator.get_source_stamp()
    assert digest == jit.sources_digest(Path(solver.__file__).resolve(), PACKAGE.resolve())


def test_every_module_takes_njit_from_granfrac_jit():
    """A kernel declared with numba's own njit would escape the digest."""
    direct = []
    for path in PACKAGE.rglob("*.py"):
        if path.name == "jit.py":
            continue
        for node in ast.walk(ast.parse(path.read_bytes())):
            if isinstance(node, ast.ImportFrom) and node.module == "numba":
                if {"njit", "jit", "prange"} & {alias.name for alias in node.names}:
                    direct.append(path.name)
    assert direct == []

