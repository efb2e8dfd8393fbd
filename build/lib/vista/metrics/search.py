"""Object-search metrics: success rate with Wilson intervals, time to reach, SPL.

    from vista.metrics import spl, summarize_search, wilson_interval
    spl(True, shortest=4.2, travelled=9.0)               # 0.467 = S * l / max(p, l)
    wilson_interval(5, 6)                                # (0.833, 0.436, 0.970)
    summary = summarize_search(outcomes)                 # SR [low, high], TTR, SPL, failure counts

Definitions (Anderson et al. 2018, "On Evaluation of Embodied Navigation Agents"; the paper's
Table I):
- SR: successful episodes / episodes, with the 95 % Wilson score interval (Wilson 1927), which
  stays inside [0, 1] and is honest at the small counts a robot study has (6 runs per cell).
- TTR (time to reach): mean +- population std of the time of success over successful episodes
  only; None when nothing succeeded.
- SPL = (1 / N) sum_i S_i l_i / max(p_i, l_i): S success, l the shortest path length from the
  start to the goal region, p the path travelled. A success with l = p = 0 (started inside the
  goal region) scores 1. A failure scores 0 whatever l is (even when no goal exists, l = None).
- Failures are counted by reason ("collision", "wrong_detection", "timeout", ...) so that a
  method that crashes is not confused with one that runs out of time.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SearchOutcome", "SearchSummary", "spl", "success_rate", "summarize_search", "wilson_interval"]


def _finite_length(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a length in metres, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: expected a finite length >= 0 m, got {value!r}")
    return value


def spl(success: bool, shortest: float | None, travelled: float) -> float:
    """S * l / max(p, l) of one episode (module docstring).

    Args:
        success: the episode succeeded.
        shortest: l, the shortest path length from the start to the goal region, metres; None
            when no goal region exists or can be reached (then only a failure is possible).
        travelled: p, the length of the path the robot travelled, metres.
    """
    if not isinstance(success, (bool, np.bool_)):
        raise ValueError(f"success: expected True or False, got {success!r}")
    p = _finite_length(travelled, "travelled")
    if not success:
        if shortest is not None:
            _finite_length(shortest, "shortest")
        return 0.0
    if shortest is None:
        raise ValueError("shortest: a successful episode needs the shortest path length to its goal, got None")
    l = _finite_length(shortest, "shortest")
    longest = max(p, l)
    return 1.0 if longest == 0.0 else l / longest


def wilson_interval(successes: int, trials: int, level: float = 0.95) -> tuple[float, float, float]:
    """(rate, low, high): the Wilson score interval of a success rate.

    rate = k / n; centre = (rate + z^2 / 2n) / (1 + z^2 / n); half width =
    z sqrt(rate (1 - rate) / n + z^2 / 4n^2) / (1 + z^2 / n), z the normal quantile of
    (1 + level) / 2 (1.96 for 95 %).
    """
    from scipy import stats

    if not 0 < level < 1:
        raise ValueError(f"level: expected a confidence level in (0, 1), got {level!r}")
    if isinstance(trials, bool) or not isinstance(trials, (int, np.integer)) or trials <= 0:
        raise ValueError(f"trials: expected a positive count, got {trials!r}")
    if isinstance(successes, bool) or not isinstance(successes, (int, np.integer)) or not 0 <= successes <= trials:
        raise ValueError(f"successes: expected an int in 0..{trials}, got {successes!r}")
    z = float(stats.norm.ppf(0.5 + level / 2))
    n = float(trials)
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # At k = 0 (k = n) the lower (upper) end is exactly 0 (1); rounding would leave ~1e-17.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return p, low, high


def success_rate(successes: Iterable[bool], level: float = 0.95) -> tuple[float, float, float]:
    """(rate, low, high) of a sequence of episode outcomes (Wilson interval)."""
    values = [bool(s) for s in successes]
    if not values:
        raise ValueError("successes: expected at least one episode")
    return wilson_interval(int(sum(values)), len(values), level)


@dataclass(frozen=True)
class SearchOutcome:
    """What the metrics need of one episode.

    Attributes:
        success: the episode succeeded.
        time: seconds from the start to the success (TTR), or to the end of a failed episode.
        travelled: path length the robot travelled, metres.
        shortest: shortest path length from the start to the goal region, metres (None: none).
        failure: the failure reason ("collision", "wrong_detection", "timeout", ...), None on success.
    """

    success: bool
    time: float
    travelled: float
    shortest: float | None
    failure: str | None = None

    def __post_init__(self) -> None:
        if self.success and self.failure is not None:
            raise ValueError(f"failure: a successful episode has no failure reason, got {self.failure!r}")
        if not self.success and not self.failure:
            raise ValueError("failure: a failed episode needs a reason (e.g. 'timeout')")
        if not (isinstance(self.time, (int, float)) and math.isfinite(self.time) and self.time >= 0):
            raise ValueError(f"time: expected a finite number of seconds >= 0, got {self.time!r}")


@dataclass(frozen=True)
class SearchSummary:
    """Aggregate of a set of episodes (one method on one map, typically).

    Attributes:
        episodes, successes: counts.
        sr, sr_low, sr_high: success rate and its Wilson interval at `level`.
        ttr: (mean, population std) of the time of success over successes, None without one.
        spl: (mean, population std) of SPL over every episode.
        failures: {reason: count} of the failed episodes.
        level: the interval's confidence level.
    """

    episodes: int
    successes: int
    sr: float
    sr_low: float
    sr_high: float
    ttr: tuple[float, float] | None
    spl: tuple[float, float]
    failures: dict[str, int] = field(default_factory=dict)
    level: float = 0.95

    def count(self, reason: str) -> int:
        """Failures with this reason (0 when none)."""
        return int(self.failures.get(reason, 0))


def summarize_search(outcomes: Iterable[SearchOutcome], level: float = 0.95) -> SearchSummary:
    """SR with its Wilson interval, TTR over successes, SPL over all, failure counts by reason."""
    outcomes = list(outcomes)
    if not outcomes:
        raise ValueError("outcomes: expected at least one episode")
    for index, outcome in enumerate(outcomes):
        if not isinstance(outcome, SearchOutcome):
            raise ValueError(f"outcomes[{index}]: expected a SearchOutcome, got {type(outcome).__name__}")
    successes = [o for o in outcomes if o.success]
    rate, low, high = wilson_interval(len(successes), len(outcomes), level)
    times = np.array([o.time for o in successes], dtype=np.float64)
    ttr = (float(times.mean()), float(times.std())) if len(times) else None
    scores = np.array([spl(o.success, o.shortest, o.travelled) for o in outcomes], dtype=np.float64)
    failures = Counter(o.failure for o in outcomes if not o.success)
    return SearchSummary(episodes=len(outcomes), successes=len(successes), sr=rate, sr_low=low, sr_high=high, ttr=ttr,
                         spl=(float(scores.mean()), float(scores.std())), failures=dict(sorted(failures.items())),
                         level=level)
