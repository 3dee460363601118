"""What every granfrac HDF5 file shares (DESIGN §5): provenance attributes, atomic writes,
checked opening, and the walls and struct-of-arrays helpers that several files use.

Every file carries ``granfrac_version``, ``format_version``, ``stage``, ``seed``, ``created``
(ISO-8601, UTC), ``config`` (the resolved config as YAML) and, when it was made from another
file, ``parent`` (that file's name) and ``parent_sha256``. A file is written to a temporary in
the same folder and renamed only when complete, so an interrupted or failed write never leaves
a half-written file nor clobbers the previous one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator

import h5py
import numpy as np

from granfrac import __version__
from granfrac.errors import InputFileError
from granfrac.state import Walls

FORMAT_VERSION = 1

_PROVENANCE = ("granfrac_version", "format_version", "stage", "seed", "created", "config",
               "parent", "parent_sha256")


@dataclass(frozen=True)
class Header:
    """The provenance attributes of a file."""

    stage: str
    format_version: int
    granfrac_version: str
    seed: int
    created: str
    config_yaml: str
    parent: str | None
    parent_sha256: str | None


@contextmanager
def atomic_write(path: str | Path, stage: str, config_yaml: str, seed: int,
                 parent: str | Path | None = None) -> Iterator[h5py.File]:
    """Yield an ``h5py.File`` open for writing; on success it replaces ``path`` at once.

    The file is written as ``.<name>.tmp-<pid>`` beside ``path`` (the folder is created if
    needed), flushed, synced and renamed. If the block raises, the temporary is deleted and
    ``path``, if it existed, is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as f:
            _write_provenance(f, stage, config_yaml, seed, parent)
            yield f
            f.flush()
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync(path.parent)


def open_stage(path: str | Path, stage: str) -> h5py.File:
    """Open a granfrac file read-only, checking that it is HDF5, of ``stage``, of a known format.

    Raises ``InputFileError`` naming the file for a missing file, a truncated or corrupt file, a
    file of another stage, or a newer ``format_version``. The caller closes the file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file (`granfrac {stage}` writes it)")
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise InputFileError(f"{path}: not a readable HDF5 file, truncated or corrupt "
                             f"({_first_line(err)})") from None
    try:
        _check_provenance(f, path, stage)
    except BaseException:
        f.close()
        raise
    return f


@contextmanager
def read_stage(path: str | Path, stage: str) -> Iterator[h5py.File]:
    """``open_stage`` as a context manager that closes the file and turns a failure to read
    its data (damage past the header) into ``InputFileError``."""
    f = open_stage(path, stage)
    try:
        yield f
    except OSError as err:
        raise InputFileError(f"{path}: cannot read its data, truncated or corrupt "
                             f"({_first_line(err)})") from None
    finally:
        f.close()


def read_header(f: h5py.File) -> Header:
    """The provenance attributes of an open file."""
    optional = {name: _plain(f.attrs[name]) if name in f.attrs else None
                for name in ("parent", "parent_sha256")}
    return Header(stage=require_attr(f, "stage"),
                  format_version=require_attr(f, "format_version"),
                  granfrac_version=require_attr(f, "granfrac_version"),
                  seed=require_attr(f, "seed"),
                  created=require_attr(f, "created"),
                  config_yaml=require_attr(f, "config"), **optional)


def read_attrs(path: str | Path, stage: str) -> tuple[Header, dict[str, Any]]:
    """The provenance and the stage's attributes of a granfrac file, without its datasets."""
    with read_stage(path, stage) as f:
        return read_header(f), stage_attrs(f)


def stage_attrs(f: h5py.File) -> dict[str, Any]:
    """The file's attributes other than provenance, as plain Python values."""
    return {name: _plain(value) for name, value in f.attrs.items() if name not in _PROVENANCE}


def write_stage_attrs(f: h5py.File, attrs: dict[str, Any], required: tuple[str, ...]) -> None:
    """Write a file's own attributes beside its provenance; ``ValueError`` if one of
    ``required`` is missing or a name would overwrite a provenance attribute. A list of strings
    is stored as an array of strings (an empty one too) and read back as a list."""
    missing = [name for name in required if name not in attrs]
    clashing = [name for name in attrs if name in _PROVENANCE]
    if missing or clashing:
        raise ValueError(f"{f.filename}: attributes missing: {missing or 'none'}; "
                         f"reserved for provenance: {clashing or 'none'}")
    f.attrs.update({name: _storable(value) for name, value in attrs.items()})


def require(group: h5py.Group, name: str) -> h5py.Dataset | h5py.Group:
    """``group[name]``, or ``InputFileError`` naming the file and the missing HDF5 path."""
    if name not in group:
        raise InputFileError(f"{group.file.filename}: missing HDF5 path "
                             f"{group.name.rstrip('/')}/{name}")
    return group[name]


def require_attr(obj: h5py.Group | h5py.Dataset, name: str) -> Any:
    """The attribute ``name`` of ``obj`` as a plain Python value, or ``InputFileError``."""
    if name not in obj.attrs:
        raise InputFileError(f"{obj.file.filename}: missing attribute '{name}' of HDF5 path "
                             f"{obj.name}")
    return _plain(obj.attrs[name])


def write_fields(group: h5py.Group, container: Any, names: tuple[str, ...]) -> None:
    """Write the named arrays of a struct-of-arrays container as datasets of ``group``."""
    for name in names:
        group.create_dataset(name, data=getattr(container, name))


def read_fields(group: h5py.Group, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Read the named datasets of ``group``, each required."""
    return {name: require(group, name)[()] for name in names}


def mismatched_rows(arrays: dict[str, np.ndarray], n: int) -> list[str]:
    """Names of the arrays whose first dimension is not ``n`` (one row per item)."""
    return [name for name, array in arrays.items() if np.ndim(array) == 0 or len(array) != n]


WALL_FIELDS = tuple(f.name for f in dataclasses.fields(Walls))


def write_walls(f: h5py.File, walls: Walls) -> None:
    """Write ``walls/point``, ``walls/normal``, ``walls/velocity`` and ``walls/active``."""
    write_fields(f.create_group("walls"), walls, WALL_FIELDS)


def read_walls(f: h5py.File) -> Walls:
    """Read the walls written by ``write_walls``."""
    return Walls(**read_fields(require(f, "walls"), WALL_FIELDS))


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for chunk in iter(lambda: stream.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _write_provenance(f: h5py.File, stage: str, config_yaml: str, seed: int,
                      parent: str | Path | None) -> None:
    f.attrs["granfrac_version"] = __version__
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["stage"] = stage
    f.attrs["seed"] = int(seed)
    f.attrs["created"] = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    f.attrs["config"] = config_yaml
    if parent is not None:
        f.attrs["parent"] = Path(parent).name
        f.attrs["parent_sha256"] = file_sha256(parent)


def _check_provenance(f: h5py.File, path: Path, stage: str) -> None:
    if "stage" not in f.attrs or "format_version" not in f.attrs:
        raise InputFileError(f"{path}: not a granfrac file (no 'stage' or 'format_version' "
                             "attribute)")
    version = int(f.attrs["format_version"])
    if version > FORMAT_VERSION:
        raise InputFileError(f"{path}: file format version {version} is newer than granfrac "
                             f"{__version__} reads (version {FORMAT_VERSION}); upgrade granfrac")
    found = _plain(f.attrs["stage"])
    if found != stage:
        raise InputFileError(f"{path}: holds the '{found}' stage, expected '{stage}'")


def _plain(value: Any) -> Any:
    """numpy scalars and bytes from h5py as int, float, bool or str, arrays of strings as lists
    of str; other arrays as they are."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray) and value.dtype == object:
        return [_plain(item) for item in value]
    return value


def _storable(value: Any) -> Any:
    """A list of strings as an array of variable-length strings (h5py would store an empty list
    as an array of floats); other values as they are."""
    if isinstance(value, (list, tuple)) and all(isinstance(item, str) for item in value):
        return np.array(value, dtype=h5py.string_dtype())
    return value


def _fsync(path: Path) -> None:
    """Push a file's (or a folder's) contents to disk, so that the rename is durable."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _first_line(err: Exception) -> str:
    return str(err).splitlines()[0] if str(err) else type(err).__name__
