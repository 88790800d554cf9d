"""The robustness protocol against the published per-run results of the pendubot ilqr_riccati_lqr entry."""

import numpy as np
import pytest

from workbench.controllers.official import ref_ilqr_riccati
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import get_system
from workbench.perturbations import load_profiles, random_profile
from workbench.suites.v2.grid import (
    MODEL_TESTS,
    grid_scenarios,
    model_parameter_values,
    perturbation_profiles,
    run_robustness,
)


@pytest.fixture(scope="module")
def replay(data_dir):
    profiles = load_profiles(data_dir / "pendubot_riccati_robustness.json")
    return run_robustness(
        ref_ilqr_riccati(get_system("pendubot")), get_system("pendubot"), seed=0, perturbations=profiles
    )


def _runs(result, test, parameter=None):
    return [r for r in result.runs if r.test == test and (parameter is None or r.parameter == parameter)]


def test_grid_has_722_runs_in_protocol_order():
    runs = grid_scenarios(get_system("pendubot"), perturbations=perturbation_profiles(0))
    assert len(runs) == 722
    order = []
    for r in runs:
        if not order or order[-1] != r.test:
            order.append(r.test)
    assert order == ["model", "measurement_noise", "torque_noise", "responsiveness", "delay", "perturbation"]
    assert all(r.scenario.actuation == "selection" for r in runs)
    noise = [r for r in runs if r.test == "torque_noise" and r.value > 0]
    assert all(r.scenario.disturbances.torque_noise[1] == 0.0 for r in noise)  # only the actuated joint


def test_model_values_are_the_published_lists(published_robustness):
    nominal = v2_parameters("pendubot")
    for name in MODEL_TESTS:
        np.testing.assert_allclose(model_parameter_values(name, nominal), published_robustness["model"][name]["values"],
                                   rtol=1e-15, atol=0)  # fmt: skip


def test_deterministic_tests_reproduce_every_published_flag_and_cost(replay, published_robustness):
    pub = published_robustness
    for name in MODEL_TESTS:
        mine = _runs(replay, "model", name)
        assert [r.success for r in mine] == pub["model"][name]["successes"], name
        for r, cost, ok in zip(mine, pub["model"][name]["free_costs"], pub["model"][name]["successes"]):
            if ok:
                assert r.free_cost == pytest.approx(cost, rel=1e-6), (name, r.value)
    for test in ("responsiveness", "delay", "perturbation"):
        mine = _runs(replay, test)
        assert [r.success for r in mine] == pub[test]["successes"], test
        for r, cost, ok in zip(mine, pub[test]["free_costs"], pub[test]["successes"]):
            if ok:
                assert r.free_cost == pytest.approx(cost, rel=1e-6), (test, r.value)


def test_perturbation_replay_reproduces_the_costs_of_failed_runs_too(replay, published_robustness):
    # every perturbation run of this entry fails; their costs still prove the pulse timing (one-sample lag)
    mine = np.array([r.free_cost for r in _runs(replay, "perturbation")])
    # rtol 1e-4, stated: 49 runs agree to 2.5e-7; the run of profile 38 ends spinning (q1 ~ 133 rad), chaotic, and
    # its cost (dominated by the unwrapped final angle) is 6.6e-6 off here and moves by up to 3.2e-6 between CPUs
    np.testing.assert_allclose(mine, published_robustness["perturbation"]["free_costs"], rtol=1e-4)


def test_sub_scores_match_the_published_entry(replay, published):
    row = next(
        r for r in published["robustness_v2"] if (r["system"], r["controller"]) == ("pendubot", "ilqr_riccati_lqr")
    )
    scores = replay.scores
    for key in ("model", "responsiveness", "delay", "perturbation"):
        assert getattr(scores, key) == pytest.approx(row[key], abs=1e-9), key
    # the noise tests draw other random numbers than the published run: statistically the same
    assert abs(scores.measurement_noise - row["measurement_noise"]) <= 2 / 21
    assert abs(scores.torque_noise - row["torque_noise"]) <= 2 / 21


def test_noise_success_counts_match_statistically(replay, published_robustness):
    for test in ("measurement_noise", "torque_noise"):
        mine = _runs(replay, test)
        levels = sorted({r.value for r in mine})
        counts = np.array([sum(r.success for r in mine if r.value == v) for v in levels])
        published = np.array([sum(s) for s in published_robustness[test]["successes"]])
        assert counts[0] == published[0] == 10  # sigma 0 is deterministic
        # two binomial samples of 10 per level: no level differs by more than 4, and the totals differ by less
        # than three standard deviations of the difference (pooled success rate per level)
        assert np.abs(counts - published).max() <= 4, (test, counts, published)
        pooled = (counts + published) / 20
        sd = np.sqrt(np.sum(2 * 10 * pooled * (1 - pooled)))
        assert abs(counts.sum() - published.sum()) <= 3 * sd, (test, counts, published, sd)


def test_same_seed_same_result_and_profiles_from_the_seed():
    a = [p.mu for p in perturbation_profiles(5)]
    b = [p.mu for p in perturbation_profiles(5)]
    c = [p.mu for p in perturbation_profiles(6)]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))
    r1 = run_robustness(
        ref_ilqr_riccati(get_system("pendubot")), get_system("pendubot"), seed=5, tests=("measurement_noise",)
    )
    r2 = run_robustness(
        ref_ilqr_riccati(get_system("pendubot")), get_system("pendubot"), seed=5, tests=("measurement_noise",)
    )
    assert r1.runs == r2.runs
    assert np.isnan(r1.scores.model) and not np.isnan(r1.scores.measurement_noise)


def test_random_profile_follows_the_protocol_ranges():
    rng = np.random.default_rng(0)
    for _ in range(200):
        p = random_profile(rng)
        centres = np.sort(p.mu.ravel())
        assert centres[0] >= 1.0 and centres[-1] <= 9.0
        assert np.all(np.diff(centres) >= 1.0)
        assert ((p.sigma >= 0.05) & (p.sigma <= 0.1)).all()
        assert ((np.abs(p.amplitude) >= 0.5) & (np.abs(p.amplitude) <= 5.0)).all()
