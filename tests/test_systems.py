"""Issue 20, item 2: the system as an object (workbench.models.systems) -- registry, widths, actuation, nominal
plants."""

import itertools
import math
import subprocess
import sys

import numpy as np
import pytest

from workbench.controllers.base import BatchControllerBase
from workbench.models.cartpole import (
    CARTPOLE_PARAMETER_NAMES,
    CartPoleParameters,
    CartPolePinocchioDynamics,
    load_cartpole_parameters,
)
from workbench.models.double_pendulum.parameters import PARAMETER_NAMES, v2_parameters
from workbench.models.errors import ConfigError, UnknownSystemError
from workbench.models.systems import (
    AI_OLYMPICS_V2,
    CARTPOLE,
    DOUBLE_PENDULUM,
    SYSTEMS,
    UnsupportedProtocolError,
    actuated_joint,
    get_system,
    plant_model_of,
)
from workbench.simulator import Disturbances, Scenario, SimulationConfig, simulate


def test_the_registry_holds_the_three_systems_and_names_unknown_ones():
    assert list(SYSTEMS) == ["acrobot", "pendubot", "cartpole"]
    assert all(get_system(name).name == name for name in SYSTEMS)
    assert get_system(SYSTEMS["acrobot"]) is SYSTEMS["acrobot"]
    with pytest.raises(UnknownSystemError, match="known systems: acrobot, pendubot, cartpole. Did you mean 'cartpole'"):
        get_system("cartpol")


def test_acrobot_and_pendubot_are_the_double_pendulum_with_their_actuated_joint_and_v2_plant():
    for name in ("acrobot", "pendubot"):
        system = get_system(name)
        assert system.model is DOUBLE_PENDULUM and (system.nx, system.nu, system.dt) == (4, 2, 0.002)
        assert system.actuated == (actuated_joint(name),)
        assert system.nominal_parameters() == v2_parameters(name)
        assert system.nominal_parameters(3.0) == v2_parameters(name, 3.0)
    assert DOUBLE_PENDULUM.parameter_names == PARAMETER_NAMES


def test_the_cartpole_is_its_own_model_with_one_force():
    system = get_system("cartpole")
    assert system.model is CARTPOLE and (system.nx, system.nu, system.actuated) == (4, 1, (0,))
    assert CARTPOLE.parameter_names == CARTPOLE_PARAMETER_NAMES
    assert CARTPOLE.parameters_type() is CartPoleParameters
    assert system.nominal_parameters() == load_cartpole_parameters()
    assert system.nominal_parameters(1.0).force_limit == 1.0
    assert CARTPOLE.control_limit(system.nominal_parameters()) == (2.5,)
    assert CARTPOLE.selection(system.nominal_parameters()) == (1.0,)


def _old_selection(tl):
    # the double pendulum's rule as simulator.Scenario.selection had it before the System object
    if tl[0] == 0.0:
        return (0.0, 1.0)
    if tl[1] == 0.0:
        return (1.0, 0.0)
    return (1.0, 1.0)


def test_the_double_pendulum_selection_rule_is_the_old_one_for_every_limit_pattern():
    params = v2_parameters("acrobot")
    for tl in itertools.product((0.0, 3.0, 6.0), repeat=2):
        assert DOUBLE_PENDULUM.selection(params.replace(torque_limit=tl)) == _old_selection(tl)


def test_plant_model_of_reads_the_parameters_type():
    assert plant_model_of(v2_parameters("pendubot")) is DOUBLE_PENDULUM
    assert plant_model_of(load_cartpole_parameters()) is CARTPOLE
    with pytest.raises(ConfigError, match="plant parameters must be one of .* got dict"):
        plant_model_of({"m1": 1.0})


def test_a_protocol_a_system_does_not_define_is_a_typed_error():
    get_system("pendubot").require_protocol(AI_OLYMPICS_V2)
    with pytest.raises(UnsupportedProtocolError, match="'ai-olympics-v2' protocol is not defined for the cartpole"):
        get_system("cartpole").require_protocol(AI_OLYMPICS_V2)
    assert issubclass(UnsupportedProtocolError, ConfigError)


def test_reading_the_registry_imports_neither_casadi_nor_pinocchio():
    code = (
        "import sys, workbench.models.systems as s; s.get_system('cartpole'); "
        "print('casadi' in sys.modules, 'pinocchio' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


# -- the cart-pole through the common simulator -------------------------------------------------------------------
class ConstantForce(BatchControllerBase):
    """The same control for every rollout, shape (nu,)."""

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def get_control_output_batch(self, x, t, index):
        return np.tile(self.u, (len(index), 1))


class SineForce:
    """A scalar controller of the cart: ``u = amplitude sin(omega t)`` [N], shape (1,)."""

    def __init__(self, amplitude=2.0, omega=3.0):
        self.amplitude, self.omega = amplitude, omega

    def reset(self):
        pass

    def get_control_output(self, x, t):
        return np.array([self.amplitude * math.sin(self.omega * t)])


def _rk4_pinocchio(dyn, x0, force, dt, times):
    """RK4 on `workbench.models.cartpole`'s own (Pinocchio) dynamics, the force ``force(t)`` held over each step."""
    xs, x = [], np.asarray(x0, dtype=float)
    for t in times:
        xs.append(x)
        u = force(t)
        k1 = dyn.rhs(x, u)
        k2 = dyn.rhs(x + dt / 2 * k1, u)
        k3 = dyn.rhs(x + dt / 2 * k2, u)
        k4 = dyn.rhs(x + dt * k3, u)
        x = x + dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6
    return np.array(xs), x


def _energy_drift(dt):
    params = get_system("cartpole").nominal_parameters()
    config = SimulationConfig(dt=dt, t_final=4.0, x0=(0.0, 2.5, 0.0, 0.0))
    roll = simulate(ConstantForce((0.0,)), Scenario(plant=params), config=config)
    dyn = CartPolePinocchioDynamics(params)
    energy = np.array([sum(dyn.energy(x)) for x in roll.x[0]])
    return np.max(np.abs(energy - energy[0])), roll


def test_the_cartpole_under_zero_force_conserves_energy_to_the_integrators_order():
    drift, roll = _energy_drift(0.01)
    n = len(roll.t)  # 401: the accumulated float time (spec 2.2)
    assert roll.x.shape == (1, n, 4) and roll.u.shape == (1, n, 1) and roll.failures == (None,)
    scale = 0.025 * 9.8 * 0.5  # mp g lc [J]
    assert drift < 1e-6 * scale
    assert np.ptp(roll.x[0, :, 0]) > 0.05  # the cart moves: the coupling is exercised
    finer, _ = _energy_drift(0.005)
    assert 8.0 < drift / finer < 32.0  # RK4: the error falls as dt^4 (16x per halving)


def test_the_simulated_cartpole_agrees_with_its_own_model():
    params = get_system("cartpole").nominal_parameters()
    dt, x0 = 0.01, (0.1, 0.5, -0.2, 1.0)
    roll = simulate(SineForce(), Scenario(plant=params), config=SimulationConfig(dt=dt, t_final=3.0, x0=x0))
    ref, ref_final = _rk4_pinocchio(
        CartPolePinocchioDynamics(params), x0, lambda t: 2.0 * math.sin(3.0 * t), dt, roll.t
    )
    np.testing.assert_allclose(roll.x[0], ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(roll.x_final[0], ref_final, rtol=0, atol=1e-10)
    np.testing.assert_allclose(roll.u[0, :, 0], 2.0 * np.sin(3.0 * roll.t), rtol=0, atol=1e-12)
    traj = roll[0]
    assert traj.x.shape == (len(roll.t), 4) and traj.u.shape == (len(roll.t), 1)


def test_the_cartpole_force_is_clipped_to_its_bound_and_both_backends_agree():
    params = get_system("cartpole").nominal_parameters()
    config = SimulationConfig(dt=0.01, t_final=1.0)
    c = simulate(ConstantForce((10.0,)), Scenario(plant=params), config=config, backend="c")
    v = simulate(ConstantForce((10.0,)), Scenario(plant=params), config=config, backend="casadi")
    np.testing.assert_array_equal(c.u, np.full((1, len(c.t), 1), 2.5))
    np.testing.assert_allclose(c.x, v.x, rtol=0, atol=1e-12)


def test_cartpole_disturbances_and_initial_states_must_have_its_widths():
    params = get_system("cartpole").nominal_parameters()
    config = SimulationConfig(dt=0.01, t_final=0.1)
    noisy = Scenario(plant=params, disturbances=Disturbances(torque_noise=(0.1,), measurement_noise=(0, 0.01, 0, 0)))
    assert simulate(ConstantForce((0.0,)), noisy, config=config).failures == (None,)
    with pytest.raises(ConfigError, match=r"torque_noise must have 1 entries for the cartpole"):
        simulate(ConstantForce((0.0,)), Scenario(plant=params, disturbances=Disturbances(torque_noise=(0.1, 0.0))))
    with pytest.raises(ConfigError, match=r"x0 must have 4 entries \['s', 'theta', 'ds', 'dtheta'\]"):
        simulate(ConstantForce((0.0,)), Scenario(plant=params), config=SimulationConfig(x0=(0.0, 1.0)))
    with pytest.raises(
        ConfigError, match="a batch simulates one plant model, got scenarios of cartpole, double_pendulum"
    ):
        simulate(ConstantForce((0.0,)), [Scenario(plant=params), Scenario(plant=v2_parameters("acrobot"))])
    wrong = simulate(ConstantForce((0.0, 0.0)), Scenario(plant=params), config=config)  # a torque pair
    assert "returned shape (1, 2), expected (1, 1)" in wrong.failures[0]
    with pytest.raises(ConfigError, match="plant parameters must be one of"):
        Scenario(plant={"mc": 1.0})


# -- the cart-pole through the API, and the double pendulum's protocols asked of it --------------------------------
def test_wb_simulate_runs_the_cartpole_on_its_nominal_plant_over_its_horizon():
    import workbench as wb

    roll = wb.simulate(SineForce(amplitude=4.0), "cartpole")
    assert roll.t[1] == 0.01 and abs(roll.t[-1] - 2.99) < 0.011 and roll.failures == (None,)
    assert roll.u.shape == (1, len(roll.t), 1) and np.max(np.abs(roll.u)) == 2.5  # the nominal 2.5 N bound
    weaker = wb.simulate(SineForce(amplitude=4.0), "cartpole", bound=1.0)
    assert np.max(np.abs(weaker.u)) == 1.0


def test_the_double_pendulum_protocols_asked_of_the_cartpole_are_typed_errors():
    import workbench as wb
    from workbench.errors import UnknownControllerError
    from workbench.models.systems import check_system
    from workbench.suites.v2.combined import combined_runs
    from workbench.suites.v2.grid import run_robustness
    from workbench.suites.v2.performance import run_performance

    # (wb.score and wb.robustness run the cart-pole's own protocols: tests/test_cartpole_protocol.py)
    with pytest.raises(UnsupportedProtocolError, match="'ai-olympics-v2' protocol is not defined for the cartpole; "
                                                       "its protocols: cartpole-swingup"):  # fmt: skip
        run_performance(SineForce(), get_system("cartpole"))
    with pytest.raises(UnsupportedProtocolError, match="'ai-olympics-v2' protocol is not defined for the cartpole"):
        run_robustness(SineForce(), get_system("cartpole"))
    with pytest.raises(UnsupportedProtocolError, match="'workbench-combined-v1' protocol is not defined for the cart"):
        combined_runs(get_system("cartpole"))
    with pytest.raises(UnsupportedProtocolError, match=r"needs a double pendulum \(acrobot, pendubot\), not the cart"):
        check_system("cartpole")
    with pytest.raises(UnknownSystemError, match="known systems: acrobot, pendubot, cartpole"):
        check_system("cartpol")
    with pytest.raises(UnknownControllerError, match="'tvlqr' is defined for acrobot, pendubot, not the cartpole"):
        wb.make("tvlqr", "cartpole")
