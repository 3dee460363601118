"""Pack phases 3–5: compaction by the four walls with mixing cycles, to the target φ.

No gravity. The box shrinks from its deposited size to the final one, W_f = sqrt(A / (φ α)) and
H_f = α W_f (A the grains' area, φ the target, α the aspect ratio), both pairs of walls moving
at constant speeds chosen so that they arrive together: the faster pair at
``compaction.wall_velocity`` each. So φ and the aspect ratio reach their targets at the same
step. With ``compaction.rotation: locked`` the grains translate but do not turn, so that the
polygons keep the one orientation they were given; they then jam near φ ≈ 0.75 (a regular
pentagon has no parallel faces, so translated copies never lie face to face), so the default
lets them turn, which the paper's φ = 0.84 needs (docs/model.md). Every ``mix_every`` steps,
or sooner once φ has risen by ``mix_dphi`` since the last cycle, the walls stop, the grains
get random velocities (normal, of standard deviation ``mix_velocity``) and ``mix_steps``
steps are taken with frictionless elastic shocks (e = 1, μ = 0), after which every velocity
is set to zero (the paper's §3.1). At the target the walls stop, a last mixing cycle runs,
and a short relaxation removes what overlap the shocks left.

A cadence in φ is the same for every sample size: in steps alone, the walls of a 150-grain
box travelled 45% of its width between two cycles (7% at 5000 grains) and jammed its wall
layers at φ ≈ 0.82. Two rules keep the mixing a mixing (docs/fidelity.md):

- the walls outrun the grains of a small box, whose wall layers jam between two cycles: when
  the overlap exceeds MIX_TRIGGER_OVERLAP a cycle starts at once, out of its cadence; if the
  walls still cannot be followed (the overlap cannot be relaxed away with the walls stopped),
  the sample is jammed and compaction stops with the φ reached;
- each cycle starts from an overlap-free packing at rest (relaxed, quenched) and its kinetic
  energy is held at the energy given to the grains, rescaling the velocities after each step
  (an isokinetic gas: the paper's "kinetic energy is not dissipated"). Left to itself, the
  time-stepped gas does not keep it near the target: a contact shut within a step by its
  neighbours' shocks stops inelastically, and in the last cycles of the demo 90–95% of the
  energy was lost (the gas collapsed into clusters of touching grains), while Newton's
  restitution at the many simultaneous contacts of a caged grain, which has no solution, made
  the sweep create energy at 150 grains (doubling every step until the guard stopped the run).
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Callable, Iterator

import numpy as np

from granfrac.config import MAX_REFRESH_SHARE, Config
from granfrac.errors import SimulationError
from granfrac.nscd.engine import Engine, StepParameters, step_parameters
from granfrac.progress import Progress
from granfrac.stages import interrupt
from granfrac.stages.deposit import (PACK_CRITERION, PACK_LEAVE_OUT_DISTANT, PACK_LOCAL_LEVEL,
                                     PACK_LOCAL_REFRESH, PACK_OVERLAP_RELAXATION)
from granfrac.stages.guards import check_step
from granfrac.stages.sample import box_size
from granfrac.state import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP, Bodies, Walls

# Compaction only has to bring the grains together; its contacts are solved to this tolerance
# at most, in this many sweeps at most (near the target the full solver.tol takes hundreds of
# sweeps a step for forces nobody reads); mixing and the final relaxation follow anyway. The
# deposit's 1e-2: the paper's wall moves take 18 sweeps a step instead of 51 at 1e-3, and over
# twelve 1000-grain seeds the packings (φ, z, touching pairs) and their E_M, peak stress and
# strain are alike in mean and in spread to those of 1e-3; 1e-4 spreads no less
# (docs/fidelity.md).
COMPACTION_TOL = 1e-2
COMPACTION_MAX_ITER = 200
# The compaction's contacts are collided again once a row has moved by this much, or by the
# largest distance that contact.alert allows (the config's contact.refresh_distance is the
# deposit's and the load's): the paper's walls move by 5e-4 d a step, so 1e-4 ran it at every
# step. The kept points move with their bodies in between (contact.persist). 1.25e-2 is the
# default alert's quarter, the most it allows: the paper's wall moves take 18 s instead of 34 s
# at 2e-3 d, and over twelve seeds the packings are those of 2e-3 and 1e-4 in mean and in
# spread (docs/fidelity.md).
COMPACTION_REFRESH_DISTANCE = 1.25e-2
# The mixing's shocks are solved to solver.tol, but no tighter than this (its default), in
# solver.max_iter sweeps: a loose solve (COMPACTION_TOL) lets fast grains pass into overlap,
# while a tighter one (the paper's 2e-5, set for the loading speed: docs/accuracy.md) took 2.5
# times the sweeps and left no fewer touching pairs after the relaxation (docs/performance.md).
MIXING_TOL = 1e-4
# Steps of a relaxation at most: each removes a share RELAX_RATE of the overlaps (the overlap
# relaxation β of nscd.contacts; the walls' moves keep PACK_OVERLAP_RELAXATION); it stops early
# once no overlap is deeper than RELAXED_OVERLAP. At 0.3 rather than 0.1 it takes 25 steps
# instead of 75 after a mixing cycle of the paper's sample, and leaves as many touching pairs.
RELAX_STEPS = 200
RELAX_RATE = 0.3
RELAXED_OVERLAP = 1e-6
# An overlap this deep while the walls move means they are pushing a jammed layer: mix now.
MIX_TRIGGER_OVERLAP = 1e-2


def wall_speeds(width: float, height: float, final_width: float, final_height: float,
                speed: float) -> tuple[float, float, float]:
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


def _mix(engine: Engine, config: Config, rng: np.random.Generator,
         heartbeat: Callable[[], None] = lambda: None) -> float:
    """One mixing cycle: random velocities, elastic frictionless shocks, then all at rest.

    Starts from a packing that ``_stop_and_relax`` left at rest (spins too) and holds the
    kinetic energy at the energy given (module docstring); returns the largest share of it
    that one step lost before it was restored (0 if no step lost any).
    """
    c = config.compaction
    nb = engine.n_bodies
    engine.v[:nb, 2] = 0.0
    engine.v[:nb, :2] = rng.normal(0.0, c.mix_velocity, (nb, 2))
    given = engine.kinetic_energy()
    lost = 0.0
    with _parameters(engine.params, restitution=1.0, mu_pp=0.0, mu_pw=0.0,
                     tol=max(config.solver.tol, MIXING_TOL), max_iter=config.solver.max_iter):
        for _ in range(c.mix_steps):
            stats = engine.step()
            energy = check_step(engine, stats, config.guards, "mixing")
            if energy > 0.0:
                engine.v[:nb] *= np.sqrt(given / energy)
            lost = max(lost, 1.0 - energy / given)
            heartbeat()
    engine.v[:nb] = 0.0
    return lost


@contextmanager
def _parameters(params: StepParameters, **values) -> Iterator[None]:
    """The step parameters ``values`` for the time of the block; the previous ones are put back
    however it ends (a guard that stops a phase leaves the engine as the phase found it)."""
    saved = {name: getattr(params, name) for name in values}
    for name, value in values.items():
        setattr(params, name, value)
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(params, name, value)


def _stop_and_relax(engine: Engine, config: Config, heartbeat: Callable[[], None]) -> float:
    """Stop the walls and relax the overlaps away (``relax_overlaps``); return what is left."""
    _move_walls(engine, 0.0, 0.0)
    return relax_overlaps(engine, config, heartbeat)


def final_box(grain_area: float, config: Config) -> tuple[float, float]:
    """(width, height) at the end of compaction.

    The width is the target's, W_f = sqrt(A / (φ α)); the height keeps ``smoothing.depth`` above
    α W_f at the top and the bottom, which smoothing then cuts away (pack phase 6).
    """
    width = np.sqrt(grain_area / (config.compaction.target_solid_fraction * config.box.aspect_ratio))
    return width, config.box.aspect_ratio * width + 2.0 * config.smoothing.depth


def compaction_parameters(config: Config) -> StepParameters:
    """The engine parameters of the compaction's wall moves: the config's, with the friction
    of compaction.mu, the pack's overlap relaxation, stop test and local sweeps, and at most
    COMPACTION_TOL, COMPACTION_MAX_ITER and COMPACTION_REFRESH_DISTANCE (the last within the
    contact.alert / 4 that the config allows its own refresh_distance)."""
    c = config.compaction
    return step_parameters(config, mu_pp=c.mu, mu_pw=c.mu,
                           overlap_relaxation=PACK_OVERLAP_RELAXATION, criterion=PACK_CRITERION,
                           tol=max(config.solver.tol, COMPACTION_TOL),
                           max_iter=min(config.solver.max_iter, COMPACTION_MAX_ITER),
                           refresh_distance=min(COMPACTION_REFRESH_DISTANCE,
                                                MAX_REFRESH_SHARE * config.contact.alert),
                           local_refresh=PACK_LOCAL_REFRESH, local_level=PACK_LOCAL_LEVEL,
                           leave_out_distant=PACK_LEAVE_OUT_DISTANT)


def compact(bodies: Bodies, walls: Walls, config: Config, final_width: float,
            final_height: float, rng: np.random.Generator,
            progress: Progress) -> tuple[Bodies, Walls, dict]:
    """Compact to the box (final_width, final_height); return (bodies at rest, walls, stats).

    Raises SimulationError (exit 1) naming the φ reached when the grains jam before the walls
    arrive (interpenetration beyond ``guards.max_overlap``) or the step budget runs out.
    """
    c = config.compaction
    grain_area = float(np.pi * np.sum(bodies.radius_eq**2))
    target = grain_area / (final_width * final_height)
    width, height = box_size(walls)
    vx, vy, duration = wall_speeds(width, height, final_width, final_height, c.wall_velocity)
    engine = Engine(bodies, walls, compaction_parameters(config))
    if c.rotation == "locked":
        engine.lock_rotations()
    state = dict(phi=grain_area / (width * height))
    try:
        stats = _compact(engine, config, grain_area, target, vx, vy, duration, rng, progress,
                         state)
    except SimulationError as err:
        if err.cause == "max_steps":
            raise
        raise SimulationError(
            f"compaction jammed at φ = {state['phi']:.4f} (walls' box) before reaching "
            f"{c.target_solid_fraction:g}: {err.reason}; lower "
            f"compaction.target_solid_fraction, or mix more often (compaction.mix_every)",
            step=err.step, cause=err.cause) from err
    bodies = engine.bodies()
    bodies.velocity[:] = 0.0
    bodies.omega[:] = 0.0
    return bodies, engine.walls(), stats


def _compact(engine: Engine, config: Config, grain_area: float, target: float, vx: float,
             vy: float, duration: float, rng: np.random.Generator, progress: Progress,
             state: dict) -> dict:
    """The moves, mixing cycles and relaxation of ``compact``; ``state["phi"]`` follows φ."""
    c = config.compaction
    n_moves = int(np.ceil(duration / config.time.dt))
    cycles, triggered, largest_overlap, energy_change = 0, 0, 0.0, 0.0
    since_mix = 0
    phi = phi_mixed = state["phi"]
    move = 0

    def heartbeat() -> None:
        # Mixing and relaxation steps report too (the reporter throttles the lines): late in
        # compaction they are most of the work.
        progress("compaction", move, n_moves, phi=phi, target=target, steps=engine.step_count,
                 mixing=cycles)

    for move in range(n_moves):
        interrupt.check("compaction", engine.step_count)
        if engine.step_count >= c.max_steps:
            raise SimulationError(
                f"compaction did not reach compaction.target_solid_fraction = "
                f"{c.target_solid_fraction:g} within compaction.max_steps = {c.max_steps}: "
                f"reached φ = {phi:.4f}", step=engine.step_count, cause="max_steps")
        if c.mix_every and (since_mix == c.mix_every
                            or (c.mix_dphi and phi - phi_mixed >= c.mix_dphi)):
            _stop_and_relax(engine, config, heartbeat)
            energy_change = max(energy_change, _mix(engine, config, rng, heartbeat))
            cycles, since_mix, phi_mixed = cycles + 1, 0, phi
        # The last move is shortened so that the walls stop on the final box.
        share = min(1.0, duration / config.time.dt - move)
        _move_walls(engine, vx * share, vy * share)
        stats = engine.step()
        check_step(engine, stats, config.guards, "compaction")
        largest_overlap = max(largest_overlap, -stats.min_gap)
        since_mix += 1
        if c.mix_every and -stats.min_gap > MIX_TRIGGER_OVERLAP:
            # The relaxation before the cycle tells whether the walls can still be followed.
            if _stop_and_relax(engine, config, heartbeat) > MIX_TRIGGER_OVERLAP:
                raise SimulationError(
                    f"the walls press a jammed packing: overlaps of {-stats.min_gap:.3g} d "
                    f"do not relax with the walls stopped", step=engine.step_count,
                    cause="jammed")
            energy_change = max(energy_change, _mix(engine, config, rng, heartbeat))
            cycles, triggered, since_mix, phi_mixed = cycles + 1, triggered + 1, 0, phi
        width, height = engine.box_size()
        phi = state["phi"] = grain_area / (width * height)
        # The walls move at constant speeds: the share of moves done gives a fair ETA. Every
        # move reports (the reporter throttles the lines).
        progress("compaction", move, n_moves, phi=phi, target=target, steps=engine.step_count,
                 iters=stats.iterations, overlap=max(-stats.min_gap, 0.0))
    _move_walls(engine, 0.0, 0.0)
    if c.mix_every:
        # A last mixing cycle at the target releases the force chains that the walls built:
        # the grains keep their places but no longer press on one another (only the locations
        # are kept, as in the paper).
        _stop_and_relax(engine, config, heartbeat)
        energy_change = max(energy_change, _mix(engine, config, rng, heartbeat))
        cycles += 1
    remaining_overlap = relax_overlaps(engine, config, heartbeat)
    progress("compaction", n_moves, n_moves, phi=phi, target=target, steps=engine.step_count)
    return dict(compaction_steps=engine.step_count, mixing_cycles=cycles,
                mixing_cycles_triggered=triggered, mixing_largest_energy_loss=energy_change,
                compaction_max_overlap=largest_overlap, final_overlap=remaining_overlap)


def relax_overlaps(engine: Engine, config: Config,
                   heartbeat: Callable[[], None] = lambda: None) -> float:
    """Walls still, grains quenched after every step while the overlap relaxation removes what
    interpenetration is left (a share RELAX_RATE a step); return the deepest overlap at the end
    (0 if none). ``heartbeat`` is called after every step (progress)."""
    nb = engine.n_bodies
    overlap = 0.0
    with _parameters(engine.params, overlap_relaxation=RELAX_RATE):
        for _ in range(RELAX_STEPS):
            stats = engine.step()
            check_step(engine, stats, config.guards, "relaxation")
            engine.v[:nb] = 0.0
            overlap = max(-stats.min_gap, 0.0)
            heartbeat()
            if overlap <= RELAXED_OVERLAP:
                break
    return overlap
