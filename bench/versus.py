"""Time the steps of a compression test with whichever engine is on the path: the same script
runs an older commit of granfrac, to compare two engines on one packing at the same time.

Loads the bonded sample of RUN_DIR as ``granfrac load`` does, drives the walls, takes
``--warmup`` steps, then ``--steps`` timed ones, and prints CPU and wall ms per step of each part
and the mean NLGS sweeps. Only ``load_scene``, ``drive_walls`` and ``Engine.step`` are used,
which every version of the engine has (and ``resume_state`` with ``--from-checkpoint``, which
starts from the last checkpoint of RUN_DIR/load.h5, as of commit 3aba7e1).

    .venv/bin/python bench/versus.py runs/paper --warmup 20000 --steps 2000
    git worktree add ../old 5058c2d
    PYTHONPATH=../old/src .venv/bin/python bench/versus.py runs/paper_old --warmup 20000
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from granfrac.progress import null_progress
from granfrac.stages.load import Test, load_scene, resume_state

try:
    from granfrac.stages.labtests import drive_walls
except ImportError:  # an engine from before the laboratory tests
    from granfrac.stages.load import drive_walls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--warmup", type=int, default=20000)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--from-checkpoint", action="store_true",
                        help="start from the last checkpoint of RUN_DIR/load.h5")
    args = parser.parse_args()
    scene = load_scene(args.run_dir, null_progress)
    engine = scene.engine
    if args.from_checkpoint:
        resume_state(args.run_dir / "load.h5", engine, Test(width=0.0, height=0.0, top0=0.0),
                     scene.config.loading.snapshot_every)
    drive_walls(engine, scene.config.loading.velocity)
    cpu0 = time.process_time()
    for _ in range(args.warmup):
        engine.step()
    cpu1, wall1 = time.process_time(), time.perf_counter()
    sweeps = sum(engine.step().iterations for _ in range(args.steps))
    cpu2, wall2 = time.process_time(), time.perf_counter()
    print(f"steps 0-{args.warmup}: CPU {1e3 * (cpu1 - cpu0) / max(args.warmup, 1):.2f} ms/step")
    print(f"steps {args.warmup}-{args.warmup + args.steps}: CPU "
          f"{1e3 * (cpu2 - cpu1) / args.steps:.2f} ms/step, wall "
          f"{1e3 * (wall2 - wall1) / args.steps:.2f} ms/step, {sweeps / args.steps:.2f} "
          f"sweeps/step")


if __name__ == "__main__":
    main()
