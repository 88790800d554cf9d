"""The v3 score: uptime of the end effector, number of swing-ups, uptime / 60 (spec ai-olympics-v3 §3).

Pure functions of a `workbench.trajectory.Trajectory` (or its arrays), as the official ``get_uptime``,
``get_number_of_swingups`` and ``leaderboard_scores(score_version="v3")`` compute them:

* up at sample ``i`` iff the end effector's height ``-l1 cos q1 - l2 cos(q1 + q2) > 0.9 (l1 + l2)`` (strict;
  a NaN state is not up);
* uptime ``= sum_i dT_i [up_i]`` with ``dT_0 = T_0 - 0`` and ``dT_i = T_i - T_{i-1}``: each up sample counts the
  interval before it, summed in order (as a loop). Reset windows are counted; there is no "stay up" rule;
* a swing-up is a rising edge (up now, not up at the previous sample) more than ``dead_time`` (1 s) after the
  last *counted* one (start value -1 s); an edge inside the dead time is not counted and does not restart it;
* score ``= uptime / 60`` (the fixed run length, not the last sample's time): no success gate, no other criteria.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from workbench.scores import end_effector_height
from workbench.trajectory import Trajectory

__all__ = ["HEIGHT", "V3Criteria", "is_up", "number_of_swingups", "uptime", "v3_criteria", "v3_score"]

#: Threshold of "up" as a fraction of ``l1 + l2``, the swing-up dead time [s] and the score's normalisation [s].
HEIGHT, DEAD_TIME, NORMALISATION = 0.9, 1.0, 60.0


def is_up(x: np.ndarray, l1: float, l2: float, height: float = HEIGHT) -> np.ndarray:
    """Whether each state is up, ``x`` shape (..., 4) [rad, rad, rad/s, rad/s] -> bool (...); NaN is not up."""
    return end_effector_height(np.asarray(x, dtype=float), l1, l2) > height * (l1 + l2)  # type: ignore[no-any-return]


def uptime(t: np.ndarray, x: np.ndarray, l1: float, l2: float, height: float = HEIGHT) -> float:
    """Time with the end effector up [s]: ``t`` shape (N,) [s], ``x`` shape (N, 4); see the module docstring."""
    t = np.asarray(t, dtype=float)
    dt = np.diff(t, prepend=0.0)
    counted = np.where(is_up(x, l1, l2, height), dt, 0.0)
    return float(np.cumsum(counted)[-1]) if counted.size else 0.0  # cumsum: the sequential sum of a loop


def number_of_swingups(t: np.ndarray, x: np.ndarray, l1: float, l2: float, height: float = HEIGHT,
                       dead_time: float = DEAD_TIME) -> int:  # fmt: skip
    """Rising edges of "up" at least ``dead_time`` [s] after the last counted one (module docstring)."""
    up = is_up(x, l1, l2, height)
    last, count = -1.0, 0
    for i in np.flatnonzero(up[1:] & ~up[:-1]) + 1:
        if t[i] - last > dead_time:
            count, last = count + 1, float(t[i])
    return count


def v3_score(up_time: float, normalisation: float = NORMALISATION) -> float:
    """The RealAI v3 score ``uptime / 60`` (weight 1, normalisation the run length)."""
    return up_time / normalisation


@dataclass(frozen=True)
class V3Criteria:
    """The v3 criteria of one run: number of swing-ups, uptime [s] and the score."""

    swingups: int
    uptime: float
    score: float

    def as_dict(self) -> dict[str, float]:
        """By name (``swingups``, ``uptime``, ``score``)."""
        return asdict(self)


def v3_criteria(traj: Trajectory, *, l1: float = 0.2, l2: float = 0.3) -> V3Criteria:
    """The v3 criteria of a trajectory (the v2 plant's link lengths [m] by default)."""
    up_time = uptime(traj.t, traj.x, l1, l2)
    return V3Criteria(swingups=number_of_swingups(traj.t, traj.x, l1, l2), uptime=up_time, score=v3_score(up_time))
