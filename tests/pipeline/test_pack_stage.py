"""The pack stage on a tiny sample: targets, shapes, overlaps, units, isotropy, determinism."""

from collections import Counter
from dataclasses import replace

import h5py
import numpy as np
import pytest
import shapely
from scipy import stats
from shapely.geometry import Polygon

from conftest import invoke, write_config
from physics.scenes import engine as scene_engine, floor
from granfrac.cohesion.network import delaunay_pairs, interior_mask
from granfrac.config import Config, load_config
from granfrac.io.pack import read_pack
from granfrac.stages import compaction, pack
from granfrac.state import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP


def polygons(bodies):
    return [Polygon(bodies.world_polygon(i)) for i in range(bodies.n)]


def is_regular_pentagon(local: np.ndarray) -> bool:
    radii = np.linalg.norm(local, axis=1)
    return len(local) == 5 and np.ptp(radii) <= 1e-12 * radii.max()


def fabric_anisotropy(directions: np.ndarray) -> float:
    """2 (λ1 - λ2) of F = <n ⊗ n>: 0 for isotropic directions, 1 for aligned ones."""
    n = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    eig = np.linalg.eigvalsh(n.T @ n / len(n))
    return float(2 * (eig[1] - eig[0]))


def test_solid_fraction_and_aspect_ratio_reach_their_targets(packed_run):
    pack = read_pack(packed_run / "pack.h5")
    w = pack.walls.point
    width = w[WALL_RIGHT, 0] - w[WALL_LEFT, 0]
    height = w[WALL_TOP, 1] - w[WALL_BOTTOM, 1]
    area = sum(p.area for p in polygons(pack.bodies))
    assert area / (width * height) == pytest.approx(0.78, abs=0.005)
    assert height / width == pytest.approx(1.2, abs=0.01)
    assert pack.attrs["solid_fraction"] == pytest.approx(area / (width * height), rel=1e-9)


def test_compaction_progress_counts_wall_moves(tmp_path):
    """Progress in moves done out of planned (walls at constant speeds: a linear ETA), with
    φ and its target as fields."""
    config = load_config(write_config(tmp_path / "small.yaml", {"particles": {"n": 40}}))
    reports = []
    pack.run(config, tmp_path / "small",
             lambda phase, done, total, **fields: reports.append((phase, done, total, fields)))
    passes, current = [], None
    for phase, done, total, fields in reports:
        if phase != "compaction":
            continue
        if current is None or done < current[-1][0]:
            current = []
            passes.append(current)
        current.append((done, total, fields))
    assert passes
    for moves in passes:
        assert len({total for _, total, _ in moves}) == 1  # the plan is fixed for a pass
        assert moves[-1][0] == moves[-1][1]  # and ends done
        assert all(0.0 < f["phi"] <= f["target"] + 0.01 for _, _, f in moves)
    # Mixing and relaxation steps report too, so that a line still moves late in compaction,
    # when mixing is most of the work: at least one report per mixing step.
    mixing = sum(1 for phase, _, _, fields in reports if phase == "compaction"
                 and "mixing" in fields)
    stats = read_pack(tmp_path / "small" / "pack.h5").attrs
    assert stats["mixing_cycles"] > 0
    assert mixing >= stats["mixing_cycles"] * config.compaction.mix_steps


def test_every_step_of_the_deposit_and_the_compaction_reports_progress(tmp_path):
    """The progress line moves within a step or two of wall time in every phase: the deposit
    reports after each step (but the one that ends it), the compaction after each wall move,
    mixing step and relaxation step (the reporter throttles the lines)."""
    config = load_config(write_config(tmp_path / "small.yaml", {"particles": {"n": 40}}))
    reports = Counter()
    pack.run(config, tmp_path / "small",
             lambda phase, done, total, **fields: reports.update([phase]))
    attrs = read_pack(tmp_path / "small" / "pack.h5").attrs
    assert reports["deposit"] >= attrs["deposit_steps"] - 1
    assert reports["compaction"] >= attrs["compaction_steps"]


def test_compaction_statistics_add_up_over_the_box_adjustments(packed_run):
    """Every compaction pass ends with a mixing cycle, so there are more cycles than passes."""
    attrs = read_pack(packed_run / "pack.h5").attrs
    assert attrs["mixing_cycles"] >= attrs["box_adjustments"] + 1
    assert attrs["compaction_steps"] > attrs["mixing_cycles"] * 100  # compaction.mix_steps


def test_no_grain_overlaps_another_or_a_wall(packed_run):
    """Checked with shapely on the saved vertices: the depth of every intersection (the width of
    its minimum rotated rectangle) is below 1e-3 d, and no vertex crosses a wall by as much."""
    bodies = read_pack(packed_run / "pack.h5").bodies
    shapes = polygons(bodies)
    tree = shapely.STRtree(shapes)
    deepest = 0.0
    for a, b in zip(*tree.query(shapes, predicate="intersects")):
        if a < b:
            inter = shapes[a].intersection(shapes[b])
            if inter.area > 0:
                rect = np.asarray(shapely.minimum_rotated_rectangle(inter).exterior.coords)
                sides = np.linalg.norm(np.diff(rect, axis=0), axis=1)
                deepest = max(deepest, sides.min())
    assert deepest < 1e-3
    pack = read_pack(packed_run / "pack.h5")
    vertices = np.vstack([bodies.world_polygon(i) for i in range(bodies.n)])
    for w in range(4):
        reach = (vertices - pack.walls.point[w]) @ pack.walls.normal[w]
        assert reach.min() > -1e-3


def test_units_and_size_distribution(packed_run):
    bodies = read_pack(packed_run / "pack.h5").bodies
    assert np.mean(2 * bodies.radius_eq) == pytest.approx(1.0, rel=1e-12)
    assert np.mean(bodies.mass) == pytest.approx(1.0, rel=1e-12)
    # Unclipped pentagons keep the circle of their disc: diameters uniform on [1-a, 1+a] × scale.
    regular = np.array([len(bodies.polygon(i)) == 5 for i in range(bodies.n)])
    d = 2 * bodies.radius_bound[regular]
    scale = np.mean(2 * bodies.radius_eq) / np.mean(2 * bodies.radius_eq[regular]) * np.mean(d)
    a = 0.5
    p = stats.kstest(d / scale, stats.uniform(loc=1 - a, scale=2 * a).cdf).pvalue
    assert p > 0.01
    assert d.min() / scale >= 1 - a - 0.05 and d.max() / scale <= 1 + a + 0.05


def pentagon_orientations(bodies, indices) -> np.ndarray:
    """World angle of each listed pentagon's vertices modulo 72° (one value per pentagon)."""
    angles = []
    for i in indices:
        local = bodies.polygon(i)
        world = np.arctan2(local[:, 1], local[:, 0]) + bodies.angle[i]
        # e^{5iθ} is the same for the five vertices of a regular pentagon.
        angles.append(np.angle(np.mean(np.exp(5j * world))) / 5)
    return np.array(angles)


def circular_spread(angles_mod_72: np.ndarray) -> float:
    """1 - mean resultant length of e^{5iθ}: 0 for one orientation, 1 for uniform ones."""
    return float(1 - abs(np.mean(np.exp(5j * angles_mod_72))))


def test_unclipped_grains_are_regular_pentagons_that_turned_freely(packed_run):
    """The default lets grains turn while compacting (docs/model.md, 'One orientation, or free
    rotation'): they stay regular, and their orientations spread out."""
    pack = read_pack(packed_run / "pack.h5")
    bodies = pack.bodies
    regular = [i for i in range(bodies.n) if is_regular_pentagon(bodies.polygon(i))]
    assert len(regular) == bodies.n - pack.attrs["n_clipped"]
    assert circular_spread(pentagon_orientations(bodies, regular)) > 0.5


def test_locked_rotations_keep_one_orientation(tmp_path):
    config = write_config(tmp_path / "locked.yaml", {
        "particles": {"n": 60, "orientation": 0.3},
        "compaction": {"target_solid_fraction": 0.7, "rotation": "locked"}})
    assert invoke("pack", config, "--out", tmp_path / "locked").exit_code == 0
    pack = read_pack(tmp_path / "locked" / "pack.h5")
    bodies = pack.bodies
    regular = [i for i in range(bodies.n) if is_regular_pentagon(bodies.polygon(i))]
    assert len(regular) == bodies.n - pack.attrs["n_clipped"]
    orientation = pentagon_orientations(bodies, regular)
    turned = np.angle(np.exp(5j * (orientation - orientation[0]))) / 5
    np.testing.assert_allclose(turned, 0.0, atol=1e-9)


def test_clipped_grains_are_convex_and_lie_flat_on_the_walls(packed_run):
    pack = read_pack(packed_run / "pack.h5")
    bodies = pack.bodies
    y_bottom, y_top = pack.walls.point[WALL_BOTTOM, 1], pack.walls.point[WALL_TOP, 1]
    clipped = 0
    for i in range(bodies.n):
        if is_regular_pentagon(bodies.polygon(i)):
            continue
        clipped += 1
        p = bodies.world_polygon(i)
        e = np.roll(p, -1, axis=0) - p
        cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
        assert np.all(cross > 0)
        on_bottom = np.abs(p[:, 1] - y_bottom) < 1e-9
        on_top = np.abs(p[:, 1] - y_top) < 1e-9
        assert on_bottom.sum() >= 2 or on_top.sum() >= 2
    assert clipped == pack.attrs["n_clipped"] - pack.attrs["n_dropped"] > 0
    for side in ("bottom", "top"):
        assert 0.0 < pack.attrs[f"wall_coverage_{side}"] <= 1.0


def test_contact_and_bond_orientations_are_near_isotropic(packed_run):
    """Fabric anisotropy 2 (λ1 - λ2): about 2/sqrt(n) for n random directions."""
    bodies = read_pack(packed_run / "pack.h5").bodies
    pairs, _ = delaunay_pairs(bodies.center, bodies.radius_eq, 1.5)
    interior = interior_mask(bodies.center, bodies.radius_eq, margin=1.0)
    inner = pairs[interior[pairs[:, 0]] & interior[pairs[:, 1]]]
    edges = bodies.center[inner[:, 1]] - bodies.center[inner[:, 0]]
    assert fabric_anisotropy(edges) < 4 / np.sqrt(len(edges))
    shapes = polygons(bodies)
    near = [(i, j) for i, j in pairs if shapes[i].distance(shapes[j]) < 0.05]
    normals = np.array([bodies.center[j] - bodies.center[i] for i, j in near])
    assert fabric_anisotropy(normals) < 4 / np.sqrt(len(normals))


def test_same_seed_same_packing_other_seed_another(packed_run, tmp_path):
    config = write_config(tmp_path / "tiny.yaml")
    assert invoke("pack", config, "--out", tmp_path / "again").exit_code == 0
    assert invoke("pack", config, "--out", tmp_path / "other", "--set", "seed=8").exit_code == 0
    with h5py.File(packed_run / "pack.h5") as a, h5py.File(tmp_path / "again" / "pack.h5") as b, \
            h5py.File(tmp_path / "other" / "pack.h5") as c:
        for name in ("center", "angle", "vertices", "mass", "inertia"):
            assert np.array_equal(a["bodies"][name][()], b["bodies"][name][()]), name
        assert not np.array_equal(a["bodies/center"][()], c["bodies/center"][()])


def test_the_load_stages_solver_keys_do_not_change_the_packing(packed_run, tmp_path):
    """The pack solves to its own tolerances with the impulse test and the default local
    sweeps (stages.deposit PACK_CRITERION, PACK_LOCAL_LEVEL), whatever the config asks of the
    load (here full sweeps and the velocity test)."""
    config = write_config(tmp_path / "tiny.yaml")
    assert invoke("pack", config, "--out", tmp_path / "other", "--set", "solver.local_level=0",
                  "--set", "solver.criterion=velocity").exit_code == 0
    with h5py.File(packed_run / "pack.h5") as a, h5py.File(tmp_path / "other" / "pack.h5") as b:
        for name in ("center", "angle", "vertices"):
            assert np.array_equal(a["bodies"][name][()], b["bodies"][name][()]), name


def test_the_compaction_solves_and_collides_within_its_own_bounds():
    """The wall moves solve to COMPACTION_TOL at most (a looser solver.tol stays) in
    COMPACTION_MAX_ITER sweeps at most, and collide once a row has moved by
    COMPACTION_REFRESH_DISTANCE, whatever the load's contact.refresh_distance, but never by more
    than the alert / 4 that keeps a pair left out at least alert / 2 apart (contact.persist)."""
    def wall_moves(**groups):
        return compaction.compaction_parameters(Config.model_validate(groups))

    default = wall_moves()
    assert (default.tol, default.max_iter) == (compaction.COMPACTION_TOL,
                                               compaction.COMPACTION_MAX_ITER)
    # The default alert's quarter (0.05 / 4), the most it allows.
    assert default.refresh_distance == compaction.COMPACTION_REFRESH_DISTANCE == 1.25e-2
    assert wall_moves(contact={"refresh_distance": 0.0}).refresh_distance == 1.25e-2
    assert wall_moves(solver={"tol": 0.05, "max_iter": 30}).tol == 0.05
    assert wall_moves(solver={"max_iter": 30}).max_iter == 30
    small_alert = wall_moves(contact={"alert": 4e-3, "refresh_distance": 1e-4})
    assert small_alert.refresh_distance == pytest.approx(1e-3)


def test_unreachable_target_stops_as_jammed_with_the_fraction_reached(tmp_path):
    """Beyond the jamming point the walls press grains they cannot move: the message says
    jammed, names the φ reached and the keys to change; exit code 1, no file."""
    config = write_config(tmp_path / "dense.yaml", {"particles": {"n": 60},
                                                    "compaction": {"target_solid_fraction": 0.95}})
    result = invoke("pack", config, "--out", tmp_path / "dense")
    assert result.exit_code == 1
    assert "jammed at φ = 0.8" in result.output and "0.95" in result.output
    assert "compaction.target_solid_fraction" in result.output
    assert not (tmp_path / "dense" / "pack.h5").exists()


def test_150_grains_pack_at_the_paper_fraction_without_overlap(tmp_path):
    """The paper's φ = 0.84 at 150 grains (its mixing shocks used to overlap by 0.1 d and stop
    the run), with no overlap left (the relaxation's 1e-6 d) and the mixing energy held."""
    config = write_config(tmp_path / "small.yaml", {"particles": {"n": 150},
                                                    "compaction": {"target_solid_fraction": 0.84}})
    assert invoke("pack", config, "--out", tmp_path / "small").exit_code == 0
    attrs = read_pack(tmp_path / "small" / "pack.h5").attrs
    assert attrs["solid_fraction"] == pytest.approx(0.84, abs=0.001)
    assert attrs["final_overlap"] <= 1e-6
    # One cycle per rise of φ by compaction.mix_dphi = 0.005 at least, from the deposit (~0.6).
    assert attrs["mixing_cycles"] >= (0.84 - 0.6) / 0.005 - 1


def test_loose_target(tmp_path):
    config = write_config(tmp_path / "loose.yaml",
                          {"compaction": {"target_solid_fraction": 0.6}})
    assert invoke("pack", config, "--out", tmp_path / "loose").exit_code == 0
    assert read_pack(tmp_path / "loose" / "pack.h5").attrs["solid_fraction"] == pytest.approx(
        0.6, abs=0.005)


@pytest.mark.slow
@pytest.mark.parametrize("target", [0.6, 0.7, 0.8, 0.84])
def test_targets_from_loose_to_dense_at_300_grains(tmp_path, target):
    config = write_config(tmp_path / "c.yaml", {"particles": {"n": 300},
                                                "compaction": {"target_solid_fraction": target}})
    assert invoke("pack", config, "--out", tmp_path / "r").exit_code == 0
    attrs = read_pack(tmp_path / "r" / "pack.h5").attrs
    assert attrs["solid_fraction"] == pytest.approx(target, abs=0.005)
    assert attrs["aspect_ratio"] == pytest.approx(1.2, abs=0.01)


def test_mixing_holds_the_kinetic_energy_it_gave(packed_run):
    """A mixing cycle on the tiny packing: before every shock step the grains carry exactly the
    kinetic energy drawn at the start (the velocities are rescaled after each step), and all
    are at rest after it."""
    from granfrac.nscd.engine import Engine, step_parameters
    from granfrac.rng import stage_rng
    from granfrac.stages import compaction

    stored = read_pack(packed_run / "pack.h5")
    config = load_config(write_config(packed_run.parent / "mix.yaml"))
    engine = Engine(stored.bodies, stored.walls, step_parameters(config))
    energies = []
    step = engine.step

    def recording_step():
        if engine.params.restitution > 0.0:
            energies.append(engine.kinetic_energy())
        return step()

    engine.step = recording_step
    compaction._mix(engine, config, stage_rng(0, "test", "mixing"))
    assert len(energies) == config.compaction.mix_steps
    assert energies[0] > 0.0
    assert np.allclose(energies, energies[0], rtol=1e-12, atol=0.0)
    assert not engine.v[:engine.n_bodies].any()


@pytest.mark.parametrize("phase", [
    lambda engine: compaction.relax_overlaps(engine, Config()),
    lambda engine: compaction._mix(engine, Config(), np.random.default_rng(1)),
], ids=["relaxation", "mixing"])
def test_a_phase_stopped_by_a_guard_gives_back_the_step_parameters(monkeypatch, phase):
    """The relaxation and the mixing set their own step parameters (overlap relaxation;
    restitution, friction, tolerance and sweeps): a guard that stops them (an exception out of
    check_step) must not leave those on the engine."""
    engine = scene_engine([0.5, 0.5], [[0.0, 0.45], [0.95, 0.45]], floor(),
                          overlap_relaxation=0.05, mu_pp=0.4, mu_pw=0.3, tol=3e-5, max_iter=77)
    before = replace(engine.params)

    def tripped(*_):
        raise RuntimeError("guard tripped")

    monkeypatch.setattr(compaction, "check_step", tripped)
    with pytest.raises(RuntimeError, match="guard tripped"):
        phase(engine)
    assert engine.params == before
