"""The ``granfrac`` command line (DESIGN §1): parse, call a stage, turn errors into exit codes.

Start-up imports nothing heavy, so that ``--help`` and ``--version`` answer at once: the config
schema, the stages and the progress bar are imported inside the commands.
"""

from __future__ import annotations

import importlib
import signal
import sys
from pathlib import Path

import click

from granfrac import __version__
from granfrac.errors import GranfracError, InputFileError, Interrupted

# Each command, in the order of the pipeline, and the module whose ``run`` it calls.
_MODULES = {
    "pack": "granfrac.stages.pack",
    "bond": "granfrac.stages.bond",
    "load": "granfrac.stages.load",
    "report": "granfrac.report",
    "run": "granfrac.stages.pipeline",
    "sweep": "granfrac.sweep",
    "calibrate": "granfrac.calibrate",
    "export": "granfrac.export",
    "status": "granfrac.status",
}

RUNS = Path("runs")


class _Commands(click.Group):
    """Lists the commands in the order of the pipeline, and reports ``GranfracError`` as one
    message and its exit code (the traceback with ``--debug``)."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for name in _MODULES if name in self.commands]

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except Interrupted as err:
            click.echo(str(err), err=True)
            ctx.exit(err.exit_code)
        except GranfracError as err:
            if ctx.params.get("debug"):
                raise
            click.echo(f"error: {err}", err=True)
            ctx.exit(err.exit_code)
        except KeyboardInterrupt as err:
            # SIGINT, or SIGTERM (stages.interrupt.Terminated), where no stage loop caught it.
            click.echo("interrupted: the files written so far are complete; nothing half-written "
                       "is left", err=True)
            ctx.exit(128 + getattr(err, "signum", signal.SIGINT))


@click.group(name="granfrac", cls=_Commands,
             context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="granfrac")
@click.option("--debug", is_flag=True, help="Show the traceback of an error.")
def cli(debug: bool) -> None:
    """Fracture of cemented granular materials: pack grains, bond them, load them, report.

    Each stage reads the previous stage's file in RUN_DIR and writes its own. Exit codes: 0
    success, 1 simulation failure, 2 bad input.
    """


def main() -> None:
    """Entry point of the ``granfrac`` script."""
    cli(prog_name="granfrac")


_config_argument = click.argument("config", type=click.Path(dir_okay=False, path_type=Path))
_out_option = click.option("--out", type=click.Path(file_okay=False, path_type=Path),
                           metavar="RUN_DIR", help="Run folder [default: runs/<name>].")
_set_option = click.option("--set", "overrides", multiple=True, metavar="KEY.PATH=VALUE",
                           help="Override a config key, e.g. solver.tol=1e-5 (repeatable); bond "
                                "and load take the keys they read.")
_run_dir_argument = click.argument("run_dir", required=False,
                                   type=click.Path(exists=True, file_okay=False, path_type=Path))
_branch_option = click.option("--out", type=click.Path(file_okay=False, path_type=Path),
                              metavar="NEW_DIR",
                              help="Branch the run: write in NEW_DIR, beside links to (or copies "
                                   "of) the files it needs; RUN_DIR is left as it is.")


_dry_run_option = click.option("--dry-run", is_flag=True,
                               help="Print the estimate of memory and time per step, and stop.")


@cli.command()
@_config_argument
@_out_option
@_set_option
@_dry_run_option
def pack(config: Path, out: Path | None, overrides: tuple[str, ...], dry_run: bool) -> None:
    """Pack grains: CONFIG.yaml -> RUN_DIR/pack.h5.

    Deposit discs under gravity, turn them into polygons, compact them to the target solid
    fraction, smooth the top and bottom faces and rescale to unit mean diameter and mass.
    Refused (exit 2) if the packing needs more memory than the machine has.
    """
    cfg = _load_config(config, overrides)
    if _size_up(lambda r: r.estimate_config(cfg), ("pack",), dry_run):
        return
    _run(lambda progress: _stage("pack").run(cfg, out or RUNS / cfg.name, progress))


@cli.command()
@_run_dir_argument
@_branch_option
@_set_option
def bond(run_dir: Path | None, out: Path | None, overrides: tuple[str, ...]) -> None:
    """Bond the grains: RUN_DIR/pack.h5 -> RUN_DIR/bonds.h5 (NEW_DIR/bonds.h5 with --out).

    Delaunay network of the grain centres, cohesion points and spring-damper parameters,
    optional reduction of the coordination; the lateral walls are removed. --set changes the
    config stored in pack.h5: cohesion.* and the keys that load reads (loading.*, test.*,
    solver.*, time.*, contact.*, guards.*); the others are the packing's.
    """
    run_dir = _pick_run_dir(run_dir)
    _run(lambda progress: _stage("bond").run(run_dir, progress, out=out, overrides=overrides))


@cli.command()
@_run_dir_argument
@click.option("--resume", is_flag=True, help="Continue from the last checkpoint.")
@_branch_option
@_set_option
def load(run_dir: Path | None, resume: bool, out: Path | None,
         overrides: tuple[str, ...]) -> None:
    """Compress until failure: -> RUN_DIR/load.h5 (NEW_DIR/load.h5 with --out).

    The test of test.kind: uniaxial compression by the top wall, the bottom wall fixed (the
    default); a Brazilian disc between platens; or a biaxial test, the lateral walls holding
    test.confining_stress. It runs until the stress has dropped after its peak or the maximum
    strain is reached. Runs `bond` first if bonds.h5 is missing. --set changes the config
    stored in bonds.h5: loading.*, test.*, solver.*, time.*, contact.*, guards.*. It does not
    replace a load.h5 made with other values, nor change those of a
    --resume: branch with --out instead.
    """
    run_dir = _pick_run_dir(run_dir)
    _size_up(lambda r: r.estimate_run_dir(run_dir, overrides), ("load",), False)
    _run(lambda progress: _stage("load").run(run_dir, progress, resume=resume, out=out,
                                             overrides=overrides))


@cli.command()
@_run_dir_argument
def report(run_dir: Path | None) -> None:
    """Figures and summary.json: -> RUN_DIR/report/."""
    run_dir = _pick_run_dir(run_dir)
    _run(lambda progress: _stage("report").run(run_dir, progress))


@cli.command()
@_config_argument
@_out_option
@_set_option
@_dry_run_option
def run(config: Path, out: Path | None, overrides: tuple[str, ...], dry_run: bool) -> None:
    """pack, bond, load and report in one go: CONFIG.yaml -> RUN_DIR/.

    Refused (exit 2) if a stage needs more memory than the machine has.
    """
    cfg = _load_config(config, overrides)
    if _size_up(lambda r: r.estimate_config(cfg), ("pack", "load"), dry_run):
        return
    _run(lambda progress: _stage("run").run(cfg, out or RUNS / cfg.name, progress))


@cli.command()
@click.argument("sweep_file", metavar="SWEEP", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--workers", type=click.IntRange(min=1), help="Local Dask workers.")
@click.option("--scheduler", metavar="ADDRESS", help="Address of a running Dask scheduler.")
def sweep(sweep_file: Path, workers: int | None, scheduler: str | None) -> None:
    """Many runs varying one or two keys, on Dask: SWEEP.yaml.

    A local cluster by default (--workers sets its size), or the scheduler at ADDRESS.
    """
    if workers is not None and scheduler is not None:
        raise click.UsageError("give --workers or --scheduler, not both")
    _run(lambda progress: _stage("sweep").run(sweep_file, workers, scheduler, progress))


def _fractions(ctx, param, value: str) -> tuple[float, ...]:
    try:
        return tuple(float(part) for part in value.split(","))
    except ValueError:
        raise click.BadParameter(f"{value!r}: expected numbers separated by commas, e.g. "
                                 "0.1,0.2,0.3") from None


@cli.command()
@_config_argument
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), metavar="OUT",
              help="Output folder [default: runs/<name>_calibration].")
@_set_option
@click.option("--fractions", default="0.1,0.2,0.3", show_default=True, callback=_fractions,
              help="Confining stresses of the biaxial tests, as fractions of the UCS.")
@click.option("--diameter", type=click.FloatRange(min=0, min_open=True),
              help="Diameter of the Brazilian disc, in d [default: min(W, H) - 1].")
@click.option("--workers", type=click.IntRange(min=1), help="Local Dask workers.")
@click.option("--scheduler", metavar="ADDRESS", help="Address of a running Dask scheduler.")
def calibrate(config: Path, out: Path | None, overrides: tuple[str, ...],
              fractions: tuple[float, ...], diameter: float | None, workers: int | None,
              scheduler: str | None) -> None:
    """The laboratory tests of one packing: CONFIG.yaml -> OUT/calibration.json and .png.

    Uniaxial and Brazilian tests, then biaxial tests at confining stresses that are fractions
    of the UCS, each a run on Dask; UCS, BTS, UCS/BTS, E_M, Poisson's ratio and the
    Mohr-Coulomb envelope (c, friction angle, R^2).
    """
    if workers is not None and scheduler is not None:
        raise click.UsageError("give --workers or --scheduler, not both")
    _run(lambda progress: _stage("calibrate").run(config, out, fractions, diameter, workers,
                                                  scheduler, progress, overrides))


@cli.command()
@_run_dir_argument
@click.option("--format", "fmt", type=click.Choice(["xdmf"]), default="xdmf", show_default=True,
              help="File format.")
def export(run_dir: Path | None, fmt: str) -> None:
    """Write the snapshots of a run as files for ParaView."""
    run_dir = _pick_run_dir(run_dir)
    _run(lambda progress: _stage("export").run(run_dir, fmt, progress))


@cli.command()
@_run_dir_argument
@click.option("--json", "as_json", is_flag=True, help="Print JSON, for scripts.")
def status(run_dir: Path | None, as_json: bool) -> None:
    """Where a run stands: the stages done, the load's status (running, finished, failed,
    interrupted, or stopped when its process was killed), steps, strain, peak so far, last
    checkpoint and its age, the config keys that differ from the defaults."""
    run_dir = _pick_run_dir(run_dir)
    click.echo(_stage("status").run(run_dir, as_json))


def _size_up(estimate, stages: tuple[str, ...], dry_run: bool) -> bool:
    """Print the estimates of granfrac.resources (``estimate(resources)``: a list), on stdout
    for a dry run, on stderr before work; ConfigError (exit 2) if one of ``stages`` needs more
    memory than the machine has. Returns ``dry_run``. Unreadable run files are left to the
    stage, which names them."""
    from granfrac import resources

    try:
        estimates = estimate(resources)
    except InputFileError:
        return dry_run
    machine = resources.machine_memory()
    for item in estimates:
        click.echo(f"estimate, {item.line(machine)}", err=not dry_run)
    resources.check([item for item in estimates if item.stage in stages], machine)
    return dry_run


def _load_config(path: Path, overrides: tuple[str, ...]):
    from granfrac.config import load_config

    return load_config(path, list(overrides))


def _stage(command: str):
    return importlib.import_module(_MODULES[command])


def _run(call) -> None:
    """Call a stage with a progress reporter on stderr, saying there when Numba compiles
    (granfrac.compiling, whose time the progress rates leave out); print the path it wrote."""
    from granfrac.compiling import compile_notice
    from granfrac.progress import make_reporter
    from granfrac.stages.interrupt import terminate_as_interrupt

    _show_warnings()
    with (terminate_as_interrupt(),
          compile_notice(lambda text: click.echo(text, err=True)) as compiling,
          make_reporter(sys.stderr, paused=compiling.seconds_so_far) as progress):
        path = call(progress)
    click.echo(str(path))


def _show_warnings() -> None:
    """Stages warn through the ``granfrac`` logger; the command line prints those lines on the
    current command's stderr (click's, so that it follows redirection and tests)."""
    import logging

    class _EchoWarnings(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            click.echo(f"warning: {record.getMessage()}", err=True)

    logger = logging.getLogger("granfrac")
    if not any(type(h).__name__ == "_EchoWarnings" for h in logger.handlers):
        logger.addHandler(_EchoWarnings(level=logging.WARNING))
        logger.setLevel(logging.WARNING)


def _pick_run_dir(given: Path | None) -> Path:
    """``given``, or the most recently modified folder of ./runs that holds a pack.h5."""
    if given is not None:
        return given
    runs = [d for d in RUNS.iterdir() if (d / "pack.h5").is_file()] if RUNS.is_dir() else []
    if not runs:
        raise InputFileError(f"no RUN_DIR given, and no folder of {RUNS}/ holds a pack.h5 "
                             "(`granfrac pack CONFIG` makes one)")
    latest = max(runs, key=lambda d: (d.stat().st_mtime, d.name))
    click.echo(f"using {latest} (the most recently modified run in {RUNS}/)", err=True)
    return latest
