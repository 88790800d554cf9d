"""Issue 34, item 2: learning curves and probes of the diagnostic RL agents on the calibrated cart-pole.

Reads diagnostic runs of ``workbench train rl`` (each an output directory with ``evaluations.csv`` and
``policies/e01000.npz``) and writes, under ``--out``:

- ``curves.csv``: run label, episodes, evaluated swing-up time [s] (3 s: never up) and mean training-episode
  return, wall time [s];
- ``curves.png``: both against the episodes, one line per run;
- ``probes.csv``: per run's saved policy, the swing-up time from hanging; the time from the upright at rest
  over the origin (0.0: it holds the tip in the ball from the start; 3.0: it does not), with that run's largest
  pole angle error [rad] (small: it balances the pole) and cart excursion [m] (large: the cart drifts out of the
  ball while balancing); from hanging, the closest the tip came to the upright tip [m] and the cart's largest
  excursion [m]. A run without that policy yet (still going) is probed at its last checkpoint;
- ``provenance.json``: this command, each run's training command, package versions and git commit.

Usage: ``python -m benchmarks.cartpole_rl_diagnosis --plant barto1983_seventh --out reports/cartpole/rl-diagnosis
LABEL=RUN_DIR ...``.
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
from pathlib import Path

import numpy as np

from workbench.controllers.cartpole_policy import CartPolePolicy
from workbench.controllers.sac import load_actor
from workbench.models.systems import get_system
from workbench.provenance import provenance
from workbench.simulator import Scenario, SimulationConfig, simulate
from workbench.suites.cartpole.scores import tip_distance
from workbench.training.cartpole_env import cartpole_plant
from workbench.training.cartpole_fitness import swingup_times
from workbench.training.runlog import read_rows

__all__ = ["main", "probe_policy"]

UPRIGHT = (0.0, np.pi, 0.0, 0.0)


def probe_policy(path: Path, plant: str | None) -> dict[str, float]:
    """The probes of one saved actor ``path`` on the parameter set ``plant`` (see the module docstring)."""
    system, params = get_system("cartpole"), cartpole_plant(plant)
    config = SimulationConfig(dt=system.dt, t_final=system.horizon)
    scenario = Scenario(plant=params, label="probe")
    policy = CartPolePolicy(load_actor(path))
    runs = simulate(policy, [scenario, scenario], config=config, x0=np.array([(0.0,) * 4, UPRIGHT]))
    times = swingup_times(runs, plant=plant)
    hanging, upright = runs.x[0], runs.x[1]
    return {"swingup_from_hanging": float(times[0]), "swingup_from_upright": float(times[1]),
            "upright_pole_error": float(np.nanmax(np.abs(upright[:, 1] - np.pi))),
            "upright_cart_excursion": float(np.nanmax(np.abs(upright[:, 0]))),
            "closest_tip_distance": float(np.nanmin(tip_distance(hanging, params.L))),
            "largest_cart_excursion": float(np.nanmax(np.abs(hanging[:, 0])))}  # fmt: skip


def _probe_latest(run: Path, plant: str | None) -> tuple[int, dict[str, float]]:
    """The episode and the probes of a run's last checkpoint (a run still going)."""
    import shutil
    import tempfile

    from workbench.training.cartpole_rl import EPISODE_STEPS, RLConfig, export_rl_actor, load_rl

    config = RLConfig.from_json(json.loads((run / "config.json").read_text()))
    with tempfile.TemporaryDirectory() as tmp:  # a copy: the running job replaces the file atomically
        shutil.copy(run / "checkpoints" / "latest.zip", Path(tmp) / "latest.zip")
        model = load_rl(Path(tmp) / "latest.zip", config.algorithm)
        export_rl_actor(model, config).save(Path(tmp) / "actor.npz")
        return int(model.num_timesteps // EPISODE_STEPS), probe_policy(Path(tmp) / "actor.npz", plant)


def _plot(rows: list[dict[str, object]], path: Path, limit: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, constrained_layout=True)
    for label in dict.fromkeys(str(r["run"]) for r in rows):
        mine = [r for r in rows if r["run"] == label]
        episodes = [float(r["episodes"]) for r in mine]  # type: ignore[arg-type]
        ax[0].plot(episodes, [float(r["swingup_time"]) for r in mine], "o-", ms=2, label=label)  # type: ignore[arg-type]
        ax[1].plot(episodes, [float(r["mean_episode_return"]) for r in mine], "-", label=label)  # type: ignore[arg-type]
    ax[0].axhline(limit, color="k", ls="--", lw=0.8, label=f"limit of the score {limit:.2f} s")
    ax[0].set_ylim(limit - 0.1, 3.05)
    ax[0].set_ylabel("evaluated swing-up time [s]")
    ax[1].set_ylabel("mean training return")
    ax[1].set_xlabel("episodes")
    ax[0].legend(fontsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="LABEL=RUN_DIR")
    parser.add_argument("--plant", default="barto1983_seventh")
    parser.add_argument("--limit", type=float, default=1.10, help="the plant's limit of the score [s], drawn")
    parser.add_argument("--episode", type=int, default=1000, help="episode of the saved policy to probe")
    parser.add_argument("--out", type=Path, default=Path("reports/cartpole/rl-diagnosis"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    curves: list[dict[str, object]] = []
    probes: list[dict[str, object]] = []
    for item in args.runs:
        label, _, folder = item.partition("=")
        run = Path(folder)
        for row in read_rows(run / "evaluations.csv"):
            curves.append({"run": label, "episodes": row["episodes"], "swingup_time": row["swingup_time"],
                           "mean_episode_return": round(float(row["mean_episode_return"]), 2),
                           "wall_time_s": round(float(row["wall_time_s"]), 1)})  # fmt: skip
        policy = run / "policies" / f"e{args.episode:05d}.npz"
        if policy.is_file():
            probes.append({"run": label, "episode": args.episode, **probe_policy(policy, args.plant)})
        elif (run / "checkpoints" / "latest.zip").is_file():  # a run still going: its last checkpoint
            episode, probed = _probe_latest(run, args.plant)
            probes.append({"run": label, "episode": episode, **probed})
    for name, rows in (("curves.csv", curves), ("probes.csv", probes)):
        if rows:
            with (args.out / name).open("w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
                writer.writeheader()
                writer.writerows(rows)
    if curves:
        _plot(curves, args.out / "curves.png", args.limit)
    runs = {label: (Path(folder) / "command.txt").read_text().strip() if (Path(folder) / "command.txt").is_file()
            else None for label, _, folder in (item.partition("=") for item in args.runs)}  # fmt: skip
    record = {"command": "python -m benchmarks.cartpole_rl_diagnosis " + shlex.join(argv or sys.argv[1:]),
              "runs": runs, "provenance": provenance()}  # fmt: skip
    (args.out / "provenance.json").write_text(json.dumps(record, indent=1))
    for probe in probes:
        print(probe)


if __name__ == "__main__":
    main()
