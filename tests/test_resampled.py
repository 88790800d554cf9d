"""Our resampled v2 grid (`workbench.suites.v2.resampled`), the stratified bootstrap (`workbench.bootstrap`) and the
board's resampled columns: the points lie in the official ranges and change with the seed, the grid is the official
one's at the official points, a seed gives the same runs on every path, the bootstrap interval of a 0/1 sample is
close to the binomial one, and an entry against its copy is ``≈`` with p = 1."""

from __future__ import annotations

import io
import json
import math
import re
from dataclasses import replace

import numpy as np
import pytest
from rich.console import Console
from scipy import stats

from workbench.bootstrap import (
    P_FLOOR,
    grid_units,
    p_text,
    paired_bootstrap,
    pooled_units,
    stratified_interval,
    units_from_success,
)
from workbench.distributed import GRID, RESAMPLED, grid_runs
from workbench.errors import ConfigError
from workbench.leaderboard import (
    COLUMNS,
    RESAMPLED_FINAL,
    RESAMPLED_MARK,
    RESAMPLED_P,
    RESAMPLED_ROBUSTNESS,
    leaderboard_frame,
    terminal_board,
    to_markdown,
)
from workbench.models.systems import get_system
from workbench.records import BoardRecord
from workbench.registry import make
from workbench.suites.v2.grid import (
    MODEL_TESTS,
    N_REPETITIONS,
    N_VALUES,
    TESTS,
    evaluate_runs,
    grid_scenarios,
    perturbation_profiles,
    sub_scores,
)
from workbench.suites.v2.resampled import (
    DELAY_STEPS,
    DT,
    POINT_TESTS,
    PROTOCOL,
    draw_points,
    official_points,
    point_ranges,
    resampled_runs,
    run_resampled,
    runs_at,
)
from workbench.suites.v2.suite import SUITE

ACROBOT, PENDUBOT = get_system("acrobot"), get_system("pendubot")


# -- the points and the runs ------------------------------------------------------------------------------------------


def _key(run) -> tuple:
    """What a run simulates, comparable (a perturbation profile holds arrays: compared by their bytes)."""
    dist = run.scenario.disturbances
    profile = dist.perturbation
    fields = ("mu", "sigma", "amplitude")
    arrays = () if profile is None else tuple(np.asarray(getattr(profile, f)).tobytes() for f in fields)
    return (run.test, run.parameter, run.value, run.repetition, run.scenario.label, run.scenario.plant,
            run.scenario.actuation, replace(dist, perturbation=None), arrays)  # fmt: skip


def _same(a, b) -> bool:
    return len(a) == len(b) and all(_key(x) == _key(y) for x, y in zip(a, b, strict=True))


def _official_span(runs, test: str, parameter: str | None = None) -> tuple[float, float]:
    values = [r.value for r in runs if r.test == test and (parameter is None or r.parameter == parameter)]
    return min(values), max(values)


@pytest.mark.parametrize("system", [ACROBOT, PENDUBOT], ids=["acrobot", "pendubot"])
def test_the_ranges_are_the_official_grids(system):
    """Each test's range is the span of the official grid's points (the model parameters' and the others')."""
    official = grid_scenarios(system, perturbations=perturbation_profiles(0))
    ranges = point_ranges(system)
    for name in MODEL_TESTS:
        assert ranges[f"model:{name}"] == pytest.approx(_official_span(official, "model", name), rel=1e-12)
    for test in ("measurement_noise", "torque_noise", "responsiveness", "delay"):
        assert ranges[test] == pytest.approx(_official_span(official, test), rel=1e-12)


@pytest.mark.parametrize("system", [ACROBOT, PENDUBOT], ids=["acrobot", "pendubot"])
def test_the_grid_at_the_official_points_is_the_official_grid(system):
    """`runs_at` builds the same 722 runs as the official grid from its points: same tests, parameters, values,
    repetitions, plants and disturbances, in the same order; only the points differ in the resampled grid."""
    profiles = perturbation_profiles(3)
    assert _same(runs_at(system, official_points(system), perturbations=profiles),
                 grid_scenarios(system, perturbations=perturbation_profiles(3)))  # fmt: skip


@pytest.mark.parametrize("seed", [0, 100, 104])
def test_the_resampled_points_lie_in_the_official_ranges_and_change_with_the_seed(seed):
    points = draw_points(ACROBOT, seed)
    assert list(points) == list(POINT_TESTS)
    for test, (low, high) in point_ranges(ACROBOT).items():
        values = points[test]
        assert values.shape == (N_VALUES,)
        assert np.all((values >= low) & (values <= high)), test
        assert len(set(values.tolist())) > N_VALUES // 2, test  # a sample, not one value repeated
    steps = points["delay"] / DT
    np.testing.assert_array_equal(steps, np.round(steps))  # whole simulator steps, 0-20
    assert steps.min() >= 0 and steps.max() <= DELAY_STEPS
    assert all(int(d / DT) == round(d / DT) for d in points["delay"])  # the simulator's int(delay / dt) is the step
    other = draw_points(ACROBOT, seed + 1)
    for test in POINT_TESTS:
        assert not np.array_equal(points[test], other[test]), test
        assert not np.allclose(points[test], official_points(ACROBOT)[test]), test
    np.testing.assert_array_equal(draw_points(ACROBOT, seed)["model:I2"], points["model:I2"])  # reproducible


def test_the_resampled_runs_of_a_seed_are_those_of_every_path():
    """The local grid, the grid a Ray worker rebuilds (`workbench.distributed.grid_runs`, from the seed and its
    profiles) and the grid rebuilt from scratch are the same runs; the official grid's worker path is unchanged."""
    local = resampled_runs(PENDUBOT, seed=101)
    worker = grid_runs(RESAMPLED, PENDUBOT, 101, 6.0, perturbation_profiles(101))
    assert _same(worker, local) and _same(local, resampled_runs(PENDUBOT, seed=101))
    assert [r.scenario.label for r in local] != [r.scenario.label for r in resampled_runs(PENDUBOT, seed=102)]
    profiles = perturbation_profiles(101)
    assert _same(grid_runs(GRID, PENDUBOT, 101, 6.0, profiles), grid_scenarios(PENDUBOT, perturbations=profiles))
    with pytest.raises(ConfigError, match="v2-resampled"):
        grid_runs("v3", PENDUBOT, 0, 6.0, profiles)


def test_a_run_gives_the_same_result_whatever_the_batch_around_it():
    """Seed s gives run i the same noise and the same result in one batch and split over several (the serial and
    the batched evaluation of the same positions), as the Ray chunks split it."""
    runs = resampled_runs(ACROBOT, seed=100)
    noisy = [i for i, r in enumerate(runs) if r.test == "measurement_noise"][:: 4 * N_REPETITIONS + 1][:4]
    positions = [*noisy, next(i for i, r in enumerate(runs) if r.test == "delay")]
    ctrl = make("lqr", ACROBOT)
    batched = evaluate_runs(ctrl, runs, positions, seed=100)
    serial = [r for i in positions for r in evaluate_runs(ctrl, runs, [i], seed=100)]
    assert batched == serial


def test_a_resampled_grid_of_two_tests_scores_its_runs():
    """A resampled grid of two tests (42 runs of LQR): the sub-scores are the v2 rules' on its runs, the other tests
    NaN, and its JSON names the protocol (ours)."""
    result = run_resampled(make("lqr", ACROBOT), ACROBOT, seed=100, tests=("responsiveness", "delay"))
    assert [r.test for r in result.runs] == ["responsiveness"] * N_VALUES + ["delay"] * N_VALUES
    expected = sub_scores(result.runs)
    assert (result.scores.responsiveness, result.scores.delay) == (expected.responsiveness, expected.delay)
    assert math.isnan(result.scores.model) and math.isnan(result.scores.perturbation)
    assert result.to_json()["protocol"] == PROTOCOL
    delays = [r.value for r in result.runs if r.test == "delay"]
    np.testing.assert_array_equal(delays, draw_points(ACROBOT, 100)["delay"])


def test_the_suite_runs_the_resampled_protocol_and_refuses_replayed_profiles():
    SUITE.check_robustness("v2-resampled", perturbations=False, ray=True)  # the Ray backend takes it
    with pytest.raises(ConfigError, match="resampled"):
        SUITE.check_robustness("v2-resampled", perturbations=True, ray=False)
    assert "ours, not official" in SUITE.robustness_title("v2-resampled")


def test_only_the_v2_suite_has_resampled_seeds(tmp_path):
    from workbench.comparison import compare

    with pytest.raises(ConfigError, match="resampled"):
        compare(get_system("cartpole"), ["lqr"], out=tmp_path, resampled_seeds=(100,))


# -- the bootstrap ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("n", "k", "tolerance"), [(21, 7, 0.04), (21, 10, 0.04), (21, 14, 0.04), (210, 150, 0.01),
                                                   (210, 190, 0.01)])  # fmt: skip
def test_the_bootstrap_interval_of_a_0_1_sample_is_the_binomial_one(n, k, tolerance):
    """A deterministic sub-score of k successes in n points (the 21 of a test, the 210 of the model test) gets the
    interval its sample allows: within ``tolerance`` of Wilson's (0.04 at 21 points, 0.01 at 210), never zero."""
    sample = np.r_[np.ones(k), np.zeros(n - k)]
    interval = stratified_interval({"delay": sample})
    wilson = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    assert interval.estimate == pytest.approx(k / n)
    assert interval.low == pytest.approx(wilson.low, abs=tolerance)
    assert interval.high == pytest.approx(wilson.high, abs=tolerance)
    assert interval.high - interval.low > 0.05


def test_a_sub_score_of_one_has_no_bootstrap_width():
    """The documented limit: every resample of 21 successes is 21 successes (Wilson: >= 0.845)."""
    interval = stratified_interval({"delay": np.ones(21)})
    assert interval.low == interval.high == 1.0


def test_the_stratified_statistic_is_the_robustness_score():
    runs = resampled_runs(ACROBOT, seed=100)
    rng = np.random.default_rng(0)
    results = [_result(r, bool(rng.random() < 0.7)) for r in runs]
    units = grid_units(results)
    assert set(units) == set(TESTS)
    assert [units[t].size for t in TESTS] == [210, 21, 21, 21, 21, 50]
    interval = stratified_interval(units)
    assert interval.estimate == pytest.approx(sub_scores(results).overall, abs=1e-12)
    assert interval.low < interval.estimate < interval.high
    success = {t: "".join("1" if r.success else "0" for r in results if r.test == t) for t in TESTS}
    from_text = units_from_success(success)
    assert all(np.array_equal(from_text[t], units[t]) for t in TESTS)


def _result(run, success: bool):
    from workbench.suites.v2.grid import RunResult

    return RunResult(run.test, run.parameter, run.value, run.repetition, success, 0.0, None)


def test_pooled_units_count_a_test_that_draws_nothing_from_the_seed_once():
    per_seed = {0: {"model": np.ones(210), "perturbation": np.zeros(50)},
                1: {"model": np.ones(210), "perturbation": np.ones(50)}}  # fmt: skip
    pooled = pooled_units(per_seed, shared=("model",))
    assert pooled["model"].size == 210 and pooled["perturbation"].size == 100


def test_an_entry_against_its_copy_is_not_different_and_a_clear_gap_is():
    rng = np.random.default_rng(1)
    units = {t: (rng.random(n) < 0.8).astype(float) for t, n in zip(TESTS, (210, 21, 21, 21, 21, 50), strict=True)}
    same = paired_bootstrap(units, {t: v.copy() for t, v in units.items()})
    assert same.p_value == 1.0 and not same.significant
    assert same.difference.low == same.difference.high == 0.0
    better = {t: np.ones_like(v) for t, v in units.items()}
    gap = paired_bootstrap(better, units)
    assert gap.significant and gap.p_value < 1e-3 and gap.difference.low > 0
    assert p_text(0.0) == "< 1e-04" and p_text(0.031) == "0.031" and p_text(1.0) == "1"
    with pytest.raises(ConfigError, match="same units"):
        paired_bootstrap(units, {"model": units["model"]})


# -- the board ------------------------------------------------------------------------------------------------------


def _record(name: str, perf: float, success: dict[str, dict[str, str]]) -> BoardRecord:
    scores = {"model": 189 / 210, "measurement_noise": 19 / 21, "torque_noise": 19 / 21, "responsiveness": 19 / 21,
              "delay": 19 / 21, "perturbation": 45 / 50}  # fmt: skip
    scores["overall"] = sum(scores.values()) / 6
    resampled = {"protocol": PROTOCOL, "seeds": [100, 101], "success": success}
    return BoardRecord(controller=name, system="acrobot", protocol="ai-olympics-v2", bound=6.0, seeds=(0, 1),
                       robustness_seeds={"0": scores, "1": scores},
                       figures={"performance": {"score": perf}, "resampled": resampled})  # fmt: skip


def _success(seed: int, p: float) -> dict[str, str]:
    rng = np.random.default_rng(seed)
    sizes = {"model": 210, "measurement_noise": 210, "torque_noise": 210, "responsiveness": 21, "delay": 21,
             "perturbation": 50}  # fmt: skip
    return {t: "".join("1" if rng.random() < p else "0" for _ in range(n)) for t, n in sizes.items()}


def test_the_board_shows_the_resampled_columns_after_the_official_ones():
    success = {"100": _success(100, 0.8), "101": _success(101, 0.8)}
    records = [_record("a", 0.6, success), _record("a-copy", 0.6, success),
               _record("c", 0.5, {"100": _success(7, 0.3), "101": _success(8, 0.3)})]  # fmt: skip
    frame = leaderboard_frame(records)
    assert list(frame.columns) == COLUMNS
    assert COLUMNS.index(RESAMPLED_ROBUSTNESS) > COLUMNS.index("Combined [%]")
    rows = {r["Controller"]: r for r in frame.to_dict("records")}
    units = pooled_units({s: units_from_success(v) for s, v in success.items()})
    robustness = float(np.mean([units[t].mean() for t in units]))
    assert rows["a"][RESAMPLED_ROBUSTNESS] == pytest.approx(robustness)
    assert rows["a"][RESAMPLED_FINAL] == pytest.approx((0.6 + robustness) / 2)
    assert rows["a"][RESAMPLED_FINAL + " low"] < rows["a"][RESAMPLED_FINAL] < rows["a"][RESAMPLED_FINAL + " high"]
    first = frame["Controller"][0]
    assert first in ("a", "a-copy") and rows[first][RESAMPLED_P] == 1.0 and rows[first][RESAMPLED_MARK] == "≈"
    second = frame["Controller"][1]
    assert rows[second][RESAMPLED_P] < P_FLOOR and rows[second][RESAMPLED_MARK] == ""  # against c: far apart
    text = to_markdown(frame)
    assert "Resampled Final" in text and "< 1e-04" in text and f"{rows['a'][RESAMPLED_FINAL]:.3f} [" in text
    console = Console(width=80, record=True, file=io.StringIO())
    console.print(terminal_board(frame))  # the official intervals below their figures, the resampled final beside
    shown = console.export_text()
    assert max(len(line) for line in shown.splitlines()) <= 80 and "Resampled" in shown and "a-copy" in shown
    assert f"{rows['a']['Final Score low']:.3f}–{rows['a']['Final Score high']:.3f}" in shown


def test_a_board_without_the_resampled_grid_shows_none_of_its_columns():
    record = _record("a", 0.6, {})
    frame = leaderboard_frame([record])
    assert math.isnan(frame[RESAMPLED_FINAL][0])
    assert "Resampled" not in to_markdown(frame)


# -- the compare ----------------------------------------------------------------------------------------------------


def _fake_results(runs, seed: int, tests) -> list:
    """Deterministic run results (no simulation): a run succeeds when its position and the seed say so."""
    return [_result(r, (i * 7 + seed) % 5 != 0) for i, r in enumerate(runs) if r.test in tests]


def test_compare_caches_the_resampled_seeds_one_by_one_and_fills_their_columns(tmp_path, monkeypatch):
    """The compare's wiring without the grids' cost: the official grid, the combined test and the resampled grid
    are replaced by deterministic runs; each held-out seed is its own cached part, a further seed computes only
    itself, and the board's resampled columns follow the official ones."""
    from types import SimpleNamespace

    from workbench.comparison import compare
    from workbench.suites.v2 import combined, grid, resampled
    from workbench.suites.v2.grid import assemble

    calls: list[tuple[str, int]] = []

    def official(controller, system, *, seed, bound, tests=TESTS, progress=None, **_):
        profiles = perturbation_profiles(seed)
        runs = grid_scenarios(system, perturbations=profiles, bound=bound)
        calls.append(("v2", seed))
        return assemble(system.name, seed, _fake_results(runs, seed, tests), profiles)

    def drawn(controller, system, *, seed, bound, tests=TESTS, progress=None, **_):
        calls.append(("resampled", seed))
        runs = resampled_runs(system, seed=seed, bound=bound)
        return resampled.ResampledResult.of(assemble(system.name, seed, _fake_results(runs, seed + 1, tests),
                                                     perturbation_profiles(seed)))  # fmt: skip

    def mixed(controller, system, *, seed, bound, progress=None, **_):
        return SimpleNamespace(runs=(None,) * 200, success_fraction=0.5)

    monkeypatch.setattr(grid, "run_robustness", official)
    monkeypatch.setattr(resampled, "run_resampled", drawn)
    monkeypatch.setattr(combined, "run_combined", mixed)
    first = compare(ACROBOT, ["lqr"], out=tmp_path, seeds=(0,), resampled_seeds=(100, 101), animations=False,
                    published=False)  # fmt: skip
    assert sorted(c for c in calls if c[0] == "resampled") == [("resampled", 100), ("resampled", 101)]
    (record,) = [r for r in first.records if r.controller == "lqr"]
    figure = record.figure("resampled")
    assert figure["protocol"] == PROTOCOL and sorted(figure["scores"]) == ["100", "101"]
    assert [len(figure["success"]["100"][t]) for t in TESTS] == [210, 210, 210, 21, 21, 50]
    assert (tmp_path / "acrobot" / "cache" / "lqr" / "resampled-seed-101.json").is_file()
    row = first.to_frame().set_index("Controller").loc["lqr"]
    units = pooled_units({s: units_from_success(figure["success"][str(s)]) for s in (100, 101)})
    assert row[RESAMPLED_ROBUSTNESS] == pytest.approx(np.mean([units[t].mean() for t in TESTS]))
    assert "Resampled Final" in first.leaderboard_md.read_text()
    site = (tmp_path / "index.html").read_text()
    head = re.findall(r"<th[^>]*>([^<]*)</th>", site)
    assert head.index("Resampled Final") > head.index("Combined [%]") and "Resampled ≈ Next" in head
    page = (tmp_path / "acrobot" / "lqr" / "index.html").read_text()
    assert "Resampled grid (ours, not official" in page and "<th>Resampled Final</th>" in page
    calls.clear()
    compare(ACROBOT, ["lqr"], out=tmp_path, seeds=(0,), resampled_seeds=(100, 101, 102), animations=False,
            published=False)  # fmt: skip
    assert calls == [("resampled", 102)]  # the official parts and seeds 100-101 are reused


def test_the_official_parts_keep_their_runs_successes_and_old_parts_still_load(tmp_path, monkeypatch):
    """A fresh seed part keeps its seeded tests' successes, the record carries them with the unseeded tests' (for the
    paired test); a part stored before it kept them is read with those of the seed's per-run results written beside
    it, and without those the record has none and the board rebuilds the units from the counts."""
    from workbench.comparison import compare
    from workbench.leaderboard import SUCCESS_FIGURE
    from workbench.suites.v2 import combined, grid
    from workbench.suites.v2.grid import assemble

    def official(controller, system, *, seed, bound, tests=TESTS, progress=None, **_):
        profiles = perturbation_profiles(seed)
        runs = grid_scenarios(system, perturbations=profiles, bound=bound)
        return assemble(system.name, seed, _fake_results(runs, seed, tests), profiles)

    def mixed(controller, system, *, seed, bound, progress=None, **_):
        from types import SimpleNamespace

        return SimpleNamespace(runs=(None,) * 200, success_fraction=0.5)

    monkeypatch.setattr(grid, "run_robustness", official)
    monkeypatch.setattr(combined, "run_combined", mixed)

    def run():
        result = compare(ACROBOT, ["lqr"], out=tmp_path, seeds=(0, 1), animations=False, published=False)
        return next(r for r in result.records if r.controller == "lqr"), result

    record, result = run()
    figure = record.figure(SUCCESS_FIGURE)
    assert [len(figure["unseeded"][t]) for t in ("model", "responsiveness", "delay")] == [210, 21, 21]
    assert sorted(figure["seeds"]) == ["0", "1"] and [len(figure["seeds"]["1"][t]) for t in
                                                      ("measurement_noise", "torque_noise", "perturbation")] == [
        210, 210, 50]  # fmt: skip
    for seed in ("0", "1"):
        units = units_from_success(figure["unseeded"] | figure["seeds"][seed])
        assert {t: float(units[t].mean()) for t in TESTS} == {t: record.robustness_seeds[seed][t] for t in TESTS}
    cache = tmp_path / "acrobot" / "cache" / "lqr"
    for seed in (0, 1):  # parts as stored before they kept their successes (the same keys)
        path = cache / f"seed-{seed}.json"
        part = json.loads(path.read_text())
        assert set(part["success"]) == {"measurement_noise", "torque_noise", "perturbation"}
        path.write_text(json.dumps({k: v for k, v in part.items() if k != "success"}))
    again, result = run()
    assert result.reused == ("lqr",) and again.figure(SUCCESS_FIGURE) == figure  # from the per-run results
    (tmp_path / "acrobot" / "lqr" / "robustness" / "seed-1.json.gz").unlink()
    old, result = run()
    assert result.reused == ("lqr",) and SUCCESS_FIGURE not in old.figures
    row = result.to_frame().set_index("Controller").loc["lqr"]
    assert row["Final Score low"] < row["Final Score"] < row["Final Score high"]  # from the counts


def test_make_compare_runs_the_held_out_seeds_of_the_suite():
    """The committed v2 boards carry the resampled grid over `RESAMPLED_SEEDS` (100-104); the cart-pole's do not."""
    from pathlib import Path

    from workbench.statistics import parse_seeds
    from workbench.suites.v2.suite import RESAMPLED_SEEDS

    makefile = (Path(__file__).resolve().parents[1] / "Makefile").read_text()
    v2_rule = makefile.split("compare-acrobot compare-pendubot: $(STAMP)")[1].split("\n\n")[0]
    given = v2_rule.split("--resampled-seeds ")[1].split()[0]
    assert parse_seeds(given) == RESAMPLED_SEEDS
    cartpole_rule = makefile.split("compare-cartpole: $(STAMP)")[1].split("\n\n")[0]
    assert "--resampled-seeds" not in cartpole_rule
