"""The one RL training loop (`workbench.training.rl`): the settings it takes from each system's run config, their
checks, and a cart-pole run resumed from a checkpoint without its replay buffer."""

from __future__ import annotations

import dataclasses
import json

import pytest

from workbench.errors import ConfigError
from workbench.models.systems import get_system
from workbench.training.cartpole_rl import RLConfig, train_rl
from workbench.training.env import EnvConfig
from workbench.training.sac import SACConfig, _loop_config


def test_the_loop_takes_each_systems_sb3_settings_and_the_defaults_of_those_it_lacks():
    sac = _loop_config(SACConfig(env=EnvConfig(system="pendubot"), features="trig", target_entropy=-2.0, n_envs=8))
    assert (sac.algorithm, sac.system, sac.features, sac.target_entropy, sac.n_envs) == (
        "sac", get_system("pendubot"), "trig", -2.0, 8)  # fmt: skip
    assert sac.save_at == () and sac.action_noise == 0.0  # a double-pendulum run has neither
    from workbench.training.cartpole_rl import _loop_config as cartpole_loop

    td3 = cartpole_loop(RLConfig(algorithm="td3", action_noise=0.3, save_at=(600, 300), n_envs=4))
    assert (td3.algorithm, td3.system.name, td3.action_noise, td3.save_at, td3.features) == (
        "td3", "cartpole", 0.3, (300, 600), "raw")  # fmt: skip
    assert td3.make_env(2, 0).num_envs == 2


@pytest.mark.parametrize(
    "make",
    [
        lambda: RLConfig(algorithm="ppo"),  # type: ignore[arg-type]
        lambda: RLConfig(save_at=(301,)),  # not a multiple of n_envs = 16
        lambda: RLConfig(action_noise=-0.1),
        lambda: RLConfig(eval_every=0),
        lambda: SACConfig(env=EnvConfig(system="acrobot"), features="cubic"),
        lambda: SACConfig(env=EnvConfig(system="acrobot"), gamma=1.5),
    ],
)
def test_both_systems_run_configs_are_checked_by_the_loops_rules(make):
    with pytest.raises(ConfigError):
        make()


def test_a_cartpole_run_resumes_from_a_checkpoint_without_its_replay_buffer(tmp_path):
    config = RLConfig(timesteps=600, n_envs=4, learning_starts=200, eval_every=300, checkpoint_every=300,
                      save_at=(), net_arch=(8, 8))  # fmt: skip
    out = train_rl(config, tmp_path / "run", progress_bar=False, log=None)
    (out / "checkpoints" / "replay.pkl").unlink()  # e.g. a run committed to git without its buffer
    train_rl(dataclasses.replace(config, timesteps=900), out, resume=True, progress_bar=False, log=None)
    rows = (out / "evaluations.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["300", "600", "900"]
    assert json.loads((out / "config.json").read_text())["timesteps"] == 900
    with pytest.raises(ConfigError, match="differs"):
        train_rl(dataclasses.replace(config, seed=1), out, resume=True, progress_bar=False, log=None)
