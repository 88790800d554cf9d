"""Pick a fine-tuning run's centre by the leaderboard's own numbers, not by one rollout's fitness.

SNES keeps the centre with the best noiseless fitness, which is one performance rollout (and, with the robust
objective, a dozen grid runs). Pushing that rollout's score overfits it: from the 7.75 M pendubot SAC policy,
381 generations on the noiseless performance score raised the score from 0.471 to 0.620 but lowered the full
grid's robustness from 0.865 to 0.567, while generation 91 had 0.573 and 0.880. `select_centres` scores the
centres a run keeps (``centres/gNNNNN.npz``, see `workbench.training.evolsac.finetune_evolsac`) and its best
centre with the full v2 performance protocol and robustness grid, as `workbench compare` would, and appends
them to ``selection.csv`` (centres already there are not run again) with a plot, ``selection.png``.

SAC runs are selected the same way: `workbench.training.sac.train_sac` keeps the actor of every evaluation
(``centres/tNNNNNNNNNN.npz``, by transitions), whose single-rollout score jumps between checkpoints; their
``selection.csv`` is keyed by ``transitions`` instead of ``generation``.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from workbench.controllers.sac import DEFAULT_TORQUE, SACController, load_actor
from workbench.errors import ConfigError
from workbench.models.systems import get_system
from workbench.scores import final_score
from workbench.suites.v2.grid import TESTS, run_robustness
from workbench.suites.v2.performance import run_performance
from workbench.training.runlog import append_row, read_rows, save_figure, upgrade_log

__all__ = ["SELECTION_FIELDS", "best_selected", "kept_centres", "legacy_defaults", "run_key", "select_centres",
           "selection_fields"]  # fmt: skip

SELECTION_FIELDS = ["generation", "seed", "plant_torque", "performance", "swingup_time", "robustness", "final",
                    *TESTS]  # fmt: skip


def selection_fields(key: str) -> list[str]:
    """The columns of ``selection.csv`` for runs keyed by ``key`` (``generation`` or ``transitions``)."""
    return [key, *SELECTION_FIELDS[1:]]


def legacy_defaults(actor_torque: float) -> dict[str, float]:
    """What a selection.csv row written before rows recorded their protocol was scored with: the defaults,
    grid seed 0 and the plant torque of the run's actors (``actor_torque`` [Nm])."""
    return {"seed": 0.0, "plant_torque": float(actor_torque)}


_KEPT = {"generation": re.compile(r"^g(\d+)\.npz$"), "transitions": re.compile(r"^t(\d+)\.npz$")}


def run_key(run: str | os.PathLike[str]) -> tuple[str, str]:
    """``(system, key)`` of a run directory: key ``generation`` (``finetune evolsac``) or ``transitions``
    (``train sac``), by which its kept actors and ``selection.csv`` rows are known."""
    path = Path(run) / "config.json"
    try:
        config = json.loads(path.read_text())
        if "env" in config:
            return str(config["env"]["system"]), "transitions"
        return str(config["system"]), "generation"
    except FileNotFoundError:
        raise ConfigError(f"{run}: no config.json, not a training or fine-tuning run") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{path}: not a SAC or EvolSAC configuration ({exc})") from exc


def _best_key(run: Path, key: str) -> int | None:
    """The generation (transitions) of the run's ``best/actor.npz`` (-1 if unrecorded), None without one."""
    best = run / "best" / "actor.npz"
    return int(load_actor(best).metadata.get(key, -1)) if best.is_file() else None


def kept_centres(run: str | os.PathLike[str]) -> dict[int, Path]:
    """The actors a run keeps, by generation (``centres/gNNNNN.npz``, fine-tuning) or transitions
    (``centres/tNNNNNNNNNN.npz``, SAC), and its ``best/actor.npz``."""
    run = Path(run)
    _, key = run_key(run)
    pattern = _KEPT[key]
    found = {int(m.group(1)): p for p in sorted((run / "centres").glob("*.npz")) if (m := pattern.match(p.name))}
    best = _best_key(run, key)
    if best is not None:
        found.setdefault(best, run / "best" / "actor.npz")
    if not found:
        hint = "--keep-every" if key == "generation" else "an evaluation (--eval-every)"
        raise ConfigError(f"{run} holds no kept actors (run it with {hint} first)")
    return dict(sorted(found.items()))


def select_centres(
    run: str | os.PathLike[str],
    *,
    seed: int = 0,
    plant_torque: float | None = None,
    every: int = 1,
    since: int = 0,
    progress: Callable[[int, int, int], None] | None = None,
) -> list[dict[str, float]]:
    """Score the kept centres of ``run`` on the full v2 protocols; returns the rows of ``selection.csv`` scored
    with this ``seed`` and plant torque.

    Parameters
    ----------
    run : path
        A `finetune_evolsac` or `train_sac` output directory.
    seed : int
        Seed of the robustness grid (the leaderboard's: 0).
    plant_torque : float, optional
        Plant torque limit [Nm]; default the actor's action scale (3 Nm for the learned entries).
    every : int
        Score every ``every``-th kept centre (by generation or transitions, from the first), the last one and
        the run's best (``best/actor.npz``), e.g. a first coarse pass over a long run; a later call with a
        smaller ``every`` adds the rest.
    since : int
        Score only the kept centres from this generation (transitions) on, e.g. those a resumed run added; the
        run's best is scored all the same.
    progress : callable, optional
        ``progress(generation, done, total)`` over the centres to score (transitions for SAC runs).

    Returns
    -------
    list of dict
        One row per centre scored with this ``seed`` and plant torque (fields `selection_fields`), sorted by
        generation (transitions); ``final`` is the leaderboard's final score (mean of performance and
        robustness). Rows of other settings stay in ``selection.csv``.
    """
    run = Path(run)
    system, key = run_key(run)
    fields = selection_fields(key)
    path = run / "selection.csv"
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ConfigError(f"every must be a positive integer, got {every!r}")
    if isinstance(since, bool) or not isinstance(since, int) or since < 0:
        raise ConfigError(f"since must be a generation (transitions) >= 0, got {since!r}")
    centres = kept_centres(run)
    kept = [k for k, path in centres.items() if path.parent.name != "best" and k >= since]
    coarse = {k for i, k in enumerate(kept) if i % every == 0 or i == len(kept) - 1}
    best_key = _best_key(run, key)  # its generation (transitions) may also be kept under centres/
    centres = {k: p for k, p in centres.items() if k in coarse or k == best_key or p.parent.name == "best"}
    # every centre of a run has its start actor's action scale
    own_torque = float(load_actor(next(iter(centres.values()))).metadata.get("torque", DEFAULT_TORQUE))
    torque = own_torque if plant_torque is None else float(plant_torque)
    target = get_system(system)

    def same_protocol(r: dict[str, float]) -> bool:
        return int(r["seed"]) == seed and r["plant_torque"] == torque

    done = {int(r[key]) for r in upgrade_log(path, fields, legacy_defaults(own_torque)) if same_protocol(r)}
    todo = [(g, p) for g, p in centres.items() if g not in done]
    for i, (listed, centre) in enumerate(todo):
        if progress is not None:
            progress(listed, i, len(todo))
        actor = load_actor(centre)
        # a running job rewrites best/actor.npz: the generation is the one read, not the one listed
        g = int(actor.metadata.get(key, listed))
        if g != listed and (g in done or centre.parent.name != "best"):
            continue
        done.add(g)
        controller = SACController(actor, system)
        perf = run_performance(controller, target, bound=torque).criteria
        rob = run_robustness(controller, target, seed=seed, bound=torque).scores
        row: dict[str, Any] = {key: g, "seed": seed, "plant_torque": torque, "performance": perf.score,
                               "swingup_time": perf.swingup_time, "robustness": rob.overall,
                               "final": final_score(perf.score, rob.overall),
                               **{t: getattr(rob, t) for t in TESTS}}  # fmt: skip
        append_row(path, fields, row)
    if progress is not None and todo:
        progress(-1, len(todo), len(todo))
    rows = sorted((r for r in read_rows(path) if same_protocol(r)), key=lambda r: r[key])
    _plot(rows, key, run / "selection.png", f"{run.name}: kept actors on the full v2 protocols ({torque:g} Nm plant, "
          f"grid seed {seed})")  # fmt: skip
    return rows


def best_selected(rows: list[dict[str, float]], key: str = "generation") -> dict[str, float]:
    """The row with the highest final score (the earliest ``key``, generation or transitions, on ties)."""
    if not rows:
        raise ConfigError("no scored centres")
    return max(rows, key=lambda r: (r["final"], -r[key]))


def _plot(rows: list[dict[str, float]], key: str, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = [r[key] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    for score, colour in (("performance", "tab:blue"), ("robustness", "tab:green"), ("final", "tab:red")):
        ax.plot(g, [r[score] for r in rows], "o-", label=score, color=colour, lw=2 if score == "final" else 1)
    ax.set_xlabel(key)
    ax.set_ylabel("v2 score")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    save_figure(fig, path)
