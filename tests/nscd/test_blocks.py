"""The two-block order of the Gauss–Seidel sweep: groups that share no body, and the same bits
whether the blocks are swept on one thread or two."""

import numba
import numpy as np
import pytest

from granfrac.nscd.blocks import N_GROUPS, SHARED, group_interactions, split_bodies
from contacts_only import contact_frames, solve_contacts
from granfrac.nscd.solver import PARALLEL_SWEEP_SIZE


def lattice_problem(side: int, seed: int = 0):
    """Discs of unit diameter on a side × side square lattice resting on a wall (last row), each
    touching its right and upper neighbours, all pushed together by random free velocities."""
    rng = np.random.default_rng(seed)
    n = side * side
    x, y = np.meshgrid(np.arange(side, dtype=float), np.arange(side, dtype=float) + 0.5)
    centre = np.column_stack([x.ravel(), y.ravel()])
    pairs = [(k, k + 1) for k in range(n) if (k + 1) % side]
    pairs += [(k, k + side) for k in range(n - side)]
    pairs += [(n, k) for k in range(side)]  # the wall row n below the first row
    c_i = np.array([a for a, _ in pairs], dtype=np.int64)
    c_j = np.array([b for _, b in pairs], dtype=np.int64)
    rows = np.vstack([centre, [0.0, 0.0]])
    normal = np.where((c_j - c_i == 1)[:, None], [1.0, 0.0], [0.0, 1.0])
    point = rows[c_j] - 0.5 * normal
    c_ri = np.ascontiguousarray(point - rows[c_i])
    c_rj = np.ascontiguousarray(point - rows[c_j])
    inv_m = np.zeros((n + 1, 3))
    inv_m[:n] = [1.0, 1.0, 8.0]
    frame, c_w = contact_frames(c_i, c_j, c_ri, c_rj, normal, inv_m)
    v = np.zeros((n + 1, 3))
    v[:n] = 0.01 * rng.standard_normal((n, 3))
    return dict(v=v, inv_m=inv_m, centres=rows, c_i=c_i, c_j=c_j, frame=frame, c_w=c_w,
                mu=np.full(len(pairs), 0.3), unmin=np.zeros(len(pairs)))


def solve(p, threads: int):
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        return solve_contacts(p, tol=1e-4, max_iter=60)
    finally:
        numba.set_num_threads(previous)


def test_split_halves_the_grains_and_leaves_the_walls_out():
    x = np.array([3.0, 0.0, 2.0, 1.0, 9.0])
    assert split_bodies(x, 4, 5).tolist() == [1, 0, 1, 0, -1]


def test_groups_are_stable_and_share_no_body():
    p = lattice_problem(12)
    nc = len(p["c_i"])
    order, start = np.zeros(nc, dtype=np.int64), np.zeros(N_GROUPS + 1, dtype=np.int64)
    n_rows = len(p["v"])
    label = split_bodies(p["centres"][:, 0], n_rows - 1, n_rows)
    group_interactions(nc, p["c_i"], p["c_j"], label, np.zeros(nc, dtype=np.bool_), order,
                       start)
    assert sorted(order) == list(range(nc)) and start[0] == 0 and start[-1] == nc
    bodies = []
    for g in range(N_GROUPS):
        members = order[start[g]:start[g + 1]]
        assert np.all(np.diff(members) > 0)  # stored order kept within a group
        if g == SHARED:
            ends = zip(label[p["c_i"][members]], label[p["c_j"][members]])
            assert all(a != b or a < 0 for a, b in ends)
        else:
            assert np.all(label[p["c_i"][members]] == g)
            assert np.all(label[p["c_j"][members]] == g)
            bodies.append(set(p["c_i"][members]) | set(p["c_j"][members]))
    assert not bodies[0] & bodies[1]
    assert start[1] == pytest.approx(start[2] - start[1], rel=0.05)  # balanced blocks


def test_skipped_interactions_leave_the_order():
    """Broken cohesive interactions are left out: the others keep their groups and order."""
    p = lattice_problem(12)
    nc = len(p["c_i"])
    n_rows = len(p["v"])
    label = split_bodies(p["centres"][:, 0], n_rows - 1, n_rows)
    every, start = np.zeros(nc, dtype=np.int64), np.zeros(N_GROUPS + 1, dtype=np.int64)
    group_interactions(nc, p["c_i"], p["c_j"], label, np.zeros(nc, dtype=np.bool_), every,
                       start)
    skip = np.arange(nc) % 3 == 0
    order, kept_start = np.zeros(nc, dtype=np.int64), np.zeros(N_GROUPS + 1, dtype=np.int64)
    group_interactions(nc, p["c_i"], p["c_j"], label, skip, order, kept_start)
    assert kept_start[-1] == nc - skip.sum()
    for g in range(N_GROUPS):
        expected = [k for k in every[start[g]:start[g + 1]] if not skip[k]]
        assert order[kept_start[g]:kept_start[g + 1]].tolist() == expected


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two threads")
def test_two_threads_give_the_same_bits_as_one():
    p = lattice_problem(48)
    assert len(p["c_i"]) >= PARALLEL_SWEEP_SIZE  # the two-thread path
    v1, r1, sweeps1 = solve(p, 1)
    v2, r2, sweeps2 = solve(p, 2)
    assert sweeps1 == sweeps2  # 60: a 48-disc column needs far more sweeps than that
    assert np.array_equal(r1, r2) and np.array_equal(v1, v2)
    assert r1[:, 0].max() > 0.0  # the contacts did push
