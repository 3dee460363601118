"""The Gauss–Seidel sweep on hyperstatic problems solved by an independent NSCD library.

The problems (tests/nscd/oracles, with their provenance in the README there) give discs,
contacts, free velocities and the Delassus operator; the engine's sweep must reach the oracles'
natural-map residual (1e-10).
Impulses are not compared: the packing is hyperstatic, so the solution is not unique.
"""

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from contacts_only import contact_frames, solve_contacts
from granfrac.nscd.residual import natural_map_residual

ORACLES = Path(__file__).resolve().parent / "oracles"


def _load(name):
    """The oracle problem ``name``: a missing file is an error, not a skip (they are data)."""
    return np.load(ORACLES / name)


def _engine_problem(data):
    """The oracle's contacts as the engine's interaction arrays (the wall is one extra row)."""
    pos = data["pos"]
    n = pos.shape[0]
    contacts = data["contacts"]
    nc = contacts.shape[0]
    a = contacts[:, 0].astype(np.int64)
    b = contacts[:, 1].astype(np.int64)
    c_i = np.where(a < 0, n, a)
    c_j = b
    normal = np.ascontiguousarray(contacts[:, 2:4])
    point = contacts[:, 4:6]
    centres = np.vstack([pos, [0.0, 0.0]])
    c_ri = np.ascontiguousarray(point - centres[c_i])
    c_rj = np.ascontiguousarray(point - centres[c_j])
    inv_m = np.zeros((n + 1, 3))
    inv_m[:n] = data["minv"].reshape(n, 3)
    v = np.zeros((n + 1, 3))
    v[:n] = data["vfree"].reshape(n, 3)
    frame, c_w = contact_frames(c_i, c_j, c_ri, c_rj, normal, inv_m)
    return dict(v=v, inv_m=inv_m, centres=centres, nc=nc, c_i=c_i, c_j=c_j, frame=frame,
                c_w=c_w, mu=np.ascontiguousarray(data["mu"]), unmin=np.zeros(nc))


def _operator(data):
    if "W" in data.files and data["W"].ndim == 2:
        return data["W"]
    return sp.csc_matrix((data["W_data"], data["W_indices"], data["W_indptr"]),
                         shape=tuple(data["W_shape"]))


@pytest.mark.parametrize("name", ["fc2d_hex_106.npz", "fc2d_hex_2072.npz"])
def test_delassus_blocks_match_the_oracle_operator(name):
    data = _load(name)
    p = _engine_problem(data)
    W = _operator(data)
    W = W.toarray() if sp.issparse(W) else W
    diag = np.array([[W[2 * c, 2 * c], W[2 * c, 2 * c + 1], W[2 * c + 1, 2 * c + 1]]
                     for c in range(p["nc"])])
    np.testing.assert_allclose(p["c_w"], diag, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("name", ["fc2d_hex_106.npz", "fc2d_hex_2072.npz"])
def test_gauss_seidel_reaches_the_oracle_residual(name):
    data = _load(name)
    p = _engine_problem(data)
    q = data["q"]
    W = _operator(data)
    oracle = natural_map_residual(W, q, data["r"], data["mu"])
    assert oracle < 2e-10
    _, r, sweeps = solve_contacts(p, tol=1e-13, max_iter=20000)
    residual = natural_map_residual(W, q, r.reshape(-1), data["mu"])
    assert residual <= max(oracle, 1e-10), (residual, sweeps)
    assert sweeps < 20000


@pytest.mark.parametrize("name", ["fc2d_hex_106.npz", "fc2d_hex_2072.npz"])
def test_velocity_criterion_bounds_the_natural_map_residual(name):
    """The velocity stop test (solver.criterion) on the oracles: its tolerance bounds the
    natural-map residual from 1e-4 down (measured 0.56–0.94 tol), the residual falls with it,
    and a tight one reaches the oracle's."""
    data = _load(name)
    p = _engine_problem(data)
    W = _operator(data)
    residuals = []
    for tol in (1e-4, 1e-6, 1e-8, 1e-10):
        _, r, sweeps = solve_contacts(p, tol=tol, max_iter=20000, criterion="velocity")
        residual = natural_map_residual(W, data["q"], r.reshape(-1), data["mu"])
        assert residual <= tol, (tol, residual, sweeps)
        residuals.append(residual)
    assert residuals == sorted(residuals, reverse=True)
    _, r, _ = solve_contacts(p, tol=1e-13, max_iter=20000, criterion="velocity")
    oracle = natural_map_residual(W, data["q"], data["r"], data["mu"])
    assert natural_map_residual(W, data["q"], r.reshape(-1), data["mu"]) <= max(oracle, 1e-10)
