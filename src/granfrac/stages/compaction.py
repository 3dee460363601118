"""Pack phases 3–5: compaction by the four walls with mixing cycles, to the target φ.

No gravity. The box shrinks from its deposited size to the final one, W_f = sqrt(A / (φ α)) and
H_f = α W_f (A the grains' area, φ the target, α the aspect ratio), both pairs of walls moving
at constant speeds chosen so that they arrive together: the faster pair at
``compaction.wall_velocity`` each. So φ and the aspect ratio reach their targets at the same
step. Every ``mix_every`` steps the walls stop, the grains get random velocities (normal, of
standard deviation ``mix_velocity``; spins of the same speed at the equivalent radius) and
``mix_steps`` steps are taken with frictionless elastic shocks (e = 1, μ = 0), after which every
velocity is set to zero (the paper's §3.1). At the target every velocity is zeroed.
"""

from __future__ import annotations

import numpy as np

from granfrac.config import Config
from granfrac.errors import SimulationError
from granfrac.nscd.engine import Engine
from granfrac.progress import Progress
from granfrac.stages.deposit import step_parameters
from granfrac.stages.guards import check_step
from granfrac.stages.sample import box_size
from granfrac.state import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP, Bodies, Walls


def wall_speeds(width: float, height: float, final_width: float, final_height: float,
                speed: float) -> tuple[float, float, int]:
    """(horizontal speed, vertical speed, duration) of each wall: both pairs arrive together."""
    closing = max(abs(width - final_width), abs(height - final_height))
    duration = closing / (2.0 * speed)
    if duration == 0.0:
        return 0.0, 0.0, 0.0
    return ((width - final_width) / (2.0 * duration), (height - final_height) / (2.0 * duration),
            duration)


def _move_walls(engine: Engine, vx: float, vy: float) -> None:
    engine.set_wall_velocity(WALL_LEFT, (vx, 0.0))
    engine.set_wall_velocity(WALL_RIGHT, (-vx, 0.0))
    engine.set_wall_velocity(WALL_BOTTOM, (0.0, vy))
    engine.set_wall_velocity(WALL_TOP, (0.0, -vy))


def _mix(engine: Engine, config: Config, rng: np.random.Generator) -> None:
    """One mixing cycle: random velocities, elastic frictionless shocks, then all at rest."""
    c = config.compaction
    nb = engine.n_bodies
    params = engine.params
    saved = (params.restitution, params.mu_pp, params.mu_pw)
    _move_walls(engine, 0.0, 0.0)
    engine.v[:nb, :2] = rng.normal(0.0, c.mix_velocity, (nb, 2))
    engine.v[:nb, 2] = rng.normal(0.0, c.mix_velocity, nb) / engine.radius_eq
    params.restitution, params.mu_pp, params.mu_pw = 1.0, 0.0, 0.0
    for _ in range(c.mix_steps):
        stats = engine.step()
        check_step(engine, stats, config.guards, "mixing")
    params.restitution, params.mu_pp, params.mu_pw = saved
    engine.v[:nb] = 0.0


def compact(bodies: Bodies, walls: Walls, config: Config, rng: np.random.Generator,
            progress: Progress) -> tuple[Bodies, Walls, dict]:
    """Compact to the target solid fraction; return (bodies at rest, walls, stats)."""
    c = config.compaction
    target = c.target_solid_fraction
    grain_area = float(np.pi * np.sum(bodies.radius_eq**2))
    final_width = np.sqrt(grain_area / (target * config.box.aspect_ratio))
    final_height = config.box.aspect_ratio * final_width
    width, height = box_size(walls)
    vx, vy, duration = wall_speeds(width, height, final_width, final_height, c.wall_velocity)
    engine = Engine(bodies, walls, step_parameters(config))
    dt = config.time.dt
    planned = int(np.ceil(duration / dt))
    moving_steps, cycles, phi, largest_overlap = 0, 0, grain_area / (width * height), 0.0
    while phi < target:
        if engine.step_count >= c.max_steps:
            raise SimulationError(
                f"compaction did not reach compaction.target_solid_fraction = {target:g} within "
                f"compaction.max_steps = {c.max_steps}: reached φ = {phi:.4f}",
                step=engine.step_count, cause="max_steps")
        if c.mix_every and moving_steps and moving_steps % c.mix_every == 0:
            _mix(engine, config, rng)
            cycles += 1
        remaining = planned - moving_steps
        scale = 1.0 if remaining >= 1 else 0.0
        _move_walls(engine, vx * scale, vy * scale)
        stats = engine.step()
        check_step(engine, stats, config.guards, "compaction")
        largest_overlap = max(largest_overlap, -stats.min_gap)
        moving_steps += 1
        walls_now = engine.walls()
        width, height = box_size(walls_now)
        phi = grain_area / (width * height)
        if moving_steps % 200 == 0:
            progress("compaction", phi, target, phi=phi, steps=engine.step_count,
                     iters=stats.iterations, overlap=max(-stats.min_gap, 0.0))
        if remaining < 1 and phi < target:
            raise SimulationError(
                f"compaction stopped short of compaction.target_solid_fraction = {target:g}: "
                f"the walls reached their final positions at φ = {phi:.4f}",
                step=engine.step_count, cause="target")
    progress("compaction", phi, target, phi=phi, steps=engine.step_count)
    bodies = engine.bodies()
    bodies.velocity[:] = 0.0
    bodies.omega[:] = 0.0
    walls = engine.walls()
    walls.velocity[:] = 0.0
    stats = dict(compaction_steps=engine.step_count, mixing_cycles=cycles,
                 compaction_max_overlap=largest_overlap)
    return bodies, walls, stats
