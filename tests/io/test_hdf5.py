"""Atomic writes, provenance attributes and checked opening of granfrac HDF5 files."""

from __future__ import annotations

import hashlib
import re

import h5py
import numpy as np
import pytest

from granfrac import __version__
from granfrac.errors import InputFileError
from granfrac.io.hdf5 import (FORMAT_VERSION, atomic_write, file_sha256, open_stage,
                              read_header, read_stage, require, require_attr)


def _write(path, stage="pack", value=1.0, parent=None):
    with atomic_write(path, stage, "name: x\n", 42, parent=parent) as f:
        f.create_dataset("data/value", data=np.full(1000, value))
    return path


def test_a_written_file_carries_its_provenance(tmp_path):
    parent = _write(tmp_path / "pack.h5")
    child = _write(tmp_path / "bonds.h5", stage="bond", parent=parent)
    with read_stage(child, "bond") as f:
        header = read_header(f)
        assert f["data/value"][3] == 1.0
    assert (header.stage, header.seed, header.config_yaml) == ("bond", 42, "name: x\n")
    assert (header.format_version, header.granfrac_version) == (FORMAT_VERSION, __version__)
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", header.created)
    assert header.parent == "pack.h5"
    assert header.parent_sha256 == hashlib.sha256(parent.read_bytes()).hexdigest()
    with read_stage(parent, "pack") as f:
        assert read_header(f).parent is None


def test_a_failed_write_leaves_the_old_file_intact_and_no_temporary(tmp_path):
    path = _write(tmp_path / "pack.h5")
    before = path.read_bytes()
    with pytest.raises(RuntimeError, match="killed"):
        with atomic_write(path, "pack", "name: y\n", 1) as f:
            f.create_dataset("data/value", data=np.zeros(1000))
            raise RuntimeError("killed")
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pack.h5"]


def test_a_write_creates_the_folder(tmp_path):
    assert _write(tmp_path / "runs" / "a" / "pack.h5").is_file()


def test_a_missing_file_is_named_with_the_command_that_writes_it(tmp_path):
    path = tmp_path / "bonds.h5"
    with pytest.raises(InputFileError, match=re.escape(f"{path}: no such file (`granfrac bond`")):
        open_stage(path, "bond")


@pytest.mark.parametrize("keep", [0.5, 0.05])
def test_a_truncated_file_is_refused(tmp_path, keep):
    path = _write(tmp_path / "pack.h5")
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(InputFileError, match=re.escape(f"{path}: not a readable HDF5 file")):
        open_stage(path, "pack")


def test_a_file_that_is_not_hdf5_is_refused(tmp_path):
    path = tmp_path / "pack.h5"
    path.write_text("name: x\n")
    with pytest.raises(InputFileError, match=re.escape(f"{path}: not a readable HDF5 file")):
        open_stage(path, "pack")


def test_an_hdf5_file_without_provenance_is_refused(tmp_path):
    path = tmp_path / "pack.h5"
    with h5py.File(path, "w") as f:
        f["x"] = 1
    with pytest.raises(InputFileError, match=re.escape(f"{path}: not a granfrac file")):
        open_stage(path, "pack")


def test_a_file_of_another_stage_is_refused(tmp_path):
    path = _write(tmp_path / "pack.h5", stage="bond")
    with pytest.raises(InputFileError,
                       match=re.escape(f"{path}: holds the 'bond' stage, expected 'pack'")):
        open_stage(path, "pack")


def test_a_newer_format_is_refused(tmp_path):
    path = _write(tmp_path / "pack.h5")
    with h5py.File(path, "a") as f:
        f.attrs["format_version"] = FORMAT_VERSION + 1
    with pytest.raises(InputFileError, match=re.escape(
            f"{path}: file format version {FORMAT_VERSION + 1} is newer than granfrac")):
        open_stage(path, "pack")


def test_a_failure_to_read_the_data_becomes_an_input_file_error(tmp_path):
    path = _write(tmp_path / "pack.h5")
    with pytest.raises(InputFileError, match=re.escape(f"{path}: cannot read its data")):
        with read_stage(path, "pack"):
            raise OSError("Can't read data (inflate() failed)")


def test_require_names_the_file_and_the_missing_path(tmp_path):
    path = _write(tmp_path / "pack.h5")
    with read_stage(path, "pack") as f:
        assert require(f, "data/value").shape == (1000,)
        with pytest.raises(InputFileError, match=re.escape(f"{path}: missing HDF5 path "
                                                           "/bodies/center")):
            require(f, "bodies/center")
        with pytest.raises(InputFileError, match=re.escape(f"{path}: missing HDF5 path "
                                                           "/data/other")):
            require(f["data"], "other")
        with pytest.raises(InputFileError, match="missing attribute 'solid_fraction'"):
            require_attr(f, "solid_fraction")
        assert require_attr(f, "seed") == 42 and type(require_attr(f, "seed")) is int


def test_file_sha256_is_the_sha256_of_the_bytes(tmp_path):
    path = tmp_path / "blob"
    path.write_bytes(bytes(range(256)) * 5000)
    assert file_sha256(path) == hashlib.sha256(path.read_bytes()).hexdigest()
