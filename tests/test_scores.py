"""Score functions on hand-computed cases and on the published vectors."""

import math

import numpy as np
import pytest

from workbench.scores import (
    RobustnessScores,
    energy,
    final_score,
    final_state_success,
    performance_criteria,
    realai_score,
    swingup_time,
    torque_cost,
    torque_smoothness,
    velocity_cost,
)
from workbench.trajectory import Trajectory, read_trajectory_csv

UP = [np.pi, 0.0, 0.0, 0.0]
DOWN = [0.0, 0.0, 0.0, 0.0]


def states(pattern):
    return np.array([UP if c == "u" else DOWN for c in pattern], dtype=float)


T10 = np.linspace(0.0, 9.998, 6)  # the scan only looks at the times, any grid ending near 10 s works


@pytest.mark.parametrize(
    ("pattern", "index"),
    [
        ("dduuuu", 2),  # up from sample 2 on
        ("dddddu", 5),  # only the last sample up: never examined -> t[N-1]
        ("dduuud", 2),  # the last sample is never examined, even when down
        ("ddddud", 4),  # sample N-2 up
        ("dduudd", 5),  # sample N-2 down -> t[N-1]
        ("uuuuuu", 1),  # sample 0 is never examined
        ("uduuuu", 2),
    ],
)
def test_swingup_backward_scan(pattern, index):
    assert swingup_time(T10, states(pattern), 0.2, 0.3) == T10[index]


def test_swingup_threshold_is_strict_and_short_trajectories_are_inf():
    # an end effector exactly at the threshold is not "up". Exactly, on every CPU: hanging (cos 0 = 1 in every
    # libm) the height is -(0.2 + 0.3) = -0.5, and the threshold is height * 0.5, a product that is exact
    # (an arccos-made state 1 ulp off the threshold flips with the libm's last bit)
    x = np.zeros((6, 4))
    assert swingup_time(T10, x, 0.2, 0.3, height=-1.0) == T10[5]  # -0.5 > -0.5 is false: never up
    assert swingup_time(T10, x, 0.2, 0.3, height=np.nextafter(-1.0, -2.0)) == T10[1]  # 1 ulp lower: up
    assert swingup_time(np.linspace(0, 5, 6), states("uuuuuu"), 0.2, 0.3) == math.inf


def test_costs_hand_computed():
    t = np.array([0.0, 0.5, 1.5])
    x = np.array([[0.0, 0.0, 1.0, 2.0], [1.0, -2.0, 3.0, 0.0], [4.0, 0.0, 100.0, 100.0]])
    u = np.array([[2.0, 1.0], [-1.0, 3.0], [50.0, -50.0]])
    assert energy(x, u) == pytest.approx(abs(1 * 2) + abs(3 * -1) + abs(-2 * 1) + abs(2 * 3))
    assert torque_cost(t, u) == pytest.approx((4 + 1) * 0.5 + (1 + 9) * 1.0)
    assert velocity_cost(t, x) == pytest.approx((1 + 4) * 0.5 + (9 + 0) * 1.0)
    # population std of the first differences of all torques, summed over joints
    d1, d2 = np.array([-3.0, 51.0]), np.array([2.0, -53.0])
    assert torque_smoothness(u) == pytest.approx(d1.std() + d2.std())
    assert torque_smoothness(u) == pytest.approx(27.0 + 27.5)


def test_realai_score_pi_inside_tanh():
    c = {"swingup_time": 2.0, "energy": 6.0, "torque_cost": 2.0, "torque_smoothness": 0.01, "velocity_cost": 40.0}
    expected = 1 - (5 * math.tanh(math.pi * 0.1)) / 5  # every criterion is a tenth of its norm
    assert realai_score(c, 1) == pytest.approx(expected, abs=1e-15)
    assert realai_score(c, 0) == 0.0


def test_all_published_rows_rescore_exactly(published):
    rows = published["performance_v2"]
    assert len(rows) == 14
    for row in rows:
        assert realai_score(row, 1) == pytest.approx(row["score"], abs=1e-12), row["controller"]


def test_published_robustness_overall(published):
    rows = published["robustness_v2"]
    assert len(rows) == 14
    for row in rows:
        s = RobustnessScores(**{k: row[k] for k in ("model", "measurement_noise", "torque_noise", "responsiveness",
                                                       "delay", "perturbation")})  # fmt: skip
        assert s.overall == pytest.approx(row["overall"], abs=1e-9), row["controller"]


def test_final_scores_of_spec_6_4(published):
    perf = {(r["system"], r["controller"]): r["score"] for r in published["performance_v2"]}
    rob = {(r["system"], r["controller"]): r["overall"] for r in published["robustness_v2"]}
    assert final_score(perf["acrobot", "history_sac"], rob["acrobot", "history_sac"]) == pytest.approx(
        0.702952, abs=1e-6
    )
    assert final_score(perf["pendubot", "ar_eapo"], rob["pendubot", "ar_eapo"]) == pytest.approx(0.785693, abs=1e-6)
    assert final_score(perf["acrobot", "evolsac"], rob["acrobot", "evolsac"]) == pytest.approx(0.605521, abs=1e-6)


def test_published_pendubot_simulation_scored_to_1e9(data_dir, published):
    traj = read_trajectory_csv(data_dir / "pendubot_riccati_sim.csv.gz")
    row = next(
        r for r in published["performance_v2"] if (r["system"], r["controller"]) == ("pendubot", "ilqr_riccati_lqr")
    )
    crit = performance_criteria(traj)
    assert crit.success == 1
    for key in ("swingup_time", "energy", "torque_cost", "torque_smoothness", "velocity_cost", "score"):
        assert getattr(crit, key) == pytest.approx(row[key], rel=1e-9, abs=1e-12), key


def test_failed_or_nan_trajectories_score_zero():
    t = np.arange(5000) * 0.002
    x = np.tile(UP, (5000, 1))
    u = np.zeros((5000, 2))
    assert performance_criteria(Trajectory(t=t, x=x, u=u)).score > 0.9
    assert performance_criteria(Trajectory(t=t, x=x, u=u, failure="boom")).score == 0.0
    x[100, 0] = np.nan
    assert performance_criteria(Trajectory(t=t, x=x, u=u)).score == 0.0


def test_success_box_is_strict_and_wraps():
    assert final_state_success(np.array([np.pi + 2 * np.pi * 3, 2 * np.pi, 0.0, 0.0]))
    assert final_state_success(np.array([np.pi + 0.3499, -0.3499, 0.999, -0.999]))
    assert not final_state_success(np.array([np.pi + 0.35, 0.0, 0.0, 0.0]))
    assert not final_state_success(np.array([np.pi, 0.0, 1.0, 0.0]))
    assert not final_state_success(np.array([np.nan, 0.0, 0.0, 0.0]))
