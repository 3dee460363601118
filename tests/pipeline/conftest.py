"""Small end-to-end scenes run once per session through the command line (click's CliRunner)."""

import shutil

import pytest
import yaml
from click.testing import CliRunner

from granfrac.cli import cli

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


@pytest.fixture(scope="session")
def packed_run(tmp_path_factory):
    """A packed tiny sample: RUN_DIR with pack.h5."""
    root = tmp_path_factory.mktemp("tiny")
    config = write_config(root / "tiny.yaml")
    result = invoke("pack", config, "--out", root / "run")
    assert result.exit_code == 0, result.output
    return root / "run"


@pytest.fixture(scope="session")
def loaded_run(packed_run, tmp_path_factory):
    """The tiny sample bonded (by load) and compressed to fracture: RUN_DIR with load.h5."""
    run = tmp_path_factory.mktemp("loaded") / "run"
    shutil.copytree(packed_run, run)
    result = invoke("load", run)
    assert result.exit_code == 0, result.output
    return run
