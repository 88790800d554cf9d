"""The reset supervisor: a batch controller that runs the reset PID in the reset windows and the entry outside.

Two rule sets (``mode``):

``"official"`` (spec ai-olympics-v3 §2.2-§2.4, as ``GlobalPolicyTestingControllerV2`` ran for the published
    results): a reset starts at the first step whose accumulated time ``t_k >= tau_c``; a timer adds the float
    differences ``t_k - t_{k-1}`` and the reset ends at the first step where it exceeds 0.2 s *before* that step's
    update, so a window is 100 or 101 steps by float accident (§2.2). Inside: `OfficialResetPID` plus the gravity
    hold torque on both joints (the plant then clips both to +-6 Nm). The entry is not called inside a window; it
    resumes after a time gap of about 0.2 s, with no notice of the reset (as the official wrapper).
``"seeded"`` (ours, "v3-seeded", §6): windows on the integer step grid, starting at step ``ceil(tau / dt)`` and
    lasting exactly ``round(0.2 / dt)`` = 100 steps; `CleanResetPID` (history cleared, real dt, no derivative
    kick, wrapped errors) plus the same gravity hold torque.

Decisions on the quirks (§5), in both modes:

* The entry's torque on the passive joint is set to 0 outside the resets (§5.5: the official plant, B = I with
  +-6 Nm on both joints, would let an entry torque its passive joint; every published entry returns 0 there, so
  their figures are unaffected, and ours cannot use it).
* Inside a reset the passive joint does get the PID's torque (up to +-6 Nm; §5.4): the reset is the
  environment's disturbance, and without it the passive link could not be driven to its random target.
* The entry sees the state and the simulator's time; it is not told of resets (as officially). Its own filters
  and compensations are not bypassed (§5.8: the official wrapper calls a controller's raw method; the
  workbench's controllers have no separate raw method).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from workbench.controllers.base import BatchControllerBase, is_batch_controller, is_scalar_controller
from workbench.errors import ConfigError
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import DOUBLE_PENDULUM, System
from workbench.suites.v3.resets import (
    RESET_LENGTH,
    CleanResetPID,
    OfficialResetPID,
    PIDGains,
    ResetSchedule,
    gravity_torque,
)

__all__ = ["Mode", "ResetSupervisor"]

Mode = Literal["official", "seeded"]


class _ScalarRows:
    """One deep copy of a scalar controller per rollout, called row by row (its exceptions propagate)."""

    def __init__(self, controller: Any) -> None:
        self._template = controller
        self._copies: list[Any] = []

    def reset_batch(self, n: int) -> None:
        self._copies = [copy.deepcopy(self._template) for _ in range(n)]
        for c in self._copies:
            c.reset()

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        return np.array([np.asarray(self._copies[i].get_control_output(x[r].copy(), t), dtype=float).reshape(2)
                         for r, i in enumerate(index)]).reshape(len(index), 2)  # fmt: skip


class ResetSupervisor(BatchControllerBase):
    """Wrap an entry with the v3 resets of one schedule per rollout.

    Parameters
    ----------
    controller : object
        The entry: a batch controller, or a scalar one (one deep copy per rollout).
    system : System
        The acrobot or the pendubot (the passive joint whose torque is zeroed outside resets; the gravity
        model).
    schedules : sequence of ResetSchedule
        Rollout ``i`` follows ``schedules[i]`` (one schedule is used for every rollout).
    mode : {"official", "seeded"}
        The rule set (module docstring).
    dt : float
        Simulation step [s] (the seeded windows' grid).
    gains : PIDGains, optional
        Reset PID gains (the leaderboard's 10 / 0.1 / 1, clip 6 Nm).
    reset_length : float
        Reset length [s] (0.2).

    Attributes
    ----------
    starts, ends : ndarray, shape (n, R)
        After a run: the time [s] of each reset's first step and of the first step after it (NaN: not reached).
    """

    def __init__(self, controller: Any, system: System, schedules: Sequence[ResetSchedule], *, mode: Mode,
                 dt: float = 0.002, gains: PIDGains | None = None,
                 reset_length: float = RESET_LENGTH) -> None:  # fmt: skip
        if mode not in ("official", "seeded"):
            raise ConfigError(f"mode must be 'official' or 'seeded', got {mode!r}")
        if not schedules:
            raise ConfigError("the supervisor needs at least one reset schedule")
        if not (math.isfinite(dt) and dt > 0 and math.isfinite(reset_length) and reset_length > 0):
            raise ConfigError(f"dt and reset_length must be > 0, got {dt!r} and {reset_length!r}")
        if is_batch_controller(controller):
            self.controller = controller
        elif is_scalar_controller(controller):
            self.controller = _ScalarRows(controller)
        else:
            raise ConfigError(f"{type(controller).__name__} is not a controller")
        self.system = system.require_model(DOUBLE_PENDULUM).name
        self.passive = 1 - system.actuated[0]
        self.schedules = tuple(schedules)
        self.mode: Mode = mode
        self.dt, self.reset_length = float(dt), float(reset_length)
        self.gains = gains if gains is not None else PIDGains()
        self._plant = v2_parameters(self.system)  # gravity model: the v2 plant (B = I in the hold torque)
        pid = OfficialResetPID if mode == "official" else CleanResetPID
        self.pid: OfficialResetPID = pid(gains=self.gains)
        self.reset_batch(len(self.schedules))

    def reset_batch(self, n: int) -> None:
        schedules = self.schedules if len(self.schedules) != 1 else self.schedules * n
        if len(schedules) != n:
            raise ConfigError(f"{len(self.schedules)} reset schedules for a batch of {n} rollouts")
        r = max(len(s.times) for s in schedules)
        self._times = np.full((n, r + 1), np.inf)
        self._targets = np.zeros((n, r, 2))
        for i, s in enumerate(schedules):
            self._times[i, : len(s.times)] = s.times
            self._targets[i, : len(s.times)] = s.positions
        length = round(self.reset_length / self.dt)
        self._first = np.ceil(self._times[:, :r] / self.dt)  # seeded windows: [first, first + length) steps
        self._last = self._first + length
        self._inside = np.zeros(n, dtype=bool)
        self._count = np.zeros(n, dtype=int)
        self._timer = np.zeros(n)
        self._last_t = np.zeros(n)
        self.starts = np.full((n, r), np.nan)
        self.ends = np.full((n, r), np.nan)
        self.pid.reset_batch(n)
        self.controller.reset_batch(n)

    def _begin(self, rows: np.ndarray, t: float) -> None:
        c = self._count[rows]
        self._inside[rows] = True
        self.pid.start(rows, self._targets[rows, c])
        self.starts[rows, c] = t
        self._count[rows] += 1
        self._timer[rows] = 0.0

    def _finish(self, rows: np.ndarray, t: float) -> None:
        self._inside[rows] = False
        self.ends[rows, self._count[rows] - 1] = t

    def _update_windows(self, t: float, rows: np.ndarray) -> np.ndarray:
        """Enter and leave windows at time ``t``; which of ``rows`` are inside one for this step."""
        if self.mode == "official":
            begin = ~self._inside[rows] & (t >= self._times[rows, self._count[rows]])
            if begin.any():
                self._begin(rows[begin], t)
            end = self._inside[rows] & (self._timer[rows] > self.reset_length)  # strict, before this step's update
            if end.any():
                self._finish(rows[end], t)
        else:
            k = round(t / self.dt)
            c = np.minimum(self._count[rows], self._first.shape[1] - 1)
            begin = ~self._inside[rows] & (self._first[rows, c] == k) & (self._count[rows] < self._first.shape[1])
            if begin.any():
                self._begin(rows[begin], t)
            last = self._last[rows, np.maximum(self._count[rows] - 1, 0)]
            end = self._inside[rows] & (k >= last)
            if end.any():
                self._finish(rows[end], t)
        return self._inside[rows]

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        rows = np.asarray(index)
        inside = self._update_windows(t, rows)
        u = np.empty((rows.size, 2))
        if inside.any():
            xr, r = x[inside], rows[inside]
            u[inside] = self.pid.output(xr, r) + gravity_torque(self._plant, xr[:, :2])
            self._timer[r] += t - self._last_t[r]
        outside = ~inside
        if outside.any():
            u[outside] = self.controller.get_control_output_batch(x[outside], t, rows[outside])
            u[outside, self.passive] = 0.0
        self._last_t[rows] = t
        return u

    def in_reset(self) -> np.ndarray:
        """Per rollout, whether its last step was in a reset window, shape (n,) (read-only copy)."""
        return self._inside.copy()
