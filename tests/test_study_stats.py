"""vista.study.stats against closed forms, hand-worked values and exact enumeration."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vista.study.stats import bootstrap_interval, mean_std, paired_difference, t_interval, wilson_interval

T_975 = {1: 12.706204736174698, 2: 4.302652729911275, 4: 2.7764451051977987}  # Student's t tables


def test_mean_std_is_the_population_spread():
    assert mean_std([1.0, 2.0, 4.0]) == pytest.approx((7 / 3, np.sqrt(((1 - 7 / 3) ** 2 + (2 - 7 / 3) ** 2 + (4 - 7 / 3) ** 2) / 3)))
    with pytest.raises(ValueError, match="at least one"):
        mean_std([])


@pytest.mark.parametrize("n", [2, 3, 5])
def test_t_interval_matches_the_closed_form(n):
    values = np.random.default_rng(n).normal(1.0, 2.0, n)
    got = t_interval(values)
    half = T_975[n - 1] * values.std(ddof=1) / np.sqrt(n)
    assert got.n == n and got.mean == pytest.approx(values.mean())
    assert (got.low, got.high) == pytest.approx((values.mean() - half, values.mean() + half))
    assert t_interval([3.0]).low is None and t_interval([3.0]).verdict == "n/a"
    with pytest.raises(ValueError, match="level"):
        t_interval(values, level=1.5)


def test_bootstrap_interval_matches_the_exact_resampling_distribution():
    # n = 3: the 27 equally likely resamples give the exact bootstrap distribution of the mean.
    values = np.array([0.3, 1.1, 2.9])
    exact = np.sort([np.mean(values[list(index)]) for index in itertools.product(range(3), repeat=3)])
    got = bootstrap_interval(values, level=0.8, resamples=200_000, seed=1)
    # Empirical quantiles of 200k draws land within one atom of the exact ones.
    lo_exact, hi_exact = np.quantile(np.repeat(exact, 1000), [0.1, 0.9])
    atoms = np.unique(exact)
    step = np.diff(atoms).max()
    assert abs(got.low - lo_exact) <= step and abs(got.high - hi_exact) <= step
    assert got.low <= values.mean() <= got.high
    assert bootstrap_interval(values, seed=3) == bootstrap_interval(values, seed=3)  # seeded


def test_paired_difference_pairs_the_same_seeds_and_says_lead_only_above_zero():
    ours = {0: 21.0, 1: 22.0, 2: 20.5, 7: 30.0}
    theirs = {0: 20.0, 1: 20.9, 2: 19.6, 5: 1.0}
    d = paired_difference(ours, theirs)
    diffs = np.array([1.0, 1.1, 0.9])
    assert d.seeds == (0, 1, 2) and d.mean == pytest.approx(diffs.mean())
    assert d.low == pytest.approx(diffs.mean() - T_975[2] * diffs.std(ddof=1) / np.sqrt(3))
    assert d.verdict == "leads"
    assert paired_difference(theirs, ours).verdict == "behind"
    assert paired_difference({0: 1.0, 1: 3.0}, {0: 2.0, 1: 1.0}).verdict == "tie"
    assert paired_difference({0: 1.0}, {1: 2.0}) is None
    assert paired_difference(ours, theirs, method="bootstrap", resamples=5000).verdict == "leads"
    with pytest.raises(ValueError, match="method"):
        paired_difference(ours, theirs, method="z")


def test_wilson_interval_hand_worked():
    # 5 of 6 successes, z = 1.96: (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)
    rate, low, high = wilson_interval(5, 6)
    z = 1.959963984540054
    centre = (5 / 6 + z * z / 12) / (1 + z * z / 6)
    half = z * np.sqrt(5 / 6 / 6 * (1 / 6) + z * z / 144) / (1 + z * z / 6)
    assert rate == pytest.approx(5 / 6) and (low, high) == pytest.approx((centre - half, centre + half))
    assert (low, high) == pytest.approx((0.4365, 0.9699), abs=1e-4)  # published value
    assert wilson_interval(0, 4)[1] == 0.0 and wilson_interval(4, 4)[2] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(7, 6)
    with pytest.raises(ValueError, match="trials"):
        wilson_interval(0, 0)
