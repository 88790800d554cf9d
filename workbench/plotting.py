"""Plots of trajectories (consumers of `Trajectory`; nothing here simulates)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from workbench.scores import end_effector_height
from workbench.trajectory import Trajectory

__all__ = [
    "animate_cartpole",
    "animate_trajectory",
    "plot_cartpole_robustness",
    "plot_cartpole_trajectory",
    "plot_robustness",
    "plot_trajectory",
]


def _save(fig: plt.Figure, path: str | os.PathLike[str], *, dpi: int) -> Path:
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_trajectory(
    traj: Trajectory,
    path: str | os.PathLike[str],
    *,
    title: str = "",
    l1: float = 0.2,
    l2: float = 0.3,
    dpi: int = 110,
    size: tuple[float, float] = (9, 9),
) -> Path:
    """Angles, velocities, torques and end-effector height against time, with the goal and threshold lines;
    ``size`` [in] and ``dpi`` set the PNG's pixels."""
    t = traj.t
    fig, axes = plt.subplots(4, 1, figsize=size, sharex=True)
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
    return _save(fig, path, dpi=dpi)


def _rates(runs: list[dict[str, Any]], test: str) -> tuple[list[float], list[float]]:
    """The values of ``test`` and the success rate of the runs at each value."""
    sel = [r for r in runs if r["test"] == test]
    values = sorted({r["value"] for r in sel})
    return values, [float(np.mean([r["success"] for r in sel if r["value"] == v])) for v in values]


def _success_panel(ax: Any, by_seed: Mapping[int, list[dict[str, Any]]], test: str, label: str, *,
                   half_line: bool = False) -> None:  # fmt: skip
    """Success rate of ``test``'s runs against their value: the mean over the seeds and, with several seeds,
    the band from the lowest to the highest; ``half_line``: the 50 % line of a noise test."""
    seeds = sorted(by_seed)
    curves = [_rates(by_seed[s], test) for s in seeds]
    if curves and curves[0][0]:
        values = curves[0][0]
        rates = np.array([c[1] for c in curves])
        ax.plot(values, rates.mean(axis=0), "o-", label="mean over seeds" if len(seeds) > 1 else None)
        if len(seeds) > 1:
            ax.fill_between(values, rates.min(axis=0), rates.max(axis=0), alpha=0.25,
                            label=f"range over {len(seeds)} seeds")  # fmt: skip
            ax.legend(fontsize=7, loc="lower left")
    if half_line:
        ax.axhline(0.5, color="k", ls="--", lw=0.8)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(label)
    ax.set_ylabel("success rate")
    ax.grid(alpha=0.3)


def plot_robustness(
    runs: Mapping[int, list[dict[str, Any]]] | list[dict[str, Any]], path: str | os.PathLike[str], *, title: str = ""
) -> Path:
    """Success of the robustness runs against the varied quantity (one panel per test), over seeds.

    ``runs``: per seed, the per-run dicts of `workbench.suites.v2.grid.RobustnessResult.to_json` (``test``,
    ``parameter``, ``value``, ``success``); a plain list is one seed. With several seeds each curve is the mean
    success rate over the seeds, with a band from the lowest to the highest seed; the model panel shows the mean
    success, the perturbation panel the success fraction of each seed (its profiles are drawn from the seed).
    """
    by_seed = {0: runs} if isinstance(runs, list) else dict(runs)
    seeds = sorted(by_seed)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    model = [[r for r in by_seed[s] if r["test"] == "model"] for s in seeds]
    names = list(dict.fromkeys(r["parameter"] for r in model[0])) if model and model[0] else []
    ax = axes[0, 0]
    if names:
        flags = [[[float(r["success"]) for r in m if r["parameter"] == n] for n in names] for m in model]
        grid = np.mean(flags, axis=0)
        image = ax.imshow(grid, aspect="auto", cmap="RdYlGn", vmin=0, vmax=1)
        fig.colorbar(image, ax=ax, fraction=0.08, pad=0.03, label="success rate", ticks=[0, 0.5, 1])
        ax.set_yticks(range(len(names)), names)
        ax.set_xticks([0, 10, 20], ["-25 %", "nominal", "+25 %"])
    ax.set_title("model parameters (success" + (f", mean of {len(seeds)} seeds)" if len(seeds) > 1 else ")"))
    panels = [("measurement_noise", "velocity noise sigma [rad/s]", axes[0, 1]),
              ("torque_noise", "torque noise sigma [Nm]", axes[0, 2]),
              ("responsiveness", "torque responsiveness k", axes[1, 0]),
              ("delay", "measurement delay [s]", axes[1, 1])]  # fmt: skip
    for test, label, ax in panels:
        _success_panel(ax, by_seed, test, label, half_line=test.endswith("noise"))
    ax = axes[1, 2]
    if len(seeds) > 1:
        fractions = [np.mean([float(r["success"]) for r in by_seed[s] if r["test"] == "perturbation"]) for s in seeds]
        ax.bar([str(s) for s in seeds], fractions, color="tab:green")
        ax.set_xlabel("seed (its 50 perturbation profiles)")
        ax.set_ylabel("success fraction")
        ax.set_ylim(0, 1.05)
    else:
        pert = [r for r in by_seed[seeds[0]] if r["test"] == "perturbation"] if seeds else []
        ax.bar(range(len(pert)), [float(r["success"]) for r in pert], color="tab:green")
        ax.set_xlabel("perturbation profile")
        ax.set_ylabel("success")
    if title:
        fig.suptitle(title)
    return _save(fig, path, dpi=90)


#: Resolution of the GIFs [dots per inch] (4 x 4 inch figures).
GIF_DPI = 80


def animate_trajectory(
    traj: Trajectory, path: str | os.PathLike[str], *, l1: float = 0.2, l2: float = 0.3, fps: int = 20,
    duration: float = 5.0, title: str = "",
) -> Path:  # fmt: skip
    """GIF of the double pendulum over the first ``duration`` seconds (matplotlib + Pillow)."""
    q1, q2 = traj.x[:, 0], traj.x[:, 1]
    ex, ey = l1 * np.sin(q1), -l1 * np.cos(q1)
    px, py = ex + l2 * np.sin(q1 + q2), ey - l2 * np.cos(q1 + q2)
    zero = np.zeros_like(ex)
    points = np.stack([np.stack([zero, ex, px], axis=1), np.stack([zero, ey, py], axis=1)], axis=-1)
    reach = 1.1 * (l1 + l2)
    return _animate(traj.t, points, path, box=(-reach, reach, -reach, reach), goal=0.9 * (l1 + l2), fps=fps,
                    duration=duration, title=title)  # fmt: skip


def animate_cartpole(
    traj: Trajectory, path: str | os.PathLike[str], *, pole_length: float, fps: int = 20, duration: float = 3.0,
    title: str = "", threshold: float = 0.1,
) -> Path:  # fmt: skip
    """GIF of the cart-pole (cart, pole and the upright tip's 0.1 m ball) over the first ``duration`` seconds.

    ``traj.x``: states ``[s, theta, ds, dtheta]`` [m, rad, m/s, rad/s]; the tip is ``(s + L sin theta,
    -L cos theta)`` (`workbench.models.cartpole.tip_position`).
    """
    from matplotlib.patches import Circle

    s, theta = traj.x[:, 0], traj.x[:, 1]
    tip_x, tip_y = s + pole_length * np.sin(theta), -pole_length * np.cos(theta)
    half = 0.08  # the cart drawn as a thick segment 16 cm wide
    rail = np.zeros_like(s)
    points = np.stack([np.stack([s - half, s + half, s, tip_x], axis=1), np.stack([rail, rail, rail, tip_y], axis=1)],
                      axis=-1)  # fmt: skip
    reach = max(1.2 * pole_length, float(np.abs(s).max()) + 1.1 * pole_length)

    def decorate(ax: Any) -> None:
        ax.axhline(0.0, color="0.6", lw=1)
        ax.add_patch(Circle((0.0, pole_length), threshold, fill=False, color="r", ls="--", lw=0.8))

    return _animate(traj.t, points, path, box=(-reach, reach, -1.2 * pole_length, 1.2 * pole_length), fps=fps,
                    duration=duration, title=title, decorate=decorate, segments=((0, 1), (2, 3)))  # fmt: skip


def _animate(
    t: np.ndarray, points: np.ndarray, path: str | os.PathLike[str], *, box: tuple[float, float, float, float],
    fps: int, duration: float, title: str, goal: float | None = None, decorate: Any = None,
    segments: tuple[tuple[int, int], ...] | None = None,
) -> Path:  # fmt: skip
    """GIF of a linkage: ``points`` shape (N, P, 2) [m] at the times ``t`` (N,), drawn as one polyline through
    the P points (or as the given ``segments``, pairs of point indices), ``fps`` frames per second."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    dt = float(t[1] - t[0])
    stride = max(1, round(1.0 / (fps * dt)))
    frames = np.arange(0, min(len(t), round(duration / dt)), stride)
    fig, ax = plt.subplots(figsize=(4, 4))
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    ax.set_aspect("equal")
    if goal is not None:
        ax.axhline(goal, color="r", ls="--", lw=0.8)
    if decorate is not None:
        decorate(ax)
    pieces = segments if segments is not None else ((0, points.shape[1] - 1),)
    lines = [ax.plot([], [], "o-", lw=3, color="tab:blue")[0] for _ in pieces]
    label = ax.text(box[0] + 0.05 * (box[1] - box[0]), box[3] - 0.15 * (box[3] - box[2]), "")
    if title:
        ax.set_title(title, fontsize=9)

    def draw(k: int) -> tuple:  # type: ignore[type-arg]
        for line, (a, b) in zip(lines, pieces, strict=True):
            line.set_data(points[k, a : b + 1, 0], points[k, a : b + 1, 1])
        label.set_text(f"t = {t[k]:.2f} s")
        return (*lines, label)

    anim = FuncAnimation(fig, draw, frames=frames, blit=True)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # 80 dpi: 320 x 320 px, about half the bytes of the 100 dpi default (issue 21's reports/ budget)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=GIF_DPI)
    plt.close(fig)
    return path


def plot_cartpole_trajectory(
    traj: Trajectory, path: str | os.PathLike[str], *, pole_length: float, swingup_time: float,
    threshold: float = 0.1, title: str = "",
) -> Path:  # fmt: skip
    """Cart position, pole angle, force and the tip's distance to the upright tip against time, with the
    0.1 m threshold and the swing-up time marked (`workbench.suites.cartpole.protocol.SwingupResult`)."""
    from workbench.suites.cartpole.scores import tip_distance

    t = traj.t
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    axes[0].plot(t, traj.x[:, 0], label="s")
    axes[0].set_ylabel("cart s [m]")
    axes[1].plot(t, traj.x[:, 1], label="theta")
    axes[1].axhline(np.pi, color="k", ls="--", lw=0.8, label="upright (pi)")
    axes[1].set_ylabel("pole angle [rad]")
    axes[2].step(t, traj.u[:, 0], where="post", label="force")
    axes[2].set_ylabel("force [N]")
    axes[3].plot(t, tip_distance(traj.x, pole_length), label="tip distance to the upright tip")
    axes[3].axhline(threshold, color="r", ls="--", lw=0.8, label=f"threshold {threshold:g} m")
    axes[3].set_ylabel("distance [m]")
    axes[3].set_yscale("log")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        if np.isfinite(swingup_time):
            ax.axvline(swingup_time, color="tab:green", lw=1.0, label=f"swing-up time {swingup_time:.2f} s")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(title or ("swing-up time " + (f"{swingup_time:.2f} s" if np.isfinite(swingup_time)
                                                    else "inf (no swing-up)")))  # fmt: skip
    return _save(fig, path, dpi=110)


def plot_cartpole_robustness(
    runs: Mapping[int, list[dict[str, Any]]], path: str | os.PathLike[str], *,
    factors: Mapping[str, str], title: str = "",
) -> Path:  # fmt: skip
    """Success rate of each factor of our cart-pole robustness grid against its value, over seeds.

    ``runs``: per seed, the per-run dicts of `workbench.suites.cartpole.protocol.CartPoleRobustnessResult.to_json`
    (``test``, ``value``, ``success``); ``factors``: factor -> axis label, one panel each.
    """
    n = len(factors)
    cols = 4
    fig, axes = plt.subplots((n + cols - 1) // cols, cols, figsize=(15, 3.4 * ((n + cols - 1) // cols)),
                             squeeze=False)  # fmt: skip
    for ax, (factor, label) in zip(axes.ravel(), factors.items(), strict=False):
        _success_panel(ax, runs, factor, label)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return _save(fig, path, dpi=90)
