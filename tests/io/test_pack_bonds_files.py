"""pack.h5 and bonds.h5: exact round trips, and refusal of incomplete or mixed-up files."""

from __future__ import annotations

import dataclasses
import re

import h5py
import numpy as np
import pytest

from granfrac.errors import InputFileError
from granfrac.io.bonds import read_bonds, write_bonds
from granfrac.io.hdf5 import file_sha256
from granfrac.io.pack import read_pack, write_pack

CONFIG = "name: x\nseed: 5\n"
PACK_ATTRS = {"solid_fraction": 0.84, "aspect_ratio": 1.2, "smoothing_removed": 3}


def _assert_same_arrays(read, written) -> None:
    for field in dataclasses.fields(written):
        a, b = getattr(read, field.name), getattr(written, field.name)
        assert a.dtype == b.dtype, field.name
        assert np.array_equal(a, b), field.name


def test_pack_round_trips_exactly(tmp_path, bodies, walls):
    path = write_pack(tmp_path / "pack.h5", bodies, walls, CONFIG, 5, PACK_ATTRS)
    pack = read_pack(path)
    _assert_same_arrays(pack.bodies, bodies)
    _assert_same_arrays(pack.walls, walls)
    assert (pack.config_yaml, pack.seed) == (CONFIG, 5)
    assert pack.attrs == {**PACK_ATTRS, "n_particles": 3}


def test_pack_needs_its_attributes_and_consistent_bodies(tmp_path, bodies, walls):
    path = tmp_path / "pack.h5"
    with pytest.raises(ValueError, match="attributes missing: \\['aspect_ratio'\\]"):
        write_pack(path, bodies, walls, CONFIG, 5, {"solid_fraction": 0.8})
    with pytest.raises(ValueError, match="n_particles = 4 but there are 3 bodies"):
        write_pack(path, bodies, walls, CONFIG, 5, {**PACK_ATTRS, "n_particles": 4})
    bodies.vertex_offsets = np.array([0, 5, 8], dtype=np.int64)
    with pytest.raises(ValueError, match="inconsistent length: vertex_offsets"):
        write_pack(path, bodies, walls, CONFIG, 5, PACK_ATTRS)
    assert list(tmp_path.iterdir()) == []


def test_a_pack_without_a_dataset_names_it(tmp_path, bodies, walls):
    path = write_pack(tmp_path / "pack.h5", bodies, walls, CONFIG, 5, PACK_ATTRS)
    with h5py.File(path, "a") as f:
        del f["bodies/inertia"]
    with pytest.raises(InputFileError,
                       match=re.escape(f"{path}: missing HDF5 path /bodies/inertia")):
        read_pack(path)


def test_a_pack_with_inconsistent_arrays_is_refused(tmp_path, bodies, walls):
    path = write_pack(tmp_path / "pack.h5", bodies, walls, CONFIG, 5, PACK_ATTRS)
    with h5py.File(path, "a") as f:
        del f["bodies/mass"]
        f["bodies/mass"] = np.ones(2)
    with pytest.raises(InputFileError, match=re.escape(
            f"{path}: bodies arrays of inconsistent length: mass (3 bodies)")):
        read_pack(path)


def test_bonds_round_trip_exactly_and_name_their_pack(tmp_path, bodies, walls, bonds):
    pack = write_pack(tmp_path / "pack.h5", bodies, walls, CONFIG, 5, PACK_ATTRS)
    path = write_bonds(tmp_path / "bonds.h5", bonds, walls, CONFIG, 5, pack,
                       {"coordination": 1.5})
    read = read_bonds(path)
    _assert_same_arrays(read.bonds, bonds)
    _assert_same_arrays(read.walls, walls)
    assert (read.config_yaml, read.seed, read.attrs) == (CONFIG, 5, {"coordination": 1.5})
    assert (read.parent, read.parent_sha256) == ("pack.h5", file_sha256(pack))


def test_bonds_need_coordination_and_equal_lengths(tmp_path, bodies, walls, bonds):
    pack = write_pack(tmp_path / "pack.h5", bodies, walls, CONFIG, 5, PACK_ATTRS)
    with pytest.raises(ValueError, match="attributes missing: \\['coordination'\\]"):
        write_bonds(tmp_path / "bonds.h5", bonds, walls, CONFIG, 5, pack, {})
    with pytest.raises(ValueError, match="reserved for provenance: \\['seed'\\]"):
        write_bonds(tmp_path / "bonds.h5", bonds, walls, CONFIG, 5, pack,
                    {"coordination": 1.5, "seed": 3})
    bonds.l0 = bonds.l0[:3]
    with pytest.raises(ValueError, match="another length than bonds.i: l0"):
        write_bonds(tmp_path / "bonds.h5", bonds, walls, CONFIG, 5, pack, {"coordination": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pack.h5"]


def test_each_reader_refuses_the_other_stage(tmp_path, bodies, walls, bonds):
    pack = write_pack(tmp_path / "pack.h5", bodies, walls, CONFIG, 5, PACK_ATTRS)
    bonds_path = write_bonds(tmp_path / "bonds.h5", bonds, walls, CONFIG, 5, pack,
                             {"coordination": 1.5})
    with pytest.raises(InputFileError, match="holds the 'bond' stage, expected 'pack'"):
        read_pack(bonds_path)
    with pytest.raises(InputFileError, match="holds the 'pack' stage, expected 'bond'"):
        read_bonds(pack)
