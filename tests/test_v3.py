"""The v3 suite (issue 36): schedules against numpy's legacy generator drawn by hand, the reset PID against its
formula, the window lengths against the spec's verified table, the uptime score on hand-made trajectories."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from workbench.controllers.base import BatchControllerBase
from workbench.errors import ConfigError
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import get_system
from workbench.simulator import time_grid
from workbench.suites.v3.protocol import v3_config
from workbench.suites.v3.resets import (
    ResetSchedule,
    gravity_torque,
    official_schedule,
    seeded_schedule,
)
from workbench.suites.v3.score import is_up, number_of_swingups, uptime, v3_criteria, v3_score
from workbench.suites.v3.supervisor import ResetSupervisor
from workbench.trajectory import Trajectory

DELTA = 60.0 / 16


# -- the schedule (spec §2.1, §4.4) ------------------------------------------------------------------------------


def _hand_april(seed: int, skipped_doubles: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rs = np.random.RandomState(seed)
    rs.random_sample(skipped_doubles)
    table = 2 * np.pi * rs.random_sample(60).reshape(15, 4) - np.pi
    table[:, 2:] *= 4.0
    times = np.array([(j + 1) * 3.75 for j in range(15)]) + 2.0 * (rs.random_sample(15) - 0.5)
    return times, table


def test_april_schedule_is_the_legacy_draw_by_hand() -> None:
    for seed in (0, 333, 777):
        times, table = _hand_april(seed)
        schedule = official_schedule(seed)
        np.testing.assert_array_equal(schedule.times, times)
        np.testing.assert_array_equal(schedule.targets, table)
        np.testing.assert_array_equal(schedule.positions, table[:, :2])


def test_april_schedule_matches_the_published_schedules() -> None:
    # spec §4.4, read from the published plots and matched to seed 333 (acrobot) / 777 (pendubot), 0 prior words
    s333 = official_schedule(333)
    np.testing.assert_allclose(s333.times, [3.4035, 6.8570, 11.0847, 14.7531, 18.6623, 21.9897, 26.6599, 29.2397,
                                            33.3879, 38.0553, 40.3788, 45.9899, 47.9368, 53.0290, 55.5594],
                               atol=5e-5)  # fmt: skip
    q1 = [0.272, -0.825, -1.600, -1.642, 2.776, 1.422, -2.876, -1.877, 0.579, -3.118, -1.478, 2.994, 0.113, 0.293,
          -1.999]  # fmt: skip
    q2 = [1.439, -2.838, 2.347, -1.862, -0.208, -0.099, -1.608, 2.403, 1.309, 0.436, -0.957, -2.873, 1.353, 0.374,
          0.738]  # fmt: skip
    np.testing.assert_allclose(s333.positions, np.column_stack([q1, q2]), atol=5e-4)
    s777 = official_schedule(777)
    np.testing.assert_allclose(s777.times[:5], [3.8060, 7.1561, 11.1478, 14.0327, 17.9441], atol=5e-5)
    np.testing.assert_allclose(s777.positions[:5, 0], [-2.182, 2.106, -1.450, 0.563, 1.142], atol=5e-4)
    np.testing.assert_allclose(s777.positions[:5, 1], [-1.242, 2.683, 0.905, -0.984, 0.328], atol=5e-4)


def test_head_schedule_draws_604_targets_first() -> None:
    rs = np.random.RandomState(333)
    table = 2 * np.pi * rs.random_sample(604).reshape(151, 4) - np.pi
    times = np.array([(j + 1) * 3.75 for j in range(15)]) + 2.0 * (rs.random_sample(15) - 0.5)
    head = official_schedule(333, version="head")
    np.testing.assert_array_equal(head.times, times)
    np.testing.assert_array_equal(head.positions, table[:15, :2])
    np.testing.assert_array_equal(head.targets[:, 2:], 0.0)  # velocity columns times 0
    np.testing.assert_allclose(head.times[:3], [3.99, 8.26, 11.36], atol=5e-3)  # spec §4.4
    np.testing.assert_array_equal(head.positions, official_schedule(333).positions)  # same targets, other times
    assert not np.allclose(head.times, official_schedule(333).times)


def test_prior_words_advance_the_stream() -> None:
    times, table = _hand_april(333, skipped_doubles=5)  # a double is two 32-bit words
    schedule = official_schedule(333, prior_words=10)
    np.testing.assert_array_equal(schedule.times, times)
    np.testing.assert_array_equal(schedule.targets, table)
    assert schedule.as_dict()["prior_words"] == 10


def test_every_reset_falls_inside_the_run() -> None:
    for seed in range(50):
        times = official_schedule(seed).times
        assert times.size == 15 and times.min() >= 2.75 and times.max() < 57.25
        assert np.all(np.abs(times - DELTA * np.arange(1, 16)) <= 1.0)


def test_seeded_schedule_is_the_april_draw_of_its_own_generator() -> None:
    first = seeded_schedule(7)
    np.random.random_sample(100)  # noqa: NPY002 - the global generator does not matter
    again = seeded_schedule(7)
    np.testing.assert_array_equal(first.times, official_schedule(7).times)
    np.testing.assert_array_equal(first.targets, again.targets)
    assert "ours" in first.label


def test_schedule_validation() -> None:
    with pytest.raises(ConfigError):
        official_schedule(1, version="may")  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        official_schedule(1, prior_words=-1)
    with pytest.raises(ConfigError):
        ResetSchedule(times=np.array([2.0, 1.0]), targets=np.zeros((2, 4)), seed=0)


# -- the supervisor and the PID (spec §2.2-§2.4) -----------------------------------------------------------------


class _Constant(BatchControllerBase):
    """Returns 1 Nm on both joints and counts its calls per rollout."""

    def reset_batch(self, n: int) -> None:
        self.calls = np.zeros(n, dtype=int)

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        self.calls[index] += 1
        return np.ones((len(index), 2))


def _drive(supervisor: ResetSupervisor, n: int, x: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Call the supervisor over the 60 s time grid at fixed states; the torques (N, n, 2) and in-reset flags."""
    times, _ = time_grid(v3_config())
    supervisor.reset_batch(n)
    states = np.zeros((n, 4)) if x is None else x
    u = np.empty((times.size, n, 2))
    inside = np.empty((times.size, n), dtype=bool)
    for k, t in enumerate(times):
        u[k] = supervisor.get_control_output_batch(states, float(t), np.arange(n))
        inside[k] = supervisor.in_reset()
    return u, inside


def _one_reset_at(step: int) -> ResetSchedule:
    times, _ = time_grid(v3_config())
    return ResetSchedule(times=np.array([times[step]]), targets=np.zeros((1, 4)), seed=0)


def test_official_windows_last_100_or_101_steps_as_the_float_timer_says() -> None:
    # spec §2.2 [VERIFIED]: 100 steps for a start at s <= 900, 101 for 901-3925, 100 for 3926-7937, 101 for
    # 7938-15932, 100 from 15933 on
    expected = {900: 100, 901: 101, 3925: 101, 3926: 100, 7937: 100, 7938: 101, 15932: 101, 15933: 100}
    steps = list(expected)
    supervisor = ResetSupervisor(_Constant(), get_system("acrobot"), [_one_reset_at(s) for s in steps], mode="official")
    _, inside = _drive(supervisor, len(steps))
    for col, s in enumerate(steps):
        window = np.flatnonzero(inside[:, col])
        assert window[0] == s and window.size == expected[s], (s, window[0], window.size)
        assert np.all(np.diff(window) == 1)


def test_seeded_windows_are_100_steps_from_ceil() -> None:
    schedule = seeded_schedule(3)
    supervisor = ResetSupervisor(_Constant(), get_system("pendubot"), [schedule], mode="seeded")
    _, inside = _drive(supervisor, 1)
    rising = np.flatnonzero(inside[1:, 0] & ~inside[:-1, 0]) + 1
    np.testing.assert_array_equal(rising, np.ceil(schedule.times / 0.002).astype(int))
    assert inside[:, 0].sum() == 15 * 100


@pytest.mark.parametrize("system,passive", [("acrobot", 0), ("pendubot", 1)])
def test_entry_is_not_called_in_resets_and_its_passive_torque_is_zero(system: str, passive: int) -> None:
    entry = _Constant()
    supervisor = ResetSupervisor(entry, get_system(system), [official_schedule(333)], mode="official")
    u, inside = _drive(supervisor, 1, x=np.array([[0.3, -0.2, 0.0, 0.0]]))
    out = ~inside[:, 0]
    assert entry.calls[0] == out.sum() and inside.sum() in range(1500, 1516)
    np.testing.assert_array_equal(u[out, 0, passive], 0.0)
    np.testing.assert_array_equal(u[out, 0, 1 - passive], 1.0)
    assert np.any(u[inside[:, 0], 0, passive] != 0.0)  # the reset does torque the passive joint


def test_gravity_torque_is_the_models_static_torque() -> None:
    from workbench.models.double_pendulum.pinocchio_model import PinocchioDynamics

    params = v2_parameters("acrobot")
    rng = np.random.default_rng(0)
    q = rng.uniform(-4, 4, (5, 2))
    model = PinocchioDynamics(params)
    np.testing.assert_allclose(gravity_torque(params, q), [model.bias(qi, np.zeros(2)) for qi in q], atol=1e-12)
    # the spec's coefficients (§2.4)
    s1, s12 = np.sin(q[:, 0]), np.sin(q[:, 0] + q[:, 1])
    np.testing.assert_allclose(gravity_torque(params, q)[:, 0], 2.2543928450583 * s1 + 1.5691420879367979 * s12,
                               rtol=1e-13)  # fmt: skip


def test_official_pid_torques_by_hand() -> None:
    """Two resets; the history spans both, D over 0.001 s from the third call on, a kick at the second reset."""
    times, _ = time_grid(v3_config())
    targets = np.array([[0.2, -0.1, 0, 0], [-0.3, 0.25, 0, 0]])
    schedule = ResetSchedule(times=np.array([times[10], times[500]]), targets=targets, seed=0)
    supervisor = ResetSupervisor(_Constant(), get_system("acrobot"), [schedule], mode="official")
    supervisor.reset_batch(1)
    params = v2_parameters("acrobot")
    rng = np.random.default_rng(1)
    history: list[np.ndarray] = []
    checked = 0
    for k in range(620):
        x = np.concatenate([0.01 * rng.standard_normal(2) + 0.001 * k, [0.0, 0.0]])[None, :]
        u = supervisor.get_control_output_batch(x, float(times[k]), np.arange(1))[0]
        if not supervisor.in_reset()[0]:
            continue
        target = targets[0 if k < 500 else 1, :2]
        e = target - x[0, :2]
        history.append(e)
        d = 1.0 * (history[-1] - history[-2]) / 0.001 if len(history) > 2 else np.zeros(2)
        pid = np.clip(10.0 * e + 0.1 * np.sum(history, axis=0) * 0.001 + d, -6.0, 6.0)
        np.testing.assert_allclose(u, pid + gravity_torque(params, x[:, :2])[0], rtol=1e-12, atol=1e-12)
        checked += 1
        if k == 500:  # the derivative kick saturates
            assert np.all(np.abs(pid) == 6.0)
    assert checked == 2 * 100  # both windows start before step 901: 100 steps each (spec §2.2)


def test_clean_pid_torques_by_hand() -> None:
    """Ours: the history cleared at each reset, dt 0.002, wrapped errors, D = -kd dq (no kick). The first
    target, 3.0 rad from q1 = -3.0 rad, is 0.28 rad away the short way round (unwrapped: 6 rad, saturated)."""
    times, _ = time_grid(v3_config())
    targets = np.array([[3.0, -0.1, 0, 0], [-0.3, 0.25, 0, 0]])
    schedule = ResetSchedule(times=np.array([0.0201, 1.0001]), targets=targets, seed=0)
    supervisor = ResetSupervisor(_Constant(), get_system("pendubot"), [schedule], mode="seeded")
    supervisor.reset_batch(1)
    params = v2_parameters("pendubot")
    rng = np.random.default_rng(2)
    sums = {0: np.zeros(2), 1: np.zeros(2)}
    seen = {0: 0, 1: 0}
    first: dict[int, int] = {}
    for k in range(620):
        x = np.concatenate([[-3.0, 0.0] + 0.01 * rng.standard_normal(2), 0.1 * rng.standard_normal(2)])[None, :]
        u = supervisor.get_control_output_batch(x, float(times[k]), np.arange(1))[0]
        if not supervisor.in_reset()[0]:
            continue
        c = 0 if k < 500 else 1
        first.setdefault(c, k)
        e = np.mod(targets[c, :2] - x[0, :2] + np.pi, 2 * np.pi) - np.pi
        sums[c] += e
        seen[c] += 1
        pid = np.clip(10.0 * e + 0.1 * sums[c] * 0.002 - 1.0 * x[0, 2:], -6.0, 6.0)
        np.testing.assert_allclose(u, pid + gravity_torque(params, x[:, :2])[0], rtol=1e-12, atol=1e-12)
    assert seen == {0: 100, 1: 100} and first == {0: 11, 1: 501}  # windows of 100 steps from ceil(tau / dt)


# -- the score (spec §3.1) ------------------------------------------------------------------------------------------

UP = [np.pi, 0.0, 0.0, 0.0]  # height 0.5 m
DOWN = [0.0, 0.0, 0.0, 0.0]  # height -0.5 m


def _traj(t: list[float], states: list[list[float]]) -> Trajectory:
    return Trajectory(t=np.array(t), x=np.array(states), u=np.zeros((len(t), 2)))


def test_uptime_counts_the_interval_before_each_up_sample() -> None:
    t = [0.0, 0.5, 1.0, 1.25, 2.0, 3.0]
    x = [UP, UP, DOWN, UP, UP, DOWN]
    # sample 0 counts T0 - 0 = 0; samples 1, 3, 4 count 0.5, 0.25, 0.75
    assert uptime(np.array(t), np.array(x), 0.2, 0.3) == pytest.approx(1.5, abs=1e-15)
    crit = v3_criteria(_traj(t, x))
    assert crit.uptime == pytest.approx(1.5) and crit.score == pytest.approx(1.5 / 60) and crit.swingups == 1
    assert v3_score(30.0) == 0.5  # normalised by 60, not by the last time


def test_up_is_strict_and_nan_is_down() -> None:
    x = np.array([UP, [np.nan, 0.0, 0.0, 0.0], [np.pi, 0.3, 0.0, 0.0]])
    np.testing.assert_array_equal(is_up(x, 0.2, 0.3), [True, False, True])
    np.testing.assert_array_equal(is_up(x[:1], 0.2, 0.3, height=1.0), [False])  # 0.5 > 0.5 is false
    # threshold 0.45 m: q2 = 0, height 0.5 |cos q1|; just above and below
    q1 = np.arccos(-0.9)
    np.testing.assert_array_equal(is_up(np.array([[q1 + 1e-6, 0, 0, 0], [q1 - 1e-6, 0, 0, 0]]), 0.2, 0.3),
                                  [True, False])  # fmt: skip


def test_reset_windows_are_counted() -> None:
    # a controller that is up all the time gets the whole run, resets included: 30 000 rows, max about 59.998
    times, _ = time_grid(v3_config())
    traj = Trajectory(t=times, x=np.tile(UP, (times.size, 1)), u=np.zeros((times.size, 2)))
    crit = v3_criteria(traj)
    assert times.size == 30_000 and crit.uptime == pytest.approx(59.998, abs=1e-9) and crit.swingups == 0
    assert crit.score == pytest.approx(59.998 / 60, abs=1e-12)


def test_swingups_have_a_dead_time_from_the_last_counted_edge() -> None:
    t = [0.0, 0.5, 0.7, 1.2, 1.4, 1.6, 1.7, 2.8, 2.9, 3.2]
    x = [DOWN, UP, DOWN, UP, DOWN, UP, DOWN, DOWN, UP, UP]
    # edges at 0.5 (counted: > -1 + 1), 1.2 (0.7 after 0.5: not counted), 1.6 (1.1 after 0.5: counted although
    # 0.4 after the uncounted edge), 2.9 (1.3 after 1.6: counted)
    assert number_of_swingups(np.array(t), np.array(x), 0.2, 0.3) == 3
    assert number_of_swingups(np.array(t), np.array(x), 0.2, 0.3, dead_time=0.0) == 4
    # an edge at the second sample of a run counts (last = -1 s)
    assert number_of_swingups(np.array([0.0, 0.002]), np.array([DOWN, UP]), 0.2, 0.3) == 1
    assert number_of_swingups(np.array([0.0, 0.002]), np.array([UP, UP]), 0.2, 0.3) == 0  # no edge at sample 0


# -- the 60 s run (protocol) ------------------------------------------------------------------------------------------


def test_a_60_s_run_in_both_modes() -> None:
    from workbench.controllers.factories import lqr
    from workbench.suites.v3.protocol import run_official, run_seeded

    official = run_official(lqr(get_system("acrobot")), get_system("acrobot"))
    assert len(official.trajectory) == 30_000 and official.trajectory.t[-1] == pytest.approx(59.998)
    assert official.schedule is not None
    np.testing.assert_allclose(official.starts, official.schedule.times, atol=0.002)  # all 15 resets happen
    assert np.all(np.isin(np.round((official.ends - official.starts) / 0.002), [100, 101]))
    assert official.score == official.criteria.uptime / 60
    # the applied torque: passive joint 0 outside the resets, the plant's clip at 6 Nm on both joints
    u, t = official.trajectory.u, official.trajectory.t
    inside = np.zeros(t.size, dtype=bool)
    for a, b in zip(official.starts, official.ends, strict=True):
        inside |= (t >= a - 1e-9) & (t < b - 1e-9)
    np.testing.assert_array_equal(u[~inside, 0], 0.0)
    assert np.abs(u).max() <= 6.0 and np.abs(u[inside, 0]).max() > 0
    seeded = run_seeded(lqr(get_system("acrobot")), get_system("acrobot"), [2, 5])
    alone = run_seeded(lqr(get_system("acrobot")), get_system("acrobot"), [5])
    np.testing.assert_array_equal(seeded.runs[1].trajectory.x, alone.runs[0].trajectory.x)  # batch-independent
    assert seeded.seeds == (2, 5) and np.all(np.round((seeded.runs[0].ends - seeded.runs[0].starts) / 0.002) == 100)
    assert seeded.to_json()["summary"]["seeds"] == 2


# -- the published rows and the board ---------------------------------------------------------------------------------


def test_published_rows_are_the_spec_figures() -> None:
    from workbench.suites.v3.published import published_records, published_rows

    for system, best in (("acrobot", ("AR-EAPO", 0.6580666666669654)), ("pendubot", ("VIMPPI", 0.7987666666670521))):
        rows = published_rows(get_system(system))
        assert len(rows) == 5 and (rows[0]["controller"], rows[0]["score"]) == best
        for r in rows:
            assert r["score"] == pytest.approx(r["uptime"] / 60, rel=1e-12)  # score = uptime / 60 (spec §4.1)
        assert all(r["source"] == "published" for r in published_records(get_system(system)))
    assert published_rows(get_system("acrobot"))[2]["uptime"] == 37.798000000019755


def test_board_ranks_ours_among_the_published_rows() -> None:
    from workbench.suites.v3.published import published_records
    from workbench.suites.v3.suite import SUITE

    ours = {
        "controller": "v3-global",
        "source": "workbench",
        "status": "ok",
        "seeds": [100, 101, 102],
        "official": {"uptime": 42.0, "score": 0.7, "swingups": 16},
        "seeded": {"scores": [0.6, 0.7, 0.8]},
    }
    failed = {"controller": "broken", "source": "workbench", "status": "failed", "seeds": []}
    frame = SUITE.board([ours, failed], published_records(get_system("acrobot")))
    assert list(frame["Controller"][:2]) == ["v3-global", "AR-EAPO (published)"]
    assert list(frame["Rank"][:6]) == [1, 2, 3, 4, 5, 6] and frame["Controller"].iloc[-1] == "broken"
    row = frame.iloc[0]
    assert row["Score v3-seeded (ours)"] == pytest.approx(0.7)
    assert row["Score v3-seeded CI"] == pytest.approx(4.302652729911275 * 0.1 / np.sqrt(3))  # t(0.975, 2) s/sqrt(n)
    assert row["Seeds"] == "100-102" and np.isnan(frame.iloc[1]["Score v3-seeded (ours)"])
    from workbench.suites.v3.suite import v3_markdown

    table = v3_markdown(frame)
    assert "0.700 ± 0.248" in table and "| published |" in table.replace("  ", " ")


# -- our global controller ------------------------------------------------------------------------------------------


def test_global_controller_model_is_the_project_model() -> None:
    from workbench.controllers.v3_global import pendulum_rhs
    from workbench.models.double_pendulum.pinocchio_model import PinocchioDynamics

    params = v2_parameters("pendubot")
    rng = np.random.default_rng(3)
    x, u = rng.normal(size=(6, 4)) * [3, 3, 8, 8], rng.normal(size=(6, 2)) * 4
    model = PinocchioDynamics(params)
    np.testing.assert_allclose(pendulum_rhs(params, x, u), [model.rhs(a, b) for a, b in zip(x, u, strict=True)],
                               rtol=1e-10, atol=1e-10)  # fmt: skip


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_global_controller_contract(system: str) -> None:
    from workbench.controllers.v3_global import GlobalConfig, GlobalController

    controller = GlobalController(system, GlobalConfig(samples=16, horizon=8))
    rng = np.random.default_rng(4)
    x = rng.uniform(-4, 4, (5, 4))
    x[0] = [np.pi, 0.0, 0.0, 0.0]  # held by the LQR
    first = []
    controller.reset_batch(5)
    for k in range(30):
        u = controller.get_control_output_batch(x, k * 0.002, np.arange(5))
        assert u.shape == (5, 2) and np.isfinite(u).all() and np.abs(u).max() <= 6.0
        assert np.all(u[:, 1 - (1 if system == "acrobot" else 0)] == 0.0)  # nothing on the passive joint
        first.append(u)
    controller.reset_batch(5)
    again = [controller.get_control_output_batch(x, k * 0.002, np.arange(5)) for k in range(30)]
    np.testing.assert_array_equal(np.array(first), np.array(again))  # reset, rollout: identical
    controller.reset_batch(5)
    rows = np.array([1, 3])
    part = [controller.get_control_output_batch(x[rows], k * 0.002, rows) for k in range(30)]
    np.testing.assert_array_equal(np.array(part), np.array(first)[:, rows])  # a rollout's noise is its own


# -- the suite ------------------------------------------------------------------------------------------------------


def test_suite_verbs_and_compare_entry(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from workbench.controllers.factories import lqr
    from workbench.models.systems import get_system
    from workbench.suites.base import CompareJob
    from workbench.suites.v3.artefacts import TRAJECTORY_FILE
    from workbench.suites.v3.protocol import run_official
    from workbench.suites.v3.suite import SUITE
    from workbench.trajectory import CSV_COLUMNS

    acrobot = get_system("acrobot")
    with pytest.raises(ConfigError):
        SUITE.robustness(lqr(get_system("acrobot")), acrobot, protocol="v2", seed=0, bound=6.0)
    with pytest.raises(ConfigError):
        SUITE.check_robustness("v3-seeded", perturbations=True, ray=False)
    seeded = SUITE.robustness(lqr(get_system("acrobot")), acrobot, protocol="v3-seeded", seed=3, bound=6.0)
    assert seeded.seeds == (3,) and seeded.summary()["seeds"] == 1
    job = CompareJob(target=acrobot, seeds=(1,), bound=None, robustness=True, base=tmp_path, out=tmp_path,
                     force=False, progress=None, animations=False)  # fmt: skip
    record, fresh = SUITE.entry("lqr", "lqr", 6.0, job, {})
    assert fresh and record["status"] == "ok" and record["seeds"] == [1] and len(record["seeded"]["scores"]) == 1
    folder = tmp_path / "lqr"
    assert (folder / "seeded.json.gz").is_file() and not (folder / "trajectory.csv.gz").exists()
    # the board keeps a thinned run (50 Hz, rounded) and a small plot; the full run is recomputed bit for bit
    assert (folder / TRAJECTORY_FILE).stat().st_size < 60_000 and (folder / "timeseries.png").stat().st_size < 40_000
    short = pd.read_csv(folder / TRAJECTORY_FILE, comment="#")
    assert list(short.columns) == list(CSV_COLUMNS) and len(short) == 3000
    full = run_official(lqr(acrobot), acrobot)
    assert full.criteria.as_dict() == {k: record["official"][k] for k in full.criteria.as_dict()}
    table = np.column_stack([full.trajectory.t, full.trajectory.x, full.trajectory.u])[::10]
    np.testing.assert_allclose(short.to_numpy(), table, rtol=0, atol=5.01e-5)
    rescored = SUITE.score_trajectory(full.trajectory, acrobot, None)
    assert rescored.criteria.uptime == pytest.approx(record["official"]["uptime"], abs=1e-12)
    again, fresh_again = SUITE.entry("lqr", "lqr", 6.0, job, {})
    assert not fresh_again and again["official"] == record["official"]
    frame = SUITE.board([record], SUITE.published(job))
    assert frame.iloc[-1]["Controller"] == "lqr" and len(frame) == 6  # the LQR alone does not swing up


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_global_controller_comes_back_after_every_reset(system: str) -> None:
    """A cheap version (64 samples instead of 512) still recovers from all 15 resets of a v3-seeded run: it
    scores far above the LQR alone (0.002-0.10 on seeds 0-4) and above 0.7 (measured 0.78 / 0.83 at seed 7)."""
    from workbench.controllers.v3_global import GlobalConfig, GlobalController
    from workbench.suites.v3.protocol import run_seeded

    run = run_seeded(GlobalController(system, GlobalConfig(samples=64)), get_system(system), [7]).runs[0]
    assert run.score > 0.7 and run.criteria.swingups >= 15
