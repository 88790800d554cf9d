"""The v3 reset schedule, its targets and the reset PID (spec ai-olympics-v3 §2.1-§2.4, §6).

Schedule
--------
The official wrapper draws its 15 targets and 15 reset times from numpy's *global* legacy generator, unseeded
unless the caller seeded it (§2.1, §5.1). Here the draw is always explicit: `official_schedule` takes the legacy
seed the run used and the number of 32-bit words consumed before the wrapper was built (``prior_words``; the
published ``mcpilco`` and ``prx_*`` runs: seed 333 acrobot / 777 pendubot with 0 prior words, ``vimppi`` and
``ar_eapo`` about 0.76 M and 2.29 M, §4.4), and the wrapper version:

* ``"april"`` (every published simulation result): 60 target draws ``U[0, 2 pi) - pi`` (rows of
  ``[q1, q2, dq1, dq2]``, velocities times 4), then 15 jitter draws ``u_j``; ``tau_j = j Delta + 2 (u_j - 1/2)``
  with ``Delta = 60/16 = 3.75`` s;
* ``"head"`` (the repository's HEAD, for the hardware stage): a 151 x 4 table (velocities times 0), then the
  15 jitters on the same grid. The targets of one seed are the same, the times differ.

Only ``(q1, q2)`` of a row are used (the PID ignores velocity targets); reset ``c`` (from 0) uses row ``c``.
`seeded_schedule` (ours, "v3-seeded", §6) makes the same April draw on a dedicated ``RandomState(seed)`` that
nothing else touches: with the seeds 333 / 777 it replays the published schedules.

Reset PID
---------
`OfficialResetPID` reproduces ``PointPIDController`` as the wrapper uses it (§2.3): unwrapped errors, an integral
over every error since the start of the run (never cleared), a derivative over ``dt_pid = 0.001`` s although a
step is 0.002 s (so ``D ~ -2 dq``), zero on the first two calls of the run, with a kick at the first step of each
later reset; its output clipped to +-6 Nm on both joints, then the gravity hold torque (`gravity_torque`, B = I)
added. `CleanResetPID` is ours: its history cleared at each reset, the real step as ``dt``, no derivative kick
(``D = -kd dq``), wrapped errors. The only difference from the official integral: a running sum instead of numpy's
pairwise sum of the history (rounding only, about 1e-16 relative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from workbench.errors import ConfigError
from workbench.models.double_pendulum.parameters import DoublePendulumParameters

__all__ = [
    "N_RESETS",
    "RESET_LENGTH",
    "T_FINAL",
    "CleanResetPID",
    "OfficialResetPID",
    "PIDGains",
    "ResetSchedule",
    "gravity_torque",
    "official_schedule",
    "seeded_schedule",
]

#: Protocol constants of the simulation leaderboard (§1): resets, run length [s], reset length [s].
N_RESETS, T_FINAL, RESET_LENGTH = 15, 60.0, 0.2
#: Torque limit of the simulated plant and of the reset PID, both joints [Nm] (``mpar_nolim``).
PLANT_LIMIT = 6.0

Version = Literal["april", "head"]


@dataclass(frozen=True, kw_only=True)
class ResetSchedule:
    """When the resets start and where they drive the links.

    Attributes
    ----------
    times : ndarray, shape (n,)
        Nominal reset times ``tau_j`` [s], increasing (a reset starts at the first step whose time is >= it).
    targets : ndarray, shape (n, 4)
        The drawn target rows ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s]; the PID uses ``[:, :2]``.
    seed : int
        The legacy seed of the draw.
    prior_words : int
        32-bit words of the MT19937 stream consumed before the draw.
    version : {"april", "head"}
        Draw order (see the module docstring).
    label : str
        How the schedule was made, for records (e.g. ``"official april, legacy seed 333, 0 prior words"``).
    """

    times: np.ndarray
    targets: np.ndarray
    seed: int
    prior_words: int = 0
    version: Version = "april"
    label: str = ""

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float)
        targets = np.array(self.targets, dtype=float)
        if times.ndim != 1 or targets.shape != (times.size, 4):
            raise ConfigError(f"a schedule needs n times and n x 4 targets, got {times.shape} and {targets.shape}")
        if not (np.isfinite(times).all() and np.isfinite(targets).all() and np.all(np.diff(times) > 0)):
            raise ConfigError("reset times must be finite and increasing, and targets finite")
        for name, arr in (("times", times), ("targets", targets)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def positions(self) -> np.ndarray:
        """Target angles ``[q1, q2]`` of each reset, shape (n, 2) [rad]."""
        return self.targets[:, :2]

    def as_dict(self) -> dict[str, object]:
        """Seed, draw and the schedule itself, for a record (JSON-ready)."""
        return {"seed": self.seed, "prior_words": self.prior_words, "version": self.version, "label": self.label,
                "times": self.times.tolist(), "targets": self.positions.tolist()}  # fmt: skip


def _legacy_generator(seed: int, prior_words: int) -> np.random.RandomState:
    """``RandomState(seed)`` (legacy seeding, as ``np.random.seed``) advanced by ``prior_words`` 32-bit words."""
    if prior_words < 0:
        raise ConfigError(f"prior_words must be >= 0, got {prior_words}")
    bits = np.random.MT19937()
    bits.state = np.random.RandomState(seed).get_state(legacy=False)  # type: ignore[assignment]
    if prior_words:
        bits.random_raw(prior_words)  # one 32-bit word each
    return np.random.RandomState(bits)


def _draw(rng: np.random.RandomState, version: Version, n: int, t_max: float) -> tuple[np.ndarray, np.ndarray]:
    rows, velocity_scale = (n, 4.0) if version == "april" else (10 * n + 1, 0.0)
    table = rng.uniform(0.0, 2 * np.pi, (rows, 4))
    table -= np.pi
    table[:, 2:] *= velocity_scale
    spacing = t_max / float(n + 1)
    grid = np.arange(spacing, t_max, spacing) if version == "april" else np.linspace(spacing, t_max - spacing, n)
    times = grid + 2.0 * (rng.rand(n) - 0.5)
    return times, table[:n]


def official_schedule(seed: int, *, prior_words: int = 0, version: Version = "april", n: int = N_RESETS,
                      t_max: float = T_FINAL) -> ResetSchedule:  # fmt: skip
    """The official wrapper's draw (§2.1) from the legacy generator seeded with ``seed``.

    Parameters
    ----------
    seed : int
        What ``np.random.seed`` was called with (the simulation scripts' commented-out 333 / 777, §4.4).
    prior_words : int
        32-bit words consumed before the wrapper was built (0 for the first entry simulated in a process).
    version : {"april", "head"}
        Draw order (the April version produced every published result).
    n : int
        Number of resets (15).
    t_max : float
        Run length [s] (60).

    Raises
    ------
    ConfigError
        An unknown version, ``n < 1`` or ``prior_words < 0``.
    """
    if version not in ("april", "head"):
        raise ConfigError(f"version must be 'april' or 'head', got {version!r}")
    if n < 1:
        raise ConfigError(f"n must be >= 1, got {n}")
    times, targets = _draw(_legacy_generator(seed, prior_words), version, n, t_max)
    label = f"official {version}, legacy seed {seed}, {prior_words} prior words"
    return ResetSchedule(times=times, targets=targets, seed=seed, prior_words=prior_words, version=version,
                         label=label)  # fmt: skip


def seeded_schedule(seed: int, *, n: int = N_RESETS, t_max: float = T_FINAL) -> ResetSchedule:
    """Ours (§6, "v3-seeded"): the April draw on a dedicated ``RandomState(seed)`` (nothing else draws from it)."""
    schedule = official_schedule(seed, n=n, t_max=t_max)
    return ResetSchedule(times=schedule.times, targets=schedule.targets, seed=seed,
                         label=f"v3-seeded (ours), seed {seed}")  # fmt: skip


def gravity_torque(params: DoublePendulumParameters, q: np.ndarray) -> np.ndarray:
    """Torques that hold the links against gravity at ``q``, on both joints (B = I), shape (B, 2) [Nm].

    ``q`` shape (B, 2) [rad]. The derivative of the potential energy: the official compensation ``-G(q)``
    (§2.4), e.g. ``2.2544 sin q1 + 1.5691 sin(q1 + q2)`` and ``1.5691 sin(q1 + q2)`` on the v2 plant.
    """
    p = params
    elbow = p.g * p.m2 * p.r2 * np.sin(q[:, 0] + q[:, 1])
    return np.column_stack([p.g * (p.m1 * p.r1 + p.m2 * p.l1) * np.sin(q[:, 0]) + elbow, elbow])


@dataclass(frozen=True, kw_only=True)
class PIDGains:
    """Gains of the reset PID (the simulation leaderboard's defaults, §1).

    Attributes
    ----------
    kp, ki, kd : float
        Proportional [Nm/rad], integral [Nm/(rad s)] and derivative [Nm s/rad] gains.
    limit : float
        Clip of the PID's output on each joint [Nm].
    """

    kp: float = 10.0
    ki: float = 0.1
    kd: float = 1.0
    limit: float = PLANT_LIMIT

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) and v >= 0 for v in (self.kp, self.ki, self.kd, self.limit)):
            raise ConfigError(f"PID gains and limit must be finite and >= 0, got {self}")


@dataclass
class OfficialResetPID:
    """The official reset PID of ``n`` rollouts (run state; `reset_batch` rebuilds it).

    ``dt_pid`` is the PID's own step (0.001 s), not the simulation's.
    """

    gains: PIDGains = field(default_factory=PIDGains)
    dt_pid: float = 0.001
    n: int = 1

    def __post_init__(self) -> None:
        self.reset_batch(self.n)

    def reset_batch(self, n: int) -> None:
        """History of ``n`` rollouts emptied (the start of a run)."""
        self.n = n
        self.target = np.zeros((n, 2))
        self.error_sum = np.zeros((n, 2))
        self.last_error = np.zeros((n, 2))
        self.calls = np.zeros(n, dtype=int)

    def start(self, rows: np.ndarray, target: np.ndarray) -> None:
        """Reset ``rows`` begin with targets ``target`` (len(rows), 2) [rad]; the history is kept."""
        self.target[rows] = target

    def output(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The PID's clipped output (len(rows), 2) [Nm] at the states ``x`` (len(rows), 4) [rad, rad, rad/s,
        rad/s] of ``rows`` (one call a step)."""
        g = self.gains
        error = self.target[rows] - x[:, :2]
        self.error_sum[rows] += error
        self.calls[rows] += 1
        derivative = np.where((self.calls[rows] > 2)[:, None], g.kd * (error - self.last_error[rows]) / self.dt_pid,
                              0.0)  # fmt: skip
        self.last_error[rows] = error
        u = g.kp * error + g.ki * self.error_sum[rows] * self.dt_pid + derivative
        return np.clip(u, -g.limit, g.limit)  # type: ignore[no-any-return]


@dataclass
class CleanResetPID(OfficialResetPID):
    """Ours (§6): history cleared at each reset, ``dt_pid`` the real step, wrapped errors ``wrap(target - q)``
    into [-pi, pi), and the derivative of the error taken as ``-dq`` (the target is fixed): no kick, no jump
    where the wrapped error crosses +-pi."""

    dt_pid: float = 0.002

    def start(self, rows: np.ndarray, target: np.ndarray) -> None:
        self.target[rows] = target
        self.error_sum[rows] = 0.0

    def output(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        g = self.gains
        error = np.mod(self.target[rows] - x[:, :2] + np.pi, 2 * np.pi) - np.pi
        self.error_sum[rows] += error
        u = g.kp * error + g.ki * self.error_sum[rows] * self.dt_pid - g.kd * x[:, 2:]
        return np.clip(u, -g.limit, g.limit)  # type: ignore[no-any-return]
