"""Pure score functions of the AI Olympics v2 protocol (spec section 3).

Every function takes arrays or a `Trajectory` and returns numbers; nothing here simulates. The
leaderboard, the CLI and the training code all call these, never a private copy of a formula.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from workbench.trajectory import Trajectory

__all__ = [
    "PERFORMANCE_NORMS",
    "PERFORMANCE_WEIGHTS",
    "SUCCESS_BOX",
    "PerformanceCriteria",
    "RobustnessScores",
    "end_effector_height",
    "energy",
    "final_score",
    "final_state_success",
    "free_cost",
    "performance_criteria",
    "realai_score",
    "robustness_overall",
    "swingup_time",
    "torque_cost",
    "torque_smoothness",
    "velocity_cost",
]

#: Normalisations of the v2 score (spec 3.1).
PERFORMANCE_NORMS: Mapping[str, float] = {
    "swingup_time": 20.0,
    "energy": 60.0,
    "torque_cost": 20.0,
    "torque_smoothness": 0.1,
    "velocity_cost": 400.0,
}
PERFORMANCE_WEIGHTS: Mapping[str, float] = dict.fromkeys(PERFORMANCE_NORMS, 1.0)

#: Success box of the robustness protocol: |q1 mod 2pi - pi|, |wrap(q2)|, |dq1|, |dq2| strictly below.
SUCCESS_BOX = (0.35, 0.35, 1.0, 1.0)


def end_effector_height(x: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Height of the end effector above the shoulder [m], ``x`` shape (..., 4) -> (...)."""
    q1, q2 = x[..., 0], x[..., 1]
    return -l1 * np.cos(q1) - l2 * np.cos(q1 + q2)


def swingup_time(
    t: np.ndarray, x: np.ndarray, l1: float, l2: float, *, height: float = 0.9, t_final: float = 10.0
) -> float:
    """Time after which the end effector stays above ``height * (l1 + l2)`` (strict), spec 3.1.

    The official backward scan: start at the last index, walk from ``N-2`` down to 1 while the sample is up;
    the last sample and sample 0 are never examined, and if sample ``N-2`` is down the result is ``t[N-1]``.
    A trajectory that ends before ``0.99 * t_final`` gives ``inf``, as the reference.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Times [s].
    x : ndarray, shape (N, 4)
        States [rad, rad, rad/s, rad/s].
    l1, l2 : float
        Link lengths [m].
    """
    if t[-1] < 0.99 * t_final:
        return math.inf
    up = end_effector_height(x, l1, l2) > height * (l1 + l2)
    n = len(t)
    down = np.flatnonzero(~up[1 : n - 1])  # the scan stops at the last "down" sample in 1 .. N-2
    idx = int(down[-1]) + 2 if down.size else min(1, n - 1)
    return float(t[idx])


def energy(x: np.ndarray, u: np.ndarray) -> float:
    """Mechanical work of the motors ``sum |dq_i * u_i|`` over the first N-1 steps [J]."""
    dq = np.diff(x[:, :2], axis=0)
    return float(np.sum(np.abs(dq[:, 0] * u[:-1, 0])) + np.sum(np.abs(dq[:, 1] * u[:-1, 1])))


def torque_cost(t: np.ndarray, u: np.ndarray) -> float:
    """``sum (u1^2 + u2^2) dt`` over the first N-1 steps [Nm^2 s]."""
    return float(np.sum(np.sum(u[:-1] ** 2, axis=1) * np.diff(t)))


def torque_smoothness(u: np.ndarray) -> float:
    """``std(diff(u1)) + std(diff(u2))``, population std over all N torques [Nm]."""
    d = np.diff(u, axis=0)
    return float(np.std(d[:, 0]) + np.std(d[:, 1]))


def velocity_cost(t: np.ndarray, x: np.ndarray) -> float:
    """``sum (dq1^2 + dq2^2) dt`` over the first N-1 steps [rad^2/s]."""
    return float(np.sum(np.sum(x[:-1, 2:] ** 2, axis=1) * np.diff(t)))


@dataclass(frozen=True)
class PerformanceCriteria:
    """The v2 criteria of one trajectory and its RealAI score (spec 3.1)."""

    success: int
    swingup_time: float
    energy: float
    torque_cost: float
    torque_smoothness: float
    velocity_cost: float
    score: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def realai_score(criteria: Mapping[str, float], success: int | bool) -> float:
    """``success * (1 - 1/5 sum_k tanh(pi w_k c_k / n_k))`` over the five v2 criteria (pi inside tanh)."""
    if not success:
        return 0.0
    total = sum(
        math.tanh(math.pi * PERFORMANCE_WEIGHTS[k] * criteria[k] / PERFORMANCE_NORMS[k]) for k in PERFORMANCE_NORMS
    )
    return 1.0 - total / len(PERFORMANCE_NORMS)


def performance_criteria(traj: Trajectory, *, l1: float = 0.2, l2: float = 0.3) -> PerformanceCriteria:
    """All v2 criteria and the score of a trajectory in the 5000-row format of spec 2.6.

    A rollout that failed (``traj.failure``) or holds non-finite values scores 0.
    """
    t, x, u = traj.t, traj.x, traj.u
    t_swing = swingup_time(t, x, l1, l2)
    success = int(t_swing < t[-1]) if traj.failure is None and np.isfinite(x).all() and np.isfinite(u).all() else 0
    values = {
        "swingup_time": t_swing,
        "energy": energy(x, u),
        "torque_cost": torque_cost(t, u),
        "torque_smoothness": torque_smoothness(u),
        "velocity_cost": velocity_cost(t, x),
    }
    return PerformanceCriteria(success=success, **values, score=realai_score(values, success))


def final_state_success(x_final: np.ndarray, box: tuple[float, float, float, float] = SUCCESS_BOX) -> np.ndarray:
    """Robustness success of final states ``x_final`` shape (..., 4) -> bool (...), spec 3.2 (strict, NaN fails)."""
    q1 = np.mod(x_final[..., 0], 2 * np.pi)
    q2 = np.mod(x_final[..., 1] + np.pi, 2 * np.pi) - np.pi
    return (
        (np.abs(q1 - np.pi) < box[0])
        & (np.abs(q2) < box[1])
        & (np.abs(x_final[..., 2]) < box[2])
        & (np.abs(x_final[..., 3]) < box[3])
    )


_FREE_Q = np.diag([1.0, 1.0, 0.01, 0.01])
_FREE_QF = np.diag([100.0, 100.0, 10.0, 10.0])
_GOAL = np.array([np.pi, 0.0, 0.0, 0.0])


def free_cost(x: np.ndarray, u: np.ndarray, x_final: np.ndarray) -> float:
    """The robustness benchmark's logged cost (validation only, spec 3.2), no angle wrapping.

    ``x`` (N-1, 4) and ``u`` (N-1, 2) are the states and applied torques of the steps, ``x_final`` (4,) the last
    state of the N-sample record.
    """
    n = x.shape[0] + 1
    e = x - _GOAL
    running = np.einsum("bi,ij,bj->", e, _FREE_Q, e) / (n - 1) + np.sum(u**2) / (n - 1)
    ef = x_final - _GOAL
    return float(running + ef @ _FREE_QF @ ef)


@dataclass(frozen=True)
class RobustnessScores:
    """The six v2 robustness sub-scores (fractions in [0, 1]) and their mean."""

    model: float
    measurement_noise: float
    torque_noise: float
    responsiveness: float
    delay: float
    perturbation: float

    @property
    def overall(self) -> float:
        return robustness_overall(self)

    def as_dict(self) -> dict[str, float]:
        return {**asdict(self), "overall": self.overall}


def robustness_overall(scores: RobustnessScores) -> float:
    """Overall robustness score: the plain mean of the six sub-scores."""
    parts = (scores.model, scores.measurement_noise, scores.torque_noise, scores.responsiveness, scores.delay,
             scores.perturbation)  # fmt: skip
    return sum(parts) / 6.0


def final_score(performance: float, robustness: float) -> float:
    """Final score of the simulation stage: mean of the RealAI performance and overall robustness scores."""
    return (performance + robustness) / 2.0
