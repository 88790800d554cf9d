"""Gymnasium environment and a batched stable-baselines3 VecEnv on the common compiled simulator.

The dynamics are the simulator's: one RK4 step of the compiled plant (`workbench.plant.BatchPlantStep`) of
length ``dt`` (0.01 s in training) with the torque held, as the reference gym wrapper (spec 2.7: no noise,
delay or responsiveness). Observation as spec 2.7, one action in [-1, 1] scaled to ``torque`` on the actuated
joint, 10 s episodes from the hanging state (optionally some resets near the top), never terminating unless
`EnvConfig.terminate_on_fall` asks for it.

The reward is the EvolSAC paper's surrogate (`RewardConfig`), computed on the next state with the angles in
[0, 2 pi) and the velocities clipped at ``max_velocity``, as the reference training.

`Randomization` (off by default) draws disturbances of the v2 robustness protocol per episode, a domain
randomisation for robust policies: a model-parameter change from the grid's lists, noise on the observed
velocities, an observation delay and torque pulses. The reward always sees the true state.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import casadi as ca
import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from workbench.controllers.sac import normalize_observation
from workbench.errors import ConfigError
from workbench.models.compiled import BatchFunction
from workbench.models.double_pendulum.parameters import load_parameters
from workbench.models.double_pendulum.symbolic import NP, symbolic_dynamics
from workbench.models.systems import actuated_joint, check_system
from workbench.plant import BatchPlantStep
from workbench.scores import end_effector_height

__all__ = [
    "BatchVecEnv",
    "DoublePendulumEnv",
    "DoublePendulumVecEnv",
    "EnvConfig",
    "Randomization",
    "RewardConfig",
    "register_envs",
]


@dataclass(frozen=True, kw_only=True)
class RewardConfig:
    """The paper's surrogate reward (weights as published).

    With end-effector height y, potential energy V, kinetic energy T, action a and da = |a - a_prev|:
    y > y_th: ``V + alpha (1 + cos q2)^2 - beta T - rho1 a^2 - phi1 da``; else
    ``V - rho2 a^2 - phi2 da - eta |dq|^2``. ``height_threshold`` None: 0.375 m (acrobot), 0.35 m (pendubot).
    """

    alpha: float = 2.0
    beta: float = 1.0
    rho1: float = 0.1
    rho2: float = 0.02
    phi1: float = 0.15
    phi2: float = 0.15
    eta: float = 0.02
    height_threshold: float | None = None

    def threshold(self, system: str) -> float:
        if self.height_threshold is not None:
            return self.height_threshold
        return _HEIGHT_THRESHOLD[check_system(system)]


#: The default reward threshold of the end-effector height per system [m].
_HEIGHT_THRESHOLD = {"acrobot": 0.375, "pendubot": 0.35}


#: Std of the velocities of `EnvConfig.reset_random` starts [rad/s].
RANDOM_START_VELOCITY = 2.0


@dataclass(frozen=True, kw_only=True)
class Randomization:
    """Per-episode disturbances of the v2 robustness protocol (spec 3.2) drawn in training.

    Attributes
    ----------
    model : float
        Probability that an episode's plant has one model parameter changed: a test of
        `workbench.suites.v2.grid.MODEL_TESTS` and one of its 21 grid values, drawn uniformly (the controller's
        observation and the reward keep the nominal model).
    velocity_noise : float
        Largest std [rad/s] of the Gaussian noise on the observed velocities; an episode's std is uniform in
        [0, ``velocity_noise``] (the grid: 0-0.5 rad/s).
    delay : float
        Largest delay [s] of the observed state (positions and velocities); an episode's delay is a uniform
        whole number of control steps in [0, ``delay`` / dt] (the grid: 0-0.04 s).
    perturbation : float
        Probability that an episode has torque pulses, a random profile of the v2 protocol over 10 s (3 per
        joint, 1 s apart, widths 0.05-0.1 s, 0.5-5 Nm), added after the torque limit; as in the protocol's
        plant, the actuation selection keeps only the actuated joint's pulses.
    """

    model: float = 0.0
    velocity_noise: float = 0.0
    delay: float = 0.0
    perturbation: float = 0.0

    def __post_init__(self) -> None:
        for name in ("model", "perturbation"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f"randomization {name} is a probability in [0, 1], got {value!r}")
        for name in ("velocity_noise", "delay"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ConfigError(f"randomization {name} must be a finite number >= 0, got {value!r}")

    @property
    def active(self) -> bool:
        return any((self.model, self.velocity_noise, self.delay, self.perturbation))


@dataclass(frozen=True, kw_only=True)
class EnvConfig:
    """Training environment.

    Attributes
    ----------
    system : {"acrobot", "pendubot"}
    dt : float
        Control and integration step [s].
    episode_time : float
        Episode length [s] (truncation).
    torque : float
        Action scale on the actuated joint [Nm].
    max_velocity : float
        Velocity clip and scale of the observation [rad/s].
    model : str
        Parameter set of the training dynamics (``model_1.1``: frictionless, as the reference).
    reset_near_top : float
        Fraction of resets near the upright (``[pi, 0, 0, 0]`` + Gaussian offsets ``top_noise``) instead of
        hanging: a lever for learning the stabilisation.
    top_noise : tuple of 4 float
        Standard deviations of those offsets.
    reset_random : float
        Fraction of resets at a random state: both angles uniform in [0, 2 pi), velocities Gaussian with std
        `RANDOM_START_VELOCITY`. With ``terminate_on_fall`` an episode ends at a fall, so the policy never sees
        what follows one; these starts teach it to swing up from wherever a fall (or a model change, a
        perturbation) leaves it.
    terminate_on_fall : bool
        End an episode (reward -1, no bootstrap) when the end effector falls below the reward's height threshold
        after having been above it in that episode. Off in the reference recipe (spec 5.1: the reference code has
        this branch but never terminates); the earlier AI Olympics SAC of the same authors terminated this way.
        A lever for the stabilisation: falling from the upright then costs the whole future reward of staying
        there. Below the line the rewards are negative (about -3.8 per step hanging), so ending at -1 is also
        better than staying down: the termination rewards reaching the line fast, even without holding it.
    reward : RewardConfig
    randomize : Randomization
        Per-episode disturbances of the robustness protocol (default: none, as the reference recipe).
    """

    system: str
    dt: float = 0.01
    episode_time: float = 10.0
    torque: float = 3.0
    max_velocity: float = 50.0
    model: str = "model_1.1"
    reset_near_top: float = 0.0
    top_noise: tuple[float, float, float, float] = (0.2, 0.2, 0.5, 0.5)
    reset_random: float = 0.0
    terminate_on_fall: bool = False
    reward: RewardConfig = field(default_factory=RewardConfig)
    randomize: Randomization = field(default_factory=Randomization)

    def __post_init__(self) -> None:
        check_system(self.system)
        if not (self.dt > 0 and self.episode_time >= self.dt and self.torque > 0 and self.max_velocity > 0):
            raise ConfigError(f"invalid environment timing or scales: {self}")
        if not 0.0 <= self.reset_near_top <= 1.0:
            raise ConfigError(f"reset_near_top must be in [0, 1], got {self.reset_near_top}")
        if not (0.0 <= self.reset_random <= 1.0 and self.reset_near_top + self.reset_random <= 1.0):
            raise ConfigError(f"reset_random must be in [0, 1] and reset_near_top + reset_random <= 1, got "
                              f"{self.reset_random} and {self.reset_near_top}")  # fmt: skip

    @property
    def max_steps(self) -> int:
        return round(self.episode_time / self.dt)

    @property
    def delay_steps(self) -> int:
        """The largest observation delay in control steps."""
        return round(self.randomize.delay / self.dt)


@cache
def _energy_function() -> ca.Function:
    dyn = symbolic_dynamics()
    x, p = ca.SX.sym("x", 4), ca.SX.sym("p", NP)
    kinetic, potential = dyn.energy_expr(x, p)
    return ca.Function("energy_batch", [x, p], [kinetic, potential], ["x", "p"], ["T", "V"])


class _BatchCore:
    """State, dynamics, reward and resets of ``n`` environments, stepped as one batch."""

    def __init__(self, config: EnvConfig, n: int, seed: int | None) -> None:
        self.config = config
        self.n = n
        params = load_parameters(config.model).for_system(config.system, config.torque)
        self.params = params
        self.joint = actuated_joint(config.system)
        self.plant = BatchPlantStep(n, "rk4")
        self.p = np.tile(params.vector(), (n, 1))  # each episode's plant (`Randomization.model`)
        self.plant.set_static("p", self.p)
        self.plant.set_static("torque_limit", np.tile(params.torque_limit, (n, 1)))
        sel = np.zeros(2)
        sel[self.joint] = 1.0
        self.plant.set_static("selection", np.tile(sel, (n, 1)))
        self.plant.set_static("k_resp", np.ones(n))
        self.plant.set_static("dt", np.full(n, config.dt))
        self.energy = BatchFunction(_energy_function(), n)
        self.energy.set_static("p", np.tile(params.vector(), (n, 1)))
        self.threshold = config.reward.threshold(config.system)
        self.x = np.zeros((n, 4))
        self.prev_action = np.zeros(n)
        self.steps = np.zeros(n, dtype=int)
        self.was_up = np.zeros(n, dtype=bool)
        self.rng = np.random.default_rng(seed)
        # randomisation state: velocity noise std, delay [steps], the observed-state history (newest first), pulses
        self.noise_std = np.zeros(n)
        self.delay = np.zeros(n, dtype=int)
        self.history = np.zeros((config.delay_steps + 1, n, 4))
        self.pulses = np.zeros((n, config.max_steps, 2))

    def reset_rows(self, rows: np.ndarray) -> None:
        self.x[rows] = 0.0
        self.prev_action[rows] = 0.0
        self.steps[rows] = 0
        self.was_up[rows] = False
        p_top, p_random = self.config.reset_near_top, self.config.reset_random
        if (p_top > 0.0 or p_random > 0.0) and rows.size:
            draw = self.rng.random(rows.size)
            top = rows[draw < p_top]
            if top.size:
                self.x[top] = np.array([np.pi, 0.0, 0.0, 0.0]) + self.rng.normal(
                    0.0, self.config.top_noise, size=(top.size, 4)
                )
            anywhere = rows[(draw >= p_top) & (draw < p_top + p_random)]
            if anywhere.size:
                self.x[anywhere, :2] = self.rng.uniform(0.0, 2 * np.pi, size=(anywhere.size, 2))
                self.x[anywhere, 2:] = self.rng.normal(0.0, RANDOM_START_VELOCITY, size=(anywhere.size, 2))
        if self.config.randomize.active and rows.size:
            self._randomize(rows)
        self.history[:, rows] = self.x[rows]

    def _randomize(self, rows: np.ndarray) -> None:
        from workbench.suites.v2.grid import MODEL_TESTS, model_parameter_values, vary_parameter

        cfg = self.config.randomize
        self.p[rows] = self.params.vector()
        for i in rows[self.rng.random(rows.size) < cfg.model]:
            name = MODEL_TESTS[self.rng.integers(len(MODEL_TESTS))]
            value = self.rng.choice(model_parameter_values(name, self.params))
            self.p[i] = vary_parameter(self.params, name, float(value)).vector()
        self.plant.set_static("p", self.p)
        self.noise_std[rows] = self.rng.uniform(0.0, cfg.velocity_noise, rows.size)
        self.delay[rows] = self.rng.integers(0, self.config.delay_steps + 1, rows.size)
        self.pulses[rows] = 0.0
        if cfg.perturbation > 0.0:
            from workbench.perturbations import random_profile

            grid = np.arange(self.config.max_steps) * self.config.dt
            for i in rows[self.rng.random(rows.size) < cfg.perturbation]:
                self.pulses[i] = random_profile(self.rng).signal(grid).T  # the protocol's 10 s profiles

    def observed_state(self) -> np.ndarray:
        """The state the policy sees (n, 4): delayed by ``delay`` steps, with noise on the velocities."""
        if not self.config.randomize.active:
            return self.x
        seen = self.history[self.delay, np.arange(self.n)]
        if self.config.randomize.velocity_noise > 0.0:
            seen[:, 2:] += self.noise_std[:, None] * self.rng.standard_normal((self.n, 2))
        return seen

    def observe(self) -> np.ndarray:
        return normalize_observation(self.observed_state(), self.config.max_velocity)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance all envs with actions (n,) in [-1, 1]; returns reward (n,), terminated and truncated (n,) bool.

        Reset rows start above the threshold when their initial state is (``was_up`` is set from the first
        step's state on, as the reference sets its stabilisation mode after a step).
        """
        a = np.clip(np.asarray(action, dtype=float).reshape(self.n), -1.0, 1.0)
        inp = self.plant.inputs
        inp["x"][:] = self.x
        inp["u_cmd"][:] = 0.0
        inp["u_cmd"][:, self.joint] = self.config.torque * a
        inp["u_last"][:] = inp["u_cmd"]
        if self.config.randomize.perturbation > 0.0:
            inp["perturbation"][:] = self.pulses[np.arange(self.n), np.minimum(self.steps, self.config.max_steps - 1)]
        self.plant.step()
        self.x[:] = self.plant.outputs["x_next"]
        if self.history.shape[0] > 1:
            self.history[1:] = self.history[:-1].copy()
        self.history[0] = self.x
        reward = self.reward(self.x, a, self.prev_action)
        self.prev_action = a
        self.steps += 1
        terminated = np.zeros(self.n, dtype=bool)
        if self.config.terminate_on_fall:
            up = self.height(self.x) > self.threshold
            terminated = self.was_up & ~up
            self.was_up |= up
            reward = np.where(terminated, -1.0, reward)
        return reward, terminated, ~terminated & (self.steps >= self.config.max_steps)

    def height(self, x: np.ndarray) -> np.ndarray:
        """End-effector height [m] of states ``x`` (n, 4)."""
        return end_effector_height(x, self.params.l1, self.params.l2)

    def reward(self, x: np.ndarray, a: np.ndarray, prev_a: np.ndarray) -> np.ndarray:
        """The surrogate reward of next states ``x`` (n, 4) for actions ``a`` (n,) after ``prev_a`` (n,)."""
        w = self.config.reward
        vmax = self.config.max_velocity
        xs = np.column_stack([np.mod(x[:, :2], 2 * np.pi), np.clip(x[:, 2:], -vmax, vmax)])
        self.energy.inputs["x"][:] = xs
        self.energy.evaluate()
        kinetic, potential = self.energy.outputs["T"][:, 0], self.energy.outputs["V"][:, 0]
        da = np.abs(a - prev_a)
        y = end_effector_height(xs, self.params.l1, self.params.l2)
        up = potential + w.alpha * (1.0 + np.cos(xs[:, 1])) ** 2 - w.beta * kinetic - w.rho1 * a**2 - w.phi1 * da
        down = potential - w.rho2 * a**2 - w.phi2 * da - w.eta * np.sum(xs[:, 2:] ** 2, axis=1)
        return np.where(y > self.threshold, up, down)


def _spaces() -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
    act = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    return obs, act


class DoublePendulumEnv(gym.Env):
    """One acrobot or pendubot environment (Gymnasium API); ``info["state"]`` holds the true state."""

    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(self, system: str = "acrobot", config: EnvConfig | None = None) -> None:
        self.config = config if config is not None else EnvConfig(system=system)
        if self.config.system != system:
            raise ConfigError(f"config is for the {self.config.system}, not the {system}")
        self.observation_space, self.action_space = _spaces()
        self._core = _BatchCore(self.config, 1, None)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None:
            self._core.rng = np.random.default_rng(seed)
        self._core.reset_rows(np.arange(1))
        return self._core.observe()[0], {"state": self._core.x[0].copy()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        reward, terminated, truncated = self._core.step(np.asarray(action, dtype=float).reshape(1))
        obs = self._core.observe()[0]
        info = {"state": self._core.x[0].copy()}
        return obs, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info


class BatchVecEnv(VecEnv):
    """``n_envs`` environments of one batched core stepped together (a stable-baselines3 VecEnv).

    The core holds the state of all environments and gives ``reset_rows(rows)``, ``observe() -> (n, obs)``,
    ``step(actions (n,)) -> (reward, terminated, truncated)``, ``steps`` (n,) and a generator ``rng``; this class
    adds SB3's protocol. Ended episodes are reset automatically; their last observation is in
    ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` is True for a time-limit
    truncation (SAC bootstraps through it) and False for a termination.
    """

    def __init__(self, core: Any, n_envs: int, observation_space: gym.spaces.Box, action_space: gym.spaces.Box):
        self.render_mode = None
        super().__init__(n_envs, observation_space, action_space)
        self._core = core
        self._actions = np.zeros(n_envs)
        self._returns = np.zeros(n_envs)

    def reset(self) -> np.ndarray:
        self._core.reset_rows(np.arange(self.num_envs))
        self._returns[:] = 0.0
        return self._core.observe()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float).reshape(self.num_envs)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        reward, terminated, truncated = self._core.step(self._actions)
        self._returns += reward
        obs = self._core.observe()
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        done = terminated | truncated
        done_rows = np.flatnonzero(done)
        if done_rows.size:
            for i in done_rows:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i])
                infos[i]["episode"] = {"r": float(self._returns[i]), "l": int(self._core.steps[i]), "t": 0.0}
            self._returns[done_rows] = 0.0
            self._core.reset_rows(done_rows)
            obs[done_rows] = self._core.observe()[done_rows]
        return obs, reward.astype(np.float32), done, infos

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._core.rng = np.random.default_rng(seed)
        return [seed] * self.num_envs

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        raise NotImplementedError(f"{type(self).__name__} has no per-environment objects to call methods on")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


class DoublePendulumVecEnv(BatchVecEnv):
    """``n_envs`` acrobot or pendubot environments stepped as one compiled batch (see `BatchVecEnv`).

    A termination is `EnvConfig.terminate_on_fall`'s.
    """

    def __init__(self, config: EnvConfig, n_envs: int, seed: int = 0) -> None:
        obs_space, act_space = _spaces()
        super().__init__(_BatchCore(config, n_envs, seed), n_envs, obs_space, act_space)
        self.config = config


def register_envs() -> None:
    """Register ``workbench/Acrobot-v0`` and ``workbench/Pendubot-v0`` (1000 steps of 0.01 s)."""
    for system, name in (("acrobot", "Acrobot"), ("pendubot", "Pendubot")):
        env_id = f"workbench/{name}-v0"
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="workbench.training.env:DoublePendulumEnv",
                         kwargs={"system": system}, max_episode_steps=1000)  # fmt: skip
