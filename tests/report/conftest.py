"""A small synthetic run folder (pack.h5, bonds.h5, load.h5) with known answers.

48 regular pentagons on a jittered 6 × 8 grid, bonded along the Delaunay edges of their centres
(two cohesive interactions per pair), and a made-up compression record: linear up to
0.6 ε_p, a parabolic softening to the peak at ε_p (zero slope there), a sharp drop, then a slow
decline. The top and bottom walls differ by a known share, and much more below 5% of the peak,
where the quasi-static check must not look. Everything is written with the real writers.

A second run, ``unsteady_run``, differs in three ways: its walls differ by more than the
quasi-static limit, no snapshot lies near the peak, and its bonds.h5 records the contact state
at bonding.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.spatial import Delaunay

from granfrac.cli import cli
from granfrac.config import Config
from granfrac.io.bonds import write_bonds
from granfrac.io.load import Snapshot, write_load
from granfrac.io.pack import write_pack
from granfrac.report.summary import CONTACT_STATE_ATTRS
from granfrac.state import POLYGON, WALL_BOTTOM, WALL_TOP, BondSet, Bodies, box_walls

MODULUS = 0.35  # E_M / E of the linear part
PEAK_STRAIN = 0.008
LINEAR_END = 0.6 * PEAK_STRAIN
PEAK_STRESS = MODULUS * (PEAK_STRAIN + LINEAR_END) / 2  # top of the parabola
MISMATCH = 0.04  # |σ_top − σ_bottom| / σ at the peak, the largest before it
BROKEN_AT_PEAK, BROKEN_FINAL = 0.02, 0.15
N_RECORDS_TO_PEAK = 200
SNAPSHOT_SHARES = (0.25, 0.9, 1.0)  # of the peak strain; a fourth snapshot at the end
UNSTEADY_MISMATCH = 0.12  # of the peak stress at the peak: above the 5% limit
UNSTEADY_SHARES = (0.25, 0.9)  # no snapshot at the peak
CONTACT_ATTRS = {"contact_touching_share": 0.22, "contact_near_share": 0.41,
                 "contact_points_per_grain": 3.1, "rattler_share": 0.04}
COLUMNS, ROWS = 6, 8
SEED = 7
WALL_TIME_S, MEAN_ITERATIONS, MAX_RESIDUAL, NON_CONVERGED = 12.5, 37.0, 3e-5, 2


@dataclass
class SyntheticRun:
    """Where the run is and what its files hold."""

    path: Path
    n_grains: int
    n_interactions: int
    strain: np.ndarray
    stress: np.ndarray
    snapshot_records: list[int]
    broken: list[np.ndarray]
    expected: dict  # what summary.json must say, by key (nested keys dotted)


def curve(strain: np.ndarray) -> np.ndarray:
    """The made-up axial stress: linear, parabolic softening to the peak, drop, slow decline."""
    bend = (strain - LINEAR_END) ** 2 / (2 * (PEAK_STRAIN - LINEAR_END))
    soft = MODULUS * (strain - bend)
    after = PEAK_STRESS * np.maximum(0.4, 1.0 - 6.0 * (strain - PEAK_STRAIN) / PEAK_STRAIN)
    return np.where(strain <= LINEAR_END, MODULUS * strain,
                    np.where(strain <= PEAK_STRAIN, soft, after))


def broken_share(strain: np.ndarray) -> np.ndarray:
    """Cumulative share of broken interactions: none in the linear part, then growing."""
    before = BROKEN_AT_PEAK * np.clip((strain - LINEAR_END) / (PEAK_STRAIN - LINEAR_END), 0, 1) ** 2
    after = (BROKEN_FINAL - BROKEN_AT_PEAK) * np.clip((strain - PEAK_STRAIN) / (0.5 * PEAK_STRAIN),
                                                      0, 1)
    return before + after


def pentagon_bodies(rng: np.random.Generator) -> Bodies:
    """Regular pentagons inscribed in discs of diameters uniform in [0.5, 1.5]."""
    n = COLUMNS * ROWS
    gx, gy = np.meshgrid(np.arange(COLUMNS), np.arange(ROWS))
    center = 1.3 * np.column_stack((gx.ravel() + 0.5, gy.ravel() + 0.5))
    center += rng.uniform(-0.1, 0.1, size=center.shape)
    radius = 0.5 * rng.uniform(0.5, 1.5, size=n)
    phi = np.pi / 2 + 2 * np.pi * np.arange(5) / 5
    unit = np.column_stack((np.cos(phi), np.sin(phi)))
    area = 2.5 * radius**2 * np.sin(2 * np.pi / 5)
    return Bodies(
        kind=np.full(n, POLYGON, dtype=np.int64), center=center, angle=np.zeros(n),
        velocity=np.zeros((n, 2)), omega=np.zeros(n), mass=area,
        # Regular n-gon of circumradius R: I = m R² (1 + 2 cos²(π/n)) / 6.
        inertia=area * radius**2 * (1 + 2 * np.cos(np.pi / 5) ** 2) / 6,
        radius_eq=np.sqrt(area / np.pi), radius_bound=radius,
        vertex_offsets=np.arange(0, 5 * n + 1, 5, dtype=np.int64),
        vertices=np.concatenate([r * unit for r in radius]),
    )


def delaunay_bonds(bodies: Bodies) -> BondSet:
    """Two cohesive interactions per Delaunay edge of the centres, at ±r_min across the line."""
    simplices = Delaunay(bodies.center).simplices
    edges = np.sort(np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]],
                                    simplices[:, [0, 2]]]), axis=1)
    pairs = np.unique(edges, axis=0)
    i, j = np.repeat(pairs[:, 0], 2), np.repeat(pairs[:, 1], 2)
    e = bodies.center[j] - bodies.center[i]
    l0 = np.linalg.norm(e, axis=1)
    side = np.tile([1.0, -1.0], len(pairs))[:, None]
    r_min = np.minimum(bodies.radius_eq[i], bodies.radius_eq[j])
    offset = side * r_min[:, None] * np.column_stack((-e[:, 1], e[:, 0])) / l0[:, None]
    kn = r_min / l0
    return BondSet(i=i, j=j, pair=np.repeat(np.arange(len(pairs)), 2), point_i=offset,
                   point_j=offset, l0=l0, S=r_min, kn=kn, kt=kn / 2.5, cn=kn, ct=kn,
                   dn_max=5e-3 * l0, dt_max=5e-3 * l0)


def write_synthetic_run(run_dir: Path, mismatch: float = MISMATCH,
                        snapshot_shares: tuple = SNAPSHOT_SHARES,
                        bond_attrs: dict | None = None) -> SyntheticRun:
    """Write pack.h5, bonds.h5 and load.h5 of the synthetic run into ``run_dir``: the walls
    differ by ``mismatch`` at the peak, snapshots at ``snapshot_shares`` of the peak strain and
    at the end, ``bond_attrs`` added to those of bonds.h5."""
    bond_attrs = bond_attrs or {}
    rng = np.random.default_rng(SEED)
    config_yaml = Config(name="synthetic", seed=SEED).to_yaml()
    bodies = pentagon_bodies(rng)
    n = bodies.n
    width, height = 1.3 * COLUMNS, 1.3 * ROWS
    walls = box_walls(0.0, width, 0.0, height)
    loading_walls = walls.copy()
    loading_walls.active[2:] = False  # the bond stage removes the lateral walls
    pack = write_pack(run_dir / "pack.h5", bodies, walls, config_yaml, SEED,
                      {"solid_fraction": float(bodies.mass.sum() / (width * height)),
                       "aspect_ratio": height / width})
    bonds = delaunay_bonds(bodies)
    bonds_path = write_bonds(run_dir / "bonds.h5", bonds, loading_walls, config_yaml, SEED, pack,
                             {"coordination": 2 * (bonds.n // 2) / n, **bond_attrs})

    d_strain = PEAK_STRAIN / N_RECORDS_TO_PEAK
    strain = d_strain * np.arange(int(1.6 * N_RECORDS_TO_PEAK) + 1)
    stress = curve(strain)
    skew = mismatch / 2 * np.minimum(strain / PEAK_STRAIN, 1.0)
    skew[stress < 0.05 * PEAK_STRESS] = 0.3  # seating noise, below the 10% threshold
    broken_fraction = broken_share(strain)
    step = 100.0 * np.arange(strain.size)
    series = {
        "step": step, "time": 0.1 * step, "strain": strain,
        "stress_top": stress * (1 + skew), "stress_bottom": stress * (1 - skew),
        "broken_fraction": broken_fraction, "n_broken": np.round(broken_fraction * bonds.n),
        "kinetic_energy": 1e-6 * stress, "iterations": np.full(strain.size, MEAN_ITERATIONS),
        "residual": np.full(strain.size, 1e-5), "n_contacts": np.full(strain.size, 120.0),
    }

    order = rng.permutation(bonds.n)  # the order in which interactions break
    records = [int(round(share * N_RECORDS_TO_PEAK)) for share in snapshot_shares]
    records.append(strain.size - 1)
    snapshots, broken_sets = [], []
    for r in records:
        broken = np.zeros(bonds.n, dtype=bool)
        broken[order[: int(series["n_broken"][r])]] = True
        center = bodies.center * np.array([1.0, 1.0 - strain[r]])
        wall_point = walls.point.copy()
        wall_point[WALL_TOP, 1] = height * (1.0 - strain[r])
        snapshots.append(_snapshot(bodies, bonds, center, broken, r, series, wall_point))
        broken_sets.append(broken)

    attrs = {"n_particles": n, "sample_width": width, "sample_height": height,
             "status": "finished", "stop_reason": "stress below 0.5 of the peak",
             "steps": int(step[-1]), "wall_time_s": WALL_TIME_S,
             "non_converged_steps": NON_CONVERGED, "mean_iterations": MEAN_ITERATIONS,
             "max_residual": MAX_RESIDUAL}
    write_load(run_dir / "load.h5", series, snapshots, {"velocity": np.zeros((n, 3))},
               config_yaml, SEED, bonds_path, attrs)
    expected = {
        "n_particles": n, "solid_fraction": float(bodies.mass.sum() / (width * height)),
        "coordination": 2 * (bonds.n // 2) / n, "young_modulus": MODULUS,
        "peak_stress": PEAK_STRESS, "peak_strain": PEAK_STRAIN,
        "broken_fraction_at_peak": BROKEN_AT_PEAK, "broken_fraction_final": BROKEN_FINAL,
        "steps": attrs["steps"], "wall_time_s": WALL_TIME_S, "quasi_static_mismatch": mismatch,
        "solver.mean_iterations": MEAN_ITERATIONS, "solver.max_residual": MAX_RESIDUAL,
        "solver.non_converged_steps": NON_CONVERGED,
    }
    expected.update({f"contact_state.{key}": bond_attrs[name]
                     for key, name in CONTACT_STATE_ATTRS.items() if name in bond_attrs})
    return SyntheticRun(run_dir, n, bonds.n, strain, stress, records, broken_sets, expected)


def _snapshot(bodies, bonds, center, broken, r, series, wall_point) -> Snapshot:
    """Contacts: every bonded pair, plus the bottom and top rows of grains on their walls."""
    n = bodies.n
    pair_rows = np.unique(bonds.pair, return_index=True)[1]
    ci, cj = bonds.i[pair_rows], bonds.j[pair_rows]
    e = center[cj] - center[ci]
    normal = e / np.linalg.norm(e, axis=1)[:, None]
    bottom, top = np.arange(COLUMNS), np.arange(n - COLUMNS, n)
    wall_i = np.concatenate([np.full(COLUMNS, n + WALL_BOTTOM), np.full(COLUMNS, n + WALL_TOP)])
    wall_normal = np.concatenate([np.tile([0.0, 1.0], (COLUMNS, 1)),
                                  np.tile([0.0, -1.0], (COLUMNS, 1))])
    return Snapshot(
        step=int(series["step"][r]), time=float(series["time"][r]),
        strain=float(series["strain"][r]), center=center, angle=np.full(n, 0.01 * r),
        broken=broken, contact_i=np.concatenate([ci, wall_i]),
        contact_j=np.concatenate([cj, bottom, top]),
        contact_normal=np.concatenate([normal, wall_normal]),
        contact_rn=np.full(len(ci) + 2 * COLUMNS, 1e-4), wall_point=wall_point,
    )


@pytest.fixture(scope="session")
def synthetic_run(tmp_path_factory) -> SyntheticRun:
    """The synthetic run folder, written once for the whole session."""
    return write_synthetic_run(tmp_path_factory.mktemp("synthetic_run"))


@pytest.fixture(scope="session")
def unsteady_run(tmp_path_factory) -> SyntheticRun:
    """The run loaded too fast, without a snapshot at the peak, with the contact state."""
    return write_synthetic_run(tmp_path_factory.mktemp("unsteady_run"), UNSTEADY_MISMATCH,
                               UNSTEADY_SHARES, CONTACT_ATTRS)


@dataclass
class Reported:
    """A synthetic run after ``granfrac report``, and what the command printed."""

    run: SyntheticRun
    output: str


@pytest.fixture(scope="session")
def unsteady_report(unsteady_run) -> Reported:
    """``granfrac report`` on the unsteady run."""
    result = CliRunner().invoke(cli, ["report", str(unsteady_run.path)])
    assert result.exit_code == 0, result.output
    return Reported(unsteady_run, result.output)


@pytest.fixture(scope="session")
def reported_run(synthetic_run) -> SyntheticRun:
    """The synthetic run after the report stage."""
    from granfrac import report

    report.run(synthetic_run.path)
    return synthetic_run
