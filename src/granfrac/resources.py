"""Resources before work: the memory and the time per step that a scene needs, from measured
per-grain costs, and the refusal of a scene larger than the machine.

Peak memory of a stage = its base (the interpreter, numpy, Numba and the compiled kernels,
h5py) + a cost per grain (the engine's arrays:
bodies, the Verlet pairs and their contact slots, the bonds and their solver buffers; the
stage's own copies) + for load the snapshots it holds until the end (one every
``loading.snapshot_every`` steps, each its positions, bond states and contacts). Time per
step = a cost per grain and step. The constants below were measured with ``bench/memory.py``
on the project's machine (docs/performance.md, "Memory, the estimate, and the cost of a
checkpoint"): peak resident memory of ``granfrac pack`` and ``granfrac load`` subprocesses on
one thread at several sizes, fitted by a line.

Nothing here imports Numba or h5py at module level: a dry run answers at once.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from granfrac.config import Config
from granfrac.errors import ConfigError

MB = 1024.0**2

# bench/memory.py, one thread: load's peak RSS was 204 MB at 400 grains, 232 MB at 6400 and
# 525 MB at 78 400 (4.3 kB per grain, 0.3 kB of it the two snapshots held); pack's 190 MB at
# 400, 229 MB at 25 600 and 336 MB at 102 400 (1.5 kB per grain).
LOAD_BASE = 202 * MB
LOAD_PER_GRAIN = 4.0e3
PACK_BASE = 189 * MB
PACK_PER_GRAIN = 1.5e3
# A first run after installing compiles the kernels (Numba, cache=True): its start peaks at
# about 800 MB whatever the size (793 MB measured at 100 grains), once.
COMPILE_PEAK = 800 * MB
# One snapshot: centre, angle (24 B), ~6 bond states (6 B) and ~3.3 contacts (40 B each) per
# grain, as io.load.Snapshot holds them.
SNAPSHOT_PER_GRAIN = 24 + 6 + 3.3 * 40
# Wall time per grain and step on one thread (µs): load, its mean over a test (the start of the
# test costs about three times as much, the linear branch less); pack, over deposit and
# compaction.
LOAD_US_PER_GRAIN_STEP = 5.0
PACK_US_PER_GRAIN_STEP = 5.0
# Steps of the pack stage at 5000 grains (the paper's config: deposit 2600, compaction 13 099
# with its mixing cycles); both grow as the box side, sqrt(N).
PACK_STEPS_5000 = 2600 + 13099


@dataclass(frozen=True)
class Estimate:
    """What one stage of a scene needs. ``memory``: the peak without the snapshots that load
    gathers as it goes; ``memory_max``: with all of them to ``loading.max_strain`` (an upper
    bound: a test stops at its stress drop, usually well before). ``steps``: an upper bound
    for load (to ``loading.max_strain``), an order of magnitude for pack."""

    stage: str
    n_grains: int
    memory: float  # bytes
    memory_max: float  # bytes
    ms_per_step: float  # one thread, mean over the stage
    steps: int

    def line(self, machine: float) -> str:
        bound = "at most" if self.stage == "load" else "about"
        hours = self.steps * self.ms_per_step / 3.6e6
        upto = (f", up to {_size(self.memory_max)} with its snapshots by max_strain"
                if self.memory_max > self.memory else "")
        return (f"{self.stage}: {self.n_grains} grains, peak memory about "
                f"{_size(self.memory)}{upto} (machine {_size(machine)}; "
                f"{_size(COMPILE_PEAK)} while a first run compiles), about "
                f"{self.ms_per_step:.3g} ms per step on one thread, {bound} {self.steps} steps "
                f"({bound} {_hours(hours)})")


def sample_height(config: Config, n_grains: int) -> float:
    """Height of the packed sample (in d): grains of unit mean equivalent diameter, whose
    diameters are uniform in [1-a, 1+a] (so E[d²] = 1 + a²/3), at the target solid fraction
    φ and aspect ratio α: H = α sqrt(A / (φ α)), A = N π (1 + a²/3) / 4."""
    area = n_grains * math.pi * (1.0 + config.particles.size_ratio**2 / 3.0) / 4.0
    aspect = config.box.aspect_ratio
    return aspect * math.sqrt(area / (config.compaction.target_solid_fraction * aspect))


def estimate_pack(config: Config) -> Estimate:
    n = config.particles.n
    steps = int(PACK_STEPS_5000 * math.sqrt(n / 5000.0))
    memory = PACK_BASE + PACK_PER_GRAIN * n
    return Estimate("pack", n, memory, memory, PACK_US_PER_GRAIN_STEP * n * 1e-3, steps)


def estimate_load(config: Config, n_grains: int, height: float) -> Estimate:
    """The load of ``n_grains`` in a sample of ``height``: steps to ``loading.max_strain``
    (the load stage's bound), and the snapshots held until then."""
    loading = config.loading
    steps = math.ceil(loading.max_strain * height / (loading.velocity * config.time.dt))
    snapshots = steps // loading.snapshot_every + 2  # and the peak's and the last
    memory = LOAD_BASE + n_grains * LOAD_PER_GRAIN
    return Estimate("load", n_grains, memory, memory + n_grains * SNAPSHOT_PER_GRAIN * snapshots,
                    LOAD_US_PER_GRAIN_STEP * n_grains * 1e-3, steps)


def estimate_config(config: Config, stages: Sequence[str] = ("pack", "load")) -> list[Estimate]:
    """The estimates of the stages of a run of ``config`` not yet packed."""
    n = config.particles.n
    found = {"pack": lambda: estimate_pack(config),
             "load": lambda: estimate_load(config, n, sample_height(config, n))}
    return [found[stage]() for stage in stages]


def estimate_run_dir(run_dir: Path, overrides: Sequence[str] = ()) -> list[Estimate]:
    """The load estimate of a packed run: its grains and height from pack.h5, its config from
    bonds.h5 (pack.h5 before bonding) with the load's ``--set`` overrides."""
    from granfrac.config import apply_overrides
    from granfrac.io.pack import read_pack
    from granfrac.stages.branch import stored_config
    from granfrac.stages.sample import box_size

    bonds = run_dir / "bonds.h5"
    config = (stored_config(bonds, "bond") if bonds.exists()
              else stored_config(run_dir / "pack.h5", "pack"))
    packed = read_pack(run_dir / "pack.h5")
    config = apply_overrides(config, overrides, "load")
    return [estimate_load(config, packed.bodies.n, box_size(packed.walls)[1])]


def machine_memory() -> float:
    """Physical memory of the machine, in bytes."""
    return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def check(estimates: Sequence[Estimate], machine: float | None = None) -> None:
    """ConfigError (exit 2) with the numbers if a stage needs more memory than the machine
    has from its start (``memory``; the snapshots gathered later are an upper bound that the
    estimate's line shows)."""
    machine = machine_memory() if machine is None else machine
    for estimate in estimates:
        if estimate.memory > machine:
            base, per_grain = _AFFINE[estimate.stage]
            raise ConfigError(
                f"particles.n = {estimate.n_grains}: the {estimate.stage} stage needs about "
                f"{_size(estimate.memory)} of memory ({_size(base)} + {_size(per_grain)} per "
                f"grain), more than this machine's {_size(machine)}; at most about "
                f"{int((machine - base) / per_grain)} grains fit")


# Memory = base + per grain × N of each stage (load: without its snapshots).
_AFFINE = {"pack": (PACK_BASE, PACK_PER_GRAIN), "load": (LOAD_BASE, LOAD_PER_GRAIN)}


# Runs argv[2:] and writes its exit code and peak RSS (kB) to the file argv[1]. Measured from
# this small process rather than the caller: Linux counts in a child's maximum RSS the memory of
# the process it was forked from (a large test runner, say), kept across exec.
_MEASURE = """
import os, subprocess, sys
child = subprocess.Popen(sys.argv[2:])
_, status, usage = os.wait4(child.pid, 0)
with open(sys.argv[1], "w") as out:
    out.write(f"{os.waitstatus_to_exitcode(status)} {usage.ru_maxrss}")
"""


def peak_memory(argv: Sequence[str], env: dict | None = None,
                log: Path | None = None) -> tuple[int, float]:
    """Run ``argv`` as a child process; return (its exit code, its peak resident memory in
    bytes, the kernel's rusage of that child). Its output goes to ``log`` (or nowhere)."""
    with tempfile.TemporaryDirectory() as folder, open(log or os.devnull, "w") as out:
        result = Path(folder) / "rusage"
        subprocess.run([sys.executable, "-c", _MEASURE, str(result), *argv], stdout=out,
                       stderr=subprocess.STDOUT, env=env, check=True)
        code, kilobytes = result.read_text().split()
    return int(code), float(kilobytes) * 1024.0  # kB on Linux


def _size(n_bytes: float) -> str:
    for unit, scale in (("TB", 1024.0**4), ("GB", 1024.0**3), ("MB", MB)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes / 1024.0:.3g} kB"


def _hours(hours: float) -> str:
    if hours < 1 / 60:
        return f"{hours * 3600:.2g} s"
    return f"{hours * 60:.3g} min" if hours < 1 else f"{hours:.3g} h"
