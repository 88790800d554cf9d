"""The v2 board's official columns with the intervals of the grid's own sample (`workbench.leaderboard`,
`workbench.bootstrap`): the units rebuilt from a sub-score's counts, the seed-independent tests counted once, the
tests between neighbouring rows (paired on shared runs, else unpaired) and p's floor."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy import stats

from workbench.bootstrap import (
    P_FLOOR,
    p_text,
    paired_bootstrap,
    pooled_units,
    stratified_interval,
    units_from_counts,
    units_from_success,
    unpaired_bootstrap,
)
from workbench.errors import ConfigError
from workbench.leaderboard import (
    HIGH,
    INTERVAL_COLUMNS,
    LOW,
    SUCCESS_FIGURE,
    leaderboard_frame,
    official_sizes,
    official_units,
    to_markdown,
)
from workbench.records import BoardRecord

TESTS = ("model", "measurement_noise", "torque_noise", "responsiveness", "delay", "perturbation")
SIZES = dict(zip(TESTS, (210, 21, 21, 21, 21, 50), strict=True))
SEEDED = ("measurement_noise", "torque_noise", "perturbation")


def _flags(rng: np.random.Generator, n: int, p: float) -> str:
    return "".join("1" if rng.random() < p else "0" for _ in range(n))


def _runs(seed: int, p: float) -> tuple[dict[str, str], dict[int, dict[str, str]]]:
    """Random successes of an official grid's runs: the seed-independent tests' once, each of seeds 0-2's seeded
    tests (the noise tests: 21 levels of 10 repetitions)."""
    rng = np.random.default_rng(seed)
    unseeded = {t: _flags(rng, 210 if t == "model" else 21, p) for t in ("model", "responsiveness", "delay")}
    seeded = {s: {t: _flags(rng, 50 if t == "perturbation" else 210, p) for t in SEEDED} for s in range(3)}
    return unseeded, seeded


def _record(name: str, perf: float, unseeded: dict[str, str], seeded: dict[int, dict[str, str]],
            runs: bool = True) -> BoardRecord:  # fmt: skip
    """A computed record of those runs: each seed's sub-scores (the runs' success fractions, the noise tests' by
    level), and, with ``runs``, the runs' successes themselves."""
    per_seed = {}
    for seed, flags in seeded.items():
        units = units_from_success(unseeded | flags)
        rob = {t: float(units[t].mean()) for t in TESTS}
        per_seed[str(seed)] = rob | {"overall": sum(rob.values()) / 6}
    figures = {"performance": {"score": perf}}
    if runs:
        figures[SUCCESS_FIGURE] = {"unseeded": unseeded, "seeds": {str(s): f for s, f in seeded.items()}}
    return BoardRecord(controller=name, system="acrobot", protocol="ai-olympics-v2", bound=6.0,
                       seeds=tuple(seeded), robustness_seeds=per_seed, figures=figures)  # fmt: skip


def _bounds(frame, name: str) -> list[tuple[float, float]]:
    row = frame.set_index("Controller").loc[name]
    return [(row[c + LOW], row[c + HIGH]) for c in INTERVAL_COLUMNS]


# -- the units from the counts ----------------------------------------------------------------------------------


def test_the_units_of_a_sub_score_are_its_failures_then_its_successes():
    units = units_from_counts({"delay": 10 / 21, "model": 1.0, "overall": 0.3}, {"model": 210, "delay": 21})
    assert list(units) == ["model", "delay"]  # the order of the sizes, the protocol's
    np.testing.assert_array_equal(units["delay"], [0.0] * 11 + [1.0] * 10)
    np.testing.assert_array_equal(units["model"], np.ones(210))
    with pytest.raises(ConfigError, match="not a success fraction of its 21 units"):
        units_from_counts({"delay": 0.5}, {"delay": 21})
    with pytest.raises(ConfigError, match="no sub-score of the test 'model'"):
        units_from_counts({"delay": 0.5}, {"model": 210})
    assert official_sizes() == SIZES


def test_the_bootstrap_of_a_0_1_stratum_is_a_binomial_resample():
    """Resampling n units of which k succeed draws a Binomial(n, k / n) count: the percentile interval of 14
    successes out of 21 is that distribution's 2.5 % and 97.5 % quantiles over 21 (10/21 and 18/21), up to the
    Monte Carlo of 10 000 resamples."""
    interval = stratified_interval(units_from_counts({"delay": 14 / 21}, {"delay": 21}))
    low, high = (stats.binom.ppf(q, 21, 14 / 21) / 21 for q in (0.025, 0.975))
    assert (low, high) == (10 / 21, 18 / 21)
    assert interval.low == pytest.approx(low, abs=1 / 21) and interval.high == pytest.approx(high, abs=1 / 21)


def test_a_resample_depends_on_the_counts_only():
    rng = np.random.default_rng(3)
    units = {t: (rng.random(n) < 0.6).astype(float) for t, n in SIZES.items()}
    shuffled = {t: rng.permutation(v) for t, v in units.items()}
    assert stratified_interval(units) == stratified_interval(shuffled)


def test_units_rebuilt_from_counts_give_the_interval_of_the_runs():
    """On a resampled record (it keeps each seed's sub-scores and its runs' successes): the units rebuilt from the
    sub-scores give, bit for bit, the intervals of the runs' own units; so do an official record's with and without
    its runs' successes on the board."""
    rng = np.random.default_rng(5)
    success = {s: {t: _flags(rng, n * (10 if t in ("measurement_noise", "torque_noise") else 1), 0.7)
                   for t, n in SIZES.items()} for s in (100, 101, 102)}  # fmt: skip
    runs = {s: units_from_success(v) for s, v in success.items()}
    scores = {s: {t: float(u.mean()) for t, u in units.items()} for s, units in runs.items()}
    counts = {s: units_from_counts(v, SIZES) for s, v in scores.items()}
    from_runs, from_counts = pooled_units(runs), pooled_units(counts)
    assert stratified_interval(from_runs) == stratified_interval(from_counts)
    for test in TESTS:
        assert stratified_interval({test: from_runs[test]}) == stratified_interval({test: from_counts[test]})
    unseeded, seeded = _runs(1, 0.7)
    frame = leaderboard_frame([_record("runs", 0.6, unseeded, seeded),
                               _record("counts", 0.6, unseeded, seeded, runs=False)])  # fmt: skip
    assert _bounds(frame, "runs") == _bounds(frame, "counts")
    assert official_units(_record("runs", 0.6, unseeded, seeded))[1] is True  # type: ignore[index]


def test_a_test_the_same_on_every_seed_is_counted_once_and_has_its_interval():
    """The model test's 210 runs (a sub-score of 0.7 on every seed) give the same interval under three seeds as
    under one, with a width (not ``± 0.0``); a seeded test's interval narrows with its pooled units."""
    unseeded, seeded = _runs(2, 0.7)
    frame = leaderboard_frame([_record("three", 0.6, unseeded, seeded, runs=False),
                               _record("one", 0.6, unseeded, {0: seeded[0]}, runs=False)])  # fmt: skip
    rows = frame.set_index("Controller")
    model = [(rows.loc[n, "Model [%] low"], rows.loc[n, "Model [%] high"]) for n in ("three", "one")]
    assert model[0] == model[1] and model[0][1] - model[0][0] > 5.0
    width = {n: rows.loc[n, "Perturbations [%] high"] - rows.loc[n, "Perturbations [%] low"] for n in ("three", "one")}
    assert width["three"] < width["one"]


def test_a_record_whose_overall_is_not_the_mean_of_its_sub_scores_is_refused():
    unseeded, seeded = _runs(2, 0.7)
    record = _record("a", 0.6, unseeded, {0: seeded[0]}, runs=False)
    wrong = BoardRecord(controller="a", system="acrobot", protocol="ai-olympics-v2", seeds=(0,),
                        robustness_seeds={"0": {**record.robustness_seeds["0"], "overall": 0.99}},
                        figures=dict(record.figures))  # fmt: skip
    with pytest.raises(ConfigError, match="not the mean of the sub-scores"):
        leaderboard_frame([wrong])


# -- the tests between neighbouring rows ------------------------------------------------------------------------


@pytest.mark.parametrize("runs", [True, False], ids=["paired", "unpaired"])
def test_a_record_against_its_copy_is_not_different_with_p_1(runs):
    """Paired (both rows carry their runs' successes): every resampled difference is zero; unpaired (from the
    counts): the resampled differences lie symmetrically about zero. Either way p = 1 and ``≈``."""
    unseeded, seeded = _runs(4, 0.7)
    frame = leaderboard_frame([_record("a", 0.6, unseeded, seeded, runs), _record("b", 0.6, unseeded, seeded, runs)])
    first = frame.iloc[0]
    assert first["Next p"] == 1.0 and first["≈ Next"] == "≈"
    assert first["Next Test"] == ("paired" if runs else "unpaired")
    assert re.search(r"\| ≈\s+\| 1\s+\|", to_markdown(frame))  # ≈ Next, Next p


def test_a_clear_gap_has_p_below_the_floor_shown_as_the_floor():
    good, bad = _runs(6, 0.9), _runs(7, 0.3)
    frame = leaderboard_frame([_record("good", 0.6, *good), _record("bad", 0.6, *bad)])
    assert frame["Next p"][0] < P_FLOOR and frame["≈ Next"][0] == ""
    md = to_markdown(frame)
    assert "< 1e-04" in md and set(re.findall(r"[\d.]+e-\d+", md)) == {"1e-04"}  # never 3e-61
    assert "a paired bootstrap on the shared runs" in md
    assert p_text(3e-61) == "< 1e-04" and p_text(0.0) == "< 1e-04" and p_text(0.042) == "0.042"


def test_the_unpaired_test_is_the_conservative_one():
    """Five more perturbation successes out of 150 shared runs, everything else the same: the paired bootstrap sees
    that only one entry's runs differ; the unpaired one, which resamples each entry's units on its own, does not."""
    rng = np.random.default_rng(8)
    a = {t: (rng.random(n) < 0.7).astype(float) for t, n in (SIZES | {"perturbation": 150}).items()}
    b = {t: v.copy() for t, v in a.items()}
    b["perturbation"][np.flatnonzero(a["perturbation"] == 0)[:5]] = 1.0
    paired, unpaired = paired_bootstrap(b, a), unpaired_bootstrap(b, a)
    assert paired.difference.estimate == pytest.approx(unpaired.difference.estimate)
    assert paired.p_value < 0.05 < unpaired.p_value and not unpaired.paired
