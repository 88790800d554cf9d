"""Issue 34: the cart-pole plant calibrated to the EvolSAC paper's limit (``barto1983_seventh``), and the
training pipeline's choice of plant."""

import numpy as np
import pytest

from benchmarks.cartpole_calibration import TARGET, TOLERANCE, divided_plant
from workbench.controllers.cartpole_score_limit import cartpole_score_limit
from workbench.controllers.trajectory import OpenLoop
from workbench.models.cartpole import load_cartpole_parameters
from workbench.training.cartpole_env import CartPoleEnvConfig, CartPoleVecEnv
from workbench.training.cartpole_fitness import protocol_runs, swingup_times

CALIBRATED = "barto1983_seventh"


def test_calibrated_set_is_the_documented_rule_and_leaves_the_default_plant():
    """The shipped set is Barto et al. (1983) with masses and inertia divided by 7 (geometry kept); the default
    plant is still the quarter one."""
    shipped = load_cartpole_parameters(CALIBRATED)
    for name, value in vars(divided_plant(7.0)).items():
        assert getattr(shipped, name) == pytest.approx(value, rel=1e-12), name
    assert shipped.Ic == pytest.approx(shipped.mp * shipped.L**2 / 12, rel=1e-12)
    assert load_cartpole_parameters().mc == 0.25 and load_cartpole_parameters().mp == 0.025


def test_calibrated_plant_limit_is_the_papers_and_is_a_run_of_the_simulator():
    """The limit of the score on the calibrated plant is within one 0.05 s step of the paper's 1.12 s (measured
    1.10 s), and its forces replayed open loop through the common simulator on that plant score it."""
    limit = cartpole_score_limit(load_cartpole_parameters(CALIBRATED))
    assert abs(limit.score - TARGET) <= TOLERANCE + 1e-9
    replayed = swingup_times(protocol_runs(OpenLoop(limit.u, 0.01), 1, CALIBRATED), plant=CALIBRATED)
    assert replayed[0] == pytest.approx(limit.score, abs=1e-9)
    assert np.abs(limit.u).max() <= 2.5 + 1e-6


def test_training_env_runs_on_the_named_plant_with_random_starts():
    """``plant`` selects the training dynamics; ``reset_random`` starts that share of episodes anywhere, the
    others hanging (within the start noise)."""
    env = CartPoleVecEnv(CartPoleEnvConfig(plant=CALIBRATED, reset_random=0.5), 200, seed=3)
    env.reset()
    core = env._core
    assert core.params == load_cartpole_parameters(CALIBRATED)
    far = np.abs(core.x[:, 1]) > 0.1
    assert 0.3 < far.mean() < 0.7
    assert np.abs(core.x[~far, 1]).max() < 0.1
    nominal = CartPoleVecEnv(CartPoleEnvConfig(), 4, seed=3)
    nominal.reset()
    assert nominal._core.params == load_cartpole_parameters() and np.abs(nominal._core.x).max() < 0.1
