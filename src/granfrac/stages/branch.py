"""Stages run again from an existing run's files (DESIGN §6): ``granfrac bond|load RUN_DIR
[--out NEW_DIR] [--set key.path=value ...]``.

A stage takes the resolved config stored in the file it reads, applies the ``--set`` overrides
it accepts (``config.branch_keys``) and validates the whole before anything is written; it
records the overrides in its file (attr ``overrides``) beside the config it ran with. Without
a new folder the stage writes in RUN_DIR, as it always does. With one, the parent's files that
the stage needs are hard-linked into NEW_DIR (copied where a link is impossible, e.g. across
file systems) and the stage writes its file there. granfrac replaces a file by renaming a new
one over it and never rewrites one in place, so a link is as safe as a copy: RUN_DIR is left as
it was.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Iterable

from granfrac.config import Config, config_from_yaml_text
from granfrac.errors import InputFileError
from granfrac.io.hdf5 import file_sha256, read_attrs


def stored_config(path: Path, stage: str) -> Config:
    """The resolved config stored in a run's file of ``stage`` (``pack``, ``bond``, ``load``)."""
    header, _ = read_attrs(path, stage)
    return config_from_yaml_text(header.config_yaml, source=str(path))


def branch_folder(parent: Path, out: Path | None, names: Iterable[str]) -> Path:
    """The folder that a stage run from ``parent``'s files writes to: ``parent`` itself without
    ``out`` (or when ``out`` is ``parent``), else ``out`` holding the parent's files ``names``.

    A file of ``out`` that holds the same bytes as the parent's is kept (the same branch made
    again); one that holds other bytes belongs to another run: InputFileError, before anything
    is written.
    """
    if out is None or out.resolve() == parent.resolve():
        return parent
    pairs = [(parent / name, out / name) for name in names]
    for source, target in pairs:
        if target.exists() and not _same_bytes(source, target):
            raise InputFileError(f"{target} exists and is not a copy of {source}: {out} holds "
                                 "another run; give --out a new folder")
    out.mkdir(parents=True, exist_ok=True)
    for source, target in pairs:
        if not target.exists():
            _link_or_copy(source, target)
    return out


def _same_bytes(a: Path, b: Path) -> bool:
    return os.path.samefile(a, b) or file_sha256(a) == file_sha256(b)


def _link_or_copy(source: Path, target: Path) -> None:
    """``target`` a hard link to ``source`` or, where links are impossible, a copy (written
    beside it, then renamed, so that an interrupted copy leaves no half file)."""
    try:
        os.link(source, target)
    except OSError:
        partial = target.with_name(f".{target.name}.tmp-{os.getpid()}")
        try:
            shutil.copyfile(source, partial)
            os.replace(partial, target)
        finally:
            partial.unlink(missing_ok=True)
