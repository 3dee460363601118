"""XDMF export: readable by meshio at every time step, and every referenced dataset is there."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import h5py
import meshio
import numpy as np
import pytest

from granfrac import export
from granfrac.errors import ConfigError
from granfrac.io.bonds import read_bonds
from granfrac.io.load import read_load
from granfrac.io.pack import read_pack
from granfrac.report.outlines import grain_outlines


@pytest.fixture(scope="module")
def exported(synthetic_run):
    return export.run(synthetic_run.path, "xdmf")


def test_unknown_format_is_refused_naming_the_allowed_one(synthetic_run):
    with pytest.raises(ConfigError, match="xdmf"):
        export.run(synthetic_run.path, "vtk")


@pytest.mark.parametrize("name", ["grains.xdmf", "bonds.xdmf"])
def test_every_data_item_names_an_existing_dataset_of_its_dimensions(exported, name):
    root = ET.parse(exported / name).getroot()
    items = root.findall(".//DataItem")
    assert items
    for item in items:
        assert item.get("Format") == "HDF"
        file_name, h5_path = item.text.strip().split(":")
        with h5py.File(exported / file_name, "r") as h5:
            assert h5_path in h5, h5_path
            dims = tuple(int(d) for d in item.get("Dimensions").split())
            assert h5[h5_path].shape == dims, h5_path


def test_grains_read_back_with_meshio_at_every_snapshot(synthetic_run, exported):
    pack = read_pack(synthetic_run.path / "pack.h5")
    load = read_load(synthetic_run.path / "load.h5")
    bonds = read_bonds(synthetic_run.path / "bonds.h5").bonds
    n_triangles = 3 * synthetic_run.n_grains  # a pentagon is a fan of 3 triangles
    with meshio.xdmf.TimeSeriesReader(exported / "grains.xdmf") as reader:
        points, cells = reader.read_points_cells()
        assert [block.type for block in cells] == ["triangle"]
        assert cells[0].data.shape == (n_triangles, 3)
        assert reader.num_steps == len(load.snapshots)
        for k, snapshot in enumerate(load.snapshots):
            time, _, cell_data = reader.read_data(k)
            assert time == pytest.approx(snapshot.time)
            grain_id = cell_data["grain_id"][0]
            assert np.bincount(grain_id).tolist() == [3] * synthetic_run.n_grains
            first = np.searchsorted(grain_id, np.arange(synthetic_run.n_grains))
            assert cell_data["angle"][0][first] == pytest.approx(snapshot.angle)
            n_broken = cell_data["n_broken"][0][first]
            expected = (np.bincount(bonds.i[snapshot.broken], minlength=synthetic_run.n_grains)
                        + np.bincount(bonds.j[snapshot.broken], minlength=synthetic_run.n_grains))
            assert n_broken.tolist() == expected.tolist()
            assert n_broken.sum() == 2 * snapshot.broken.sum()
    # meshio reads the first grid's points; later grids have their own, at their snapshot.
    assert points == pytest.approx(grain_outlines(pack.bodies, load.snapshots[0].center,
                                                  load.snapshots[0].angle)[0])
    with h5py.File(exported / "data.h5", "r") as h5:
        last = load.snapshots[-1]
        assert h5["snapshots/00003/vertices"][()] == pytest.approx(
            grain_outlines(pack.bodies, last.center, last.angle)[0])


def test_fan_triangles_cover_each_polygon_once(synthetic_run, exported):
    pack = read_pack(synthetic_run.path / "pack.h5")
    vertices, offsets = grain_outlines(pack.bodies, pack.bodies.center, pack.bodies.angle)
    triangles, owner = export.fan_triangles(offsets)
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    assert np.all(cross > 0)  # counter-clockwise, none degenerate
    area = np.bincount(owner, weights=0.5 * cross)
    # The pack's mass is its area (density 1 in the synthetic run).
    assert area == pytest.approx(pack.bodies.mass, rel=1e-12)


def test_bonds_read_back_with_meshio_at_every_snapshot(synthetic_run, exported):
    bonds = read_bonds(synthetic_run.path / "bonds.h5").bonds
    with meshio.xdmf.TimeSeriesReader(exported / "bonds.xdmf") as reader:
        points, cells = reader.read_points_cells()
        assert [block.type for block in cells] == ["line"]
        assert cells[0].data.tolist() == np.column_stack((bonds.i, bonds.j)).tolist()
        assert points.shape == (synthetic_run.n_grains, 2)
        for k in range(reader.num_steps):
            _, _, cell_data = reader.read_data(k)
            assert cell_data["broken"][0].tolist() == synthetic_run.broken[k].astype(int).tolist()
            assert cell_data["pair_id"][0].tolist() == bonds.pair.tolist()
