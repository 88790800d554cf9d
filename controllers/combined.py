"""One-way switching combination of two controllers (spec 4.1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.base import BatchController, BatchControllerBase, wrap_angle_top
from models.errors import ConfigError

__all__ = ["GoalBox", "SwitchingController"]


@dataclass(frozen=True, kw_only=True)
class GoalBox:
    """Switching condition: ``max_k(|wrap_top(x)_k - goal_k| - eps_k) <= 0``.

    Attributes
    ----------
    eps : tuple of 4 float
        Half widths of the box around the goal [rad, rad, rad/s, rad/s].
    goal : tuple of 4 float
    """

    eps: tuple[float, float, float, float]
    goal: tuple[float, float, float, float] = (np.pi, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("eps", "goal"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (4,) or not np.isfinite(arr).all():
                raise ConfigError(f"{name} must be 4 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(v) for v in arr))

    def contains(self, x: np.ndarray) -> np.ndarray:
        """Rows of ``x`` (B, 4) inside the box, shape (B,) bool."""
        d = np.abs(wrap_angle_top(x) - np.asarray(self.goal)) - np.asarray(self.eps)
        return np.max(d, axis=1) <= 0.0


class SwitchingController(BatchControllerBase):
    """Start with ``first``; switch once and for all to ``second`` when ``switch`` contains the measured state.

    The condition is checked before the output, on the measured unwrapped state (wrapped inside the box
    test). ``reset_batch`` returns every rollout to ``first``.
    """

    def __init__(self, first: BatchController, second: BatchController, switch: GoalBox) -> None:
        self.first, self.second, self.switch = first, second, switch
        self._switched = np.zeros(1, dtype=bool)

    def reset_batch(self, n: int) -> None:
        self._switched = np.zeros(n, dtype=bool)
        self.first.reset_batch(n)
        self.second.reset_batch(n)

    @property
    def switched(self) -> np.ndarray:
        """Per rollout, whether the second controller is active (read-only copy)."""
        return self._switched.copy()

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        switched = self._switched[index]
        newly = ~switched & self.switch.contains(x)
        if newly.any():
            self._switched[index[newly]] = True
            switched = switched | newly
        if not switched.any():
            return np.asarray(self.first.get_control_output_batch(x, t, index), dtype=float)
        if switched.all():
            return np.asarray(self.second.get_control_output_batch(x, t, index), dtype=float)
        u = np.empty((x.shape[0], 2))
        u[~switched] = self.first.get_control_output_batch(x[~switched], t, index[~switched])
        u[switched] = self.second.get_control_output_batch(x[switched], t, index[switched])
        return u
