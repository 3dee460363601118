"""The stress–strain curve of a compression test, from load.h5's series: the axial stress, its
peak, and the two measures of how far the test is from quasi-static.

The load stage and the report share these, so that the warning at the end of a load run and
the one in summary.json say the same thing. Both measures compare the stresses on the top and
bottom walls up to the peak, as the paper does to check quasi-static loading (§3.2):

- ``quasi_static_mismatch`` (summary.json, DESIGN §5): the largest |σ_top − σ_bottom| / σ, each
  record against its own stress, over the records above SEATING_SHARE of the peak. It tells how
  well the two walls agree at any stage of the loading.
- ``wall_imbalance``: the largest |σ_top − σ_bottom| / σ_peak, against the peak stress. A run
  whose imbalance exceeds QUASI_STATIC_LIMIT is warned about: at that speed the walls' forces
  differ by more than 5% of the strength that the test measures. Against the peak, the first
  records, where a small force divided by a small stress gives a large ratio, weigh nothing.
"""

from __future__ import annotations

import math

import numpy as np

# Before the peak, the walls may differ by this share of the peak stress for the test to count
# as quasi-static.
QUASI_STATIC_LIMIT = 0.05
# Below this share of the peak stress, the ratio of quasi_static_mismatch is dominated by the
# first contacts and means little.
SEATING_SHARE = 0.10


def axial_stress(series: dict) -> np.ndarray:
    """(R,) mean of the top and bottom wall stresses of each record (compression positive)."""
    return 0.5 * (np.asarray(series["stress_top"]) + np.asarray(series["stress_bottom"]))


def peak_index(stress: np.ndarray) -> int:
    """Index of the first record of largest stress."""
    return int(np.argmax(stress))


def _up_to_peak(series: dict) -> tuple[np.ndarray, np.ndarray, float]:
    """(|σ_top − σ_bottom|, σ) of the records up to the peak (included), and the peak stress."""
    stress = axial_stress(series)
    head = slice(0, peak_index(stress) + 1)
    gap = np.abs(np.asarray(series["stress_top"])[head]
                 - np.asarray(series["stress_bottom"])[head])
    return gap, stress[head], float(stress[head][-1])


def quasi_static_mismatch(series: dict) -> float | None:
    """Largest |σ_top − σ_bottom| / σ over the records up to the peak where σ > SEATING_SHARE of
    the peak; None when no record qualifies (no positive stress)."""
    if np.size(series["stress_top"]) == 0:
        return None
    gap, sigma, peak = _up_to_peak(series)
    keep = sigma > SEATING_SHARE * peak
    if peak <= 0 or not keep.any():
        return None
    return float(np.max(gap[keep] / sigma[keep]))


def wall_imbalance(series: dict) -> float | None:
    """Largest |σ_top − σ_bottom| / σ_peak over the records up to the peak; None without a
    positive peak."""
    if np.size(series["stress_top"]) == 0:
        return None
    gap, _, peak = _up_to_peak(series)
    return float(gap.max() / peak) if peak > 0 else None


def tidy_below(value: float) -> float:
    """The largest 1, 2 or 5 × 10^k not above ``value`` (> 0)."""
    exponent = math.floor(math.log10(value))
    # The product guards against 2e-5 / 1e-5 coming out as 1.9999999999999998.
    mantissa = max(m for m in (1, 2, 5, 10) if m <= value / 10.0**exponent * (1 + 1e-12))
    return float(f"{mantissa}e{exponent}")


def quasi_static_warning(series: dict, velocity: float) -> str | None:
    """The warning for a test loaded too fast at ``velocity`` (loading.velocity), or None.

    The speed it suggests assumes that the walls' difference scales with the speed, as the
    inertial and viscous forces that make it do: ``velocity`` × QUASI_STATIC_LIMIT / imbalance,
    rounded down to a tidy value.
    """
    imbalance = wall_imbalance(series)
    if imbalance is None or imbalance <= QUASI_STATIC_LIMIT:
        return None
    speed = tidy_below(velocity * QUASI_STATIC_LIMIT / imbalance)
    return (f"the top and bottom wall stresses differ by up to {imbalance:.1%} of the peak "
            f"stress before the peak (more than {QUASI_STATIC_LIMIT:.0%}): the test is not "
            f"quasi-static at loading.velocity = {velocity:g}; use loading.velocity <= "
            f"{speed:g} (an estimate, which takes the difference to scale with the speed), "
            f"and with the impulse stop test solver.tol <= loading.velocity")
