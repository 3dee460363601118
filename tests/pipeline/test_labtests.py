"""The Brazilian and biaxial tests on the tiny packing: the confinement the lateral walls hold,
the refusals, and a biaxial run through the command line; a Brazilian run on a grid of
pentagons (the tiny packing's disc is too small)."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from granfrac.config import Config, config_from_yaml_text
from granfrac.io.bonds import BondsFile, read_bonds
from granfrac.io.load import read_load
from granfrac.io.pack import read_pack
from granfrac.nscd.engine import Engine, no_bonds, step_parameters
from granfrac.stages.labtests import biaxial
from granfrac.stages.labtests.biaxial import LATERAL, RAMP_TIME, Biaxial
from granfrac.state import WALL_LEFT, WALL_RIGHT, WALL_TOP

from conftest import invoke

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "labtests"))

SIGMA_3 = 1e-3


def biaxial_engine(run_dir, bonded=None, velocity=1e-4):
    """The Biaxial test of the run's packing at σ3 = SIGMA_3 and its engine, started; without
    ``bonded`` (a BondsFile) the grains are unbonded."""
    pack = read_pack(run_dir / "pack.h5")
    data = config_from_yaml_text(pack.config_yaml).model_dump()
    data["test"] = {"kind": "biaxial", "confining_stress": SIGMA_3}
    data["loading"]["velocity"] = velocity
    config = Config.model_validate(data)
    if bonded is None:
        walls = pack.walls.copy()
        walls.active[[WALL_LEFT, WALL_RIGHT]] = False
        bonded = BondsFile(no_bonds(), walls, "", 0, {}, None, None)
    lab = Biaxial(config, pack, bonded)
    engine = Engine(lab.scene.bodies, lab.scene.walls, step_parameters(config), lab.scene.bonds)
    lab.start(engine)
    return lab, engine


def test_massive_walls_hold_sigma3_on_a_column_of_unbonded_grains(packed_run, monkeypatch):
    """Each wall's force, averaged over the steps of a record, equals σ3 × height within 2%
    at every record once the confinement is on, while the top wall compresses the column; at
    every step it is the wall's momentum balance, F = σ3 H − M (u⁺ − u⁻) / h with u the
    wall's speed into the sample, to round-off."""
    # A short ramp: the loose unbonded column collapses onto itself in any case.
    monkeypatch.setattr(biaxial, "RAMP_TIME", 50.0)
    lab, engine = biaxial_engine(packed_run)
    h = engine.params.dt
    rows = engine.n_bodies + np.array(LATERAL)
    inward = np.array([1.0, -1.0])  # the walls' normals along x: left +x, right -x
    settle = 1500  # the ramp (500 steps), then the loose column collapses for ~600 more
    errors, balance = [], []
    for step in range(1, settle + 1000):
        height = engine.box_size()[1]
        pushed = lab.confinement(engine.time) * height
        u_before = inward * engine.v[rows, 0]
        lab.control(engine)
        engine.step()
        u_after = inward * engine.v[rows, 0]
        force = engine.wall_normal_forces()[list(LATERAL)]
        balance.append(np.abs(force - (pushed - lab.wall_mass * (u_after - u_before) / h)).max()
                       / pushed if pushed > 0 else 0.0)
        if step % 100 == 0:  # a record (loading.record_every's default): each wall's σ3,
            # its force averaged since the last record
            values = lab.measures(engine)
            if step > settle:
                errors.append(np.abs(np.array([values["stress_left"], values["stress_right"]])
                                     / SIGMA_3 - 1.0))
    assert max(balance) < 1e-9
    errors = np.array(errors)
    assert errors.max() < 0.02, errors.max()
    # Meanwhile the top wall compressed the column and the walls moved in as it compacted:
    # they held σ3 on a moving boundary, not on a column at rest.
    width, height = engine.box_size()
    assert height == pytest.approx(lab.scene.height - 1e-4 * engine.time, rel=1e-12)
    assert width < lab.scene.width - 0.05


def test_the_confinement_comes_on_without_overshoot(packed_run, tmp_path):
    """On the bonded sample, the top wall at rest: σ3 follows its ramp, overshoots by less than
    1% and stays within 1% of σ3 from the end of the ramp on."""
    result = invoke("bond", packed_run, "--out", tmp_path / "bonded")
    assert result.exit_code == 0, result.output
    lab, engine = biaxial_engine(packed_run, read_bonds(tmp_path / "bonded" / "bonds.h5"))
    engine.set_wall_velocity(WALL_TOP, (0.0, 0.0))
    ramp_steps = int(round(RAMP_TIME / engine.params.dt))
    share = []
    for _ in range(ramp_steps + 1000):
        lab.control(engine)
        engine.step()
        share.append(lab.measures(engine)["sigma_3"] / SIGMA_3)
    share = np.array(share)
    assert share.max() < 1.01
    assert np.abs(share[ramp_steps:] - 1.0).max() < 0.01
    # The walls' contacts do not creep shut: each step moved the walls by the θ-method's
    # displacement (without the correction of Biaxial.control they closed by h² (1 − θ) F / M
    # a step, 0.015 d over these steps).
    nc = engine.n_contacts
    on_walls = engine.contacts.i[:nc] - engine.n_bodies
    gaps = engine.contacts.gap[:nc][np.isin(on_walls, LATERAL)]
    assert gaps.size and gaps.min() > -1e-3


def test_a_confining_stress_on_a_uniaxial_test_is_refused(packed_run, tmp_path):
    out = tmp_path / "refused"
    result = invoke("load", packed_run, "--out", out, "--set", "test.confining_stress=1e-3")
    assert result.exit_code == 2
    assert "test.confining_stress = 0.001" in result.output
    assert "belongs to test.kind = 'biaxial'" in result.output
    assert not out.exists()
    result = invoke("load", packed_run, "--out", out, "--set", "test.kind=biaxial")
    assert result.exit_code == 2 and "needs test.confining_stress" in result.output


def test_a_brazilian_disc_of_too_few_grains_is_refused(packed_run, tmp_path):
    out = tmp_path / "disc"
    result = invoke("load", packed_run, "--out", out, "--set", "test.kind=brazilian")
    assert result.exit_code == 2
    assert "fewer than the 100 it needs" in result.output
    assert not (out / "load.h5").exists()


@pytest.fixture(scope="module")
def biaxial_run(packed_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("biaxial") / "run"
    succeed(("load", packed_run, "--out", out, "--set", "test.kind=biaxial",
             "--set", "test.confining_stress=5e-4"), ("report", out))
    return out


def succeed(*commands) -> None:
    """Run each command line, in order; each must succeed."""
    for args in commands:
        result = invoke(*args)
        assert result.exit_code == 0, result.output


def test_a_biaxial_run_records_sigma1_sigma3_and_the_volumetric_strain(biaxial_run):
    load = read_load(biaxial_run / "load.h5")
    s = load.series
    assert load.attrs["test_kind"] == "biaxial" and load.attrs["status"] == "finished"
    assert load.specimen is not None and load.specimen.walls.active.all()
    width, height = s["width"], s["height"]
    np.testing.assert_allclose(s["volumetric_strain"],
                               1 - width * height / (width[0] * height[0]), atol=2e-3)
    # σ1 is the top and bottom walls' mean force over the current width.
    np.testing.assert_allclose(s["sigma_1"], 0.5 * (s["stress_top"] + s["stress_bottom"]))
    # The lateral walls, on rollers, carry no axial load by friction: up to the peak the
    # platens agree on average within 5% of σ3 (walls fixed along their lines took up to
    # 2 μ_pw σ3 H / W of it, 1.2 σ3 here; one record at a burst can differ by σ3 either way).
    peak = np.argmax(s["sigma_1"])
    loaded = s["sigma_1"][: peak + 1] > 0.1 * s["sigma_1"][peak]
    gap = (s["stress_top"] - s["stress_bottom"])[: peak + 1][loaded]
    assert abs(gap.mean()) < 0.05 * 5e-4
    summary = json.loads((biaxial_run / "report" / "summary.json").read_text())
    test = summary["test"]
    assert test["kind"] == "biaxial" and test["confining_stress"] == 5e-4
    assert test["sigma_1_peak"] == pytest.approx(test["deviator_peak"] + 5e-4, rel=1e-12)
    assert test["sigma_1_peak"] == pytest.approx(summary["peak_stress"], rel=1e-12)
    # Up to the peak the walls held σ3: half the records within 1%, none beyond 50%.
    assert test["confinement_error"]["median"] < 0.01
    assert test["confinement_error"]["max"] < 0.5


@pytest.fixture(scope="module")
def brazilian_run(tmp_path_factory):
    """A Brazilian test on a 20 × 20 grid of bonded pentagons (tests/labtests), through the
    command line: bond, load and report."""
    from test_brazilian import packing  # tests/labtests

    from granfrac.io.pack import write_pack

    bodies, walls, _ = packing()
    config = Config.model_validate({
        "name": "grid", "seed": 1,
        "loading": {"velocity": 2e-4, "record_every": 10, "snapshot_every": 500,
                    "checkpoint_every": 5000, "max_strain": 0.004},
        "solver": {"tol": 1e-4}})
    run = tmp_path_factory.mktemp("brazilian") / "run"
    write_pack(run / "pack.h5", bodies, walls, config.to_yaml(), 1,
               {"solid_fraction": float(bodies.mass.sum() / 400.0), "aspect_ratio": 1.0})
    succeed(("load", run, "--set", "test.kind=brazilian", "--set", "test.diameter=15"),
            ("report", run), ("export", run))
    return run


def test_a_brazilian_run_reports_its_disc(brazilian_run):
    load = read_load(brazilian_run / "load.h5")
    specimen = load.specimen
    assert load.attrs["test_kind"] == "brazilian" and load.attrs["status"] == "finished"
    assert all(s.center.shape == (specimen.bodies.n, 2) for s in load.snapshots)
    summary = json.loads((brazilian_run / "report" / "summary.json").read_text())
    test = summary["test"]
    assert summary["n_particles"] == specimen.bodies.n == test["n_grains"]
    force = load.series["force"]
    assert test["peak_force"] == force.max()
    assert test["tensile_strength"] == pytest.approx(2 * force.max() / (np.pi * 15.0),
                                                     rel=1e-12)
    assert summary["peak_stress"] == pytest.approx(test["tensile_strength"], rel=1e-9)
    assert (brazilian_run / "report" / "force_displacement.png").stat().st_size > 10_000
