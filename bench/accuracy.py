"""Error against run time of the load stage: time step, solver tolerance and loading speed.

One sample, the demo's (configs/demo.yaml: 400 grains, seed 2016), is packed once and bonded
once, and cached under bench/out/accuracy/sample. Each ladder of LADDERS varies one setting (or
two together), the others keeping their CENTRE values or the ladder's own (the ladders of the
velocity stop test, solver.criterion); every run is the load stage on
a copy of the sample whose stored config (pack.h5 and bonds.h5) carries the setting. So that the
runs compare, they all record every RECORD_STRAIN of strain, stop at MAX_STRAIN (past the peak
and the load drops after it) unless the sample has lost all but STOP_DROP of its peak stress,
and write no snapshot or checkpoint on the way.

A run is compared with its ladder's reference, the finest rung that has finished: E_M by the
report's fit (report.fit) and by the same fit on the first loading branch only, peak stress
and peak strain, each as a relative error; and the stress–strain curve, as the relative L2
difference of the stress interpolated on the reference's records, up to the reference's peak
strain and up to PEAK_WINDOW × it.

Each finished run is appended as one JSON line to bench/out/accuracy/runs.jsonl (settings,
summary, CPU time, the curve); a run already there is not run again, so an interrupted ladder
goes on where it stopped and a partial ladder still gives a table. The runs go rung by rung
across the ladders, and a run whose estimated time would overrun ``--budget`` (minutes of wall
time since the start) is skipped. At the end the tables are printed and written to
bench/out/accuracy/table.md, and docs/accuracy.png draws the errors against the CPU time of the
load stage (single-threaded, so its wall time on an idle core) and the stress–strain curves.

    .venv/bin/python bench/accuracy.py [--budget 55] [--ladders NAME ...] [--report-only]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from granfrac.config import Config, config_from_yaml_text, load_config
from granfrac.errors import GranfracError
from granfrac.io.bonds import read_bonds, write_bonds
from granfrac.io.load import read_load
from granfrac.io.pack import read_pack, write_pack
from granfrac.progress import make_reporter, null_progress
from granfrac.report.fit import HIGH_SHARE, MIN_POINTS, fit_window
from granfrac.report.summary import axial_stress, summarize
from granfrac.stages import bond, load, pack
from granfrac.stages.sample import box_size

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
OUT = ROOT / "bench" / "out" / "accuracy"
SAMPLE = OUT / "sample"
RESULTS = OUT / "runs.jsonl"
FIGURE = ROOT / "docs" / "accuracy.png"

# Each ladder: its name, the config keys it sets (together, to one value), the values, coarsest
# first (the last is the reference), and settings of its own. A ladder's other keys keep their
# CENTRE values, the middle rung of the first four ladders, so that the centre run is a rung of
# all of them and runs once. Under the impulse stop test a slower loading is also a looser solve
# (docs/accuracy.md), so "V, tol = V" slows the loading with the tolerance in proportion; the
# last two ladders use the velocity stop test, whose tolerance does not follow the speed.
CENTRE = {"time.dt": 0.1, "solver.criterion": "impulse", "solver.tol": 1e-4,
          "loading.velocity": 1e-4}
SPEEDS = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5)
VELOCITY = {"solver.criterion": "velocity"}
VELOCITY_TOL = 1e-4  # the centre of the velocity ladders (E_M within 1.5% of tight solves)
ALL_LADDERS = {
    "dt": (("time.dt",), (0.4, 0.2, 0.1, 0.05, 0.025), {}),
    "tol": (("solver.tol",), (1e-2, 1e-3, 1e-4, 1e-5, 1e-6), {}),
    "V": (("loading.velocity",), SPEEDS, {}),
    "V, tol = V": (("loading.velocity", "solver.tol"), SPEEDS, {}),
    "velocity tol": (("solver.tol",), (1e-3, 1e-4, 1e-5, 1e-6, 1e-7), VELOCITY),
    "V, velocity tol": (("loading.velocity",), SPEEDS,
                        {**VELOCITY, "solver.tol": VELOCITY_TOL}),
}
LADDERS = ALL_LADDERS  # those of this invocation (--ladders)
RECORD_STRAIN = 5e-6
MAX_STRAIN = 6.5e-3
STOP_DROP = 0.05
NEVER = 10**9  # steps between snapshots and checkpoints: none on the way
PEAK_WINDOW = 1.2  # the whole-curve error runs up to this multiple of the reference peak strain


def run_name(settings: dict[str, float | str]) -> str:
    """A run's name: its settings, e.g. ``dt=0.1_criterion=impulse_tol=0.0001_velocity=0.0001``."""
    return "_".join(f"{key.split('.')[1]}={value:g}" if not isinstance(value, str)
                    else f"{key.split('.')[1]}={value}" for key, value in settings.items())


def ladder_settings(ladder: str, value: float) -> dict[str, float]:
    """The settings of one rung: the ladder's keys at ``value``, the others at the ladder's own
    or CENTRE's."""
    keys, _, own = LADDERS[ladder]
    return {**CENTRE, **own, **{key: value for key in keys}}


def all_settings() -> list[dict[str, float]]:
    """Every distinct run, in running order: rung by rung across the ladders, coarsest first,
    so that the costly fine ends (the references) come last and a budget cuts them alike."""
    runs = []
    for rung in zip(*(values for _, values, _ in LADDERS.values())):
        for ladder, value in zip(LADDERS, rung):
            if ladder_settings(ladder, value) not in runs:
                runs.append(ladder_settings(ladder, value))
    return runs


def run_config(base: Config, settings: dict[str, float], height: float) -> Config:
    """``base`` with ``settings`` and the common recording and stopping."""
    data = base.model_dump()
    for key, value in settings.items():
        section, name = key.split(".")
        data[section][name] = value
    step_strain = settings["loading.velocity"] * settings["time.dt"] / height
    data["loading"].update(max_strain=MAX_STRAIN, stop_drop=STOP_DROP, snapshot_every=NEVER,
                           checkpoint_every=NEVER,
                           record_every=max(1, round(RECORD_STRAIN / step_strain)))
    return Config.model_validate(data)


def prepare_sample() -> Path:
    """Pack and bond the demo's sample once; return its directory."""
    if not (SAMPLE / "bonds.h5").exists():
        pack.run(load_config(DEMO), SAMPLE, null_progress)
        bond.run(SAMPLE, null_progress)
    return SAMPLE


def sample_height(sample: Path) -> float:
    return box_size(read_pack(sample / "pack.h5").walls)[1]


def load_run(sample: Path, settings: dict[str, float]) -> dict:
    """Run the load stage on a copy of the sample with ``settings``; return its JSON line
    (with ``failed``, the message, if the stage stopped on an error).

    The copy's pack.h5 and bonds.h5 hold the sample's arrays unchanged and the run's config,
    which the load stage reads from bonds.h5.
    """
    packed, bonded = read_pack(sample / "pack.h5"), read_bonds(sample / "bonds.h5")
    config = run_config(config_from_yaml_text(packed.config_yaml), settings,
                        box_size(packed.walls)[1])
    run_dir = OUT / "runs" / run_name(settings)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_pack(run_dir / "pack.h5", packed.bodies, packed.walls, config.to_yaml(), packed.seed,
               packed.attrs)
    write_bonds(run_dir / "bonds.h5", bonded.bonds, bonded.walls, config.to_yaml(),
                bonded.seed, run_dir / "pack.h5", bonded.attrs)
    load_average = os.getloadavg()[0]
    cpu = time.process_time()
    try:
        with make_reporter(sys.stderr, interval=30.0) as progress:
            load.run(run_dir, progress)
    except GranfracError as err:
        return dict(settings=settings, failed=str(err))
    cpu = time.process_time() - cpu
    stored = read_load(run_dir / "load.h5")
    summary = summarize(read_pack(run_dir / "pack.h5"), read_bonds(run_dir / "bonds.h5"), stored)
    return dict(settings=settings, summary=summary, cpu_time_s=cpu,
                load_average=[load_average, os.getloadavg()[0]],
                stop_reason=stored.attrs["stop_reason"],
                record_every=config.loading.record_every,
                strain=stored.series["strain"].tolist(),
                stress=axial_stress(stored.series).tolist())


def read_results() -> dict[str, dict]:
    """The finished runs, by name."""
    if not RESULTS.exists():
        return {}
    lines = (json.loads(line) for line in RESULTS.read_text().splitlines() if line.strip())
    return {run_name(r["settings"]): r for r in lines}


def estimated_time(settings: dict[str, float], done: dict[str, dict], height: float) -> float:
    """Wall seconds a run should take: its steps × an estimate of the wall time per step.

    The time per step is that of the finished rung nearest to the run in its ladder,
    extrapolated log-linearly in the setting from the two nearest when there are two (a
    tighter tolerance costs more sweeps per step, and the extrapolation says how many more).
    """
    ladder, value = next((ladder, value) for ladder, (_, values, _) in LADDERS.items()
                         for value in values if ladder_settings(ladder, value) == settings)
    rungs = sorted((abs(np.log(v / value)), v, r["summary"]["wall_time_s"] / r["summary"]["steps"])
                   for v in LADDERS[ladder][1]
                   if (r := done.get(run_name(ladder_settings(ladder, v)))) and "failed" not in r)
    if not rungs:
        return 0.0
    per_step = rungs[0][2]
    if len(rungs) > 1:
        (_, x0, y0), (_, x1, y1) = rungs[:2]
        per_step = y0 * (y0 / y1) ** (np.log(value / x0) / np.log(x0 / x1))
    return per_step * MAX_STRAIN * height / (settings["loading.velocity"] * settings["time.dt"])


def run_ladders(budget_s: float) -> None:
    """Run every setting not yet in RESULTS, in order, within the wall-time budget."""
    sample = prepare_sample()
    height = sample_height(sample)
    started = time.perf_counter()
    for settings in all_settings():
        done = read_results()
        name = run_name(settings)
        if name in done:
            continue
        estimate = estimated_time(settings, done, height)
        elapsed = time.perf_counter() - started
        if elapsed + estimate > budget_s:
            print(f"skip {name}: about {estimate / 60:.1f} min, {elapsed / 60:.1f} of "
                  f"{budget_s / 60:.0f} min spent", file=sys.stderr)
            continue
        print(f"run {name} (about {estimate / 60:.1f} min)", file=sys.stderr, flush=True)
        line = load_run(sample, settings)
        with RESULTS.open("a") as f:
            f.write(json.dumps(line) + "\n")


def curve_error(run: dict, reference: dict, upto: float) -> float:
    """Relative L2 difference of the run's stress and the reference's, on the reference's
    records of strain <= ``upto`` (the run's stress interpolated there)."""
    strain, stress = np.asarray(reference["strain"]), np.asarray(reference["stress"])
    keep = strain <= upto
    mine = np.interp(strain[keep], run["strain"], run["stress"])
    return float(np.linalg.norm(mine - stress[keep]) / np.linalg.norm(stress[keep]))


def first_branch_modulus(strain: list, stress: list) -> float | None:
    """E_M by the report's rule (report.fit) on the first loading branch only: its window cut at
    the first record whose stress exceeds HIGH_SHARE × the peak, so that records of a later
    dip below that level, before the peak, stay out of the fit."""
    strain, stress = np.asarray(strain), np.asarray(stress)
    mask = fit_window(stress)
    first_above = int(np.argmax(stress > HIGH_SHARE * stress.max()))
    mask[first_above:] = False
    if mask.sum() < MIN_POINTS:
        return None
    return float(np.polyfit(strain[mask], stress[mask], 1)[0])


def relative(value: float | None, reference: float | None) -> float | None:
    if value is None or reference is None:
        return None
    return (value - reference) / reference


def compare(run: dict, reference: dict) -> dict:
    """A run's measures and their errors against the reference."""
    s, ref = run["summary"], reference["summary"]
    branch = first_branch_modulus(run["strain"], run["stress"])
    branch_ref = first_branch_modulus(reference["strain"], reference["stress"])
    peak = ref["peak_strain"]
    return dict(
        steps=s["steps"], wall_s=s["wall_time_s"], cpu_s=run["cpu_time_s"],
        iterations=s["solver"]["mean_iterations"],
        non_converged=s["solver"]["non_converged_steps"],
        mismatch=s["quasi_static_mismatch"], young=s["young_modulus"],
        young_r2=s["young_modulus_fit"]["r2"], young_branch=branch,
        peak_stress=s["peak_stress"], peak_strain=s["peak_strain"],
        err_young_branch=relative(branch, branch_ref),
        err_young=relative(s["young_modulus"], ref["young_modulus"]),
        err_peak_stress=relative(s["peak_stress"], ref["peak_stress"]),
        err_peak_strain=relative(s["peak_strain"], ref["peak_strain"]),
        err_pre_peak=curve_error(run, reference, peak),
        err_curve=curve_error(run, reference, PEAK_WINDOW * peak))


def ladder_rows(results: dict[str, dict]) -> dict[str, list[tuple[float, dict | None]]]:
    """For each ladder, its rungs in order: (value, comparison with the reference), the
    comparison None if the rung has not run and the run's line if it failed. The reference is
    the finest rung that has finished."""
    rows = {}
    for ladder, (_, values, _) in LADDERS.items():
        runs = [(value, results.get(run_name(ladder_settings(ladder, value))))
                for value in values]
        finished = [run for _, run in runs if run and "failed" not in run]
        rows[ladder] = [(value, compare(run, finished[-1]) if run and "failed" not in run
                         else run) for value, run in runs]
    return rows


def number(x: float | None, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}g}"


def percent(x: float | None, signed: bool = True) -> str:
    """``x`` in per cent: whole numbers from 10 % up, one decimal below."""
    if x is None:
        return "–"
    digits = 0 if abs(x) >= 0.1 else 1
    return f"{100 * x:{'+' if signed else ''}.{digits}f}%"


# The two tables: the cost of each rung, then its measures and their errors.
COST_COLUMNS = ("steps", "wall (s)", "CPU (s)", "iterations / step", "non-converged steps",
                "quasi-static mismatch")
ERROR_COLUMNS = ("E_M (report, R²)", "E_M (1st branch)", "σ_peak", "ε_peak", "Δ E_M (1st branch)",
                 "Δ E_M (report)", "Δ σ_peak", "Δ ε_peak", "curve ≤ ε_peak", "curve ≤ 1.2 ε_peak")


def cost_cells(c: dict) -> list[str]:
    return [f"{c['steps']}", f"{c['wall_s']:.0f}", f"{c['cpu_s']:.0f}", f"{c['iterations']:.1f}",
            f"{c['non_converged']}", percent(c["mismatch"], signed=False)]


def error_cells(c: dict, is_reference: bool) -> list[str]:
    r2 = "–" if c["young_r2"] is None else f"{c['young_r2']:.2f}"
    values = [f"{number(c['young'])} ({r2})", number(c["young_branch"]),
              number(c["peak_stress"], 4), number(c["peak_strain"], 3)]
    if is_reference:
        return values + ["ref."] * 6
    return values + [percent(c[name]) for name in ("err_young_branch", "err_young",
                                                   "err_peak_stress", "err_peak_strain")] \
        + [percent(c[name], signed=False) for name in ("err_pre_peak", "err_curve")]


def table(rows: dict[str, list[tuple[float, dict | None]]], columns: tuple[str, ...],
          cells) -> str:
    """A Markdown table of every rung, ``cells(comparison, is_reference)`` giving its cells."""
    lines = ["| ladder | value | " + " | ".join(columns) + " |",
             "|---|---|" + "---:|" * len(columns)]
    for ladder, rungs in rows.items():
        reference = max((i for i, (_, c) in enumerate(rungs) if c and "failed" not in c),
                        default=None)
        for i, (value, c) in enumerate(rungs):
            if c is None or "failed" in c:
                row = [f"failed: {c['failed']}" if c else "not run"] + [""] * (len(columns) - 1)
            else:
                row = cells(c, i == reference)
            lines.append(f"| {ladder} | {value:g} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


# The panels of docs/accuracy.png: the error measure each plots, and its title.
PANELS = (("err_curve", "stress–strain curve up to 1.2 ε_peak (relative L2)"),
          ("err_pre_peak", "stress–strain curve up to ε_peak (relative L2)"),
          ("err_young_branch", "E_M of the first branch (|relative error|)"),
          ("err_peak_stress", "peak stress (|relative error|)"))


def figure(rows: dict[str, list[tuple[float, dict | None]]], results: dict[str, dict],
           path: Path) -> None:
    """Above, log–log error against the load stage's run time, a panel per measure, a series
    per ladder, each marker labelled with its setting, the reference's time a dotted line;
    below, the stress–strain curves of each ladder, up to 1.3 × the centre run's peak stress
    (the impact at the start of the fastest loading goes off the top)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 12), layout="constrained")
    above, below = fig.subfigures(2, 1, height_ratios=(2.3, 1))
    axes = above.subplots(2, 2, sharex=True)
    colours = {ladder: f"C{i}" for i, ladder in enumerate(LADDERS)}
    for ax, (measure, title) in zip(axes.flat, PANELS):
        for ladder, rungs in rows.items():
            done = [(value, c) for value, c in rungs if c and "failed" not in c]
            points = [(value, c["cpu_s"], abs(c[measure])) for value, c in done[:-1]
                      if c[measure]]
            colour = colours[ladder]
            if points:
                ax.plot([t for _, t, _ in points], [e for _, _, e in points], "o-",
                        color=colour, label=ladder)
            for value, t, e in points:
                ax.annotate(f"{value:g}", (t, e), textcoords="offset points", xytext=(4, 4),
                            fontsize=7, color=colour)
            if done:
                ax.axvline(done[-1][1]["cpu_s"], color=colour, ls=":", lw=1)
        ax.set(xscale="log", yscale="log", title=title)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("run time of the load stage (CPU s; dotted: the reference's)")
    axes[0, 0].legend(title="ladder")
    curves = below.subplots(1, len(LADDERS), sharey=True, squeeze=False)[0]
    for ax, (ladder, (_, values, _)) in zip(curves, LADDERS.items()):
        for value in values:
            run = results.get(run_name(ladder_settings(ladder, value)))
            if run and "failed" not in run:
                ax.plot(run["strain"], run["stress"], lw=0.8, label=f"{value:g}")
        ax.set(xlabel="strain", title=f"ladder {ladder}")
        ax.legend(fontsize=7)
    curves[0].set_ylabel("axial stress / E")
    centre = results.get(run_name(CENTRE))
    if centre:
        curves[0].set_ylim(0.0, 1.3 * centre["summary"]["peak_stress"])
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report() -> None:
    """The tables and the figure from the finished runs."""
    results = read_results()
    if not results:
        sys.exit(f"no finished runs in {RESULTS}")
    rows = ladder_rows(results)
    text = (table(rows, COST_COLUMNS, lambda c, _: cost_cells(c)) + "\n"
            + table(rows, ERROR_COLUMNS, error_cells))
    (OUT / "table.md").write_text(text)
    print(text)
    figure(rows, results, FIGURE)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=float, default=55.0,
                        help="minutes of wall time for the runs (default 55)")
    parser.add_argument("--ladders", nargs="+", choices=ALL_LADDERS, default=list(ALL_LADDERS),
                        metavar="NAME", help="the ladders to run and tabulate (default all: "
                        + ", ".join(ALL_LADDERS) + ")")
    parser.add_argument("--report-only", action="store_true",
                        help="make the table and figures from the finished runs only")
    args = parser.parse_args()
    global LADDERS
    LADDERS = {name: ALL_LADDERS[name] for name in args.ladders}
    OUT.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        run_ladders(60.0 * args.budget)
    report()


if __name__ == "__main__":
    main()
