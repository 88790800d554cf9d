"""The Gymnasium environment, the batched VecEnv, the surrogate reward, SAC smoke training and policy files."""

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import workbench.training  # noqa: F401 - registers the environments
from workbench.controllers.sac import SACController, load_actor, load_policy, normalize_observation
from workbench.errors import ConfigError, DataFormatError
from workbench.models.double_pendulum.parameters import load_parameters
from workbench.models.systems import get_system
from workbench.simulator import Scenario, SimulationConfig, simulate
from workbench.training.env import DoublePendulumVecEnv, EnvConfig, _BatchCore
from workbench.training.runlog import read_rows

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("env_id", ["workbench/Acrobot-v0", "workbench/Pendubot-v0"])
def test_gymnasium_api(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs, [-1.0, -1.0, 0.0, 0.0])  # hanging
    steps = 0
    truncated = False
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert not terminated and np.isfinite(reward)
        steps += 1
    assert steps == 1000  # 10 s at dt 0.01


class _Hold:
    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def reset(self):
        pass

    def get_control_output(self, x, t):
        return self.u


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_env_dynamics_equal_the_simulator(system):
    env = gym.make(f"workbench/{system.capitalize()}-v0").unwrapped
    env.reset(seed=0)
    joint = 1 if system == "acrobot" else 0
    plant = load_parameters("model_1.1").for_system(system, 3.0)
    x = np.zeros(4)
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-1, 1)
        _, _, _, _, info = env.step(np.array([a], dtype=np.float32))
        u = np.zeros(2)
        u[joint] = 3.0 * float(np.float32(a))
        ref = simulate(_Hold(u), Scenario(plant=plant, actuation="selection"),
                       config=SimulationConfig(dt=0.01, t_final=0.01, x0=tuple(x)))  # fmt: skip
        np.testing.assert_array_equal(info["state"], ref.x_final[0])
        x = ref.x_final[0]


def _closed_form_energy(p, x):
    q1, q2, dq1, dq2 = x
    h = p.m2 * p.l1 * p.r2
    M = np.array([[p.I1 + p.I2 + p.m2 * p.l1**2 + 2 * h * np.cos(q2), p.I2 + h * np.cos(q2)],
                  [p.I2 + h * np.cos(q2), p.I2]])  # fmt: skip
    T = 0.5 * np.array([dq1, dq2]) @ M @ np.array([dq1, dq2])
    V = -p.m1 * p.g * p.r1 * np.cos(q1) - p.m2 * p.g * (p.l1 * np.cos(q1) + p.r2 * np.cos(q1 + q2))
    return T, V


def test_reward_matches_hand_computed_values():
    core = _BatchCore(EnvConfig(system="acrobot"), 3, seed=0)
    p = load_parameters("model_1.1")
    x = np.array([[np.pi - 0.1, 0.2, 1.0, -2.0], [0.3, -0.2, 60.0, 0.5], [-np.pi + 0.05, 2 * np.pi, 0.0, 0.0]])
    a = np.array([0.5, -1.0, 0.1])
    prev = np.array([0.1, 0.0, 0.1])
    r = core.reward(x, a, prev)
    expected = []
    for xi, ai, pi in zip(x, a, prev):
        xs = np.array([xi[0] % (2 * np.pi), xi[1] % (2 * np.pi), np.clip(xi[2], -50, 50), np.clip(xi[3], -50, 50)])
        T, V = _closed_form_energy(p, xs)
        y = -0.2 * np.cos(xs[0]) - 0.3 * np.cos(xs[0] + xs[1])
        if y > 0.375:
            expected.append(V + 2 * (1 + np.cos(xs[1])) ** 2 - T - 0.1 * ai**2 - 0.15 * abs(ai - pi))
        else:
            expected.append(V - 0.02 * ai**2 - 0.15 * abs(ai - pi) - 0.02 * (xs[2] ** 2 + xs[3] ** 2))
    np.testing.assert_allclose(r, expected, rtol=1e-12, atol=1e-12)
    # the first and third states are up (stabilisation branch), the second down with clipped velocity
    assert r[1] < -40


def test_vecenv_resets_and_reports_truncation():
    env = DoublePendulumVecEnv(EnvConfig(system="pendubot", episode_time=0.05), n_envs=4, seed=0)
    obs = env.reset()
    assert obs.shape == (4, 4) and obs.dtype == np.float32
    for k in range(5):
        obs, rew, done, infos = env.step(np.full((4, 1), 0.5, dtype=np.float32))
    assert done.all()
    assert all(info["TimeLimit.truncated"] and "terminal_observation" in info for info in infos)
    np.testing.assert_array_equal(obs, np.tile([-1.0, -1.0, 0.0, 0.0], (4, 1)))  # reset after the episode
    assert all(np.isfinite(info["episode"]["r"]) for info in infos)


def test_terminate_on_fall_ends_an_episode_once_the_end_effector_drops_below_the_threshold():
    config = EnvConfig(system="acrobot", reset_near_top=1.0, top_noise=(0.0, 0.0, 0.0, 0.0), terminate_on_fall=True)
    env = DoublePendulumVecEnv(config, n_envs=2, seed=0)
    env.reset()
    env._core.x[1] = [np.pi - 0.3, 0.0, -4.0, 0.0]  # falling fast from above the 0.375 m line
    up = np.ones(2, dtype=bool)
    for _ in range(100):
        heights = env._core.height(env._core.x)
        obs, rew, done, infos = env.step(np.zeros((2, 1), dtype=np.float32))
        fell = np.flatnonzero(done)
        if fell.size:
            break
        up &= heights > 0.375
    assert fell.tolist() == [1] and up.all()
    assert rew[1] == -1.0 and infos[1]["TimeLimit.truncated"] is False and "terminal_observation" in infos[1]
    end = infos[1]["terminal_observation"]
    q = np.pi * end[:2].astype(float) + np.pi
    assert -0.2 * np.cos(q[0]) - 0.3 * np.cos(q[0] + q[1]) < 0.375
    np.testing.assert_allclose(env._core.x[1], [np.pi, 0, 0, 0])  # reset (near the top, no noise)
    assert not env._core.was_up[1] and env._core.was_up[0]
    # off (the reference recipe): the same fall does not end the episode
    plain = DoublePendulumVecEnv(EnvConfig(system="acrobot", reset_near_top=1.0), n_envs=1, seed=0)
    plain.reset()
    plain._core.x[0] = [np.pi - 0.3, 0.0, -4.0, 0.0]
    assert not any(plain.step(np.zeros((1, 1), dtype=np.float32))[2][0] for _ in range(100))


def test_resets_near_the_top():
    env = DoublePendulumVecEnv(EnvConfig(system="acrobot", reset_near_top=1.0), n_envs=64, seed=3)
    obs = env.reset()
    assert np.abs(obs[:, 0]).max() < 0.5  # q1 near pi maps near 0


def test_resets_at_random_states_share_the_draw_with_the_top_ones():
    env = DoublePendulumVecEnv(EnvConfig(system="acrobot", reset_near_top=0.25, reset_random=0.5), n_envs=400, seed=3)
    env.reset()
    x = env._core.x
    hanging = np.all(x == 0.0, axis=1)
    top = np.abs(x[:, 0] - np.pi) < 1.0
    assert 0.15 < hanging.mean() < 0.35 and 0.2 < top.mean() < 0.45  # a quarter; random starts fall near pi too
    anywhere = ~hanging & (np.abs(x[:, 0] - np.pi) > 1.0)  # random starts away from the top's q1
    assert anywhere.mean() > 0.25 and x[anywhere, :2].min() >= 0.0 and x[anywhere, :2].max() < 2 * np.pi
    assert x[anywhere, 2:].std() > 1.0  # their velocities, std 2 rad/s
    with pytest.raises(ConfigError, match="reset_random"):
        EnvConfig(system="acrobot", reset_near_top=0.6, reset_random=0.5)


def test_observation_mapping():
    x = np.array([[0.0, 0.0, 0.0, 0.0], [np.pi, 0.0, 60.0, -25.0], [-0.1, 2 * np.pi, 0, 0]])
    obs = normalize_observation(x, 50.0)
    np.testing.assert_allclose(obs[0], [-1, -1, 0, 0])
    np.testing.assert_allclose(obs[1], [0, -1, 1, -0.5])
    assert obs[2, 0] == pytest.approx((2 * np.pi - 0.1 - np.pi) / np.pi, abs=1e-6)


def test_smoke_training_through_the_cli_writes_a_loadable_policy(tmp_path):
    out = tmp_path / "run"
    args = [sys.executable, "-m", "workbench.cli", "train", "sac", "--system", "pendubot", "--timesteps", "640",
            "--n-envs", "32", "--learning-starts", "64", "--eval-every", "320", "--checkpoint-every", "320",
            "--net-arch", "32,32", "--out", str(out)]  # fmt: skip
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    actor = load_actor(out / "best" / "actor.npz")
    assert actor.metadata["system"] == "pendubot" and actor.n_parameters == 4 * 32 + 32 + 32 * 32 + 32 + 32 + 1
    ctrl = SACController(actor, "pendubot")
    u = ctrl.get_control_output(np.zeros(4), 0.0)
    assert u.shape == (2,) and u[1] == 0.0 and abs(u[0]) <= 3.0
    rows = (out / "evaluations.csv").read_text().splitlines()
    assert len(rows) == 3  # header + evaluations at 320 and 640 transitions
    assert load_actor(out / "best_hold" / "actor.npz").n_parameters == actor.n_parameters  # the best stabiliser
    # every evaluated actor is kept (with its SB3 zip) for a selection on the full protocols
    kept = sorted(p.name for p in (out / "centres").iterdir())
    assert kept == ["t0000000320.npz", "t0000000320.zip", "t0000000640.npz", "t0000000640.zip"]
    assert load_actor(out / "centres" / "t0000000320.npz").metadata["transitions"] == 320
    # the SB3 zip loads too, and gives the same actions as the export
    zipped = load_policy(out / "best" / "model.zip", "pendubot")
    obs = np.random.default_rng(0).uniform(-1, 1, (16, 4)).astype(np.float32)
    np.testing.assert_allclose(zipped(obs), actor(obs), rtol=1e-6)
    # a used directory needs --resume; with it the run continues to the new total
    again = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert again.returncode == 2 and "--resume" in again.stderr
    log = out / "evaluations.csv"
    header = log.read_text().splitlines()[0].split(",")
    assert header[-2:] == ["hold_time", "hold_fraction"]
    # a log written before the hold diagnostic existed is upgraded (NaN) when the run resumes
    with log.open() as fh:
        old = [",".join(line.split(",")[:-2]) for line in fh.read().splitlines()]
    log.write_text("\n".join(old) + "\n")
    args[args.index("640")] = "960"
    resumed = subprocess.run([*args, "--resume"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    rows = read_rows(log)
    assert len(rows) == 3 and np.isnan(rows[0]["hold_time"]) and 0.0 <= rows[2]["hold_time"] <= 4.0
    assert json.loads((out / "config.json").read_text())["timesteps"] == 960


def test_a_sac_run_is_selected_on_the_full_protocols_and_shipped_by_transitions(tmp_path):
    """`finetune select` scores a SAC run's evaluated actors as the leaderboard would; `ship --transitions`
    ships one of them with its SB3 zip and its full-protocol scores in the README."""
    from workbench.suites.v2.grid import run_robustness
    from workbench.suites.v2.performance import run_performance
    from workbench.training.sac import SACConfig, kept_path, train_sac
    from workbench.training.selection import best_selected, kept_centres, select_centres
    from workbench.training.shipping import ship_run

    out = tmp_path / "run"
    config = SACConfig(env=EnvConfig(system="acrobot"), timesteps=192, n_envs=32, learning_starts=32,
                       eval_every=64, checkpoint_every=64, net_arch=(8, 8))  # fmt: skip
    train_sac(config, out, progress_bar=False, command="workbench train sac ...")
    assert sorted(kept_centres(out)) == [64, 128, 192]
    # only those from 150 on (and the best), a coarse pass (every other one and the last), then the rest
    best = int(load_actor(out / "best" / "actor.npz").metadata["transitions"])
    assert {int(r["transitions"]) for r in select_centres(out, since=150)} == {192, best}
    assert {int(r["transitions"]) for r in select_centres(out, every=2)} == {64, 192, best}
    rows = select_centres(out)
    assert [int(r["transitions"]) for r in rows] == [64, 128, 192]
    with pytest.raises(ConfigError, match="every must be a positive integer"):
        select_centres(out, every=0)
    with pytest.raises(ConfigError, match="since must be"):
        select_centres(out, since=-1)
    assert (out / "selection.csv").read_text().startswith("transitions,seed,plant_torque,")
    actor = load_actor(kept_path(out, 64))
    ctrl = SACController(actor, "acrobot")
    perf = run_performance(ctrl, get_system("acrobot"), bound=3.0).criteria.score
    rob = run_robustness(ctrl, get_system("acrobot"), bound=3.0).scores.overall
    assert rows[0]["performance"] == pytest.approx(perf, abs=1e-12)
    assert rows[0]["robustness"] == pytest.approx(rob, abs=1e-12)
    assert best_selected(rows, "transitions") in rows
    dest = ship_run(out, "sac", transitions=64, root=tmp_path / "policies")
    assert load_actor(dest / "actor.npz").metadata["transitions"] == 64
    assert (dest / "model.zip").read_bytes() == kept_path(out, 64).with_suffix(".zip").read_bytes()
    readme = (dest / "README.md").read_text()
    assert "64 transitions" in readme and f"{rob:.4f}" in readme and (dest / "selection.csv").is_file()
    with pytest.raises(ConfigError, match="keeps no actor of transitions 65; kept: 64, 128, 192"):
        ship_run(out, "sac", transitions=65, root=tmp_path / "policies")
    with pytest.raises(ConfigError, match="--transitions"):
        ship_run(out, "sac", generation=1, root=tmp_path / "policies")


def test_missing_or_corrupt_policy_files_name_the_file(tmp_path):
    with pytest.raises(DataFormatError, match="nope.npz"):
        load_actor(tmp_path / "nope.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(DataFormatError, match="bad.npz"):
        load_actor(bad)
    bad_zip = tmp_path / "model.zip"
    bad_zip.write_bytes(b"PK\x03\x04 broken")
    with pytest.raises(DataFormatError, match="model.zip"):
        load_policy(bad_zip, "acrobot")
    with pytest.raises(DataFormatError, match="missing.zip"):
        load_policy(tmp_path / "missing.zip", "acrobot")


@pytest.mark.parametrize("features", ["trig", "trig10"])
def test_trig_features_train_export_and_match_the_sb3_policy(tmp_path, features):
    from stable_baselines3 import SAC

    out = tmp_path / features
    args = [sys.executable, "-m", "workbench.cli", "train", "sac", "--system", "acrobot", "--timesteps", "640",
            "--n-envs", "32", "--learning-starts", "64", "--eval-every", "640", "--checkpoint-every", "640",
            "--net-arch", "16,16", "--features", features, "--target-entropy", "-2.5", "--gamma", "0.98",
            "--out", str(out)]  # fmt: skip
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    actor = load_actor(out / "best" / "actor.npz")
    assert actor.features == features and actor.weights[0].shape == (16, 6)
    model = SAC.load(out / "best" / "model.zip", device="cpu")
    assert model.target_entropy == -2.5 and model.gamma == 0.98
    x = np.random.default_rng(3).normal(0, 3, (8, 4))
    obs = normalize_observation(x, 50.0)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(actor(obs), expected[:, 0], rtol=1e-5, atol=1e-6)
    # the seam: q2 just below and just above 0 give nearly the same input, hence nearly the same action
    near = normalize_observation(np.array([[np.pi, -1e-4, 0, 0], [np.pi, 1e-4, 0, 0]]), 50.0)
    assert abs(near[0, 1] - near[1, 1]) > 1.9  # raw observation: -1 vs +1
    a = actor(near)
    assert abs(a[0] - a[1]) < 1e-2
    with pytest.raises(DataFormatError, match="6 inputs"):
        type(actor)((np.zeros((16, 4), np.float32), *actor.weights[1:]), actor.biases, actor.metadata)


def test_a_run_starts_from_another_runs_networks(tmp_path):
    def train(out, *extra):
        args = [sys.executable, "-m", "workbench.cli", "train", "sac", "--system", "acrobot", "--n-envs", "32",
                "--learning-starts", "64", "--eval-every", "100000", "--checkpoint-every", "100000",
                "--out", str(out), *extra]  # fmt: skip
        return subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=600)

    first = train(tmp_path / "balance", "--timesteps", "320", "--net-arch", "16,16", "--reset-near-top", "1")
    assert first.returncode == 0, first.stderr
    zip_path = tmp_path / "balance" / "checkpoints" / "latest.zip"
    # no gradient step in the second run (32 transitions < learning_starts): its policy is the first run's
    second = train(tmp_path / "whole", "--timesteps", "32", "--net-arch", "16,16", "--init-from", str(zip_path))
    assert second.returncode == 0, second.stderr
    obs = normalize_observation(np.random.default_rng(1).normal(0, 2, (16, 4)), 50.0)
    np.testing.assert_array_equal(load_policy(zip_path, "acrobot")(obs),
                                  load_actor(tmp_path / "whole" / "best" / "actor.npz")(obs))  # fmt: skip
    assert (tmp_path / "whole" / "init_from.txt").read_text().strip() == str(zip_path)
    from stable_baselines3 import SAC

    source, started = (
        SAC.load(zip_path, device="cpu"),
        SAC.load(tmp_path / "whole" / "best" / "model.zip", device="cpu"),
    )
    assert started.log_ent_coef.item() == pytest.approx(source.log_ent_coef.item()) != 0.0  # not SB3's initial 1
    other_input = train(tmp_path / "trig", "--timesteps", "32", "--net-arch", "16,16", "--features", "trig",
                        "--init-from", str(zip_path))  # fmt: skip
    assert other_input.returncode == 2 and "input layer is 'raw'" in other_input.stderr
    # another network: a clear error naming the file, and nothing written that would block a corrected run
    wrong = train(tmp_path / "wrong", "--timesteps", "32", "--net-arch", "8,8", "--init-from", str(zip_path))
    assert wrong.returncode == 2 and "latest.zip" in wrong.stderr
    assert not (tmp_path / "wrong" / "config.json").exists()
    again = train(tmp_path / "whole", "--timesteps", "64", "--net-arch", "16,16", "--init-from", str(zip_path),
                  "--resume")  # fmt: skip
    assert again.returncode == 2 and "--init-from starts a new run" in again.stderr


def test_runs_train_with_fused_adam_also_from_a_zip_saved_without_it(tmp_path):
    from stable_baselines3 import SAC

    from workbench.training.sac import SACConfig, _start_from, new_model

    config = SACConfig(env=EnvConfig(system="acrobot"), net_arch=(16, 16), learning_starts=64)
    env = DoublePendulumVecEnv(config.env, 32, seed=0)
    plain = SAC("MlpPolicy", env, learning_starts=64, policy_kwargs={"net_arch": [16, 16]}, device="cpu", seed=0)
    plain.learn(128)  # an older run's zip: default (unfused) Adam states
    plain.save(tmp_path / "plain.zip")
    model = new_model(config, env)
    _start_from(model, tmp_path / "plain.zip", config)
    for optimizer in (model.actor.optimizer, model.critic.optimizer):
        assert all(group["fused"] for group in optimizer.param_groups)
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(128)
    after = [p.detach().numpy() for p in model.actor.parameters()]
    assert any(not np.allclose(b.numpy(), a) for b, a in zip(before, after, strict=True))
    assert all(np.isfinite(a).all() for a in after)


def test_hold_diagnostic_tells_a_stabilising_policy_from_a_passive_one():
    from workbench.controllers.sac import shipped_sac
    from workbench.training.sac import hold_diagnostic

    shipped = shipped_sac(get_system("pendubot")).actor  # holds the upright (robustness 0.865)
    held = hold_diagnostic(shipped, "pendubot", n=4)
    zero = type(shipped)((*shipped.weights[:-1], shipped.weights[-1] * 0),
                         (*shipped.biases[:-1], shipped.biases[-1] * 0), shipped.metadata)  # fmt: skip
    fell = hold_diagnostic(zero, "pendubot", n=4)  # no torque: falls within about a second
    assert held["hold_fraction"] >= 0.75 and held["hold_time"] > 3.0
    assert fell["hold_fraction"] == 0.0 and 0.0 < fell["hold_time"] < 1.5


@pytest.mark.parametrize("field, value", [("gamma", 1.5), ("gamma", 0.0), ("features", "cos"), ("n_envs", 0)])
def test_sac_config_rejects_bad_settings(field, value):
    from workbench.errors import ConfigError
    from workbench.training.sac import SACConfig

    with pytest.raises(ConfigError, match=field):
        SACConfig(env=EnvConfig(system="acrobot"), **{field: value})


def test_a_resumed_sac_run_forgets_the_evaluations_after_its_checkpoint(tmp_path):
    """An interrupted run evaluated past its last checkpoint; resumed, it evaluates those transitions again with
    another actor: the old rows go (log and selection), the kept actor is the new one."""
    from workbench.training.runlog import append_row
    from workbench.training.sac import _EVAL_FIELDS, SACConfig, kept_path, train_sac
    from workbench.training.selection import kept_centres, selection_fields
    from workbench.training.shipping import ship_run

    out = tmp_path / "run"
    config = SACConfig(env=EnvConfig(system="acrobot"), timesteps=128, n_envs=32, learning_starts=32,
                       eval_every=64, checkpoint_every=64, net_arch=(8, 8))  # fmt: skip
    train_sac(config, out, progress_bar=False, command="workbench train sac ...")
    stale = {**read_rows(out / "evaluations.csv")[-1], "transitions": 192.0, "score": 0.75}
    append_row(out / "evaluations.csv", _EVAL_FIELDS, stale)  # as if evaluated at 192, then interrupted
    row = {k: 0.5 for k in selection_fields("transitions")} | {"transitions": 192, "seed": 0, "plant_torque": 3.0}
    append_row(out / "selection.csv", selection_fields("transitions"), row)
    train_sac(SACConfig(**{**config.__dict__, "timesteps": 192}), out, resume=True, progress_bar=False)
    rows = read_rows(out / "evaluations.csv")
    assert [int(r["transitions"]) for r in rows] == [64, 128, 192] and rows[-1]["score"] != 0.75
    assert read_rows(out / "selection.csv") == []
    assert load_actor(kept_path(out, 192)).metadata["transitions"] == 192
    # a run from before the kept actors (only best/): `ship --transitions` takes best/'s own zip
    import shutil

    shutil.rmtree(out / "centres")
    best = int(load_actor(out / "best" / "actor.npz").metadata["transitions"])
    assert list(kept_centres(out)) == [best]
    dest = ship_run(out, "sac", transitions=best, root=tmp_path / "policies")
    assert (dest / "model.zip").read_bytes() == (out / "best" / "model.zip").read_bytes()


def test_randomization_draws_the_robustness_protocols_disturbances_per_episode():
    """Model changes from the grid's lists, delayed and noisy observations, torque pulses; the reward and the
    true state stay the plant's."""
    from workbench.suites.v2.grid import MODEL_TESTS, model_parameter_values, vary_parameter
    from workbench.training.env import Randomization
    from workbench.training.sac import SACConfig

    cfg = EnvConfig(system="acrobot", randomize=Randomization(model=1.0))
    env = DoublePendulumVecEnv(cfg, n_envs=64, seed=1)
    env.reset()
    core = env._core
    nominal = core.params.vector()
    np.testing.assert_array_equal(core.plant.inputs["p"], core.p)
    # every episode's plant is one of the 210 plants of the model test (the grid includes the nominal values)
    plants = np.stack([vary_parameter(core.params, name, v).vector() for name in MODEL_TESTS
                       for v in model_parameter_values(name, core.params)])  # fmt: skip
    assert all((plants == row).all(axis=1).any() for row in core.p)
    assert ((core.p != nominal).any(axis=1)).mean() > 0.8
    # the observation is the state `delay` steps ago (no noise here); after an (automatic) reset it starts
    # again from the new start: 5-step episodes, 12 steps
    cfg = EnvConfig(system="pendubot", episode_time=0.05, reset_random=1.0, randomize=Randomization(delay=0.04))
    env = DoublePendulumVecEnv(cfg, n_envs=16, seed=2)
    obs = [env.reset()]
    states, delays = [env._core.x.copy()], [env._core.delay.copy()]
    rng = np.random.default_rng(0)
    for _ in range(12):
        obs.append(env.step(rng.uniform(-1, 1, (16, 1)))[0])
        states.append(env._core.x.copy())  # after step 5 and 10: the new episode's start
        delays.append(env._core.delay.copy())
    assert set(np.concatenate(delays)) == {0, 1, 2, 3, 4} and not np.array_equal(delays[4], delays[5])
    for k in range(13):
        first = 5 * (k // 5)  # the step at which this episode started
        seen = np.stack([states[max(k - d, first)][i] for i, d in enumerate(delays[k])])
        np.testing.assert_allclose(obs[k], normalize_observation(seen, 50.0), atol=1e-6)
    # velocity noise on the observation only
    cfg = EnvConfig(system="acrobot", randomize=Randomization(velocity_noise=0.5))
    env = DoublePendulumVecEnv(cfg, n_envs=16, seed=3)
    obs = env.reset()
    np.testing.assert_array_equal(obs[:, :2], normalize_observation(np.zeros((16, 4)), 50.0)[:, :2])
    assert np.abs(obs[:, 2:]).max() > 0 and np.all(env._core.x == 0.0)
    # torque pulses act as the simulator's perturbations: at the start of each step, after the torque limit
    from workbench.perturbations import random_profile
    from workbench.simulator import Disturbances, time_grid

    profile = random_profile(np.random.default_rng(5))
    env = DoublePendulumVecEnv(EnvConfig(system="pendubot", randomize=Randomization(perturbation=1.0)), 1, seed=4)
    env.reset()
    # the simulator reads its pulse grid at int(t / dt) of the accumulated float time (the reference's quirk,
    # often the step before at dt 0.01); the env at the step's index: give the env the simulator's samples
    times, _ = time_grid(SimulationConfig(dt=0.01, t_final=10.0))
    env._core.pulses[0] = profile.signal(np.arange(1000) * 0.01).T[[int(t / 0.01) for t in times[:1000]]]
    plant = load_parameters("model_1.1").for_system("pendubot", 3.0)
    scenario = Scenario(plant=plant, actuation="selection", disturbances=Disturbances(perturbation=profile))
    ref = simulate(_Hold(np.zeros(2)), scenario, config=SimulationConfig(dt=0.01, t_final=9.0))
    for k in range(900):
        env.step(np.zeros((1, 1)))
        np.testing.assert_allclose(env._core.x[0], ref.x[0, k + 1], rtol=0, atol=1e-12)
    assert np.abs(ref.x[0]).max() > 0.1  # the pulses moved it
    # the configuration round-trips through a run's config.json (older files: no randomisation)
    config = SACConfig(env=EnvConfig(system="acrobot", randomize=Randomization(model=0.5, delay=0.02)))
    assert SACConfig.from_json(json.loads(json.dumps(config.to_json()))) == config
    old = config.to_json()
    del old["env"]["randomize"], old["env"]["reset_random"]
    assert SACConfig.from_json(old).env == EnvConfig(system="acrobot")


@pytest.mark.parametrize("field, value", [("model", 1.5), ("perturbation", -0.1), ("delay", -1.0),
                                          ("velocity_noise", float("nan"))])  # fmt: skip
def test_randomization_rejects_bad_settings(field, value):
    from workbench.training.env import Randomization

    with pytest.raises(ConfigError, match=field):
        Randomization(**{field: value})


def _doctored_zip(source, dest, *, lr_schedule=None):
    """A copy of the SB3 zip ``source`` whose ``lr_schedule`` pickle names a class this SB3 lacks, as a zip
    written by another SB3 version (whose schedules were closures) does on this one."""
    import base64
    import zipfile

    with zipfile.ZipFile(source) as src, zipfile.ZipFile(dest, "w") as out:
        for item in src.infolist():
            content = src.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                pickled = lr_schedule or b"cstable_baselines3.common.utils\nScheduleOfAnotherVersion\n."
                data["lr_schedule"][":serialized:"] = base64.b64encode(pickled).decode()
                content = json.dumps(data).encode()
            out.writestr(item, content)
    return dest


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_shipped_sb3_zips_load_without_warnings_and_give_the_shipped_actor(tmp_path, system, capsys):
    """Acrobot: trig10 input, pickled as ``controllers.sb3_features.TrigFeatures`` (its old module); pendubot: raw."""
    import warnings

    from stable_baselines3 import SAC

    from workbench.training.sb3_zips import actor_from_sb3, load_sac

    shipped = ROOT / "controllers" / "data" / "policies" / system / "sac"
    doctored = _doctored_zip(shipped / "model.zip", tmp_path / "model.zip")
    if system == "acrobot":
        with pytest.raises(ModuleNotFoundError, match="controllers.sb3_features"):
            SAC.load(doctored, device="cpu")  # what the renaming is for
    else:
        with pytest.warns(UserWarning, match="Could not deserialize object lr_schedule"):
            SAC.load(doctored, device="cpu")  # what the placeholder schedule is for
    capsys.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = load_sac(doctored)
        from_zip = load_policy(doctored, system)
    assert [str(w.message) for w in caught] == []
    assert capsys.readouterr() == ("", "")
    assert model.lr_schedule(1.0) == model.learning_rate == (0.005 if system == "acrobot" else 0.001)  # rebuilt
    exported = actor_from_sb3(model, {"system": system})
    expected = load_actor(shipped / "actor.npz")
    assert from_zip.features == exported.features == expected.features == ("trig10" if system == "acrobot" else "raw")
    for a, b, c in zip(from_zip.weights + from_zip.biases, exported.weights + exported.biases,
                       expected.weights + expected.biases, strict=True):  # fmt: skip
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


def test_the_feature_extractor_lives_in_the_training_code():
    """No module of controllers/ imports stable-baselines3 (nor the workbench beyond its models and controllers):
    the old module is gone."""
    import ast
    import importlib.util

    from workbench.training.features import TrigFeatures
    from workbench.training.sb3_zips import RENAMED_MODULES

    assert importlib.util.find_spec("controllers.sb3_features") is None
    assert RENAMED_MODULES["controllers.sb3_features"] == TrigFeatures.__module__
    imported = set()
    for path in (ROOT / "controllers").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported |= {_package(alias.name) for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                imported.add(_package(node.module))
    assert not imported & {"workbench", "stable_baselines3"}


def _package(module: str) -> str:
    """The top-level package of ``module``, where ``workbench.models``, ``workbench.controllers`` and
    ``workbench.errors`` (the layers a controller may import) count as their own."""
    parts = module.split(".")
    return (
        module
        if parts[0] == "workbench" and len(parts) > 1 and parts[1] in ("models", "controllers", "errors")
        else parts[0]
    )
