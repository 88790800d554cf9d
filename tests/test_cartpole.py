"""Issue 20, first phase: the cart-pole model (Pinocchio vs closed forms vs the CasADi twin), the swing-up-time
score on hand-made trajectories, the minimum-time solver on known answers, and the time-optimal swing-up."""

import math

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from workbench.controllers.min_time import (
    CartPoleMinTimeConfig,
    MinTimeConfig,
    cartpole_min_time,
    cartpole_rhs,
    sample_solution,
    solve_min_time,
)
from workbench.models.cartpole import (
    CartPoleParameters,
    CartPolePinocchioDynamics,
    build_cartpole_model,
    cartpole_symbolic,
    load_cartpole_parameters,
    tip_position,
)
from workbench.models.errors import ConfigError, DataFormatError, SolverError
from workbench.suites.cartpole.scores import (
    CartPoleSwingupProtocol,
    swingup_time,
    swingup_time_or_horizon,
    tip_distance,
    tip_reward,
)

UPRIGHT = np.array([0.0, np.pi, 0.0, 0.0])


# -- model ---------------------------------------------------------------------------------------------------
def lagrange_closed_form(p, x, u):
    """Lagrange's equations of a cart with a pendulum, typed out here: theta from the downward vertical,
    centre of mass at (s + lc sin theta, -lc cos theta), viscous friction on both joints."""
    s, th, ds, dth = x
    M = np.array([[p.mc + p.mp, p.mp * p.lc * np.cos(th)], [p.mp * p.lc * np.cos(th), p.Ic + p.mp * p.lc**2]])
    h = np.array([-p.mp * p.lc * np.sin(th) * dth**2, p.mp * p.g * p.lc * np.sin(th)])
    friction = np.array([p.bc * ds, p.bp * dth])
    ddq = np.linalg.solve(M, np.array([u, 0.0]) - h - friction)
    kinetic = 0.5 * np.array([ds, dth]) @ M @ np.array([ds, dth])
    potential = -p.mp * p.g * p.lc * np.cos(th)
    return np.array([ds, dth, *ddq]), M, h, kinetic, potential


def florian_closed_form(p, x, u):
    """The classic cart-pole equations (Barto et al. 1983 as corrected by Florian 2007; uniform rod of
    half-length l, no friction), angle phi from the upright, positive towards +s: phi = pi - theta."""
    s, th, ds, dth = x
    phi, dphi, total, l = np.pi - th, -dth, p.mc + p.mp, p.lc
    temp = (u + p.mp * l * dphi**2 * np.sin(phi)) / total
    ddphi = (p.g * np.sin(phi) - np.cos(phi) * temp) / (l * (4.0 / 3.0 - p.mp * np.cos(phi) ** 2 / total))
    dds = temp - p.mp * l * ddphi * np.cos(phi) / total
    return np.array([ds, dth, dds, -ddphi])


def random_params(rng, *, friction=True):
    mp, L = rng.uniform(0.02, 2.0), rng.uniform(0.2, 2.0)
    lc = L * rng.uniform(0.3, 1.0)
    return CartPoleParameters(
        mc=rng.uniform(0.1, 5.0), mp=mp, L=L, lc=lc, Ic=mp * L**2 * rng.uniform(0.0, 0.2),
        bc=rng.uniform(0, 0.5) if friction else 0.0, bp=rng.uniform(0, 0.05) if friction else 0.0,
        g=rng.uniform(5, 12), force_limit=rng.uniform(1, 20),
    )  # fmt: skip


@pytest.mark.parametrize("trial", range(20))
def test_pinocchio_casadi_and_the_closed_form_agree(trial):
    rng = np.random.default_rng(trial)
    p = random_params(rng)
    x, u = rng.uniform([-3, -7, -5, -15], [3, 7, 5, 15]), rng.uniform(-10, 10)
    expected, M, h, kinetic, potential = lagrange_closed_form(p, x, u)
    pin_dyn, sym, pv = CartPolePinocchioDynamics(p), cartpole_symbolic(), p.vector()
    np.testing.assert_allclose(pin_dyn.mass_matrix(x[:2]), M, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pin_dyn.bias(x[:2], x[2:]), h, rtol=0, atol=1e-10)
    np.testing.assert_allclose(pin_dyn.rhs(x, u), expected, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(pin_dyn.energy(x), (kinetic, potential), rtol=1e-12, atol=1e-12)
    # the CasADi twin against Pinocchio
    np.testing.assert_allclose(np.array(sym.mass_matrix(x[:2], pv)), pin_dyn.mass_matrix(x[:2]), rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.array(sym.bias(x[:2], x[2:], pv)).ravel(), pin_dyn.bias(x[:2], x[2:]),
                               rtol=0, atol=1e-10)  # fmt: skip
    np.testing.assert_allclose(np.array(sym.rhs(x, [u], pv)).ravel(), pin_dyn.rhs(x, u), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("trial", range(5))
def test_the_uniform_rod_matches_the_classic_cartpole_equations(trial):
    rng = np.random.default_rng(100 + trial)
    base = load_cartpole_parameters("barto1983")
    x, u = rng.uniform([-2, -7, -3, -10], [2, 7, 3, 10]), rng.uniform(-10, 10)
    np.testing.assert_allclose(CartPolePinocchioDynamics(base).rhs(x, u), florian_closed_form(base, x, u),
                               rtol=1e-10, atol=1e-10)  # fmt: skip


def test_the_shipped_sets_and_their_scaling():
    classic, task = load_cartpole_parameters("barto1983"), load_cartpole_parameters()
    assert (classic.mc, classic.mp, classic.lc, classic.L, classic.force_limit) == (1.0, 0.1, 0.5, 1.0, 10.0)
    assert task.force_limit == 2.5 and task.L == classic.L and task.lc == classic.lc
    np.testing.assert_allclose(classic.Ic, classic.mp * classic.L**2 / 12, rtol=1e-15)
    np.testing.assert_allclose([task.mc, task.mp, task.Ic], [classic.mc / 4, classic.mp / 4, classic.Ic / 4])
    # the motion depends on the force only through u / mass: 2.5 N on the quarter masses is 10 N on Barto's
    rng = np.random.default_rng(7)
    for _ in range(5):
        x, u = rng.uniform(-3, 3, 4), rng.uniform(-1, 1)
        np.testing.assert_allclose(CartPolePinocchioDynamics(task).rhs(x, task.force_limit * u),
                                   CartPolePinocchioDynamics(classic).rhs(x, classic.force_limit * u),
                                   rtol=1e-12, atol=1e-12)  # fmt: skip


def test_pinocchio_model_structure_and_tip():
    p = load_cartpole_parameters()
    model = build_cartpole_model(p)
    assert (model.nq, model.nv) == (2, 2)  # a revolute pole joint, not the (cos, sin) continuous joint
    assert model.joints[1].shortname() == "JointModelPX"
    np.testing.assert_allclose(model.effortLimit, [2.5, 0.0])
    # the pole frame's centre of mass and the tip convention: theta > 0 swings the hanging pole towards +s
    data = model.createData()
    q = np.array([0.3, 0.4])
    pin.centerOfMass(model, data, q)
    com_pole = (data.com[0] * (p.mc + p.mp) - p.mc * np.array([0.3, 0.0, 0.0])) / p.mp
    np.testing.assert_allclose(com_pole[[0, 2]], [0.3 + p.lc * np.sin(0.4), -p.lc * np.cos(0.4)], atol=1e-14)
    np.testing.assert_allclose(tip_position(np.array([0.3, 0.4, 0, 0]), p.L),
                               [0.3 + p.L * np.sin(0.4), -p.L * np.cos(0.4)])  # fmt: skip
    # the score's tip is Pinocchio's tip frame (world x, z)
    rng = np.random.default_rng(5)
    for q in rng.uniform(-4, 4, (5, 2)):
        pin.framesForwardKinematics(model, data, q)
        world = data.oMf[model.getFrameId("tip")].translation
        np.testing.assert_allclose(tip_position(np.array([*q, 0, 0]), p.L), world[[0, 2]], atol=1e-14)
    np.testing.assert_allclose(tip_position(UPRIGHT, p.L), [0.0, p.L], atol=1e-15)


def test_jacobians_against_finite_differences():
    p, sym = load_cartpole_parameters(), cartpole_symbolic()
    rng = np.random.default_rng(3)
    x, u, eps = rng.uniform(-2, 2, 4), np.array([0.7]), 1e-6
    A, B = (np.array(v) for v in sym.jacobians(x, u, p.vector()))
    f = lambda xx, uu: np.array(sym.rhs(xx, uu, p.vector())).ravel()  # noqa: E731
    A_fd = np.column_stack([(f(x + eps * e, u) - f(x - eps * e, u)) / (2 * eps) for e in np.eye(4)])
    B_fd = ((f(x, u + eps) - f(x, u - eps)) / (2 * eps))[:, None]
    np.testing.assert_allclose(A, A_fd, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(B, B_fd, rtol=1e-6, atol=1e-7)


def test_parameter_errors(tmp_path):
    with pytest.raises(DataFormatError, match="barto1983"):
        load_cartpole_parameters("barto1938")
    bad = tmp_path / "bad.yml"
    bad.write_text("mc: 1.0\nmp: 0.1\n")
    with pytest.raises(DataFormatError, match="missing keys"):
        load_cartpole_parameters(bad)
    with pytest.raises(ConfigError, match="mp must be > 0"):
        load_cartpole_parameters().replace(mp=0.0)
    with pytest.raises(ConfigError, match="finite"):
        load_cartpole_parameters().replace(g=math.nan)


# -- score ---------------------------------------------------------------------------------------------------
L = 1.0
GRID = CartPoleSwingupProtocol().times()


def trajectory(inside):
    """States on the protocol grid: upright over the origin where ``inside``, hanging elsewhere."""
    x = np.zeros((GRID.size, 4))
    x[np.asarray(inside), 1] = np.pi
    return x


def test_protocol_grid():
    assert GRID.size == 61 and GRID[-1] == pytest.approx(3.0) and GRID[1] == pytest.approx(0.05)


def test_never_up_scores_inf_or_the_horizon():
    x = trajectory(np.zeros(GRID.size, bool))
    assert swingup_time(GRID, x, L) == math.inf
    assert swingup_time_or_horizon(GRID, x, L) == 3.0


def test_up_from_the_start_scores_zero():
    assert swingup_time(GRID, trajectory(np.ones(GRID.size, bool)), L) == 0.0


def test_up_then_falls_is_not_counted():
    inside = np.zeros(GRID.size, bool)
    inside[10:40] = True  # up from 0.5 s to 1.95 s, then down again
    assert swingup_time(GRID, trajectory(inside), L) == math.inf
    inside[50:] = True  # ... and up again from 2.5 s to the end: only the last entry counts
    assert swingup_time(GRID, trajectory(inside), L) == pytest.approx(2.5)


def test_up_at_the_end_only():
    inside = np.zeros(GRID.size, bool)
    inside[-1] = True
    assert swingup_time(GRID, trajectory(inside), L) == pytest.approx(3.0)
    inside[-5:] = True
    assert swingup_time(GRID, trajectory(inside), L) == pytest.approx(2.8)


def test_the_ball_is_strict_and_includes_the_cart_position():
    x = trajectory(np.ones(GRID.size, bool))
    x[:20, 0] = 0.1  # upright, but the cart 0.1 m off: tip distance exactly 0.1, not inside
    assert tip_distance(x[0], L) == pytest.approx(0.1, abs=1e-15)
    assert swingup_time(GRID, x, L) == pytest.approx(1.0)
    x[:20, 0] = 0.0999
    assert swingup_time(GRID, x, L) == 0.0
    # a tilt of the pole: the tip moves by 2 L sin(a / 2)
    tilt = 2 * math.asin(0.05 / L)  # 0.1 m chord
    assert tip_distance(np.array([0, np.pi + 0.99 * tilt, 0, 0]), L) < 0.1 < tip_distance(
        np.array([0, np.pi - 1.01 * tilt, 0, 0]), L)  # fmt: skip
    np.testing.assert_allclose(tip_reward(x, L), -tip_distance(x, L))


def test_score_rejects_bad_input_and_short_runs():
    x = trajectory(np.ones(GRID.size, bool))
    assert swingup_time(GRID[:30], x[:30], L) == math.inf  # ended at 1.45 s: a failed rollout
    with pytest.raises(DataFormatError):
        swingup_time(GRID, x[:-1], L)
    with pytest.raises(DataFormatError):
        swingup_time(GRID[::-1], x, L)
    with pytest.raises(ConfigError):
        CartPoleSwingupProtocol(dt=0.0)


# -- the minimum-time solver on known answers ---------------------------------------------------------------
def double_integrator():
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    return ca.Function("di", [x, u], [ca.vertcat(x[1], u)])


@pytest.mark.parametrize(("distance", "accel"), [(1.5, 2.0), (0.3, 0.5)])
def test_min_time_double_integrator_is_bang_bang(distance, accel):
    sol = solve_min_time(double_integrator(), [0.0, 0.0], [distance, 0.0], u_lower=[-accel], u_upper=[accel],
                         config=MinTimeConfig(intervals=20, time_bounds=(0.05, 20.0)))  # fmt: skip
    np.testing.assert_allclose(sol.T, 2 * math.sqrt(distance / accel), rtol=1e-7)
    np.testing.assert_allclose(sol.u.ravel(), accel * np.repeat([1.0, -1.0], 10), rtol=1e-6)
    assert sol.status == "Solve_Succeeded" and sol.x.shape == (21, 2) and sol.t[-1] == sol.T


def test_min_time_double_integrator_with_a_speed_limit():
    # a trapezoidal profile: accelerate to v_max, cruise, brake: T = d / v + v / a when d > v^2 / a
    d, a, v = 2.0, 1.0, 0.8
    sol = solve_min_time(double_integrator(), [0.0, 0.0], [d, 0.0], u_lower=[-a], u_upper=[a],
                         x_lower=[-np.inf, -v], x_upper=[np.inf, v],
                         config=MinTimeConfig(intervals=200, time_bounds=(0.05, 20.0)))  # fmt: skip
    # the switches fall between grid points: the grid's optimum is at most one interval slower
    assert d / v + v / a - 1e-7 <= sol.T <= (d / v + v / a) * (1 + 1.0 / 200) + 1e-7
    assert np.abs(sol.x[:, 1]).max() <= v + 1e-6


def test_min_time_errors():
    with pytest.raises(ConfigError):
        MinTimeConfig(intervals=1)
    with pytest.raises(ConfigError):
        solve_min_time(double_integrator(), [0.0], [1.0, 0.0], u_lower=[-1], u_upper=[1])
    with pytest.raises(SolverError):  # 1 m in at most 0.5 s needs 16 m/s^2, not 1
        solve_min_time(double_integrator(), [0.0, 0.0], [1.0, 0.0], u_lower=[-1], u_upper=[1],
                       config=MinTimeConfig(intervals=10, time_bounds=(0.05, 0.5), max_iter=200))  # fmt: skip


# -- the time-optimal cart-pole swing-up ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def swingup():
    p = load_cartpole_parameters()
    return p, cartpole_min_time(p, CartPoleMinTimeConfig(solver=MinTimeConfig(intervals=120, time_bounds=(0.2, 10.0)),
                                                         pumps=(2, 3)))  # fmt: skip


def rk4_replay(rhs, x0, u, h, substeps):
    """The piecewise-constant force replayed open loop with RK4 on an independent face (numpy callable)."""
    xs, x, dt = [x0], np.array(x0, float), h / substeps
    for uk in u:
        for _ in range(substeps):
            k1 = rhs(x, uk)
            k2 = rhs(x + dt / 2 * k1, uk)
            k3 = rhs(x + dt / 2 * k2, uk)
            k4 = rhs(x + dt * k3, uk)
            x = x + dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6
        xs.append(x)
    return np.array(xs)


def test_time_optimal_swingup_is_feasible_and_bang_bang(swingup):
    p, sol = swingup
    assert sol.status == "Solve_Succeeded"
    assert 0.5 < sol.T < 3.0  # a 3 s swing-up is physically possible with the task's plant
    assert np.abs(sol.u).max() <= p.force_limit * (1 + 1e-6)
    assert np.mean(np.abs(sol.u) > 0.99 * p.force_limit) > 0.8  # mostly at the bound
    # the controls, replayed on the Pinocchio face, end upright at rest over the origin
    pin_dyn = CartPolePinocchioDynamics(p)
    xs = rk4_replay(lambda x, u: pin_dyn.rhs(x, u[0]), np.zeros(4), sol.u, sol.T / sol.u.shape[0], sol.substeps)
    np.testing.assert_allclose(xs, sol.x, atol=1e-8)
    np.testing.assert_allclose(xs[-1], UPRIGHT, atol=1e-8)


def test_score_of_the_time_optimal_swingup_is_just_below_T_star(swingup):
    p, sol = swingup
    protocol = CartPoleSwingupProtocol()
    x = sample_solution(sol, cartpole_rhs(p), protocol.times())
    np.testing.assert_allclose(x[0], 0.0)
    score = swingup_time(protocol.times(), x, p.L)
    # the score counts from the entry into the 0.1 m ball, on the 0.05 s grid: a little before T*
    assert sol.T - 0.3 < score <= sol.T + protocol.dt
    fine = np.linspace(0.0, 3.0, 3001)
    entry = swingup_time(fine, sample_solution(sol, cartpole_rhs(p), fine), p.L)
    assert entry < sol.T and score - protocol.dt <= entry <= score


# -- TVLQR along the time-optimal swing-up (a fixed-step RK4 on the CasADi twin, in this test only) -----------
def tvlqr_rollout(plant, x_ref, u_ref, K, dt, force_limit, *, feedback=True):
    """``u = clip(u_ref - K (x - x_ref))`` with one RK4 step of ``plant`` per sample; states shape (n + 1, 4)."""
    sym, x, xs = cartpole_symbolic(), np.zeros(4), [np.zeros(4)]
    for k in range(u_ref.size):
        u = u_ref[k] - (K[k] @ (x - x_ref[k]))[0] if feedback else u_ref[k]
        x = np.array(sym.rk4_step(x, [np.clip(u, -force_limit, force_limit)], plant.vector(), dt)).ravel()
        xs.append(x)
    return np.array(xs)


def test_tvlqr_tracks_the_time_optimal_swingup():
    from scipy.linalg import solve_discrete_are

    from workbench.controllers.tvlqr import riccati_gains

    p, sym = load_cartpole_parameters(), cartpole_symbolic()
    # the reference leaves 10 % of the force to the feedback
    solver = MinTimeConfig(intervals=120, time_bounds=(0.2, 10.0))
    ref = cartpole_min_time(p, CartPoleMinTimeConfig(force_limit=0.9 * p.force_limit, pumps=(3,), solver=solver))
    dt, n = 0.01, 300
    t = np.arange(n + 1) * dt
    x_ref = sample_solution(ref, cartpole_rhs(p), t)
    h = ref.T / ref.u.shape[0]
    u_ref = np.array([ref.u[min(int(tk // h), ref.u.shape[0] - 1), 0] if tk < ref.T else 0.0 for tk in t[:-1]])
    jac = [sym.rk4_jacobians(x_ref[k], [u_ref[k]], p.vector(), dt) for k in range(n)]
    A, B = np.array([np.array(a) for a, _ in jac]), np.array([np.array(b) for _, b in jac])
    Q, R = np.diag([10.0, 10.0, 1.0, 1.0]), np.array([[0.1]])
    K, _ = riccati_gains(A, B, Q, R, solve_discrete_are(A[-1], B[-1], Q, R))
    protocol = CartPoleSwingupProtocol()
    every = round(protocol.dt / dt)
    reference_score = swingup_time(t[::every], x_ref[::every], p.L)
    for plant in (p, p.replace(mp=1.1 * p.mp, Ic=1.1 * p.Ic), p.replace(mc=0.9 * p.mc)):
        xs = tvlqr_rollout(plant, x_ref, u_ref, K, dt, p.force_limit)
        score = swingup_time(t[::every], xs[::every], plant.L)
        assert score <= reference_score + protocol.dt, plant
        np.testing.assert_allclose(xs[-1], UPRIGHT, atol=0.01)
        # without the feedback the same force sequence does not stay up
        open_loop = tvlqr_rollout(plant, x_ref, u_ref, K, dt, p.force_limit, feedback=False)
        assert swingup_time(t[::every], open_loop[::every], plant.L) == math.inf
