"""Pack phase 1: discs placed on a loose lattice, then settled under gravity in a box.

The geometric deposit lays the discs, in random order of size, in rows across a box sized for
the compaction that follows, with gaps that give ``deposit.initial_solid_fraction``: the fall
under gravity is then short, impacts are slow and the heap settles in few steps. The NSCD
engine then lets them fall (gravity ``deposit.gravity``, inelastic, with the contact friction)
until they are at rest or the heap no longer densifies, or until the heap is as dense as the
compaction target (a loose target needs no more), or for ``deposit.max_steps``.
"""

from __future__ import annotations

import numpy as np

from granfrac.config import Config, Solver
from granfrac.geometry.polygon import bodies_from_discs
from granfrac.nscd.engine import Engine, step_parameters
from granfrac.progress import Progress
from granfrac.rng import stage_rng
from granfrac.stages import interrupt
from granfrac.stages.guards import check_step
from granfrac.state import WALL_TOP, Bodies, Walls, box_walls

# The heap is taken to be at rest when its kinetic energy per grain falls below this fraction
# of m g d (the energy of a grain lifted by one diameter).
REST_ENERGY = 1e-6
# ... or when its solid fraction has grown by less than SETTLE_GAIN (relative) over the last
# SETTLE_WINDOW steps (a loosely solved heap keeps some jitter and never quite rests).
SETTLE_WINDOW = 200
SETTLE_GAIN = 1e-3
# Expected solid fraction of a settled disc heap, used to size the box so that compaction
# shrinks it about equally in both directions.
SETTLED_DISC_FRACTION = 0.8
# Share of an existing overlap removed per step while packing (see nscd.contacts): the paper's
# packings are overlap-free, while the θ-method keeps impact overlaps of h (1 - θ) |u_n|.
PACK_OVERLAP_RELAXATION = 0.1
# The pack's tolerances (DEPOSIT_TOL, compaction's) are of the impulse stop test, whatever the
# config's solver.criterion (a load key): the same config packs the same grains either way.
PACK_CRITERION = "impulse"
# The pack's phases refresh all contacts at once (Engine.local_refresh off): all their grains
# move (refreshing pairs one by one saved 2% of the demo's pack when its narrow phase ran at
# every step, not worth a new packing of every config: a trajectory's bits decide it).
PACK_LOCAL_REFRESH = False
# The pack sweeps its distant contacts too (Engine.leave_out_distant off): its grains fall and
# are shaken faster than the check of contact.distant allows (the tiny config's pack solved
# 5632 steps twice with it), and their packings would all change.
PACK_LEAVE_OUT_DISTANT = False
# The pack's local sweeps (nscd.solver) are those of the default solver.local_level, whatever
# the config's (a load key): the same config packs the same grains either way. The mixing's
# elastic shocks are local events, whose sweeps cost half as much with them (docs/performance.md).
PACK_LOCAL_LEVEL = Solver.model_fields["local_level"].default
# The deposit only has to give a random dense heap, not accurate contact forces: its contacts
# are solved to this tolerance at most, in this many sweeps at most (a falling heap of 5000
# discs otherwise takes the full solver.max_iter every step).
DEPOSIT_TOL = 1e-2
DEPOSIT_MAX_ITER = 50


def deposit_width(radius: np.ndarray, grain_area: float, config: Config) -> float:
    """Box width: the final width, widened so that compaction works in both directions;
    ``grain_area`` is the total area of the grains that will replace the discs."""
    final_area = grain_area / config.compaction.target_solid_fraction
    final_width = np.sqrt(final_area / config.box.aspect_ratio)
    heap_fraction = SETTLED_DISC_FRACTION * (grain_area / (np.pi * np.sum(radius**2)))
    widen = np.sqrt(max(config.compaction.target_solid_fraction / heap_fraction, 1.0))
    return float(final_width * max(widen, 1.02))


def rows(radius: np.ndarray, width: float, gap: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Discs laid left to right in rows across the box, ``gap`` apart, each row resting ``gap``
    above the tallest disc of the row below. Returns (centres (N, 2) at mid-row, the vertical
    room (N,) each disc has in its row, height of the stack)."""
    centres = np.empty((radius.size, 2))
    room = np.empty(radius.size)
    x, y, row_start, row_top = gap, 0.0, 0, 0.0
    for k, r in enumerate(radius):
        if x + 2.0 * r + gap > width and k > row_start:
            y, x, row_start = row_top, gap, k
        centres[k, 0] = x + r
        x += 2.0 * r + gap
        tallest = 2.0 * radius[row_start:k + 1].max()
        row_top = y + tallest + gap
        centres[row_start:k + 1, 1] = y + gap + 0.5 * tallest
        room[row_start:k + 1] = 0.5 * tallest - radius[row_start:k + 1]
    return centres, room, row_top


def lattice(radius: np.ndarray, width: float, initial_fraction: float,
            rng: np.random.Generator) -> tuple[np.ndarray, float, float]:
    """A geometric deposit: the discs, in random order, laid in rows (``rows``) with the gap that
    gives ``initial_fraction`` (or the densest rows when that fraction is out of reach), each
    disc then moved up or down at random within its row so that the rows interlock as they
    settle. Returns (centres (N, 2), box width, box height)."""
    area = np.sum(np.pi * radius**2)
    lo, hi = 1e-3, 2.0 * radius.max()
    for _ in range(50):  # bisection on the gap: the fraction falls as the gap grows
        gap = 0.5 * (lo + hi)
        height = rows(radius, width, gap)[2]
        lo, hi = (gap, hi) if area / (width * height) > initial_fraction else (lo, gap)
    centres, room, height = rows(radius, width, hi)
    centres[:, 1] += rng.uniform(-1.0, 1.0, radius.size) * room
    return centres, width, height


def deposit_discs(radius: np.ndarray, grain_area: float, config: Config,
                  progress: Progress) -> tuple[Bodies, Walls, int]:
    """Settle the discs under gravity; return (discs at rest, walls, steps taken).

    ``grain_area`` is the total area of the grains that will replace the discs (the heap's φ is
    theirs). The top wall is lowered onto the heap at the end.
    """
    rng = stage_rng(config.seed, "pack", "deposit")
    centres, width, height = lattice(radius, deposit_width(radius, grain_area, config),
                                     config.deposit.initial_solid_fraction, rng)
    discs = bodies_from_discs(radius, centres, config.particles.density)
    walls = box_walls(0.0, width, 0.0, height + 1.0)
    g = config.deposit.gravity
    params = step_parameters(config, gravity=(0.0, -g), overlap_relaxation=PACK_OVERLAP_RELAXATION,
                             criterion=PACK_CRITERION, tol=max(config.solver.tol, DEPOSIT_TOL),
                             max_iter=min(config.solver.max_iter, DEPOSIT_MAX_ITER),
                             local_refresh=PACK_LOCAL_REFRESH, local_level=PACK_LOCAL_LEVEL,
                             leave_out_distant=PACK_LEAVE_OUT_DISTANT)
    engine = Engine(discs, walls, params)
    target = config.compaction.target_solid_fraction
    rest = REST_ENERGY * g * radius.size * float(np.mean(discs.mass))
    max_steps = config.deposit.max_steps
    settled_phi = 0.0
    for step in range(1, max_steps + 1):
        interrupt.check("deposit", engine.step_count)
        stats = engine.step()
        energy = check_step(engine, stats, config.guards, "deposit")
        top = float(np.max(engine.q[: engine.n_bodies, 1] + radius))
        phi = grain_area / (width * top)
        if phi >= target or (step > 10 and energy < rest):
            break
        # Every step (the reporter throttles the lines): 200 steps of a falling heap of 5000
        # discs can take longer than the line's interval.
        progress("deposit", step, max_steps, phi=phi, energy=energy)
        if step % SETTLE_WINDOW == 0:
            if phi - settled_phi < SETTLE_GAIN * phi:
                break
            settled_phi = phi
    bodies = engine.bodies()
    bodies.velocity[:] = 0.0
    bodies.omega[:] = 0.0
    walls = engine.walls()
    walls.point[WALL_TOP, 1] = top
    return bodies, walls, step
