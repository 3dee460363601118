"""Sweeps on a local Dask cluster, with a fake packer and a fake runner that write a run's
files in no time (tests/pipeline/test_branch.py sweeps the real stages)."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
from matplotlib.image import imread

from granfrac import sweep
from granfrac.config import config_from_yaml_text
from granfrac.errors import ConfigError, SimulationError
from granfrac.io.load import read_load, write_load

BASE_SEED = 100
FAILING_FRACTION = 0.66  # the runs fail
FAILING_PACKING = 0.62  # the packings fail
PHI = "compaction.target_solid_fraction"

# The workers are other processes that cannot import this test module: ship its functions.
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def fake_modulus(phi: float, seed: int) -> float:
    """E_M / E of a fake run: grows with the solid fraction, shifted a little by the seed."""
    return 2.0 * phi - 1.0 + 0.01 * (seed - BASE_SEED)


def log_call(folder: Path) -> None:
    """Append a line to ``folder/calls``, so that tests can count the calls, with the number of
    threads the task's kernels may use."""
    import numba

    folder.mkdir(parents=True, exist_ok=True)
    with (folder / "calls").open("a") as stream:
        stream.write(f"call threads={numba.get_num_threads()}\n")


def fake_packer(config, pack_dir) -> Path:
    """Log the call in ``pack_dir``; raise for FAILING_PACKING."""
    log_call(Path(pack_dir))
    if config.compaction.target_solid_fraction == FAILING_PACKING:
        raise RuntimeError("synthetic packing failure")
    return Path(pack_dir)


def fake_runner(config, run_dir, pack_dir) -> Path:
    """Write load.h5 and report/summary.json as a real run would, once its packing is made;
    raise for FAILING_FRACTION. Each call is logged in ``run_dir``."""
    run_dir = Path(run_dir)
    assert (Path(pack_dir) / "calls").is_file(), "a run started before its packing"
    log_call(run_dir)
    phi = config.compaction.target_solid_fraction
    if phi == FAILING_FRACTION:
        raise RuntimeError(f"synthetic failure at phi = {phi}")
    modulus = fake_modulus(phi, config.seed)
    strain = np.linspace(0.0, 0.01, 51)
    stress = np.where(strain <= 0.006, modulus * strain, 0.3 * modulus * 0.006)
    zeros = np.zeros_like(strain)
    series = {"step": np.arange(strain.size) * 10.0, "time": strain, "strain": strain,
              "stress_top": stress, "stress_bottom": stress, "broken_fraction": zeros,
              "n_broken": zeros, "kinetic_energy": zeros, "iterations": zeros,
              "residual": zeros, "n_contacts": zeros}
    attrs = {"n_particles": 10, "sample_width": 1.0, "sample_height": 1.2,
             "status": "finished", "stop_reason": "fake", "steps": 500, "wall_time_s": 0.1,
             "non_converged_steps": 0, "mean_iterations": 1.0, "max_residual": 0.0}
    write_load(run_dir / "load.h5", series, [], None, config.to_yaml(), config.seed, None, attrs)
    (run_dir / "report").mkdir(exist_ok=True)
    summary = {"young_modulus": modulus, "peak_stress": float(stress.max()),
               "solver": {"mean_iterations": 1.0, "non_converged_steps": 0},
               "young_modulus_fit": {"n_points": 12, "rule": "fake"}}
    (run_dir / "report" / "summary.json").write_text(json.dumps(summary))
    return run_dir


def write_sweep(folder: Path, vary: dict, **extra) -> Path:
    """A base config and a sweep file over it in ``folder``; returns the sweep file."""
    (folder / "base.yaml").write_text(f"name: base\nseed: {BASE_SEED}\n")
    spec = {"name": "test_sweep", "base": "base.yaml", "vary": vary, "out": "out", **extra}
    path = folder / "sweep.yaml"
    path.write_text(json.dumps(spec))  # JSON is YAML
    return path


def read_rows(out: Path) -> list[dict]:
    with (out / "sweep.csv").open(newline="") as stream:
        return list(csv.DictReader(stream))


def calls(run_dir: Path) -> int:
    return len((run_dir / "calls").read_text().splitlines())


def assert_drawn(path: Path) -> None:
    image = imread(path)[..., :3].mean(axis=2)
    assert image.var() > 1e-3, path


def test_sweep_runs_every_run_once_then_skips_them(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write_sweep(tmp_path, {PHI: [0.7, 0.8]}, repeats=2,
                       set={"loading.max_strain": 0.02})
    out = sweep.run(path, workers=2, packer=fake_packer, runner=fake_runner)
    assert out == (tmp_path / "out").resolve()

    rows = read_rows(out)
    assert [(row[PHI], row["seed"]) for row in rows] == [
        ("0.7", "100"), ("0.7", "101"), ("0.8", "100"), ("0.8", "101")]
    for row in rows:
        run_dir = out / row["run_dir"]
        assert row["run_dir"] == f"{PHI}={row[PHI]}/seed{row['seed']}"
        assert row["pack_dir"] == f"packs/{PHI}={row[PHI]}/seed{row['seed']}"  # φ is packed
        assert (out / row["pack_dir"] / "calls").read_text() == "call threads=1\n"
        assert row["status"] == "finished" and row["error"] == ""
        assert float(row["young_modulus"]) == pytest.approx(
            fake_modulus(float(row[PHI]), int(row["seed"])), rel=1e-12)
        assert row["solver.mean_iterations"] == "1.0"
        assert row["young_modulus_fit.n_points"] == "12"
        assert calls(run_dir) == 1
        assert (run_dir / "calls").read_text() == "call threads=1\n"  # runs fill the cores
        config = config_from_yaml_text(read_load(run_dir / "load.h5").config_yaml)
        assert config.loading.max_strain == 0.02
        assert config.seed == int(row["seed"])
        assert config.compaction.target_solid_fraction == float(row[PHI])
    assert_drawn(out / "sweep.png")
    assert_drawn(out / "curves.png")

    again = read_rows(sweep.run(path, workers=2, packer=fake_packer, runner=fake_runner))
    assert [row["status"] for row in again] == ["skipped"] * 4
    assert [row["young_modulus"] for row in again] == [row["young_modulus"] for row in rows]
    assert all(calls(out / row["run_dir"]) == 1 for row in again)


def test_runs_that_differ_only_in_bond_keys_share_one_packing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write_sweep(tmp_path, {"cohesion.z_target": [6, 4, 3]}, repeats=2)
    rows = read_rows(sweep.run(path, workers=2, packer=fake_packer, runner=fake_runner))
    assert [row["pack_dir"] for row in rows] == ["packs/seed100", "packs/seed101"] * 3
    assert all(row["status"] == "finished" for row in rows)
    out = tmp_path / "out"
    assert sorted(p.name for p in (out / "packs").iterdir()) == ["seed100", "seed101"]
    assert calls(out / "packs" / "seed100") == calls(out / "packs" / "seed101") == 1


def test_a_failed_run_or_packing_is_recorded_and_the_others_finish(tmp_path, monkeypatch):
    from distributed import LocalCluster

    monkeypatch.chdir(tmp_path)
    path = write_sweep(tmp_path, {PHI: [FAILING_FRACTION, FAILING_PACKING, 0.7]})
    # A scheduler given by address; in-process workers start in a fraction of a second.
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:
        with pytest.raises(SimulationError, match="2 of 3 runs failed"):
            sweep.run(path, scheduler=cluster.scheduler_address, packer=fake_packer,
                      runner=fake_runner)
    failed, not_packed, finished = read_rows(tmp_path / "out")
    assert failed["status"] == "failed"
    assert "RuntimeError: synthetic failure at phi = 0.66" in failed["error"]
    assert failed["young_modulus"] == ""
    assert not_packed["status"] == "failed"
    assert "RuntimeError: synthetic packing failure" in not_packed["error"]
    assert not (tmp_path / "out" / not_packed["run_dir"]).exists()
    assert finished["status"] == "finished"
    assert float(finished["young_modulus"]) == pytest.approx(fake_modulus(0.7, BASE_SEED))
    assert_drawn(tmp_path / "out" / "curves.png")


def test_a_two_key_grid_is_planned_in_order_with_its_folders(tmp_path):
    path = write_sweep(tmp_path, {PHI: [0.7, 0.8], "cohesion.z_target": [6, 4]})
    spec = sweep.load_sweep(path)
    runs = sweep.plan_runs(spec, path, tmp_path / "out")
    assert [run.label for run in runs] == [
        f"{PHI}=0.7,cohesion.z_target=6/seed100", f"{PHI}=0.7,cohesion.z_target=4/seed100",
        f"{PHI}=0.8,cohesion.z_target=6/seed100", f"{PHI}=0.8,cohesion.z_target=4/seed100"]
    assert [(r.config.compaction.target_solid_fraction, r.config.cohesion.z_target)
            for r in runs] == [(0.7, 6.0), (0.7, 4.0), (0.8, 6.0), (0.8, 4.0)]
    assert runs[0].run_dir == tmp_path / "out" / runs[0].label
    assert [run.pack_dir.relative_to(tmp_path / "out").as_posix() for run in runs] == [
        f"packs/{PHI}=0.7/seed100", f"packs/{PHI}=0.7/seed100",
        f"packs/{PHI}=0.8/seed100", f"packs/{PHI}=0.8/seed100"]


@pytest.mark.parametrize("change, key", [
    ({"repeat": 2}, "repeat"),
    ({"vary": {PHI: [0.7], "cohesion.z_target": [6], "cohesion.nu": [0.2]}}, "vary"),
    ({"vary": {PHI: []}}, "vary"),
    ({"vary": {"seed": [1, 2]}}, "vary"),
    ({"repeats": 0}, "repeats"),
    ({"set": {PHI: 0.8}}, f"{PHI} is both set and varied"),
    ({"name": "a/b"}, "name"),
    ({"vary": {PHI: [1.5]}}, PHI),
    ({"base": "missing.yaml"}, "missing.yaml"),
])
def test_bad_sweeps_are_refused_naming_the_key_before_anything_runs(tmp_path, change, key):
    vary = change.pop("vary", {PHI: [0.7]})
    path = write_sweep(tmp_path, vary, **change)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        sweep.run(path, packer=fake_packer, runner=fake_runner)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name, key, n_values", [("sweep_fig5.yaml", PHI, 5),
                                                 ("sweep_fig6.yaml", "cohesion.z_target", 4)])
def test_the_paper_s_sweeps_validate(name, key, n_values):
    path = Path(__file__).parents[2] / "configs" / name
    spec = sweep.load_sweep(path)
    assert list(spec.vary) == [key]
    assert len(spec.vary[key]) == n_values
    if (path.parent / spec.base).is_file():
        runs = sweep.plan_runs(spec, path, Path("out"))
        assert len(runs) == n_values * spec.repeats
