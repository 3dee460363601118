"""Sweeps: one base config with one or two keys varied over lists, whole runs as Dask tasks.

A sweep file::

    name: fig5_solid_fraction
    base: demo.yaml                     # relative to the sweep file
    set: {loading.max_strain: 0.02}     # optional overrides for every run
    vary: {compaction.target_solid_fraction: [0.70, 0.78, 0.84]}   # one key, or two (a grid)
    repeats: 2                          # seeds: the base seed, base seed + 1, ...
    out: runs/fig5                      # optional, default runs/<name>, from the working folder

Each run's config is ``load_config(base, overrides)`` with the ``set`` values, the varied values
and its seed, all validated before any run starts. Its folder is
``out/<key1>=<v1>[,<key2>=<v2>]/seed<seed>``, ``out`` made absolute so that workers in another
working folder write to the same place. A run whose ``report/summary.json`` exists is done and
is not run again.

Runs that differ only in keys that the stages after pack read (``cohesion.*``, ``loading.*``)
share one packing, made once in ``out/packs/[<varied pack keys>/]seed<seed>``; each run branches
from it as ``granfrac bond PACK_DIR --out RUN_DIR --set ...`` would, the keys where its config
differs from the packing's as overrides, then loads and reports. A packing whose pack.h5 exists
with the same pack keys is not made again.

Packings and runs are Dask tasks, on a local cluster of processes by default or on the
scheduler at a given address: the packings first, in parallel, each run as soon as its packing
is done. A failed run (or packing: its runs fail with it) is recorded and the others go on.
The results are ``out/sweep.csv`` (one row per run: varied values, seed, status, error, folder,
packing folder and every scalar of summary.json) and the figures ``out/sweep.png`` (E_M against
the varied key, as the paper's Fig. 5) and ``out/curves.png`` (stress–strain curves, as
Fig. 6). If some runs failed, the sweep ends with a SimulationError once the table and figures
are written.

On SIGINT or SIGTERM the runs end their step and write their checkpoints (each worker catches
the signals: stages.worker_signals; the sweep also asks them to, and waits STOP_WAIT seconds),
and the sweep ends with Interrupted (exit 130 / 143). Run again, it continues each run that
stopped mid-load from its checkpoint, and a packing from its last phase.
"""

from __future__ import annotations

import csv
import itertools
import json
import signal
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import yaml
from pydantic import (BaseModel, ConfigDict, Field, ValidationError, field_validator,
                      model_validator)

from granfrac import resources
from granfrac.config import STAGE_KEYS, Config, branch_keys, differences, load_config
from granfrac.errors import (ConfigError, GranfracError, InputFileError, Interrupted,
                             SimulationError)
from granfrac.io.load import read_load
from granfrac.progress import Progress, null_progress
from granfrac.report import figures
from granfrac.report.summary import axial_stress
from granfrac.stages.branch import stored_config

Scalar = bool | int | float | str | None
Packer = Callable[[Config, Path], Any]
Runner = Callable[[Config, Path, Path], Any]

SUMMARY = Path("report") / "summary.json"
PACKS = Path("packs")
# The top-level keys that only the stages after pack read: runs that differ in nothing else
# share one packing.
AFTER_PACK = tuple(key for key in branch_keys("bond") if key not in STAGE_KEYS["pack"])
STATUS_DONE, STATUS_SKIPPED, STATUS_FAILED = "finished", "skipped", "failed"
_SWEEP_KEYS = ("name", "base", "set", "vary", "repeats", "out")
# Seconds a stopped sweep waits for its runs to write their checkpoints.
STOP_WAIT = 60.0


class SweepSpec(BaseModel):
    """The sweep file, validated: unknown keys are refused."""

    model_config = ConfigDict(extra="forbid", populate_by_name=False)

    name: str = Field(min_length=1, pattern=r"^[^/\\]+$")
    base: str = Field(min_length=1)
    overrides: dict[str, Scalar] = Field(default_factory=dict, alias="set")
    vary: dict[str, list[Scalar]]
    repeats: int = Field(1, ge=1)
    out: str | None = None

    @field_validator("vary")
    @classmethod
    def _one_or_two_lists(cls, vary: dict[str, list]) -> dict[str, list]:
        if not 1 <= len(vary) <= 2:
            raise ValueError(f"expected one or two keys, got {len(vary)}")
        for key, values in vary.items():
            if key == "seed":
                raise ValueError("seed is set by repeats, it cannot be varied")
            if not values:
                raise ValueError(f"{key}: expected a non-empty list of values")
            if len({_text(v) for v in values}) != len(values):
                raise ValueError(f"{key}: a value is given twice")
            if any("/" in _text(v) or "\\" in _text(v) for v in values):
                raise ValueError(f"{key}: values name folders, they cannot hold '/' or '\\'")
        return vary

    @model_validator(mode="after")
    def _set_and_vary_apart(self) -> "SweepSpec":
        both = sorted(set(self.overrides) & set(self.vary))
        if both:
            raise ValueError(f"{both[0]} is both set and varied")
        return self


@dataclass
class PlannedRun:
    """One run of the sweep: its varied values, seed, folder, resolved config and the folder of
    the packing it branches from."""

    values: dict[str, Scalar]
    seed: int
    run_dir: Path
    config: Config
    pack_dir: Path
    status: str = ""
    error: str = ""
    summary: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        """``key1=v1[,key2=v2]/seed<seed>``, the run's folder inside the sweep's."""
        return run_label(self.values, self.seed)


def run_label(values: dict[str, Scalar], seed: int) -> str:
    """``key1=v1[,key2=v2]/seed<seed>``: where a run lives inside the sweep's folder (only
    ``seed<seed>`` without values)."""
    folders = [",".join(f"{key}={_text(value)}" for key, value in values.items())] if values else []
    return "/".join([*folders, f"seed{seed}"])


def pack_label(values: dict[str, Scalar], seed: int) -> Path:
    """``packs/[key=v,...]/seed<seed>``: the packing of the runs of these varied values and seed,
    named by the values of the keys that the pack stage reads."""
    packed = {key: value for key, value in values.items() if key.split(".")[0] not in AFTER_PACK}
    return PACKS / run_label(packed, seed)


def run(
    sweep_path: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress = null_progress,
    packer: Packer | None = None,
    runner: Runner | None = None,
) -> Path:
    """Run the sweep of ``sweep_path``; returns its output folder.

    workers : processes of the local cluster (default 2). scheduler : address of a running Dask
    scheduler to use instead. packer : ``packer(config, pack_dir)`` makes a packing (default
    :func:`make_packing`). runner : ``runner(config, run_dir, pack_dir)`` runs one run from its
    packing (default :func:`run_from_packing`). Both must be importable by the workers.

    Raises ConfigError for a bad sweep file or run config (before anything runs) and, after the
    table and figures are written, SimulationError if some runs failed.
    """
    if workers is not None and scheduler is not None:
        raise ConfigError("give either --workers or --scheduler, not both")
    sweep_path = Path(sweep_path)
    spec = load_sweep(sweep_path)
    out = Path(spec.out if spec.out is not None else Path("runs") / spec.name).resolve()
    runs = plan_runs(spec, sweep_path, out)
    resources.check([item for planned in runs
                     for item in resources.estimate_config(planned.config)])

    pending = []
    for planned in runs:
        if (planned.run_dir / SUMMARY).is_file():
            planned.status = STATUS_SKIPPED
        else:
            pending.append(planned)
    if pending:
        _submit(_packings_to_make(pending), pending, workers, scheduler, packer or make_packing,
                runner or run_from_packing, progress, len(runs))
    for planned in runs:
        if planned.status != STATUS_FAILED:
            planned.summary = _read_summary(planned)

    out.mkdir(parents=True, exist_ok=True)
    write_table(runs, out / "sweep.csv")
    _draw(runs, list(spec.vary), out)
    failed = [planned for planned in runs if planned.status == STATUS_FAILED]
    if failed:
        raise SimulationError(f"{len(failed)} of {len(runs)} runs failed, first "
                              f"{failed[0].label}: {failed[0].error} "
                              f"(see {out / 'sweep.csv'})")
    return out


def make_packing(config: Config, pack_dir: Path) -> Path:
    """The default packer: the pack stage, without progress display."""
    from granfrac.stages import pack

    return pack.run(config, Path(pack_dir), null_progress)


def run_from_packing(config: Config, run_dir: Path, pack_dir: Path) -> Path:
    """The default runner: bond, load and report, without progress display, the run branched
    from the packing of ``pack_dir`` with the keys where ``config`` differs from the packing's
    config as ``--set`` overrides (they are recorded in its bonds.h5). A run stopped mid-load
    (a load.h5 with status running or interrupted: the sweep was stopped, or its worker
    killed) continues from its last checkpoint."""
    from granfrac import report
    from granfrac.stages import bond, load

    run_dir = Path(run_dir)
    resume = _stopped_mid_load(run_dir / "load.h5")
    if not resume:
        packed = stored_config(Path(pack_dir) / "pack.h5", "pack")
        overrides = [f"{key}={_text(value)}"
                     for key, (_, value) in differences(packed, config).items()]
        bond.run(Path(pack_dir), null_progress, out=run_dir, overrides=overrides)
    load.run(run_dir, null_progress, resume=resume)
    return report.run(run_dir, null_progress)


def _stopped_mid_load(path: Path) -> bool:
    """True if ``path`` is a readable load.h5 of a run that stopped before its end and holds
    a checkpoint to resume from."""
    from granfrac.io.load import read_load_head

    if not path.is_file():
        return False
    try:
        head = read_load_head(path)
    except InputFileError:  # a damaged file: the run starts again
        return False
    return head.attrs["status"] in ("running", "interrupted") and head.checkpoint_step is not None


def load_sweep(path: Path) -> SweepSpec:
    """Read and validate a sweep file; ConfigError naming the file and the key."""
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such sweep file") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {' '.join(str(err).split())}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys (name, base, vary, ...)")
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as err:
        problem = err.errors()[0]
        key = ".".join(str(part) for part in problem["loc"])
        if problem["type"] == "extra_forbidden":
            message = f"unknown key (allowed: {', '.join(_SWEEP_KEYS)})"
        else:
            message = problem["msg"].removeprefix("Value error, ")
        raise ConfigError(f"{path}: {key}: {message}" if key else f"{path}: {message}") from None


def plan_runs(spec: SweepSpec, sweep_path: Path, out: Path) -> list[PlannedRun]:
    """Every run of the sweep with its validated config, in grid order then seed order."""
    base = sweep_path.parent / spec.base
    common = [f"{key}={_text(value)}" for key, value in spec.overrides.items()]
    base_seed = load_config(base, overrides=common).seed
    keys = list(spec.vary)
    runs = []
    for combination in itertools.product(*(spec.vary[key] for key in keys)):
        values = dict(zip(keys, combination))
        varied = [f"{key}={_text(value)}" for key, value in values.items()]
        for seed in range(base_seed, base_seed + spec.repeats):
            config = load_config(base, overrides=[*common, *varied, f"seed={seed}"])
            runs.append(PlannedRun(values, seed, out / run_label(values, seed), config,
                                   out / pack_label(values, seed)))
    return runs


def write_table(runs: list[PlannedRun], path: Path) -> Path:
    """sweep.csv: varied values, seed, status, error, folder, packing folder, then every scalar
    of the summary.

    The folders are relative to the sweep's (``path``'s); nested summary keys are flattened
    with dots (``solver.mean_iterations``).
    """
    rows = []
    for planned in runs:
        row = {**{key: _text(value) for key, value in planned.values.items()},
               "seed": planned.seed, "status": planned.status, "error": planned.error,
               "run_dir": planned.label,
               "pack_dir": planned.pack_dir.relative_to(path.parent).as_posix()}
        row.update(_flatten(planned.summary))
        rows.append(row)
    columns = list(dict.fromkeys(name for row in rows for name in row))
    with path.open("w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    return path


def _packings_to_make(pending: list[PlannedRun]) -> dict[Path, Config]:
    """The packings that ``pending`` runs need and that are not made yet: {folder: config of
    the first of its runs}."""
    needed = {}
    for planned in pending:
        needed.setdefault(planned.pack_dir, planned.config)
    return {folder: config for folder, config in needed.items()
            if not _has_packing(folder, config)}


def _has_packing(pack_dir: Path, config: Config) -> bool:
    """True if ``pack_dir`` holds a readable pack.h5 made with the pack keys of ``config``."""
    path = pack_dir / "pack.h5"
    if not path.is_file():
        return False
    try:
        stored = stored_config(path, "pack")
    except GranfracError:  # a damaged file is made again
        return False
    return _pack_keys(stored) == _pack_keys(config)


def _pack_keys(config: Config) -> dict:
    """The config without the keys that only the stages after pack read."""
    return config.model_dump(exclude=set(AFTER_PACK))


def _submit(packings: dict[Path, Config], pending: list[PlannedRun], workers: int | None,
            scheduler: str | None, packer: Packer, runner: Runner, progress: Progress,
            n_runs: int) -> None:
    """Make ``packings`` ({folder: config}) and run ``pending`` as Dask tasks, each run once
    its packing is made; set each run's status and error as it ends. On SIGINT or SIGTERM
    the runs are asked to checkpoint and ``Interrupted`` is raised (stages.interrupt)."""
    from distributed import as_completed, wait

    from granfrac.stages.interrupt import request_stop

    with dask_client(workers, scheduler) as client:
        # A run's packing folder is the result of its packing's task, if it has one: the
        # run waits for it, and fails with it.
        packed = {pack_dir: client.submit(_on_one_thread, _packing_task, packer, config,
                                          pack_dir, pure=False)
                  for pack_dir, config in packings.items()}
        futures = {client.submit(_on_one_thread, runner, planned.config, planned.run_dir,
                                 packed.get(planned.pack_dir, planned.pack_dir),
                                 pure=False): planned for planned in pending}
        n_done, n_failed = n_runs - len(pending), 0
        progress("sweep", n_done, n_runs, failed=n_failed)
        try:
            for future in as_completed(futures):
                planned = futures[future]
                try:
                    future.result()
                    planned.status = STATUS_DONE
                except Exception as err:  # noqa: BLE001 - any failure of a run is recorded
                    planned.status, planned.error = STATUS_FAILED, _one_line(err)
                    n_failed += 1
                n_done += 1
                progress("sweep", n_done, n_runs, failed=n_failed)
        except KeyboardInterrupt as stop:  # SIGINT, or SIGTERM (stages.interrupt)
            # The workers may not have had the signal (SIGTERM to this process alone): ask
            # their runs to end the step and checkpoint, and give them time to.
            signum = getattr(stop, "signum", signal.SIGINT)
            client.run(request_stop, signum)
            wait([*futures, *packed.values()], timeout=STOP_WAIT)
            raise Interrupted("the sweep was interrupted and its runs wrote their "
                              "checkpoints: run the same `granfrac sweep` again, it "
                              "continues each run from there", signum) from None


@contextmanager
def dask_client(workers: int | None, scheduler: str | None) -> Iterator:
    """A Dask client of the scheduler at ``scheduler``, or of a local cluster of ``workers``
    processes (default 2) of one thread each, closed at the end. Its workers' runs end their
    step and checkpoint on SIGINT or SIGTERM (stages.worker_signals)."""
    # Loaded only when there is something to run: a sweep whose runs are all done needs none.
    from distributed import Client, LocalCluster

    from granfrac.stages.worker_signals import StopOnSignals

    cluster = None
    if scheduler is None:
        # Port 0: any free port, so that two sweeps on one machine do not fight over 8787.
        cluster = LocalCluster(n_workers=workers or 2, threads_per_worker=1,
                               dashboard_address=":0")
    try:
        with Client(scheduler or cluster) as client:
            client.register_plugin(StopOnSignals(), name="granfrac-stop-on-signals")
            yield client
    finally:
        if cluster is not None:
            cluster.close()


def _on_one_thread(task: Callable, *args: Any) -> Any:
    """A task of the sweep, its kernels kept to one thread: a sweep's parallelism is its
    packings and runs (one per worker), and one thread gives the same bits as two
    (nscd.blocks)."""
    import numba

    numba.set_num_threads(1)
    return task(*args)


def _packing_task(packer: Packer, config: Config, pack_dir: Path) -> Path:
    """Make the packing of ``config`` in ``pack_dir``; return the folder, for its runs."""
    packer(config, pack_dir)
    return pack_dir


def _read_summary(planned: PlannedRun) -> dict:
    """The run's summary.json; a finished run without one is marked failed."""
    path = planned.run_dir / SUMMARY
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError) as err:
        planned.status, planned.error = STATUS_FAILED, f"no readable {SUMMARY}: {err}"
        return {}


def _draw(runs: list[PlannedRun], keys: list[str], out: Path) -> None:
    """sweep.png and curves.png from the runs that have a summary."""
    good = [planned for planned in runs if planned.status != STATUS_FAILED]
    groups = {}
    for planned in good:
        groups.setdefault(tuple(_value(planned.config, key) for key in keys), []).append(planned)
    moduli = {values: [p.summary.get("young_modulus") for p in members]
              for values, members in groups.items()}
    figures.plot_modulus_sweep(keys, moduli, out / "sweep.png")
    curves = {}
    for values, members in groups.items():
        curves[values] = []
        for planned in members:
            try:
                series = read_load(planned.run_dir / "load.h5").series
            except InputFileError:
                continue
            curves[values].append((series["strain"], axial_stress(series)))
    figures.plot_sweep_curves(keys, curves, out / "curves.png")


def _value(config: Config, key: str) -> Any:
    """The value of a dotted key in a resolved config."""
    node: Any = config
    for part in key.split("."):
        node = getattr(node, part)
    return node


def _flatten(summary: dict, prefix: str = "") -> dict[str, Any]:
    """Scalars of a nested dict, keyed by dotted paths; lists are left out."""
    flat = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{name}."))
        elif not isinstance(value, (list, tuple)):
            flat[name] = value
    return flat


def _text(value: Scalar) -> str:
    """A value as a YAML scalar of a ``--set`` override and in a folder name."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _one_line(err: BaseException) -> str:
    return " ".join(f"{type(err).__name__}: {err}".split())

