"""The macroscopic Young's modulus E_M: slope of the linear part of the stress–strain curve.

The paper (§3.2.3) takes E_M as "the slope of a fit of the linear part of the stress/strain
curve corresponding to the linear elastic regime". The rule below makes that reproducible:

- only records before the peak (the first record of largest stress) are used, so the softening
  after the peak never enters;
- of those, the records whose stress lies between 10% and 50% of the peak stress: the lower
  bound leaves out the first records, where the walls are still seating on the sample and the
  curve may bend; the upper bound leaves out the pre-peak range where bonds start to break and
  the curve bends over;
- a least-squares line σ = E_M ε + b with a free intercept (the strain origin is where the top
  wall started, which need not be where the sample starts to carry load), and its coefficient
  of determination R².

At least three records are needed; with fewer the modulus is undefined and reported as such.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LOW_SHARE = 0.10
HIGH_SHARE = 0.50
MIN_POINTS = 3

RULE = (
    f"least-squares line with free intercept through the records of the first loading branch "
    f"(before the stress first exceeds {HIGH_SHARE:.0%} of the peak) whose stress is at least "
    f"{LOW_SHARE:.0%} of the peak stress"
)


@dataclass(frozen=True)
class ModulusFit:
    """A fitted line σ = slope ε + intercept and the records it was fitted on.

    ``slope`` and ``intercept`` are None, and ``r2`` too, when fewer than ``MIN_POINTS`` records
    lie in the window; ``strain_min`` and ``strain_max`` bound the strains of the fitted records
    (None when there are none).
    """

    slope: float | None
    intercept: float | None
    r2: float | None
    strain_min: float | None
    strain_max: float | None
    n_points: int
    rule: str = RULE

    def summary(self) -> dict:
        """The keys of ``young_modulus_fit`` in summary.json."""
        return {
            "strain_min": self.strain_min,
            "strain_max": self.strain_max,
            "r2": self.r2,
            "n_points": self.n_points,
            "rule": self.rule,
        }


def fit_window(stress: np.ndarray) -> np.ndarray:
    """Mask of the records the rule fits on: the first loading branch, up to the first record
    above HIGH_SHARE of the peak, with stress at least LOW_SHARE of the peak. A drop before the
    peak (a first crack, then reloading) therefore never brings later records into the fit.

    stress : (R,) axial stress per record, compression positive.
    """
    stress = np.asarray(stress, dtype=np.float64)
    if stress.size == 0:
        return np.zeros(0, dtype=bool)
    peak = stress.max()
    end = int(np.argmax(stress > HIGH_SHARE * peak))
    first_branch = np.arange(stress.size) < end
    return first_branch & (stress >= LOW_SHARE * peak)


def fit_young_modulus(strain: np.ndarray, stress: np.ndarray) -> ModulusFit:
    """E_M by the rule of this module.

    strain, stress : (R,) per record; the stress in units of the paste's E, so the slope is
    E_M / E.
    """
    strain = np.asarray(strain, dtype=np.float64)
    stress = np.asarray(stress, dtype=np.float64)
    mask = fit_window(stress)
    x, y = strain[mask], stress[mask]
    n = int(x.size)
    if n == 0:
        return ModulusFit(None, None, None, None, None, 0)
    if n < MIN_POINTS or np.ptp(x) == 0.0:
        return ModulusFit(None, None, None, float(x.min()), float(x.max()), n)
    slope, intercept = np.polyfit(x, y, 1)
    residual = y - (slope * x + intercept)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residual**2)) / ss_tot if ss_tot > 0 else 1.0
    return ModulusFit(float(slope), float(intercept), r2, float(x.min()), float(x.max()), n)
