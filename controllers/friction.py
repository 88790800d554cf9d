"""Friction compensation on the actuated joints (the official ``set_friction_compensation`` idea, spec 4.1).

`FrictionCompensated` adds to a controller's torques the friction the compensation's model predicts at the
state the controller was given, ``b dq + cf arctan(100 dq)`` per joint (the plant's friction law, spec 1.3),
on the joints that have a torque limit, then clips to it. Put it behind a `workbench.controllers.estimation`
estimator to evaluate the friction at the estimated velocities.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.controllers.base import BatchControllerBase
from workbench.controllers.estimation import as_batch
from workbench.controllers.lqr import actuation_selection
from workbench.models.double_pendulum.parameters import DoublePendulumParameters
from workbench.models.errors import ConfigError

__all__ = ["FrictionCompensated", "FrictionModel"]

#: Slope of the plant's arctan Coulomb law (spec 1.3).
COULOMB_SLOPE = 100.0


@dataclass(frozen=True, kw_only=True)
class FrictionModel:
    """Joint friction ``b_j dq_j + cf_j arctan(100 dq_j)``.

    Attributes
    ----------
    damping : tuple of 2 float
        Viscous coefficients ``b`` [Nm s/rad].
    coulomb : tuple of 2 float
        Coulomb coefficients ``cf`` [Nm] (the term saturates at ``cf pi / 2``).
    """

    damping: tuple[float, float] = (0.0, 0.0)
    coulomb: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("damping", "coulomb"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (2,) or not np.isfinite(arr).all():
                raise ConfigError(f"{name} must be 2 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, (float(arr[0]), float(arr[1])))

    @classmethod
    def of(cls, params: DoublePendulumParameters) -> FrictionModel:
        """The friction of a parameter set (``b1, b2, cf1, cf2``)."""
        return cls(damping=(params.b1, params.b2), coulomb=(params.cf1, params.cf2))

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """Friction torques (B, 2) [Nm] at joint velocities ``dq`` (B, 2) [rad/s]."""
        dq = np.asarray(dq, dtype=float)
        return np.asarray(self.damping) * dq + np.asarray(self.coulomb) * np.arctan(COULOMB_SLOPE * dq)


class FrictionCompensated(BatchControllerBase):
    """``controller``'s torques plus the friction of ``friction`` at the given velocities, actuated joints only.

    Parameters
    ----------
    controller : batch or scalar controller
    friction : FrictionModel
        The friction to cancel.
    torque_limit : tuple of 2 float
        The controller's clip [Nm]; a joint with limit 0 is passive and gets no compensation.
    """

    def __init__(self, controller: Any, friction: FrictionModel, torque_limit: tuple[float, float]) -> None:
        self.controller = as_batch(controller)
        self.friction = friction
        self._limit = np.asarray(torque_limit, dtype=float)
        self._selection = actuation_selection((float(torque_limit[0]), float(torque_limit[1])))

    def reset_batch(self, n: int) -> None:
        self.controller.reset_batch(n)

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        u = np.asarray(self.controller.get_control_output_batch(x, t, index), dtype=float)
        u = u + self._selection * self.friction.torque(x[:, 2:])
        return np.clip(u, -self._limit, self._limit)
