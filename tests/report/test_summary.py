"""E_M fit rule, summary.json and the choice of stages, against curves with known answers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from granfrac.io.bonds import read_bonds
from granfrac.io.load import read_load
from granfrac.io.pack import read_pack
from granfrac.report.fit import HIGH_SHARE, LOW_SHARE, RULE, fit_window, fit_young_modulus
from granfrac.report.summary import quasi_static_mismatch, select_stages, summarize

SUMMARY_KEYS = {"n_particles", "solid_fraction", "coordination", "young_modulus", "peak_stress",
                "peak_strain", "broken_fraction_at_peak", "broken_fraction_final", "steps",
                "wall_time_s", "quasi_static_mismatch", "solver", "young_modulus_fit"}


def noisy_curve(slope: float, noise: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A pre-peak curve with a known linear part: a stiffening toe (wall seating) up to 6% of
    the peak strain, the line of ``slope`` and then a softening that bends it over to the peak
    at strain 1e-2, and a post-peak drop; Gaussian noise of ``noise`` × the peak stress.

    The toe ends at 6% of the peak strain, where the stress is still well below 10% of the
    peak, and the softening starts at 55% of the peak strain, where the stress is already
    above 50% of the peak: the linear part covers the whole window of the rule.
    """
    peak_strain, toe, knee = 1e-2, 6e-4, 5.5e-3
    strain = np.linspace(0.0, 1.4 * peak_strain, 701)
    # Toe: σ = slope ε² / (2 toe) joins the line σ = slope (ε − toe / 2) with the same slope.
    stress = np.where(strain < toe, slope * strain**2 / (2 * toe), slope * (strain - toe / 2))
    soft = strain > knee
    stress[soft] -= slope * (strain[soft] - knee) ** 2 / (2 * (peak_strain - knee))
    after = strain > peak_strain
    stress[after] = stress[~after][-1] * np.maximum(0.2, 1 - 200 * (strain[after] - peak_strain))
    peak = stress.max()
    rng = np.random.default_rng(seed)
    return strain, stress + noise * peak * rng.standard_normal(strain.size)


def test_fit_recovers_the_slope_of_the_linear_part_through_noise_toe_and_softening():
    slope = 0.42
    strain, stress = noisy_curve(slope, noise=0.005, seed=3)
    fit = fit_young_modulus(strain, stress)
    # About 150 records over a strain range of ~0.0035 with noise 0.5% of the peak: the standard
    # error of the slope is ~0.3% of it; 2% is several standard errors and still tells the rule
    # apart from a fit over everything before the peak (checked below to be > 10% off).
    assert fit.slope == pytest.approx(slope, rel=0.02)
    assert fit.r2 > 0.99
    assert fit.n_points > 100
    i_peak = int(np.argmax(stress))
    naive = np.polyfit(strain[:i_peak], stress[:i_peak], 1)[0]
    assert abs(naive - slope) / slope > 0.10


def test_fit_window_keeps_only_pre_peak_records_between_the_shares():
    strain, stress = noisy_curve(0.3, noise=0.0, seed=0)
    mask = fit_window(stress)
    peak = stress.max()
    assert np.all(stress[mask] >= LOW_SHARE * peak)
    assert np.all(stress[mask] <= HIGH_SHARE * peak)
    assert np.all(np.flatnonzero(mask) < np.argmax(stress))
    # Post-peak records in the same stress range exist and are left out.
    after = np.arange(stress.size) > np.argmax(stress)
    assert np.any(after & (stress > LOW_SHARE * peak) & (stress < HIGH_SHARE * peak))


def test_fit_window_ignores_reloading_after_an_early_drop():
    """A crack before the peak drops the stress into the window again: only the first branch
    is fitted, so E_M stays the initial slope."""
    strain = np.linspace(0.0, 0.01, 201)
    stress = 2.0 * strain
    drop = strain > 0.004  # at 80 % of the way up to the peak, falls back to 0.3 of it
    stress[drop] = 0.3 * 0.008 + 1.0 * (strain[drop] - 0.004)
    fit = fit_young_modulus(strain, stress)
    assert fit.slope == pytest.approx(2.0, rel=1e-9)
    assert fit.strain_max < 0.004


def test_fit_of_an_exact_line_has_unit_r2_and_its_range():
    strain = np.linspace(0.0, 0.01, 101)
    stress = np.where(strain <= 0.008, 0.5 * strain + 1e-4, 0.0)
    fit = fit_young_modulus(strain, stress)
    assert fit.slope == pytest.approx(0.5, rel=1e-10)
    assert fit.intercept == pytest.approx(1e-4, rel=1e-8)
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)
    peak = 0.5 * 0.008 + 1e-4
    assert fit.strain_min == pytest.approx((LOW_SHARE * peak - 1e-4) / 0.5, abs=1e-4)
    assert fit.strain_max == pytest.approx((HIGH_SHARE * peak - 1e-4) / 0.5, abs=1e-4)
    assert fit.summary()["rule"] == RULE


def test_fit_with_too_few_records_is_undefined():
    strain = np.array([0.0, 1e-3, 2e-3, 3e-3])
    stress = np.array([0.0, 0.4, 1.0, 0.2])  # one record in the window
    fit = fit_young_modulus(strain, stress)
    assert fit.slope is None and fit.r2 is None
    assert fit.n_points == 1


def test_quasi_static_mismatch_ignores_records_below_ten_percent_of_the_peak():
    sigma = np.array([0.01, 0.05, 0.5, 1.0, 0.3])
    skew = np.array([0.9, 0.9, 0.02, 0.03, 0.5])  # large before 10% and after the peak only
    series = {"stress_top": sigma * (1 + skew), "stress_bottom": sigma * (1 - skew)}
    assert quasi_static_mismatch(series) == pytest.approx(0.06, rel=1e-12)


def _flat(summary: dict) -> dict:
    """One level of nesting flattened: ``solver.mean_iterations``."""
    flat = {}
    for key, value in summary.items():
        if isinstance(value, dict):
            flat.update({f"{key}.{sub}": item for sub, item in value.items()})
        else:
            flat[key] = value
    return flat


def test_summary_json_has_every_key_with_the_run_s_values(reported_run):
    text = (reported_run.path / "report" / "summary.json").read_text()
    summary = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in JSON"))
    assert set(summary) == SUMMARY_KEYS
    assert set(summary["young_modulus_fit"]) == {"strain_min", "strain_max", "r2", "n_points",
                                                 "rule"}
    flat = _flat(summary)
    for key, value in reported_run.expected.items():
        # The synthetic curve is exact in the fit window and at the peak; the tolerance only
        # absorbs rounding of the least-squares solve and of the HDF5 round trip.
        assert flat[key] == pytest.approx(value, rel=1e-9), key
    assert isinstance(summary["steps"], int)
    assert isinstance(summary["solver"]["non_converged_steps"], int)


def test_summarize_reads_only_files(synthetic_run):
    path = synthetic_run.path
    summary = summarize(read_pack(path / "pack.h5"), read_bonds(path / "bonds.h5"),
                        read_load(path / "load.h5"))
    fit = summary["young_modulus_fit"]
    # Window of the rule on the synthetic curve: linear part from 10% to 50% of the peak.
    peak = synthetic_run.expected["peak_stress"]
    modulus = synthetic_run.expected["young_modulus"]
    step = synthetic_run.strain[1]
    assert fit["strain_min"] == pytest.approx(LOW_SHARE * peak / modulus, abs=step)
    assert fit["strain_max"] == pytest.approx(HIGH_SHARE * peak / modulus, abs=step)
    assert fit["n_points"] == pytest.approx((HIGH_SHARE - LOW_SHARE) * peak / modulus / step,
                                            abs=1)
    assert not math.isnan(summary["quasi_static_mismatch"])


def test_stages_are_the_nearest_snapshots_with_their_stress(synthetic_run):
    load = read_load(synthetic_run.path / "load.h5")
    stages = select_stages(load.series, load.snapshots)
    # Snapshots at 0.25, 0.9, 1.0 of the peak strain and at the end; the targets 0.5, 0.9, 1.0
    # pick snapshots 0, 1 and 2, and the last stage is the last snapshot.
    assert [stage.snapshot for stage in stages] == [0, 1, 2, 3]
    assert [stage.label for stage in stages] == ["I", "II", "III", "IV"]
    for stage, record in zip(stages, synthetic_run.snapshot_records):
        assert stage.strain == pytest.approx(synthetic_run.strain[record], rel=1e-12)
        assert stage.stress == pytest.approx(synthetic_run.stress[record], rel=1e-12)


class _Snap:
    def __init__(self, step: int, strain: float):
        self.step, self.strain = step, strain


def test_coarse_snapshots_still_give_four_distinct_stages_in_order():
    # As a short run writes them: every 1000 steps, and at the stop just after the peak.
    strain = np.linspace(0.0, 4.84e-3, 485)
    series = {"step": 10.0 * np.arange(485), "strain": strain,
              "stress_top": np.where(strain < 4.4e-3, strain, 0.0),
              "stress_bottom": np.where(strain < 4.4e-3, strain, 0.0)}
    snapshots = [_Snap(1000 * k, strain[100 * k]) for k in range(1, 5)] + [_Snap(4840, strain[-1])]
    stages = select_stages(series, snapshots)
    # Snapshots at strains 1, 2, 3, 4 and 4.84 (e-3), peak at 4.39e-3: the nearest to 0.5, 0.9
    # and 1.0 of the peak strain would be snapshots 1, 3 and 3; each stage takes the nearest
    # of the snapshots after the previous one that leave room for the later stages.
    assert [stage.snapshot for stage in stages] == [1, 2, 3, 4]
