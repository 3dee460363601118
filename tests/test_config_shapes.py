"""The keys of the shape families and packing sources: ranges, requirements, the file's path."""

from __future__ import annotations

from pathlib import Path

import pytest

from granfrac.config import load_config
from granfrac.errors import ConfigError

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def error(path: Path, overrides=()) -> str:
    with pytest.raises(ConfigError) as info:
        load_config(path, list(overrides))
    assert info.value.exit_code == 2 and "\n" not in str(info.value)
    return str(info.value)


@pytest.mark.parametrize("text, words", [
    ("particles: {n_vertices_min: 7, n_vertices_max: 5}",
     "particles.n_vertices_max = 5: expected an integer, n_vertices_min <= n_vertices_max"),
    ("particles: {elongation_min: 2.0, elongation_max: 1.5}",
     "particles.elongation_max = 1.5: expected a number, 1 <= elongation_min <= elongation_max"),
    ("particles: {angularity: 1.0}", "particles.angularity = 1.0: expected a number, 0 <="),
    ("particles: {shape: ellipse}", "particles.shape = 'ellipse': expected one of 'pentagon'"),
    ("packing: {source: file}", "packing.file = None: expected a path to a .wkt"),
    ("packing: {source: file, file: grains.txt}", "packing.file = 'grains.txt': expected"),
    ("packing: {source: lattice}\nparticles: {shape: voronoi}",
     "packing.source = 'lattice', particles.shape = 'voronoi': expected one of 'generate'"),
    ("packing: {source: pictures}", "packing.source = 'pictures': expected one of 'generate'"),
])
def test_bad_shape_and_packing_keys_are_refused_by_name(write_config, text, words):
    path = write_config(f"name: x\n{text}\n")
    assert words in error(path)


def test_a_packing_file_named_in_a_config_is_found_beside_it(write_config, tmp_path):
    path = write_config("name: x\npacking: {source: file, file: data/g.wkt}\n", name="c.yaml")
    assert load_config(path).packing.file == str(tmp_path / "data" / "g.wkt")
    given = load_config(path, ["packing.file=other/g.csv"]).packing.file
    assert given == "other/g.csv"  # from the command line: as given, from the current folder


def test_the_file_demo_names_a_file_that_exists():
    assert Path(load_config(CONFIGS / "demo_file.yaml").packing.file).is_file()
