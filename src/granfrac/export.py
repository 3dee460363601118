"""ParaView files of a run: XDMF 3 temporal collections over the snapshots of load.h5.

``run(run_dir, "xdmf")`` writes into ``run_dir/export/``:

- ``grains.xdmf``: one grid per snapshot, the grains as world-frame polygons, each split into a
  fan of triangles from its first vertex (XDMF polygons of mixed sizes are not read by common
  readers such as meshio, and clipped or disc grains do not all have five vertices). Cell
  fields, repeated on each triangle of a grain: ``grain_id``, ``angle`` and ``n_broken`` (the
  number of broken cohesive interactions of the grain);
- ``bonds.xdmf``: one grid per snapshot, each cohesive interaction (a row of bonds.h5) as a line
  between the centres of its two grains. Cell fields: ``broken`` (0 or 1) and ``pair_id``. The
  two interactions of a pair are two coincident lines: threshold on ``broken`` to see the
  broken ones alone;
- ``data.h5``: the arrays both XML files point to. Topologies and fixed fields are written once
  and shared by every grid; points and changing fields are written per snapshot.

Every file is written to a temporary beside it and renamed when complete.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from granfrac.errors import ConfigError
from granfrac.io.bonds import read_bonds
from granfrac.io.hdf5 import atomic_write
from granfrac.io.load import read_load, tested_sample
from granfrac.io.pack import read_pack
from granfrac.progress import Progress, null_progress
from granfrac.report.outlines import grain_outlines

FORMATS = ("xdmf",)
EXPORT_DIR = "export"
DATA_FILE = "data.h5"

_XDMF_TYPES = {np.dtype(np.float64): ("Float", "8"), np.dtype(np.int64): ("Int", "8")}


def run(run_dir: str | Path, fmt: str, progress: Progress = null_progress) -> Path:
    """Export the snapshots of the run in ``run_dir``; returns the export folder."""
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt}: expected one of {', '.join(FORMATS)}")
    run_dir = Path(run_dir)
    load = read_load(run_dir / "load.h5")
    # The grains and bonds the snapshots refer to (a Brazilian disc's, io.load).
    bodies, bonded = tested_sample(read_pack(run_dir / "pack.h5"),
                                   read_bonds(run_dir / "bonds.h5"), load)
    bonds = bonded.bonds
    out = run_dir / EXPORT_DIR

    _, offsets = grain_outlines(bodies, bodies.center, bodies.angle)
    triangles, owner = fan_triangles(offsets)
    fixed = {"grains/triangles": triangles, "grains/grain_id": owner,
             "bonds/lines": np.column_stack((bonds.i, bonds.j)).astype(np.int64),
             "bonds/pair_id": bonds.pair.astype(np.int64)}
    grains = _Collection("grains", "Triangle", "/grains/triangles", triangles.shape)
    links = _Collection("bonds", "Polyline", "/bonds/lines", fixed["bonds/lines"].shape)
    with atomic_write(out / DATA_FILE, "export", load.config_yaml, load.seed,
                      parent=run_dir / "load.h5") as h5:
        for name, values in fixed.items():
            h5.create_dataset(name, data=values)
        for k, snapshot in enumerate(load.snapshots):
            group = f"/snapshots/{k:05d}"
            arrays = _snapshot_arrays(bodies, bonds, snapshot, owner)
            for name, values in arrays.items():
                h5.create_dataset(f"{group}/{name}", data=values)
            grains.add(snapshot.time, f"{group}/vertices", arrays["vertices"].shape,
                       {"grain_id": ("/grains/grain_id", owner),
                        "angle": (f"{group}/angle", arrays["angle"]),
                        "n_broken": (f"{group}/n_broken", arrays["n_broken"])})
            links.add(snapshot.time, f"{group}/center", arrays["center"].shape,
                      {"broken": (f"{group}/broken", arrays["broken"]),
                       "pair_id": ("/bonds/pair_id", fixed["bonds/pair_id"])})
            progress("export", k + 1, len(load.snapshots))
    grains.write(out / "grains.xdmf")
    links.write(out / "bonds.xdmf")
    return out


def _snapshot_arrays(bodies, bonds, snapshot, owner: np.ndarray) -> dict[str, np.ndarray]:
    """The arrays of one snapshot: grain outlines and per-triangle fields, centres, broken."""
    vertices, _ = grain_outlines(bodies, snapshot.center, snapshot.angle)
    broken = np.asarray(snapshot.broken, dtype=bool)
    n_broken = (np.bincount(bonds.i[broken], minlength=bodies.n)
                + np.bincount(bonds.j[broken], minlength=bodies.n))
    return {
        "vertices": vertices,
        "angle": np.asarray(snapshot.angle, dtype=np.float64)[owner],
        "n_broken": n_broken.astype(np.int64)[owner],
        "center": np.asarray(snapshot.center, dtype=np.float64),
        "broken": broken.astype(np.int64),
    }


def fan_triangles(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan triangulation of convex polygons stored as one flat vertex array plus offsets.

    offsets : (N + 1,) polygon g has vertices ``offsets[g] .. offsets[g+1]-1``, counter-clockwise.
    Returns ``triangles`` (T, 3) int64 vertex indices (counter-clockwise), ``m_g - 2`` per polygon,
    and ``owner`` (T,) int64, the polygon of each triangle.
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    counts = np.diff(offsets) - 2
    owner = np.repeat(np.arange(counts.size, dtype=np.int64), counts)
    # Rank of each triangle within its polygon: 0, 1, ... m_g - 3.
    rank = np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
    first = offsets[:-1][owner]
    triangles = np.column_stack((first, first + rank + 1, first + rank + 2))
    return triangles, owner


class _Collection:
    """The XML of one XDMF temporal collection whose grids share a topology."""

    def __init__(self, name: str, topology_type: str, topology_path: str,
                 topology_shape: tuple[int, int]) -> None:
        self.root = ET.Element("Xdmf", Version="3.0")
        domain = ET.SubElement(self.root, "Domain")
        self.collection = ET.SubElement(domain, "Grid", Name=name, GridType="Collection",
                                        CollectionType="Temporal")
        self.name = name
        self.topology = (topology_type, topology_path, topology_shape)

    def add(self, time: float, points_path: str, points_shape: tuple[int, int],
            cell_fields: dict[str, tuple[str, np.ndarray]]) -> None:
        """One time step: its points and its cell fields (name -> (HDF5 path, values))."""
        grid = ET.SubElement(self.collection, "Grid",
                             Name=f"{self.name}_{len(self.collection):05d}", GridType="Uniform")
        ET.SubElement(grid, "Time", Value=repr(float(time)))
        kind, path, shape = self.topology
        topology = ET.SubElement(grid, "Topology", TopologyType=kind,
                                 NumberOfElements=str(shape[0]), NodesPerElement=str(shape[1]))
        _data_item(topology, path, shape, np.dtype(np.int64))
        geometry = ET.SubElement(grid, "Geometry", GeometryType="XY")
        _data_item(geometry, points_path, points_shape, np.dtype(np.float64))
        for name, (path, values) in cell_fields.items():
            attribute = ET.SubElement(grid, "Attribute", Name=name, AttributeType="Scalar",
                                      Center="Cell")
            _data_item(attribute, path, values.shape, values.dtype)

    def write(self, path: Path) -> Path:
        """Write the XML to ``path`` through a temporary and a rename."""
        ET.indent(self.root)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        ET.ElementTree(self.root).write(tmp, encoding="utf-8", xml_declaration=True)
        os.replace(tmp, path)
        return path


def _data_item(parent: ET.Element, path: str, shape: tuple[int, ...], dtype: np.dtype) -> None:
    data_type, precision = _XDMF_TYPES[np.dtype(dtype)]
    item = ET.SubElement(parent, "DataItem", Dimensions=" ".join(str(n) for n in shape),
                         DataType=data_type, Precision=precision, Format="HDF")
    item.text = f"{DATA_FILE}:{path}"
