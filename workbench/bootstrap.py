"""Intervals that count a robustness grid's own sample: a stratified bootstrap over its runs and its seeds.

A v2 robustness score is the mean of six sub-scores, each the success fraction of a test's units: the runs of the
model, responsiveness, delay and perturbation tests, the levels of the two noise tests (a level succeeds when more
than half its 10 repetitions do, spec 3.2). Those units are a sample: the points of a test are drawn from (or, in
the official grid, laid on) a continuous range, the noise and the profiles from the seed. A Student interval over
seeds sees none of that in a test that draws nothing from the seed (``± 0.0``), and a paired t test of two
entries whose difference is the same on every seed gives p = 0 (3e-61 up to rounding).

Here each test is a stratum, as rliable's stratified bootstrap treats each task's runs: the units of one test
(pooled over the seeds: in the resampled grid, `workbench.suites.v2.resampled`, every unit of every seed is an
independent draw) are resampled with replacement within the test, independently of the other tests, and the
statistic (the mean of the tests' success fractions) is recomputed on each resample (`scipy.stats.bootstrap`,
percentile method). A test that draws nothing from the seed (the official grid's model, responsiveness and delay
tests) is counted once, not once per seed (`pooled_units`). So a deterministic sub-score gets the interval its
21 points (210 for the model test) allow, close to the binomial interval of a success fraction (tested against
Wilson's). At a fraction of 0 or 1 every resample is the same and the interval has no width: a bootstrap cannot
see failures that its sample does not hold (a fraction of 21/21 is, by Wilson's interval, >= 0.845 at 95 %).

A stratum's units are sorted before they are resampled: a resample of 0/1 units then depends on their counts
alone, bit for bit, so the units rebuilt from a sub-score (`units_from_counts`: k successes out of the test's n
units) give the interval its runs give. That is how the official grid's records, which keep each seed's sub-scores
but not always their runs' successes, get their intervals.

Two entries on the same runs (the same seeds, hence the same points and noise) are compared by a paired
bootstrap: the per-unit differences of their successes, resampled within each test; its p-value is the percentile
bootstrap's (twice the share of resampled differences on the far side of zero), shown with a floor (`p_text`):
with `N_RESAMPLES` resamples nothing below ``1 / N_RESAMPLES`` can be told apart. Without the runs' successes of
both entries, `unpaired_bootstrap` resamples each entry's units on its own: conservative, since it leaves in the
part of the spread that the two entries' shared runs have in common.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from workbench.models.errors import ConfigError

__all__ = [
    "CONFIDENCE",
    "N_RESAMPLES",
    "P_FLOOR",
    "BootstrapInterval",
    "BootstrapTest",
    "grid_units",
    "p_text",
    "paired_bootstrap",
    "pooled_units",
    "stratified_interval",
    "units_from_counts",
    "units_from_success",
    "units_from_text",
    "units_text",
    "unpaired_bootstrap",
]

#: Confidence level of every interval and test (the boards' 95 %).
CONFIDENCE = 0.95
#: Bootstrap resamples of every interval and test.
N_RESAMPLES = 10_000
#: The smallest p-value shown as a number; below it ``< 1e-04`` (``1 / N_RESAMPLES``).
P_FLOOR = 1.0 / N_RESAMPLES
#: Seed of the resampling (the same board gives the same intervals, bit for bit).
BOOTSTRAP_SEED = 0
#: The tests whose unit is a noise level (its repetitions' mean success > 0.5), not a run.
LEVEL_TESTS = ("measurement_noise", "torque_noise")


@dataclass(frozen=True)
class BootstrapInterval:
    """A statistic and its bootstrap confidence interval (``low``/``high``: percentile bounds; NaN without units).

    ``units``: the number of units behind it, per test.
    """

    estimate: float
    low: float
    high: float
    units: Mapping[str, int]

    @property
    def half_width(self) -> float:
        """Half the interval's width (the board's ``±``; the bounds themselves need not be symmetric)."""
        return (self.high - self.low) / 2.0


@dataclass(frozen=True)
class BootstrapTest:
    """A bootstrap test of two entries' difference (`paired_bootstrap`, `unpaired_bootstrap`).

    Attributes
    ----------
    difference : BootstrapInterval
        ``a - b`` of the statistic, with its interval.
    p_value : float
        Two-sided percentile-bootstrap p-value of "no difference" (1.0 for an entry against its copy: every
        resampled difference is zero, or, unpaired, they lie symmetrically about zero; 0.0 when none is on the far
        side of zero: shown as ``< P_FLOOR``).
    significant : bool
        ``p_value < 1 - CONFIDENCE``.
    paired : bool
        Whether the units were paired (the same runs of both entries) or resampled independently.
    """

    difference: BootstrapInterval
    p_value: float
    significant: bool
    paired: bool


def grid_units(runs: Sequence[Any]) -> dict[str, np.ndarray]:
    """The units of each test of a grid's runs (`workbench.suites.v2.grid.RunResult` or dicts of its fields, in the
    protocol's order), as 0/1 arrays: a run's success, or for the noise tests a level's (its repetitions' mean
    success > 0.5, the sub-score's rule). ``mean(units[test])`` is the sub-score."""
    flags: dict[str, list[bool]] = {}
    levels: dict[str, dict[float, list[bool]]] = {}
    for run in runs:
        test, value, success = (_field(run, k) for k in ("test", "value", "success"))
        if test in LEVEL_TESTS:
            levels.setdefault(test, {}).setdefault(float(value), []).append(bool(success))
        else:
            flags.setdefault(test, []).append(bool(success))
    units = {t: np.asarray(v, dtype=float) for t, v in flags.items()}
    for test, by_level in levels.items():
        units[test] = np.asarray([float(np.mean(v)) > 0.5 for v in by_level.values()], dtype=float)
    return units


def _field(run: Any, name: str) -> Any:
    return run[name] if isinstance(run, Mapping) else getattr(run, name)


def units_text(units: Mapping[str, np.ndarray]) -> dict[str, str]:
    """Units as strings of ``0``/``1`` per test (how a board's record stores them: 722 runs in under 400 bytes)."""
    return {test: "".join("1" if u else "0" for u in values) for test, values in units.items()}


def units_from_text(text: Mapping[str, str]) -> dict[str, np.ndarray]:
    """The inverse of `units_text`."""
    return {test: np.fromiter((c == "1" for c in s), dtype=float, count=len(s)) for test, s in text.items()}


def pooled_units(per_seed: Mapping[int, Mapping[str, np.ndarray]], shared: Collection[str] = ()
                 ) -> dict[str, np.ndarray]:  # fmt: skip
    """Each test's units over the seeds (seed order), the tests of ``shared`` (the same runs under every seed: the
    official grid's model, responsiveness and delay tests) taken once, from the first seed."""
    seeds = sorted(per_seed)
    if not seeds:
        return {}
    tests = list(per_seed[seeds[0]])
    pooled = {}
    for test in tests:
        parts = [per_seed[s][test] for s in (seeds[:1] if test in shared else seeds)]
        pooled[test] = np.concatenate([np.asarray(p, dtype=float) for p in parts])
    return pooled


def _statistic(shift: float, scale: float) -> Any:
    def mean_of_means(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
        return shift + scale * np.mean([np.mean(x, axis=axis) for x in samples], axis=0)

    return mean_of_means


def _bootstrap(samples: Mapping[str, np.ndarray], shift: float, scale: float, confidence: float, n_resamples: int,
               seed: int) -> tuple[float, float, float, np.ndarray]:  # fmt: skip
    """Estimate, percentile bounds and the bootstrap distribution (read-only) of ``shift + scale * mean_t
    mean(samples[t])``; each stratum sorted first, so that the result is a function of its counts."""
    data = tuple(np.sort(np.asarray(samples[t], dtype=float)) for t in samples)
    if not data or any(x.size == 0 for x in data):
        raise ConfigError(f"a stratified bootstrap needs units in every test, got {[x.size for x in data]}")
    return _sorted_bootstrap(tuple(x.tobytes() for x in data), shift, scale, confidence, n_resamples, seed)


@lru_cache(maxsize=256)
def _sorted_bootstrap(data: tuple[bytes, ...], shift: float, scale: float, confidence: float, n_resamples: int,
                      seed: int) -> tuple[float, float, float, np.ndarray]:  # fmt: skip
    """`_bootstrap` of sorted strata given by their bytes (a board resamples the same units for a row's interval
    and for its tests against both neighbours: computed once)."""
    from scipy import stats

    samples = tuple(np.frombuffer(x, dtype=float) for x in data)
    statistic = _statistic(shift, scale)
    estimate = float(statistic(*samples))
    if all(np.ptp(x) == 0 for x in samples):  # every resample is the sample itself (scipy would warn)
        dist = np.full(n_resamples, estimate)
        dist.setflags(write=False)
        return estimate, estimate, estimate, dist
    result = stats.bootstrap(samples, statistic, n_resamples=n_resamples, confidence_level=confidence,
                             method="percentile", vectorized=True, paired=False,
                             rng=np.random.default_rng(seed))  # fmt: skip
    ci = result.confidence_interval
    dist = np.array(result.bootstrap_distribution, dtype=float)
    dist.setflags(write=False)
    return estimate, float(ci.low), float(ci.high), dist


def stratified_interval(samples: Mapping[str, np.ndarray], *, shift: float = 0.0, scale: float = 1.0,
                        confidence: float = CONFIDENCE, n_resamples: int = N_RESAMPLES, seed: int = BOOTSTRAP_SEED
                        ) -> BootstrapInterval:  # fmt: skip
    """The stratified bootstrap interval of ``shift + scale * mean over tests of mean(samples[test])``.

    Parameters
    ----------
    samples : mapping of str to ndarray, shape (n_test,)
        Each test's units (0/1; `grid_units`, `pooled_units`): one stratum per test.
    shift, scale : float
        The statistic's affine map: ``shift=0, scale=1`` the overall robustness score; the final score
        ``(performance + robustness) / 2`` is ``shift=performance / 2, scale=0.5`` (the performance run is one
        noise-free run: nothing to resample).
    """
    estimate, low, high, _ = _bootstrap(samples, shift, scale, confidence, n_resamples, seed)
    return BootstrapInterval(estimate, low, high, {t: int(np.size(samples[t])) for t in samples})


def paired_bootstrap(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray], *, shift: float = 0.0,
                     scale: float = 1.0, confidence: float = CONFIDENCE, n_resamples: int = N_RESAMPLES,
                     seed: int = BOOTSTRAP_SEED) -> BootstrapTest:  # fmt: skip
    """Paired stratified bootstrap of ``a - b`` on shared runs: ``a[test][i]`` and ``b[test][i]`` are the same
    unit (same seed, same point, same noise) of two entries; ``shift``: the part of the difference that has no
    sample (the final score's ``(perf_a - perf_b) / 2``), ``scale`` as in `stratified_interval`."""
    if set(a) != set(b) or any(np.size(a[t]) != np.size(b[t]) for t in a):
        sizes = [{t: int(np.size(v)) for t, v in units.items()} for units in (a, b)]
        raise ConfigError(f"a paired bootstrap needs the same units of the same tests for both entries: got {sizes[0]} "
                          f"and {sizes[1]}")  # fmt: skip
    diff = {t: np.asarray(a[t], dtype=float) - np.asarray(b[t], dtype=float) for t in a}
    estimate, low, high, dist = _bootstrap(diff, shift, scale, confidence, n_resamples, seed)
    p = _p_value(dist)
    interval = BootstrapInterval(estimate, low, high, {t: int(np.size(diff[t])) for t in diff})
    return BootstrapTest(interval, p, bool(p < 1.0 - confidence), paired=True)


def unpaired_bootstrap(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray], *, shift: float = 0.0,
                       scale: float = 1.0, confidence: float = CONFIDENCE, n_resamples: int = N_RESAMPLES,
                       seed: int = BOOTSTRAP_SEED) -> BootstrapTest:  # fmt: skip
    """Unpaired stratified bootstrap of ``a - b``: each entry's units resampled within each test, independently of
    the other entry's (for entries whose runs' successes are not known, only their counts: conservative against
    `paired_bootstrap` on shared runs). ``shift`` and ``scale`` as in `paired_bootstrap`.

    Every pair of resamples is also used the other way round (antithetic draws): ``a`` under the resampling seed
    ``seed`` against ``b`` under ``seed + 1``, and ``a`` under ``seed + 1`` against ``b`` under ``seed``, each with
    ``n_resamples`` resamples (`scipy.stats.bootstrap`). The two are equally likely draws of the same bootstrap, and
    for two entries with the same counts the resampled differences lie symmetrically about zero: p = 1.
    """
    if set(a) != set(b):
        raise ConfigError(f"an unpaired bootstrap compares the same tests of both entries: got {sorted(a)} and "
                          f"{sorted(b)}")  # fmt: skip
    tests = list(a)
    est_a, _, _, a0 = _bootstrap({t: a[t] for t in tests}, 0.0, 1.0, confidence, n_resamples, seed)
    _, _, _, a1 = _bootstrap({t: a[t] for t in tests}, 0.0, 1.0, confidence, n_resamples, seed + 1)
    est_b, _, _, b0 = _bootstrap({t: b[t] for t in tests}, 0.0, 1.0, confidence, n_resamples, seed)
    _, _, _, b1 = _bootstrap({t: b[t] for t in tests}, 0.0, 1.0, confidence, n_resamples, seed + 1)
    dist = shift + scale * np.concatenate([a0 - b1, a1 - b0])
    low, high = (float(q) for q in np.quantile(dist, [(1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0]))
    p = _p_value(dist)
    units = {t: int(np.size(a[t])) + int(np.size(b[t])) for t in tests}
    interval = BootstrapInterval(shift + scale * (est_a - est_b), low, high, units)
    return BootstrapTest(interval, p, bool(p < 1.0 - confidence), paired=False)


def _p_value(dist: np.ndarray) -> float:
    """Twice the share of resampled differences on the far side of zero (rounding noise counts as zero); 1.0 when
    every one is zero."""
    tolerance = 1e-12 * max(1.0, float(np.abs(dist).max(initial=0.0)))
    if np.all(np.abs(dist) <= tolerance):
        return 1.0
    return min(1.0, 2.0 * min(float(np.mean(dist <= tolerance)), float(np.mean(dist >= -tolerance))))


def p_text(p: float, floor: float = P_FLOOR) -> str:
    """A p-value as shown: two significant digits, ``< 1e-04`` below the floor, ``-`` when there is none."""
    if p is None or not math.isfinite(p):
        return "-"
    return f"< {floor:.0e}" if p < floor else f"{p:.2g}"


def units_from_success(success: Mapping[str, str], repetitions: int = 10) -> dict[str, np.ndarray]:
    """The units of each test from its runs' successes (``"0110..."`` in the protocol's order, a board record's
    ``resampled`` figure): a run's success, or for the noise tests a level's, its ``repetitions`` consecutive runs'
    mean success > 0.5 (`grid_units` of the same runs)."""
    units = units_from_text(success)
    for test in LEVEL_TESTS:
        if test in units:
            flags = units[test]
            if flags.size % repetitions:
                raise ConfigError(f"{test}: {flags.size} runs are not levels of {repetitions} repetitions")
            units[test] = (flags.reshape(-1, repetitions).mean(axis=1) > 0.5).astype(float)
    return units


def units_from_counts(scores: Mapping[str, float], sizes: Mapping[str, int]) -> dict[str, np.ndarray]:
    """The units of each test of ``sizes`` rebuilt from its sub-score, a success fraction ``k / n`` of its ``n``
    units: ``n - k`` failures, then ``k`` successes (a stratum is sorted before it is resampled, so these give the
    interval of any units with the same counts, bit for bit).

    Parameters
    ----------
    scores : mapping of str to float
        Each test's sub-score as a fraction (a record's ``robustness_seeds`` entry of one seed).
    sizes : mapping of str to int
        Each test's number of units (the official grid: 210 model runs, 21 levels of each noise test, 21
        responsiveness factors, 21 delays, 50 perturbation profiles), in the protocol's order.

    Raises
    ------
    ConfigError
        A test of ``sizes`` has no sub-score, or its sub-score is not a fraction of its units.
    """
    units = {}
    for test, n in sizes.items():
        if test not in scores:
            raise ConfigError(f"no sub-score of the test {test!r} (the sub-scores have {sorted(scores)})")
        score = float(scores[test])
        k = round(score * n) if math.isfinite(score) else -1
        if not 0 <= k <= n or abs(k / n - score) > 1e-9:
            raise ConfigError(f"{test}: a sub-score of {score!r} is not a success fraction of its {n} units (k / {n})")
        units[test] = np.r_[np.zeros(n - k), np.ones(k)]
    return units
