"""Stored reference trajectories (the official trajectory CSV with gains) and the controller tracking them
with their stored gains (spec 4.2)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench.controllers.base import BatchControllerBase, rowwise_gain, wrap_angle_errors
from workbench.models.errors import ConfigError, DataFormatError
from workbench.models.tables import read_table, write_table

__all__ = [
    "REFERENCE_COLUMNS",
    "OpenLoop",
    "ReferenceTrajectory",
    "StoredGainController",
    "read_reference_csv",
    "write_reference_csv",
]

REFERENCE_COLUMNS = (
    "time", "pos1", "pos2", "vel1", "vel2", "tau1", "tau2",
    "K11", "K12", "K13", "K14", "K21", "K22", "K23", "K24", "k1", "k2",
)  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class ReferenceTrajectory:
    """A reference trajectory with feedback gains.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times [s], uniformly spaced.
    x : ndarray, shape (N, nx)
        Reference states: the double pendulum's [rad, rad, rad/s, rad/s] (nx = 4; the cart-pole's [m, rad, m/s,
        rad/s]).
    u : ndarray, shape (N, nu)
        Feed-forward torques [Nm] (nu = 2; the cart-pole's force [N], nu = 1).
    K : ndarray, shape (N, nu, nx)
        Feedback gains, row j for control j (``u = u_ref - K (x_ref - x)``).
    k : ndarray, shape (N, nu)
        Feed-forward corrections of the iLQR (stored, not used by the tracking controller).

    The widths nx and nu are those of ``x`` and ``u`` (4 and 2 when they are not 2-D); the CSV format
    (`read_reference_csv`, `write_reference_csv`) is the double pendulum's.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    k: np.ndarray

    def __post_init__(self) -> None:
        n = np.asarray(self.t).shape[0]
        x, u = np.asarray(self.x), np.asarray(self.u)
        nx, nu = (x.shape[1] if x.ndim == 2 else 4), (u.shape[1] if u.ndim == 2 else 2)
        shapes = {"t": (n,), "x": (n, nx), "u": (n, nu), "K": (n, nu, nx), "k": (n, nu)}
        for name, shape in shapes.items():
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != shape:
                raise DataFormatError(f"reference trajectory {name} must have shape {shape}, got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if n < 2 or not np.all(np.diff(self.t) > 0):
            raise DataFormatError("a reference trajectory needs at least 2 samples with increasing times")

    @property
    def dt(self) -> float:
        """Sample spacing ``t[1] - t[0]`` [s]."""
        return float(self.t[1] - self.t[0])


def read_reference_csv(path: str | os.PathLike[str]) -> ReferenceTrajectory:
    """Read the official trajectory format (columns `REFERENCE_COLUMNS`; ``.gz`` allowed)."""
    table = read_table(path, REFERENCE_COLUMNS, what="reference trajectory")
    try:
        return ReferenceTrajectory(
            t=table[:, 0], x=table[:, 1:5], u=table[:, 5:7], K=table[:, 7:15].reshape(-1, 2, 4), k=table[:, 15:17]
        )
    except DataFormatError as exc:
        raise DataFormatError(f"{path}: {exc}") from exc


class StoredGainController(BatchControllerBase):
    """Track a reference with stored gains at the nearest sample, no interpolation.

    At time ``t``: ``n = round(min(t, t_max) / dt)``, ``u_j = u_ref[n, j] - K[n, j] . (x_ref[n] - x)``, clipped to
    ``torque_limit``; after the last sample it holds the last one (spec 4.2).

    Parameters
    ----------
    reference : ReferenceTrajectory
    torque_limit : tuple of nu float
        The controller's own clip [Nm] (0 on the passive joint; the cart-pole's force bound [N]).
    wrap_angles : bool
        Wrap the angle errors ``x_ref - x`` into [-pi, pi). The official entry does not (False); our baselines
        do, so that a state one turn away is tracked as the same state.
    angles : slice
        The angle components of the state (`wrap_angle_errors`): the double pendulum's two joints by default,
        ``slice(1, 2)`` for the cart-pole's ``theta``.
    """

    def __init__(self, reference: ReferenceTrajectory, torque_limit: tuple[float, ...], *, wrap_angles: bool = False,
                 angles: slice = slice(0, 2)):  # fmt: skip
        self.reference = reference
        self.wrap_angles = wrap_angles
        self._angles = angles
        self._limit = np.asarray(torque_limit, dtype=float)
        self._minus_limit = -self._limit
        self._dt = reference.dt
        self._t_max = float(reference.t[-1])

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        n = round(min(t, self._t_max) / self._dt)  # Python's round, as the reference
        ref = self.reference
        e = ref.x[n] - x
        if self.wrap_angles:
            wrap_angle_errors(e, self._angles)
        u = ref.u[n] - rowwise_gain(ref.K[n], e)
        np.maximum(u, self._minus_limit, out=u)
        return np.minimum(u, self._limit, out=u)


def write_reference_csv(reference: ReferenceTrajectory, path: str | os.PathLike[str]) -> Path:
    """Write ``reference`` in the official trajectory format (full precision; ``.gz`` compresses)."""
    table = np.column_stack([reference.t, reference.x, reference.u, reference.K.reshape(-1, 8), reference.k])
    return write_table(path, table, REFERENCE_COLUMNS, fmt="%.17g")


class OpenLoop:
    """Open loop: the commands ``u[k]`` at the times ``k dt``, the same for every row, zero after the last.

    Parameters
    ----------
    commands : array_like, shape (T,) or (T, m)
        The commands [N or Nm] (one column: a system with one actuator, e.g. the cart-pole's force).
    dt : float
        Time between two commands [s], > 0: the simulator's step for a run that replays them one per step.
    """

    def __init__(self, commands: np.ndarray, dt: float) -> None:
        u = np.asarray(commands, dtype=float)
        self.commands = u.reshape(-1, 1) if u.ndim == 1 else u
        if self.commands.ndim != 2 or not dt > 0:
            raise ConfigError(f"OpenLoop needs commands of shape (T,) or (T, m) and dt > 0, got shape {u.shape} and "
                              f"dt {dt!r}")  # fmt: skip
        self.dt = float(dt)

    def reset_batch(self, n: int) -> None:
        """Nothing to reset: the command depends on the time only."""

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        """The command of the step at time ``t``, shape (len(index), m)."""
        k = round(t / self.dt)
        row = self.commands[k] if k < len(self.commands) else np.zeros(self.commands.shape[1])
        return np.tile(row, (len(index), 1))
