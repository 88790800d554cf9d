"""Model-based baselines: LQR closed form, TVLQR vs DARE, iLQR on an LQ problem, trajectory optimisation,
closed-loop success, typed solver errors."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from workbench.controllers.baselines import ModelSpread, ilqr_mpc, ilqr_riccati, shipped_reference, tvlqr
from workbench.controllers.ilqr import ILQRProblem, ilqr, pendulum_dynamics
from workbench.controllers.lqr import LQRController, linearise, lqr_gain
from workbench.controllers.trajopt import SwingUpConfig, optimise_swingup
from workbench.controllers.tvlqr import multi_model_riccati_gains, riccati_gains
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.errors import ConfigError, SolverError
from workbench.models.systems import get_system
from workbench.suites.v2.performance import run_performance

UP = np.array([np.pi, 0.0, 0.0, 0.0])


def test_lqr_scalar_closed_form():
    a, b, q, r = 1.5, 0.7, 2.0, 0.3
    K, S = lqr_gain(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]]))
    s = r * (a + np.sqrt(a**2 + b**2 * q / r)) / b**2
    np.testing.assert_allclose(S, [[s]], rtol=1e-12)
    np.testing.assert_allclose(K, [[b * s / r]], rtol=1e-12)


def test_lqr_gains_match_the_published_baselines():
    pendubot = LQRController(v2_parameters("pendubot"))
    np.testing.assert_allclose(pendubot.K[0], [-74.06251871958, -71.58880260094, -17.23951692508, -12.79275653844],
                               rtol=1e-9)  # fmt: skip
    np.testing.assert_array_equal(pendubot.K[1], 0.0)
    acrobot = LQRController(v2_parameters("acrobot"))
    S_published = [1298.4814150647, 558.3523631356, 272.9031642444, 131.2544935430]
    np.testing.assert_allclose(acrobot.S[0], S_published, rtol=1e-9)
    np.testing.assert_allclose(acrobot.S[3, 3], 13.2788828749, rtol=1e-9)
    # The spec lists the acrobot row as [-332.6..., ...]. S matches to 1e-9 and K = R^-1 B^T S, so only the
    # sign of the B column could differ, and the pendubot (same formulas) matches with its sign: the spec's
    # acrobot sign is taken as a transcription slip. The magnitudes are checked, and the sign by closed loop.
    np.testing.assert_allclose(np.abs(acrobot.K[1]), [332.63678857504, 138.87144445155, 70.46574464287,
                                                      32.08092295012], rtol=1e-9)  # fmt: skip
    from workbench.simulator import Scenario, SimulationConfig, simulate

    start = (np.pi + 0.05, -0.05, 0.0, 0.0)
    r = simulate(acrobot, Scenario(plant=v2_parameters("acrobot")), config=SimulationConfig(t_final=10.0, x0=start))
    np.testing.assert_allclose(r.x_final[0], UP, atol=1e-4)


def test_tvlqr_at_the_upright_converges_to_the_dare_gain():
    params = v2_parameters("pendubot")
    dyn = pendulum_dynamics("pendubot", params, 0.002)
    N = 3000
    A, B = dyn.jacobians(np.tile(UP, (N, 1)), np.zeros((N, 1)))
    Q, R = np.diag([1.0, 1.0, 0.1, 0.1]), np.array([[0.5]])
    K, P = riccati_gains(A, B, Q, R, np.eye(4))
    P_dare = scipy.linalg.solve_discrete_are(A[0], B[0], Q, R)
    K_dare = np.linalg.solve(R + B[0].T @ P_dare @ B[0], B[0].T @ P_dare @ A[0])
    np.testing.assert_allclose(K[0], K_dare, rtol=1e-6)
    np.testing.assert_allclose(P[0], P_dare, rtol=1e-6)
    # and the continuous CARE gain in the limit of a small step
    Ac, Bc = linearise(params, UP)
    Kc, _ = lqr_gain(Ac, Bc[:, :1], Q / 0.002, R / 0.002)
    np.testing.assert_allclose(K[0], Kc, rtol=5e-2)  # O(dt) apart: the closed loop is fast at these weights


def _weighted_cost(A, B, w, Q, R, Qf, K):
    """sum_i w_i trace(P_i,0) of the gains K on every model (the recursion at fixed gains)."""
    P = np.repeat(Qf[None], len(w), axis=0)
    for k in range(K.shape[0] - 1, -1, -1):
        closed = A[:, k] - B[:, k] @ K[k]
        P = Q + K[k].T @ R @ K[k] + np.swapaxes(closed, 1, 2) @ P @ closed
    return float(np.einsum("i,ijj->", w, P))


def test_multi_model_riccati_is_riccati_for_one_model_and_optimal_for_several():
    rng = np.random.default_rng(3)
    N, Q, R, Qf = 40, np.diag([10.0, 10.0, 1.0, 1.0]), np.array([[0.1]]), 5.0 * np.eye(4)
    A = np.eye(4) + 0.05 * rng.standard_normal((3, N, 4, 4))
    B = 0.1 * rng.standard_normal((3, N, 4, 1))
    K1, P1 = riccati_gains(A[0], B[0], Q, R, Qf)
    K, P = multi_model_riccati_gains(A[:1], B[:1], np.ones(1), Q, R, Qf)
    np.testing.assert_allclose(K, K1, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(P[0], P1, rtol=1e-12, atol=1e-12)
    K, _ = multi_model_riccati_gains(A[[0, 0]], B[[0, 0]], np.array([0.3, 0.7]), Q, R, Qf)  # the same model twice
    np.testing.assert_allclose(K, K1, rtol=1e-12, atol=1e-12)
    # several models: the shared first gain minimises the weighted cost given the later ones, and the gains
    # beat the first model's own gains on that cost
    w = np.array([0.5, 0.25, 0.25])
    K, P = multi_model_riccati_gains(A, B, w, Q, R, Qf)
    best = _weighted_cost(A, B, w, Q, R, Qf, K)
    assert best == pytest.approx(float(np.einsum("i,ijj->", w, P[:, 0])), rel=1e-12)
    for _ in range(5):
        moved = K.copy()
        moved[0] += 1e-3 * rng.standard_normal(K[0].shape)
        assert _weighted_cost(A, B, w, Q, R, Qf, moved) > best
    assert _weighted_cost(A, B, w, Q, R, Qf, K1) > best
    with pytest.raises(ConfigError, match="summing to 1"):
        multi_model_riccati_gains(A, B, np.array([0.5, 0.5, 0.5]), Q, R, Qf)


def test_model_spread_spans_its_fraction_of_the_grid_ranges():
    nominal = v2_parameters("acrobot")
    models, weights = ModelSpread(fraction=0.5, parameters=("m1r1", "Ir", "b2"), nominal_weight=0.4).models(nominal)
    assert models[0] == nominal and len(models) == 6  # nominal, m1r1 +-, Ir +, b2 +-
    np.testing.assert_allclose(weights, [0.4, 0.12, 0.12, 0.12, 0.12, 0.12], rtol=1e-12)
    m1r1 = [m.m1 * m.r1 / (nominal.m1 * nominal.r1) for m in models[1:3]]
    np.testing.assert_allclose(m1r1, [0.875, 1.125], rtol=1e-12)  # half of +-25 %, m1 and I1 kept
    assert all(m.m1 == nominal.m1 and m.I1 == nominal.I1 for m in models)
    assert models[3].Ir == pytest.approx(5e-5) and [m.b2 for m in models[4:]] == pytest.approx([-0.05, 0.05])
    for bad in ({"fraction": 0.0}, {"parameters": ("l1",)}, {"nominal_weight": 1.0}):
        with pytest.raises(ConfigError):
            ModelSpread(**bad)


def _lq_problem(N: int = 200):
    """A double integrator with its DARE terminal cost: iLQR's first step is already the optimum."""
    dt = 0.05
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt**2], [dt]])
    Q, R = np.diag([1.0, 0.1]), np.array([[0.01]])
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    problem = ILQRProblem(x_ref=np.zeros((N, 2)), u_ref=np.zeros((N, 1)), x_goal=np.zeros(2), Q=Q, R=R, Qf=P)
    step = lambda x, u: A @ x + B @ u  # noqa: E731
    jac = lambda X, U: (np.tile(A, (len(X), 1, 1)), np.tile(B, (len(X), 1, 1)))  # noqa: E731
    K_dare = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return problem, step, jac, P, K_dare


def _rounded(problem, sign, relative=0.0):
    if sign is None:
        return problem
    fields = {f.name: getattr(problem, f.name) for f in dataclasses.fields(ILQRProblem)}
    return _RoundedProblem(**fields, sign=sign, relative=relative)


def _optimal_inputs(step, K_dare, x0, N):
    """The LQ optimum: the DARE feedback rolled out (the terminal cost is the DARE cost-to-go)."""
    x, u = x0.copy(), np.empty((N, 1))
    for k in range(N):
        u[k] = -K_dare @ x
        x = step(x, u[k])
    return u


@dataclasses.dataclass(frozen=True, kw_only=True)
class _RoundedProblem(ILQRProblem):
    """The same cost, moved by ``sign`` ulp more at every evaluation: each later rollout looks 1 ulp worse
    (``sign=+1``) or better (``-1``) than the one before, as another CPU's rounding may make it. With
    ``relative``, by that fraction of the cost per evaluation instead: more than any rounding (a rollout at the
    optimum differs by up to ~7 ulp between BLAS kernels), far less than the solver's tolerance."""

    sign: float
    relative: float = 0.0
    calls: list = dataclasses.field(default_factory=list)

    def cost(self, x, u):
        c = super().cost(x, u)
        self.calls.append(None)
        if self.relative:
            return c * (1.0 + self.sign * self.relative * len(self.calls))
        for _ in range(len(self.calls)):
            c = np.nextafter(c, self.sign * np.inf)
        return c


@pytest.mark.parametrize("sign", [None, 1.0, -1.0])
def test_ilqr_solves_a_linear_quadratic_problem_in_one_iteration(sign):
    problem, step, jac, P, K_dare = _lq_problem()
    problem = _rounded(problem, sign)
    x0 = np.array([1.0, -0.5])
    result = ilqr(step, jac, problem, x0, np.zeros((problem.x_ref.shape[0], 1)), mu_init=0.0, max_iter=5)
    # the first step is the optimum; the second backward pass predicts no decrease, whatever the rounding
    assert result.converged and result.iterations == 2 and result.reason == "expected decrease"
    assert len(result.history) == 2
    np.testing.assert_allclose(result.history[1], 0.5 * x0 @ P @ x0, rtol=1e-9)
    np.testing.assert_allclose(result.K[0], -K_dare, rtol=1e-9)


@pytest.mark.parametrize("sign", [None, 1.0, -1.0])
@pytest.mark.parametrize("mu_init", [0.0, 1e-6])
def test_ilqr_started_at_its_optimum_converges_at_the_first_iteration(sign, mu_init):
    problem, step, jac, P, K_dare = _lq_problem()
    problem = _rounded(problem, sign)
    x0 = np.array([1.0, -0.5])
    u = _optimal_inputs(step, K_dare, x0, problem.x_ref.shape[0])
    result = ilqr(step, jac, problem, x0, u, mu_init=mu_init, max_iter=5)
    assert result.converged and result.iterations == 1 and result.reason == "expected decrease"
    np.testing.assert_allclose(result.cost, 0.5 * x0 @ P @ x0, rtol=1e-9)
    np.testing.assert_allclose(result.u, u, atol=1e-12)


def test_ilqr_rejected_step_of_rounding_size_is_convergence_and_max_iter_is_not():
    problem, step, jac, P, K_dare = _lq_problem()
    x0 = np.array([1.0, -0.5])
    # at the optimum with a regularisation above mu_min, every rollout 1e-12 worse than the last (more than the
    # rounding of any CPU, so the step is rejected everywhere): a rejected step whose predicted decrease is
    # rounding is convergence
    u = _optimal_inputs(step, K_dare, x0, 200)
    result = ilqr(step, jac, _rounded(problem, 1.0, relative=1e-12), x0, u, mu_init=1e-3, max_iter=5)
    assert result.converged and result.reason == "rejected step" and result.iterations == 1
    # a run cut short says so
    nonlinear = lambda x, u: np.array([x[0] + 0.05 * x[1], x[1] + 0.05 * (np.sin(x[0]) + u[0])])  # noqa: E731
    jac_nl = lambda X, U: (  # noqa: E731
        np.array([[[1.0, 0.05], [0.05 * np.cos(xi[0]), 1.0]] for xi in X]),
        np.tile([[0.0], [0.05]], (len(X), 1, 1)),
    )
    cut = ilqr(nonlinear, jac_nl, problem, np.array([2.0, 0.0]), np.zeros((200, 1)), max_iter=1)
    assert not cut.converged and cut.reason == "max_iter" and cut.iterations == 1


def test_ilqr_regularisation_grows_from_zero_until_it_gives_up():
    problem, step, jac, P, _ = _lq_problem(N=5)
    # every rollout is NaN after the first: no step can be accepted, so mu must grow from 0 to mu_max
    calls = []

    def poisoned(x, u):
        calls.append(None)
        return step(x, u) if len(calls) <= 5 else step(x, u) * np.nan

    with pytest.raises(SolverError, match="no descent step"):
        ilqr(poisoned, jac, problem, np.array([1.0, -0.5]), np.zeros((5, 1)), mu_init=0.0, mu_max=1e-3)


def test_trajectory_optimisation_satisfies_dynamics_and_torque_limit():
    config = SwingUpConfig(system="pendubot", horizon=1.5, intervals=120, torque_limit=4.0)
    ref = optimise_swingup(config, sample_dt=0.001)
    assert np.abs(ref.u).max() <= 4.0 + 1e-9 and (ref.u[:, 1] == 0).all()
    np.testing.assert_allclose(ref.x[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(ref.x[-1], UP, atol=1e-6)
    # integrate 0.1 s windows with the sampled torque (midpoint of each 1 ms sample): they stay on the path
    dyn = pendulum_dynamics("pendubot", v2_parameters("pendubot"), 0.001)
    for start in (0, 500, 1000, 1400):
        x = ref.x[start].copy()
        for k in range(start, start + 100):
            x = dyn.step(x, 0.5 * (ref.u[k, :1] + ref.u[k + 1, :1]))
        np.testing.assert_allclose(x, ref.x[start + 100], atol=2e-3)


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_shipped_reference_satisfies_the_2ms_dynamics(system):
    ref = shipped_reference(system)
    dyn = pendulum_dynamics(system, v2_parameters(system), ref.dt)
    j = dyn.joint
    for k in range(0, ref.t.size - 1, 50):
        np.testing.assert_allclose(dyn.step(ref.x[k], ref.u[k, j : j + 1]), ref.x[k + 1], atol=1e-9)
    assert np.abs(ref.u).max() <= 5.5 + 1e-9
    assert ref.dt == pytest.approx(0.002)


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
@pytest.mark.parametrize(
    ("factory", "published"),
    [
        (tvlqr, {"acrobot": 0.504, "pendubot": 0.526}),
        (ilqr_riccati, {"acrobot": 0.396, "pendubot": 0.536}),
        (ilqr_mpc, {"acrobot": 0.345, "pendubot": 0.353}),
    ],
)
def test_closed_loop_success_under_the_performance_protocol(system, factory, published):
    result = run_performance(factory(get_system(system)), get_system(system))
    assert result.criteria.success == 1
    assert result.criteria.score >= published[system]


def test_solver_failures_raise_typed_errors_with_the_status():
    with pytest.raises(SolverError) as info:
        optimise_swingup(SwingUpConfig(system="acrobot", horizon=0.4, intervals=40))
    assert info.value.status != "Solve_Succeeded"  # infeasible; which failure IPOPT reports depends on its BLAS
    problem = ILQRProblem(x_ref=np.zeros((5, 1)), u_ref=np.zeros((5, 1)), x_goal=np.zeros(1), Q=np.eye(1),
                          R=np.eye(1), Qf=np.eye(1))  # fmt: skip
    with pytest.raises(SolverError, match="diverges") as info:
        ilqr(lambda x, u: x * np.inf, lambda X, U: (np.ones((5, 1, 1)), np.ones((5, 1, 1))), problem,
             np.ones(1), np.zeros((5, 1)))  # fmt: skip
    assert info.value.status == "non-finite cost"
