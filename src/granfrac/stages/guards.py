"""Guards of a running simulation: stop with a clear message instead of a wrong answer.

After every step: non-finite velocities or residual (NaN/inf), runaway kinetic energy (per
grain, above ``guards.max_kinetic_energy``) and interpenetration deeper than
``guards.max_overlap`` (in d) raise a ``SimulationError`` naming the step and the cause.
"""

from __future__ import annotations

import math

from granfrac.config import Guards
from granfrac.errors import SimulationError
from granfrac.nscd.engine import Engine, StepStats


def check_step(engine: Engine, stats: StepStats, guards: Guards, phase: str) -> float:
    """Raise SimulationError if the step just taken went wrong; return the kinetic energy."""
    energy = engine.kinetic_energy()
    step = engine.step_count
    if not (math.isfinite(energy) and math.isfinite(stats.residual)):
        raise SimulationError(f"{phase}: velocities are no longer finite (NaN or inf)",
                              step=step, cause="nan")
    per_grain = energy / max(engine.n_bodies, 1)
    if per_grain > guards.max_kinetic_energy:
        raise SimulationError(
            f"{phase}: kinetic energy per grain {per_grain:.3g} exceeds guards.max_kinetic_energy"
            f" = {guards.max_kinetic_energy:g} (runaway)", step=step, cause="energy")
    if -stats.min_gap > guards.max_overlap:
        raise SimulationError(
            f"{phase}: interpenetration {-stats.min_gap:.3g} d exceeds guards.max_overlap = "
            f"{guards.max_overlap:g} d", step=step, cause="overlap")
    return energy
