"""The limit of the v2 performance score: the optimiser on hand-computed cases, the shipped runs replayed."""

import math

import casadi as ca
import numpy as np
import pytest

from workbench.controllers.robust_limit import tvlqr_robust_limit
from workbench.controllers.v2_score_limit import (
    V2_NORMS,
    ScoreProblem,
    V2LimitConfig,
    first_up_sample,
    read_shipped_limit,
    solve_fixed_time,
    upright_target,
)
from workbench.models.errors import ConfigError
from workbench.models.systems import get_system
from workbench.scores import (
    PERFORMANCE_NORMS,
    energy,
    swingup_time,
    torque_cost,
    torque_smoothness,
    velocity_cost,
)
from workbench.suites.v2.performance import run_performance
from workbench.suites.v2.score_limit import limit_reference_row, replay_open_loop, replay_stabilised

#: The best performance known per board when the limit was computed (ours and published, spec 6 / issue 35).
BEST_KNOWN = {"acrobot": 0.659, "pendubot": 0.682}


def double_integrator_problem(up_bound: float, weights=(0.0, 0.0, 1.0, 0.0, 0.0), rows: int = 4) -> ScoreProblem:
    """``q'' = u`` with dt = 1 (RK4 is exact on it), the height being ``q``."""
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    step = ca.Function("step", [x, u], [ca.vertcat(x[0] + x[1] + u / 2, x[1] + u)])
    return ScoreProblem(step=step, nq=1, joint=0, height=lambda q: q, up_bound=up_bound, dt=1.0, rows=rows,
                        control_limit=10.0, weights=weights)  # fmt: skip


def solve_tiny(problem: ScoreProblem, j: int = 1, n: int = 3):
    guess = np.zeros((n + 1, 2))
    guess[:, 0] = np.linspace(0.0, 1.0, n + 1)
    result = solve_fixed_time(problem, j, n, np.array([1.0, 0.0]), guess, np.zeros(n))
    assert not isinstance(result, str), result
    return result


def test_norms_are_the_scorers():
    assert V2_NORMS == tuple(PERFORMANCE_NORMS[k] for k in ("swingup_time", "energy", "torque_cost",
                                                            "torque_smoothness", "velocity_cost"))  # fmt: skip


def test_least_torque_rest_to_rest_move_is_the_least_norm_solution():
    # 0 -> 1 at rest in 3 steps: v3 = u0 + u1 + u2 = 0, q3 = 2.5 u0 + 1.5 u1 + 0.5 u2 = 1; the least-norm solution
    # A'(AA')^-1 b, by hand: u = (0.5, 0, -0.5), sum u^2 = 0.5; q = (0, 0.25, 0.75, 1): the bound 0.2 is inactive
    x, u, score, criteria, _ = solve_tiny(double_integrator_problem(0.2))
    np.testing.assert_allclose(u, [0.5, 0.0, -0.5], atol=1e-7)
    np.testing.assert_allclose(x[:, 0], [0.0, 0.25, 0.75, 1.0], atol=1e-7)
    assert criteria["torque_cost"] == pytest.approx(0.5, abs=1e-7)
    # the three differences (-0.5, -0.5, 0.5) with the tail's 0: population std sqrt(0.25 - 1/36) = sqrt(2)/3
    assert criteria["torque_smoothness"] == pytest.approx(math.sqrt(2) / 3, abs=1e-7)
    assert criteria["velocity_cost"] == pytest.approx(0.5, abs=1e-7)  # v = (0, 0.5, 0.5)
    assert score == pytest.approx(1 - math.tanh(math.pi * 0.5 / 20) / 5, abs=1e-8)  # the time term weighs 0


def test_an_active_height_bound_moves_the_optimum_where_the_kkt_conditions_put_it():
    # q1 = u0 / 2 >= 0.3 binds (the free optimum has u0 = 0.5): u0 = 0.6, then the two equalities give
    # u1 = -0.2, u2 = -0.4 (cost 0.56, the least on the feasible line u0 >= 0.6, convex with its minimum at 0.5)
    _, u, _, criteria, _ = solve_tiny(double_integrator_problem(0.3))
    np.testing.assert_allclose(u, [0.6, -0.2, -0.4], atol=1e-7)
    assert criteria["torque_cost"] == pytest.approx(0.56, abs=1e-7)


def test_the_optimisers_criteria_are_the_scorers_on_its_own_optimum():
    # every term on (the energy through its slacks): the optimum's criteria recomputed by workbench.scores
    rows, n = 12, 8
    problem = double_integrator_problem(0.4, weights=(1.0, 1.0, 1.0, 1.0, 1.0), rows=rows)
    x, u, score, criteria, _ = solve_tiny(problem, j=3, n=n)
    t = np.arange(rows) * 1.0
    xs = np.zeros((rows, 4))
    xs[: n + 1, 0], xs[: n + 1, 2] = x[:, 0], x[:, 1]
    xs[n + 1 :, 0] = 1.0
    us = np.zeros((rows, 2))
    us[:n, 0] = u
    assert criteria["energy"] == pytest.approx(energy(xs, us), abs=1e-7)
    assert criteria["torque_cost"] == pytest.approx(torque_cost(t, us), abs=1e-9)
    assert criteria["torque_smoothness"] == pytest.approx(torque_smoothness(us), abs=1e-9)
    assert criteria["velocity_cost"] == pytest.approx(velocity_cost(t, xs), abs=1e-9)
    assert (xs[3:, 0] >= 0.4 - 1e-9).all()


def test_errors_and_the_upright_target():
    with pytest.raises(ConfigError):
        V2LimitConfig(system="acrobot", margin=0.0)
    with pytest.raises(ConfigError):
        solve_fixed_time(double_integrator_problem(0.2), 3, 2, np.array([1.0, 0.0]), np.zeros((4, 2)), np.zeros(3))
    np.testing.assert_allclose(upright_target(np.array([-3.0, 6.5, 1.0, 2.0])), [-np.pi, 2 * np.pi, 0.0, 0.0])


# -- the shipped limit runs ----------------------------------------------------------------------------------
@pytest.fixture(scope="module", params=["acrobot", "pendubot"])
def shipped(request):
    recorded, meta = read_shipped_limit(request.param)
    return request.param, recorded, meta


def test_shipped_limit_replays_open_loop_to_its_score(shipped):
    system, recorded, meta = shipped
    result = replay_open_loop(get_system(system), recorded.u)
    deviation = np.abs(result.trajectory.x - recorded.x).max(axis=1)
    # the swing-up replays on any arithmetic (the round-off has not grown yet)
    assert deviation[recorded.t <= meta["criteria"]["swingup_time"] + 0.5].max() < 1e-6
    if deviation.max() > 1e-9:  # the 8 s hold at the unstable upright amplifies last-bit differences (e^(9.35 t))
        pytest.skip("floating-point arithmetic other than the recording's: see test_shipped_limit_stabilised")
    assert result.score == pytest.approx(meta["score"], abs=1e-9)
    assert result.criteria.success == 1


def test_shipped_limit_stabilised_replays_to_its_score_on_any_cpu(shipped):
    system, recorded, meta = shipped
    result = replay_stabilised(get_system(system), recorded)
    assert result.score == pytest.approx(meta["score"], abs=1e-8)
    # the scan's first up sample is the scorer's swing-up time
    config = V2LimitConfig(system=system)
    j = first_up_sample(config, recorded.x)
    assert recorded.t[j] == swingup_time(recorded.t, recorded.x, 0.2, 0.3)


def test_shipped_limit_is_above_every_known_performance(shipped):
    system, _, meta = shipped
    assert meta["score"] > BEST_KNOWN[system]
    row = limit_reference_row(get_system(system))
    assert row.score == meta["score"] and row.system == system and "lower estimate" in row.how
    assert np.abs(read_shipped_limit(system)[0].u).max() <= 6.0


# -- the entry tracking the limit run ------------------------------------------------------------------------
def test_tvlqr_robust_limit_performs_within_3_percent_of_the_limit(shipped):
    system, _, meta = shipped
    result = run_performance(tvlqr_robust_limit(get_system(system)), get_system(system))
    assert meta["score"] + 1e-9 >= result.score >= 0.97 * meta["score"]  # the acrobot's is the limit run itself
