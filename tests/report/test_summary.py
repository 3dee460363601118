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
from granfrac.report.summary import (AT_PEAK_SHARE, CONTACT_STATE_ATTRS, JUST_BEFORE_SHARE,
                                     select_stages, summarize)

SUMMARY_KEYS = {"n_particles", "solid_fraction", "coordination", "young_modulus", "peak_stress",
                "peak_strain", "broken_fraction_at_peak", "broken_fraction_final", "steps",
                "wall_time_s", "quasi_static_mismatch", "solver", "young_modulus_fit",
                "contact_state", "affine_modulus", "warnings", "test", "fragments", "bursts"}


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
    # A load.h5 without a test kind is the uniaxial test's: its strength is the peak stress.
    assert summary["test"] == {"kind": "uniaxial", "strength": summary["peak_stress"]}
    assert set(summary["young_modulus_fit"]) == {"strain_min", "strain_max", "r2", "n_points",
                                                 "rule"}
    flat = _flat(summary)
    for key, value in reported_run.expected.items():
        # The synthetic curve is exact in the fit window and at the peak; the tolerance only
        # absorbs rounding of the least-squares solve and of the HDF5 round trip.
        assert flat[key] == pytest.approx(value, rel=1e-9), key
    assert isinstance(summary["steps"], int)
    assert isinstance(summary["solver"]["non_converged_steps"], int)
    # Walls within 4% of the peak stress: quasi-static. A bonds.h5 without the contact state.
    assert summary["warnings"] == []
    assert summary["contact_state"] == dict.fromkeys(CONTACT_STATE_ATTRS)
    assert summary["affine_modulus"] is None


def unsteady_summary(run) -> dict:
    return json.loads((run.path / "report" / "summary.json").read_text())


def test_summary_json_copies_the_contact_state_from_bonds_h5(unsteady_report):
    summary = unsteady_summary(unsteady_report.run)
    expected = unsteady_report.run.expected
    assert summary["contact_state"] == {key: expected[f"contact_state.{key}"]
                                        for key in CONTACT_STATE_ATTRS}


def test_report_warns_of_a_test_loaded_too_fast_in_summary_json_and_on_stderr(unsteady_report):
    summary = unsteady_summary(unsteady_report.run)
    mismatch = unsteady_report.run.expected["quasi_static_mismatch"]
    assert summary["quasi_static_mismatch"] == pytest.approx(mismatch, rel=1e-9)
    (warning,) = summary["warnings"]
    assert f"{mismatch:.1%} of the peak stress" in warning
    # 2e-5 (the default speed) × 0.05 / 0.12 = 8.3e-6, rounded down to 5e-6.
    assert "loading.velocity = 2e-05" in warning and "loading.velocity <= 5e-06" in warning
    assert f"warning: {warning}" in unsteady_report.output.splitlines()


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


def test_stages_are_the_snapshots_in_their_windows_with_their_stress(synthetic_run):
    load = read_load(synthetic_run.path / "load.h5")
    stages = select_stages(load.series, load.snapshots)
    # Snapshots at 0.25, 0.9 and 1.0 of the peak strain and at the end (1.6).
    assert [stage.snapshot for stage in stages] == [0, 1, 2, 3]
    assert [stage.label for stage in stages] == ["I", "II", "III", "IV"]
    assert [stage.share for stage in stages] == pytest.approx([0.25, 0.9, 1.0, 1.6], rel=1e-12)
    for stage, record in zip(stages, synthetic_run.snapshot_records):
        assert stage.strain == pytest.approx(synthetic_run.strain[record], rel=1e-12)
        assert stage.stress == pytest.approx(synthetic_run.stress[record], rel=1e-12)


class _Snap:
    def __init__(self, step: int, strain: float):
        self.step, self.strain = step, strain


PEAK_RECORD = 439


def rise_and_drop(drop_to: float = 0.0):
    """485 records, every 10 steps, of strain 1e-5 apart: the stress rises as the strain up to
    the peak at record PEAK_RECORD, then falls at once to ``drop_to`` × the peak."""
    strain = 1e-5 * np.arange(485)
    stress = np.where(np.arange(485) <= PEAK_RECORD, strain, drop_to * strain[PEAK_RECORD])
    return {"step": 10.0 * np.arange(485), "strain": strain, "stress_top": stress,
            "stress_bottom": stress}


def snapshots_at(series, records) -> list[_Snap]:
    """Snapshots taken at ``records``."""
    return [_Snap(int(series["step"][r]), float(series["strain"][r])) for r in records]


def assert_truthful(stages, series, snapshots) -> None:
    """Each stage shown lies where its name says, its share is its strain / the peak strain,
    and no two stages share a snapshot."""
    stress = 0.5 * (series["stress_top"] + series["stress_bottom"])
    peak = int(np.argmax(stress))
    peak_step, peak_strain, peak_stress = series["step"][peak], series["strain"][peak], stress[peak]
    shown = [stage for stage in stages if stage.snapshot is not None]
    assert len({stage.snapshot for stage in shown}) == len(shown)
    for stage in shown:
        snap = snapshots[stage.snapshot]
        assert stage.share == pytest.approx(snap.strain / peak_strain, rel=1e-12)
        before, after = snap.step < peak_step, snap.step > peak_step
        in_window = {
            "I": before,
            "II": before and stage.share >= JUST_BEFORE_SHARE,
            "III": (abs(stage.share - 1) <= AT_PEAK_SHARE
                    and stage.stress >= (1 - AT_PEAK_SHARE) * peak_stress),
            "IV": after,
        }[stage.label]
        assert in_window, stage


def test_coarse_snapshots_leave_out_the_peak_rather_than_mislabel_one():
    """As a short run writes them: every 1000 steps, and at the stop after the peak. The nearest
    snapshot to the peak is at 0.91 of its strain: it is (II), not (III), and no snapshot is
    after the peak but the last."""
    series = rise_and_drop()
    snapshots = snapshots_at(series, [100, 200, 300, 400, 484])
    stages = select_stages(series, snapshots)
    assert [stage.snapshot for stage in stages] == [1, 3, None, 4]
    assert [round(stage.share, 3) for stage in stages if stage.share] == [0.456, 0.911, 1.103]
    assert stages[2].window == f"within {AT_PEAK_SHARE:.0%} of the peak"
    assert_truthful(stages, series, snapshots)


def test_the_snapshot_at_the_peak_record_is_stage_three():
    series = rise_and_drop()
    snapshots = snapshots_at(series, [100, 200, 300, 400, PEAK_RECORD, 484])
    stages = select_stages(series, snapshots)
    assert [stage.snapshot for stage in stages] == [1, 3, 4, 5]
    assert stages[2].share == 1.0 and stages[2].stress == pytest.approx(4.39e-3)
    assert_truthful(stages, series, snapshots)


def test_a_snapshot_just_after_a_sudden_drop_is_not_at_the_peak():
    """1% past the peak strain, but the stress has fallen to 60%: after the peak, not at it."""
    series = rise_and_drop(drop_to=0.6)
    snapshots = snapshots_at(series, [200, PEAK_RECORD + 4])
    stages = select_stages(series, snapshots)
    assert [stage.snapshot for stage in stages] == [0, None, None, 1]
    assert_truthful(stages, series, snapshots)


def test_stages_stay_truthful_whatever_the_snapshots():
    rng = np.random.default_rng(1)
    series = rise_and_drop(drop_to=0.7)
    for _ in range(200):
        records = rng.choice(485, size=rng.integers(1, 9), replace=False)
        if rng.random() < 0.5:  # as the load stage takes one there
            records = np.union1d(records, [PEAK_RECORD])
        snapshots = snapshots_at(series, np.sort(records))
        assert_truthful(select_stages(series, snapshots), series, snapshots)
