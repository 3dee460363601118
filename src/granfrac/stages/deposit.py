"""Pack phase 1: discs placed on a loose lattice, then settled under gravity in a box.

The lattice (a geometric deposit) puts the discs, in random order of size, on a square grid of
spacing s = max(1.02 × largest diameter, sqrt(mean disc area / initial_solid_fraction)) with a
random jitter that keeps them apart, in a box sized for the compaction that follows. The NSCD
engine then lets them fall (gravity ``deposit.gravity``, inelastic, with the contact friction)
until they are at rest, or until the heap is as dense as the compaction target (a loose target
needs no more), or for ``deposit.max_steps``.
"""

from __future__ import annotations

import numpy as np

from granfrac.config import Config
from granfrac.geometry.polygon import bodies_from_discs
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.progress import Progress
from granfrac.rng import stage_rng
from granfrac.stages.guards import check_step
from granfrac.stages.sample import inscribed_area
from granfrac.state import WALL_TOP, Bodies, Walls, box_walls

# The heap is taken to be at rest when its kinetic energy per grain falls below this fraction
# of m g d (the energy of a grain lifted by one diameter).
REST_ENERGY = 1e-6
# Expected solid fraction of a settled disc heap, used to size the box so that compaction
# shrinks it about equally in both directions.
SETTLED_DISC_FRACTION = 0.8
# Share of an existing overlap removed per step while packing (see nscd.contacts): the paper's
# packings are overlap-free, while the θ-method keeps impact overlaps of h (1 - θ) |u_n|.
PACK_OVERLAP_RELAXATION = 0.1


def step_parameters(config: Config, **changes) -> StepParameters:
    """The engine parameters of a config (time step, solver, contact), with changes."""
    base = dict(overlap_relaxation=PACK_OVERLAP_RELAXATION, dt=config.time.dt, theta=config.solver.theta, tol=config.solver.tol,
                max_iter=config.solver.max_iter, alert=config.contact.alert,
                margin=config.contact.margin, mu_pp=config.contact.mu_pp,
                mu_pw=config.contact.mu_pw)
    base.update(changes)
    return StepParameters(**base)


def deposit_width(radius: np.ndarray, config: Config) -> float:
    """Box width: the final width, widened so that compaction works in both directions."""
    final_area = inscribed_area(radius, config.particles).sum() / (
        config.compaction.target_solid_fraction)
    final_width = np.sqrt(final_area / config.box.aspect_ratio)
    heap_fraction = SETTLED_DISC_FRACTION * (inscribed_area(radius, config.particles).sum()
                                             / (np.pi * np.sum(radius**2)))
    widen = np.sqrt(max(config.compaction.target_solid_fraction / heap_fraction, 1.0))
    return float(final_width * max(widen, 1.02))


def lattice(radius: np.ndarray, width: float, initial_fraction: float,
            rng: np.random.Generator) -> tuple[np.ndarray, float, float]:
    """Disc centres on a jittered square lattice: (centres (N, 2), box width, box height)."""
    spacing = max(1.02 * 2.0 * radius.max(), np.sqrt(np.mean(np.pi * radius**2) / initial_fraction))
    n_cols = max(int(width // spacing), 1)
    n_rows = -(-radius.size // n_cols)
    k = np.arange(radius.size)
    room = 0.5 * spacing - radius
    jitter = rng.uniform(-1.0, 1.0, (radius.size, 2)) * room[:, None]
    centres = np.column_stack([(k % n_cols + 0.5) * spacing, (k // n_cols + 0.5) * spacing])
    return centres + jitter, n_cols * spacing, n_rows * spacing


def deposit_discs(radius: np.ndarray, config: Config,
                  progress: Progress) -> tuple[Bodies, Walls, int]:
    """Settle the discs under gravity; return (discs at rest, walls, steps taken).

    The top wall is lowered onto the heap at the end.
    """
    rng = stage_rng(config.seed, "pack", "deposit")
    centres, width, height = lattice(radius, deposit_width(radius, config),
                                     config.deposit.initial_solid_fraction, rng)
    discs = bodies_from_discs(radius, centres, config.particles.density)
    walls = box_walls(0.0, width, 0.0, height + 1.0)
    g = config.deposit.gravity
    engine = Engine(discs, walls, step_parameters(config, gravity=(0.0, -g)))
    grain_area = inscribed_area(radius, config.particles).sum()
    target = config.compaction.target_solid_fraction
    rest = REST_ENERGY * g * radius.size * float(np.mean(discs.mass))
    max_steps = config.deposit.max_steps
    for step in range(1, max_steps + 1):
        stats = engine.step()
        energy = check_step(engine, stats, config.guards, "deposit")
        top = float(np.max(engine.q[: engine.n_bodies, 1] + radius))
        phi = grain_area / (width * top)
        if step % 200 == 0 or step == max_steps:
            progress("deposit", step, max_steps, phi=phi, energy=energy)
        if phi >= target or (step > 10 and energy < rest):
            break
    bodies = engine.bodies()
    bodies.velocity[:] = 0.0
    bodies.omega[:] = 0.0
    walls = engine.walls()
    walls.point[WALL_TOP, 1] = top
    return bodies, walls, step
