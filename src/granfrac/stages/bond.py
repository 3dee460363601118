"""The bond stage (DESIGN §4): the Delaunay cohesion network of a packing -> ``bonds.h5``.

Delaunay pairs of the grain centres, slivers peeled off the hull (cohesion.network), an
optional random reduction to ``cohesion.z_target``, two cohesive interactions per pair with the
paper's stiffness, damping and strength (cohesion.parameters); the lateral walls are removed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from granfrac.cohesion.affine import affine_modulus
from granfrac.cohesion.contact_state import contact_state
from granfrac.cohesion.network import (delaunay_pairs, interior_coordination, interior_mask,
                                       reduce_to_coordination)
from granfrac.cohesion.parameters import build_bonds, mean_coordination
from granfrac.config import apply_overrides, config_from_yaml_text
from granfrac.io.bonds import write_bonds
from granfrac.io.pack import read_pack
from granfrac.progress import Progress
from granfrac.rng import stage_rng
from granfrac.stages.branch import branch_folder
from granfrac.stages.sample import box_size
from granfrac.state import WALL_LEFT, WALL_RIGHT


def run(run_dir: Path, progress: Progress, out: Path | None = None,
        overrides: Sequence[str] = ()) -> Path:
    """Read ``run_dir/pack.h5`` and write ``bonds.h5`` beside it or, branching the run, in
    ``out`` (stages.branch); return its path. ``overrides``: ``--set`` strings of the keys
    this stage and the load stage read, applied to the config stored in pack.h5."""
    parent = Path(run_dir)
    source = str(parent / "pack.h5")
    pack = read_pack(source)
    config = apply_overrides(config_from_yaml_text(pack.config_yaml, source=source), overrides,
                             "bond", source=source)
    run_dir = branch_folder(parent, out, ["pack.h5"])
    pack_path = run_dir / "pack.h5"
    bodies = pack.bodies
    c = config.cohesion
    progress("bond", 0, 1)
    pairs, stats = delaunay_pairs(bodies.center, bodies.radius_eq, c.hull_edge_factor)
    z_delaunay = 2.0 * len(pairs) / bodies.n
    z_interior = interior_coordination(pairs, interior_mask(bodies.center, bodies.radius_eq))
    if c.z_target is not None:
        pairs = reduce_to_coordination(pairs, bodies.n, c.z_target,
                                       stage_rng(config.seed, "bond", "z_target"))
    bonds = build_bonds(pairs, bodies.center, bodies.angle, bodies.mass, bodies.radius_eq,
                        c.E, c.nu, c.sigma_r, c.R_over_r, c.damping_ratio)
    # Measured before the lateral walls go: the state in which the paste was set.
    state = contact_state(bodies, pack.walls, pairs)
    walls = pack.walls.copy()
    walls.active[[WALL_LEFT, WALL_RIGHT]] = False
    width, height = box_size(pack.walls)
    attrs = dict(coordination=mean_coordination(bonds, bodies.n),
                 affine_modulus=affine_modulus(bonds.i, bonds.j, bonds.kn, bonds.kt,
                                               bodies.center, width * height),
                 **state,
                 coordination_delaunay=z_delaunay, coordination_interior=z_interior,
                 n_pairs=len(pairs), n_interactions=bonds.n,
                 **{f"network_{k}": v for k, v in stats.items()})
    path = run_dir / "bonds.h5"
    write_bonds(path, bonds, walls, config.to_yaml(), pack.seed, pack_path,
                {**attrs, "overrides": list(overrides)})
    progress("bond", 1, 1, pairs=len(pairs), affine_E=attrs["affine_modulus"],
             touching=state["contact_touching_share"], near=state["contact_near_share"],
             contacts=state["contact_points_per_grain"], rattlers=state["rattler_share"])
    return path
