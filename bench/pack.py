"""Where the pack stage's time goes: steps, NLGS sweeps and wall time per phase.

Runs the pack stage of a config (the paper's by default) with its phases wrapped: the deposit,
the substitution of the discs, each compaction round's wall moves, the overlap relaxations
(before each mixing cycle; at the end, and in older versions for a jammed layer's check), the
mixing steps and the smoothing. Prints a table of steps, sweeps and seconds per phase, the
longest silence of the progress callback, and the packing's φ and counts.

    NUMBA_NUM_THREADS=1 .venv/bin/python bench/pack.py [configs/paper.yaml] [--out runs/bench]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

import granfrac.nscd.engine as engine_module
from granfrac.config import load_config
from granfrac.io.pack import read_pack
from granfrac.stages import compaction, pack


class Phases:
    """A stack of named phases; every engine step is booked to the innermost one."""

    def __init__(self):
        self.stack = ["other"]
        self.steps = defaultdict(int)
        self.sweeps = defaultdict(int)
        self.seconds = defaultdict(float)

    def wrap(self, module, name: str, label):
        """Replace ``module.name`` by a version that books its time to ``label(*args)``."""
        function = getattr(module, name)

        def wrapped(*args, **kwargs):
            self.stack.append(label(*args))
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                phase = self.stack.pop()
                elapsed = time.perf_counter() - start
                self.seconds[phase] += elapsed
                if self.stack[-1] != "other":  # an inner phase's time is not its parent's
                    self.seconds[self.stack[-1]] -= elapsed
        setattr(module, name, wrapped)

    def step(self, step):
        def counted(engine):
            stats = step(engine)
            self.steps[self.stack[-1]] += 1
            self.sweeps[self.stack[-1]] += stats.iterations
            return stats
        return counted


class Silence:
    """The longest wall time between two calls of the progress callback, and where."""

    def __init__(self):
        self.last, self.longest, self.where = time.perf_counter(), 0.0, ""

    def __call__(self, phase, done, total, until=None, **fields):
        now = time.perf_counter()
        if now - self.last > self.longest:
            self.longest, self.where = now - self.last, f"before {phase} {done}/{total}"
        self.last = now


def instrument() -> Phases:
    phases = Phases()
    rounds = iter(range(1, 100))
    phases.wrap(pack, "deposit_discs", lambda *a: "deposit")
    phases.wrap(pack, "discs_to_polygons", lambda *a: "substitution")
    phases.wrap(pack, "compact", lambda *a: f"round {next(rounds)}: wall moves")
    phases.wrap(pack, "smooth_at_walls", lambda *a: "smoothing")
    phases.wrap(compaction, "_mix", lambda *a: "mixing steps")
    before_mixing = "relax: before mixing"
    if hasattr(compaction, "_stop_and_relax"):  # not in older versions (inside _mix there)
        phases.wrap(compaction, "_stop_and_relax", lambda *a: before_mixing)
    phases.wrap(compaction, "relax_overlaps",
                lambda *a: before_mixing if phases.stack[-1] in ("mixing steps", before_mixing)
                else "relax: end, jam check")
    engine_module.Engine.step = phases.step(engine_module.Engine.step)
    return phases


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default="configs/paper.yaml")
    parser.add_argument("--out", default="runs/bench_pack")
    args = parser.parse_args()
    config = load_config(Path(args.config))
    phases = instrument()
    silence = Silence()
    (Path(args.out) / pack.PHASE_FILE).unlink(missing_ok=True)
    start = time.perf_counter()
    path = pack.run(config, Path(args.out), silence)
    total = time.perf_counter() - start
    print(f"{'phase':<28} {'steps':>7} {'sweeps':>8} {'sweeps/step':>11} {'s':>7} {'ms/step':>8}")
    for name in phases.seconds:
        steps, sweeps, seconds = phases.steps[name], phases.sweeps[name], phases.seconds[name]
        per_step = f"{1e3 * seconds / steps:8.2f}" if steps else f"{'':8}"
        print(f"{name:<28} {steps:>7} {sweeps:>8} {sweeps / max(steps, 1):>11.1f} "
              f"{seconds:>7.1f} {per_step}")
    print(f"{'total':<28} {sum(phases.steps.values()):>7} {sum(phases.sweeps.values()):>8} "
          f"{'':>11} {total:>7.1f}")
    attrs = read_pack(path).attrs
    print(f"longest silence of the progress line: {silence.longest:.1f} s ({silence.where})")
    print(" ".join(f"{key}={attrs[key]}" for key in
                   ("solid_fraction", "aspect_ratio", "deposit_steps", "compaction_steps",
                    "mixing_cycles", "mixing_cycles_triggered", "box_adjustments",
                    "final_overlap", "n_clipped", "n_dropped")))


if __name__ == "__main__":
    main()
