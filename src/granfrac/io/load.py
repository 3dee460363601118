"""load.h5: the record of a compression test (DESIGN §5), its reader and its writer.

Layout, besides the common attributes of every granfrac file:

- attrs ``n_particles``, ``sample_width``, ``sample_height`` (initial, between the walls),
  ``status`` (running | finished | failed | interrupted), ``stop_reason``, ``steps``,
  ``wall_time_s``, ``non_converged_steps``, ``mean_iterations``, ``max_residual``, and ``pid``
  and ``host`` of the process that wrote it;
- ``series/<name>``: 1D float64 arrays of equal length, one entry per record; the names of
  SERIES are always there, any other name given to the writer is stored too;
- ``snapshots/<k>`` (k = 00000, 00001, ... in time order): attrs ``step``, ``time``,
  ``strain`` and the datasets of :class:`Snapshot`;
- ``checkpoint``: the named arrays the load stage resumes from, attr ``step``;
- ``bursts/<name>``: the breakage events of the test, step by step (granfrac.fracture,
  BURST_FIELDS: start_step, start_strain, duration, size, energy), one entry per event;
- ``fragments/<name>``: the fragments at each snapshot (granfrac.fracture): ``step``,
  ``n_fragments``, ``largest_share`` (S,), and their areas by decreasing size, ``sizes``, with
  ``offsets`` (S + 1,) giving each snapshot's run of them;
- ``specimen`` (tests other than the uniaxial one, stages.labtests): ``specimen/walls/...``, the
  walls as the test set them; for a specimen cut from the packing (the Brazilian disc) also
  ``specimen/bodies/...`` and ``specimen/bonds/...`` as in pack.h5 and bonds.h5, and
  ``specimen/grain_index`` (n,), the pack.h5 row of each of its grains. Snapshots then refer to
  the specimen's grains and interactions.

The load stage rewrites the whole file at each checkpoint, atomically.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granfrac.errors import InputFileError
from granfrac.io.bonds import BOND_FIELDS
from granfrac.io.hdf5 import (atomic_write, read_fields, read_header, read_stage, read_walls,
                              require, require_attr, stage_attrs, write_fields,
                              write_stage_attrs, write_walls)
from granfrac.io.pack import BODY_FIELDS
from granfrac.state import Bodies, BondSet, Walls

STAGE = "load"

SERIES = ("step", "time", "strain", "stress_top", "stress_bottom", "broken_fraction",
          "n_broken", "kinetic_energy", "iterations", "residual", "n_contacts")
ATTRS = ("n_particles", "sample_width", "sample_height", "status", "stop_reason", "steps",
         "wall_time_s", "non_converged_steps", "mean_iterations", "max_residual")
STATUSES = ("running", "finished", "failed", "interrupted")

_SNAPSHOT_ATTRS = {"step": int, "time": float, "strain": float}
_SNAPSHOT_DTYPES = {"center": np.float64, "angle": np.float64, "broken": np.bool_,
                    "contact_i": np.int64, "contact_j": np.int64,
                    "contact_normal": np.float64, "contact_rn": np.float64,
                    "wall_point": np.float64}


@dataclass
class Snapshot:
    """The sample at one step of the test.

    ``broken`` has one entry per cohesive interaction (the rows of bonds.h5). Contacts join rows
    ``contact_i`` and ``contact_j``; rows ≥ n_particles are walls, in the order of ``wall_point``.
    """

    step: int
    time: float
    strain: float
    center: np.ndarray  # (N, 2)
    angle: np.ndarray  # (N,)
    broken: np.ndarray  # (B,) bool
    contact_i: np.ndarray  # (nc,) int64
    contact_j: np.ndarray  # (nc,) int64
    contact_normal: np.ndarray  # (nc, 2), from i to j
    contact_rn: np.ndarray  # (nc,) normal impulses over the step
    wall_point: np.ndarray  # (W, 2)


@dataclass
class Specimen:
    """What a test loads when it is not the bond stage's sample as it is: its walls and, for a
    specimen cut from the packing, its grains, bonds and their rows in pack.h5."""

    walls: Walls
    bodies: Bodies | None = None
    bonds: BondSet | None = None
    grain_index: np.ndarray | None = None


@dataclass
class LoadFile:
    """The content of a load.h5 file; ``checkpoint`` is None when the file holds none."""

    series: dict[str, np.ndarray]
    snapshots: list[Snapshot]
    checkpoint: dict[str, np.ndarray] | None
    attrs: dict
    config_yaml: str
    seed: int
    checkpoint_step: int | None = None
    specimen: Specimen | None = None
    bursts: dict[str, np.ndarray] | None = None
    fragments: dict[str, np.ndarray] | None = None


def write_load(
    path: str | Path,
    series: dict[str, np.ndarray],
    snapshots: list[Snapshot],
    checkpoint: dict[str, np.ndarray] | None,
    config_yaml: str,
    seed: int,
    parent: str | Path | None,
    attrs: dict,
    specimen: Specimen | None = None,
    bursts: dict[str, np.ndarray] | None = None,
    fragments: dict[str, np.ndarray] | None = None,
) -> Path:
    """Write a whole load.h5 atomically; the checkpoint's ``step`` is ``attrs["steps"]``.

    Every entry of ``series`` and ``attrs`` is stored, the names of SERIES and ATTRS at least.

    Raises ValueError if a series or attribute of the schema is missing, the series differ in
    length, the status is not one of STATUSES or an attribute would overwrite a provenance
    attribute: these are the caller's bugs.
    """
    _check(series, attrs)
    path = Path(path)
    with atomic_write(path, STAGE, config_yaml, seed, parent=parent) as h5:
        write_stage_attrs(h5, attrs, ATTRS)
        group = h5.create_group("series")
        for name, values in series.items():
            group.create_dataset(name, data=np.asarray(values, dtype=np.float64))
        group = h5.create_group("snapshots")
        for k, snapshot in enumerate(snapshots):
            _write_snapshot(group.create_group(f"{k:05d}"), snapshot)
        if checkpoint is not None:
            group = h5.create_group("checkpoint")
            group.attrs["step"] = int(attrs["steps"])
            for name, values in checkpoint.items():
                group.create_dataset(name, data=np.asarray(values))
        if specimen is not None:
            _write_specimen(h5.create_group("specimen"), specimen)
        for name, arrays in (("bursts", bursts), ("fragments", fragments)):
            if arrays is not None:
                group = h5.create_group(name)
                for key, values in arrays.items():
                    group.create_dataset(key, data=np.asarray(values))
    return path


def read_load(path: str | Path) -> LoadFile:
    """Read a load.h5 file; a missing or malformed part raises InputFileError naming it."""
    path = Path(path)
    with read_stage(path, STAGE) as h5:
        header = read_header(h5)
        for name in ATTRS:
            require_attr(h5, name)
        attrs = stage_attrs(h5)
        series = _read_series(require(h5, "series"), path)
        group = require(h5, "snapshots")
        snapshots = [_read_snapshot(group[key]) for key in sorted(group)]
        checkpoint = checkpoint_step = None
        if "checkpoint" in h5:
            group = h5["checkpoint"]
            checkpoint = {name: group[name][()] for name in group}
            checkpoint_step = int(require_attr(group, "step"))
        specimen = _read_specimen(h5["specimen"]) if "specimen" in h5 else None
        bursts, fragments = ({key: group[key][()] for key in group} if name in h5 else None
                             for name, group in (("bursts", h5.get("bursts")),
                                                 ("fragments", h5.get("fragments"))))
    return LoadFile(series=series, snapshots=snapshots, checkpoint=checkpoint, attrs=attrs,
                    config_yaml=header.config_yaml, seed=int(header.seed),
                    checkpoint_step=checkpoint_step, specimen=specimen, bursts=bursts,
                    fragments=fragments)


@dataclass
class LoadHead:
    """What a load.h5 says of its run without its snapshots and checkpoint arrays (quick to
    read on a large run): its attributes, series, config, the time it was written (``created``)
    and its checkpoint's step (None if it holds none)."""

    attrs: dict
    series: dict[str, np.ndarray]
    config_yaml: str
    created: str
    checkpoint_step: int | None


def read_load_head(path: str | Path) -> LoadHead:
    """Read the head of a load.h5 (``LoadHead``); a missing part raises InputFileError."""
    path = Path(path)
    with read_stage(path, STAGE) as h5:
        header = read_header(h5)
        attrs = stage_attrs(h5)
        series = _read_series(require(h5, "series"), path)
        step = int(require_attr(h5["checkpoint"], "step")) if "checkpoint" in h5 else None
    return LoadHead(attrs=attrs, series=series, config_yaml=header.config_yaml,
                    created=header.created, checkpoint_step=step)


def _check(series: dict[str, np.ndarray], attrs: dict) -> None:
    """ValueError for series that break the schema or an unknown status."""
    missing = [name for name in SERIES if name not in series]
    if missing:
        raise ValueError(f"load.h5 series missing: {', '.join(missing)}")
    if not _aligned(series):
        raise ValueError(f"load.h5 series must be 1D arrays of equal length, got "
                         f"{_shapes(series)}")
    if attrs.get("status") not in STATUSES:
        raise ValueError(f"load.h5 status {attrs['status']!r} is not one of {STATUSES}")


def _read_series(group, path: Path) -> dict[str, np.ndarray]:
    for name in SERIES:
        require(group, name)
    series = {name: np.asarray(group[name][()], dtype=np.float64) for name in group}
    if not _aligned(series):
        raise InputFileError(f"{path}: the series are not 1D arrays of equal length "
                             f"({_shapes(series)})")
    return series


def _shapes(series: dict[str, np.ndarray]) -> dict[str, tuple]:
    return {name: np.shape(values) for name, values in series.items()}


def _aligned(series: dict[str, np.ndarray]) -> bool:
    """True if every series is 1D and all have the same length."""
    shapes = set(_shapes(series).values())
    return len(shapes) == 1 and len(shapes.pop()) == 1


def _write_snapshot(group, snapshot: Snapshot) -> None:
    for name, kind in _SNAPSHOT_ATTRS.items():
        group.attrs[name] = kind(getattr(snapshot, name))
    for name, dtype in _SNAPSHOT_DTYPES.items():
        group.create_dataset(name, data=np.asarray(getattr(snapshot, name), dtype=dtype))


def _read_snapshot(group) -> Snapshot:
    values = {name: require_attr(group, name) for name in _SNAPSHOT_ATTRS}
    values.update({name: require(group, name)[()] for name in _SNAPSHOT_DTYPES})
    return Snapshot(**values)


def _write_specimen(group, specimen: Specimen) -> None:
    write_walls(group, specimen.walls)
    if specimen.bodies is not None:
        write_fields(group.create_group("bodies"), specimen.bodies, BODY_FIELDS)
        write_fields(group.create_group("bonds"), specimen.bonds, BOND_FIELDS)
        group.create_dataset("grain_index", data=np.asarray(specimen.grain_index, np.int64))


def _read_specimen(group) -> Specimen:
    walls = read_walls(group)
    if "bodies" not in group:
        return Specimen(walls=walls)
    arrays = read_fields(group["bodies"], BODY_FIELDS)
    n = len(arrays["center"])
    bodies = Bodies(**arrays, velocity=np.zeros((n, 2)), omega=np.zeros(n))
    bonds = BondSet(**read_fields(require(group, "bonds"), BOND_FIELDS))
    return Specimen(walls=walls, bodies=bodies, bonds=bonds,
                    grain_index=require(group, "grain_index")[()])


def tested_sample(pack, bonds, load):
    """(bodies, BondsFile) of the sample that ``load``'s test loaded, from the run's PackFile
    and BondsFile: the packing's grains and bonds.h5, with the walls and, for a specimen cut
    from the packing, the grains and bonds that load.h5 stores."""
    specimen = load.specimen
    if specimen is None:
        return pack.bodies, bonds
    if specimen.bodies is None:
        return pack.bodies, dataclasses.replace(bonds, walls=specimen.walls)
    return specimen.bodies, dataclasses.replace(bonds, bonds=specimen.bonds,
                                                walls=specimen.walls)
