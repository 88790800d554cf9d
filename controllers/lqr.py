"""LQR stabilisation around the upright (spec 4.1)."""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from workbench.controllers.base import BatchControllerBase, rowwise_gain
from workbench.models.double_pendulum.parameters import DoublePendulumParameters
from workbench.models.double_pendulum.symbolic import symbolic_dynamics
from workbench.models.errors import ConfigError, SolverError

__all__ = ["LQRConfig", "LQRController", "actuation_selection", "linearise", "lqr_gain"]

UPRIGHT = (np.pi, 0.0, 0.0, 0.0)


def _vector(value: object, n: int, name: str) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float).ravel()
    if arr.shape != (n,) or not np.isfinite(arr).all():
        raise ConfigError(f"{name} must be {n} finite numbers, got {value!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True, kw_only=True)
class LQRConfig:
    """Weights and safety settings of the LQR stabiliser.

    Attributes
    ----------
    Q : tuple of 4 float
        Diagonal state weights on ``[q1, q2, dq1, dq2]`` errors, >= 0.
    R : tuple of 2 float
        Diagonal torque weights, > 0.
    goal : tuple of 4 float
        Linearisation point and goal [rad, rad, rad/s, rad/s].
    cost_to_go_cut : float
        When ``y^T S y`` exceeds it, output ``failure_value`` instead of ``-K y``.
    failure_value : float
        Torque [Nm] output on both joints beyond the cut (the baselines use 0).
    """

    Q: tuple[float, float, float, float] = (0.97, 0.93, 0.39, 0.26)
    R: tuple[float, float] = (0.11, 0.11)
    goal: tuple[float, float, float, float] = UPRIGHT
    cost_to_go_cut: float = 1000.0
    failure_value: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "Q", _vector(self.Q, 4, "Q"))
        object.__setattr__(self, "R", _vector(self.R, 2, "R"))
        object.__setattr__(self, "goal", _vector(self.goal, 4, "goal"))
        if min(self.Q) < 0 or min(self.R) <= 0:
            raise ConfigError(f"Q must be >= 0 and R > 0, got Q={self.Q}, R={self.R}")


def actuation_selection(torque_limit: tuple[float, float]) -> np.ndarray:
    """Diagonal of the controller model's B matrix from a torque limit (spec 1.4), shape (2,)."""
    if torque_limit[0] == 0.0:
        return np.array([0.0, 1.0])
    if torque_limit[1] == 0.0:
        return np.array([1.0, 0.0])
    return np.array([1.0, 1.0])


def linearise(
    params: DoublePendulumParameters, x: np.ndarray, u: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``A`` (4, 4) and ``B`` (4, 2) at ``(x, u)``; B includes the actuation selection."""
    u = np.zeros(2) if u is None else np.asarray(u, dtype=float)
    A, B = symbolic_dynamics().jacobians(np.asarray(x, float), u, params.vector())
    return np.array(A), np.array(B) * actuation_selection(params.torque_limit)[None, :]


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CARE solution: ``K = R^-1 B^T S`` (2, 4) and ``S`` (4, 4), via python-control."""
    try:
        K, S, _ = control.lqr(A, B, Q, R)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise SolverError("the continuous algebraic Riccati equation has no stabilising solution",
                          status=str(exc)) from exc  # fmt: skip
    return np.asarray(K), np.asarray(S)


class LQRController(BatchControllerBase):
    """``u = -K y`` with ``y`` the wrapped error to the goal, clipped to the model's torque limit.

    Parameters
    ----------
    params : DoublePendulumParameters
        The controller's internal model; its ``torque_limit`` selects the actuated joint and is the clip.
    config : LQRConfig, optional

    Attributes
    ----------
    K : ndarray, shape (2, 4)
    S : ndarray, shape (4, 4)
    """

    def __init__(self, params: DoublePendulumParameters, config: LQRConfig | None = None) -> None:
        self.params = params
        self.config = config if config is not None else LQRConfig()
        A, B = linearise(params, np.array(self.config.goal))
        self.K, self.S = lqr_gain(A, B, np.diag(self.config.Q), np.diag(self.config.R))
        self._goal = np.array(self.config.goal)
        # y = wrap(x - goal) = mod(x - goal + pi, 2 pi) - pi on the angles, in three array operations
        self._shifted_goal = self._goal - np.array([np.pi, np.pi, 0.0, 0.0])
        self._unshift = np.array([np.pi, np.pi, 0.0, 0.0])
        self._minus_K = -self.K
        self._limit = np.array(params.torque_limit)
        self._minus_limit = -self._limit

    def error(self, x: np.ndarray) -> np.ndarray:
        """Error to the goal, shape (B, 4): angles wrapped into [-pi, pi), velocities as they are."""
        y = x - self._shifted_goal
        np.mod(y[:, :2], 2 * np.pi, out=y[:, :2])
        y -= self._unshift
        return y

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        y = self.error(x)
        u = rowwise_gain(self._minus_K, y)
        beyond = np.einsum("bi,ij,bj->b", y, self.S, y) > self.config.cost_to_go_cut
        if beyond.any():
            u[beyond] = self.config.failure_value
        np.maximum(u, self._minus_limit, out=u)
        return np.minimum(u, self._limit, out=u)
