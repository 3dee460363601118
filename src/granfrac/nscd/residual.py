"""Natural-map residual of a 2D frictional contact problem (the shared oracles' measure).

With u = W r + q and, per contact, the De Saxcé velocity û = (u_n + μ|u_t|, u_t), the Coulomb
cone K = {|r_t| <= μ r_n} and P_K the Euclidean projection on it:

    error = ‖r - P_K(r - û)‖₂ / max(‖r‖, ‖u‖, ‖q‖).

It is zero exactly at a solution of Signorini–Coulomb, whatever the solver.
"""

from __future__ import annotations

import numpy as np


def project_on_cone(x: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Projection of rows x = (x_n, x_t) on the 2D cones |x_t| <= μ x_n. x: (nc, 2)."""
    xn, xt = x[:, 0], x[:, 1]
    out = np.zeros_like(x)
    inside = np.abs(xt) <= mu * xn
    out[inside] = x[inside]
    boundary = ~inside & (mu * np.abs(xt) > -xn)
    s = (mu[boundary] * np.abs(xt[boundary]) + xn[boundary]) / (mu[boundary] ** 2 + 1.0)
    out[boundary, 0] = s
    out[boundary, 1] = mu[boundary] * s * np.sign(xt[boundary])
    return out


def natural_map_residual(W, q: np.ndarray, r: np.ndarray, mu: np.ndarray) -> float:
    """Relative natural-map residual of impulses r (2nc,) for u = W r + q (W dense or sparse)."""
    u = W @ r + q
    uu = u.reshape(-1, 2)
    rr = r.reshape(-1, 2)
    u_hat = np.column_stack([uu[:, 0] + mu * np.abs(uu[:, 1]), uu[:, 1]])
    error = np.linalg.norm(rr - project_on_cone(rr - u_hat, mu))
    scale = max(np.linalg.norm(r), np.linalg.norm(u), np.linalg.norm(q))
    return float(error / scale) if scale > 0 else float(error)
