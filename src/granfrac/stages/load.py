"""The load stage (DESIGN §4, the paper's §3.2): compression until fracture -> load.h5.

The test is ``test.kind`` (stages.labtests): by default the paper's uniaxial test, bottom wall
fixed, top wall moving down at ``loading.velocity``, no gravity, lateral walls removed by the
bond stage; or a Brazilian disc, or a biaxial test under a confining stress. Every
``record_every`` steps a record of the series; every ``snapshot_every`` steps, at the record
of largest stress and at the stop a snapshot; every ``checkpoint_every`` steps the whole file is rewritten atomically with a checkpoint from which
``--resume`` continues bit for bit. The test stops when the stress has fallen below
``stop_drop`` × its peak after the peak (once bonds have broken, so that noise before any
damage cannot stop it), or at ``max_strain``. At the end, a warning if the two walls' stresses
differed too much before the peak for the test to be quasi-static (granfrac.curve).
"""

from __future__ import annotations

import logging
import math
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from granfrac.cohesion.stability import highest_frequency, largest_stable_h_omega
from granfrac.config import Config, apply_overrides, config_from_yaml_text, differences
from granfrac.curve import axial_stress, peak_index, quasi_static_warning
from granfrac.errors import (CheckpointError, ConfigError, InputFileError, Interrupted,
                             SimulationError)
from granfrac.fracture import BurstTracker, fragments
from granfrac.io.bonds import BondsFile, read_bonds
from granfrac.io.hdf5 import file_sha256, read_attrs
from granfrac.io.load import SERIES, LoadFile, Snapshot, read_load, write_load
from granfrac.io.pack import PackFile, read_pack
from granfrac.nscd.engine import ENERGY_TERMS, Engine, StepStats, step_parameters
from granfrac.progress import Progress
from granfrac.stages import bond as bond_stage
from granfrac.stages.branch import branch_folder, stored_config
from granfrac.stages.checkpoints import CheckpointClock
from granfrac.stages.guards import check_step
from granfrac.stages.interrupt import StopRequest, process_attrs, stop_requests
from granfrac.stages.labtests import make_test
from granfrac.state import WALL_TOP


logger = logging.getLogger(__name__)


def dropped(n_broken: int, stress: float, peak: float, stop_drop: float) -> bool:
    """The stop test: once interactions have broken, the stress has fallen below stop_drop × a
    positive peak. (A biaxial test's deviator is negative while σ3 ramps in: with no positive
    peak yet there is nothing to fall from, even if the confinement breaks a few bonds.)"""
    return n_broken > 0 and peak > 0.0 and stress < stop_drop * peak


def warn_loose_tolerance(config: Config) -> None:
    """The impulse stop test is relative to the whole impulse, so a tolerance above the loading
    speed stops before the step's small increment is solved and the sample comes out too soft
    (docs/accuracy.md: E_M 7% low at tol = 3 V, 25% at 10 V). The velocity test's tolerance is
    a relative error of the motion itself, whatever the speed."""
    if config.solver.criterion == "impulse" and config.solver.tol > config.loading.velocity:
        logger.warning(
            f"solver.tol = {config.solver.tol:g} exceeds loading.velocity = "
            f"{config.loading.velocity:g}: the stiffness will come out low "
            f"(docs/accuracy.md); use solver.tol <= loading.velocity")


# The explicit bonds meet the rigid contacts and the walls, which the network bound of
# cohesion.stability leaves out: runs at 0.45 of the unfactored step still diverged, at 0.3 of
# a smaller estimate they did not, so only this share of it is allowed (docs/stability.md).
EXPLICIT_SAFETY = 0.3


def check_explicit_stability(config: Config, engine: Engine) -> None:
    """Refuse (ConfigError) an explicit-bond run whose time step exceeds its stability limit."""
    if config.cohesion.integration != "explicit":
        return
    omega = highest_frequency(engine.bonds, engine.mass, engine.inertia)
    limit = EXPLICIT_SAFETY * largest_stable_h_omega(config.cohesion.damping_ratio,
                                                     config.solver.theta)
    h = config.time.dt
    if h * omega > limit:
        raise ConfigError(
            f"cohesion.integration = 'explicit' is unstable here: h ω_max = {h * omega:.3g} "
            f"(time.dt = {h:g}, ω_max = {omega:.3g}) exceeds the limit {limit:.3g} of the "
            f"explicit scheme (damping ratio {config.cohesion.damping_ratio:g}, θ = "
            f"{config.solver.theta:g}, safety factor {EXPLICIT_SAFETY:g}); use time.dt <= "
            f"{limit / omega:.3g} or cohesion.integration = 'implicit'")


@dataclass
class Test:
    """Bookkeeping of a compression test that a checkpoint must carry to resume exactly.

    ``snapshots`` are those taken every ``snapshot_every`` steps (and at the stop);
    ``peak_snapshot`` is the one at the record of largest stress so far, which the file holds
    among them (``all_snapshots``).
    """

    width: float
    height: float
    top0: float
    records: dict[str, list] = field(default_factory=lambda: {name: [] for name in SERIES})
    snapshots: list = field(default_factory=list)
    peak_snapshot: Snapshot | None = None
    peak_stress: float = 0.0
    sum_iterations: int = 0
    max_residual: float = 0.0
    non_converged: int = 0
    wall_time: float = 0.0
    kinetic0: float = 0.0
    bursts: BurstTracker = field(default_factory=BurstTracker)


def _strain(engine: Engine, test: Test) -> float:
    """Top wall displacement / initial height."""
    return (test.top0 - engine.q[engine.n_bodies + WALL_TOP, 1]) / test.height


def _record(engine: Engine, test: Test, stats: StepStats, energy: float,
            lab) -> tuple[float, float]:
    """Append one record of the series, with the stresses and series of the lab test ``lab``;
    return (strain, the stress its stop criterion follows)."""
    measures = lab.measures(engine)
    strain = _strain(engine, test)
    n_bonds = max(engine.bonds.n, 1)
    values = dict(step=engine.step_count, time=engine.time, strain=strain, **measures,
                  broken_fraction=engine.n_broken / n_bonds,
                  n_broken=engine.n_broken, kinetic_energy=energy, iterations=stats.iterations,
                  residual=stats.residual, n_contacts=stats.n_contacts,
                  solved_again=engine.n_solved_again)
    values.update(engine.energy)
    values["energy_closure"] = energy_closure(engine.energy, energy, test.kinetic0)
    n_records = len(test.records["step"])
    for name, value in values.items():
        # A series that a resumed file of an earlier version lacks: NaN at its records.
        test.records.setdefault(name, [math.nan] * n_records).append(float(value))
    return strain, lab.control_stress(measures)


def energy_closure(terms: dict, kinetic: float, kinetic0: float) -> float:
    """(W_walls - ΔE_kin - E_elastic - dissipations - E_broken) / W_walls: the share of the
    walls' work not accounted for (nscd.energy); 0 before the walls have done any work."""
    work = terms["work_walls"]
    if work <= 0.0:
        return 0.0
    spent = (kinetic - kinetic0 + terms["elastic_energy"] + terms["dissipated_friction"]
             + terms["dissipated_shocks"] + terms["dissipated_damping"]
             + terms["released_breakage"])
    return (work - spent) / work


def _peak_fields(test: Test, strain: float, stress: float, stop_drop: float) -> dict:
    """Progress fields a user can judge a run by: the strain and stress, the strain of the peak
    so far and, past it, the stress as a share of the peak beside the share that stops the
    test (``loading.stop_drop``)."""
    fields = dict(strain=strain, stress=stress)
    if test.peak_snapshot is not None:
        fields["peak_strain"] = test.peak_snapshot.strain
        if stress < test.peak_stress:
            fields.update(of_peak=stress / test.peak_stress, stops_at=stop_drop)
    return fields


def _signal_name(stop: StopRequest) -> str:
    """``SIGINT`` or ``SIGTERM`` (the stop reason of an interrupted run), "" if none came."""
    return signal.Signals(stop.signum).name if stop else ""


def _interrupted(stop: StopRequest, step: int, strain: float, run_dir: Path) -> Interrupted:
    return Interrupted(f"interrupted at step {step} (strain {strain:.6g}); continue with "
                       f"`granfrac load {run_dir} --resume`", stop.signum)


def _snapshot(engine: Engine, test: Test) -> Snapshot:
    nb, nc = engine.n_bodies, engine.n_contacts
    contacts = engine.contacts
    return Snapshot(step=engine.step_count, time=engine.time, strain=_strain(engine, test),
                    center=engine.q[:nb, :2].copy(), angle=engine.q[:nb, 2].copy(),
                    broken=engine.bonds.broken.copy(), contact_i=contacts.i[:nc].copy(),
                    contact_j=contacts.j[:nc].copy(), contact_normal=contacts.normal[:nc].copy(),
                    contact_rn=contacts.r[:nc, 0].copy(), wall_point=engine.q[nb:, :2].copy())


def all_snapshots(test: Test) -> list[Snapshot]:
    """The snapshots of the file, in time order: the peak's among the others (once, if it is
    also one of them)."""
    peak = test.peak_snapshot
    if peak is None or any(s.step == peak.step for s in test.snapshots):
        return test.snapshots
    return sorted([*test.snapshots, peak], key=lambda s: s.step)


def _checkpoint(engine: Engine, test: Test) -> dict[str, np.ndarray]:
    """Everything the next step depends on: state, warm start, broad phase, kept contacts,
    bookkeeping."""
    b = engine.bonds
    broad = engine.broad
    n = broad.n_pairs
    return dict(q=engine.q, v=engine.v, wall_velocity=engine.wall_velocity,
                wall_active=engine.wall_active, bond_delta=b.delta, bond_broken=b.broken,
                bond_r=engine.bond_arrays.r, pair_i=broad.pair_i[:n], pair_j=broad.pair_j[:n],
                pair_key=broad.pair_key[:n], slot_feature=engine.slot_feature[:2 * n],
                slot_r=engine.slot_r[:2 * n], q_ref=broad.q_ref,
                counters=np.array([engine.step_count, engine.n_broken, test.sum_iterations,
                                   test.non_converged]),
                reals=np.array([engine.time, test.peak_stress, test.max_residual,
                                test.wall_time, test.width, test.height, test.top0,
                                test.kinetic0]),
                energy=np.array([engine.energy[name] for name in ENERGY_TERMS]),
                **engine.kept_contacts(), **test.bursts.state())


def _restore(engine: Engine, checkpoint: dict[str, np.ndarray], test: Test) -> None:
    try:
        engine.q[:] = checkpoint["q"]
        engine.v[:] = checkpoint["v"]
        engine.wall_velocity[:] = checkpoint["wall_velocity"]
        engine.wall_active[:] = checkpoint["wall_active"]
        engine.bonds.delta[:] = checkpoint["bond_delta"]
        engine.bonds.broken[:] = checkpoint["bond_broken"]
        engine.bond_arrays.r[:] = checkpoint["bond_r"]
        engine.restore_pairs(checkpoint["pair_i"], checkpoint["pair_j"], checkpoint["pair_key"],
                             checkpoint["slot_feature"], checkpoint["slot_r"],
                             checkpoint["q_ref"])
        if "q_narrow" in checkpoint:
            engine.restore_kept_contacts(checkpoint)
        if "burst_open" in checkpoint:
            test.bursts = BurstTracker.from_state(checkpoint)
        step, n_broken, sum_iterations, non_converged = (int(x) for x in checkpoint["counters"])
        (engine.time, test.peak_stress, test.max_residual, test.wall_time, test.width,
         test.height, test.top0, test.kinetic0) = (float(x) for x in checkpoint["reals"])
        engine.energy.update(zip(ENERGY_TERMS, (float(x) for x in checkpoint["energy"])))
    except (KeyError, ValueError) as err:
        raise CheckpointError(f"the checkpoint does not match this run: {err}") from err
    engine.step_count, engine.n_broken = step, n_broken
    test.sum_iterations, test.non_converged = sum_iterations, non_converged


def _write(path: Path, engine: Engine, test: Test, config_yaml: str, seed: int, parent: Path,
           status: str, stop_reason: str, overrides: list[str], lab) -> None:
    steps = engine.step_count
    attrs = dict(n_particles=engine.n_bodies, sample_width=test.width,
                 sample_height=test.height, status=status, stop_reason=stop_reason, steps=steps,
                 wall_time_s=test.wall_time, non_converged_steps=test.non_converged,
                 mean_iterations=test.sum_iterations / max(steps, 1),
                 max_residual=test.max_residual, n_interactions=engine.bonds.n,
                 overrides=overrides, **process_attrs(), **lab.attrs())
    series = {name: np.array(values) for name, values in test.records.items()}
    snapshots = all_snapshots(test)
    write_load(path, series, snapshots, _checkpoint(engine, test), config_yaml, seed,
               parent, attrs, lab.specimen, bursts=test.bursts.table(steps),
               fragments=_fragments(engine, snapshots))


def _fragments(engine: Engine, snapshots: list[Snapshot]) -> dict[str, np.ndarray]:
    """load.h5's ``fragments``: the fragments of the sample at each snapshot (fracture)."""
    area = np.pi * engine.radius_eq ** 2
    found = [fragments(area, engine.bonds.i, engine.bonds.j, ~s.broken) for s in snapshots]
    return dict(step=np.array([s.step for s in snapshots], dtype=np.int64),
                n_fragments=np.array([f.n for f in found], dtype=np.int64),
                largest_share=np.array([f.largest_share for f in found]),
                offsets=np.cumsum([0] + [f.n for f in found], dtype=np.int64),
                sizes=np.concatenate([f.size for f in found] or [np.zeros(0)]))


def mark_failed(path: Path, parent: Path, err: SimulationError) -> None:
    """Rewrite ``path`` (atomically, its last checkpoint kept) with status ``failed`` and the
    error as its stop reason: the run stopped there, and ``--resume`` can continue from it."""
    stored = read_load(path)
    attrs = dict(stored.attrs, status="failed", stop_reason=str(err))
    write_load(path, stored.series, stored.snapshots, stored.checkpoint, stored.config_yaml,
               stored.seed, parent, attrs, stored.specimen, bursts=stored.bursts,
               fragments=stored.fragments)


def resume_state(path: Path, engine: Engine, test: Test, snapshot_every: int) -> None:
    """Restore ``engine`` and ``test`` from the checkpoint of ``path``: the state as the run
    that wrote it held it, ``snapshot_every`` telling its interval snapshots from the peak's."""
    stored = read_load(_resumable(path))
    if stored.checkpoint is None:
        raise CheckpointError(f"{path}: the file holds no checkpoint to resume from")
    _restore(engine, stored.checkpoint, test)
    # Records and snapshots after the checkpoint were never written: the file ends there.
    test.records = {name: list(stored.series[name]) for name in stored.series}
    test.snapshots, test.peak_snapshot = _split_peak_snapshot(stored, snapshot_every)


def _split_peak_snapshot(stored: LoadFile, snapshot_every: int) -> tuple[list, Snapshot | None]:
    """The stored snapshots as the run held them: those of the interval (and the stop), and the
    peak's, at the record of largest stress (None if there is none, as before any record)."""
    stress = axial_stress(stored.series)
    if stress.size == 0:
        return list(stored.snapshots), None
    peak_step = stored.series["step"][peak_index(stress)]
    peak = next((s for s in stored.snapshots if s.step == peak_step), None)
    others = [s for s in stored.snapshots if s.step != peak_step or s.step % snapshot_every == 0]
    return others, peak


def _resumable(path: Path) -> Path:
    """``path``, or CheckpointError if there is no load.h5 to resume."""
    if not path.exists():
        raise CheckpointError(f"{path}: nothing to resume (no load.h5); run without --resume")
    return path


@dataclass
class LoadScene:
    """The bonded sample of a run folder, ready to load: its engine, its config (the one
    stored in bonds.h5 with the ``--set`` ``overrides``), the lab test (stages.labtests) the
    engine was built for and where it came from."""

    engine: Engine
    lab: object
    config: Config
    pack: PackFile
    bonded: BondsFile
    bonds_path: Path
    overrides: list[str]


def load_scene(run_dir: Path, progress: Progress, overrides: Sequence[str] = ()) -> LoadScene:
    """The engine of ``run_dir``'s bonded sample (bonding it first, with ``overrides``, if
    bonds.h5 is missing) as its lab test ``test.kind`` sets it up, with the run's step
    parameters and energy tracking, its walls at rest. ``overrides``: ``--set`` strings of
    keys of ``config.branch_keys("load")``."""
    bonds_path = run_dir / "bonds.h5"
    if not bonds_path.exists():
        bond_stage.run(run_dir, progress, overrides=overrides)
    bonded = read_bonds(bonds_path)
    pack_path = run_dir / "pack.h5"
    if bonded.parent_sha256 and bonded.parent_sha256 != file_sha256(pack_path):
        raise InputFileError(f"{bonds_path} was made from another pack.h5 than {pack_path}; "
                             f"run `granfrac bond {run_dir}` again")
    pack = read_pack(pack_path)
    config = apply_overrides(config_from_yaml_text(bonded.config_yaml, source=str(bonds_path)),
                             overrides, "load", source=str(bonds_path))
    params = step_parameters(config, track_energy=True,
                             implicit_bonds=config.cohesion.integration == "implicit")
    lab = make_test(config, pack, bonded)
    scene = lab.scene
    engine = Engine(scene.bodies, scene.walls, params, scene.bonds)
    return LoadScene(engine, lab, config, pack, bonded, bonds_path, list(overrides))


def _run_overrides(parent: Path, path: Path, overrides: Sequence[str],
                   resume: bool) -> list[str]:
    """The ``--set`` overrides of the load run that writes ``path``, checked before anything is
    written: its config is the one stored in ``parent``'s bonds.h5 (in its pack.h5 before
    bonding) with these overrides.

    A resumed run keeps the overrides recorded in its load.h5: new ones may repeat them but not
    change its config. Overrides do not replace a load.h5 made with another config (branch
    with --out, or delete it); without overrides the run is made again, as it always was. Each
    refusal is a ConfigError naming the first key that differs.
    """
    base = _bonded_config(parent)
    if resume:
        recorded = read_attrs(_resumable(path), "load")[1].get("overrides", [])
        resumed = apply_overrides(base, recorded, "load")
        change = _first_change(resumed, apply_overrides(resumed, overrides, "load"))
        if change:
            key, was, now = change
            raise ConfigError(f"{path}: --resume continues the run with its own config, and "
                              f"--set would change {key} from {was!r} to {now!r}; to run with "
                              f"other values, branch it with --out NEW_DIR (without --resume)")
        return recorded
    config = apply_overrides(base, overrides, "load")
    if overrides and path.exists():
        change = _first_change(stored_config(path, "load"), config)
        if change:
            key, was, now = change
            raise ConfigError(f"{path} holds a run made with {key} = {was!r}, not {now!r}: "
                              f"--set does not replace it; give --out NEW_DIR to branch a new "
                              f"run, or delete {path} first")
    return list(overrides)


def _bonded_config(run_dir: Path) -> Config:
    """The config stored in ``run_dir``'s bonds.h5 or, before bonding, in its pack.h5."""
    bonds_path = run_dir / "bonds.h5"
    if bonds_path.exists():
        return stored_config(bonds_path, "bond")
    return stored_config(run_dir / "pack.h5", "pack")


def _first_change(old: Config, new: Config) -> tuple | None:
    """(key, old value, new value) of the first key where two configs differ, or None."""
    return next(((key, *values) for key, values in differences(old, new).items()), None)


def run(run_dir: Path, progress: Progress, resume: bool = False, out: Path | None = None,
        overrides: Sequence[str] = (), clock: Callable[[], float] = time.monotonic) -> Path:
    """Compress the sample of ``run_dir`` until it fails; write ``load.h5`` beside it or,
    branching the run, in ``out`` (stages.branch), which gets its pack.h5 and bonds.h5.
    ``overrides``: ``--set`` strings of keys of ``config.branch_keys("load")`` (see
    ``_run_overrides`` for a run that already has a load.h5). ``clock`` (seconds) times the
    checkpoints of ``loading.checkpoint_minutes``. On SIGINT or SIGTERM the step ends, the
    checkpoint is written with status ``interrupted`` and ``Interrupted`` is raised
    (stages.interrupt)."""
    with stop_requests() as stop:
        return _load(Path(run_dir), progress, resume, out, overrides, clock, stop)


def _load(parent: Path, progress: Progress, resume: bool, out: Path | None,
          overrides: Sequence[str], clock: Callable[[], float], stop: StopRequest) -> Path:
    overrides = _run_overrides(parent, (out or parent) / "load.h5", overrides, resume)
    run_dir = branch_folder(parent, out, [name for name in ("pack.h5", "bonds.h5")
                                          if (parent / name).exists()])
    scene = load_scene(run_dir, progress, overrides)
    engine, config, bonded, lab = scene.engine, scene.config, scene.bonded, scene.lab
    bonds_path = scene.bonds_path
    warn_loose_tolerance(config)
    check_explicit_stability(config, engine)
    nb = engine.n_bodies
    width, height = lab.scene.width, lab.scene.height
    test = Test(width=width, height=height, top0=float(engine.q[nb + WALL_TOP, 1]),
                kinetic0=engine.kinetic_energy())
    path = run_dir / "load.h5"
    loading = config.loading
    if resume:
        resume_state(path, engine, test, loading.snapshot_every)
    lab.start(engine)
    max_steps = int(np.ceil(loading.max_strain * height / (loading.velocity * config.time.dt)))
    started = time.perf_counter() - test.wall_time
    checkpoints = CheckpointClock(loading.checkpoint_minutes, clock)
    stats = None
    stop_reason = "max_strain"
    # The file on disk is this run's once it has written (or resumed from) a checkpoint.
    ours = resume
    try:
        while engine.step_count < max_steps:
            lab.control(engine)
            stats = engine.step()
            energy = check_step(engine, stats, config.guards, "load")
            test.sum_iterations += stats.iterations
            test.max_residual = max(test.max_residual, stats.residual)
            test.non_converged += not stats.converged
            step = engine.step_count
            test.bursts.update(step, _strain(engine, test), stats.n_broken_now,
                               engine.energy["released_breakage"])
            if step % loading.record_every == 0:
                strain, stress = _record(engine, test, stats, energy, lab)
                if stress > test.peak_stress:
                    test.peak_stress = stress
                    test.peak_snapshot = _snapshot(engine, test)
                progress("load", strain, loading.max_strain, until="max_strain", steps=step,
                         **_peak_fields(test, strain, stress, loading.stop_drop),
                         broken=engine.n_broken, iters=stats.iterations)
                if dropped(engine.n_broken, stress, test.peak_stress, loading.stop_drop):
                    stop_reason = "stress_drop"
                    break
            if step % loading.snapshot_every == 0:
                test.snapshots.append(_snapshot(engine, test))
            # Read once: a signal that comes during the write is for the next step's check
            # (the file just written must not say "running" for a run that then stops).
            signal_name = _signal_name(stop)
            if (step % loading.checkpoint_every == 0 or checkpoints.due()
                    or signal_name):
                test.wall_time = time.perf_counter() - started
                _write(path, engine, test, config.to_yaml(), bonded.seed, bonds_path,
                       "interrupted" if signal_name else "running", signal_name,
                       scene.overrides, lab)
                ours = True
                checkpoints.written()
                if signal_name:
                    raise _interrupted(stop, step, _strain(engine, test), run_dir)
    except SimulationError as err:
        if ours:
            mark_failed(path, bonds_path, err)
        raise
    if stats is not None and engine.step_count % loading.record_every:
        _record(engine, test, stats, energy, lab)
    if not test.snapshots or test.snapshots[-1].step != engine.step_count:
        test.snapshots.append(_snapshot(engine, test))
    test.wall_time = time.perf_counter() - started
    _write(path, engine, test, config.to_yaml(), bonded.seed, bonds_path, "finished",
           stop_reason, scene.overrides, lab)
    share = test.non_converged / max(engine.step_count, 1)
    if share > config.guards.max_nonconverged_share:
        logger.warning(
            f"{test.non_converged} of {engine.step_count} steps ({100 * share:.1f}%) stopped at "
            f"solver.max_iter = {config.solver.max_iter} before reaching solver.tol = "
            f"{config.solver.tol:g} (more than guards.max_nonconverged_share = "
            f"{config.guards.max_nonconverged_share:g}); raise solver.max_iter or lower time.dt")
    warning = quasi_static_warning(test.records, loading.velocity)
    if warning:
        logger.warning(warning)
    return path
