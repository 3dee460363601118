"""The pack stage (DESIGN §4, the paper's §3.1): from discs under gravity to a smoothed,
rescaled sample of polygons at the target solid fraction, written to ``pack.h5``.

Phases, in order: (1) discs of diameters uniform in [1-a, 1+a] d placed on a loose lattice and
settled under gravity in a box of four walls; (2) each disc replaced by the grain inscribed in
it: a regular polygon, or an irregular convex polygon (geometry.shapes); (3) compaction without gravity by the four walls, speeds set so that the box
reaches the target aspect ratio when it reaches the target solid fraction, with (4) frictionless
elastic mixing cycles; (5) stop at the target and zero every velocity; (6) clip the grains at
the top and bottom walls into flat faces; (7) rescale to unit mean diameter and mass.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from granfrac.config import STAGE_KEYS, Config, config_from_yaml_text
from granfrac.errors import GranfracError, Interrupted
from granfrac.io.pack import PHASE_STAGE, PackFile, read_pack, write_pack
from granfrac.progress import Progress
from granfrac.rng import stage_rng
from granfrac.state import Bodies, Walls
from granfrac.stages.compaction import compact, final_box
from granfrac.stages.deposit import deposit_discs
from granfrac.stages.interrupt import Stopped, stop_requests
from granfrac.stages.sample import (discs_to_polygons, grain_areas, grain_shapes,
                                    rescale_to_units, smooth_at_walls, solid_fraction)
from granfrac.stages.sources import file_packing, lattice_packing, voronoi_packing

# The smoothed solid fraction is brought this close to the target by shrinking the box.
PHI_TOLERANCE = 1e-3
ASPECT_TOLERANCE = 5e-3
MAX_ADJUSTMENTS = 3


@dataclass
class Rounds:
    """Where ``compact_and_smooth`` stands between two compaction rounds: all that the next
    round depends on (the grains at rest, the walls, the next box, the totals so far and the
    mixing generator's state), so that a pack stage stopped later can start again from here."""

    bodies: Bodies
    walls: Walls
    width: float
    height: float
    totals: dict
    rng_state: dict
    done: int  # rounds done


def compact_and_smooth(bodies: Bodies, walls: Walls, config: Config, progress: Progress,
                       start: Rounds | None = None,
                       on_round: Callable[[Rounds], None] = lambda rounds: None):
    """Phases 3–6. Smoothing cuts some grain area away with the strips at the walls (deeper
    where a wall would be too sparsely covered), so after a first compaction to the target's
    box the box is resized (its width to the target's φ, its height to the aspect ratio plus
    the cuts) until the smoothed sample is within PHI_TOLERANCE of the target φ and
    ASPECT_TOLERANCE of the aspect ratio, at most MAX_ADJUSTMENTS times. Before each resized
    round ``on_round`` gets the state; ``start``, such a state, continues from it (``bodies``
    and ``walls`` are then its). Returns (bodies, walls, compaction stats, smoothing stats)."""
    rng = stage_rng(config.seed, "pack", "mixing")
    target = config.compaction.target_solid_fraction
    summed = ("compaction_steps", "mixing_cycles", "mixing_cycles_triggered")
    largest = ("compaction_max_overlap", "mixing_largest_energy_loss")
    if start is None:
        width, height = final_box(float(np.pi * np.sum(bodies.radius_eq**2)), config)
        totals = dict.fromkeys(summed + largest, 0)
        first = 0
    else:
        bodies, walls, width, height = start.bodies, start.walls, start.width, start.height
        totals, first = dict(start.totals), start.done
        rng.bit_generator.state = start.rng_state
    for adjustment in range(first, MAX_ADJUSTMENTS + 1):
        bodies, walls, compaction = compact(bodies, walls, config, width, height, rng, progress)
        for key in summed:
            totals[key] += compaction[key]
        for key in largest:
            totals[key] = max(totals[key], compaction[key])
        smoothed, smoothed_walls, smoothing = smooth_at_walls(bodies, walls, config.smoothing)
        phi, aspect = solid_fraction(smoothed, smoothed_walls)
        if (abs(phi - target) <= PHI_TOLERANCE
                and abs(aspect - config.box.aspect_ratio) <= ASPECT_TOLERANCE * aspect):
            break
        # The next box: the smoothed area scaled to the target, and the cuts' depths on top.
        cut = smoothing["smoothing_depth_bottom"] + smoothing["smoothing_depth_top"]
        width = width * np.sqrt(phi * aspect / (target * config.box.aspect_ratio))
        height = config.box.aspect_ratio * width + cut
        if adjustment < MAX_ADJUSTMENTS:
            on_round(Rounds(bodies, walls, float(width), float(height), dict(totals),
                            rng.bit_generator.state, adjustment + 1))
    compaction.update(totals, box_adjustments=adjustment)
    return smoothed, smoothed_walls, compaction, smoothing


def run(config: Config, run_dir: Path, progress: Progress) -> Path:
    """Build the packing of ``config`` and write ``run_dir/pack.h5``; return its path.

    ``packing.source`` chooses the builder: the pipeline of the module docstring (the Voronoi
    tessellation of stages.sources for ``particles.shape: voronoi``), a file or a lattice
    (stages.sources); every packing is then rescaled to unit mean diameter and mass.

    The pipeline keeps the sample at the end of the deposit and of each compaction round but
    the last in ``run_dir/pack_phase.h5`` (PHASE_FILE) until pack.h5 is written. On SIGINT or
    SIGTERM the deposit or compaction ends its step and ``Interrupted`` is raised; run again
    with the same pack keys, the stage starts from the end of the last phase kept and gives the
    same pack.h5 bit for bit (stages.interrupt).
    """
    run_dir = Path(run_dir)
    with stop_requests() as stop:
        try:
            return _pack(config, run_dir, progress)
        except Stopped as stopped:
            kept = _saved_phase(run_dir, config)
            after = ("the start" if kept is None else
                     f"the end of its {_phase_name(kept.attrs)} (kept in {run_dir / PHASE_FILE})")
            raise Interrupted(f"interrupted at step {stopped.step} of the {stopped.phase}; "
                              f"{run_dir / 'pack.h5'} is not written: run the same `granfrac "
                              f"pack` again, it starts from {after}", stop.signum) from None


PHASE_FILE = "pack_phase.h5"


def _pack(config: Config, run_dir: Path, progress: Progress) -> Path:
    run_dir.mkdir(parents=True, exist_ok=True)
    source = config.packing.source
    if source == "file":
        bodies, walls, stats = file_packing(config)
    elif source == "lattice":
        bodies, walls, stats = lattice_packing(config)
    elif config.particles.shape == "voronoi":
        bodies, walls, stats = voronoi_packing(config)
    else:
        bodies, walls, stats = generated_packing(config, run_dir, progress)
    bodies, walls = rescale_to_units(bodies, walls)
    phi, aspect = solid_fraction(bodies, walls)
    attrs = dict(solid_fraction=phi, aspect_ratio=aspect, n_particles=bodies.n,
                 packing_source=source,
                 shape="file" if source == "file" else config.particles.shape, **stats)
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / "pack.h5"
    write_pack(path, bodies, walls, config.to_yaml(), config.seed, attrs)
    (run_dir / PHASE_FILE).unlink(missing_ok=True)
    return path


def generated_packing(config: Config, run_dir: Path,
                      progress: Progress) -> tuple[Bodies, Walls, dict]:
    """Phases 1–6 of the module docstring: (bodies, walls, stats) before the rescaling; the
    end of the deposit and of each compaction round kept in ``run_dir/PHASE_FILE``, and taken
    from there when it holds them."""
    seed = config.seed
    radius = 0.5 * stage_rng(seed, "pack", "diameters").uniform(
        1.0 - config.particles.size_ratio, 1.0 + config.particles.size_ratio, config.particles.n)
    shapes, angle = grain_shapes(radius, config.particles,
                                 stage_rng(seed, "pack", "orientation"))
    kept = _saved_phase(run_dir, config)
    if kept is None:
        area = grain_areas(radius, shapes, config.particles).sum()
        discs, walls, deposit_steps = deposit_discs(radius, area, config, progress)
        _save_phase(run_dir, config, discs, walls, dict(phase="deposit",
                                                        deposit_steps=deposit_steps))
    else:
        discs, walls, deposit_steps = kept.bodies, kept.walls, kept.attrs["deposit_steps"]

    def save_round(rounds: Rounds) -> None:
        _save_phase(run_dir, config, rounds.bodies, rounds.walls,
                    dict(phase="compaction", deposit_steps=deposit_steps, rounds=rounds.done,
                         width=rounds.width, height=rounds.height,
                         totals=json.dumps(rounds.totals), rng=json.dumps(rounds.rng_state)))

    if kept is None or kept.attrs["phase"] == "deposit":
        bodies = discs_to_polygons(discs, shapes, angle, config.particles)
        start = None
    else:
        a = kept.attrs
        bodies, start = kept.bodies, Rounds(kept.bodies, kept.walls, a["width"], a["height"],
                                            json.loads(a["totals"]), json.loads(a["rng"]),
                                            a["rounds"])
    bodies, walls, compaction, smoothing = compact_and_smooth(bodies, walls, config, progress,
                                                              start, save_round)
    return bodies, walls, dict(deposit_steps=deposit_steps, **compaction, **smoothing)


def _save_phase(run_dir: Path, config: Config, bodies: Bodies, walls: Walls,
                attrs: dict) -> None:
    write_pack(run_dir / PHASE_FILE, bodies, walls, config.to_yaml(), config.seed,
               dict(attrs, solid_fraction=solid_fraction(bodies, walls)[0]), stage=PHASE_STAGE)


def _saved_phase(run_dir: Path, config: Config) -> PackFile | None:
    """The phase file of ``run_dir`` if it was written with the pack keys of ``config``, else
    None (none, a damaged one, or one of other keys: the stage starts from the beginning)."""
    path = run_dir / PHASE_FILE
    if not path.is_file():
        return None
    try:
        kept = read_pack(path, stage=PHASE_STAGE)
        stored = config_from_yaml_text(kept.config_yaml, source=str(path))
    except GranfracError:
        return None
    keys = set(STAGE_KEYS["pack"])
    return kept if stored.model_dump(include=keys) == config.model_dump(include=keys) else None


def _phase_name(attrs: dict) -> str:
    return "deposit" if attrs["phase"] == "deposit" else f"compaction round {attrs['rounds']}"
