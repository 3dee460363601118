"""The laboratory tests of the load stage (``test.kind``; docs/model.md, "The laboratory tests").

A test is an object that the load stage calls at four points, so that one step loop serves all:

- its ``scene`` (made when the test is): the grains, walls and bonds the engine is built from
  (the packing's, or a specimen cut from it) and the sizes its stresses and strain refer to;
- ``start(engine)``, once before the first step: the walls' boundary conditions;
- ``control(engine)``, before every step: walls driven by force set their velocities;
- ``measures(engine)``, at each record: the stresses and the test's own series;
  ``control_stress(values)`` is the one stress whose peak and drop the stop criterion follows.

``specimen`` is what load.h5 stores of the scene when it is not the bond stage's (io.load).
"""

from __future__ import annotations

from dataclasses import dataclass

from granfrac.config import Config
from granfrac.io.bonds import BondsFile
from granfrac.io.load import Specimen
from granfrac.io.pack import PackFile
from granfrac.nscd.engine import Engine
from granfrac.stages.sample import box_size
from granfrac.state import WALL_BOTTOM, WALL_TOP, Bodies, BondSet, Walls


@dataclass
class Scene:
    """What the engine of a test is made of; ``width`` and ``height`` are the initial sizes
    that the stresses and the strain of the uniaxial test are divided by."""

    bodies: Bodies
    walls: Walls
    bonds: BondSet
    width: float
    height: float


def drive_walls(engine: Engine, velocity: float) -> None:
    """The compression: top wall down at ``velocity``, bottom wall fixed."""
    engine.set_wall_velocity(WALL_TOP, (0.0, -velocity))
    engine.set_wall_velocity(WALL_BOTTOM, (0.0, 0.0))


class Uniaxial:
    """The paper's test (§3.2): the bond stage's sample between the top and bottom walls, no
    lateral wall; stress = normal force on a wall / initial width."""

    kind = "uniaxial"
    specimen: Specimen | None = None

    def __init__(self, config: Config, pack: PackFile, bonded: BondsFile):
        width, height = box_size(pack.walls)
        self.velocity = config.loading.velocity
        self.scene = Scene(pack.bodies, bonded.walls, bonded.bonds, width, height)

    def start(self, engine: Engine) -> None:
        drive_walls(engine, self.velocity)

    def control(self, engine: Engine) -> None:
        """Nothing to do: every wall has a prescribed velocity."""

    def measures(self, engine: Engine) -> dict[str, float]:
        force = engine.wall_normal_forces()
        return dict(stress_top=force[WALL_TOP] / self.scene.width,
                    stress_bottom=force[WALL_BOTTOM] / self.scene.width)

    def control_stress(self, values: dict[str, float]) -> float:
        """The axial stress, mean of the two walls'."""
        return 0.5 * (values["stress_top"] + values["stress_bottom"])

    def attrs(self) -> dict:
        """The test's attributes of load.h5."""
        return dict(test_kind=self.kind)


def make_test(config: Config, pack: PackFile, bonded: BondsFile):
    """The test of ``config.test.kind`` on the run's packing and bonds.

    Raises GeometryError for a specimen that cannot be cut (a Brazilian disc too large for the
    sample or with too few grains).
    """
    kind = config.test.kind
    if kind == "brazilian":
        from granfrac.stages.labtests.brazilian import Brazilian

        return Brazilian(config, pack, bonded)
    if kind == "biaxial":
        from granfrac.stages.labtests.biaxial import Biaxial

        return Biaxial(config, pack, bonded)
    return Uniaxial(config, pack, bonded)
