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

from pathlib import Path

import numpy as np

from granfrac.config import Config
from granfrac.io.pack import write_pack
from granfrac.progress import Progress
from granfrac.rng import stage_rng
from granfrac.state import Bodies, Walls
from granfrac.stages.compaction import compact, final_box
from granfrac.stages.deposit import deposit_discs
from granfrac.stages.sources import file_packing, lattice_packing, voronoi_packing
from granfrac.stages.sample import (discs_to_polygons, grain_areas, grain_shapes,
                                    rescale_to_units,
                                    smooth_at_walls, solid_fraction)

# The smoothed solid fraction is brought this close to the target by shrinking the box.
PHI_TOLERANCE = 1e-3
ASPECT_TOLERANCE = 5e-3
MAX_ADJUSTMENTS = 3


def compact_and_smooth(bodies: Bodies, walls: Walls, config: Config, progress: Progress):
    """Phases 3–6. Smoothing cuts some grain area away with the strips at the walls (deeper
    where a wall would be too sparsely covered), so after a first compaction to the target's
    box the box is resized (its width to the target's φ, its height to the aspect ratio plus
    the cuts) until the smoothed sample is within PHI_TOLERANCE of the target φ and
    ASPECT_TOLERANCE of the aspect ratio, at most MAX_ADJUSTMENTS times. Returns (bodies,
    walls, compaction stats, smoothing stats)."""
    rng = stage_rng(config.seed, "pack", "mixing")
    target = config.compaction.target_solid_fraction
    width, height = final_box(float(np.pi * np.sum(bodies.radius_eq**2)), config)
    summed = ("compaction_steps", "mixing_cycles", "mixing_cycles_triggered")
    largest = ("compaction_max_overlap", "mixing_largest_energy_loss")
    totals = dict.fromkeys(summed + largest, 0)
    for adjustment in range(MAX_ADJUSTMENTS + 1):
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
    compaction.update(totals, box_adjustments=adjustment)
    return smoothed, smoothed_walls, compaction, smoothing


def generated_packing(config: Config, progress: Progress) -> tuple[Bodies, Walls, dict]:
    """Phases 1–6 of the module docstring: (bodies, walls, stats) before the rescaling."""
    seed = config.seed
    radius = 0.5 * stage_rng(seed, "pack", "diameters").uniform(
        1.0 - config.particles.size_ratio, 1.0 + config.particles.size_ratio, config.particles.n)
    shapes, angle = grain_shapes(radius, config.particles,
                                 stage_rng(seed, "pack", "orientation"))
    area = grain_areas(radius, shapes, config.particles).sum()
    discs, walls, deposit_steps = deposit_discs(radius, area, config, progress)
    bodies = discs_to_polygons(discs, shapes, angle, config.particles)
    bodies, walls, compaction, smoothing = compact_and_smooth(bodies, walls, config, progress)
    return bodies, walls, dict(deposit_steps=deposit_steps, **compaction, **smoothing)


def run(config: Config, run_dir: Path, progress: Progress) -> Path:
    """Build the packing of ``config`` and write ``run_dir/pack.h5``; return its path.

    ``packing.source`` chooses the builder: the pipeline of the module docstring (the Voronoi
    tessellation of stages.sources for ``particles.shape: voronoi``), a file or a lattice
    (stages.sources); every packing is then rescaled to unit mean diameter and mass.
    """
    run_dir = Path(run_dir)
    source = config.packing.source
    if source == "file":
        bodies, walls, stats = file_packing(config)
    elif source == "lattice":
        bodies, walls, stats = lattice_packing(config)
    elif config.particles.shape == "voronoi":
        bodies, walls, stats = voronoi_packing(config)
    else:
        bodies, walls, stats = generated_packing(config, progress)
    bodies, walls = rescale_to_units(bodies, walls)
    phi, aspect = solid_fraction(bodies, walls)
    attrs = dict(solid_fraction=phi, aspect_ratio=aspect, n_particles=bodies.n,
                 packing_source=source,
                 shape="file" if source == "file" else config.particles.shape, **stats)
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / "pack.h5"
    write_pack(path, bodies, walls, config.to_yaml(), config.seed, attrs)
    return path
