"""A batched stable-baselines3 VecEnv of the cart-pole swing-up of the EvolSAC paper (section 4.1).

The dynamics are the evaluation's: one step of the simulator's compiled cart-pole plant
(`workbench.plant.BatchPlantStep` on `workbench.models.systems.CARTPOLE`, RK4, the force held over ``dt`` and clipped to
the plant's bound), on the system's nominal plant (`workbench.models.systems.get_system("cartpole")`, Barto et al. 1983
with the masses divided by 4, 2.5 N) or the parameter set `CartPoleEnvConfig.plant` (e.g. ``barto1983_seventh``,
calibrated to the paper's limit). Episodes of ``T = 3 s`` at ``dt = 0.01 s`` (300 steps) start from hanging at
rest over the rail's origin plus a small seeded Gaussian noise (`CartPoleEnvConfig.start_noise`), or, for the
share `CartPoleEnvConfig.reset_random`, at a random state; they never terminate, they are truncated at ``T``
(SAC and TD3 bootstrap through it).

Observation `workbench.controllers.cartpole_policy.cartpole_observation`, shape (5,):
``[s / 2 m, cos theta, sin theta, ds / 5 m/s, dtheta / 10 rad/s]``. Action: one number in [-1, 1], scaled to
``force`` [N]. Reward: the paper's surrogate `workbench.suites.cartpole.scores.tip_reward` of the state after the step,
minus the distance [m] of the pole tip to the upright tip ``(0, L)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from workbench.controllers.cartpole_policy import N_OBSERVATIONS, cartpole_observation
from workbench.errors import ConfigError
from workbench.models.cartpole import CartPoleParameters, load_cartpole_parameters
from workbench.models.systems import get_system
from workbench.plant import BatchPlantStep
from workbench.suites.cartpole.scores import tip_reward
from workbench.training.env import BatchVecEnv

__all__ = ["RANDOM_START_STD", "CartPoleEnvConfig", "CartPoleVecEnv", "cartpole_plant"]

SYSTEM = "cartpole"

#: Standard deviations of the random starts (`CartPoleEnvConfig.reset_random`) of ``[s, -, ds, dtheta]`` in
#: [m, -, m/s, rad/s]; theta is uniform in [-pi, pi).
RANDOM_START_STD = (0.3, 0.0, 0.5, 2.0)


def cartpole_plant(name: str | None = None) -> CartPoleParameters:
    """The cart-pole parameter set ``name`` (`workbench.models.cartpole.load_cartpole_parameters`); None: the
    nominal plant."""
    return get_system(SYSTEM).nominal_parameters() if name is None else load_cartpole_parameters(name)


@dataclass(frozen=True, kw_only=True)
class CartPoleEnvConfig:
    """The cart-pole training environment.

    Attributes
    ----------
    dt : float
        Control and integration step [s] (the system's 0.01 s).
    episode_time : float
        Episode length [s] (the system's horizon, 3 s).
    force : float
        Action scale [N] (the paper's force bound, 2.5 N; the plant clips at its own bound, the same).
    start_noise : tuple of 4 float
        Standard deviations of the Gaussian offsets of an episode's start from hanging at rest,
        ``[s, theta, ds, dtheta]`` in [m, rad, m/s, rad/s] (drawn from the environment's seed).
    plant : str or None
        Parameter set of the training plant (`workbench.models.cartpole.load_cartpole_parameters`, e.g.
        ``"barto1983_seventh"``, the plant calibrated to the paper's limit); None: the system's nominal plant.
    reset_random : float
        Fraction of resets at a random state instead of hanging (`RANDOM_START_STD`): a lever for learning the
        balance, whose states a policy that does not yet swing up never visits. The evaluation always starts
        hanging.
    """

    dt: float = 0.01
    episode_time: float = 3.0
    force: float = 2.5
    start_noise: tuple[float, float, float, float] = (0.01, 0.01, 0.01, 0.01)
    plant: str | None = None
    reset_random: float = 0.0

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.episode_time >= self.dt and self.force > 0):
            raise ConfigError(f"invalid cart-pole environment timing or force scale: {self}")
        noise = tuple(float(v) for v in self.start_noise)
        if len(noise) != 4 or not all(np.isfinite(v) and v >= 0 for v in noise):
            raise ConfigError(f"start_noise must be 4 finite numbers >= 0, got {self.start_noise!r}")
        object.__setattr__(self, "start_noise", noise)
        if not 0.0 <= self.reset_random <= 1.0:
            raise ConfigError(f"reset_random must be in [0, 1], got {self.reset_random!r}")

    def parameters(self) -> CartPoleParameters:
        """The training plant (``plant``, or the system's nominal one)."""
        return cartpole_plant(self.plant)

    @property
    def max_steps(self) -> int:
        """Steps per episode."""
        return round(self.episode_time / self.dt)


class _CartPoleCore:
    """State, plant step, reward and resets of ``n`` cart-pole environments, stepped as one batch."""

    def __init__(self, config: CartPoleEnvConfig, n: int, seed: int | None) -> None:
        self.config = config
        self.n = n
        self.params: CartPoleParameters = config.parameters()
        self.plant = make_plant_step(self.params, n, config.dt)
        self.x = np.zeros((n, 4))
        self.steps = np.zeros(n, dtype=int)
        self.rng = np.random.default_rng(seed)

    def reset_rows(self, rows: np.ndarray) -> None:
        self.x[rows] = self.rng.normal(0.0, self.config.start_noise, size=(rows.size, 4))
        if self.config.reset_random > 0.0 and rows.size:
            anywhere = rows[self.rng.random(rows.size) < self.config.reset_random]
            self.x[anywhere] = self.rng.normal(0.0, RANDOM_START_STD, size=(anywhere.size, 4))
            self.x[anywhere, 1] = self.rng.uniform(-np.pi, np.pi, size=anywhere.size)
        self.steps[rows] = 0

    def observe(self) -> np.ndarray:
        return cartpole_observation(self.x)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance all envs with actions (n,) in [-1, 1]; returns reward (n,), terminated and truncated (n,)."""
        a = np.clip(np.asarray(action, dtype=float).reshape(self.n), -1.0, 1.0)
        inp = self.plant.inputs
        inp["x"][:] = self.x
        inp["u_cmd"][:, 0] = self.config.force * a
        inp["u_last"][:] = inp["u_cmd"]
        self.plant.step()
        self.x[:] = self.plant.outputs["x_next"]
        self.steps += 1
        reward = tip_reward(self.x, self.params.L)
        terminated = np.zeros(self.n, dtype=bool)
        return reward, terminated, self.steps >= self.config.max_steps


def make_plant_step(params: CartPoleParameters, n: int, dt: float) -> BatchPlantStep:
    """The simulator's compiled RK4 cart-pole step for ``n`` rollouts of the plant ``params``, ``dt`` [s].

    No disturbances: ideal responsiveness, no noise or perturbation; the force clipped to the plant's bound.
    """
    system = get_system(SYSTEM)
    plant = BatchPlantStep(n, "rk4", model=system.model)
    plant.set_static("p", np.tile(params.vector(), (n, 1)))
    plant.set_static("torque_limit", np.tile(system.model.control_limit(params), (n, 1)))
    plant.set_static("selection", np.ones((n, 1)))
    plant.set_static("k_resp", np.ones(n))
    plant.set_static("dt", np.full(n, dt))
    return plant


def _spaces() -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs = gym.spaces.Box(-np.inf, np.inf, shape=(N_OBSERVATIONS,), dtype=np.float32)
    act = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    return obs, act


class CartPoleVecEnv(BatchVecEnv):
    """``n_envs`` cart-pole swing-up environments stepped as one compiled batch (see `BatchVecEnv`).

    Parameters
    ----------
    config : CartPoleEnvConfig
    n_envs : int
    seed : int
        Seed of the start noise.
    """

    def __init__(self, config: CartPoleEnvConfig, n_envs: int, seed: int = 0) -> None:
        obs_space, act_space = _spaces()
        super().__init__(_CartPoleCore(config, n_envs, seed), n_envs, obs_space, act_space)
        self.config = config
