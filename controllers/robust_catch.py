"""A robust catch: the LQR at the upright, with a long-horizon iLQR-MPC taking over where the LQR cannot hold.

Under a few per cent of model error the acrobot's tracked swing-up arrives a few hundredths of a radian off the
top with the links still moving. The torque-limited LQR's basin is small (from such a state it saturates and
loses the passive link, on the nominal plant as well), so the catch fails although the swing-up reached the top.
A receding-horizon iLQR over about 1 s (`workbench.controllers.mpc.ILQRMPC` regulating to the upright) plans the
saturated manoeuvre that brings such states back; shorter horizons (0.5-0.8 s) do not (measured on the
acrobot's failing arrival states).

`CatchSupervisor` keeps the LQR where it is safe and hands the rows whose LQR cost-to-go ``y' S y`` exceeds
``enter`` to the MPC, and gives them back below ``leave`` (hysteresis): on an arrival the LQR holds (cost-to-go
near 0 on the nominal plant) nothing changes, and the MPC's cost is only paid where it is needed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from workbench.controllers.base import BatchController, BatchControllerBase
from workbench.controllers.combined import GoalBox, SwitchingController
from workbench.controllers.lqr import LQRController
from workbench.controllers.mpc import ILQRMPC, MPCConfig
from workbench.controllers.trajectory import ReferenceTrajectory
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.errors import ConfigError

__all__ = ["CatchConfig", "CatchSupervisor", "DeadlineSwitchingController", "robust_catch", "upright_reference"]

UPRIGHT = np.array([np.pi, 0.0, 0.0, 0.0])


def upright_reference(dt: float = 0.002) -> ReferenceTrajectory:
    """A reference that is the upright at rest from ``t = 0`` (the MPC regulates to it)."""
    n = 2
    return ReferenceTrajectory(t=np.arange(n) * dt, x=np.tile(UPRIGHT, (n, 1)), u=np.zeros((n, 2)),
                               K=np.zeros((n, 2, 4)), k=np.zeros((n, 2)))  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class CatchConfig:
    """Settings of the catch.

    Attributes
    ----------
    mpc : MPCConfig
        The regulating iLQR-MPC (its horizon about 1 s: 500 steps of 2 ms).
    enter : float
        LQR cost-to-go ``y' S y`` above which a row goes to the MPC.
    leave : float
        Cost-to-go below which a row goes back to the LQR (< ``enter``).
    """

    mpc: MPCConfig = field(default_factory=lambda: MPCConfig(horizon=500, replan_every=20, iterations=1, R=0.1))
    enter: float = 5.0
    leave: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.leave < self.enter:
            raise ConfigError(f"need 0 <= leave < enter, got leave={self.leave!r}, enter={self.enter!r}")


class CatchSupervisor(BatchControllerBase):
    """The LQR, with the rows beyond its cost-to-go threshold handed to an MPC (see the module docstring).

    Parameters
    ----------
    lqr : LQRController
        The stabiliser; its ``S`` measures the cost-to-go.
    mpc : batch controller
        Takes the rows whose cost-to-go exceeds ``config.enter`` until it falls below ``config.leave``.
    config : CatchConfig
    """

    def __init__(self, lqr: LQRController, mpc: BatchControllerBase, config: CatchConfig) -> None:
        self.lqr, self.mpc, self.config = lqr, mpc, config
        self._on_mpc = np.zeros(1, dtype=bool)

    def reset_batch(self, n: int) -> None:
        self._on_mpc = np.zeros(n, dtype=bool)
        self.lqr.reset_batch(n)
        self.mpc.reset_batch(n)

    @property
    def on_mpc(self) -> np.ndarray:
        """Per rollout, whether the MPC is active (read-only copy)."""
        return self._on_mpc.copy()

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        y = self.lqr.error(x)
        cost = np.einsum("bi,ij,bj->b", y, self.lqr.S, y)
        on = self._on_mpc[index]
        on = np.where(on, cost >= self.config.leave, cost > self.config.enter)
        self._on_mpc[index] = on
        if not on.any():
            return self.lqr.get_control_output_batch(x, t, index)
        if on.all():
            return self.mpc.get_control_output_batch(x, t, index)
        u = np.empty((x.shape[0], 2))
        u[~on] = self.lqr.get_control_output_batch(x[~on], t, index[~on])
        u[on] = self.mpc.get_control_output_batch(x[on], t, index[on])
        return u


def robust_catch(system: str, config: CatchConfig | None = None) -> CatchSupervisor:
    """The catch of ``system``'s nominal model: its LQR (spec weights) and an upright-regulating iLQR-MPC."""
    config = config if config is not None else CatchConfig()
    params = v2_parameters(system)  # an unknown system raises there
    return CatchSupervisor(LQRController(params), ILQRMPC(upright_reference(config.mpc.dt), system, config.mpc), config)


class DeadlineSwitchingController(SwitchingController):
    """`SwitchingController` that also switches every rollout still on ``first`` at ``t >= deadline`` [s].

    A tracker past its reference's end holds the last sample, which does not hold the upright; a swing-up that
    did not reach the switch box by then is better handed to the catch, which may still bring it up.
    """

    def __init__(self, first: BatchController, second: BatchController, switch: GoalBox, deadline: float) -> None:
        super().__init__(first, second, switch)
        self.deadline = float(deadline)

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        if t >= self.deadline:
            self._switched[index] = True
        return super().get_control_output_batch(x, t, index)
