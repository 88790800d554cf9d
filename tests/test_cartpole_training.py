"""The cart-pole learning pipeline: environment, policy controller, RL and SNES through the CLI, the paper's table."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench.controllers.cartpole_policy import (
    SHIPPED_POLICIES,
    CartPolePolicy,
    CartPolePopulationController,
    MissingPolicyError,
    cartpole_observation,
    load_cartpole_policy,
    shipped_cartpole_policy,
)
from workbench.controllers.evolsac import ActorLayout, ActorPopulation
from workbench.controllers.sac import MLPActor, load_actor
from workbench.controllers.trajectory import OpenLoop
from workbench.models.errors import ConfigError, DataFormatError
from workbench.models.systems import get_system
from workbench.simulator import Scenario, SimulationConfig, simulate
from workbench.statistics import parse_seeds
from workbench.suites.cartpole.scores import tip_distance, tip_reward
from workbench.training.cartpole_env import CartPoleEnvConfig, CartPoleVecEnv
from workbench.training.cartpole_fitness import TIE_CLIP, TIE_WEIGHT, CartPoleFitness, swingup_times
from workbench.training.cartpole_paper import Bound, build_table, table_markdown
from workbench.training.evolsac import EvolSACConfig

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = get_system("cartpole").nominal_parameters()


def tiny_actor(seed=0, hidden=8, **meta):
    rng = np.random.default_rng(seed)
    shapes = [(hidden, 5), (hidden, hidden), (1, hidden)]
    weights = tuple(rng.normal(0, 0.5, s).astype(np.float32) for s in shapes)
    biases = tuple(rng.normal(0, 0.1, s[0]).astype(np.float32) for s in shapes)
    return MLPActor(weights, biases, {"system": "cartpole", "force": 2.5, "inputs": 5, **meta})


def test_observation_of_known_states():
    x = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, np.pi, -2.5, 5.0], [-0.5, np.pi / 2, 5.0, -10.0]])
    np.testing.assert_allclose(
        cartpole_observation(x),
        [[0, 1, 0, 0, 0], [0.5, -1, 0, -0.5, 0.5], [-0.25, 0, 1, 1, -1]],
        atol=1e-7,
    )
    with pytest.raises(ConfigError, match="shape"):
        cartpole_observation(np.zeros((2, 5)))


def test_env_reward_is_the_tip_reward_of_the_next_state_on_known_states():
    env = CartPoleVecEnv(CartPoleEnvConfig(start_noise=(0, 0, 0, 0)), 3, seed=0)
    env.reset()
    # hanging at rest, upright at rest (both equilibria under zero force), and a pole on its side
    env._core.x[:] = [[0.0, 0.0, 0.0, 0.0], [0.0, np.pi, 0.0, 0.0], [0.3, np.pi / 2, 0.0, 0.0]]
    _, reward, _, _ = env.step(np.zeros(3))
    np.testing.assert_allclose(reward[:2], [-2 * NOMINAL.L, 0.0], atol=1e-6)
    np.testing.assert_allclose(reward, tip_reward(env._core.x, NOMINAL.L), rtol=1e-6)
    assert reward[2] > -2 * NOMINAL.L


def test_env_steps_the_simulators_plant_and_truncates_at_three_seconds():
    forces = 2.5 * np.sin(np.arange(300) * 0.07) + 1.0  # some steps beyond the bound: the plant clips them
    env = CartPoleVecEnv(CartPoleEnvConfig(start_noise=(0, 0, 0, 0)), 1, seed=0)
    env.reset()
    states = []
    for k, f in enumerate(forces):
        _, _, done, infos = env.step(np.array([f / 2.5]))
        states.append(env._core.x[0].copy() if not done[0] else None)
        if k < 299:
            assert not done[0]
    assert done[0] and infos[0]["TimeLimit.truncated"]
    run = simulate(OpenLoop(np.clip(forces, -2.5, 2.5), 0.01), Scenario(plant=NOMINAL),
                   config=SimulationConfig(dt=0.01, t_final=3.0))  # fmt: skip
    np.testing.assert_allclose(np.array(states[:299]), run.x[0, 1:300], rtol=0, atol=1e-12)


def test_start_noise_is_seeded():
    a = CartPoleVecEnv(CartPoleEnvConfig(), 4, seed=3).reset()
    b = CartPoleVecEnv(CartPoleEnvConfig(), 4, seed=3).reset()
    c = CartPoleVecEnv(CartPoleEnvConfig(), 4, seed=4).reset()
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.abs(a - cartpole_observation(np.zeros((4, 4)))).max() < 0.1


def test_policy_controller_loads_an_exported_actor_and_bounds_the_force(tmp_path):
    actor = tiny_actor()
    path = actor.save(tmp_path / "policy.npz")
    controller = load_cartpole_policy(path)
    x = np.random.default_rng(1).normal(size=(6, 4))
    u = controller.get_control_output_batch(x, 0.0, np.arange(6))
    assert u.shape == (6, 1) and np.all(np.abs(u) <= 2.5)
    np.testing.assert_allclose(u[:, 0], 2.5 * actor(cartpole_observation(x)), rtol=1e-6)
    controller.reset()
    np.testing.assert_allclose(controller.get_control_output(x[0], 0.0), u[0], rtol=1e-6)
    with pytest.raises(DataFormatError, match="cartpole"):
        CartPolePolicy(MLPActor(actor.weights, actor.biases, {**actor.metadata, "system": "acrobot"}))


def test_shipped_factories_name_the_missing_file_and_load_an_existing_one(tmp_path):
    for factory, file in SHIPPED_POLICIES.items():
        with pytest.raises(MissingPolicyError, match=file) as info:
            shipped_cartpole_policy(factory, "cartpole", directory=tmp_path)
        assert "workbench train cartpole-paper" in str(info.value)
    tiny_actor().save(tmp_path / "sac-snes.npz")
    controller = shipped_cartpole_policy("cartpole_sac_snes", "cartpole", directory=tmp_path)
    assert isinstance(controller, CartPolePolicy)
    with pytest.raises(ConfigError, match="cart-pole"):
        shipped_cartpole_policy("cartpole_sac", "acrobot", directory=tmp_path)


def test_population_fitness_equals_each_actor_alone():
    base = tiny_actor(seed=2)
    layout = ActorLayout(base, "all")
    flat = layout.flatten()[None, :] + np.random.default_rng(0).normal(0, 0.3, (3, layout.size)).astype(np.float32)
    fitness = CartPoleFitness(layout)
    together = fitness.swingup_times(flat)
    alone = [fitness.swingup_times(f[None, :])[0] for f in flat]
    np.testing.assert_array_equal(together, alone)
    np.testing.assert_array_equal(fitness(flat), -together)
    population = CartPolePopulationController(ActorPopulation(layout, flat), force=2.5)
    x = np.zeros((3, 4))
    u = population.get_control_output_batch(x, 0.0, np.arange(3))
    for c in range(3):
        np.testing.assert_allclose(u[c], 2.5 * layout.actor(flat[c])(cartpole_observation(x[:1])), rtol=1e-6)
    with pytest.raises(ConfigError, match="action_noise"):
        fitness.evaluate(flat, generation=0, action_noise=0.1)


def test_tie_broken_fitness_orders_equal_times_by_distance_and_never_reorders_times():
    """The tie-break moves a fitness by less than one 0.05 s step of the grid, and orders equal times by the
    run's mean tip distance (hand-checked on the candidates' own rollouts)."""
    base = tiny_actor(seed=2)
    layout = ActorLayout(base, "all")
    flat = layout.flatten()[None, :] + np.random.default_rng(0).normal(0, 0.3, (4, layout.size)).astype(np.float32)
    plain, tied = CartPoleFitness(layout), CartPoleFitness(layout, tie_break=True)
    times = plain.swingup_times(flat)
    shift = -tied(flat) - times
    assert np.all(shift >= 0) and np.all(shift <= TIE_WEIGHT * TIE_CLIP + 1e-12) and TIE_WEIGHT * TIE_CLIP < 0.05
    distance = np.array([tip_distance(tied._rollouts(f[None, :]).x[0], NOMINAL.L).mean() for f in flat])
    np.testing.assert_allclose(shift, TIE_WEIGHT * np.minimum(distance, TIE_CLIP), rtol=1e-12)
    result = tied.evaluate(flat, generation=0)
    np.testing.assert_array_equal(result.performance, times)
    with pytest.raises(ConfigError, match="cart-pole"):
        EvolSACConfig(system="acrobot", objective="tiebreak")


def test_swingup_times_of_a_run_that_never_swings_up_is_the_horizon():
    config = SimulationConfig(dt=0.01, t_final=3.0)
    run = simulate(OpenLoop(np.zeros(300), 0.01), Scenario(plant=NOMINAL), config=config)
    assert swingup_times(run).tolist() == [3.0]


def cli(*args):
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return proc


@pytest.mark.parametrize("algorithm", ["sac", "td3"])
def test_smoke_rl_training_through_the_cli_saves_loadable_policies_and_resumes(tmp_path, algorithm):
    out = tmp_path / algorithm
    args = ["train", "rl", "--algorithm", algorithm, "--episodes", "2", "--out", str(out), "--save-at", "1,2",
            "--n-envs", "4", "--learning-starts", "200", "--eval-every", "300",
            "--checkpoint-every", "300"]  # fmt: skip
    cli(*args)
    for episode in (1, 2):
        actor = load_actor(out / "policies" / f"e{episode:05d}.npz")
        assert actor.metadata["algorithm"] == algorithm and actor.metadata["episodes"] == episode
        load_cartpole_policy(out / "policies" / f"e{episode:05d}.npz")
    rows = (out / "evaluations.csv").read_text().splitlines()
    assert rows[0].startswith("transitions,episodes") and len(rows) == 3
    cli(*[a if a != "2" else "3" for a in args], "--resume")  # the same run, to episode 3
    assert len((out / "evaluations.csv").read_text().splitlines()) == 4
    assert json.loads((out / "config.json").read_text())["timesteps"] == 900


def test_snes_fine_tuning_through_the_cli_resumes_and_writes_the_table(tmp_path):
    out = tmp_path / "paper"
    common = ["train", "cartpole-paper", "--out", str(out), "--seeds", "0", "--algorithms", "sac", "--popsize", "4",
              "--snes-episode", "1", "--final-episode", "2", "--n-envs", "4", "--learning-starts", "200",
              "--eval-every", "300"]  # fmt: skip
    cli(*common, "--stages", "rl,snes", "--generations", "2")
    generations = out / "sac-s0" / "snes" / "generations.csv"
    assert [r.split(",")[0] for r in generations.read_text().splitlines()[1:]] == ["0", "1"]
    cli(*common, "--stages", "snes,continued", "--generations", "3", "--resume", "--report", str(tmp_path / "rep"))
    assert [r.split(",")[0] for r in generations.read_text().splitlines()[1:]] == ["0", "1", "2"]
    assert (out / "sac-s0" / "rl" / "policies" / "e00002.npz").is_file()
    table = json.loads((tmp_path / "rep" / "table.json").read_text())
    assert [r["method"] for r in table["rows"]] == ["SAC", "SAC+SNES", "SAC continued"]
    assert all(r["n"] == 1 for r in table["rows"]) and (tmp_path / "rep" / "figure.png").stat().st_size > 0
    again = subprocess.run([sys.executable, "-m", "workbench.cli", *common], capture_output=True, text=True,
                           cwd=ROOT, timeout=600)  # fmt: skip
    assert again.returncode != 0 and "--resume" in again.stderr and "Traceback" not in again.stderr


def test_table_builder_on_a_hand_made_result_set():
    def agent(algorithm, seed, rl, snes, continued):
        return {"algorithm": algorithm, "seed": seed, "rl": rl, "snes": snes, "continued": continued,
                "curve": ([], []), "snes_curve": ([], [])}  # fmt: skip

    results = {
        "sac-s0": agent("sac", 0, 2.0, 1.5, 1.8), "sac-s1": agent("sac", 1, 3.0, 1.5, np.nan),
        "td3-s0": agent("td3", 0, 3.0, 3.0, 2.0),
    }  # fmt: skip
    table = build_table(results, Bound(t_star=1.615, score=1.45))
    rows = {r["method"]: r for r in table["rows"]}
    assert rows["SAC"]["mean"] == pytest.approx(2.5) and rows["SAC"]["std"] == pytest.approx(0.5)
    assert rows["SAC+SNES"]["mean"] == pytest.approx(1.5) and rows["SAC+SNES"]["over_bound"] == pytest.approx(
        1.5 / 1.45
    )
    assert rows["SAC continued"]["n"] == 1 and rows["SAC continued"]["mean"] == pytest.approx(1.8)
    assert rows["TD3+SNES"]["paper"] == 1.345
    assert table["snes_reduction"]["SAC"]["percent"] == pytest.approx(40.0)
    assert table["snes_reduction"]["TD3"]["percent"] == pytest.approx(0.0)
    assert table["snes_reduction"]["SAC"]["paper"] == pytest.approx(100 * (1 - 1.135 / 2.085))
    md = table_markdown(table)
    assert "| SAC+SNES | 2 | 2 | 1.500 ± 0.000 | 1.135 | 1.03 |" in md and "40.0 %" in md
    assert "| SAC | 2 | 1 | 2.500 ± 0.500 |" in md  # seed 1's 3.0 s is the horizon: no swing-up
    assert "last policy" not in md


def test_the_paper_config_names_its_rl_policy():
    from workbench.training.cartpole_paper import PaperConfig

    assert PaperConfig().rl_policy == "last"
    with pytest.raises(ConfigError, match="rl_policy"):
        PaperConfig(rl_policy="median")
    stored = PaperConfig(rl_policy="best").to_json()
    assert PaperConfig.from_json(stored).rl_policy == "best"
    del stored["rl_policy"]  # an experiment stored before the option: its last policies
    assert PaperConfig.from_json(stored).rl_policy == "last"


def test_a_resumed_experiment_keeps_every_invocations_agents(tmp_path):
    """Two partial invocations (one algorithm, other seeds each): experiment.json names the union, so the report
    sees every agent."""
    from dataclasses import replace

    from workbench.training.cartpole_paper import PaperConfig, run_experiment

    base = PaperConfig(seeds=(0, 1), algorithms=("td3",))
    run_experiment(base, tmp_path, resume=True, stages=(), log=None)
    run_experiment(replace(base, seeds=(4,), algorithms=("sac",), generations=7), tmp_path, resume=True, stages=(),
                   log=None)  # fmt: skip
    stored = PaperConfig.from_json(json.loads((tmp_path / "experiment.json").read_text()))
    assert stored.seeds == (0, 1, 4) and stored.algorithms == ("sac", "td3") and stored.generations == 7


def test_table_with_the_best_evaluated_policy_shows_the_last_policy_too():
    agent = {"algorithm": "sac", "seed": 0, "rl": 1.6, "snes": 1.1, "continued": 1.5, "rl_last": 3.0,
             "continued_last": 2.0, "curve": ([], []), "snes_curve": ([], [])}  # fmt: skip
    table = build_table({"sac-s0": agent}, Bound(t_star=1.2, score=1.1), rl_policy="best")
    rows = {r["method"]: r for r in table["rows"]}
    assert rows["SAC"]["swung_up"] == 1 and rows["SAC, last policy"]["swung_up"] == 0
    assert rows["SAC, last policy"]["paper"] is None and rows["SAC continued, last policy"]["mean"] == 2.0
    md = table_markdown(table)
    assert "| SAC, last policy | 1 | 0 | 3.000 ± 0.000 | - |" in md and "best evaluated policy" in md


def test_the_cli_parses_episodes_and_seeds_with_the_seed_parser():
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert parse_seeds("0-1,7", "episodes") == (0, 1, 7)
    with pytest.raises(ConfigError, match="episodes must look like .*0-4"):
        parse_seeds("a", "episodes")


def test_snes_keeps_its_best_candidate_on_the_deterministic_cartpole_fitness(tmp_path):
    """From the shipped episode-1000 TD3 policy (which never swings up), a few generations hold candidates that do:
    the kept actor is the best one the log shows, centre or candidate, and scores what the log says."""
    from workbench.controllers.cartpole_policy import shipped_cartpole_path
    from workbench.training.cartpole_fitness import evaluate_cartpole_actor
    from workbench.training.evolsac import EvolSACConfig, finetune_evolsac
    from workbench.training.runlog import read_rows

    start = shipped_cartpole_path("td3.npz")
    config = EvolSACConfig(system="cartpole", generations=12, popsize=40, sigma=0.02, action_noise=0.0, seed=0)
    best = load_actor(finetune_evolsac(config, start, tmp_path, progress_bar=False, log=None, keep_every=0))
    rows = read_rows(tmp_path / "generations.csv")
    logged = max(max(r["best"], r["centre_fitness"]) for r in rows)
    assert evaluate_cartpole_actor(best) == pytest.approx(-logged, abs=1e-6)  # the population fitness is float32
    if logged > max(r["centre_fitness"] for r in rows):
        assert best.metadata["candidate"] is True
    with pytest.raises(ConfigError, match="action_noise"):
        finetune_evolsac(EvolSACConfig(system="cartpole", generations=1, popsize=4, action_noise=0.1), start,
                         tmp_path / "noisy", progress_bar=False, log=None)  # fmt: skip
