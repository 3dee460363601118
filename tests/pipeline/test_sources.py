"""Packings built without deposit and compaction: Voronoi cells at their target φ, polygons
from WKT, GeoJSON and CSV files (and the refusal of bad ones), triangular lattices; and
(slow) irregular grains through the whole pack pipeline."""

import json

import numpy as np
import pytest
import shapely
import yaml

from conftest import invoke
from granfrac.cohesion.network import bond_counts, interior_mask
from granfrac.io.bonds import read_bonds
from granfrac.io.pack import read_pack


def config_file(path, **sections):
    data = {"name": "x", "seed": 4, **sections}
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("target", [0.70, 0.84, 0.95])
def test_voronoi_reaches_its_target_solid_fraction(tmp_path, target):
    config = config_file(tmp_path / "v.yaml", particles={"n": 150, "shape": "voronoi"},
                         compaction={"target_solid_fraction": target})
    result = invoke("pack", config, "--out", tmp_path / "run")
    assert result.exit_code == 0, result.output
    stored = read_pack(tmp_path / "run" / "pack.h5")
    assert abs(stored.attrs["solid_fraction"] - target) <= 0.005
    assert stored.attrs["n_particles"] == 150
    # Unit mean diameter and mass, the box's aspect ratio within the gap's share.
    assert np.mean(2 * stored.bodies.radius_eq) == pytest.approx(1.0, rel=1e-12)
    assert stored.attrs["aspect_ratio"] == pytest.approx(1.2, rel=0.01)


# A 4 x 3 block of unit squares 0.2 apart, in a box 0.1 around them; square 0 is at the origin.
SQUARES = [(1.2 * (k % 4), 1.2 * (k // 4)) for k in range(12)]
BOX = (-0.1, -0.1, 4.7, 3.5)


def square(x, y, size=1.0):
    return [(x, y), (x + size, y), (x + size, y + size), (x, y + size)]


def wkt(rings, box=BOX):
    lines = [f"# bbox: {' '.join(map(str, box))}"] if box else []
    for ring in rings:
        closed = [*ring, ring[0]]
        lines.append("POLYGON ((" + ", ".join(f"{x} {y}" for x, y in closed) + "))")
    return "\n".join(lines) + "\n"


def geojson(rings, box=BOX):
    features = [{"type": "Feature", "id": f"g{k}", "properties": {},
                 "geometry": {"type": "Polygon", "coordinates": [[*ring, ring[0]]]}}
                for k, ring in enumerate(rings)]
    return json.dumps({"type": "FeatureCollection", "bbox": list(box), "features": features})


def csv_text(rings, box=BOX):
    rows = ["grain,x,y"] + [f"{k},{x},{y}" for k, ring in enumerate(rings) for x, y in ring]
    rows += [f"bbox,{box[0]},{box[1]}", f"bbox,{box[2]},{box[3]}"]
    return "\n".join(rows) + "\n"


WRITERS = {"wkt": wkt, "geojson": geojson, "csv": csv_text}


def pack_file(tmp_path, suffix, text, *options):
    data = tmp_path / f"grains.{suffix}"
    data.write_text(text)
    config = config_file(tmp_path / "f.yaml", packing={"source": "file", "file": data.name,
                                                       "length_unit": "mm"},
                         smoothing={"depth": 0.0})
    return invoke("pack", config, "--out", tmp_path / "run", *options), data


@pytest.mark.parametrize("suffix", list(WRITERS))
def test_each_format_gives_the_same_packing(tmp_path, suffix):
    result, _ = pack_file(tmp_path, suffix, WRITERS[suffix]([square(*c) for c in SQUARES]))
    assert result.exit_code == 0, result.output
    stored = read_pack(tmp_path / "run" / "pack.h5")
    b = stored.bodies
    # Unit squares have the equivalent diameter 2 / sqrt(π): the file's unit is rescaled.
    scale = np.sqrt(np.pi) / 2
    expected = (np.array(SQUARES) + 0.5 - BOX[:2]) * scale
    np.testing.assert_allclose(b.center - b.center[0] + expected[0], expected, atol=1e-12)
    assert stored.attrs["length_scale"] == pytest.approx(1 / scale, rel=1e-12)
    assert stored.attrs["length_unit"] == "mm"
    # The file's box is 0.1 wider than the grains on each side; the smoothing brings the top
    # and bottom walls onto the grains' faces (a wall 0.1 off them would touch nothing).
    assert stored.attrs["solid_fraction"] == pytest.approx(12 / (4.8 * 3.4), rel=1e-12)
    assert stored.attrs["packing_file_sha256"]


def test_the_grains_bounding_box_is_the_box_without_one(tmp_path):
    result, _ = pack_file(tmp_path, "wkt", wkt([square(*c) for c in SQUARES], box=None))
    assert result.exit_code == 0, result.output
    assert read_pack(tmp_path / "run" / "pack.h5").attrs["solid_fraction"] == pytest.approx(
        12 / (4.6 * 3.4), rel=1e-12)


BOWTIE = [(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)]
NOTCHED = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.5, 0.4), (0.0, 1.0)]


def rings_with(k, ring):
    rings = [square(*c) for c in SQUARES]
    rings[k] = [(x + SQUARES[k][0], y + SQUARES[k][1]) for x, y in ring]
    return rings


BAD = {
    "non-convex": (rings_with(5, NOTCHED), "not convex", 5),
    "self-intersecting": (rings_with(3, BOWTIE), "self-intersecting", 3),
    "overlapping": (rings_with(2, square(0.3, 0.0, 1.1)), "overlap", 2),
    "outside": (rings_with(11, square(0.5, 0.5)), "outside the box", 11),
}


@pytest.mark.parametrize("suffix", list(WRITERS))
@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_grain_is_refused_naming_the_file_and_the_grain(tmp_path, suffix, case):
    rings, words, k = BAD[case]
    result, data = pack_file(tmp_path, suffix, WRITERS[suffix](rings))
    assert result.exit_code == 2, result.output
    assert str(data) in result.output and words in result.output
    grain = {"wkt": f"{k} (line {k + 2})", "geojson": f"g{k}", "csv": f"{k}"}[suffix]
    assert f"grain {grain}" in result.output or f"grains {grain}" in result.output or \
        f"and {grain} " in result.output
    assert not (tmp_path / "run" / "pack.h5").exists()


def test_a_non_convex_grain_is_replaced_by_its_hull_on_request(tmp_path):
    result, _ = pack_file(tmp_path, "wkt", wkt(rings_with(5, NOTCHED)),
                          "--set", "packing.convex_hull=true")
    assert result.exit_code == 0, result.output
    bodies = read_pack(tmp_path / "run" / "pack.h5").bodies
    assert np.diff(bodies.vertex_offsets)[5] == 4


@pytest.mark.parametrize("text, words", [
    ("", "holds no grain"),
    ("# only a comment\n", "holds no grain"),
    (wkt([square(0, 0), square(2, 0)]), "2 grains, a packing needs at least 3"),
    ("POLYGON ((0 0, 1 0\n", "line 1: not valid WKT"),
])
def test_an_empty_short_or_broken_file_is_refused(tmp_path, text, words):
    result, data = pack_file(tmp_path, "wkt", text)
    assert result.exit_code == 2, result.output
    assert str(data) in result.output and words in result.output


def test_a_lattice_bonds_to_six_neighbours_in_the_interior(tmp_path):
    config = config_file(tmp_path / "l.yaml", particles={"n": 300, "shape": "disc"},
                         packing={"source": "lattice", "gap": 0.01})
    result = invoke("pack", config, "--out", tmp_path / "run")
    assert result.exit_code == 0, result.output
    result = invoke("bond", tmp_path / "run")
    assert result.exit_code == 0, result.output
    stored = read_pack(tmp_path / "run" / "pack.h5")
    bonds = read_bonds(tmp_path / "run" / "bonds.h5").bonds
    _, first = np.unique(bonds.pair, return_index=True)
    pairs = np.column_stack([bonds.i[first], bonds.j[first]])
    counts = bond_counts(stored.bodies.n, pairs)
    interior = interior_mask(stored.bodies.center, stored.bodies.radius_eq, margin=1.0)
    assert interior.sum() > 150
    assert np.all(counts[interior] == 6)
    # Equal discs, equal spacing: every bond is one lattice spacing long.
    d = np.linalg.norm(stored.bodies.center[pairs[:, 0]] - stored.bodies.center[pairs[:, 1]],
                       axis=1)
    inner = interior[pairs[:, 0]] & interior[pairs[:, 1]]
    np.testing.assert_allclose(d[inner], 1.01, rtol=1e-12)


@pytest.mark.slow
def test_irregular_grains_pack_to_the_target_without_overlap(tmp_path):
    config = config_file(tmp_path / "i.yaml", particles={
        "n": 100, "shape": "irregular", "orientation": "random", "n_vertices_min": 4,
        "n_vertices_max": 9, "elongation_max": 1.8, "angularity": 0.8},
        compaction={"target_solid_fraction": 0.78})
    result = invoke("pack", config, "--out", tmp_path / "run")
    assert result.exit_code == 0, result.output
    stored = read_pack(tmp_path / "run" / "pack.h5")
    assert abs(stored.attrs["solid_fraction"] - 0.78) <= 1e-3  # pack.PHI_TOLERANCE
    b = stored.bodies
    counts = np.diff(b.vertex_offsets)
    assert counts.min() >= 3 and counts.max() <= 9 + 2  # a clipped grain gains <= 2 vertices
    polygons = [shapely.Polygon(b.world_polygon(i)) for i in range(b.n)]
    tree = shapely.STRtree(polygons)
    worst = max(polygons[a].intersection(polygons[c]).area / polygons[a].area
                for a in range(b.n) for c in tree.query(polygons[a]) if c > a)
    assert worst < 1e-4  # the overlap relaxation leaves at most 1e-6 d of interpenetration
