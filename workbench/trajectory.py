"""Value objects of simulation results, and the official trajectory CSV format.

Row ``i`` of a trajectory holds the true state ``x(t_i)`` and the torque applied on ``[t_i, t_i + dt)``
(spec 2.6). The state after the last step is kept separately (`Trajectory.x_final`) because the official CSV
drops it, while the robustness success check needs it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.errors import DataFormatError
from workbench.models.systems import DOUBLE_PENDULUM, PlantModel
from workbench.models.tables import read_table, write_table

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["CSV_COLUMNS", "Rollouts", "Trajectory", "csv_columns", "read_trajectory_csv", "write_trajectory_csv"]

CSV_COLUMNS: tuple[str, ...] = DOUBLE_PENDULUM.csv_columns or ()


def csv_columns(model: PlantModel | None = None) -> tuple[str, ...]:
    """Header of a trajectory CSV of ``model``: the official one of the double pendulum (`CSV_COLUMNS`, the
    default), else ``time``, the model's state names and its control names (the cart-pole's ``time, s, theta,
    ds, dtheta, force``)."""
    if model is None:
        return CSV_COLUMNS
    return model.csv_columns or ("time", *model.state_names, *model.control_names)


def _frozen_array(a: Any, shape: tuple[int | None, ...], name: str) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, arr.shape, strict=True)):
        raise DataFormatError(f"{name} must have shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, kw_only=True, repr=False)
class Trajectory:
    """One rollout.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times at the start of each step [s] (the simulator's accumulated float times).
    x : ndarray, shape (N, nx)
        True states at ``t``: the double pendulum's ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s] (nx = 4),
        the cart-pole's ``[s, theta, ds, dtheta]`` [m, rad, m/s, rad/s].
    u : ndarray, shape (N, nu)
        Controls applied on ``[t_i, t_i + dt)``, perturbations included: torques [Nm] (nu = 2) or the cart
        force [N] (nu = 1). The official CSV format (`to_frame`, `write_trajectory_csv`) is the double
        pendulum's.
    x_final : ndarray, shape (nx,), or None
        State after the last step (None for a trajectory read from a CSV).
    t_final : float or None
        Time of ``x_final`` [s].
    failure : str or None
        Why the rollout stopped early (a controller error), or None.
    metadata : mapping
        Free-form description (system, controller, scenario label, ...).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    x_final: np.ndarray | None = None
    t_final: float | None = None
    failure: str | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = _frozen_array(self.t, (None,), "t")
        n = t.shape[0]
        object.__setattr__(self, "t", t)
        x = _frozen_array(self.x, (n, None), "x")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "u", _frozen_array(self.u, (n, None), "u"))
        if self.x_final is not None:
            object.__setattr__(self, "x_final", _frozen_array(self.x_final, (x.shape[1],), "x_final"))
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __repr__(self) -> str:
        span = f"t {self.t[0]:.4g}..{self.t[-1]:.4g} s" if len(self) else "empty"
        failure = f", failed: {self.failure}" if self.failure else ""
        label = self.metadata.get("label") or self.metadata.get("source")
        named = f", {label}" if label else ""
        return (f"Trajectory({len(self)} rows, {span}, x {self.x.shape[1]} states, u {self.u.shape[1]} "
                f"controls{named}{failure})")  # fmt: skip

    def to_frame(self, model: PlantModel | None = None) -> pd.DataFrame:
        """The trajectory as a DataFrame with the CSV columns of ``model`` (`csv_columns`; default the
        double pendulum's official `CSV_COLUMNS`)."""
        import pandas as pd

        columns = _checked_columns(self, model)
        return pd.DataFrame(np.column_stack([self.t, self.x, self.u]), columns=list(columns))


@dataclass(frozen=True, kw_only=True, repr=False)
class Rollouts:
    """A batch of B rollouts on a common time grid.

    Attributes
    ----------
    t : ndarray, shape (N,)
    x : ndarray, shape (B, N, 4)
    u : ndarray, shape (B, N, 2)
    x_final : ndarray, shape (B, 4)
    t_final : float
    failures : tuple of (str or None), length B
    metadata : tuple of mappings, length B
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    x_final: np.ndarray
    t_final: float
    failures: tuple[str | None, ...]
    metadata: tuple[Mapping[str, Any], ...]

    def __post_init__(self) -> None:
        for name in ("t", "x", "u", "x_final"):
            arr = np.asarray(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def __repr__(self) -> str:
        failed = [f for f in self.failures if f]
        first = f" (first: {failed[0]})" if failed else ""
        return (f"Rollouts({len(self)} rollout(s) of {self.t.shape[0]} rows, t_final {self.t_final:.4g} s, "
                f"{len(failed)} failed{first}; rollouts[i] is a Trajectory)")  # fmt: skip

    def __getitem__(self, i: int) -> Trajectory:
        return Trajectory(
            t=self.t, x=self.x[i], u=self.u[i], x_final=self.x_final[i], t_final=self.t_final,
            failure=self.failures[i], metadata=self.metadata[i],
        )  # fmt: skip

    def __iter__(self):  # type: ignore[no-untyped-def]
        return (self[i] for i in range(len(self)))


def _checked_columns(traj: Trajectory, model: PlantModel | None) -> tuple[str, ...]:
    columns = csv_columns(model)
    if len(columns) != 1 + traj.x.shape[1] + traj.u.shape[1]:
        raise DataFormatError(
            f"a trajectory with {traj.x.shape[1]} state and {traj.u.shape[1]} control components does not fit the "
            f"columns {', '.join(columns)}: pass the plant model it was simulated on"
        )
    return columns


def write_trajectory_csv(traj: Trajectory, path: str | os.PathLike[str], *, model: PlantModel | None = None) -> Path:
    """Write ``traj`` with the header `csv_columns` of ``model`` (default: the double pendulum's official
    format, `CSV_COLUMNS`) at ``%.18e``; ``.gz`` compresses.

    The file is written atomically (temporary file, then rename).
    """
    columns = _checked_columns(traj, model)
    return write_table(path, np.column_stack([traj.t, traj.x, traj.u]), columns, fmt="%.18e")


def read_trajectory_csv(
    path: str | os.PathLike[str], *, n_rows: int | None = 5000, model: PlantModel | None = None
) -> Trajectory:
    """Read a trajectory CSV (the official format by default).

    Parameters
    ----------
    path : path-like
        CSV file (``.gz`` allowed) with the columns `csv_columns` of ``model`` (extra columns are ignored).
    n_rows : int or None
        Required number of rows (5000 for the v2 protocol at dt 0.002 over 10 s); None accepts any.
    model : PlantModel, optional
        The plant model of the file's columns (`workbench.models.systems.CARTPOLE` for a cart-pole CSV); default the
        double pendulum's official format.

    Raises
    ------
    DataFormatError
        Missing file or columns, a wrong row count, or non-numeric / non-finite values; the message names the
        file and what was found.
    """
    columns = csv_columns(model)
    nx = len(columns) - 1 - (model.nu if model is not None else 2)
    table = read_table(path, columns, n_rows=n_rows, what="trajectory")
    return Trajectory(t=table[:, 0], x=table[:, 1 : 1 + nx], u=table[:, 1 + nx :], metadata={"source": str(path)})
