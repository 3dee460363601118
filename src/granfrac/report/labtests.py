"""The numbers of each laboratory test (stages.labtests), from load.h5: summary.json's ``test``.

- uniaxial: the strength (UCS) is the peak of the axial stress;
- brazilian: the platen force F = σ_t π D / 2 (the series store σ_t = 2F / (πD)), its peak and
  the BTS = 2 F_peak / (π D), the displacement at the peak;
- biaxial: at the peak of the deviator q = σ1 − σ3 (σ3 the prescribed confining stress), σ1, q
  and the volumetric strain; how far the walls' σ3 was from the prescribed one up to the peak
  (``confinement_error``: the median of |σ3,measured / σ3 − 1| over the records once the
  walls first carried σ3, with its largest value); ``peak_at_end`` when the peak is the last
  record (the test stopped before its peak);
  the modulus E_M = the slope of q against the axial strain and Poisson's ratio
  ν = 1 − dε_v/dε over the same window (report.fit's: 10–50% of the peak on the first loading
  branch). In 2D the areal strain is ε_v = ε − ε_l to first order, ε_l the lateral extension,
  so ν = dε_l/dε is the ratio of lateral to axial strain under a growing deviator at fixed σ3.
"""

from __future__ import annotations

import numpy as np

from granfrac.curve import axial_stress, peak_index
from granfrac.report.fit import fit_window, fit_young_modulus


def test_kind(attrs: dict) -> str:
    """The kind of test of a load.h5 (files written before there were others: uniaxial)."""
    return str(attrs.get("test_kind", "uniaxial"))


def deviator(series: dict, confining_stress: float) -> np.ndarray:
    """(R,) q = σ1 − σ3 of a biaxial test's records, σ3 the prescribed confining stress."""
    return np.asarray(series["sigma_1"]) - confining_stress


def test_summary(series: dict, attrs: dict) -> dict:
    """summary.json's ``test``: the kind and the numbers of the module docstring."""
    kind = test_kind(attrs)
    strain = np.asarray(series["strain"])
    if kind == "brazilian":
        diameter = float(attrs["diameter"])
        force = np.asarray(series["force"])
        i = int(np.argmax(force))
        return dict(kind=kind, diameter=diameter, flat_angle=float(attrs["flat_angle"]),
                    n_grains=int(attrs["n_disc_grains"]), peak_force=float(force[i]),
                    tensile_strength=float(2.0 * force[i] / (np.pi * diameter)),
                    peak_displacement=float(strain[i] * diameter))
    if kind == "biaxial":
        sigma_3 = float(attrs["confining_stress"])
        q = deviator(series, sigma_3)
        i = peak_index(q)
        fit = fit_young_modulus(strain, q)
        return dict(kind=kind, confining_stress=sigma_3,
                    sigma_1_peak=float(series["sigma_1"][i]), deviator_peak=float(q[i]),
                    peak_strain=float(strain[i]),
                    volumetric_strain_at_peak=float(series["volumetric_strain"][i]),
                    young_modulus=fit.slope,
                    poisson_ratio=poisson_ratio(strain, series["volumetric_strain"], q),
                    confinement_error=confinement_error(series["sigma_3"][: i + 1], sigma_3),
                    peak_at_end=bool(i == q.size - 1))
    stress = axial_stress(series)
    return dict(kind=kind, strength=float(stress[peak_index(stress)]))


def poisson_ratio(strain, volumetric_strain, stress) -> float | None:
    """ν = 1 − dε_v/dε, the slope by least squares over report.fit's window of ``stress``;
    None with fewer than three records in it."""
    mask = fit_window(stress)
    x = np.asarray(strain)[mask]
    if x.size < 3 or np.ptp(x) == 0.0:
        return None
    slope = np.polyfit(x, np.asarray(volumetric_strain)[mask], 1)[0]
    return float(1.0 - slope)


def confinement_error(measured, sigma_3: float) -> dict:
    """{median, max} of |σ3,measured / σ3 − 1| over the records from the first at which the
    walls carried 99% of σ3 (before it they are closing on the sample); nulls without one."""
    share = np.asarray(measured, dtype=np.float64) / sigma_3
    reached = np.flatnonzero(share >= 0.99)
    if reached.size == 0:
        return dict(median=None, max=None)
    error = np.abs(share[reached[0]:] - 1.0)
    return dict(median=float(np.median(error)), max=float(error.max()))
