"""The stress–strain curve's peak and the two measures of how quasi-static a test was."""

import numpy as np
import pytest

from granfrac.curve import (QUASI_STATIC_LIMIT, quasi_static_mismatch, quasi_static_warning,
                            tidy_below, wall_imbalance)


def skewed(sigma, skew) -> dict:
    """Wall stresses σ (1 ± skew): they differ by 2 skew σ."""
    sigma, skew = np.asarray(sigma), np.asarray(skew)
    return {"stress_top": sigma * (1 + skew), "stress_bottom": sigma * (1 - skew)}


def test_quasi_static_mismatch_ignores_records_below_ten_percent_of_the_peak():
    sigma = np.array([0.01, 0.05, 0.5, 1.0, 0.3])
    skew = np.array([0.9, 0.9, 0.02, 0.03, 0.5])  # large before 10% and after the peak only
    assert quasi_static_mismatch(skewed(sigma, skew)) == pytest.approx(0.06, rel=1e-12)


def test_wall_imbalance_is_relative_to_the_peak_and_ignores_after_it():
    sigma = np.array([0.01, 0.5, 1.0, 0.3])
    skew = np.array([0.9, 0.04, 0.01, 0.5])
    # Against the peak: 2 × 0.9 × 0.01 = 0.018, 2 × 0.04 × 0.5 = 0.04, 0.02; after it: ignored.
    assert wall_imbalance(skewed(sigma, skew)) == pytest.approx(0.04, rel=1e-12)
    # Against each record's own stress, the same records give 0.08 (the seating one left out).
    assert quasi_static_mismatch(skewed(sigma, skew)) == pytest.approx(0.08, rel=1e-12)


def test_no_positive_stress_gives_no_measure_and_no_warning():
    series = skewed(np.zeros(4), np.zeros(4))
    assert wall_imbalance(series) is None and quasi_static_mismatch(series) is None
    assert quasi_static_warning(series, 1e-4) is None
    assert wall_imbalance(skewed([], [])) is None


@pytest.mark.parametrize("value, tidy", [(8.3e-6, 5e-6), (2e-5, 2e-5), (1.99e-5, 1e-5),
                                         (4.2e-3, 2e-3), (1.0, 1.0), (9.99e-7, 5e-7)])
def test_tidy_below_rounds_down_to_one_two_or_five(value, tidy):
    assert tidy_below(value) == tidy


def rising(imbalance: float) -> dict:
    """A linear rise to the peak at record 100, then a drop; the walls differ by ``imbalance`` of
    the peak stress at the peak, in proportion to the stress before it."""
    sigma = np.concatenate([np.linspace(0.0, 1e-3, 101), [4e-4]])
    return skewed(sigma, np.full(sigma.size, imbalance / 2))


def test_a_test_within_the_limit_is_not_warned_about():
    assert wall_imbalance(rising(0.049)) == pytest.approx(0.049, rel=1e-12)
    assert quasi_static_warning(rising(0.049), 5e-5) is None


def test_a_test_beyond_the_limit_is_warned_about_with_a_slower_speed():
    warning = quasi_static_warning(rising(0.137), 5e-5)
    assert "13.7% of the peak stress" in warning
    assert f"more than {QUASI_STATIC_LIMIT:.0%}" in warning
    # 5e-5 × 0.05 / 0.137 = 1.8e-5, rounded down to 1e-5; and said to be an estimate.
    assert "loading.velocity = 5e-05" in warning and "loading.velocity <= 1e-05" in warning
    assert "estimate" in warning
    assert quasi_static_warning(rising(0.051), 5e-5) is not None
