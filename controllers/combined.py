"""One-way switching combination of two controllers (spec 4.1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.controllers.base import BatchController, BatchControllerBase
from workbench.models.errors import ConfigError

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
        return _box_test(self, np.asarray(x, dtype=float))


_WRAP_SHIFT = np.array([0.0, np.pi])  # wrap_top: q1 mod 2pi, (q2 + pi) mod 2pi - pi


def _box_test(box: GoalBox, x: np.ndarray) -> np.ndarray:
    # |wrap_top(x) - goal| - eps <= 0 for every component, written with few array operations because the
    # switching test runs at every step of every rollout (a - b <= 0 iff a <= b in IEEE arithmetic)
    offset = np.array([_WRAP_SHIFT[0] + box.goal[0], _WRAP_SHIFT[1] + box.goal[1], box.goal[2], box.goal[3]])
    y = np.empty_like(x)
    np.mod(x[:, :2] + _WRAP_SHIFT, 2 * np.pi, out=y[:, :2])
    y[:, 2:] = x[:, 2:]
    y -= offset
    np.abs(y, out=y)
    return np.all(y <= np.asarray(box.eps), axis=1)  # type: ignore[no-any-return]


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
        switched = self._switched[index]
        if switched.all():  # the common case after the swing-up: no box test needed
            return self.second.get_control_output_batch(x, t, index)
        newly = ~switched & self.switch.contains(x)
        if newly.any():
            self._switched[index[newly]] = True
            switched = switched | newly
        if not switched.any():
            return self.first.get_control_output_batch(x, t, index)
        if switched.all():
            return self.second.get_control_output_batch(x, t, index)
        u = np.empty((x.shape[0], 2))
        u[~switched] = self.first.get_control_output_batch(x[~switched], t, index[~switched])
        u[switched] = self.second.get_control_output_batch(x[switched], t, index[switched])
        return u
