"""The command line: start-up time, the command list, run folders, errors and exit codes,
and the progress reporter it owns."""

from __future__ import annotations

import importlib
import io
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from granfrac import __version__, cli as cli_module
from granfrac.cli import cli
from granfrac.compiling import NOTICE
from granfrac.config import Config
from granfrac.progress import make_reporter

HEAVY = ("numpy", "scipy", "numba", "h5py", "pydantic", "matplotlib", "dask", "rich", "yaml")

# A stand-in for every stage module: records its calls, and does what ``behaviour`` says.
FAKE_STAGE = textwrap.dedent("""
    from pathlib import Path
    from granfrac.errors import SimulationError

    calls = []
    behaviour = "ok"

    def run(*args, **kwargs):
        calls.append((args, kwargs))
        progress = args[-1]
        progress("work", 1, 4, phi=0.5)
        if behaviour == "fail":
            raise SimulationError("the sample diverged", step=7, cause="nan")
        if behaviour == "interrupt":
            raise KeyboardInterrupt
        if behaviour == "compile":
            from numba import njit
            njit(lambda x: x + 1)(1)
        return Path("written") / "file.h5"
""")


@pytest.fixture
def stage(tmp_path, monkeypatch):
    """Every command's module replaced by FAKE_STAGE; the test runs in an empty folder."""
    name = f"fake_stage_{os.getpid()}_{time.monotonic_ns()}"
    (tmp_path / "modules").mkdir()
    (tmp_path / "modules" / f"{name}.py").write_text(FAKE_STAGE)
    monkeypatch.syspath_prepend(str(tmp_path / "modules"))
    importlib.invalidate_caches()
    monkeypatch.setattr(cli_module, "_MODULES", dict.fromkeys(cli_module._MODULES, name))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    yield importlib.import_module(name)
    sys.modules.pop(name, None)


def _invoke(*args: str):
    return CliRunner().invoke(cli, list(args))


def _make_run(name: str, mtime: float) -> Path:
    run_dir = Path("runs") / name
    run_dir.mkdir(parents=True)
    (run_dir / "pack.h5").touch()
    os.utime(run_dir, (mtime, mtime))
    return run_dir


# --- start-up ---------------------------------------------------------------------------------


def _entry_point() -> Path:
    script = Path(sys.executable).parent / "granfrac"
    if not script.exists():
        pytest.skip("the granfrac script is not installed beside this Python (pip install -e .)")
    return script


@pytest.mark.parametrize("flag, expected", [("--help", "Usage: granfrac"),
                                            ("--version", f"granfrac, version {__version__}")])
def test_help_and_version_answer_in_well_under_a_second(flag, expected):
    script = _entry_point()
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        done = subprocess.run([str(script), flag], capture_output=True, text=True, check=True)
        best = min(best, time.perf_counter() - start)
    assert expected in done.stdout
    assert best < 1.0


def test_help_imports_nothing_heavy():
    probe = ("import sys\nfrom granfrac.cli import cli\n"
             "try:\n    cli(['--help'])\nexcept SystemExit:\n    pass\n"
             f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip().splitlines()[-1] == "[]"


def test_python_dash_m_runs_the_same_command_line():
    done = subprocess.run([sys.executable, "-m", "granfrac", "--version"], capture_output=True,
                          text=True, check=True)
    assert done.stdout.strip() == f"granfrac, version {__version__}"


# --- which commands are listed ----------------------------------------------------------------


def test_commands_are_listed_in_the_order_of_the_pipeline():
    result = _invoke("--help")
    listed = [line.split()[0] for line in result.output.split("Commands:")[1].splitlines()
              if line.strip()]
    assert listed == list(cli_module._MODULES)


# --- pack and run: config first, then the stage -----------------------------------------------


def test_pack_validates_then_calls_the_stage_with_the_default_run_folder(stage, write_config):
    result = _invoke("pack", str(write_config("name: minimal\n")))
    assert result.exit_code == 0, result.output
    (config, run_dir, progress), kwargs = stage.calls[0]
    assert config == Config(name="minimal") and kwargs == {}
    assert run_dir == Path("runs") / "minimal"
    assert callable(progress)
    assert result.stdout.strip().splitlines()[-1] == str(Path("written") / "file.h5")
    assert "[work] 1/4 25%" in result.output


def test_pack_takes_out_and_overrides(stage, write_config):
    result = _invoke("pack", str(write_config("name: minimal\n")), "--out", "elsewhere",
                     "--set", "cohesion.sigma_r=0.01", "--set", "seed=3")
    assert result.exit_code == 0, result.output
    (config, run_dir, _), _ = stage.calls[0]
    assert (config.cohesion.sigma_r, config.seed, run_dir) == (0.01, 3, Path("elsewhere"))


@pytest.mark.parametrize("command", ["pack", "run"])
@pytest.mark.parametrize("text, override, expected", [
    ("cohesion:\n  sigmar: 0.01\n", None, "cohesion.sigmar: unknown key (did you mean "
                                          "cohesion.sigma_r?)"),
    ("particles:\n  n: many\n", None, "particles.n = 'many': expected an integer"),
    ("cohesion:\n  nu: 0.5\n", None, "cohesion.nu = 0.5: expected a number, -1 < nu < 0.5"),
    ("cohesion:\n  E: -1\n", None, "cohesion.E = -1: expected a number, E > 0"),
    ("contact:\n  mu_pp: -0.3\n", None, "contact.mu_pp = -0.3: expected a number"),
    ("name: x\n", "contact.mu_pw=-1", "--set contact.mu_pw=-1: contact.mu_pw = -1:"),
    ("name: x\n", "contact.mu_pw", "--set contact.mu_pw: expected KEY.PATH=VALUE"),
])
def test_a_bad_config_exits_2_naming_the_key_before_the_stage_runs(stage, write_config, command,
                                                                    text, override, expected):
    args = [command, str(write_config(text))] + (["--set", override] if override else [])
    result = _invoke(*args)
    assert result.exit_code == 2
    assert "error: " in result.output and expected in result.output
    assert "Traceback" not in result.output
    assert stage.calls == []


@pytest.mark.parametrize("command", ["pack", "run"])
def test_a_missing_config_exits_2_naming_the_file(stage, command):
    result = _invoke(command, "nowhere.yaml")
    assert result.exit_code == 2
    assert "error: nowhere.yaml: no such config file" in result.output


@pytest.mark.parametrize("command, module", [("pack", "granfrac.stages.pack"),
                                             ("run", "granfrac.stages.pipeline")])
def test_the_real_stage_refuses_a_bad_config_with_exit_2(write_config, command, module):
    pytest.importorskip(module)
    result = _invoke(command, str(write_config("cohesion:\n  nu: 0.5\n")))
    assert result.exit_code == 2
    assert "cohesion.nu = 0.5: expected a number, -1 < nu < 0.5" in result.output


# --- the stages that read a run folder --------------------------------------------------------


def test_without_run_dir_the_most_recent_run_with_a_pack_is_taken(stage):
    _make_run("old", 1_000_000)
    newest = _make_run("new", 2_000_000)
    Path("runs", "newer_but_empty").mkdir()
    result = _invoke("bond")
    assert result.exit_code == 0, result.output
    assert stage.calls[0][0][0] == newest
    assert f"using {newest}" in result.output


def test_without_run_dir_and_no_run_exits_2(stage):
    result = _invoke("report")
    assert result.exit_code == 2
    assert "error: no RUN_DIR given, and no folder of runs/ holds a pack.h5" in result.output
    assert stage.calls == []


def test_a_run_dir_that_does_not_exist_exits_2(stage):
    result = _invoke("load", "runs/nothing")
    assert result.exit_code == 2
    assert "does not exist" in result.output


def test_load_passes_resume(stage):
    run_dir = _make_run("a", 1_000_000)
    assert _invoke("load", str(run_dir), "--resume").exit_code == 0
    assert stage.calls[0][1] == {"resume": True, "out": None, "overrides": ()}
    assert stage.calls[0][0][0] == run_dir


@pytest.mark.parametrize("command, extra", [("bond", {}), ("load", {"resume": False})])
def test_bond_and_load_pass_the_branch_folder_and_the_overrides(stage, command, extra):
    run_dir = _make_run("a", 1_000_000)
    result = _invoke(command, str(run_dir), "--out", "runs/b", "--set", "loading.velocity=1e-4",
                     "--set", "solver.tol=1e-5")
    assert result.exit_code == 0, result.output
    assert stage.calls[0][0][0] == run_dir
    assert stage.calls[0][1] == {**extra, "out": Path("runs/b"),
                                 "overrides": ("loading.velocity=1e-4", "solver.tol=1e-5")}


def test_export_passes_the_format(stage):
    run_dir = _make_run("a", 1_000_000)
    assert _invoke("export", str(run_dir)).exit_code == 0
    assert stage.calls[0][0][:2] == (run_dir, "xdmf")
    assert _invoke("export", str(run_dir), "--format", "vtk").exit_code == 2


def test_sweep_takes_workers_or_a_scheduler_not_both(stage):
    Path("s.yaml").write_text("base: x\n")
    assert _invoke("sweep", "s.yaml", "--workers", "2").exit_code == 0
    assert stage.calls[0][0][:3] == (Path("s.yaml"), 2, None)
    both = _invoke("sweep", "s.yaml", "--workers", "2", "--scheduler", "tcp://h:8786")
    assert both.exit_code == 2
    assert "give --workers or --scheduler, not both" in both.output
    assert _invoke("sweep", "s.yaml", "--workers", "0").exit_code == 2


# --- failures ---------------------------------------------------------------------------------


def test_a_simulation_failure_exits_1_with_one_line(stage):
    stage.behaviour = "fail"
    run_dir = _make_run("a", 1_000_000)
    result = _invoke("load", str(run_dir))
    assert result.exit_code == 1
    assert "error: step 7: the sample diverged\n" in result.output
    assert "Traceback" not in result.output


def test_debug_lets_the_error_through(stage):
    stage.behaviour = "fail"
    run_dir = _make_run("a", 1_000_000)
    result = _invoke("--debug", "load", str(run_dir))
    assert result.exit_code == 1
    assert type(result.exception).__name__ == "SimulationError"
    assert (result.exception.step, result.exception.cause) == (7, "nan")


def test_an_interrupt_exits_130(stage):
    stage.behaviour = "interrupt"
    result = _invoke("bond", str(_make_run("a", 1_000_000)))
    assert result.exit_code == 130
    assert "interrupted" in result.output


def test_a_compilation_is_announced_and_summed_up(stage):
    stage.behaviour = "compile"
    result = _invoke("bond", str(_make_run("a", 1_000_000)))
    assert result.exit_code == 0
    assert f"\n{NOTICE}\n" in result.output
    assert re.search(r"\ncompiled 1 kernel in \d+ s \(cached for the next runs\)\n", result.output)


def test_nothing_is_said_of_compiling_when_nothing_compiles(stage):
    result = _invoke("bond", str(_make_run("a", 1_000_000)))
    assert result.exit_code == 0
    assert "compil" not in result.output


# --- the progress reporter --------------------------------------------------------------------


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_off_a_terminal_progress_is_a_line_every_interval_and_the_last_state():
    stream, clock = io.StringIO(), _Clock()
    progress = make_reporter(stream, interval=5.0, clock=clock)
    for step in range(0, 101):
        clock.now = 0.1 * step
        progress("compaction", step, 100, phi=0.7 + step / 1000)
    progress.close()
    lines = stream.getvalue().splitlines()
    assert lines == ["[compaction] 0/100 0% elapsed 0:00:00 phi=0.7",
                     "[compaction] 50/100 50% elapsed 0:00:05 eta 0:00:05 phi=0.75",
                     "[compaction] 100/100 100% elapsed 0:00:10 eta 0:00:00 phi=0.8"]


def test_off_a_terminal_each_phase_ends_with_its_last_state():
    stream, clock = io.StringIO(), _Clock()
    with make_reporter(stream, interval=5.0, clock=clock) as progress:
        progress("deposit", 1, None, ke=2.5e-3)
        clock.now = 1.0
        progress("deposit", 2, None, ke=1e-4)
        clock.now = 2.0
        progress("compaction", 1, 10)
    assert stream.getvalue().splitlines() == [
        "[deposit] 1 elapsed 0:00:00 ke=0.0025",
        "[deposit] 2 elapsed 0:00:01 ke=0.0001",
        "[compaction] 1/10 10% elapsed 0:00:00"]


def test_on_a_terminal_progress_is_a_bar():
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    stream = Terminal()
    with make_reporter(stream) as progress:
        progress("load", 3, 4, strain=1.5e-3)
    text = stream.getvalue()
    assert "load" in text and "75%" in text and "strain=0.0015" in text


def test_a_bounded_eta_says_so_and_steps_per_second_follow_the_phase():
    """A phase resumed at 40% of its bound: the ETA is from the rate since it began (not from
    zero), shown as an upper bound with the bound's name, and the steps per second are those
    of this phase."""
    stream, clock = io.StringIO(), _Clock()
    with make_reporter(stream, interval=5.0, clock=clock) as progress:
        progress("load", 0.02, 0.05, until="max_strain", steps=40000)
        clock.now = 10.0
        progress("load", 0.025, 0.05, until="max_strain", steps=50000)
    last = stream.getvalue().splitlines()[-1]
    # 0.005 of strain in 10 s: 0.025 left takes 50 s; 10 000 steps in 10 s.
    assert "eta <= 0:00:50 (to max_strain)" in last
    assert "1000 steps/s" in last


def test_rates_and_etas_leave_out_the_paused_time():
    """20 s of a phase's 30 s spent compiling: its rate is that of the other 10 s, its elapsed
    time the wall's."""
    stream, clock, paused = io.StringIO(), _Clock(), [0.0]
    with make_reporter(stream, interval=5.0, clock=clock, paused=lambda: paused[0]) as progress:
        progress("deposit", 0, 100, steps=0)
        clock.now, paused[0] = 30.0, 20.0
        progress("deposit", 50, 100, steps=500)
    last = stream.getvalue().splitlines()[-1]
    assert "elapsed 0:00:30 eta 0:00:10 50 steps/s" in last


def test_signals_in_a_stop_block_are_counted_and_raised_at_its_end():
    import signal

    from granfrac.stages.interrupt import Terminated, stop_requests

    before = signal.getsignal(signal.SIGINT)  # SIG_IGN under a shell's background job
    with pytest.raises(KeyboardInterrupt):
        with stop_requests() as stop:
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)
            assert stop.signum == signal.SIGINT and stop.count == 2
    with pytest.raises(Terminated):
        with stop_requests():
            os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGINT) is before  # the handler before the blocks, back
