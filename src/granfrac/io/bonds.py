"""bonds.h5 (DESIGN §5): the cohesive interactions, and the walls that stay for loading."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from granfrac.errors import InputFileError
from granfrac.io.hdf5 import (atomic_write, mismatched_rows, read_fields, read_header,
                              read_stage, read_walls, require, stage_attrs, write_fields,
                              write_stage_attrs, write_walls)
from granfrac.state import BondSet, Walls

STAGE = "bond"
BOND_FIELDS = tuple(f.name for f in dataclasses.fields(BondSet))
REQUIRED_ATTRS = ("coordination",)


@dataclass
class BondsFile:
    """The contents of a bonds.h5. ``parent`` and ``parent_sha256`` name the pack.h5 it was
    made from, so that a reader can check that the two files belong together."""

    bonds: BondSet
    walls: Walls
    config_yaml: str
    seed: int
    attrs: dict[str, Any]
    parent: str | None
    parent_sha256: str | None


def write_bonds(path: str | Path, bonds: BondSet, walls: Walls, config_yaml: str, seed: int,
                parent: str | Path, attrs: dict[str, Any]) -> Path:
    """Write bonds.h5 atomically, every ``BondSet`` array under ``bonds/``; ``attrs`` must give
    ``coordination``. ``parent`` is the pack.h5 the bonds were made from."""
    bad = mismatched_rows(_arrays(bonds), bonds.n)
    if bad:
        raise ValueError(f"write_bonds: arrays of another length than bonds.i: {', '.join(bad)}")
    with atomic_write(path, STAGE, config_yaml, seed, parent=parent) as f:
        write_fields(f.create_group("bonds"), bonds, BOND_FIELDS)
        write_walls(f, walls)
        write_stage_attrs(f, attrs, REQUIRED_ATTRS)
    return Path(path)


def read_bonds(path: str | Path) -> BondsFile:
    """Read a bonds.h5; ``InputFileError`` if it is missing, damaged or inconsistent."""
    with read_stage(path, STAGE) as f:
        header = read_header(f)
        bonds = BondSet(**read_fields(require(f, "bonds"), BOND_FIELDS))
        walls = read_walls(f)
        attrs = stage_attrs(f)
    bad = mismatched_rows(_arrays(bonds), bonds.n)
    if bad:
        raise InputFileError(f"{path}: bonds arrays of another length than bonds/i: "
                             f"{', '.join(bad)}")
    return BondsFile(bonds=bonds, walls=walls, config_yaml=header.config_yaml, seed=header.seed,
                     attrs=attrs, parent=header.parent, parent_sha256=header.parent_sha256)


def _arrays(bonds: BondSet) -> dict:
    return {name: getattr(bonds, name) for name in BOND_FIELDS}
