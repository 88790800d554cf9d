"""State estimators, friction compensation and the robust entries (issue 17)."""

from __future__ import annotations

import numpy as np
import pytest

import workbench as wb
from workbench.controllers.base import BatchControllerBase
from workbench.controllers.baselines import tvlqr
from workbench.controllers.delay_identification import DelayIdentifyingPredictor
from workbench.controllers.estimation import (
    DelayPredictor,
    EstimatedController,
    KalmanConfig,
    LinearKalmanFilter,
    ModelKalmanFilter,
    PositionDifferenceVelocity,
)
from workbench.controllers.friction import FrictionCompensated, FrictionModel
from workbench.controllers.robust import FrontConfig, robust_front
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.double_pendulum.symbolic import symbolic_dynamics
from workbench.models.systems import get_system
from workbench.simulator import Disturbances, Scenario, SimulationConfig, simulate
from workbench.suites.v2.grid import vary_parameter

ONE = np.array([0])


# -- the estimators on their own ----------------------------------------------------------------------------------
def test_linear_kalman_filter_matches_the_scalar_closed_form() -> None:
    """x+ = a x + w, z = x + v: the gain converges to the closed-form steady state, estimates follow the recursion."""
    a, q, r = 0.9, 0.04, 0.25
    kf = LinearKalmanFilter(A=[[a]], B=[[1.0]], C=[[1.0]], W=[[q]], V=[[r]], x0=[0.0], P0=[[1.0]])
    kf.reset_batch(1)
    rng = np.random.default_rng(3)
    z = rng.normal(size=200)
    u = rng.normal(size=200)
    x_hat, p = 0.0, 1.0
    for k in range(200):
        if k > 0:  # the recursion by hand
            x_hat, p = a * x_hat + u[k - 1], a * a * p + q
        gain = p / (p + r)
        x_hat, p = x_hat + gain * (z[k] - x_hat), (1 - gain) * p
        est = kf.estimate(z[k : k + 1, None], 0.0, ONE)
        kf.record(u[k : k + 1, None], ONE)
        np.testing.assert_allclose(est[0, 0], x_hat, rtol=1e-12, atol=1e-14)
    # steady state of the prior variance: P^2 + P (r (1 - a^2) - q) - q r = 0
    c = r * (1 - a * a) - q
    prior = (-c + np.sqrt(c * c + 4 * q * r)) / 2
    np.testing.assert_allclose(kf.P[0, 0, 0], prior * r / (prior + r), rtol=1e-10)


def test_linear_kalman_filter_rows_are_independent() -> None:
    kf = LinearKalmanFilter(A=np.eye(2), B=np.zeros((2, 1)), C=np.eye(2), W=np.eye(2), V=np.eye(2),
                            x0=np.zeros(2), P0=np.eye(2))  # fmt: skip
    kf.reset_batch(3)
    z = np.arange(6.0).reshape(3, 2)
    together = kf.estimate(z, 0.0, np.arange(3))
    kf.reset_batch(3)
    alone = kf.estimate(z[1:2], 0.0, np.array([1]))
    np.testing.assert_array_equal(alone[0], together[1])


def test_position_difference_velocity_lags_half_a_step() -> None:
    """For a constant acceleration the difference quotient is the velocity of half a step before, exactly."""
    dt, acc, v0 = 0.002, np.array([3.0, -2.0]), np.array([0.5, 1.0])
    est = PositionDifferenceVelocity(dt=dt)
    est.reset_batch(1)
    rng = np.random.default_rng(0)
    for k in range(50):
        t = k * dt
        q = v0 * t + 0.5 * acc * t * t
        noisy_velocity = v0 + acc * t + rng.normal(scale=0.5, size=2)  # ignored: velocities come from positions
        x = est.estimate(np.concatenate([q, noisy_velocity])[None, :], t, ONE)[0]
        np.testing.assert_array_equal(x[:2], q)
        if k == 0:
            np.testing.assert_array_equal(x[2:], noisy_velocity)  # nothing to differentiate yet
        else:
            np.testing.assert_allclose(x[2:], v0 + acc * (t - dt / 2), rtol=0, atol=1e-9)


class _Measured:
    """An estimator that passes the measurement on (to test a predictor alone)."""

    def reset_batch(self, n: int) -> None:
        pass

    def estimate(self, z: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        return np.array(z, dtype=float)

    def record(self, u: np.ndarray, index: np.ndarray) -> None:
        pass


class _Spy(BatchControllerBase):
    """Records what a controller is given and what it returns."""

    def __init__(self, inner: BatchControllerBase) -> None:
        self.inner, self.seen, self.sent = inner, [], []

    def reset_batch(self, n: int) -> None:
        self.inner.reset_batch(n)
        self.seen, self.sent = [], []

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        u = self.inner.get_control_output_batch(x, t, index)
        self.seen.append(x.copy())
        self.sent.append(u.copy())
        return u


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_delay_predictor_recovers_the_current_state_under_a_known_delay(system: str) -> None:
    """On the nominal plant with a 6-step delay, the predictor of 6 steps gives the controller the true state."""
    params = v2_parameters(system)
    spy = _Spy(tvlqr(get_system(system)))
    ctrl = EstimatedController(spy, DelayPredictor(_Measured(), params, 6))
    scenario = Scenario(plant=params, disturbances=Disturbances(delay=0.012))
    rollout = simulate(ctrl, scenario, config=SimulationConfig(t_final=2.5))
    seen = np.concatenate(spy.seen)
    assert rollout.failures[0] is None
    np.testing.assert_allclose(seen, rollout.x[0], rtol=0, atol=1e-8)
    # and without the predictor the controller would have been 12 ms behind
    assert np.abs(rollout.x[0, 6:] - rollout.x[0, :-6]).max() > 1e-2


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
@pytest.mark.parametrize("steps", [0, 7, 20])
def test_delay_identifying_predictor_finds_the_delay_and_the_current_state(system: str, steps: int) -> None:
    """On the nominal plant with a delay it is not told (started from an assumed 2 steps), the predictor names
    the delay within a few steps of the first response and from then on gives the controller the true state."""
    params = v2_parameters(system)
    spy = _Spy(tvlqr(get_system(system)))
    predictor = DelayIdentifyingPredictor(_Measured(), params, 20, initial_steps=2)
    ctrl = EstimatedController(spy, predictor)
    scenario = Scenario(plant=params, disturbances=Disturbances(delay=0.002 * steps))
    rollout = simulate(ctrl, scenario, config=SimulationConfig(t_final=2.5))
    seen = np.concatenate(spy.seen)
    assert rollout.failures[0] is None
    assert predictor.delay[0] == steps
    settled = steps + 10
    np.testing.assert_allclose(seen[settled:], rollout.x[0, settled:], rtol=0, atol=1e-8)


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_the_adaptive_entry_cannot_name_a_delay_beyond_its_40_ms(system: str) -> None:
    """The limit of ``tvlqr-robust-adaptive``: its hypotheses are 0-20 steps (the official grid's 0-40 ms). It
    names 40 ms, but a 60 ms delay (30 steps) is taken for one of at most 20 steps, 20 ms or more short (measured:
    7 steps on the acrobot, 20 on the pendubot); the board's note and the docs state the limit."""
    from workbench.registry import make

    ctrl = make("tvlqr-robust-adaptive", system)
    params = v2_parameters(system)
    found = {}
    for delay in (0.04, 0.06):
        scenario = Scenario(plant=params, actuation="selection", disturbances=Disturbances(delay=delay))
        simulate(ctrl, scenario, config=SimulationConfig(t_final=0.4))  # the delay is identified in the first 0.3 s
        found[delay] = int(ctrl.estimator.delay[0])
    assert found[0.04] == 20
    assert found[0.06] <= 20 < 30


def test_delay_identifying_predictor_with_a_lead_is_the_fixed_predictor_at_no_delay() -> None:
    """With no delay it identifies 0 at once, and a lead of 2 steps makes it the fixed 2-step predictor."""
    system = "acrobot"
    params = v2_parameters(system)
    cfg = SimulationConfig(t_final=2.5)
    fixed = simulate(EstimatedController(tvlqr(get_system(system)), DelayPredictor(_Measured(), params, 2)),
                     Scenario(plant=params), config=cfg)  # fmt: skip
    predictor = DelayIdentifyingPredictor(_Measured(), params, 20, lead=2)
    ident = simulate(EstimatedController(tvlqr(get_system(system)), predictor), Scenario(plant=params), config=cfg)
    assert predictor.delay[0] == 0
    np.testing.assert_allclose(ident.u, fixed.u, rtol=0, atol=1e-9)


def test_delay_identifying_predictor_holds_its_delay_after_identify_for() -> None:
    """The delay is identified during the first identify_for seconds only: 7 steps found by 0.1 s, then held."""
    system = "pendubot"
    params = v2_parameters(system)
    scenario = Scenario(plant=params, disturbances=Disturbances(delay=0.014))
    found = []
    for window in (0.004, 0.1):
        predictor = DelayIdentifyingPredictor(_Measured(), params, 20, identify_for=window)
        simulate(
            EstimatedController(tvlqr(get_system(system)), predictor), scenario, config=SimulationConfig(t_final=1.0)
        )
        found.append(int(predictor.delay[0]))
    assert found == [0, 7]  # by 4 ms (one step scored) nothing has come through the delay yet


def test_delay_identifying_predictor_keeps_its_delay_under_shared_measurement_noise() -> None:
    """Velocity noise with no delay: every hypothesis sees the same noise, so the relative test does not wander
    off to long delays (seeded; the rollouts still swing up)."""
    system = "pendubot"
    params = v2_parameters(system)
    predictor = DelayIdentifyingPredictor(ModelKalmanFilter(params, KalmanConfig()), params, 20, initial_steps=2)
    ctrl = EstimatedController(tvlqr(get_system(system)), predictor)
    noisy = Scenario(plant=params, disturbances=Disturbances(measurement_noise=(0.0, 0.0, 0.3, 0.3)))
    rollout = simulate(ctrl, [noisy] * 4, config=SimulationConfig(t_final=3.0), seed=1)
    assert all(f is None for f in rollout.failures)
    assert np.all(predictor.delay <= 4)


def test_model_kalman_filter_tracks_the_nominal_plant_through_velocity_noise() -> None:
    system = "pendubot"
    params = v2_parameters(system)
    spy = _Spy(tvlqr(get_system(system)))
    ctrl = EstimatedController(spy, ModelKalmanFilter(params, KalmanConfig()))
    noisy = Scenario(plant=params, disturbances=Disturbances(measurement_noise=(0.0, 0.0, 0.3, 0.3)))
    rollout = simulate(ctrl, noisy, config=SimulationConfig(t_final=3.0), seed=1)
    error = np.concatenate(spy.seen) - rollout.x[0]
    assert np.abs(error[:, :2]).max() < 1e-3
    assert np.sqrt(np.mean(error[:, 2:] ** 2)) < 0.3 / 3  # a third of the noise's standard deviation, or better


# -- friction compensation ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_friction_compensation_cancels_the_models_friction_on_the_actuated_joint(system: str) -> None:
    """The compensated torque on a plant with the model's friction gives the frictionless plant's accelerations."""
    nominal = v2_parameters(system)
    j = 1 if system == "acrobot" else 0
    b, cf = [0.0, 0.0], [0.0, 0.0]
    b[j], cf[j] = 0.08, 0.15
    rough = nominal.replace(b1=b[0], b2=b[1], cf1=cf[0], cf2=cf[1])
    compensation = FrictionModel.of(rough)

    class Constant(BatchControllerBase):
        def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
            u = np.zeros((len(x), 2))
            u[:, j] = 0.7
            return u

    ctrl = FrictionCompensated(Constant(), compensation, nominal.torque_limit)
    rng = np.random.default_rng(0)
    x = rng.uniform([-3, -3, -5, -5], [3, 3, 5, 5], size=(20, 4))
    x[:3, 2:] = 0.0  # at rest too, where the arctan law is steepest
    u = ctrl.get_control_output_batch(x, 0.0, np.arange(20))
    rhs = symbolic_dynamics().rhs
    for xi, ui in zip(x, u, strict=True):
        smooth = np.array(rhs(xi, np.array([0.7 * (j == 0), 0.7 * (j == 1)]), nominal.vector())).ravel()
        compensated = np.array(rhs(xi, ui, rough.vector())).ravel()
        np.testing.assert_allclose(compensated, smooth, rtol=1e-12, atol=1e-12)
    assert np.all(u[:, 1 - j] == 0.0)  # nothing on the passive joint


def test_friction_compensation_keeps_the_swing_up_on_a_rough_plant() -> None:
    """Closed loop: TVLQR with compensation on a plant with friction on the actuated joint stays close to TVLQR on
    the frictionless plant (not bit for bit: the plant's friction changes within a step, the compensation not)."""
    system = "pendubot"
    nominal = v2_parameters(system)
    rough = nominal.replace(b1=0.05, cf1=0.1)
    cfg = SimulationConfig(t_final=3.0)
    smooth = simulate(tvlqr(get_system(system)), Scenario(plant=nominal), config=cfg)
    plain = simulate(tvlqr(get_system(system)), Scenario(plant=rough), config=cfg)
    comp = FrictionCompensated(tvlqr(get_system(system)), FrictionModel.of(rough), nominal.torque_limit)
    compensated = simulate(comp, Scenario(plant=rough), config=cfg)
    gap = np.abs(compensated.x[0] - smooth.x[0]).max()
    assert gap < 0.05
    assert gap < 0.1 * np.abs(plain.x[0] - smooth.x[0]).max()


# -- the controller sees only the measurements -------------------------------------------------------------------------
class _Replay:
    """Feeds a recorded measurement sequence to ``inner`` whatever the simulator measures."""

    def __init__(self, inner: BatchControllerBase, measurements: list[np.ndarray]) -> None:
        self.inner, self.measurements, self.k = inner, measurements, 0

    def reset_batch(self, n: int) -> None:
        self.inner.reset_batch(n)
        self.k = 0

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        z = self.measurements[self.k][index]
        self.k += 1
        return self.inner.get_control_output_batch(z, t, index)


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
@pytest.mark.parametrize("identify", [0, 20])
def test_same_measurements_give_the_same_torques_whatever_the_hidden_state(system: str, identify: int) -> None:
    """The estimator knows nothing the measurements do not say: replayed on another plant (other parameters,
    noise, delay, pulses), the same measurements give the same torques bit for bit (with the fixed predictor
    and with the one that identifies the delay)."""
    nominal = v2_parameters(system)
    front = FrontConfig(kalman=KalmanConfig(), delay_steps=3, identify_delay=identify,
                        friction=FrictionModel(damping=(0.01, 0.01)))  # fmt: skip
    cfg = SimulationConfig(t_final=2.0)
    first = _Spy(robust_front(tvlqr(get_system(system)), system, front))
    recorded_plant = Scenario(plant=vary_parameter(nominal, "m2", 0.6), actuation="selection",
                              disturbances=Disturbances(measurement_noise=(0, 0, 0.2, 0.2), delay=0.004))  # fmt: skip
    simulate(first, [recorded_plant, recorded_plant], config=cfg, seed=4)
    other = Scenario(plant=vary_parameter(nominal, "b2", -0.1), actuation="selection",
                     disturbances=Disturbances(torque_noise=(0.3, 0.3), delay=0.03, responsiveness=0.5))  # fmt: skip
    second = _Spy(robust_front(tvlqr(get_system(system)), system, front))
    replay = simulate(_Replay(second, first.seen), [other, Scenario(plant=nominal)], config=cfg, seed=9)
    assert not np.allclose(replay.x[0], replay.x[1])  # the hidden states differ
    np.testing.assert_array_equal(np.stack(second.sent), np.stack(first.sent))


# -- the entries ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
@pytest.mark.parametrize("name", ["tvlqr-robust", "tvlqr-robust-gains", "tvlqr-robust-adaptive", "evolsac-robust-kf"])
def test_robust_entries_swing_up_and_pass_the_contract(name: str, system: str) -> None:
    result = wb.score(name, system)
    assert result.criteria.success == 1
    assert result.score > 0.45
    report = wb.check_controller(name, system)
    assert report.passed, str(report)
