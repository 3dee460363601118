"""Long runs: a signal checkpoints the load and the resume gives the uninterrupted series bit for
bit; checkpoints by time; the memory estimate against measured memory, and the refusal of a
scene the machine cannot hold; ``granfrac status`` on runs in each state."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import invoke, write_config
from granfrac import resources
from granfrac.config import config_from_yaml_text, load_config
from granfrac.errors import Interrupted, SimulationError
from granfrac.io.load import read_load, write_load
from granfrac.io.pack import BODY_FIELDS, read_pack, write_pack
from granfrac.progress import null_progress
from granfrac.stages import load as load_stage
from granfrac.stages import pack as pack_stage
from granfrac.stages.sample import box_size, tiled

ENV = dict(os.environ, NUMBA_NUM_THREADS="1")
GRANFRAC = [sys.executable, "-m", "granfrac"]


def bonded_copy(loaded_run: Path, run: Path) -> Path:
    """``run``: the tiny sample's pack.h5 and bonds.h5, no load.h5."""
    run.mkdir()
    for name in ("pack.h5", "bonds.h5"):
        shutil.copy(loaded_run / name, run / name)
    return run


def assert_same_test(resumed, reference) -> None:
    """Series (but the wall time), snapshots and final state bit for bit."""
    assert resumed.series.keys() == reference.series.keys()
    for name in reference.series:
        np.testing.assert_array_equal(resumed.series[name], reference.series[name], name)
    assert [s.step for s in resumed.snapshots] == [s.step for s in reference.snapshots]
    for ours, theirs in zip(resumed.snapshots, reference.snapshots):
        np.testing.assert_array_equal(ours.center, theirs.center)
        np.testing.assert_array_equal(ours.broken, theirs.broken)


def start_and_signal(argv: list[str], phase: str, signals: list[int]):
    """Start ``argv``, wait for its first progress line of ``phase`` on stderr, send
    ``signals``; return (exit code, all of stderr)."""
    child = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=ENV)
    seen = []
    for line in child.stderr:
        seen.append(line)
        if line.startswith(f"[{phase}]"):
            break
    else:
        child.wait()
        pytest.fail(f"no [{phase}] progress line before the end: {''.join(seen)}")
    for signum in signals:
        child.send_signal(signum)
    _, rest = child.communicate(timeout=120)
    return child.returncode, "".join(seen) + rest


@pytest.mark.parametrize("signums, code", [([signal.SIGINT, signal.SIGINT], 130),
                                           ([signal.SIGTERM], 143)],
                         ids=["sigint-twice", "sigterm"])
def test_a_signal_checkpoints_the_load_and_the_resume_is_exact(loaded_run, tmp_path, signums,
                                                               code):
    """A real ``granfrac load`` process, signalled once it reports progress (twice for Ctrl-C:
    the second comes while the step ends or the checkpoint is written), exits with 128 + the
    signal and the message, leaving an ``interrupted`` load.h5; ``--resume`` ends with the
    series of the uninterrupted run."""
    run = bonded_copy(loaded_run, tmp_path / "run")
    returncode, stderr = start_and_signal([*GRANFRAC, "load", str(run)], "load", signums)
    assert returncode == code, stderr
    assert "interrupted at step " in stderr
    assert f"continue with `granfrac load {run} --resume`" in stderr
    stopped = read_load(run / "load.h5")
    assert stopped.attrs["status"] == "interrupted"
    assert stopped.attrs["stop_reason"] == signal.Signals(signums[0]).name
    reference = read_load(loaded_run / "load.h5")
    assert 0 < stopped.checkpoint_step < reference.attrs["steps"]
    assert f"interrupted at step {stopped.checkpoint_step} " in stderr
    result = invoke("load", run, "--resume")
    assert result.exit_code == 0, result.output
    assert_same_test(read_load(run / "load.h5"), reference)


def test_a_signal_stops_the_pack_stage_with_its_exit_code(tmp_path):
    config = write_config(tmp_path / "tiny.yaml")
    returncode, stderr = start_and_signal(
        [*GRANFRAC, "pack", str(config), "--out", str(tmp_path / "run")], "deposit",
        [signal.SIGTERM])
    assert returncode == 143, stderr
    assert "interrupted at step " in stderr and "of the deposit" in stderr
    assert "it starts from the start" in stderr
    assert not (tmp_path / "run" / "pack.h5").exists()
    assert not any(tmp_path.joinpath("run").glob(".*tmp*"))


def test_a_stopped_pack_starts_again_from_its_last_phase_and_gives_the_same_packing(
        packed_run, tmp_path):
    """SIGTERM at the end of the first compaction round (the tiny packing takes two): the
    stage stops in the second, keeps the first's end in pack_phase.h5, and run again gives the
    packing of an uninterrupted run bit for bit."""
    config = load_config(write_config(tmp_path / "tiny.yaml"))
    run = tmp_path / "run"
    sent = []

    def progress(phase, done, total, until=None, **fields):
        if phase == "compaction" and done == total and not sent:  # the first round ends
            sent.append(done)
            os.kill(os.getpid(), signal.SIGTERM)

    with pytest.raises(Interrupted) as stopped:
        pack_stage.run(config, run, progress)
    assert stopped.value.exit_code == 143
    assert "of the compaction" in str(stopped.value)
    assert "starts from the end of its compaction round 1" in str(stopped.value)
    assert not (run / "pack.h5").exists() and (run / pack_stage.PHASE_FILE).exists()
    assert status_of(run)["pack_phase"] == "compaction round 1"
    pack_stage.run(config, run, null_progress)
    ours, reference = read_pack(run / "pack.h5"), read_pack(packed_run / "pack.h5")
    for name in BODY_FIELDS:
        np.testing.assert_array_equal(getattr(ours.bodies, name),
                                      getattr(reference.bodies, name), name)
    np.testing.assert_array_equal(ours.walls.point, reference.walls.point)
    assert ours.attrs == reference.attrs
    assert not (run / pack_stage.PHASE_FILE).exists()


class Stop(Exception):
    pass


class Clock:
    """Seconds that pass only when the test says so."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_a_checkpoint_falls_due_by_time_between_step_checkpoints(loaded_run, tmp_path):
    """checkpoint_minutes = 1 and 20 s per record (every 10 steps): the first checkpoint is
    written at the step where a minute has passed (step 30), before the first by steps
    (checkpoint_every = 1000), and the run resumed from it ends as the uninterrupted one."""
    run = bonded_copy(loaded_run, tmp_path / "run")
    clock = Clock()

    def progress(phase, done, total, until=None, **fields):
        if (run / "load.h5").exists():
            raise Stop
        clock.now += 20.0

    with pytest.raises(Stop):
        load_stage.run(run, progress, overrides=["loading.checkpoint_minutes=1"], clock=clock)
    stopped = read_load(run / "load.h5")
    assert stopped.attrs["status"] == "running"
    assert stopped.checkpoint_step == 30
    result = invoke("load", run, "--resume")
    assert result.exit_code == 0, result.output
    assert_same_test(read_load(run / "load.h5"), read_load(loaded_run / "load.h5"))


# --- resources ----------------------------------------------------------------------------------


def measured_load_memory(run: Path, steps: int) -> tuple[float, float]:
    """(peak resident memory of ``granfrac load`` on ``run`` for about ``steps`` steps, the
    estimate for it)."""
    config = config_from_yaml_text(read_pack(run / "pack.h5").config_yaml)
    height = box_size(read_pack(run / "pack.h5").walls)[1]
    strain = steps * config.loading.velocity * config.time.dt / height
    argv = [*GRANFRAC, "load", str(run), "--set", f"loading.max_strain={strain:.6g}"]
    code, peak = resources.peak_memory(argv, env=ENV, log=run / "log.txt")
    assert code == 0, (run / "log.txt").read_text()
    (estimate,) = resources.estimate_run_dir(run, [f"loading.max_strain={strain:.6g}"])
    return peak, estimate.memory


def test_the_memory_estimate_is_within_a_factor_2_of_the_measured_peak(packed_run, tmp_path):
    """The load stage's peak resident memory at 100 grains and at 10 000 (the tiny packing
    tiled 10 × 10), against the estimate: each within a factor 2, and so is the growth between
    them (the per-grain part, which decides for large scenes; at 10 000 grains it is about
    40 MB, well above the few MB by which the peak of one size varies).
"""
    small = tmp_path / "small"
    small.mkdir()
    shutil.copy(packed_run / "pack.h5", small / "pack.h5")
    stored = read_pack(packed_run / "pack.h5")
    bodies, walls = tiled(stored.bodies, stored.walls, 10, 10)
    large = tmp_path / "large"
    large.mkdir()
    write_pack(large / "pack.h5", bodies, walls, stored.config_yaml, stored.seed,
               dict(stored.attrs, n_particles=bodies.n))
    # A run that compiles kernels peaks higher (resources.COMPILE_PEAK): this one makes sure
    # that the measured ones find them all in the cache.
    measured_load_memory(small, 10)
    for name in ("bonds.h5", "load.h5"):
        (small / name).unlink()
    (peak_small, est_small), (peak_large, est_large) = (measured_load_memory(small, 50),
                                                        measured_load_memory(large, 50))
    for peak, estimate in ((peak_small, est_small), (peak_large, est_large)):
        assert 0.5 < estimate / peak < 2.0, (estimate / resources.MB, peak / resources.MB)
    growth = (est_large - est_small) / (peak_large - peak_small)
    assert 0.5 < growth < 2.0, (growth, peak_small / resources.MB, peak_large / resources.MB)


def test_a_scene_larger_than_the_machine_is_refused_with_the_numbers(tmp_path):
    config = write_config(tmp_path / "tiny.yaml")
    for command in ("pack", "run"):
        result = invoke(command, config, "--out", tmp_path / "huge", "--set",
                        "particles.n=1000000000", "--dry-run")
        assert result.exit_code == 2, result.output
        assert "particles.n = 1000000000" in result.output
        assert "TB of memory" in result.output and "grains fit" in result.output
    result = invoke("pack", config, "--out", tmp_path / "huge", "--set", "particles.n=1000000000")
    assert result.exit_code == 2
    assert not (tmp_path / "huge").exists()


def test_a_dry_run_prints_the_estimate_and_writes_nothing(tmp_path):
    config = write_config(tmp_path / "tiny.yaml")
    result = invoke("run", config, "--out", tmp_path / "run", "--dry-run")
    assert result.exit_code == 0, result.output
    assert "pack: 100 grains" in result.output and "load: 100 grains" in result.output
    assert "ms per step" in result.output and "at most" in result.output
    assert not (tmp_path / "run").exists()


# --- status -------------------------------------------------------------------------------------


def status_of(run: Path) -> dict:
    result = invoke("status", run, "--json")
    assert result.exit_code == 0, result.output
    return json.loads(result.output)


def with_load_attrs(source: Path, run: Path, **changes) -> Path:
    """``run``: a copy of ``source`` whose load.h5 has its attributes changed."""
    shutil.copytree(source, run)
    stored = read_load(run / "load.h5")
    write_load(run / "load.h5", stored.series, stored.snapshots, stored.checkpoint,
               stored.config_yaml, stored.seed, run / "bonds.h5", dict(stored.attrs, **changes))
    return run


def test_status_of_a_packed_and_of_a_finished_run(packed_run, loaded_run):
    packed = status_of(packed_run)
    assert packed["stages"] == {"pack": True, "bond": False, "load": False, "report": False}
    assert packed["load"] is None
    assert packed["config_differences"]["particles.n"] == 100
    assert "loading.velocity" in packed["config_differences"]
    assert "cohesion.E" not in packed["config_differences"]
    finished = status_of(loaded_run)
    reference = read_load(loaded_run / "load.h5")
    assert finished["stages"]["load"] is True
    load = finished["load"]
    assert load["status"] == "finished" and load["steps"] == reference.attrs["steps"]
    assert load["checkpoint_step"] == reference.attrs["steps"]
    stress = 0.5 * (reference.series["stress_top"] + reference.series["stress_bottom"])
    assert load["peak_stress"] == pytest.approx(stress.max(), rel=1e-12)
    assert load["strain"] == reference.series["strain"][-1]
    assert load["age_s"] >= 0
    text = invoke("status", loaded_run).output
    assert "load: finished" in text and "peak so far" in text and "last checkpoint" in text


def test_status_of_interrupted_failed_running_and_killed_runs(loaded_run, tmp_path):
    interrupted = with_load_attrs(loaded_run, tmp_path / "interrupted", status="interrupted",
                                  stop_reason="SIGINT")
    assert status_of(interrupted)["load"]["status"] == "interrupted"
    assert status_of(interrupted)["stages"]["load"] is False
    assert "--resume" in invoke("status", interrupted).output
    failed = tmp_path / "failed"
    shutil.copytree(loaded_run, failed)
    load_stage.mark_failed(failed / "load.h5", failed / "bonds.h5",
                           SimulationError("diverged", step=5, cause="nan"))
    assert status_of(failed)["load"]["status"] == "failed"
    # A process whose command line names granfrac stands for the running load.
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", "granfrac"])
    try:
        running = with_load_attrs(loaded_run, tmp_path / "running", status="running",
                                  pid=child.pid)
        assert status_of(running)["load"]["status"] == "running"
    finally:
        child.kill()
        child.wait()
    assert status_of(running)["load"]["status"] == "stopped"


def test_status_imports_no_numba(loaded_run):
    code = ("import sys; from granfrac.cli import cli; "
            f"cli(['status', {str(loaded_run)!r}, '--json'], standalone_mode=False); "
            "assert 'numba' not in sys.modules, 'numba imported'")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["load"]["status"] == "finished"


def test_a_sweep_resumes_the_runs_that_stopped_mid_load(loaded_run, tmp_path):
    from granfrac.sweep import _stopped_mid_load

    for status, resumes in (("interrupted", True), ("running", True), ("failed", False)):
        run = with_load_attrs(loaded_run, tmp_path / status, status=status)
        assert _stopped_mid_load(run / "load.h5") is resumes, status
    assert _stopped_mid_load(loaded_run / "load.h5") is False
    assert _stopped_mid_load(tmp_path / "none" / "load.h5") is False


def _ctrl_c_default() -> None:
    """In the child: SIGINT's default action, as at a terminal (a shell's background job, the
    test runner perhaps, starts with SIGINT ignored, and the child would inherit that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_ctrl_c_on_a_sweep_checkpoints_its_runs_and_the_sweep_continues_them(loaded_run,
                                                                            tmp_path):
    """Ctrl-C (SIGINT to the sweep's process group, workers included) once a run has written
    its first checkpoint (step 1000 of about 9000): exit 130, the run's load.h5
    ``interrupted``; the sweep run again continues it to the series of the uninterrupted tiny
    run."""
    write_config(tmp_path / "tiny.yaml")
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text(json.dumps({
        "name": "stopped", "base": "tiny.yaml", "vary": {"loading.stop_drop": [0.5]},
        "out": str(tmp_path / "out")}))
    load_file = tmp_path / "out" / "loading.stop_drop=0.5" / "seed7" / "load.h5"
    child = subprocess.Popen([*GRANFRAC, "sweep", str(sweep_file), "--workers", "1"],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             env=ENV, start_new_session=True, preexec_fn=_ctrl_c_default)
    while not load_file.exists() and child.poll() is None:
        time.sleep(0.05)
    os.killpg(child.pid, signal.SIGINT)
    output, _ = child.communicate(timeout=120)
    assert child.returncode == 130, output
    assert "run the same `granfrac sweep` again" in output
    assert read_load(load_file).attrs["status"] == "interrupted"
    done = subprocess.run([*GRANFRAC, "sweep", str(sweep_file), "--workers", "1"],
                          capture_output=True, text=True, env=ENV)
    assert done.returncode == 0, done.stderr
    resumed, reference = read_load(load_file), read_load(loaded_run / "load.h5")
    for name in reference.series:
        np.testing.assert_array_equal(resumed.series[name], reference.series[name], name)
