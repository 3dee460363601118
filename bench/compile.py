"""How long Numba takes to compile granfrac's kernels in a fresh clone, kernel by kernel.

Runs pack, bond and a few loading steps of a small sample (the demo's config with
``--grains`` grains) with Numba's cache in an empty temporary folder, so that every kernel
is compiled as in a fresh clone (CI, a newcomer's first ``make demo``), and prints the
seconds that each compilation took, as Numba's compile events report them (a kernel's time
includes the kernels it compiles on its way), and the wall time of the whole.

    .venv/bin/python bench/compile.py [--grains 150] [--steps 20] [--top 25]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def compile_seconds(recorded) -> tuple[dict, Counter]:
    """(seconds, compilations) per kernel name from Numba's recorded compile events, a list of
    (time, event) in order: each compilation from its start to its end event."""
    seconds, count, started = defaultdict(float), Counter(), {}
    for moment, event in recorded:
        key = id(event.data["dispatcher"]), str(event.data["args"])
        if event.is_start:
            started[key] = moment
        elif key in started:
            name = event.data["dispatcher"].py_func.__qualname__
            seconds[name] += moment - started.pop(key)
            count[name] += 1
    return seconds, count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grains", type=int, default=150)
    parser.add_argument("--steps", type=int, default=20, help="loading steps after bonding")
    parser.add_argument("--top", type=int, default=25, help="kernels to list")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as work:
        # Before Numba is imported: its cache folder is read once.
        os.environ["NUMBA_CACHE_DIR"] = str(Path(work) / "numba")
        from numba.core import event

        from granfrac.config import load_config
        from granfrac.progress import null_progress
        from granfrac.stages import bond, pack
        from granfrac.stages.labtests import drive_walls
        from granfrac.stages.load import load_scene

        start = time.perf_counter()
        with event.install_recorder("numba:compile") as recorder:
            config = load_config(ROOT / "configs" / "demo.yaml", [f"particles.n={args.grains}"])
            run_dir = Path(work) / "run"
            pack.run(config, run_dir, null_progress)
            bond.run(run_dir, null_progress)
            scene = load_scene(run_dir, null_progress, [])
            drive_walls(scene.engine, scene.config.loading.velocity)
            for _ in range(args.steps):
                scene.engine.step()
        total = time.perf_counter() - start
    seconds, count = compile_seconds(recorder.buffer)
    print(f"pack, bond and {args.steps} loading steps of {args.grains} grains with an empty "
          f"cache: {total:.1f} s")
    for name, kernel_seconds in sorted(seconds.items(), key=lambda item: -item[1])[:args.top]:
        print(f"  {kernel_seconds:7.1f} s  {count[name]:3d} x  {name}")


if __name__ == "__main__":
    main()
