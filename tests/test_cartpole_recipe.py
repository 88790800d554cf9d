"""Issue 34: the cart-pole learning pipeline on a named plant (the calibrated ``barto1983_seventh``) with random
starts, through the CLI (tiny smoke runs) and the fitness."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench.controllers.cartpole_policy import CartPolePolicy
from workbench.controllers.evolsac import ActorLayout
from workbench.controllers.sac import MLPActor, load_actor
from workbench.models.errors import ConfigError, DataFormatError
from workbench.training.cartpole_fitness import CartPoleFitness, evaluate_cartpole_actor, protocol_runs
from workbench.training.evolsac import EvolSACConfig

ROOT = Path(__file__).resolve().parents[1]
CALIBRATED = "barto1983_seventh"


def cli(*args):
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return proc


def swinging_actor(seed):
    """A small random actor (it pumps the pole, so its runs differ between plants)."""
    rng = np.random.default_rng(seed)
    shapes = [(8, 5), (8, 8), (1, 8)]
    weights = tuple(rng.normal(0, 1.5, s).astype(np.float32) for s in shapes)
    biases = tuple(rng.normal(0, 0.1, s[0]).astype(np.float32) for s in shapes)
    return MLPActor(weights, biases, {"system": "cartpole", "force": 2.5, "inputs": 5})


def test_rl_recipe_options_reach_the_run_through_the_cli(tmp_path):
    out = tmp_path / "rl"
    cli("train", "rl", "--episodes", "1", "--out", str(out), "--save-at", "1", "--n-envs", "4",
        "--learning-starts", "200", "--eval-every", "300", "--checkpoint-every", "300", "--plant", CALIBRATED,
        "--reset-random", "0.5", "--gamma", "0.995", "--net-arch", "32,32")  # fmt: skip
    config = json.loads((out / "config.json").read_text())
    assert config["env"]["plant"] == CALIBRATED and config["env"]["reset_random"] == 0.5
    assert config["gamma"] == 0.995 and config["net_arch"] == [32, 32]
    actor = load_actor(out / "policies" / "e00001.npz")
    assert actor.weights[0].shape == (32, 5)
    row = (out / "evaluations.csv").read_text().splitlines()[1].split(",")
    assert float(row[3]) == evaluate_cartpole_actor(actor, CALIBRATED)


def test_paper_experiment_on_the_calibrated_plant_through_the_cli(tmp_path):
    """Every stage runs on the named plant: the SNES config carries it, and the report's bound is that plant's
    limit of the score (1.10 s, not the nominal plant's 1.40 s)."""
    out = tmp_path / "paper"
    cli("train", "cartpole-paper", "--out", str(out), "--seeds", "0", "--algorithms", "sac", "--popsize", "4",
        "--snes-episode", "1", "--final-episode", "2", "--n-envs", "4", "--learning-starts", "200",
        "--eval-every", "300", "--generations", "2", "--plant", CALIBRATED, "--reset-random", "0.5",
        "--gamma", "0.995", "--rl-policy", "best", "--report", str(tmp_path / "rep"))  # fmt: skip
    assert json.loads((out / "sac-s0" / "snes" / "config.json").read_text())["plant"] == CALIBRATED
    rl = json.loads((out / "sac-s0" / "rl" / "config.json").read_text())
    assert rl["env"]["reset_random"] == 0.5 and rl["gamma"] == 0.995
    assert json.loads((out / "bound.json").read_text())["score"] == pytest.approx(1.10, abs=1e-9)
    table = json.loads((tmp_path / "rep" / "table.json").read_text())
    assert table["rl_policy"] == "best" and "SAC, last policy" in [r["method"] for r in table["rows"]]
    kept = sorted(p.name for p in (out / "sac-s0" / "rl" / "evaluated").iterdir())
    assert kept == ["t0000000300.npz", "t0000000600.npz"]  # every evaluation's actor, to episode 2


def test_best_evaluated_takes_the_shortest_swing_up_up_to_the_mark_and_the_latest_of_equals(tmp_path):
    from workbench.training.cartpole_rl import best_evaluated, evaluated_path
    from workbench.training.runlog import append_row

    fields = ["transitions", "episodes", "wall_time_s", "swingup_time", "mean_episode_return"]
    for n, t in ((300, 3.0), (600, 1.8), (900, 2.2), (1200, 1.8), (1500, 1.2)):
        append_row(tmp_path / "evaluations.csv", fields, {"transitions": n, "episodes": n / 300, "wall_time_s": 0,
                                                          "swingup_time": t, "mean_episode_return": -1})  # fmt: skip
        swinging_actor(n).save(evaluated_path(tmp_path, n))
    path, row = best_evaluated(tmp_path, 1200)
    assert path == evaluated_path(tmp_path, 1200) and row["swingup_time"] == 1.8
    assert best_evaluated(tmp_path, 300)[0] == evaluated_path(tmp_path, 300)  # none swung up: the mark's own
    assert best_evaluated(tmp_path, 1500)[1]["transitions"] == 1500
    evaluated_path(tmp_path, 1500).unlink()
    with pytest.raises(DataFormatError, match="not kept"):
        best_evaluated(tmp_path, 1500)
    with pytest.raises(DataFormatError, match="no evaluation"):
        best_evaluated(tmp_path, 100)


def test_fitness_runs_on_its_plant():
    """The population fitness on a named plant runs each actor as its own protocol run there, which is not the
    nominal plant's run."""
    actors = [swinging_actor(s) for s in range(3)]
    layout = ActorLayout(actors[0], "all")
    flat = np.stack([layout.flatten(a) for a in actors])
    calibrated = CartPoleFitness(layout, plant=CALIBRATED)._rollouts(flat).x
    for c, actor in enumerate(actors):
        alone = protocol_runs(CartPolePolicy(actor), 1, CALIBRATED).x[0]
        np.testing.assert_allclose(calibrated[c], alone, rtol=1e-6, atol=1e-6)
    nominal = CartPoleFitness(layout)._rollouts(flat).x
    assert np.abs(calibrated - nominal).max() > 1e-2


def test_plant_is_the_cartpoles_option():
    with pytest.raises(ConfigError, match="plant"):
        EvolSACConfig(system="acrobot", plant=CALIBRATED)
    assert EvolSACConfig(system="cartpole", plant=CALIBRATED).plant == CALIBRATED
