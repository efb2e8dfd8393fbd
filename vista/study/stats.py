"""Statistics over seeds: mean +- std, paired differences with 95 % intervals, Wilson intervals.

    from vista.study.stats import mean_std, paired_difference, wilson_interval
    mean_std([20.1, 21.3, 19.8])                      # (mean, population std)
    d = paired_difference({0: 21.0, 1: 22.5}, {0: 20.2, 1: 21.9})   # seed -> value, same seeds paired
    d.mean, d.low, d.high, d.verdict                  # "leads" only when the interval excludes 0
    wilson_interval(5, 6)                             # success rate with its 95 % interval

Decisions:
- Spread is the population std (ddof=0).
- A paired difference is treatment - baseline per seed, over the seeds both have. Its interval
  is Student's t by default: mean +- t_{n-1, (1+level)/2} * s / sqrt(n), s with ddof=1.
  `method="bootstrap"` gives the percentile interval of the mean over `resamples` resamples of
  the seeds (seeded), for larger n (why not by default: docs/decisions.md, vista/study/stats.py).
- Fewer than two pairs: no interval, verdict "n/a".
- Verdict: "leads" when low > 0, "behind" when high < 0, else "tie" (the interval spans 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

VERDICTS = ("leads", "behind", "tie", "n/a")


def mean_std(values) -> tuple[float, float]:
    """(mean, population std) of a non-empty sequence."""
    array = np.asarray(list(values), dtype=np.float64)
    if array.size == 0:
        raise ValueError("values: expected at least one value")
    return float(array.mean()), float(array.std())


@dataclass(frozen=True)
class Interval:
    mean: float
    low: float | None
    high: float | None
    n: int

    @property
    def verdict(self) -> str:
        if self.low is None or self.high is None:
            return "n/a"
        if self.low > 0:
            return "leads"
        if self.high < 0:
            return "behind"
        return "tie"


def t_interval(values, level: float = 0.95) -> Interval:
    """Student-t interval of the mean (no interval for n < 2)."""
    from scipy import stats

    _check_level(level)
    array = np.asarray(list(values), dtype=np.float64)
    n = int(array.size)
    if n == 0:
        raise ValueError("values: expected at least one value")
    mean = float(array.mean())
    if n < 2:
        return Interval(mean, None, None, n)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * float(array.std(ddof=1)) / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n)


def bootstrap_interval(values, level: float = 0.95, resamples: int = 10_000, seed: int = 0) -> Interval:
    """Percentile bootstrap interval of the mean (seeded; no interval for n < 2)."""
    _check_level(level)
    array = np.asarray(list(values), dtype=np.float64)
    n = int(array.size)
    if n == 0:
        raise ValueError("values: expected at least one value")
    if n < 2:
        return Interval(float(array.mean()), None, None, n)
    if resamples < 1:
        raise ValueError(f"resamples: expected a positive count, got {resamples!r}")
    rng = np.random.default_rng(seed)
    means = array[rng.integers(0, n, size=(resamples, n))].mean(axis=1)
    low, high = np.quantile(means, [0.5 - level / 2, 0.5 + level / 2])
    return Interval(float(array.mean()), float(low), float(high), n)


@dataclass(frozen=True)
class PairedDifference(Interval):
    seeds: tuple = ()


def paired_difference(treatment: dict, baseline: dict, *, method: str = "t", level: float = 0.95,
                      resamples: int = 10_000, seed: int = 0) -> PairedDifference | None:
    """treatment - baseline over the seeds both have ({seed: value} each); None when none is shared."""
    seeds = tuple(sorted(set(treatment) & set(baseline)))
    if not seeds:
        return None
    diffs = [float(treatment[s]) - float(baseline[s]) for s in seeds]
    if method == "t":
        interval = t_interval(diffs, level)
    elif method == "bootstrap":
        interval = bootstrap_interval(diffs, level, resamples, seed)
    else:
        raise ValueError(f"method: expected 't' or 'bootstrap', got {method!r}")
    return PairedDifference(interval.mean, interval.low, interval.high, interval.n, seeds)


# One implementation of the Wilson interval for every study (the object-search metrics own it).
from vista.metrics.search import wilson_interval  # noqa: E402, F401  (re-exported)


def _check_level(level: float) -> None:
    if not 0 < level < 1:
        raise ValueError(f"level: expected a confidence level in (0, 1), got {level!r}")
