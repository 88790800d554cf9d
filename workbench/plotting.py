"""Plots of trajectories (consumers of `Trajectory`; nothing here simulates)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from workbench.scores import end_effector_height
from workbench.trajectory import Trajectory

__all__ = ["plot_trajectory"]


def plot_trajectory(
    traj: Trajectory, path: str | os.PathLike[str], *, title: str = "", l1: float = 0.2, l2: float = 0.3
) -> Path:
    """Angles, velocities, torques and end-effector height against time, with the goal and threshold lines."""
    t = traj.t
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    axes[0].plot(t, traj.x[:, 0], label="q1")
    axes[0].plot(t, traj.x[:, 1], label="q2")
    for level in (np.pi, -np.pi):
        axes[0].axhline(level, color="k", ls="--", lw=0.8)
    axes[0].set_ylabel("angle [rad]")
    axes[1].plot(t, traj.x[:, 2], label="dq1")
    axes[1].plot(t, traj.x[:, 3], label="dq2")
    axes[1].set_ylabel("velocity [rad/s]")
    axes[2].plot(t, traj.u[:, 0], label="u1")
    axes[2].plot(t, traj.u[:, 1], label="u2")
    axes[2].set_ylabel("torque [Nm]")
    h = end_effector_height(traj.x, l1, l2)
    axes[3].plot(t, h, label="end-effector height")
    axes[3].axhline(0.9 * (l1 + l2), color="r", ls="--", lw=0.8, label="swing-up threshold (0.9 (l1+l2))")
    axes[3].set_ylabel("height [m]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
