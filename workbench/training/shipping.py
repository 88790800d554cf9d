"""Ship a trained policy as package data: ``controllers/data/policies/<system>/<name>/``.

A shipped policy directory holds ``actor.npz`` (what the registered controller loads), the SB3 zip when there
is one (``model.zip``), the run's curve (PNG) and log (CSV), and a README with the exact command, seed,
steps and wall time. `ship_run` reads all of it from a run directory of ``workbench train sac`` or
``workbench finetune evolsac``.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from workbench.controllers.sac import DEFAULT_TORQUE, MLPActor, load_actor
from workbench.errors import ConfigError, DataFormatError
from workbench.training.runlog import read_rows

__all__ = ["POLICY_ROOT", "SHIPPABLE", "ship_run"]

#: Registered controllers that run a shipped policy, by the kind of run they come from.
SHIPPABLE = {"sac": "sac", "evolsac": "evolsac", "evolsac-robust": "evolsac"}

#: Where shipped policies live in the source tree.
POLICY_ROOT = Path(__file__).resolve().parents[2] / "controllers" / "data" / "policies"


def _rows(path: Path) -> list[dict[str, float]]:
    rows = read_rows(path)
    if not rows:
        raise DataFormatError(f"{path}: missing or empty (is this a run directory with a logged step?)")
    return rows


def _command(run: Path, command: str | None) -> str:
    if command:
        return command
    stored = run / "command.txt"
    if stored.is_file():
        return stored.read_text().strip()
    raise ConfigError(f"{run} has no command.txt: pass the exact command that made the run (--command)")


def _full_protocols(run: Path, key: str, value: int, actor: MLPActor) -> str:
    """The README row of the full-protocol scores of the shipped actor, if ``selection.csv`` holds them."""
    from workbench.training.selection import legacy_defaults

    own_torque = float(actor.metadata.get("torque", DEFAULT_TORQUE))
    scored = [{**legacy_defaults(own_torque), **r} for r in read_rows(run / "selection.csv")]
    # the leaderboard's protocol first: grid seed 0 and the actor's own torque limit as the plant's
    selected = sorted((r for r in scored if key in r and int(r[key]) == value),
                      key=lambda r: (r["seed"] != 0, r["plant_torque"] != own_torque))  # fmt: skip
    if not selected:
        return ""
    r = selected[0]
    return (f"| its full v2 protocols ({r['plant_torque']:g} Nm plant, grid seed {int(r['seed'])}): performance"
            f" / robustness / final | {r['performance']:.4f} / {r['robustness']:.4f} / {r['final']:.4f}"
            " (`selection.csv`) |\n")  # fmt: skip


def ship_run(
    run: str | os.PathLike[str],
    name: str,
    *,
    command: str | None = None,
    note: str | None = None,
    generation: int | None = None,
    transitions: int | None = None,
    root: Path = POLICY_ROOT,
) -> Path:
    """Copy the best policy of a run to ``root/<system>/<name>/`` with its README; returns the directory.

    ``note`` (e.g. a status: "interim, training continues") goes at the top of the README. ``generation``
    (fine-tuning runs) ships that generation's kept centre instead of the best-fitness one, e.g. the best
    final score of ``workbench finetune select``; its full-protocol scores go into the README. ``transitions``
    (SAC runs) likewise ships the actor and SB3 model the run kept at that evaluation.

    Raises
    ------
    ConfigError, DataFormatError
        Not a run directory, no best policy, no known command, or a name that is not a learned controller.
    """
    if name not in SHIPPABLE:
        raise ConfigError(f"--name must be one of {', '.join(SHIPPABLE)} (the registered learned controllers), "
                          f"got {name!r}")  # fmt: skip
    run = Path(run)
    try:
        return _ship(run, name, command, note, generation, transitions, root)
    except FileNotFoundError as exc:
        raise DataFormatError(f"{exc.filename}: missing from the run directory {run}") from None


def _ship(run: Path, name: str, command: str | None, note: str | None, generation: int | None,
          transitions: int | None, root: Path) -> Path:  # fmt: skip
    cfg_path = run / "config.json"
    if not cfg_path.is_file():
        raise ConfigError(f"{run}: no config.json, not a training or fine-tuning run")
    config = json.loads(cfg_path.read_text())
    kind = "sac" if "env" in config else "evolsac" if "popsize" in config else None
    if kind is None:
        raise ConfigError(f"{cfg_path}: neither a SAC nor an EvolSAC configuration")
    if SHIPPABLE[name] != kind:
        raise ConfigError(f"{run} is a {kind} run: it cannot be shipped as {name!r}")
    actor_path = run / "best" / "actor.npz"
    if generation is not None and kind != "evolsac":
        raise ConfigError(f"{run} is a SAC run: --generation applies to fine-tuning runs (use --transitions)")
    if transitions is not None and kind != "sac":
        raise ConfigError(f"{run} is a fine-tuning run: --transitions applies to SAC runs (use --generation)")
    key, wanted = ("generation", generation) if kind == "evolsac" else ("transitions", transitions)
    if wanted is not None:
        from workbench.training.selection import kept_centres

        kept = kept_centres(run)
        if wanted not in kept:
            raise ConfigError(f"{run} keeps no actor of {key} {wanted}; kept: "
                              f"{', '.join(map(str, kept)) or 'none'}")  # fmt: skip
        actor_path = kept[wanted]
    actor = load_actor(actor_path)
    if wanted is not None and actor.metadata.get(key) != wanted:
        raise ConfigError(f"{actor_path} no longer holds {key} {wanted} (the run is still going?); "
                          "ship a kept actor or stop the run first")  # fmt: skip
    cmd = _command(run, command)
    dest = root / (config["env"]["system"] if kind == "sac" else config["system"]) / name  # made once checked
    if kind == "sac":
        system = config["env"]["system"]
        rows = _rows(run / "evaluations.csv")
        if transitions is None:
            best = max(rows, key=lambda r: float(r["score"]))
            chosen = "the best of the run's periodic evaluations with the true v2 performance score"
            model_path = run / "best" / "model.zip"
        else:
            matching = [r for r in rows if int(float(r["transitions"])) == transitions]
            if not matching:
                raise DataFormatError(f"{run / 'evaluations.csv'}: no row for {transitions} transitions")
            best = matching[-1]
            chosen = f"the actor kept at {transitions:,} transitions, chosen by its scores on the full protocols"
            # a kept actor's zip beside it; best/ holds model.zip
            model_path = (
                run / "best" / "model.zip" if actor_path.parent.name == "best" else actor_path.with_suffix(".zip")
            )
        last, t_up = rows[-1], float(best["swingup_time"])
        full = _full_protocols(run, "transitions", int(float(best["transitions"])), actor)
        if not model_path.is_file():
            raise DataFormatError(f"{model_path}: missing from the run directory {run} (the SB3 zip of the actor)")
        dest.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(model_path, dest / "model.zip")
        from workbench.training.sac import _plot_curve as plot_learning

        plot_learning(rows, dest / "learning_curve.png",
                      f"SAC {system}")  # fmt: skip
        shutil.copyfile(run / "evaluations.csv", dest / "evaluations.csv")
        ends = "on a fall below the reward's line (reward -1) or" if config["env"].get("terminate_on_fall") else "only"
        drawn = {k: v for k, v in config["env"].get("randomize", {}).items() if v}
        randomized = ", ".join(f"{k} {v}" for k, v in drawn.items()) or "none"
        starts = (f"{config['env']['reset_near_top']} (noise {config['env']['top_noise']}) / "
                  f"{config['env'].get('reset_random', 0.0)}")  # fmt: skip
        text = f"""# SAC policy, {system}

`actor.npz`: the deterministic actor (tanh-squashed mean) exported from `model.zip` (stable-baselines3 SAC);
the registered `sac` controller runs it at every 2 ms step (spec 4.6). Selected as {chosen}
(`evaluations.csv`, `learning_curve.png`).

Made by (seed {config["seed"]}):

    {cmd}

| | |
|---|---|
| network | {config["net_arch"]}, {actor.n_parameters} actor parameters |
| environments / gradient steps per vector step | {config["n_envs"]} / {config["gradient_steps"]} |
| learning rate / batch / buffer | {config["learning_rate"]} / {config["batch_size"]} / {config["buffer_size"]} |
| input layer / discount | {config.get("features", "raw")} / {config.get("gamma", 0.99)} |
| starts near the upright / at random states | {starts} |
| episodes end | {ends} after {config["env"]["episode_time"]} s |
| disturbances drawn per episode (`Randomization`) | {randomized} |
| this policy | {int(float(best["transitions"])):,} transitions, {float(best["wall_time_s"]) / 3600:.2f} h of training |
| its v2 performance score (training evaluation) | {float(best["score"]):.4f} (swing-up {t_up:.3f} s) |
{full}| run so far | {int(float(last["transitions"])):,} transitions, {float(last["wall_time_s"]) / 3600:.2f} h |
"""
    else:
        system = config["system"]
        rows = _rows(run / "generations.csv")
        if generation is None and config.get("resample_conditions"):
            raise ConfigError(f"{run} drew its robust conditions afresh every generation: its centres' fitnesses "
                              "are not comparable; pick one with 'workbench finetune select' and ship it with "
                              "--generation")  # fmt: skip
        if generation is None:
            best = max(rows, key=lambda r: float(r["centre_fitness"]))
            chosen = "the centre of the search distribution with the best noiseless fitness"
        else:
            matching = [r for r in rows if int(r["generation"]) == generation]
            if not matching:
                raise DataFormatError(f"{run / 'generations.csv'}: no row for generation {generation}")
            best = matching[0]
            chosen = f"the centre of generation {generation}, chosen by its scores on the full protocols"
        last, fit = rows[-1], float(best["centre_fitness"])
        full = _full_protocols(run, "generation", int(float(best["generation"])), actor)
        start_kind = ("an earlier EvolSAC centre" if load_actor(run / "start_actor.npz").metadata.get("finetuned")
                      else "a SAC actor")  # fmt: skip
        dest.mkdir(parents=True, exist_ok=True)
        from workbench.training.evolsac import _plot_curve as plot_finetuning

        plot_finetuning(rows, dest / "finetuning_curve.png",
                        f"EvolSAC {system} ({config['objective']})")  # fmt: skip
        shutil.copyfile(run / "generations.csv", dest / "generations.csv")
        shutil.copyfile(run / "start_actor.npz", dest / "start_actor.npz")
        target = (
            "the v2 performance score"
            if config["objective"] == "performance"
            else f"the robust objective (mean of the v2 performance score and the success fraction over "
            f"{config['robust_conditions']} grid runs, "
            f"{'drawn afresh every generation' if config.get('resample_conditions') else 'a fixed sample'})"
        )
        text = f"""# EvolSAC policy, {system}

`actor.npz`: {start_kind} (`start_actor.npz`) fine-tuned by SNES (EvoTorch) directly on {target}; the
registered controller runs it deterministically at every 2 ms step. It is {chosen}
(`generations.csv`, `finetuning_curve.png`).

Made by (seed {config["seed"]}):

    {cmd}

| | |
|---|---|
| objective | {config["objective"]} (robust conditions: {config["robust_conditions"]}) |
| parameters optimised | {config["parameters"]} ({actor.n_parameters} actor parameters in all) |
| population / initial σ / action noise σ | {config["popsize"]} / {config["sigma"]} / {config["action_noise"]:.4f} |
| this policy | generation {int(float(best["generation"]))}, after {float(best["wall_time_s"]) / 60:.1f} min |
| its noiseless fitness (performance score) | {fit:.4f} ({float(best["centre_performance"]):.4f}) |
{full}| run | {int(float(last["generation"])) + 1} generations, {float(last["wall_time_s"]) / 60:.1f} min |
"""
    for extra in ("selection.csv", "selection.png"):  # never leave an earlier policy's selection behind
        if (run / extra).is_file():
            shutil.copyfile(run / extra, dest / extra)
        else:
            (dest / extra).unlink(missing_ok=True)
    if note:
        title, _, body = text.partition("\n\n")
        text = f"{title}\n\n**{note}**\n\n{body}"
    actor.save(dest / "actor.npz")  # the actor read (and checked) above, even if a running job rewrites the file
    (dest / "README.md").write_text(text)
    return dest
