"""The biaxial test: lateral walls that hold a confining stress σ3 while the top wall compresses.

Each lateral wall is a body of mass M that translates without turning, pushed towards the
sample by the force σ3 H per unit thickness along its normal n (H the current distance between
the top and bottom walls). It is solved with the contacts, as a grain is (NSCD, the
Moreau–Jean θ-method of DESIGN Appendix A on the wall's row):

    M (v⁺ − v⁻) = h σ3 H n + Σ r      (r the impulses of the wall's contacts on it)

Along n this holds σ3; along the wall it puts the wall on rollers: the wall slides with the
grains, so the friction of its contacts (``contact.mu_pw``, as on the platens) has no resultant
but the wall's inertia. (A wall fixed along its line took, by friction, up to 2 μ σ3 H of the
axial load: the demo's bottom platen carried 1.2 σ3 less stress than the top one, and
confinement seemed to strengthen the sample by that much more.) The engine takes a wall's
prescribed velocity as its velocity at the start of the step, and the Gauss–Seidel sweep adds
the contacts' impulses to every row of non-zero inverse mass: so the wall's row gets the inverse
mass 1/M along x and y (its rotation stays fixed) and ``control`` sets, before each step, the
free velocity v⁻ + h σ3 H / M n, v⁻ the wall's velocity at the end of the previous step. The step integrates the walls' positions with that
free velocity as their start-of-step one, h (θ v⁺ + (1 − θ) (v⁻ + h F / M)); ``control`` moves
each wall back by h² (1 − θ) F / M first, so that it moves by the θ-method's h (θ v⁺ +
(1 − θ) v⁻). (Without it every contact of the walls closed by that much each step, 1e-5 d at
the demo's σ3 = 0.3 UCS, and the grains went 0.1 d into the walls in 10⁴ steps.) No gain to
tune and nothing to go unstable: the wall
is one more body of the implicit step, stable at any h like the grains.

Measured stress. The force of a wall over a step is its contacts' impulses / h, so the
momentum balance gives exactly F = σ3 H − M (v⁺ − v⁻) / h: the wall holds σ3 up to its own
inertia. M is the mass of one layer of grains along the wall, H0 / d grains of mean mass
(WALL_LAYERS): light enough that it follows the sample (its period against a sample of
modulus E_M, 2π sqrt(M W / (E_M H)), is about 10 t0 for the demo, against some 10⁴ t0 to the
peak), heavy enough that its Delassus term is a grain's, so the sweep converges as usual.

Stresses (compression positive, current sizes): σ1 = mean normal force of the top and bottom
walls / W(t) (the record's step, as in the uniaxial test), σ3 = mean normal force of the
lateral walls / H(t), each wall's force averaged over the steps since the previous record (a
load cell's reading: by the balance above the average is σ3 H − M Δu / (k h) over k steps, so
it is σ3 H but for the wall's change of speed over the interval, where one step's force
swings with every rearrangement of the grains against the wall), W the distance between the
lateral walls; axial strain ε = top displacement / H0; volumetric (areal) strain
ε_v = 1 − W H / (W0 H0), contraction positive. The peak and the stop criterion follow the
deviator q = σ1 − σ3 (the uniaxial rule on σ1 when σ3 = 0), σ3 the prescribed confining stress.
"""

from __future__ import annotations

import numpy as np

from granfrac.config import Config
from granfrac.io.bonds import BondsFile
from granfrac.io.load import Specimen
from granfrac.io.pack import PackFile
from granfrac.nscd.engine import Engine
from granfrac.stages.labtests import Scene, drive_walls
from granfrac.stages.sample import box_size
from granfrac.state import DISC, WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP, Bodies

LATERAL = (WALL_LEFT, WALL_RIGHT)
# The confining stress grows linearly from 0 to σ3 over this time (in t0), several periods of
# the walls against the sample, so that it comes on without the overshoot of a sudden load
# (a step of σ3 on the 100-grain test sample overshot by 75%, this ramp by 0.3%).
RAMP_TIME = 200.0
# The mass of a lateral wall, in layers of grains along it (H0 / d grains of mean mass 1).
WALL_LAYERS = 1.0


def lateral_force(sigma_3: float, height: float) -> float:
    """The confining force per unit thickness on a lateral wall, σ3 H."""
    return sigma_3 * height


def lateral_extent(bodies: Bodies) -> tuple[float, float]:
    """The smallest and largest abscissa of the grains' outlines (discs: centre ∓ radius)."""
    polygons = [bodies.world_polygon(i)[:, 0] for i in range(bodies.n) if bodies.kind[i] != DISC]
    discs = bodies.kind == DISC
    x = np.concatenate([*polygons, bodies.center[discs, 0] - bodies.radius_bound[discs],
                        bodies.center[discs, 0] + bodies.radius_bound[discs]])
    return float(x.min()), float(x.max())


class Biaxial:
    """The bond stage's sample with its lateral walls back, moved onto the grains' outlines,
    each of mass ``wall_mass`` and pushed by σ3 H; the top and bottom walls as in the uniaxial
    test. W0 is the distance between the lateral walls so placed."""

    kind = "biaxial"

    def __init__(self, config: Config, pack: PackFile, bonded: BondsFile):
        walls = bonded.walls.copy()
        walls.point[:] = pack.walls.point
        # Onto the grains, so that σ3 is not first spent in hitting them across a gap.
        walls.point[WALL_LEFT, 0], walls.point[WALL_RIGHT, 0] = lateral_extent(pack.bodies)
        walls.active[list(LATERAL)] = True
        width, height = box_size(walls)
        self.scene = Scene(pack.bodies, walls, bonded.bonds, width, height)
        self.velocity = config.loading.velocity
        self.sigma_3 = float(config.test.confining_stress)
        self.wall_mass = WALL_LAYERS * height * float(np.mean(pack.bodies.mass))
        self.specimen = Specimen(walls=walls)
        # The lateral forces summed over the steps since the last record (measures).
        self._force_sum = np.zeros(len(LATERAL))
        self._n_summed = 0
        self._summed_step = 0

    def start(self, engine: Engine) -> None:
        drive_walls(engine, self.velocity)
        # A resumed run sums from its checkpoint (a record step with the default intervals).
        self._summed_step = engine.step_count
        nb = engine.n_bodies
        for wall in LATERAL:
            # Translations along the normal (x) and along the wall (y, the rollers); no turn.
            engine.inv_m[nb + wall, :2] = 1.0 / self.wall_mass

    def confinement(self, time: float) -> float:
        """The confining stress at ``time``: σ3 min(1, t / RAMP_TIME)."""
        return self.sigma_3 * min(1.0, time / RAMP_TIME)

    def _add_step(self, engine: Engine) -> None:
        """Add the lateral walls' forces of the step just taken to the record's sums (once)."""
        if engine.step_count > self._summed_step:
            self._force_sum += engine.wall_normal_forces()[list(LATERAL)]
            self._n_summed += 1
            self._summed_step = engine.step_count

    def control(self, engine: Engine) -> None:
        """The free velocity of each lateral wall: v⁻ + h σ3 H / M n."""
        self._add_step(engine)
        nb = engine.n_bodies
        _, height = engine.box_size()
        h, theta = engine.params.dt, engine.params.theta
        push = h * lateral_force(self.confinement(engine.time), height) / self.wall_mass
        for wall in LATERAL:
            normal = engine.wall_normal[wall]
            engine.set_wall_velocity(wall, engine.v[nb + wall, :2] + push * normal)
            # The step moves a wall by h (θ v⁺ + (1 − θ) v_start) with v_start = v⁻ + push:
            # back by h (1 − θ) push first, so that it moves by h (θ v⁺ + (1 − θ) v⁻).
            engine.q[nb + wall, :2] -= h * (1.0 - theta) * push * normal
        # The kept contacts (contact.persist) move with the walls' velocities, not with this
        # correction of their positions: the next step finds them again.
        engine.request_full_pass()

    def measures(self, engine: Engine) -> dict[str, float]:
        force = engine.wall_normal_forces()
        width, height = engine.box_size()
        self._add_step(engine)
        lateral = self._force_sum / max(self._n_summed, 1)
        self._force_sum[:] = 0.0
        self._n_summed = 0
        values = dict(stress_top=force[WALL_TOP] / width, stress_bottom=force[WALL_BOTTOM] / width,
                      stress_left=lateral[0] / height, stress_right=lateral[1] / height,
                      width=width, height=height,
                      volumetric_strain=1.0 - width * height / (self.scene.width
                                                                * self.scene.height))
        values["sigma_1"] = 0.5 * (values["stress_top"] + values["stress_bottom"])
        values["sigma_3"] = 0.5 * (values["stress_left"] + values["stress_right"])
        return values

    def control_stress(self, values: dict[str, float]) -> float:
        """The deviator q = σ1 − σ3, with the σ3 the walls hold (the measured one jumps at
        each burst of breakage, by the walls' inertia, and would add its noise to q)."""
        return values["sigma_1"] - self.sigma_3

    def attrs(self) -> dict:
        return dict(test_kind=self.kind, confining_stress=self.sigma_3,
                    wall_mass=self.wall_mass)
