"""Issue 20, the cart-pole's model-based entries: the time-optimal swing-up tracked by TVLQR and energy shaping + LQR.

Each swings up in the common simulator and stays up to 6 s; the TVLQR's last gain is the discrete LQR of the top
(python-control's ``dlqr``); a batch gives the rows of single calls; the energy law raises the pole's energy
below the upright energy and lowers it above; the shipped minimum-time reference is what its command produces.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

import workbench as wb
from workbench.controllers.base import wrap_angle_errors
from workbench.controllers.cartpole_control import (
    UPRIGHT,
    EnergyLQRConfig,
    MinTimeTVLQRConfig,
    UprightLQRConfig,
    energy_lqr,
    min_time_tvlqr,
    pole_energy,
    tvlqr_reference,
)
from workbench.controllers.cartpole_reference import (
    MinTimeReferenceKey,
    min_time_reference,
    sample_on_grid,
    shipped_references,
)
from workbench.controllers.min_time import CartPoleMinTimeConfig, cartpole_min_time
from workbench.models.cartpole import cartpole_symbolic, load_cartpole_parameters
from workbench.models.errors import ConfigError
from workbench.models.systems import get_system
from workbench.simulator import SimulationConfig
from workbench.suites.cartpole.scores import CartPoleSwingupProtocol, swingup_time, tip_distance

PARAMS = load_cartpole_parameters()
DT = 0.01
#: The score of the full-force time-optimal swing-up on the 0.05 s grid (README, "Cart-pole"): the bound.
BOUND = 1.45


def run(controller, t_final=6.0):
    """The simulator's rollout from hanging, states at ``k dt`` for k = 0 .. t_final / dt (the final one too)."""
    traj = wb.simulate(controller, "cartpole", config=SimulationConfig(dt=DT, t_final=t_final))[0]
    assert traj.failure is None
    return np.vstack([traj.x, traj.x_final[None]]), traj.u


def protocol_score(x):
    """`swingup_time` on the protocol's grid (every 0.05 s up to 3 s) of states sampled every ``DT``."""
    protocol = CartPoleSwingupProtocol()
    every = round(protocol.dt / DT)
    grid = protocol.times()
    return swingup_time(grid, x[: grid.size * every : every], PARAMS.L, protocol=protocol)


@pytest.fixture(scope="module")
def tvlqr():
    return min_time_tvlqr(get_system("cartpole"))


@pytest.fixture(scope="module")
def energy():
    return energy_lqr(get_system("cartpole"))


# -- swinging up in the simulator -------------------------------------------------------------------------------
def test_min_time_tvlqr_reaches_the_bound_and_stays_up_to_6_s(tvlqr):
    x, u = run(tvlqr)
    # measured 1.45 s, the bound itself; one sample of the protocol's grid of slack for another CPU's last bits
    assert protocol_score(x) <= BOUND + 0.05
    assert (tip_distance(x[int(BOUND / DT) + 5 :], PARAMS.L) < 0.1).all()
    np.testing.assert_allclose(x[-1], UPRIGHT, atol=1e-4)
    assert np.abs(u).max() <= PARAMS.force_limit
    # the feedback uses the margin: the force leaves the reference's bound
    assert np.abs(u).max() > MinTimeTVLQRConfig().force_fraction * PARAMS.force_limit + 1e-3


def test_energy_lqr_swings_up_brings_the_cart_back_and_stays_up_to_6_s(energy):
    x, u = run(energy)
    score = protocol_score(x)
    assert BOUND < score < 3.0  # slower than the bound, within the episode
    assert (tip_distance(x[round(score / DT) :], PARAMS.L) < 0.1).all()
    # upright, on either side (theta = +-pi), over the origin
    np.testing.assert_allclose(wrap_angle_errors(x[-1] - UPRIGHT, slice(1, 2)), 0.0, atol=1e-3)
    assert np.abs(u).max() <= PARAMS.force_limit


# -- the gains ----------------------------------------------------------------------------------------------------
def test_the_tvlqr_final_gain_is_dlqr_of_the_top():
    config = MinTimeTVLQRConfig()
    reference = tvlqr_reference(PARAMS, DT, config)
    Ad, Bd = cartpole_symbolic().rk4_jacobians(np.array(UPRIGHT), [0.0], PARAMS.vector(), DT)
    Q, R = config.tracking.matrices()
    K, _, _ = control.dlqr(np.array(Ad), np.array(Bd), Q, R)
    # the stored convention is u = u_ref - K (x_ref - x): the gains of u = u_ref - K (x - x_ref), negated
    np.testing.assert_allclose(-reference.K[-2], K, rtol=1e-8)  # the Riccati recursion's last step
    np.testing.assert_allclose(-reference.K[-1], K, rtol=1e-12)  # the LQR that holds the top
    # along the swing the gains differ from the top's
    assert np.abs(reference.K[0] + K).max() > 0.1 * np.abs(K).max()


def test_the_sampled_reference_keeps_the_impulse_and_ends_upright():
    solution = min_time_reference(PARAMS, 0.98 * PARAMS.force_limit)
    ref = sample_on_grid(solution, PARAMS, DT, hold_steps=3)
    h = solution.T / solution.u.shape[0]
    np.testing.assert_allclose(ref.u.sum() * DT, solution.u.sum() * h, atol=1e-12)
    assert ref.t[-1] >= solution.T + 3 * DT - 1e-12
    np.testing.assert_allclose(ref.x[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.x[-1], UPRIGHT, atol=1e-6)
    assert np.abs(ref.u).max() <= 0.98 * PARAMS.force_limit + 1e-6
    np.testing.assert_allclose(ref.u[-4:], 0.0)


def test_the_shipped_reference_is_what_a_solve_gives():
    bound = MinTimeTVLQRConfig().force_fraction * PARAMS.force_limit
    key = MinTimeReferenceKey.of(PARAMS, bound, CartPoleMinTimeConfig().solver)
    shipped = shipped_references()
    assert key in shipped  # the default entry builds without solving
    assert min_time_reference(PARAMS, bound).extras["source"] == shipped[key].extras["source"]
    fresh = cartpole_min_time(PARAMS, CartPoleMinTimeConfig(force_limit=bound, pumps=(4,)))
    np.testing.assert_allclose(fresh.T, shipped[key].T, rtol=1e-7)
    np.testing.assert_allclose(fresh.x, shipped[key].x, atol=1e-4)


# -- batch form ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["tvlqr", "energy"])
def test_a_batch_gives_the_rows_of_single_calls(which, request):
    controller = request.getfixturevalue(which)
    rng = np.random.default_rng(20)
    x = rng.uniform([-1.0, -4.0, -3.0, -8.0], [1.0, 4.0, 3.0, 8.0], size=(40, 4))
    x[:10] = np.array(UPRIGHT) + 0.05 * rng.standard_normal((10, 4))  # the LQR's region too
    for t in (0.0, 0.37, 1.2, 2.5, 5.0):
        batch = controller.get_control_output_batch(x, t, np.arange(x.shape[0]))
        assert batch.shape == (x.shape[0], 1)
        single = np.array([controller.get_control_output(row, t) for row in x])
        np.testing.assert_array_equal(batch, single)
        assert np.abs(batch).max() <= PARAMS.force_limit


# -- the energy law ---------------------------------------------------------------------------------------------
def test_the_energy_law_raises_the_energy_below_the_top_and_lowers_it_above():
    law = energy_lqr(get_system("cartpole"), EnergyLQRConfig(cart_gain=0.0, cart_damping=0.0, switch_cost=1e-12))
    rng = np.random.default_rng(3)
    x = rng.uniform([-0.5, -4.0, -2.0, -8.0], [0.5, 4.0, 2.0, 8.0], size=(200, 4))
    force = law.get_control_output_batch(x, 0.0, np.arange(x.shape[0]))
    rhs = cartpole_symbolic().rhs
    inertia = PARAMS.Ic + PARAMS.mp * PARAMS.lc**2
    # dE/dt of the plant under the clipped force: dtheta (J ddtheta + mp g lc sin theta)
    ddtheta = np.array([float(rhs(xi, ui, PARAMS.vector())[3]) for xi, ui in zip(x, force, strict=True)])
    rate = x[:, 3] * (inertia * ddtheta + PARAMS.mp * PARAMS.g * PARAMS.lc * np.sin(x[:, 1]))
    shortfall = 2 * PARAMS.mp * PARAMS.g * PARAMS.lc - pole_energy(x, PARAMS)
    pumping = np.abs(x[:, 3] * np.cos(x[:, 1])) > 1e-3
    assert pumping.sum() > 150
    assert (np.sign(rate[pumping]) == np.sign(shortfall[pumping])).all()


def test_the_energy_law_pumps_the_hanging_pole():
    top = 2 * PARAMS.mp * PARAMS.g * PARAMS.lc
    x, _ = run(energy_lqr(get_system("cartpole"), EnergyLQRConfig(switch_cost=1e-12)), t_final=1.5)  # never the LQR
    energy = pole_energy(x, PARAMS)
    assert energy[0] == 0.0 and energy.max() > 0.9 * top
    # the energy term is what pumps: without it the hanging pole at rest stays there
    x, _ = run(energy_lqr(get_system("cartpole"), EnergyLQRConfig(energy_gain=0.0, switch_cost=1e-12)), t_final=1.5)
    assert pole_energy(x, PARAMS).max() == 0.0


# -- configuration ------------------------------------------------------------------------------------------------
def test_configs_are_validated_and_the_factories_want_a_cartpole():
    for bad in (0.0, 1.2, -0.5):
        with pytest.raises(ConfigError, match="force_fraction"):
            MinTimeTVLQRConfig(force_fraction=bad)
    with pytest.raises(ConfigError, match="switch_cost"):
        EnergyLQRConfig(switch_cost=0.0)
    with pytest.raises(ConfigError, match="gains"):
        EnergyLQRConfig(energy_gain=-1.0)
    with pytest.raises(ConfigError, match="R must"):
        UprightLQRConfig(R=0.0)
    with pytest.raises(ConfigError, match="Q must"):
        UprightLQRConfig(Q=(1.0, 1.0, 1.0))
    for factory in (min_time_tvlqr, energy_lqr):
        with pytest.raises(ConfigError, match="defined for the cart-pole, not the acrobot"):
            factory(get_system("acrobot"))
    assert math.isclose(MinTimeTVLQRConfig().force_fraction, 0.98)
