"""Small end-to-end scenes run once per session through the command line (click's CliRunner)."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from granfrac.cli import cli
from granfrac.config import Config, config_from_yaml_text
from granfrac.geometry.polygon import bodies_from_shapes
from granfrac.io.pack import read_pack, write_pack
from granfrac.state import box_walls

TINY = {
    "name": "tiny",
    "seed": 7,
    "particles": {"n": 100},
    "compaction": {"target_solid_fraction": 0.78},
    "loading": {"velocity": 1.0e-4, "record_every": 10, "snapshot_every": 400,
                "checkpoint_every": 1000, "max_strain": 0.02},
}


def write_config(path, overrides=None):
    data = {**TINY, **(overrides or {})}
    path.write_text(yaml.safe_dump(data))
    return path


def invoke(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return result


def with_config(source: Path, run_dir: Path, changes: dict) -> Path:
    """``run_dir`` holding the pack.h5 of ``source`` with its stored config updated by
    ``changes`` ({"cohesion": {"E": 1e4}}), validated, and no bonds.h5: the bond and load
    stages then read the changed keys from the files."""
    stored = read_pack(source / "pack.h5")
    data = config_from_yaml_text(stored.config_yaml).model_dump()
    for group, values in changes.items():
        data[group].update(values)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "bonds.h5").unlink(missing_ok=True)
    write_pack(run_dir / "pack.h5", stored.bodies, stored.walls,
               Config.model_validate(data).to_yaml(), stored.seed, stored.attrs)
    return run_dir


def few_grains(packed_run: Path, run_dir: Path, keep, centers=None, fit_walls=False) -> Path:
    """``run_dir`` with a pack.h5 of the grains ``keep`` of the tiny packing, moved to
    ``centers`` if given, inside the packing's walls or, with ``fit_walls``, a box whose
    walls touch them."""
    stored = read_pack(packed_run / "pack.h5")
    b = stored.bodies
    density = float(b.mass[0] / (np.pi * b.radius_eq[0] ** 2))
    bodies = bodies_from_shapes([b.polygon(i) for i in keep],
                                b.center[keep] if centers is None else centers,
                                b.angle[keep], density)
    walls = stored.walls
    if fit_walls:
        corners = np.vstack([bodies.world_polygon(i) for i in range(bodies.n)])
        (x0, y0), (x1, y1) = corners.min(axis=0), corners.max(axis=0)
        walls = box_walls(x0, x1, y0, y1)
    run_dir.mkdir()
    write_pack(run_dir / "pack.h5", bodies, walls, stored.config_yaml, stored.seed,
               dict(stored.attrs, n_particles=bodies.n))
    return run_dir


@pytest.fixture(scope="session")
def packed_run(tmp_path_factory):
    """A packed tiny sample: RUN_DIR with pack.h5."""
    root = tmp_path_factory.mktemp("tiny")
    config = write_config(root / "tiny.yaml")
    result = invoke("pack", config, "--out", root / "run")
    assert result.exit_code == 0, result.output
    return root / "run"


def stage_on_copy(source: Path, run: Path, command: str) -> Path:
    """``run``: a copy of the run folder ``source`` on which ``granfrac command`` succeeded."""
    shutil.copytree(source, run)
    result = invoke(command, run)
    assert result.exit_code == 0, result.output
    return run


@pytest.fixture(scope="session")
def loaded_run(packed_run, tmp_path_factory):
    """The tiny sample bonded (by load) and compressed to fracture: RUN_DIR with load.h5."""
    return stage_on_copy(packed_run, tmp_path_factory.mktemp("loaded") / "run", "load")
