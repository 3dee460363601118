"""Stages run again from a run's files (stages.branch, DESIGN §6) on the tiny packing: ``bond``
and ``load`` with ``--set`` and ``--out`` store the overrides in the new file's config and
record them, refuse the keys of earlier stages before writing anything, and never modify the
parent folder; a real sweep over a bond key packs once and branches each run from it."""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import invoke, stage_on_copy, write_config
from granfrac import sweep
from granfrac.config import config_from_yaml_text, differences
from granfrac.io.bonds import read_bonds
from granfrac.io.hdf5 import file_sha256
from granfrac.io.load import read_load
from granfrac.io.pack import read_pack

SHORT = "loading.max_strain=5e-4"  # a load of a few hundred steps


def contents(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` and its SHA-256: what a branch must leave as it was."""
    return {str(p.relative_to(folder)): file_sha256(p) for p in sorted(folder.rglob("*"))
            if p.is_file()}


def read_rows(out: Path) -> list[dict]:
    with (out / "sweep.csv").open(newline="") as stream:
        return list(csv.DictReader(stream))


def stored(path: Path):
    """The config stored in a pack.h5, bonds.h5 or load.h5."""
    reader = {"pack.h5": read_pack, "bonds.h5": read_bonds, "load.h5": read_load}[path.name]
    return config_from_yaml_text(reader(path).config_yaml)


@pytest.fixture(scope="module")
def bonded(packed_run, tmp_path_factory):
    """A copy of the tiny packing, bonded: RUN_DIR with pack.h5 and bonds.h5."""
    return stage_on_copy(packed_run, tmp_path_factory.mktemp("branch") / "bonded", "bond")


def test_bond_branch_stores_and_records_its_overrides(packed_run, tmp_path):
    before = contents(packed_run)
    out = tmp_path / "branch"
    result = invoke("bond", packed_run, "--out", out, "--set", "cohesion.sigma_r=0.01",
                    "--set", "loading.velocity=2e-4")
    assert result.exit_code == 0, result.output
    assert contents(packed_run) == before
    assert file_sha256(out / "pack.h5") == before["pack.h5"]
    config = stored(out / "bonds.h5")
    assert differences(stored(packed_run / "pack.h5"), config) == {
        "cohesion.sigma_r": (5e-3, 0.01), "loading.velocity": (1e-4, 2e-4)}
    bonded = read_bonds(out / "bonds.h5")
    assert bonded.attrs["overrides"] == ["cohesion.sigma_r=0.01", "loading.velocity=2e-4"]
    np.testing.assert_allclose(bonded.bonds.dn_max, 0.01 * bonded.bonds.l0)  # l0 σr / E


def test_bond_in_place_starts_again_from_the_packing_s_config(bonded, tmp_path):
    run = shutil.copytree(bonded, tmp_path / "run")
    assert invoke("bond", run, "--set", "cohesion.z_target=4").exit_code == 0
    reduced = read_bonds(run / "bonds.h5")
    assert reduced.attrs["coordination"] == pytest.approx(4.0, abs=0.02)
    assert reduced.attrs["overrides"] == ["cohesion.z_target=4"]
    assert invoke("bond", run).exit_code == 0
    again = read_bonds(run / "bonds.h5")
    assert again.attrs["overrides"] == []
    assert stored(run / "bonds.h5") == stored(run / "pack.h5")


@pytest.mark.parametrize("command, override, expected", [
    ("bond", "particles.n=50", "particles.n = 50: the bond stage accepts only cohesion.*, "
                               "loading.*, test.*, solver.*, time.*, contact.*, guards.*"),
    ("bond", "compaction.target_solid_fraction=0.8",
     "compaction.target_solid_fraction = 0.8: the bond stage accepts only cohesion.*"),
    ("bond", "seed=3", "seed = 3: the bond stage accepts only"),
    ("load", "cohesion.sigma_r=0.01", "cohesion.sigma_r = 0.01: the load stage accepts only "
                                      "loading.*, test.*, solver.*, time.*, contact.*, guards.*"),
    ("load", "deposit.gravity=0.1", "deposit.gravity = 0.1: the load stage accepts only"),
    ("load", "loading.velocity=-1", "loading.velocity = -1: expected a number, velocity > 0"),
    ("bond", "cohesion.sigmar=1", "cohesion.sigmar: unknown key (did you mean "
                                  "cohesion.sigma_r?)"),
])
@pytest.mark.parametrize("branch", [True, False])
def test_refused_overrides_exit_2_and_write_nothing(bonded, tmp_path, command, override,
                                                    expected, branch):
    before = contents(bonded)
    out = tmp_path / "branch"
    result = invoke(command, bonded, *(["--out", out] if branch else []), "--set", override)
    assert result.exit_code == 2
    assert f"error: --set {override}: {expected}" in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not out.exists()
    assert contents(bonded) == before


def test_a_branch_into_a_folder_of_another_run_is_refused(bonded, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(bonded / "bonds.h5", other / "pack.h5")
    result = invoke("bond", bonded, "--out", other)
    assert result.exit_code == 2
    assert "holds another run" in result.output
    assert sorted(p.name for p in other.iterdir()) == ["pack.h5"]


def test_load_branch_links_the_parent_s_files_and_loads_with_its_overrides(bonded, tmp_path):
    before = contents(bonded)
    out = tmp_path / "branch"
    result = invoke("load", bonded, "--out", out, "--set", SHORT, "--set", "solver.tol=5e-5")
    assert result.exit_code == 0, result.output
    assert contents(bonded) == before
    for name in ("pack.h5", "bonds.h5"):  # the load stage's check that they belong together
        assert file_sha256(out / name) == before[name]
    loaded = read_load(out / "load.h5")
    assert loaded.attrs["overrides"] == [SHORT, "solver.tol=5e-5"]
    assert differences(stored(bonded / "bonds.h5"), stored(out / "load.h5")) == {
        "loading.max_strain": (0.02, 5e-4), "solver.tol": (1e-4, 5e-5)}
    assert loaded.attrs["stop_reason"] == "max_strain"
    assert loaded.series["strain"][-1] == pytest.approx(5e-4, rel=0.05)


def test_load_without_bonds_bonds_first_with_the_overrides(packed_run, tmp_path):
    before = contents(packed_run)
    out = tmp_path / "branch"
    result = invoke("load", packed_run, "--out", out, "--set", SHORT)
    assert result.exit_code == 0, result.output
    assert contents(packed_run) == before
    assert read_bonds(out / "bonds.h5").attrs["overrides"] == [SHORT]
    assert stored(out / "bonds.h5").loading.max_strain == 5e-4


def test_in_place_set_does_not_replace_a_run_of_other_values_nor_change_a_resume(bonded,
                                                                                 tmp_path):
    run = shutil.copytree(bonded, tmp_path / "run")
    assert invoke("load", run, "--set", SHORT).exit_code == 0
    path = run / "load.h5"
    written = file_sha256(path)

    other = invoke("load", run, "--set", "loading.max_strain=4e-4")
    assert other.exit_code == 2
    assert (f"{path} holds a run made with loading.max_strain = 0.0005, not 0.0004: --set does "
            "not replace it; give --out NEW_DIR") in other.output
    changed = invoke("load", run, "--resume", "--set", "loading.max_strain=4e-4")
    assert changed.exit_code == 2
    assert ("--resume continues the run with its own config, and --set would change "
            "loading.max_strain from 0.0005 to 0.0004") in changed.output
    assert file_sha256(path) == written

    # A resume keeps the overrides of the run it continues, given again or not.
    for given in (["--set", SHORT], []):
        result = invoke("load", run, "--resume", *given)
        assert result.exit_code == 0, result.output
        assert read_load(path).attrs["overrides"] == [SHORT]
        assert stored(path).loading.max_strain == 5e-4


# A tiny scene that packs in about a second (few grains, fast walls) and loads for a few hundred
# steps: the sweep's real stages, end to end.
SWEEP_SCENE = {"particles": {"n": 40},
               "compaction": {"target_solid_fraction": 0.7, "wall_velocity": 0.02},
               "loading": {"velocity": 1.0e-4, "max_strain": 5e-4, "record_every": 10,
                           "snapshot_every": 400, "checkpoint_every": 1000}}


def test_a_real_sweep_over_a_bond_key_packs_once_and_branches_every_run(tmp_path, monkeypatch):
    from distributed import LocalCluster

    monkeypatch.chdir(tmp_path)
    write_config(tmp_path / "base.yaml", SWEEP_SCENE)
    spec = {"name": "branch_sweep", "base": "base.yaml", "out": "out",
            "vary": {"cohesion.sigma_r": [0.005, 0.01]}}
    (tmp_path / "sweep.yaml").write_text(json.dumps(spec))  # JSON is YAML
    # One in-process worker: the packing, then the two runs.
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:
        out = sweep.run(tmp_path / "sweep.yaml", scheduler=cluster.scheduler_address)
        rows = read_rows(out)
        # Run again with one run to redo: it branches again from the packing, not made again.
        made = (out / "packs" / "seed7" / "pack.h5").stat().st_mtime_ns
        (out / rows[1]["run_dir"] / "report" / "summary.json").unlink()
        again = read_rows(sweep.run(tmp_path / "sweep.yaml",
                                    scheduler=cluster.scheduler_address))
    assert [row["status"] for row in rows] == ["finished", "finished"]
    assert [row["status"] for row in again] == ["skipped", "finished"]
    assert (out / "packs" / "seed7" / "pack.h5").stat().st_mtime_ns == made
    assert [row["pack_dir"] for row in rows] == ["packs/seed7", "packs/seed7"]
    packing = file_sha256(out / "packs" / "seed7" / "pack.h5")
    assert sorted(p.name for p in (out / "packs").iterdir()) == ["seed7"]
    for row, sigma_r in zip(rows, [0.005, 0.01]):
        run_dir = out / row["run_dir"]
        assert file_sha256(run_dir / "pack.h5") == packing
        assert stored(run_dir / "load.h5").cohesion.sigma_r == sigma_r
        assert float(row["young_modulus"]) > 0
    assert read_bonds(out / rows[0]["run_dir"] / "bonds.h5").attrs["overrides"] == []
    assert read_bonds(out / rows[1]["run_dir"] / "bonds.h5").attrs["overrides"] == [
        "cohesion.sigma_r=0.01"]
