"""Controllers that run a learned cart-pole actor (SAC or TD3, optionally fine-tuned by SNES), batched in numpy.

The actor is a `workbench.controllers.sac.MLPActor` exported by ``workbench.training`` (``.npz``: weights, biases and
JSON
metadata), with a ``raw`` input layer of width 5: the cart-pole observation `cartpole_observation`. Its action
in [-1, 1] is scaled to the force bound it was trained under (``metadata["force"]``, default 2.5 N). Running a
policy needs neither torch (for batches below 32 rows) nor stable-baselines3.

The four shipped policies of the EvolSAC paper's cart-pole experiment are loaded by the factories
`cartpole_sac`, `cartpole_td3` (the episode-1000 RL policies), `cartpole_sac_snes` and `cartpole_td3_snes` (those
policies fine-tuned by SNES) from ``controllers/data/cartpole/{sac,td3,sac-snes,td3-snes}.npz``; the command
``workbench train cartpole-paper`` makes them (README, "Cart-pole: the paper's experiment").
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from workbench.controllers.base import BatchControllerBase
from workbench.controllers.evolsac import ActorPopulation
from workbench.controllers.sac import MLPActor, load_actor
from workbench.models.errors import ConfigError, DataFormatError

__all__ = [
    "DEFAULT_FORCE",
    "N_OBSERVATIONS",
    "OBSERVATION_SCALES",
    "SHIPPED_POLICIES",
    "CartPolePolicy",
    "CartPolePopulationController",
    "MissingPolicyError",
    "cartpole_observation",
    "cartpole_sac",
    "cartpole_sac_snes",
    "cartpole_td3",
    "cartpole_td3_snes",
    "load_cartpole_policy",
    "shipped_cartpole_path",
    "shipped_cartpole_policy",
]

#: Action scale [N] of an actor whose metadata gives none (the paper's force bound).
DEFAULT_FORCE = 2.5

#: Scales of the observation's position and velocities: cart position [m], cart velocity [m/s], pole rate [rad/s].
OBSERVATION_SCALES = (2.0, 5.0, 10.0)

#: Width of `cartpole_observation`.
N_OBSERVATIONS = 5

#: Shipped policy files by factory (in ``controllers/data/cartpole/``).
SHIPPED_POLICIES = {
    "cartpole_sac": "sac.npz",
    "cartpole_td3": "td3.npz",
    "cartpole_sac_snes": "sac-snes.npz",
    "cartpole_td3_snes": "td3-snes.npz",
}


class MissingPolicyError(DataFormatError, FileNotFoundError):
    """A shipped cart-pole policy file does not exist (yet)."""


def cartpole_observation(x: np.ndarray) -> np.ndarray:
    """The policy's observation of cart-pole states, ``x`` (B, 4) -> (B, 5) float32.

    Parameters
    ----------
    x : ndarray, shape (B, 4)
        States ``[s, theta, ds, dtheta]`` in [m, rad, m/s, rad/s] (``theta = 0`` hangs, ``pi`` is upright).

    Returns
    -------
    ndarray, shape (B, 5), float32
        ``[s / 2, cos theta, sin theta, ds / 5, dtheta / 10]`` (`OBSERVATION_SCALES`): the angle as its cosine
        and sine, so the observation has no seam anywhere; no clipping (the scales only bring the usual values
        to order 1).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 4:
        raise ConfigError(f"expected cart-pole states of shape (B, 4), got {x.shape}")
    s_scale, v_scale, w_scale = OBSERVATION_SCALES
    obs = np.empty((x.shape[0], N_OBSERVATIONS), dtype=np.float64)
    obs[:, 0] = x[:, 0] / s_scale
    obs[:, 1] = np.cos(x[:, 1])
    obs[:, 2] = np.sin(x[:, 1])
    obs[:, 3] = x[:, 2] / v_scale
    obs[:, 4] = x[:, 3] / w_scale
    return obs.astype(np.float32)


def _check_actor(actor: MLPActor) -> float:
    """The force scale [N] of a cart-pole actor; a `DataFormatError` for an actor of another system."""
    from workbench.models.systems import CARTPOLE, SYSTEMS

    system = actor.metadata.get("system", "cartpole")
    if system not in SYSTEMS or SYSTEMS[system].model is not CARTPOLE:
        raise DataFormatError(f"the actor was trained for the {system}, not the cartpole")
    if actor.weights[0].shape[1] != N_OBSERVATIONS or actor.features != "raw":
        raise DataFormatError(
            f"a cart-pole actor takes the {N_OBSERVATIONS} raw observations of cartpole_observation, this one "
            f"{actor.weights[0].shape[1]} ({actor.features} features)"
        )
    force = float(actor.metadata.get("force", DEFAULT_FORCE))
    if not (np.isfinite(force) and force > 0):
        raise DataFormatError(f"the actor's force scale must be > 0 N, got {force!r}")
    return force


class CartPolePolicy(BatchControllerBase):
    """A learned cart-pole actor as a batch controller: its deterministic action at every call.

    Parameters
    ----------
    actor : MLPActor
        Takes `cartpole_observation` (5 inputs), returns one action in [-1, 1].
    force : float, optional
        Action scale [N] (default: the actor's ``metadata["force"]``, else 2.5 N).

    Notes
    -----
    Stateless: ``reset_batch`` has nothing to rebuild. The output is the force on the cart, shape (B, 1) [N].
    """

    def __init__(self, actor: MLPActor, *, force: float | None = None) -> None:
        own = _check_actor(actor)
        self.actor = actor
        self.force = float(own if force is None else force)

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        a = self.actor(cartpole_observation(x))
        return (self.force * np.asarray(a, dtype=float)).reshape(-1, 1)


class CartPolePopulationController(BatchControllerBase):
    """A population of cart-pole actors as one batch controller (the SNES fine-tuning's batch).

    Row ``c K + k`` runs candidate ``c`` (``K`` = ``population.rows_per_candidate``); the action is the greedy
    one, ``tanh`` of the candidate's pre-activation, scaled to ``force`` [N].

    Parameters
    ----------
    population : ActorPopulation
        Candidates of one cart-pole actor's architecture (5 raw inputs).
    force : float
        Action scale [N].
    """

    def __init__(self, population: ActorPopulation, *, force: float = DEFAULT_FORCE) -> None:
        if population.features != "raw":
            raise ConfigError(f"a cart-pole population takes raw observations, not {population.features!r} features")
        self.population = population
        self.force = float(force)

    def reset_batch(self, n: int) -> None:
        if n != self.population.n_rows:
            raise ConfigError(f"this population drives {self.population.n_rows} rollouts, the simulator has {n}")

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        obs = cartpole_observation(x)
        rows = None if index.size == self.population.n_rows else index
        a = np.tanh(self.population.preactivation(obs, rows))
        return (self.force * a.astype(float)).reshape(-1, 1)


def load_cartpole_policy(path: str | os.PathLike[str], *, force: float | None = None) -> CartPolePolicy:
    """A `CartPolePolicy` from an exported actor file (``.npz``).

    Raises
    ------
    DataFormatError
        The file is missing, unreadable or not a cart-pole actor (the message names the file).
    """
    actor = load_actor(path)
    try:
        return CartPolePolicy(actor, force=force)
    except DataFormatError as exc:
        raise DataFormatError(f"{path}: {exc}") from exc


def shipped_cartpole_path(name: str, directory: str | os.PathLike[str] | None = None) -> Path:
    """Path of a shipped policy file, ``controllers/data/cartpole/<name>`` (e.g. ``sac-snes.npz``), or in
    ``directory``."""
    if directory is not None:
        return Path(directory) / name
    from importlib import resources

    return Path(str(resources.files("workbench.controllers").joinpath("data").joinpath("cartpole").joinpath(name)))


def shipped_cartpole_policy(
    factory: str, system: Any = "cartpole", config: Any = None, *, directory: str | os.PathLike[str] | None = None
) -> CartPolePolicy:
    """The shipped policy of ``factory`` (a key of `SHIPPED_POLICIES`) from ``controllers/data/cartpole/`` (or
    ``directory``).

    Raises
    ------
    ConfigError
        ``system`` is not the cart-pole, a configuration is given, or ``factory`` is unknown.
    MissingPolicyError
        The file does not exist (the message names it and the command that makes it).
    DataFormatError
        The file is not a cart-pole actor.
    """
    from workbench.models.systems import CARTPOLE, get_system

    name = getattr(system, "name", system)
    if get_system(name).model is not CARTPOLE:
        raise ConfigError(f"{factory} is a cart-pole controller, not one for the {name}")
    if config:
        raise ConfigError(f"{factory} takes no configuration, got {config!r}")
    if factory not in SHIPPED_POLICIES:
        raise ConfigError(f"unknown shipped cart-pole policy {factory!r}; known: {', '.join(SHIPPED_POLICIES)}")
    path = shipped_cartpole_path(SHIPPED_POLICIES[factory], directory)
    if not path.is_file():
        raise MissingPolicyError(
            f"{path}: the shipped cart-pole policy does not exist yet; make it with 'workbench train cartpole-paper "
            f"--out runs/cartpole-paper --workers 2', then ship with the same command and '--resume --stages \"\" "
            f"--ship controllers/data/cartpole' (README, 'Cart-pole: the paper's experiment')"
        )
    return load_cartpole_policy(path)


def cartpole_sac(system: Any = "cartpole", config: Any = None) -> CartPolePolicy:
    """The shipped SAC policy of the cart-pole experiment at episode 1000 (``controllers/data/cartpole/sac.npz``)."""
    return shipped_cartpole_policy("cartpole_sac", system, config)


def cartpole_td3(system: Any = "cartpole", config: Any = None) -> CartPolePolicy:
    """The shipped TD3 policy at episode 1000 (``controllers/data/cartpole/td3.npz``)."""
    return shipped_cartpole_policy("cartpole_td3", system, config)


def cartpole_sac_snes(system: Any = "cartpole", config: Any = None) -> CartPolePolicy:
    """The shipped SAC policy fine-tuned by SNES (``controllers/data/cartpole/sac-snes.npz``)."""
    return shipped_cartpole_policy("cartpole_sac_snes", system, config)


def cartpole_td3_snes(system: Any = "cartpole", config: Any = None) -> CartPolePolicy:
    """The shipped TD3 policy fine-tuned by SNES (``controllers/data/cartpole/td3-snes.npz``)."""
    return shipped_cartpole_policy("cartpole_td3_snes", system, config)


def policy_controller(path: str | os.PathLike[str], system: Any) -> CartPolePolicy:
    """The controller of an exported actor file on the cart-pole ``system`` (the cart-pole's
    `workbench.models.systems.PlantModel.policy_loader`)."""
    return load_cartpole_policy(path)
