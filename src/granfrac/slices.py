"""Fixed slices of a range of rows, for the kernels that share a loop between two threads.

A kernel that sums over its rows (the step's energies, the contacts' work) or shares its loop
between threads (the narrow phase) runs over a fixed number of slices, each in row order, one
slice at a time on a thread; ``add_slices`` then adds the slices' sums in order. The slices do
not depend on the number of threads, so a result has the same bits on one thread or two.
"""

from __future__ import annotations

from granfrac.jit import njit

N_SLICES = 64


@njit(cache=True, inline="always")
def slice_bounds(s, n_rows):
    """Rows [first, last) of slice s of n_rows."""
    size = (n_rows + N_SLICES - 1) // N_SLICES
    return s * size, min(n_rows, (s + 1) * size)


@njit(cache=True)
def add_slices(sums, out):
    """out[m] = Σ_s sums[s, m], the slices in order. sums (N_SLICES, M), out (M,)."""
    out[:] = 0.0
    for s in range(N_SLICES):
        for m in range(out.shape[0]):
            out[m] += sums[s, m]
