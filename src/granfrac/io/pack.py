"""pack.h5 (DESIGN §5): the packed grains, rescaled and at rest, and the walls around them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from granfrac.errors import InputFileError
from granfrac.io.hdf5 import (atomic_write, mismatched_rows, read_fields, read_header,
                              read_stage, read_walls, require, stage_attrs, write_fields,
                              write_stage_attrs, write_walls)
from granfrac.state import Bodies, Walls

STAGE = "pack"
# The pack stage's phase file: the sample at the end of its last phase done (stages.pack), in
# pack.h5's layout, with the phase's own attributes.
PHASE_STAGE = "pack_phase"
BODY_FIELDS = ("center", "angle", "mass", "inertia", "radius_eq", "radius_bound", "kind",
               "vertex_offsets", "vertices")
REQUIRED_ATTRS = {STAGE: ("solid_fraction", "aspect_ratio"), PHASE_STAGE: ("phase",)}


@dataclass
class PackFile:
    """The contents of a pack.h5. ``attrs`` holds ``n_particles``, ``solid_fraction``,
    ``aspect_ratio`` and any other stage attribute; the bodies' velocities are zero."""

    bodies: Bodies
    walls: Walls
    config_yaml: str
    seed: int
    attrs: dict[str, Any]


def write_pack(path: str | Path, bodies: Bodies, walls: Walls, config_yaml: str, seed: int,
               attrs: dict[str, Any], stage: str = STAGE) -> Path:
    """Write pack.h5 atomically; ``attrs`` must give at least ``solid_fraction`` and
    ``aspect_ratio`` (``n_particles`` is the number of bodies). With ``stage`` PHASE_STAGE, a
    phase file of the same layout, whose ``attrs`` give at least ``phase``."""
    if attrs.get("n_particles", bodies.n) != bodies.n:
        raise ValueError(f"write_pack: n_particles = {attrs['n_particles']} but there are "
                         f"{bodies.n} bodies")
    problem = _bodies_problem(bodies)
    if problem:
        raise ValueError(f"write_pack: {problem}")
    with atomic_write(path, stage, config_yaml, seed) as f:
        write_fields(f.create_group("bodies"), bodies, BODY_FIELDS)
        write_walls(f, walls)
        write_stage_attrs(f, {**attrs, "n_particles": bodies.n}, REQUIRED_ATTRS[stage])
    return Path(path)


def read_pack(path: str | Path, stage: str = STAGE) -> PackFile:
    """Read a pack.h5 (or a phase file, ``stage`` PHASE_STAGE); ``InputFileError`` if it is
    missing, damaged or inconsistent."""
    with read_stage(path, stage) as f:
        header = read_header(f)
        arrays = read_fields(require(f, "bodies"), BODY_FIELDS)
        walls = read_walls(f)
        attrs = stage_attrs(f)
    n = len(arrays["center"])
    bodies = Bodies(**arrays, velocity=np.zeros((n, 2)), omega=np.zeros(n))
    problem = _bodies_problem(bodies)
    if problem:
        raise InputFileError(f"{path}: {problem}")
    return PackFile(bodies=bodies, walls=walls, config_yaml=header.config_yaml,
                    seed=header.seed, attrs=attrs)


def _bodies_problem(bodies: Bodies) -> str | None:
    """What is inconsistent in the bodies' array lengths, or None."""
    per_body = {name: getattr(bodies, name) for name in BODY_FIELDS[:-2]}
    bad = mismatched_rows(per_body, bodies.n)
    offsets = bodies.vertex_offsets
    if offsets.shape != (bodies.n + 1,):
        bad.append("vertex_offsets")
    elif len(bodies.vertices) != offsets[-1]:
        bad.append("vertices")
    if bad:
        return f"bodies arrays of inconsistent length: {', '.join(bad)} ({bodies.n} bodies)"
    return None
