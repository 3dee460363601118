"""Stiff and extreme cases on one small sample: does each run and stay bounded, stop, or refuse?

One packing of about 150 pentagons is made once and reused by every case that changes only bond,
contact, load, time-step or solver keys: its stored config is rewritten with the case's
overrides, validated as ``--set`` would validate them, so the bond and load stages read them
from the files as usual. Cases that change the packing pack a sample of their own; two build a
pack.h5 by hand from the shared packing (three grains, collinear centres). Each case then runs
bond and load through the stage functions and reports:

- ran: the test finished (stress drop or maximum strain) with finite series; its peak stress
  and strain, largest kinetic energy per grain, quasi-static mismatch (the largest relative
  difference of the two walls' stresses before the peak, DESIGN §5), mean solver sweeps per
  step, steps stopped at ``solver.max_iter``, wall time, and any warning of the load stage;
- refused (exit code 2, bad input) or stopped (exit code 1, the simulation failed), with the
  first line of the message.

Prints the markdown tables and writes them, with what each outcome means for a user, to
docs/stability.md. The whole bench takes about a quarter of an hour. The shared packing is kept
in bench/out/stability/shared and made again only when the base config changes: delete that
folder after a change to the pack stage.

    .venv/bin/python bench/stability.py [--n 150] [--only NAME ...] [--no-doc]
"""

from __future__ import annotations

import argparse
import logging
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml
from scipy.spatial import Delaunay

from granfrac.config import Config, load_config
from granfrac.errors import GranfracError
from granfrac.geometry.polygon import bodies_from_shapes
from granfrac.io.bonds import read_bonds
from granfrac.io.load import read_load
from granfrac.io.pack import PackFile, read_pack, write_pack
from granfrac.progress import null_progress
from granfrac.report.summary import summarize
from granfrac.stages import bond, load, pack
from granfrac.state import box_walls

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "out" / "stability"
DOC = ROOT / "docs" / "stability.md"
COMMAND = ".venv/bin/python bench/stability.py"

# The shared sample: the paper's grains and paste, φ = 0.8 (150 pentagons jam short of 0.84,
# see the case "phi_0.84"), the paper's loading speed, stopped at 1 % strain at the latest.
BASE = {
    "name": "stability",
    "seed": 2016,
    "particles": {"n": 150},
    "compaction": {"target_solid_fraction": 0.8},
    "loading": {"velocity": 2.0e-5, "max_strain": 0.01, "record_every": 50},
}

# Config groups that the bond and load stages read: a case changing only these reuses the
# shared packing.
LOAD_GROUPS = ("cohesion", "contact", "loading", "time", "solver", "guards")


@dataclass(frozen=True)
class Case:
    """One row of the table.

    ``overrides`` are ``--set`` strings; ``build`` makes the case's pack.h5 from the shared
    packing (``None``: the shared packing, or a packing of its own if an override changes it);
    ``expect`` is the documented outcome (ran, refused or stopped), ``meaning`` what it tells
    a user.
    """

    name: str
    setting: str
    expect: str
    meaning: str
    overrides: tuple[str, ...] = ()
    build: Callable[[PackFile, Config, Path], None] | None = None

    def own_packing(self) -> bool:
        """True when an override changes the packing (a key outside LOAD_GROUPS)."""
        return self.build is None and any(o.split(".")[0] not in LOAD_GROUPS
                                          for o in self.overrides)


@dataclass
class Outcome:
    """What a case did: its kind, exit code, wall time, message and, if it ran, its numbers."""

    kind: str  # ran, refused, stopped, or unbounded (non-finite series: never expected)
    exit_code: int
    wall_time: float
    message: str = ""
    numbers: dict | None = None


def three_grains(stored: PackFile, config: Config, path: Path) -> None:
    """The three grains of the Delaunay triangle at the sample's centre, in a box that touches
    them: the bottom and top walls on their lowest and highest vertices."""
    b = stored.bodies
    tri = Delaunay(b.center)
    keep = tri.simplices[int(tri.find_simplex(b.center.mean(axis=0)))]
    bodies = _subset(b, keep)
    corners = np.vstack([bodies.world_polygon(i) for i in range(bodies.n)])
    (x0, y0), (x1, y1) = corners.min(axis=0), corners.max(axis=0)
    write_pack(path, bodies, box_walls(x0, x1, y0, y1), config.to_yaml(), stored.seed,
               dict(stored.attrs, n_particles=bodies.n))


def collinear_centres(stored: PackFile, config: Config, path: Path) -> None:
    """Four grains of the packing put side by side on one horizontal line."""
    centers = np.column_stack([np.arange(4.0), np.zeros(4)]) + stored.bodies.center.mean(axis=0)
    bodies = _subset(stored.bodies, np.arange(4), centers)
    write_pack(path, bodies, stored.walls, config.to_yaml(), stored.seed,
               dict(stored.attrs, n_particles=bodies.n))


def _subset(bodies, keep, centers=None):
    """The grains ``keep`` of ``bodies`` (moved to ``centers`` if given), masses unchanged."""
    density = float(bodies.mass[0] / (np.pi * bodies.radius_eq[0] ** 2))
    return bodies_from_shapes([bodies.polygon(i) for i in keep],
                              bodies.center[keep] if centers is None else centers,
                              bodies.angle[keep], density)


CASES = (
    Case("reference", "the shared sample as packed", "ran",
         "The baseline of the other rows. Even at the paper's speed the two walls of 150 grains "
         "differ by several per cent before the peak: at this size one breakage is a jolt."),
    Case("stiff_implicit", "`cohesion.E=1e4`", "ran",
         "Implicit bonds 10⁴ times stiffer stay bounded at the default step, where h ω_max is "
         "far above the explicit scheme's limit of 1. With σr unchanged they break at a strain "
         "10⁴ times smaller: the interactions in tension or shear (about half) fail within the "
         "first steps and what follows is a nearly cohesionless packing, hundreds of times "
         "weaker. Scale `cohesion.sigma_r` with E to keep the material (next row). "
         "Stiff bonds take many more sweeps per step.",
         ("cohesion.E=1e4",)),
    Case("stiff_implicit_scaled", "`cohesion.E=1e4`, `cohesion.sigma_r=50`", "ran",
         "E and σr both 10⁴ times larger describe the reference material in other units: "
         "divided by 10⁴ the curve should be the reference's. It runs bounded but is not quite "
         "that curve. The elastic slope comes out a few per cent low, because on stiff bonds "
         "the Gauss–Seidel sweep converges slowly and its relative-change test stops it short "
         "(on the tiny test sample: 7 % low at `solver.tol = 1e-4`, 1 % at 1e-6 for 15 times "
         "the sweeps); the peak, which a few breakages decide on 150 grains, moves more. With "
         "stiff bonds, tighten `solver.tol`.",
         ("cohesion.E=1e4", "cohesion.sigma_r=50")),
    Case("stiff_explicit", "`cohesion.E=1e4`, `cohesion.integration=explicit`", "refused",
         "The explicit option refuses to start where h ω_max exceeds its limit, before any "
         "step, and names a largest stable `time.dt`. Keep the implicit default.",
         ("cohesion.E=1e4", "cohesion.integration=explicit")),
    Case("explicit_below_named_step",
         "`cohesion.E=1e4`, `cohesion.sigma_r=50`, `cohesion.integration=explicit`, "
         "`time.dt=3e-4` (0.9 of the step the refusal names), `loading.max_strain=1e-6`", "ran",
         "What the refusal promises: below the time step it names, explicit stiff bonds run "
         "bounded. The named step is 0.3 of the network's Gershgorin bound, since the rigid "
         "contacts make the explicit scheme less stable than the bonds alone (runs at 0.45 of "
         "the bound diverged).",
         ("cohesion.E=1e4", "cohesion.sigma_r=50", "cohesion.integration=explicit",
          "time.dt=3e-4", "loading.max_strain=1e-6")),
    Case("dt_1", "`time.dt=1`", "ran",
         "Ten times the default step is stable and several times cheaper. The elastic slope is "
         "unchanged (within 0.2 % on the tiny test sample); the peak moves by a few per cent: "
         "fine for a quick scan, check the strength at the default step.",
         ("time.dt=1",)),
    Case("no_breakage", "`cohesion.sigma_r=1e3`", "ran",
         "Unbreakable bonds: no interaction breaks, the stress still rises linearly when the "
         "test ends at `loading.max_strain`. The 'peak' is then the last record: read "
         "`stop_reason` before reading a strength.",
         ("cohesion.sigma_r=1e3",)),
    Case("instant_breakage", "`cohesion.sigma_r=1e-7`", "ran",
         "Every interaction in tension or shear breaks at the first steps, the stress never "
         "builds up and the test stops on the stress drop within a hundred steps; the 'peak' "
         "is that of a cohesionless packing.",
         ("cohesion.sigma_r=1e-7",)),
    Case("z_3", "`cohesion.z_target=3`", "ran",
         "Half the bonds removed at random: the network runs, several times softer and weaker. "
         "Its walls disagree more before the peak: the mismatch column says how far from "
         "quasi-static each breakage throws it.",
         ("cohesion.z_target=3",)),
    Case("phi_0.6", "`compaction.target_solid_fraction=0.6` (own packing)", "ran",
         "The paper's loosest sample packs and loads: weaker and softer, with few interactions "
         "broken when the stress drops.",
         ("compaction.target_solid_fraction=0.6",)),
    Case("phi_0.84", "`compaction.target_solid_fraction=0.84` (own packing)", "stopped",
         "150 grains jam before the paper's densest φ: the pack stage stops with exit code 1 "
         "(interpenetration beyond `guards.max_overlap`) and writes no pack.h5. Choose a lower "
         "target or more grains.",
         ("compaction.target_solid_fraction=0.84",)),
    Case("mu_0", "`contact.mu_pp=0`", "ran",
         "Frictionless grains run, with fewer sweeps; the peak is a little lower.",
         ("contact.mu_pp=0",)),
    Case("mu_1", "`contact.mu_pp=1`", "ran",
         "Friction 1 runs, with more sweeps per step; the sample is stiffer and stronger.",
         ("contact.mu_pp=1",)),
    Case("size_ratio_0.9", "`particles.size_ratio=0.9` (own packing)", "ran",
         "Diameters from 0.1 to 1.9 d (masses over a ratio of about 300) pack and load; the "
         "small grains cost nothing in stability.",
         ("particles.size_ratio=0.9",)),
    Case("fast_loading",
         "`loading.velocity=2e-2` (1000× the paper's), `loading.record_every=1`", "ran",
         "Bounded, but nothing quasi-static is measured: the top wall starting at this speed "
         "is an impact. The stress of the first steps, on the top wall alone (mismatch 2), is "
         "far above the quasi-static peak; once a bond has broken, the stress falling below "
         "half of that spike ends the test by the stop rule. The mismatch column is the test: "
         "a run is quasi-static only where it stays at a few per cent.",
         ("loading.velocity=2e-2", "loading.record_every=1")),
    Case("slivers", "`smoothing.depth=0.6`, `smoothing.min_area_fraction=0.05` (own packing)",
         "ran",
         "Clipping 0.6 d at each wall leaves light slivers along both walls (a few grains "
         "are dropped): they stay far below the runaway guard and the test runs as usual.",
         ("smoothing.depth=0.6", "smoothing.min_area_fraction=0.05")),
    Case("three_grains", "a pack.h5 of 3 grains of the sample, walls on them", "ran",
         "The smallest network, one triangle of 3 bonded pairs, bonds and loads and stays "
         "bounded. It is no sample: the stress is that of three grains and their contacts, and "
         "once bonds fail they can wedge between the walls, where it climbs far above a "
         "sample's strength.",
         build=three_grains),
    Case("collinear", "a pack.h5 of 4 grains with collinear centres", "refused",
         "No triangulation exists: the bond stage (or load, which runs it) refuses with exit "
         "code 2 and says why.",
         build=collinear_centres),
)


def prepare(case: Case, shared: Path, base_yaml: Path, run_dir: Path) -> None:
    """Make the case's pack.h5 in ``run_dir``: its own packing, a build, or the shared one
    with its stored config carrying the overrides."""
    config = load_config(base_yaml, list(case.overrides))
    if case.own_packing():
        pack.run(config, run_dir, null_progress)
        return
    stored = read_pack(shared / "pack.h5")
    run_dir.mkdir(parents=True)
    if case.build is not None:
        case.build(stored, config, run_dir / "pack.h5")
        return
    write_pack(run_dir / "pack.h5", stored.bodies, stored.walls, config.to_yaml(), stored.seed,
               stored.attrs)


class _Warnings(logging.Handler):
    """Keeps the messages that the stages log on the ``granfrac`` logger."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


def run_case(case: Case, shared: Path, base_yaml: Path, out: Path) -> Outcome:
    """Prepare, bond and load one case in ``out/<name>``; its outcome from the files."""
    run_dir = out / case.name
    shutil.rmtree(run_dir, ignore_errors=True)
    warnings = _Warnings()
    logger = logging.getLogger("granfrac")
    logger.addHandler(warnings)
    started = time.perf_counter()
    try:
        prepare(case, shared, base_yaml, run_dir)
        bond.run(run_dir, null_progress)
        load.run(run_dir, null_progress)
    except GranfracError as err:
        kind = "refused" if err.exit_code == 2 else "stopped"
        return Outcome(kind, err.exit_code, time.perf_counter() - started,
                       str(err).splitlines()[0])
    finally:
        logger.removeHandler(warnings)
    wall_time = time.perf_counter() - started
    numbers = measure(run_dir)
    kind = "ran" if numbers["finite"] else "unbounded"
    message = "; ".join([f"stop: {numbers['stop_reason']}", *warnings.messages])
    return Outcome(kind, 0, wall_time, message, numbers)


def measure(run_dir: Path) -> dict:
    """The numbers of a finished run, from its files."""
    stored_pack, stored_load = read_pack(run_dir / "pack.h5"), read_load(run_dir / "load.h5")
    summary = summarize(stored_pack, read_bonds(run_dir / "bonds.h5"), stored_load)
    series = stored_load.series
    return dict(
        n_particles=summary["n_particles"], steps=summary["steps"],
        peak_stress=summary["peak_stress"], peak_strain=summary["peak_strain"],
        max_kinetic_energy=float(np.max(series["kinetic_energy"])) / summary["n_particles"],
        mismatch=summary["quasi_static_mismatch"],
        mean_iterations=summary["solver"]["mean_iterations"],
        non_converged=summary["solver"]["non_converged_steps"],
        broken_final=summary["broken_fraction_final"],
        stop_reason=stored_load.attrs["stop_reason"],
        finite=all(bool(np.isfinite(values).all()) for values in series.values()))


def _number(value, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def outcome_label(case: Case, outcome: Outcome) -> str:
    label = {"ran": "ran, bounded", "refused": "refused, exit 2", "stopped": "stopped, exit 1",
             "unbounded": "NON-FINITE SERIES"}[outcome.kind]
    return label if outcome.kind == case.expect else f"**{label} (expected: {case.expect})**"


def results_table(results: list[tuple[Case, Outcome]]) -> str:
    rows = ["| case | grains | outcome | peak σ | ε at peak | broken at end | max E_k / grain "
            "| mismatch | sweeps / step | non-conv. steps | steps | wall (s) | stop / message |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for case, outcome in results:
        n = outcome.numbers or {}
        cells = [f"`{case.name}`", _number(n.get("n_particles"), "d"),
                 outcome_label(case, outcome),
                 _number(n.get("peak_stress"), ".3g"), _number(n.get("peak_strain"), ".3g"),
                 _number(n.get("broken_final"), ".2f"),
                 _number(n.get("max_kinetic_energy"), ".2g"), _number(n.get("mismatch"), ".2f"),
                 _number(n.get("mean_iterations"), ".1f"), _number(n.get("non_converged"), "d"),
                 _number(n.get("steps"), "d"), f"{outcome.wall_time:.0f}",
                 outcome.message.replace("|", "\\|")]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def meanings_table(results: list[tuple[Case, Outcome]]) -> str:
    rows = ["| case | setting | outcome | what it means |", "|---|---|---|---|"]
    rows += [f"| `{case.name}` | {case.setting} | {outcome_label(case, outcome)} | "
             f"{case.meaning} |" for case, outcome in results]
    return "\n".join(rows)


def document(results: list[tuple[Case, Outcome]], base: dict, total: float) -> str:
    base_text = yaml.safe_dump(base, sort_keys=False).strip()
    return f"""# Stability on stiff and extreme cases

Each case below changes one thing of a small sample and says what granfrac does with it: it
runs and stays bounded, the simulation stops (exit code 1), or the input is refused before
any work (exit code 2). Regenerate this page with

    {COMMAND}

(it took {total / 60:.0f} minutes when this page was written). The shared sample is

```yaml
{base_text}
```

with every other key at its default (config.md). Cases that change only bond, contact, load,
time-step, solver or guard keys reuse its packing, with those keys changed from the bond stage
on (a `--set` given to `granfrac run` would also change the packing where the key enters it,
such as the friction of the deposit); cases marked "own packing" pack a sample of their own.

`tests/pipeline/test_extreme_cases.py` checks the same outcomes on the 100-grain sample of the
test suite, and `tests/pipeline/test_guards.py` the guards below.

## When a guard stops a run

After every step of the load stage (and of the pack stage's phases), three guards look for a
run going wrong: non-finite velocities or residual (NaN or inf), kinetic energy per grain above
`guards.max_kinetic_energy` (runaway), and interpenetration deeper than `guards.max_overlap`.
A guard that trips stops the run with exit code 1 and one line naming the step and the cause
(the row `phi_0.84` below shows one). Nothing is written at
that point: load.h5 stays the one of the last checkpoint (`loading.checkpoint_every`), with
status `running`. Once the cause is removed (a bound restored, a smaller `time.dt`...),
`granfrac load RUN_DIR --resume` continues from that checkpoint and ends with the same series
as a run never interrupted. Steps that stop at `solver.max_iter` before reaching `solver.tol`
are not an error: they are counted (`non_converged_steps` in load.h5 and summary.json), and the
load stage ends with a `warning:` line when they exceed `guards.max_nonconverged_share` of the
steps.

## Reading the tables

Columns: peak σ and ε at peak, the axial stress (mean of the two walls, in the units of the
shared sample, whose paste has E = 1: divide by 10⁴ on the rows with `cohesion.E=1e4`) and the
strain at its peak; broken at end, the share of cohesive interactions broken when the test
stopped; max E_k / grain, the largest kinetic energy per grain over the records (the runaway
guard is at `guards.max_kinetic_energy` = 1); mismatch, the largest |σ_top − σ_bottom| / σ
before the peak (DESIGN §5; a quasi-static test keeps it to a few per cent); sweeps / step, the
mean Gauss–Seidel sweeps; non-conv. steps, the steps that hit `solver.max_iter` before
`solver.tol`. The load stage warns (last column) when they exceed
`guards.max_nonconverged_share` of the steps.

## Outcomes

{results_table(results)}

## What each outcome means

{meanings_table(results)}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=BASE["particles"]["n"],
                        help="grains of the shared sample")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only these cases")
    parser.add_argument("--out", type=Path, default=OUT, help="folder of the runs")
    parser.add_argument("--no-doc", action="store_true", help=f"do not write {DOC.name}")
    args = parser.parse_args()
    base = {**BASE, "particles": {**BASE["particles"], "n": args.n}}
    cases = [c for c in CASES if args.only is None or c.name in args.only]
    args.out.mkdir(parents=True, exist_ok=True)
    base_yaml = args.out / "base.yaml"
    base_yaml.write_text(yaml.safe_dump(base, sort_keys=False))
    shared = args.out / "shared"
    started = time.perf_counter()
    if not (shared / "pack.h5").exists() or read_pack(shared / "pack.h5").config_yaml != \
            load_config(base_yaml).to_yaml():
        print(f"packing the shared sample ({args.n} grains)...", flush=True)
        pack.run(load_config(base_yaml), shared, null_progress)
    results = []
    for case in cases:
        outcome = run_case(case, shared, base_yaml, args.out)
        results.append((case, outcome))
        print(f"{case.name}: {outcome_label(case, outcome)} in {outcome.wall_time:.0f} s "
              f"{outcome.message}", flush=True)
    total = time.perf_counter() - started
    print()
    print(results_table(results))
    if not args.no_doc and args.only is None:
        DOC.write_text(document(results, base, total), encoding="utf-8")
        print(f"\nwrote {DOC.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
