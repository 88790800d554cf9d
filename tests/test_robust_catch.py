"""The robust catch (issue 17): an LQR whose lost states go to a long-horizon iLQR-MPC, and its entry."""

from __future__ import annotations

import numpy as np
import pytest

import workbench as wb
from workbench.controllers.base import BatchControllerBase
from workbench.controllers.combined import GoalBox
from workbench.controllers.lqr import LQRController
from workbench.controllers.robust_catch import CatchConfig, DeadlineSwitchingController, robust_catch
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.errors import ConfigError
from workbench.scores import final_state_success
from workbench.simulator import Scenario, SimulationConfig, simulate

#: An arrival of the acrobot's tracked swing-up under 5 % more I1 (the state at its switch to the LQR):
#: 0.05 rad off the top, the second link still turning.
OFF_ARRIVAL = (3.089, -0.012, -0.131, -0.453)


def test_catch_holds_an_arrival_the_lqr_loses() -> None:
    nominal = v2_parameters("acrobot")
    scenario = Scenario(plant=nominal, actuation="selection")
    config = SimulationConfig(t_final=4.0)
    x0 = np.array([OFF_ARRIVAL])
    lost = simulate(LQRController(nominal), scenario, config=config, x0=x0)
    assert not final_state_success(lost.x_final).any()
    catch = robust_catch("acrobot")
    held = simulate(catch, scenario, config=config, x0=x0)
    assert final_state_success(held.x_final).all()
    assert not catch.on_mpc.any()  # handed back to the LQR once near the top


def test_catch_changes_nothing_where_the_lqr_holds() -> None:
    """On the nominal swing-up the MPC never takes over: the torques are those of ``tvlqr-robust-gains``."""
    ours = wb.simulate("tvlqr-robust-catch", "acrobot")
    theirs = wb.simulate("tvlqr-robust-gains", "acrobot")
    np.testing.assert_array_equal(ours.u, theirs.u)


class _Constant(BatchControllerBase):
    def __init__(self, value: float) -> None:
        self.value = value

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        return np.full((x.shape[0], 2), self.value)


def test_deadline_switch_hands_over_at_the_deadline_or_in_the_box() -> None:
    switch = DeadlineSwitchingController(_Constant(1.0), _Constant(2.0), GoalBox(eps=(0.1, 0.1, 0.5, 0.5)), 0.01)
    switch.reset_batch(2)
    hanging, upright = np.zeros(4), np.array([np.pi, 0.0, 0.0, 0.0])
    index = np.arange(2)
    np.testing.assert_array_equal(switch.get_control_output_batch(np.stack([hanging, upright]), 0.0, index)[:, 1],
                                  [1.0, 2.0])  # fmt: skip
    np.testing.assert_array_equal(switch.get_control_output_batch(np.stack([hanging, hanging]), 0.008, index)[:, 1],
                                  [1.0, 2.0])  # fmt: skip
    np.testing.assert_array_equal(switch.get_control_output_batch(np.stack([hanging, hanging]), 0.01, index)[:, 1],
                                  [2.0, 2.0])  # fmt: skip
    switch.reset_batch(2)
    assert not switch.switched.any()


def test_catch_config_needs_a_hysteresis() -> None:
    with pytest.raises(ConfigError, match="leave < enter"):
        CatchConfig(enter=1.0, leave=1.0)


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_robust_catch_entry_swings_up_and_passes_the_contract(system: str) -> None:
    result = wb.score("tvlqr-robust-catch", system)
    assert result.criteria.success == 1
    assert result.score > 0.45
    report = wb.check_controller("tvlqr-robust-catch", system)
    assert report.passed, str(report)
