"""Fragments on constructed bond graphs, bursts on a constructed series, the power-law fit on
samples drawn from a known law."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import zeta

from granfrac.fracture import (MIN_TAIL, BurstTracker, bursts, bursts_from_table,
                               fit_power_law, fragments, power_law_ccdf)


def two_interactions_per_pair(pairs):
    """(i, j) of a 2D bond set: two cohesive interactions per bonded pair."""
    pairs = np.repeat(np.asarray(pairs), 2, axis=0)
    return pairs[:, 0], pairs[:, 1]


def test_a_chain_cut_in_two_gives_two_fragments_of_its_two_parts():
    area = np.arange(1.0, 11.0)  # grain k has area k + 1
    i, j = two_interactions_per_pair([(k, k + 1) for k in range(9)])
    intact = np.ones(i.size, dtype=bool)
    assert fragments(area, i, j, intact).n == 1
    intact[2 * 6] = False  # one of the two interactions of the pair (6, 7): still joined
    assert fragments(area, i, j, intact).n == 1
    intact[2 * 6 + 1] = False  # both: cut between grains 6 and 7
    f = fragments(area, i, j, intact)
    assert f.n == 2
    np.testing.assert_array_equal(f.size, [28.0, 27.0])  # 1+...+7 and 8+9+10
    np.testing.assert_array_equal(f.n_grains, [7, 3])
    np.testing.assert_array_equal(f.label, [0] * 7 + [1] * 3)
    assert f.largest_share == pytest.approx(28 / 55)


def test_a_ring_needs_two_cuts_to_fall_apart():
    n = 12
    area = np.ones(n)
    i, j = two_interactions_per_pair([(k, (k + 1) % n) for k in range(n)])
    intact = np.ones(i.size, dtype=bool)
    intact[[0, 1]] = False  # pair (0, 1)
    assert fragments(area, i, j, intact).n == 1
    intact[[10, 11]] = False  # pair (5, 6)
    f = fragments(area, i, j, intact)
    assert f.n == 2 and list(f.n_grains) == [7, 5]
    assert f.largest_share == pytest.approx(7 / 12)
    np.testing.assert_array_equal(f.label, [0, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0])


def test_all_broken_leaves_every_grain_its_own_fragment():
    area = np.array([3.0, 1.0, 2.0, 5.0])
    i, j = two_interactions_per_pair([(0, 1), (1, 2), (2, 3), (0, 3)])
    f = fragments(area, i, j, np.zeros(i.size, dtype=bool))
    assert f.n == 4
    np.testing.assert_array_equal(f.size, [5.0, 3.0, 2.0, 1.0])
    np.testing.assert_array_equal(f.label, [1, 3, 2, 0])
    assert f.largest_share == pytest.approx(5 / 11)


def test_bursts_group_consecutive_breaking_records():
    # records every 100 steps; interactions broken so far at each record
    n_broken = np.array([0, 0, 2, 5, 5, 6, 6, 6, 9, 10, 12, 12])
    released = 0.5 * n_broken  # each interaction released 0.5
    step = 100.0 * np.arange(1, n_broken.size + 1)
    series = dict(step=step, strain=1e-5 * step, n_broken=n_broken.astype(float),
                  released_breakage=released)
    events = bursts(series)
    np.testing.assert_array_equal(events.start_step, [200, 500, 800])
    np.testing.assert_array_equal(events.duration, [200, 100, 300])
    np.testing.assert_array_equal(events.size, [5, 1, 6])
    np.testing.assert_allclose(events.energy, [2.5, 0.5, 3.0])
    np.testing.assert_allclose(events.start_strain, [2e-3, 5e-3, 8e-3])


def test_breakage_at_the_first_record_starts_an_event_at_step_zero():
    series = dict(step=np.array([10.0, 20.0, 30.0]), strain=np.array([1.0, 2.0, 3.0]) * 1e-4,
                  n_broken=np.array([4.0, 4.0, 7.0]))
    events = bursts(series)
    np.testing.assert_array_equal(events.start_step, [0, 20])
    np.testing.assert_array_equal(events.size, [4, 3])
    np.testing.assert_array_equal(events.energy, [0.0, 0.0])  # not recorded


def test_the_tracker_groups_consecutive_breaking_steps_and_survives_a_checkpoint():
    # interactions broken at steps 1..12; each released 0.5 of energy
    broken_now = [0, 2, 3, 0, 1, 0, 0, 3, 1, 2, 0, 4]
    tracker = BurstTracker()
    released = 0.0
    for step, n in enumerate(broken_now, start=1):
        released += 0.5 * n
        tracker.update(step, 1e-5 * step, n, released)
        if step == 8:  # a checkpoint inside the third event: the state carries it
            tracker = BurstTracker.from_state(tracker.state())
    events = bursts_from_table(tracker.table(len(broken_now)))
    np.testing.assert_array_equal(events.start_step, [2, 5, 8, 12])
    np.testing.assert_array_equal(events.duration, [2, 1, 3, 1])  # the last one still open
    np.testing.assert_array_equal(events.size, [5, 1, 6, 4])
    np.testing.assert_allclose(events.energy, [2.5, 0.5, 3.0, 2.0])
    np.testing.assert_allclose(events.start_strain, [2e-5, 5e-5, 8e-5, 12e-5])
    assert events.size.sum() == sum(broken_now)


def draw_discrete_power_law(alpha, s_min, n, rng, s_max=10**6):
    """Exact draws of P(s) ∝ s^-α on s_min..s_max (the tail beyond s_max holds
    ζ(α, s_max) / ζ(α, s_min) < 1e-7 of the mass for α >= 2.2)."""
    s = np.arange(s_min, s_max + 1)
    p = s.astype(float) ** -alpha
    return rng.choice(s, size=n, p=p / p.sum())


@pytest.mark.parametrize("alpha", [2.2, 2.8])
def test_the_fit_recovers_the_exponent_of_a_known_law(alpha):
    rng = np.random.default_rng(int(alpha * 10))
    sizes = draw_discrete_power_law(alpha, 1, 3000, rng)
    law = fit_power_law(sizes)
    # σ ≈ (α - 1) / sqrt(n) (Clauset et al. Eq. 3.2); 4 σ from the truth fails 1 in 16000.
    assert law.sigma == pytest.approx((alpha - 1) / np.sqrt(law.n_tail), rel=0.3)
    assert abs(law.alpha - alpha) < 4 * law.sigma
    assert law.ks < 0.05


def test_the_fit_finds_where_the_power_law_begins():
    rng = np.random.default_rng(9)
    # Below 5, sizes uniform on 1..4; from 5 on, a power law of exponent 2.5 (3000 draws).
    sizes = np.concatenate([rng.integers(1, 5, 3000),
                            draw_discrete_power_law(2.5, 5, 3000, rng)])
    law = fit_power_law(sizes)
    # The tail chosen is inside the power law; a tail taking in the uniform part would bias α.
    assert law.s_min >= 5
    assert abs(law.alpha - 2.5) < 4 * law.sigma


def test_the_fitted_ccdf_is_one_at_s_min_and_matches_zeta():
    assert power_law_ccdf(np.array([3]), 2.5, 3)[0] == pytest.approx(1.0)
    assert power_law_ccdf(np.array([4]), 2.5, 3)[0] == pytest.approx(
        1 - 3**-2.5 / zeta(2.5, 3), rel=1e-12)


def test_too_few_events_give_no_exponent():
    law = fit_power_law(np.arange(1, MIN_TAIL))
    assert law.alpha is None and law.n_tail == 0
