"""Fixtures shared by every test folder: config files, and small grains, walls and bonds."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from granfrac.state import DISC, POLYGON, Bodies, BondSet, Walls, box_walls


@pytest.fixture
def write_config(tmp_path: Path):
    """``write_config(text, name="cfg.yaml") -> Path``: a YAML file in the test's folder."""

    def write(text: str, name: str = "cfg.yaml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text), encoding="utf-8")
        return path

    return write


def _regular_polygon(n: int, radius: float, phase: float) -> np.ndarray:
    angles = phase + 2 * np.pi * np.arange(n) / n
    return radius * np.column_stack((np.cos(angles), np.sin(angles)))


@pytest.fixture
def bodies() -> Bodies:
    """Three grains at rest, a pentagon, a disc and a triangle, every number distinct."""
    rng = np.random.default_rng(11)
    vertices = np.vstack((_regular_polygon(5, 0.55, 0.1), _regular_polygon(3, 0.45, 0.7)))
    return Bodies(kind=np.array([POLYGON, DISC, POLYGON], dtype=np.int64),
                  center=rng.random((3, 2)), angle=rng.random(3),
                  velocity=np.zeros((3, 2)), omega=np.zeros(3),
                  mass=rng.random(3) + 0.5, inertia=rng.random(3) + 0.1,
                  radius_eq=rng.random(3) + 0.3, radius_bound=rng.random(3) + 0.4,
                  vertex_offsets=np.array([0, 5, 5, 8], dtype=np.int64), vertices=vertices)


@pytest.fixture
def walls() -> Walls:
    """A 2 x 3 box whose top wall moves down and whose lateral walls are removed."""
    walls = box_walls(0.0, 2.0, 0.0, 3.0)
    walls.velocity[1] = (0.0, -2e-5)
    walls.active[2:] = False
    return walls


@pytest.fixture
def bonds() -> BondSet:
    """Two bonded pairs (four interactions), mid-test: some displacement, one broken."""
    rng = np.random.default_rng(12)
    n = 4
    values = {name: rng.random(n) for name in
              ("l0", "S", "kn", "kt", "cn", "ct", "dn_max", "dt_max")}
    return BondSet(i=np.array([0, 0, 1, 1], dtype=np.int64),
                   j=np.array([1, 1, 2, 2], dtype=np.int64),
                   pair=np.array([0, 0, 1, 1], dtype=np.int64),
                   point_i=rng.random((n, 2)), point_j=rng.random((n, 2)),
                   delta=rng.random((n, 2)),
                   broken=np.array([False, True, False, False]), **values)
