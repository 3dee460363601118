"""Time the steps of a compression test and say where the time goes, kernel by kernel.

Loads the bonded sample of a run folder as ``granfrac load`` does (bonding it first if needed),
takes ``--steps`` loading steps from the start of the test and prints ms per step, NLGS sweeps
(full and local) and the interaction updates they made, in full sweeps' worth, interactions, ns
per interaction update and the time of each engine kernel. Nothing is written
to the run folder but bonds.h5 if it was missing. Without a run folder, the demo sample is
packed once into bench/out/demo.

    .venv/bin/python bench/load.py [RUN_DIR] [--steps 300] [--warmup 20] [--from-checkpoint]
                                   [--set KEY=VALUE ...]
    .venv/bin/python bench/load.py runs/paper        # after granfrac pack configs/paper.yaml

``--from-checkpoint`` starts from the last checkpoint of RUN_DIR/load.h5 instead of the start
of the test: the steady part of the loading, where the warm start leaves only a few sweeps.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import granfrac.nscd.engine as engine_module
from granfrac.config import load_config
from granfrac.nscd.blocks import N_GROUPS
from granfrac.progress import null_progress
from granfrac.stages import pack
from granfrac.stages.labtests import drive_walls
from granfrac.stages.load import Test, load_scene, resume_state
from timing import Timer, timed_kernels

ROOT = Path(__file__).resolve().parent.parent
DEMO = Path(__file__).resolve().parent / "out" / "demo"
KERNELS = ("detect_contacts", "assemble_contacts", "solve_interactions", "end_contacts",
           "world_vertices", "update_rotations", "update_positions", "add_slices",
           "mark_moved", "refresh_contacts", "pack_refreshed", "index_pairs",
           "remember_contacts", "group_interactions", "mark_distant", "fastest_point",
           "distant_contacts_hold", "mark_pairs")
BOND_KERNELS = ("assemble_bonds", "explicit_bond_impulses", "end_bonds", "clear_broken")


def demo_run() -> Path:
    if not (DEMO / "pack.h5").exists():
        pack.run(load_config(ROOT / "configs" / "demo.yaml"), DEMO, null_progress)
    return DEMO


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, nargs="?")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--warmup", type=int, default=20, help="untimed steps first")
    parser.add_argument("--from-checkpoint", action="store_true",
                        help="start from the last checkpoint of RUN_DIR/load.h5")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="a load-stage key, as `granfrac load --set`")
    args = parser.parse_args()
    run_dir = args.run_dir or demo_run()
    scene = load_scene(run_dir, null_progress, args.overrides)
    engine = scene.engine
    if args.from_checkpoint:
        resume_state(run_dir / "load.h5", engine, Test(width=0.0, height=0.0, top0=0.0),
                     scene.config.loading.snapshot_every)
        print(f"from the checkpoint at step {engine.step_count}")
    drive_walls(engine, scene.config.loading.velocity)
    for _ in range(args.warmup):
        engine.step()
    rebuild = engine._rebuild_pairs = Timer(engine._rebuild_pairs)
    sweeps = updates = 0
    # An older engine (a worktree's) may lack some of them.
    kernels = [name for name in KERNELS if hasattr(engine_module, name)]
    with (timed_kernels(engine_module, kernels) as timers,
          timed_kernels(engine_module.bond_kernels, BOND_KERNELS) as bond_timers):
        start, cpu_start = time.perf_counter(), time.process_time()
        passes = engine.n_full_passes
        partial = engine.n_partial_passes
        collided = getattr(engine, "n_pairs_collided", 0)
        solved_again = engine.n_solved_again
        for _ in range(args.steps):
            stats = engine.step()
            sweeps += stats.iterations
            updates += stats.updates
        total = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
    timers |= bond_timers
    timers["broad-phase rebuild"] = rebuild
    ms = 1e3 / args.steps
    print(f"{engine.n_bodies} grains, {stats.n_contacts} contacts ({engine._n_distant} distant "
          f"ones left out of the rows), {engine.bonds.n} bond interactions, "
          f"{engine.broad.n_pairs} candidate pairs; "
          f"{engine.n_solved_again - solved_again} steps solved again with every contact")
    visited = updates / args.steps / (engine.contacts.start[N_GROUPS]
                                      + engine.bond_arrays.start[N_GROUPS])
    print(f"{ms * total:.2f} ms/step, {sweeps / args.steps:.1f} sweeps/step ({visited:.1f} "
          f"sweeps' worth of interaction updates), "
          f"{1e9 * timers['solve_interactions'].total / max(updates, 1):.1f} ns/interaction "
          f"update, {engine.broad.n_rebuilds} broad-phase rebuilds, "
          f"{engine.n_full_passes - passes} full and {engine.n_partial_passes - partial} partial "
          f"narrow phases; CPU {ms * cpu:.2f} ms/step")
    if hasattr(engine, "n_pairs_collided"):  # an older engine collides every pair of a row
        n_partial = max(engine.n_partial_passes - partial, 1)
        print(f"pairs collided by a partial narrow phase: "
              f"{(engine.n_pairs_collided - collided) / n_partial:.0f}")
    for name, timer in sorted(timers.items(), key=lambda item: -item[1].total):
        print(f"  {name:<22} {ms * timer.total:8.3f} ms  {100 * timer.total / total:5.1f} %")
    rest = total - sum(t.total for t in timers.values())
    print(f"  {'the rest (Python)':<22} {ms * rest:8.3f} ms  {100 * rest / total:5.1f} %")


if __name__ == "__main__":
    main()
