"""Confidence intervals over robustness seeds and the paired test between two controllers.

Pure functions (scipy.stats for the Student t distribution). The robustness grid's noise and perturbation
profiles depend on the seed; the performance protocol has none. A leaderboard that runs every controller
under the same seeds can compare two controllers seed by seed: the paired differences remove the part of
the seed-to-seed spread that both share (a hard perturbation profile is hard for everyone).

The cart-pole's and the v3 boards use these intervals over seeds. The v2 boards do not: a test that draws nothing
from the seed would get ``± 0.0`` and two entries whose difference is the same on every seed p = 0; their intervals
and tests count the grid's own sample instead (`workbench.bootstrap`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from workbench.models.errors import ConfigError

__all__ = ["CONFIDENCE", "Interval", "PairedTest", "mean_interval", "paired_test", "parse_seeds"]

#: Confidence level of every interval and test of the leaderboards.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    """Mean of ``n`` values and its two-sided confidence interval (Student t; NaN bounds for ``n < 2``)."""

    mean: float
    low: float
    high: float
    n: int

    @property
    def half_width(self) -> float:
        return (self.high - self.low) / 2.0


def mean_interval(values: Sequence[float] | np.ndarray, confidence: float = CONFIDENCE) -> Interval:
    """``mean ± t_{(1+c)/2, n-1} s / sqrt(n)`` of ``values`` (NaNs dropped); equal values give a zero width."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    n = int(x.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    if n == 1:
        return Interval(mean, math.nan, math.nan, 1)
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n)


@dataclass(frozen=True)
class PairedTest:
    """Paired comparison of two controllers on their shared seeds.

    Attributes
    ----------
    difference : Interval
        Mean of ``a[s] - b[s]`` over the shared seeds, with its confidence interval.
    p_value : float
        Two-sided paired t test; 1.0 when every difference is zero, 0.0 when all are equal and non-zero (a
        deterministic difference; equal up to rounding counts as equal), NaN with fewer than two shared seeds.
    significant : bool
        ``p_value < 1 - confidence``.
    seeds : tuple of int
    """

    difference: Interval
    p_value: float
    significant: bool
    seeds: tuple[int, ...]


def paired_test(a: Mapping[int, float], b: Mapping[int, float], confidence: float = CONFIDENCE) -> PairedTest:
    """Paired t test of the per-seed values ``a`` and ``b`` (seed -> value) on the seeds both have."""
    from scipy import stats

    seeds = tuple(sorted(set(a) & set(b)))
    d = np.array([a[s] - b[s] for s in seeds], dtype=float)
    interval = mean_interval(d, confidence)
    if d.size < 2:
        p = math.nan
    elif _constant(d):  # no spread: the t statistic is 0/0 or x/0 (scipy would warn of precision loss)
        p = 1.0 if abs(float(d.mean())) <= _tolerance(d) else 0.0
    else:
        p = float(stats.ttest_rel([a[s] for s in seeds], [b[s] for s in seeds]).pvalue)
    return PairedTest(interval, p, bool(p < 1.0 - confidence), seeds)


def _tolerance(x: np.ndarray) -> float:
    """The rounding noise of values of the size of ``x``: a spread below it is none."""
    return 1e-12 * max(1.0, float(np.abs(x).max()))


def _constant(x: np.ndarray) -> bool:
    """Every value equal up to rounding (e.g. seed-wise differences of two controllers that differ only in
    their seed-free performance score: equal in exact arithmetic, a few ulps apart in floats)."""
    return float(np.ptp(x)) <= _tolerance(x)


def parse_seeds(text: str, what: str = "seeds") -> tuple[int, ...]:
    """Seeds from ``"0-9"``, ``"0,3,5"``, ``"7"`` or a mix (``"0-4,100-109"``); sorted, without repeats.
    ``what``: what the integers are, for the messages (e.g. ``"episodes"``)."""
    seeds: set[int] = set()
    for part in text.replace(" ", "").split(","):
        try:
            if "-" in part:
                lo, hi = part.split("-", 1)
                first, last = int(lo), int(hi)
                if last < first:
                    raise ConfigError(f"{what} range {part!r} runs backwards")
                seeds.update(range(first, last + 1))
            else:
                seeds.add(int(part))
        except ValueError:
            raise ConfigError(f"{what} must look like '0-9', '0,3,5' or '0-4,100-109', got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise ConfigError(f"{what} must be non-negative integers, got {text!r}")
    return tuple(sorted(seeds))
