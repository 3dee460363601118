"""One Moreau–Jean step of a scene: detect -> assemble -> solve -> integrate -> bonds -> record.

The Engine owns the scene's arrays (grains then walls as rows of ``q``, ``v``, ``inv_m``; see
``granfrac.state``) and every per-step buffer, so a step allocates nothing once the buffers have
grown to the scene. Physics parameters are plain attributes that a stage sets between steps
(gravity, restitution, friction, wall velocities, walls removed). The grains' coordinates and
masses change only by the steps and by the methods that say so (``lock_rotations``,
``restore_pairs``): the end of a step prepares the next one's cohesive rows from them. The
cohesive interactions' constants are those of the BondSet when the engine is made.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from granfrac.config import Config
from granfrac.contact.broad import BroadPhase
from granfrac.contact.detect import (detect_contacts, index_pairs, pack_refreshed,
                                     refresh_contacts, remap_slots, remember_contacts)
from granfrac.contact.distant import (DISTANT_GAP, distant_contacts_hold, fastest_point,
                                      mark_distant)
from granfrac.contact.persist import PAIR_SHARE, mark_moved, mark_pairs, remember_positions
from granfrac.nscd import bonds as bond_kernels
from granfrac.nscd.blocks import N_GROUPS, group_interactions, split_bodies
from granfrac.nscd.contacts import assemble_contacts, end_contacts
from granfrac.nscd.integrate import (free_velocities, kinetic_energy, update_positions,
                                     update_rotations, world_vertices)
from granfrac.nscd.interactions import bond_arrays, contact_arrays
from granfrac.nscd.solver import (CRITERIA, PARALLEL_SWEEP_SIZE, solve_interactions,
                                  sweep_scratch)
from granfrac.slices import N_SLICES, add_slices
from granfrac.state import (WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP, BondSet, Bodies,
                            Walls)


# Cumulative energy terms (nscd.energy), recorded when StepParameters.track_energy is set;
# elastic_energy is the current value, the others add up over the steps.
ENERGY_TERMS = ("work_walls", "elastic_energy", "dissipated_friction", "dissipated_shocks",
                "dissipated_damping", "released_breakage")


# The config's defaults are the engine's: one source.
_DEFAULT = Config()


@dataclass
class StepParameters:
    """What a step needs besides the scene. Lengths in d, times in t0. The defaults are the
    config's (DESIGN §2); gravity, restitution, overlap relaxation and the flags are the
    stages' own."""

    dt: float = _DEFAULT.time.dt
    theta: float = _DEFAULT.solver.theta
    tol: float = _DEFAULT.solver.tol
    criterion: str = _DEFAULT.solver.criterion
    max_iter: int = _DEFAULT.solver.max_iter
    local_level: float = _DEFAULT.solver.local_level
    alert: float = _DEFAULT.contact.alert
    margin: float = _DEFAULT.contact.margin
    mu_pp: float = _DEFAULT.contact.mu_pp
    mu_pw: float = _DEFAULT.contact.mu_pw
    refresh_distance: float = _DEFAULT.contact.refresh_distance
    restitution: float = 0.0
    overlap_relaxation: float = 0.0
    gravity: tuple[float, float] = (0.0, 0.0)
    implicit_bonds: bool = True
    track_energy: bool = False
    # Narrow phase again for the pairs of the rows that have moved only (contact.persist); off,
    # for every pair once any row has moved by refresh_distance.
    local_refresh: bool = True
    # Leave the distant contacts (open by more than DISTANT_GAP refresh distances, no impulse)
    # out of the rows, checked after each solve (contact.distant); needs refresh_distance > 0.
    leave_out_distant: bool = True


def step_parameters(config, **changes) -> StepParameters:
    """The engine parameters of a run config (time step, θ, solver, contact law), with the
    stage's changes (gravity, restitution, friction...)."""
    base = dict(dt=config.time.dt, theta=config.solver.theta, tol=config.solver.tol,
                criterion=config.solver.criterion, max_iter=config.solver.max_iter,
                local_level=config.solver.local_level,
                alert=config.contact.alert, margin=config.contact.margin,
                mu_pp=config.contact.mu_pp, mu_pw=config.contact.mu_pw,
                refresh_distance=config.contact.refresh_distance)
    base.update(changes)
    return StepParameters(**base)


@dataclass
class StepStats:
    iterations: int  # sweeps, full and local (nscd.solver)
    updates: int  # interactions visited by the sweeps
    residual: float
    converged: bool
    n_contacts: int
    n_broken_now: int
    min_gap: float


class Engine:
    """A scene of grains, walls and (optionally) cohesive interactions, advanced step by step."""

    def __init__(self, bodies: Bodies, walls: Walls, params: StepParameters,
                 bonds: BondSet | None = None):
        self.params = params
        self.n_bodies = bodies.n
        self.n_walls = walls.n
        n_rows = self.n_bodies + self.n_walls
        nb = self.n_bodies
        self.kind = np.ascontiguousarray(bodies.kind, dtype=np.int64)
        self.radius_bound = np.ascontiguousarray(bodies.radius_bound, dtype=np.float64)
        self.vertex_offsets = np.ascontiguousarray(bodies.vertex_offsets, dtype=np.int64)
        self.vertices = np.ascontiguousarray(bodies.vertices, dtype=np.float64).reshape(-1, 2)
        self.world_vertices = np.empty_like(self.vertices)
        self.mass = np.array(bodies.mass, dtype=np.float64)
        self.total_mass = float(self.mass.sum())
        self.inertia = np.array(bodies.inertia, dtype=np.float64)
        self.radius_eq = np.array(bodies.radius_eq, dtype=np.float64)
        self.q = np.zeros((n_rows, 3))
        self.v = np.zeros((n_rows, 3))
        self.inv_m = np.zeros((n_rows, 3))
        self.q[:nb, :2] = bodies.center
        self.q[:nb, 2] = bodies.angle
        self.v[:nb, :2] = bodies.velocity
        self.v[:nb, 2] = bodies.omega
        self.inv_m[:nb, 0] = 1.0 / self.mass
        self.inv_m[:nb, 1] = 1.0 / self.mass
        self.inv_m[:nb, 2] = 1.0 / self.inertia
        self.q[nb:, :2] = walls.point
        self.wall_normal = np.ascontiguousarray(walls.normal, dtype=np.float64)
        self.wall_velocity = np.array(walls.velocity, dtype=np.float64)
        self.wall_active = np.array(walls.active, dtype=np.bool_)
        self.v_start = np.zeros_like(self.v)
        self.v_mean = np.zeros_like(self.v)
        # Coordinates of each row at its last narrow phase, the rows whose pairs the next one
        # collides, and when it is due (contact.persist).
        self.q_narrow = np.zeros_like(self.q)
        self.refresh = np.ones(n_rows, dtype=np.bool_)
        # Set while a step is solved again with every contact (``_solve_with_every_contact``).
        self._every_contact = False
        self.n_solved_again = 0
        self.full_pass_due = True
        self.partial_pass_due = False
        self.n_full_passes = 0
        self.n_partial_passes = 0
        self.n_pairs_collided = 0  # by the partial passes
        self.rot = np.zeros((n_rows, 2))
        self.rot_angle = np.full(n_rows, np.nan)  # the angles of rot (nscd.integrate)
        self.broad = BroadPhase(nb, n_rows, params.alert, params.margin)
        # Blocks of the two-thread sweep, fixed for the life of the engine (nscd.blocks).
        self.block = split_bodies(self.q[:, 0], nb, n_rows)
        self.sweep_scratch = sweep_scratch(n_rows)
        self._grow_contacts(self.broad.pair_i.shape[0])
        self.bonds = bonds
        self._init_bond_buffers()
        self.step_count = 0
        self.time = 0.0

    # -- buffers ----------------------------------------------------------------------------

    def _grow_contacts(self, pair_capacity: int) -> None:
        cap = 2 * pair_capacity
        self.contacts = contact_arrays(cap)
        self.slot_feature = np.full(cap, -1, dtype=np.int64)
        self.slot_r = np.zeros((cap, 2))
        self.slot_gap = np.zeros(cap)
        self.slot_normal = np.zeros((cap, 2))
        self.slot_point = np.zeros((cap, 2))
        # Each pair's contacts, and scratch for its fresh points (contact.detect).
        self._pair_first = np.zeros(pair_capacity, dtype=np.int64)
        self._pair_points = np.zeros(pair_capacity, dtype=np.int64)
        self._fresh_gap = np.zeros(cap)
        self._fresh_normal = np.zeros((cap, 2))
        self._fresh_point = np.zeros((cap, 2))
        self._fresh_feature = np.zeros(cap, dtype=np.int64)
        self._fresh_count = np.zeros(pair_capacity, dtype=np.int64)
        self._slice_first = np.zeros(N_SLICES + 1, dtype=np.int64)
        self.n_contacts = 0
        self._pair_count = np.zeros(pair_capacity, dtype=np.int64)
        # The pairs that the next narrow phase collides, and each pair's relative pose at its
        # last one (contact.persist mark_pairs).
        self.collide = np.ones(pair_capacity, dtype=np.bool_)
        self.pair_ref = np.zeros((pair_capacity, 4))
        # The distant contacts (contact.distant): which, how many, the smallest gap of them.
        self._distant = np.zeros(cap, dtype=np.bool_)
        self._wide_open = np.zeros(cap, dtype=np.bool_)
        self._n_distant = 0
        self._nearest_distant = np.inf

    def _init_bond_buffers(self) -> None:
        if self.bonds is None:
            self.bonds = no_bonds()
        self.bond_arrays = bond_arrays(self.bonds)
        # The rows' frames and laws are the end of the last step's (nscd.bonds.end_bonds):
        # false when the step must assemble them (new rows, coordinates or masses set outside).
        self._bond_rows_ready = False
        self.n_broken = int(np.count_nonzero(self.bonds.broken))
        self._group_bonds()
        self._bond_energy_slices = np.zeros((N_SLICES, 4))
        self._bond_energy = np.zeros(4)
        self._contact_work_slices = np.zeros((N_SLICES, 3))
        self._contact_work = np.zeros(3)
        self.energy = dict.fromkeys(ENERGY_TERMS, 0.0)

    def _group_bonds(self) -> None:
        """The sweep order of the intact cohesive interactions (the broken ones leave it)."""
        b = self.bond_arrays
        group_interactions(self.bonds.n, b.i, b.j, self.block, b.broken, b.order, b.start)
        bond_kernels.order_constants(b)
        bond_kernels.clear_broken(b)
        self._bond_rows_ready = False
        self._n_grouped_broken = int(np.count_nonzero(b.broken))

    def _index_contacts(self, distant: np.ndarray | None = None) -> None:
        """After the contact list changed: which are distant (from their gaps, or as given:
        a checkpoint's), the sweep order of the others and each pair's contacts."""
        if distant is None:
            self._order_contacts()
        else:
            self._set_distant(distant)
        index_pairs(self.n_contacts, self.contacts.slot, self.broad.n_pairs, self._pair_first,
                    self._pair_points)

    def _order_contacts(self, new_list: bool = True) -> None:
        """After a narrow phase: which contacts are distant, and the sweep order of the others
        (their rows, ``contacts.start[N_GROUPS]`` of them): for a new list, or for points
        refreshed in place if one of them went distant or came near."""
        c = self.contacts
        self._n_distant, self._nearest_distant, changed = mark_distant(
            self.n_contacts, c.slot, c.gap, c.r, self._distant_gap(), self._wide_open,
            self._distant)
        if new_list or changed:
            group_interactions(self.n_contacts, c.i, c.j, self.block, self._distant, c.order,
                               c.start)

    def _set_distant(self, distant: np.ndarray) -> None:
        """Which contacts are distant, as given (a checkpoint's), and the order of the others."""
        nc = self.n_contacts
        c = self.contacts
        self._distant[:nc] = distant
        self._n_distant = int(np.count_nonzero(distant))
        self._nearest_distant = float(c.gap[:nc][distant].min()) if self._n_distant else np.inf
        group_interactions(nc, c.i, c.j, self.block, self._distant, c.order, c.start)

    def _distant_gap(self) -> float:
        """The gap beyond which a contact with no impulse is distant; +inf: none is."""
        p = self.params
        if self._every_contact or not p.leave_out_distant or p.refresh_distance <= 0.0:
            return np.inf
        return DISTANT_GAP * p.refresh_distance

    # -- scene changes ------------------------------------------------------------------------

    def set_wall_velocity(self, wall: int, velocity) -> None:
        self.wall_velocity[wall] = velocity

    def lock_rotations(self) -> None:
        """Let the grains translate only: infinite inertia (their angles stay as they are)."""
        self.inv_m[: self.n_bodies, 2] = 0.0
        self.v[: self.n_bodies, 2] = 0.0
        self._bond_rows_ready = False

    # -- the step -----------------------------------------------------------------------------

    def detect(self) -> int:
        """Broad phase when the Verlet list may have gone stale, then the full narrow phase: the
        contact points within ``params.alert`` of the current positions; return their count."""
        self.refresh[:] = True
        self._place_vertices()
        if self.broad.stale(self.q, self.wall_normal):
            self._rebuild_pairs()
        self._mark_pairs(every=True)
        return self._narrow_phase()

    def _place_vertices(self) -> None:
        """The grains' vertices at their present coordinates, for a narrow phase."""
        update_rotations(self.q, self.rot, self.rot_angle)
        world_vertices(self.q, self.rot, self.vertex_offsets, self.vertices, self.n_bodies,
                       self.world_vertices)

    def _narrow_phase(self) -> int:
        """The narrow phase of the candidate pairs marked in ``collide`` (their vertices
        placed), the other pairs keeping the points in their slots."""
        p = self.params
        c = self.contacts
        self.n_contacts = detect_contacts(
            self.broad.pair_i, self.broad.pair_j, self.broad.n_pairs, self.n_bodies, self.kind,
            self.q, self.radius_bound, self.vertex_offsets, self.world_vertices,
            self.wall_normal, p.alert, p.mu_pp, p.mu_pw, self.collide, self.slot_feature,
            self.slot_r, self.slot_gap, self.slot_normal, self.slot_point, c.i, c.j, c.normal,
            c.point, c.gap, c.mu, c.feature, c.slot, c.r, self._pair_count)
        # Called from outside a step, it leaves the contacts unsorted: the next step detects.
        self.full_pass_due = True
        return self.n_contacts

    def _remember_contacts(self) -> None:
        c = self.contacts
        remember_contacts(self.broad.n_pairs, self.n_contacts, c.slot, c.feature, c.r, c.gap,
                          c.normal, c.point, self.slot_feature, self.slot_r, self.slot_gap,
                          self.slot_normal, self.slot_point)

    def request_full_pass(self) -> None:
        """Make the next step run the full narrow phase, with the latest impulses in the pairs'
        warm-start slots (a checkpoint stores them)."""
        if not self.full_pass_due:
            self._remember_contacts()
        self.full_pass_due = True

    def _mark_moved(self) -> None:
        """Once a row has moved by more than half ``refresh_distance`` since its last narrow
        phase, mark those that have moved by more than a quarter: the next step collides those
        of their pairs that have moved relative to themselves (``_mark_pairs``), the others keep
        their points (contact.persist). Without ``local_refresh``, every pair once a row has
        moved by ``refresh_distance``."""
        p = self.params
        distance = 0.5 * p.refresh_distance if p.local_refresh else p.refresh_distance
        if mark_moved(self.q, self.q_narrow, self.radius_bound, self.n_bodies, distance,
                      0.5 * distance, self.refresh):
            if not p.local_refresh:
                self.refresh[:] = True
            self.partial_pass_due = True

    def _mark_pairs(self, every: bool = False) -> int:
        """Mark in ``collide`` the pairs of the marked rows that have moved relative to
        themselves by more than PAIR_SHARE ``refresh_distance`` since their last narrow phase
        (every pair of a marked row without ``local_refresh``, or if ``every``), and remember
        their relative poses; return how many."""
        p = self.params
        threshold = PAIR_SHARE * p.refresh_distance if p.local_refresh and not every else -1.0
        broad = self.broad
        return mark_pairs(broad.pair_i, broad.pair_j, broad.n_pairs, self.refresh, self.q,
                          self.pair_ref, self.radius_bound, self.n_bodies, threshold,
                          self.collide)

    def _step_contacts(self) -> int:
        """The contacts of this step: the narrow phase when it is due, of every pair, or of the
        pairs of the rows that have moved that have also moved relative to themselves (a partial
        pass that finds none collides nothing: contact.persist); else those of the last step,
        moved with their bodies at its end."""
        kept = not self.full_pass_due
        stale = self.broad.stale(self.q, self.wall_normal)
        full = self.full_pass_due or stale
        if full:
            self.refresh[:] = True
        elif not self.partial_pass_due:
            return self.n_contacts
        n_collided = 0 if full else self._mark_pairs()
        self.n_pairs_collided += n_collided
        if full or n_collided:
            self._place_vertices()
            if full:
                if kept:
                    self._remember_contacts()  # the kept points and latest impulses, for the pass
                if stale:
                    self._rebuild_pairs()  # after the slots took the kept points: it remaps them
                self._mark_pairs(every=True)  # every row is marked
                self._narrow_phase()
                self._index_contacts()
            elif self._refresh_in_place():
                self._order_contacts(new_list=False)
            else:
                self._remember_contacts()
                self._pack_refreshed()
                self._index_contacts()
        if remember_positions(self.q, self.q_narrow, self.refresh):
            self.n_full_passes += 1
        else:
            self.n_partial_passes += 1
        self.full_pass_due = self.params.refresh_distance <= 0.0
        self.partial_pass_due = False
        return self.n_contacts

    def _refresh_in_place(self) -> bool:
        """Collide the pairs of the marked rows again and write their points over the old ones,
        if each pair keeps its number of points; return whether it did."""
        p = self.params
        c = self.contacts
        return refresh_contacts(
            self.broad.pair_i, self.broad.pair_j, self.broad.n_pairs, self.n_bodies, self.kind,
            self.q, self.radius_bound, self.vertex_offsets, self.world_vertices,
            self.wall_normal, p.alert, self.collide, self._pair_first, self._pair_points,
            self._fresh_gap, self._fresh_normal, self._fresh_point, self._fresh_feature,
            self._fresh_count, c.normal, c.point, c.gap, c.feature, c.r)

    def _pack_refreshed(self) -> None:
        """The contact list from the points that ``_refresh_in_place`` found but could not
        write in place, and the other pairs' kept points (slots just remembered)."""
        p = self.params
        c = self.contacts
        self.n_contacts = pack_refreshed(
            self.broad.pair_i, self.broad.pair_j, self.broad.n_pairs, self.n_bodies, p.mu_pp,
            p.mu_pw, self.collide, self.slot_feature, self.slot_r, self.slot_gap,
            self.slot_normal, self.slot_point, self._fresh_gap, self._fresh_normal,
            self._fresh_point, self._fresh_feature, self._fresh_count, self._slice_first, c.i,
            c.j, c.normal, c.point, c.gap, c.mu, c.feature, c.slot, c.r)

    def step(self) -> StepStats:
        """One step; below PARALLEL_SWEEP_SIZE interactions (at the last step) on one thread
        only: waking a second thread for each kernel of a small scene costs more than it saves
        (and far more on a busy machine). The parallel kernels write disjoint slots, so the
        thread count does not change a bit."""
        if self.n_contacts + self.bonds.n >= PARALLEL_SWEEP_SIZE:
            return self._step()
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return self._step()
        finally:
            numba.set_num_threads(threads)

    def _step(self) -> StepStats:
        p = self.params
        h, theta = p.dt, p.theta
        nb = self.n_bodies
        self.v[nb:, :2] = self.wall_velocity
        self.v[nb:, 2] = 0.0
        # Detect: contact points of the candidate pairs, or the kept ones moved.
        nc = self._step_contacts()
        np.copyto(self.v_start, self.v)
        c, b = self.contacts, self.bond_arrays
        if np.count_nonzero(b.broken) != self._n_grouped_broken:
            self._group_bonds()  # broken in the last step, or from outside (a checkpoint)
        n_intact = b.start[N_GROUPS]
        iterations, residual, updates = self._assemble_and_solve(nc, n_intact)
        if self._n_distant and not self._distant_contacts_hold():
            nc, (iterations_again, residual, updates_again) = self._solve_with_every_contact(
                n_intact)
            iterations += iterations_again
            updates += updates_again
        n_rows = c.start[N_GROUPS]
        # Integrate: θ-method positions (walls move with their prescribed velocity).
        update_positions(self.q, self.v_start, self.v, h, theta, self.v_mean)
        update_rotations(self.q, self.rot, self.rot_angle)
        # Bonds: new displacements at the end of the step, then the breakage test.
        n_broken_now = 0
        if n_intact:
            bond_kernels.end_bonds(n_intact, b.order, b.delta, b.broken, b.r, self.q, self.rot,
                                   self.v_start, self.v, self.inv_m, h, theta, p.implicit_bonds,
                                   b.row_ij, b.row_const, b.row_frame, b.row_law, b.row_r,
                                   self._bond_energy_slices)
            self._bond_rows_ready = True
            add_slices(self._bond_energy_slices, self._bond_energy)
            n_broken_now = int(self._bond_energy[3])
            self.n_broken += n_broken_now
            self.energy["elastic_energy"] = self._bond_energy[0]
            self.energy["released_breakage"] += self._bond_energy[1]
            if p.track_energy:
                self.energy["dissipated_damping"] += self._bond_energy[2]
        # Contacts: impulses back in pair order, their work, and (unless a full pass is due
        # next) their points moved with their bodies.
        advance = not self.full_pass_due
        end_contacts(n_rows, c.order, c.row_ij, c.row_frame, c.row_lever, c.row_r, c.r, c.normal,
                     c.point, c.gap, self.v_start, self.v, self.v_mean, theta, h, nb, advance,
                     self._contact_work_slices)
        if p.track_energy:
            add_slices(self._contact_work_slices, self._contact_work)
            self.energy["dissipated_friction"] += self._contact_work[0]
            self.energy["dissipated_shocks"] += self._contact_work[1]
            self.energy["work_walls"] += self._contact_work[2]
        if advance:
            self._mark_moved()
        else:
            self._remember_contacts()
        self.step_count += 1
        self.time += h
        min_gap = float(c.gap[:nc].min()) if nc else np.inf
        return StepStats(iterations=int(iterations), updates=int(updates),
                         residual=float(residual),
                         converged=bool(residual <= p.tol), n_contacts=nc,
                         n_broken_now=int(n_broken_now), min_gap=min_gap)

    def _assemble_and_solve(self, nc: int, n_intact: int) -> tuple[int, float, int]:
        """Assemble the rows of the sweep (frames, Delassus blocks, Signorini bounds, bond laws)
        for the nc contacts (the distant ones left out) and n_intact cohesive interactions, add
        gravity to the velocities (v⁻ on entry) and solve; return what solve_interactions
        does."""
        p = self.params
        h, theta = p.dt, p.theta
        c, b = self.contacts, self.bond_arrays
        assemble_contacts(c.start[N_GROUPS], c.order, c.i, c.j, c.normal, c.point, c.gap, c.mu,
                          c.r, self.q, self.v_start, self.inv_m, h, theta, p.restitution,
                          p.overlap_relaxation, c.row_ij, c.row_frame, c.row_law, c.row_r,
                          c.row_lever)
        if n_intact and not self._bond_rows_ready:
            bond_kernels.assemble_bonds(n_intact, b.order, b.delta, b.r, self.q, self.rot,
                                        self.inv_m, h, theta, b.row_ij, b.row_const,
                                        b.row_frame, b.row_law, b.row_r)
        if n_intact and not p.implicit_bonds:
            bond_kernels.explicit_bond_impulses(n_intact, b.order, b.delta, self.v_start, h,
                                                b.row_ij, b.row_const, b.row_frame, b.row_r)
        free_velocities(self.v, self.n_bodies, p.gravity[0], p.gravity[1], h)
        # The velocity criterion's floor ‖h g‖_M² (nscd.solver).
        gravity_floor2 = self.total_mass * (p.gravity[0] ** 2 + p.gravity[1] ** 2) * h * h
        # The marking level's rms and the thread choice count the distant contacts too (their
        # impulses are zero): the same as if they were swept.
        return solve_interactions(self.v, self.inv_m, c, nc, b, p.tol, p.max_iter,
                                  p.implicit_bonds, CRITERIA[p.criterion], gravity_floor2,
                                  p.local_level, self.sweep_scratch)

    def _distant_contacts_hold(self) -> bool:
        """Whether every distant contact stays open over the solved step (contact.distant)."""
        p = self.params
        fastest = fastest_point(self.v_start, self.v, self.radius_bound, self.n_bodies, p.theta)
        shrink = 2.0 * p.refresh_distance
        if self._nearest_distant - shrink - 2.0 * p.dt * fastest > 0.0:
            return True
        c = self.contacts
        return distant_contacts_hold(self.n_contacts, self._distant, c.i, c.j, c.gap,
                                     self.v_start, self.v, self.radius_bound, self.n_bodies,
                                     p.theta, shrink, p.dt)

    def _solve_with_every_contact(self, n_intact: int) -> tuple[int, tuple[int, float, int]]:
        """A distant contact may close within the step: its contacts again from a full narrow
        phase with none left out, and the solve again from v⁻ and the warm start; return the
        number of contacts and what solve_interactions does."""
        self.n_solved_again += 1
        self.request_full_pass()
        self._every_contact = True
        try:
            nc = self._step_contacts()
        finally:
            self._every_contact = False
        np.copyto(self.v, self.v_start)
        self._bond_rows_ready = False  # their warm start again, from the bonds' impulses
        return nc, self._assemble_and_solve(nc, n_intact)

    def restore_pairs(self, pair_i, pair_j, pair_key, slot_feature, slot_r, q_ref) -> None:
        """Put back a stored broad-phase list and warm-start slots (resuming a checkpoint, which
        also sets the coordinates and the bonds' Δ: their rows are assembled again)."""
        self._bond_rows_ready = False
        n = len(pair_i)
        broad = self.broad
        if n > broad.pair_i.shape[0]:
            broad.grow(n)
            self._grow_contacts(broad.pair_i.shape[0])
        broad.pair_i[:n], broad.pair_j[:n], broad.pair_key[:n] = pair_i, pair_j, pair_key
        broad.n_pairs = n
        broad.q_ref[:] = q_ref
        broad.valid = True
        self.slot_feature[: 2 * n] = slot_feature
        self.slot_r[: 2 * n] = slot_r
        self.full_pass_due = True

    # The kept contacts (contact.persist) that the next step moves on from, when no full pass
    # is due: a checkpoint stores them so that a resumed run takes the very same steps.
    KEPT_CONTACT_FIELDS = ("i", "j", "normal", "point", "gap", "mu", "feature", "slot", "r")

    def kept_contacts(self) -> dict[str, np.ndarray]:
        """The state of the contacts between steps: their fields (``contact_<name>``), which
        are distant (set at the last narrow phase, not from the gaps of now: contact.distant),
        the coordinates of each row and the relative pose of each pair at their last narrow
        phase, whether the next step runs a full one, and how many steps were solved again with
        every contact."""
        nc = self.n_contacts
        state = {f"contact_{name}": getattr(self.contacts, name)[:nc]
                 for name in self.KEPT_CONTACT_FIELDS}
        return dict(state, contact_distant=self._distant[:nc], q_narrow=self.q_narrow,
                    pair_ref=self.pair_ref[: self.broad.n_pairs],
                    full_pass_due=np.array(self.full_pass_due, dtype=np.bool_),
                    solved_again=np.array(self.n_solved_again, dtype=np.int64))

    def restore_kept_contacts(self, state: dict[str, np.ndarray]) -> None:
        """Put back what ``kept_contacts`` gave (after the coordinates and ``restore_pairs``,
        which sized the buffers)."""
        # A step without a full pass reads the rotations of the last step's end.
        update_rotations(self.q, self.rot, self.rot_angle)
        nc = len(state["contact_i"])
        for name in self.KEPT_CONTACT_FIELDS:
            getattr(self.contacts, name)[:nc] = state[f"contact_{name}"]
        self.n_contacts = nc
        # A checkpoint of before distant contacts has no flags: they are set from the gaps.
        self._index_contacts(state.get("contact_distant"))
        self.q_narrow[:] = state["q_narrow"]
        self.full_pass_due = bool(state["full_pass_due"])
        if "pair_ref" in state:
            self.pair_ref[: self.broad.n_pairs] = state["pair_ref"]
        else:
            self.full_pass_due = True  # a checkpoint of before the pairs' poses: collide all
        self.n_solved_again = int(state.get("solved_again", 0))  # a checkpoint of before: 0
        self.partial_pass_due = False
        if not self.full_pass_due:
            self._mark_moved()  # what the step before the checkpoint marked

    def _rebuild_pairs(self) -> None:
        """A new Verlet list, the warm-start slots carried over to its pairs."""
        broad = self.broad
        old_key = broad.pair_key.copy()
        n_old = broad.n_pairs
        old_feature = self.slot_feature.copy()
        old_r = self.slot_r.copy()
        broad.rebuild(self.q, self.radius_bound, self.wall_normal, self.wall_active)
        if 2 * broad.pair_i.shape[0] > self.slot_feature.shape[0]:
            self._grow_contacts(broad.pair_i.shape[0])
        remap_slots(old_key, n_old, old_feature, old_r, broad.pair_key, broad.n_pairs,
                    self.slot_feature, self.slot_r)

    # -- measures -----------------------------------------------------------------------------

    def kinetic_energy(self) -> float:
        return float(kinetic_energy(self.v, self.inv_m, self.n_bodies))

    def wall_forces(self) -> np.ndarray:
        """Force of each wall on the grains over the last step, Σ (r_n n + r_t t) / h: (W, 2)."""
        nc = self.n_contacts
        c = self.contacts
        on_wall = c.i[:nc] >= self.n_bodies
        walls = c.i[:nc][on_wall] - self.n_bodies
        n = c.normal[:nc][on_wall]
        r = c.r[:nc][on_wall]
        fx = r[:, 0] * n[:, 0] - r[:, 1] * n[:, 1]
        fy = r[:, 0] * n[:, 1] + r[:, 1] * n[:, 0]
        force = np.zeros((self.n_walls, 2))
        force[:, 0] = np.bincount(walls, weights=fx, minlength=self.n_walls)
        force[:, 1] = np.bincount(walls, weights=fy, minlength=self.n_walls)
        return force / self.params.dt

    def wall_normal_forces(self) -> np.ndarray:
        """Normal force of each wall on the grains over the last step (compression > 0): (W,)."""
        return np.einsum("wk,wk->w", self.wall_forces(), self.wall_normal)

    def box_size(self) -> tuple[float, float]:
        """(width, height) between the left/right and bottom/top walls of a four-wall box."""
        nb = self.n_bodies
        return (float(self.q[nb + WALL_RIGHT, 0] - self.q[nb + WALL_LEFT, 0]),
                float(self.q[nb + WALL_TOP, 1] - self.q[nb + WALL_BOTTOM, 1]))

    def bodies(self) -> Bodies:
        """The grains' current state as a Bodies container (copies)."""
        nb = self.n_bodies
        return Bodies(kind=self.kind.copy(), center=self.q[:nb, :2].copy(),
                      angle=self.q[:nb, 2].copy(), velocity=self.v[:nb, :2].copy(),
                      omega=self.v[:nb, 2].copy(), mass=self.mass.copy(),
                      inertia=self.inertia.copy(), radius_eq=self.radius_eq.copy(),
                      radius_bound=self.radius_bound.copy(),
                      vertex_offsets=self.vertex_offsets.copy(), vertices=self.vertices.copy())

    def walls(self) -> Walls:
        nb = self.n_bodies
        return Walls(point=self.q[nb:, :2].copy(), normal=self.wall_normal.copy(),
                     velocity=self.wall_velocity.copy(), active=self.wall_active.copy())


def no_bonds() -> BondSet:
    """A BondSet of no interaction."""
    z = np.zeros(0)
    zi = np.zeros(0, dtype=np.int64)
    return BondSet(i=zi, j=zi, pair=zi, point_i=np.zeros((0, 2)), point_j=np.zeros((0, 2)),
                   l0=z, S=z, kn=z, kt=z, cn=z, ct=z, dn_max=z, dt_max=z)
