"""Unilateral frictional contacts in the Gauss–Seidel sweep (Moreau 1988, Jean 1999).

Signorini at velocity level on the end-of-step gap (DESIGN Appendix A). With g the gap at the
start of the step and g* = g + h (1 - θ) u_n(v) the predicted gap:

- inelastic (e = 0): if g* > 0 the contact may close but not overlap, u_n⁺ >= -g* / (h θ);
  if g* <= 0 it may not push out, u_n⁺ >= 0 (no energy is created);
- an existing overlap (g* < 0) may be removed at a rate: u_n⁺ >= β (-g*) / (h θ) with the
  ``overlap_relaxation`` β in [0, 1) (0 by default: no push-out velocity, no energy created;
  the pack stage uses a small β so that its packings do not keep the θ-method's impact
  overlaps of up to h (1 - θ) |u_n|);
- Newton restitution (e > 0): the shock acts once free flight would close the gap within the
  step (g + h u_n⁻ <= 0), with u_n⁺ >= -e min(u_n⁻, 0) and no overlap relaxation (a push-out
  velocity that elastic shocks then keep would feed kinetic energy in). For θ = ½ and e = 1
  the end-of-step gap then equals the starting one, so an elastic shock neither gains nor
  loses energy and ends apart. A contact that free flight keeps
  open may still be pushed shut by its neighbours' shocks within the step: it gets the
  inelastic no-overlap bound u_n⁺ >= -max(g*, 0) / (h θ), which free flight satisfies (an
  overlapping pair that separates is only kept from closing further). (Testing
  g* <= 0 instead, Moreau's rule, lets pairs that close in the second half of the step overlap
  by up to h (1 - θ) |u_n|, and dense elastic mixing then piles overlaps up to 0.02 d.)

The bound is written ``u_n⁺ >= un_min``. Coulomb friction |r_t| <= μ r_n, r_t opposing u_t⁺ when sliding.
"""

from __future__ import annotations

from granfrac.contact.persist import advance_contact
from granfrac.jit import njit, prange
from granfrac.nscd.energy import contact_work
from granfrac.nscd.local import (apply_frame_impulse, frame_delassus, frame_velocity,
                                 rows_to_visit, set_frame, unsigned)
from granfrac.slices import N_SLICES, slice_bounds

# Column of a contact row's law that holds its Signorini bound.
UNMIN = 4


@njit(cache=True, parallel=True)
def assemble_contacts(n_contacts, c_order, c_i, c_j, c_normal, c_point, c_gap, c_mu, c_r, q, v,
                      inv_m, h, theta, restitution, relaxation, row_ij, row_frame, row_law,
                      row_r, row_lever):
    """The rows of the contacts at the start of a step, in sweep order: bodies, frame, Delassus
    block, μ, Signorini bound and warm-start impulse of contact c_order[k] in row k.

    The fields of a ContactArrays record (nscd.interactions) by name; q, v: (n_rows, 3)
    start-of-step coordinates and velocities; inv_m (n_rows, 3). (A parallel kernel takes
    arrays, not the record: Numba 0.68 loses some stores of a parallel loop into a record's
    arrays.)
    """
    for k in prange(n_contacts):
        c = unsigned(c_order[k])
        i = unsigned(c_i[c])
        j = unsigned(c_j[c])
        rix = c_point[c, 0] - q[i, 0]
        riy = c_point[c, 1] - q[i, 1]
        rjx = c_point[c, 0] - q[j, 0]
        rjy = c_point[c, 1] - q[j, 1]
        row_ij[k, 0] = i
        row_ij[k, 1] = j
        row_lever[k, 0], row_lever[k, 1], row_lever[k, 2], row_lever[k, 3] = rix, riy, rjx, rjy
        set_frame(row_frame, k, rix, riy, rjx, rjy, c_normal[c, 0], c_normal[c, 1])
        row_law[k, 0], row_law[k, 1], row_law[k, 2] = frame_delassus(inv_m, i, j, row_frame, k)
        row_law[k, 3] = c_mu[c]
        row_r[k, 0] = c_r[c, 0]
        row_r[k, 1] = c_r[c, 1]
        un, _ = frame_velocity(v, i, j, row_frame, k)
        gap = c_gap[c]
        g_star = gap + h * (1.0 - theta) * un
        if restitution > 0.0:
            if gap + h * un <= 0.0:
                unmin = -restitution * min(un, 0.0)
            else:
                unmin = -max(g_star, 0.0) / (h * theta)
        else:
            unmin = -(1.0 if g_star > 0.0 else relaxation) * g_star / (h * theta)
        row_law[k, UNMIN] = unmin


@njit(cache=True)
def coulomb_impulse(u0n, u0t, w_nn, w_nt, w_tt, mu, unmin):
    """Exact solution of one contact's 2D Signorini–Coulomb problem.

    Find r = (r_n, r_t) with u = u0 + W r, u_n >= unmin, r_n >= 0, r_n (u_n - unmin) = 0,
    |r_t| <= μ r_n, and r_t = -μ r_n sign(u_t) when u_t != 0. u0 is the local velocity without
    this contact's impulse. Tried in order: open, stick, slide either way (the laws of the three
    cases are exclusive for a positive definite W, so the first admissible one is the answer).
    """
    if u0n >= unmin:
        return 0.0, 0.0
    dn = unmin - u0n
    det = w_nn * w_tt - w_nt * w_nt
    if det > 0.0:
        rn = (w_tt * dn + w_nt * u0t) / det
        rt = (-w_nt * dn - w_nn * u0t) / det
        if rn >= 0.0 and abs(rt) <= mu * rn:
            return rn, rt
    for s in (1.0, -1.0):
        denom = w_nn - s * mu * w_nt
        if denom > 0.0:
            rn = dn / denom
            ut = u0t + (w_nt - s * mu * w_tt) * rn
            if s * ut >= 0.0:
                return rn, -s * mu * rn
    # Degenerate W (a wall against a wall, a massless point): diagonal projection.
    rn = dn / w_nn if w_nn > 0.0 else 0.0
    return rn, 0.0


@njit(cache=True)
def sweep_contacts(contacts, first, last, v, inv_m, marks_in, marks_out, level2, local):
    """One Gauss–Seidel pass over the rows first:last of ``contacts`` (ContactArrays), local or
    full and marking bodies as ``bonds.sweep_bonds`` does; return (Σ|δr|², Σ|r|², rows
    visited) for the stop test.

    v (n_rows, 3) holds the current velocities, which include every current impulse.
    """
    ij = contacts.row_ij
    frame = contacts.row_frame
    law = contacts.row_law
    r = contacts.row_r
    change = 0.0
    norm = 0.0
    visit = contacts.row_visit
    end = rows_to_visit(ij, visit, first, last, marks_in, local)
    for m in range(first, end):
        k = unsigned(visit[m] if local else m)
        i = unsigned(ij[k, 0])
        j = unsigned(ij[k, 1])
        unmin = law[k, UNMIN]
        w_nn, w_nt, w_tt = law[k, 0], law[k, 1], law[k, 2]
        un, ut = frame_velocity(v, i, j, frame, k)
        rn_old, rt_old = r[k, 0], r[k, 1]
        u0n = un - w_nn * rn_old - w_nt * rt_old
        u0t = ut - w_nt * rn_old - w_tt * rt_old
        rn, rt = coulomb_impulse(u0n, u0t, w_nn, w_nt, w_tt, law[k, 3], unmin)
        drn = rn - rn_old
        drt = rt - rt_old
        if drn != 0.0 or drt != 0.0:
            apply_frame_impulse(v, inv_m, i, j, frame, k, drn, drt)
            r[k, 0] = rn
            r[k, 1] = rt
        d2 = drn * drn + drt * drt
        if d2 > level2:
            marks_out[i] = marks_out[j] = 1
        change += d2
        norm += rn * rn + rt * rt
    return change, norm, end - first


@njit(cache=True, parallel=True)
def end_contacts(n_contacts, c_order, row_ij, row_frame, row_lever, row_r, c_r, c_normal,
                 c_point, c_gap, v_start, v, v_mean, theta, h, n_bodies, advance, sums):
    """End of step for every contact (the rows of assemble_contacts): its solved impulse back to
    c_r (in pair order); its work over the step (nscd.energy), summed by slice of the rows
    (granfrac.slices) into sums (N_SLICES, 3) as (D_friction, D_shocks, W_walls); and, if
    ``advance``, its point moved with its bodies for the next step (contact.persist, v_mean
    the θ-mean velocities). The other arrays are fields of ContactArrays (nscd.interactions)."""
    for s in prange(N_SLICES):
        friction = shocks = walls = 0.0
        first, last = slice_bounds(s, n_contacts)
        for m in range(first, last):
            k = unsigned(m)
            c = unsigned(c_order[k])
            c_r[c, 0] = row_r[k, 0]
            c_r[c, 1] = row_r[k, 1]
            d_friction, d_shocks, w_walls = contact_work(k, row_ij, row_frame, row_r, v_start,
                                                         v, theta, n_bodies)
            friction += d_friction
            shocks += d_shocks
            walls += w_walls
            if advance:
                advance_contact(k, c, row_ij, row_frame, row_lever, c_normal, c_point, c_gap,
                                v_mean, n_bodies, h)
        sums[s, 0] = friction
        sums[s, 1] = shocks
        sums[s, 2] = walls
