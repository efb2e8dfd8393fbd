"""SR / TTR / SPL and Wilson intervals on hand-worked cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vista.metrics import SearchOutcome, spl, success_rate, summarize_search, wilson_interval


def test_spl_hand_worked():
    assert spl(True, shortest=4.0, travelled=8.0) == pytest.approx(0.5)
    assert spl(True, shortest=4.0, travelled=4.0) == pytest.approx(1.0)
    # Confirmed before travelling as far as the shortest path: capped at 1 by max(p, l).
    assert spl(True, shortest=4.0, travelled=1.5) == pytest.approx(1.0)
    assert spl(True, shortest=0.0, travelled=0.0) == 1.0
    assert spl(True, shortest=0.0, travelled=2.0) == 0.0
    assert spl(False, shortest=4.0, travelled=4.0) == 0.0
    assert spl(False, shortest=None, travelled=3.0) == 0.0  # no instance: failure, 0


def test_spl_bad_input():
    with pytest.raises(ValueError, match="shortest"):
        spl(True, shortest=None, travelled=1.0)
    with pytest.raises(ValueError, match="travelled"):
        spl(True, shortest=1.0, travelled=-1.0)
    with pytest.raises(ValueError, match="shortest"):
        spl(False, shortest=float("nan"), travelled=1.0)
    with pytest.raises(ValueError, match="success"):
        spl(1, shortest=1.0, travelled=1.0)


def _wilson_brute(k: int, n: int, z: float) -> tuple[float, float]:
    """The Wilson interval as the set of p whose score test |p_hat - p| <= z sqrt(p (1 - p) / n)
    accepts, found on a fine grid (independent of the closed form)."""
    p = np.linspace(0.0, 1.0, 2_000_001)
    accepted = np.abs(k / n - p) <= z * np.sqrt(p * (1 - p) / n)
    return float(p[accepted].min()), float(p[accepted].max())


@pytest.mark.parametrize("k, n", [(0, 6), (1, 6), (5, 6), (6, 6), (12, 30), (29, 30)])
def test_wilson_matches_score_test_inversion(k, n):
    rate, low, high = wilson_interval(k, n)
    brute_low, brute_high = _wilson_brute(k, n, 1.959963984540054)
    assert rate == pytest.approx(k / n)
    assert low == pytest.approx(brute_low, abs=2e-6)
    assert high == pytest.approx(brute_high, abs=2e-6)


def test_wilson_published_values():
    # Wilson 95 % interval for 5 of 6 (the paper's easy-map VISTA SR): 0.436 .. 0.970.
    _, low, high = wilson_interval(5, 6)
    assert (round(low, 3), round(high, 3)) == (0.436, 0.970)
    # 0 of 6 still has a non-trivial upper end (the "rule of three"-like bound ~ 0.39).
    _, low, high = wilson_interval(0, 6)
    assert low == 0.0 and high == pytest.approx(0.3903, abs=1e-4)


def test_wilson_bad_input():
    with pytest.raises(ValueError, match="trials"):
        wilson_interval(0, 0)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(7, 6)
    with pytest.raises(ValueError, match="level"):
        wilson_interval(1, 2, level=1.0)
    with pytest.raises(ValueError, match="successes"):
        success_rate([])


def test_summary_hand_worked():
    outcomes = [
        SearchOutcome(True, time=10.0, travelled=8.0, shortest=4.0),
        SearchOutcome(True, time=30.0, travelled=5.0, shortest=5.0),
        SearchOutcome(False, time=60.0, travelled=20.0, shortest=3.0, failure="timeout"),
        SearchOutcome(False, time=12.0, travelled=2.0, shortest=3.0, failure="collision"),
        SearchOutcome(False, time=40.0, travelled=9.0, shortest=None, failure="wrong_detection"),
    ]
    s = summarize_search(outcomes)
    assert (s.episodes, s.successes) == (5, 2)
    assert s.sr == pytest.approx(0.4)
    assert (s.sr_low, s.sr_high) == pytest.approx(wilson_interval(2, 5)[1:])
    # TTR over successes only: mean of 10 and 30, population std 10.
    assert s.ttr == pytest.approx((20.0, 10.0))
    # SPL over every episode: (0.5 + 1 + 0 + 0 + 0) / 5 = 0.3.
    scores = np.array([0.5, 1.0, 0.0, 0.0, 0.0])
    assert s.spl == pytest.approx((scores.mean(), scores.std()))
    assert s.failures == {"collision": 1, "timeout": 1, "wrong_detection": 1}
    assert s.count("timeout") == 1 and s.count("boxed_in") == 0


def test_summary_without_success_and_bad_outcomes():
    s = summarize_search([SearchOutcome(False, 60.0, 3.0, 4.0, failure="timeout")])
    assert s.ttr is None and s.sr == 0.0 and math.isclose(s.sr_high, wilson_interval(0, 1)[2])
    with pytest.raises(ValueError, match="reason"):
        SearchOutcome(False, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="failure"):
        SearchOutcome(True, 1.0, 1.0, 1.0, failure="timeout")
    with pytest.raises(ValueError, match="outcomes"):
        summarize_search([])
