"""The guards of the load stage (stages/guards.py) on the tiny sample: a run forced to trip one
stops with exit code 1 and a message naming the step and the cause, keeps its last checkpoint,
and, the cause removed, resumes to the series of an uninterrupted run. Also: steps that hit
``solver.max_iter`` are counted, and a warning says when they are too many."""

import signal
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from conftest import invoke, with_config
from granfrac.io.bonds import read_bonds
from granfrac.io.load import read_load
from granfrac.io.pack import read_pack
from granfrac.nscd import engine as engine_module
from granfrac.report.summary import summarize
from granfrac.stages import interrupt, load as load_stage
from granfrac.stages.guards import check_step

CHECKPOINT_EVERY = 200
# A fast, short test of the tiny sample (it fails within about 800 steps), with checkpoints.
SCENE = {"loading": {"velocity": 1.0e-3, "max_strain": 0.01, "record_every": 10,
                     "snapshot_every": 100, "checkpoint_every": CHECKPOINT_EVERY}}


@dataclass
class Trace:
    """What the guards saw at every step of a load run: a drop-in for ``check_step``."""

    step: list = field(default_factory=list)
    energy_per_grain: list = field(default_factory=list)
    overlap: list = field(default_factory=list)
    converged: list = field(default_factory=list)

    def __call__(self, engine, stats, guards, phase):
        energy = check_step(engine, stats, guards, phase)
        self.step.append(engine.step_count)
        self.energy_per_grain.append(energy / engine.n_bodies)
        self.overlap.append(-stats.min_gap)
        self.converged.append(stats.converged)
        return energy


def traced_load(run: Path, *args) -> tuple[Trace, str]:
    """``granfrac load RUN *args`` with every step's guard values recorded; exit code 0."""
    trace = Trace()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(load_stage, "check_step", trace)
        result = invoke("load", run, *args)
    assert result.exit_code == 0, result.output
    return trace, result.output


@dataclass
class LoadedRun:
    """A finished load run, what its guards saw, and what the command printed."""

    run: Path
    trace: Trace
    output: str


@pytest.fixture(scope="module")
def reference(packed_run, tmp_path_factory):
    """The scene loaded without interruption, and the guard values of each of its steps."""
    run = with_config(packed_run, tmp_path_factory.mktemp("guards") / "reference", SCENE)
    trace, output = traced_load(run)
    return LoadedRun(run, trace, output)


def first_step_above(trace: Trace, values: list) -> tuple[float, int]:
    """(bound, step): the largest value up to the first checkpoint, and the first later step
    that exceeds it, so that a guard at that bound trips there and nowhere before."""
    steps, values = np.array(trace.step), np.array(values)
    bound = values[steps <= CHECKPOINT_EVERY].max()
    later = np.flatnonzero((steps > CHECKPOINT_EVERY) & (values > bound))
    assert later.size, "the value never exceeds its early maximum: no step to trip the guard at"
    return float(bound), int(steps[later[0]])


def assert_series_equal(series: dict, expected: dict, up_to_step: float = np.inf) -> None:
    """``series`` is ``expected`` (bit for bit) cut after ``up_to_step``."""
    keep = expected["step"] <= up_to_step
    assert series.keys() == expected.keys()
    for name in expected:
        np.testing.assert_array_equal(series[name], expected[name][keep], name)


def assert_stops_and_resumes(reference: LoadedRun, run: Path, step: int, cause: str,
                             remove_cause) -> None:
    """``granfrac load`` stops at ``step`` naming ``cause`` and keeps the last checkpoint before
    it; after ``remove_cause()``, ``--resume`` ends with the reference's series."""
    result = invoke("load", run)
    assert result.exit_code == 1, result.output
    assert f"step {step}: load: " in result.output and cause in result.output
    kept = read_load(run / "load.h5")
    last_checkpoint = (step - 1) // CHECKPOINT_EVERY * CHECKPOINT_EVERY
    assert kept.attrs["status"] == "failed"
    reason = kept.attrs["stop_reason"]
    assert f"step {step}: load: " in reason and cause in reason
    assert kept.checkpoint_step == last_checkpoint
    expected = read_load(reference.run / "load.h5").series
    assert_series_equal(kept.series, expected, last_checkpoint)
    remove_cause()
    result = invoke("load", run, "--resume")
    assert result.exit_code == 0, result.output
    resumed = read_load(run / "load.h5")
    assert resumed.attrs["status"] == "finished"
    assert_series_equal(resumed.series, expected)


@pytest.mark.parametrize("guard, cause", [
    ("max_kinetic_energy", "exceeds guards.max_kinetic_energy"),
    ("max_overlap", "exceeds guards.max_overlap"),
])
def test_a_tripped_bound_stops_the_run_and_a_resume_finishes_it(reference, tmp_path, guard,
                                                                 cause):
    """The bound set to the largest value of the first checkpoint interval: the run trips at
    the first later step above it; restoring the bound lets ``--resume`` finish."""
    values = {"max_kinetic_energy": reference.trace.energy_per_grain,
              "max_overlap": reference.trace.overlap}[guard]
    bound, step = first_step_above(reference.trace, values)
    run = with_config(reference.run, tmp_path / "run", {"guards": {guard: bound}})
    assert_stops_and_resumes(reference, run, step, cause,
                             lambda: with_config(reference.run, run, {}))


def test_non_finite_velocities_stop_the_run_and_a_resume_finishes_it(reference, tmp_path,
                                                                    monkeypatch):
    """The solver kernel patched to return a NaN velocity at one step, then restored."""
    step = CHECKPOINT_EVERY + CHECKPOINT_EVERY // 2
    solve = engine_module.solve_interactions
    calls = []

    def solve_then_poison(v, *args):
        out = solve(v, *args)
        calls.append(1)
        if len(calls) == step:
            v[0, 0] = np.nan
        return out

    monkeypatch.setattr(engine_module, "solve_interactions", solve_then_poison)
    run = with_config(reference.run, tmp_path / "run", {})
    assert_stops_and_resumes(reference, run, step, "NaN", monkeypatch.undo)


@pytest.fixture(scope="module")
def few_sweeps(packed_run, tmp_path_factory):
    """A short load with solver.max_iter = 3: nearly every step stops there, unconverged."""
    scene = {**SCENE, "loading": {**SCENE["loading"], "max_strain": 2e-3},
             "solver": {"max_iter": 3}}
    run = with_config(packed_run, tmp_path_factory.mktemp("few_sweeps") / "run", scene)
    trace, output = traced_load(run)
    return LoadedRun(run, trace, output)


def test_steps_stopped_at_max_iter_are_counted(few_sweeps):
    stopped = few_sweeps.trace.converged.count(False)
    assert stopped > 0.05 * len(few_sweeps.trace.step)  # beyond guards.max_nonconverged_share
    run = few_sweeps.run
    stored = read_load(run / "load.h5")
    assert stored.attrs["non_converged_steps"] == stopped
    summary = summarize(read_pack(run / "pack.h5"), read_bonds(run / "bonds.h5"), stored)
    assert summary["solver"]["non_converged_steps"] == stopped


def max_iter_warnings(output: str) -> list[str]:
    """The warning lines about steps stopped at solver.max_iter (a load this fast also warns
    that it is not quasi-static)."""
    return [line for line in output.splitlines()
            if line.startswith("warning:") and "stopped at solver.max_iter" in line]


def test_too_many_unconverged_steps_end_with_a_warning(few_sweeps):
    warnings = max_iter_warnings(few_sweeps.output)
    assert len(warnings) == 1
    stopped, steps = few_sweeps.trace.converged.count(False), len(few_sweeps.trace.step)
    assert f"{stopped} of {steps} steps" in warnings[0]
    assert "solver.max_iter = 3" in warnings[0]


def test_a_converged_run_counts_no_such_step_and_does_not_warn(reference):
    assert all(reference.trace.converged)
    assert read_load(reference.run / "load.h5").attrs["non_converged_steps"] == 0
    assert max_iter_warnings(reference.output) == []


def test_a_signal_during_a_checkpoint_write_is_written_at_the_next_step(reference, tmp_path):
    """SIGINT that comes while a periodic checkpoint is being written (status ``running``): the
    run takes one more step, writes its checkpoint ``interrupted`` there and exits 130; the
    resume then ends with the reference's series. (The request is read once per step: read
    again after the write, it stopped the run with ``running`` on disk.)"""
    run = with_config(reference.run, tmp_path / "run", SCENE)
    write = load_stage._write
    calls = []

    def signalled_write(*args):
        write(*args)
        calls.append(args[6])
        if len(calls) == 1:
            interrupt._active[-1]._receive(signal.SIGINT, None)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(load_stage, "_write", signalled_write)
        result = invoke("load", run)
    assert result.exit_code == 130, result.output
    assert calls == ["running", "interrupted"]
    kept = read_load(run / "load.h5")
    assert kept.attrs["status"] == "interrupted"
    assert kept.attrs["stop_reason"] == "SIGINT"
    assert kept.checkpoint_step == CHECKPOINT_EVERY + 1
    result = invoke("load", run, "--resume")
    assert result.exit_code == 0, result.output
    assert_series_equal(read_load(run / "load.h5").series,
                        read_load(reference.run / "load.h5").series)
