"""EvolSAC building blocks: an actor's parameters as one flat vector, a population of actors run as one batch,
and the paper's action noise for fine-tuning.

The deployed EvolSAC controller is a plain `workbench.controllers.sac.SACController` around the fine-tuned actor; what
lives here serves the fine-tuning (``workbench.training.evolsac``), where a whole SNES population is simulated
as one batched rollout.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from workbench.controllers.base import BatchControllerBase
from workbench.controllers.sac import MLPActor, normalize_observation, observation_features
from workbench.models.errors import ConfigError
from workbench.models.systems import actuated_joint, check_system

__all__ = ["ActorLayout", "ActorPopulation", "PopulationController"]

#: Which parameters fine-tuning may change: the hidden layers (SB3's ``latent_pi``, as the paper) or all.
ParameterSet = Literal["hidden", "all"]


@dataclass(frozen=True)
class ActorLayout:
    """Where the free parameters of an actor sit in a flat vector.

    Attributes
    ----------
    base : MLPActor
        The actor that supplies the fixed parameters (and the starting point).
    parameters : {"hidden", "all"}
        ``"hidden"``: every layer but the action head (the ``latent_pi`` MLP, 67,072 numbers for [256, 256]);
        ``"all"``: the head too.
    """

    base: MLPActor
    parameters: ParameterSet = "hidden"

    def __post_init__(self) -> None:
        if self.parameters not in ("hidden", "all"):
            raise ConfigError(f"parameters must be 'hidden' or 'all', got {self.parameters!r}")
        if self.parameters == "hidden" and len(self.base.weights) < 2:
            raise ConfigError("an actor without hidden layers has no 'hidden' parameters; use 'all'")

    @property
    def free_layers(self) -> int:
        """Number of leading layers that are free."""
        n = len(self.base.weights)
        return n - 1 if self.parameters == "hidden" else n

    @property
    def size(self) -> int:
        """Length of the flat vector."""
        return int(sum(w.size + b.size for w, b in self._free()))

    def _free(self) -> list[tuple[np.ndarray, np.ndarray]]:
        return list(zip(self.base.weights, self.base.biases, strict=True))[: self.free_layers]

    def flatten(self, actor: MLPActor | None = None) -> np.ndarray:
        """The free parameters of ``actor`` (default: the base) as a float32 vector (size,): W0, b0, W1, b1, ..."""
        actor = self.base if actor is None else actor
        parts = []
        for w, b in list(zip(actor.weights, actor.biases, strict=True))[: self.free_layers]:
            parts += [w.ravel(), b.ravel()]
        return np.concatenate(parts).astype(np.float32)

    def stacked(self, flat: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Layer weights (P, out, in) and biases (P, out) of ``P`` flat vectors ``flat`` (P, size)."""
        flat = np.asarray(flat, dtype=np.float32)
        if flat.ndim != 2 or flat.shape[1] != self.size:
            raise ConfigError(f"expected parameter vectors of shape (P, {self.size}), got {flat.shape}")
        p = flat.shape[0]
        weights, biases, at = [], [], 0
        for w, b in self._free():
            weights.append(flat[:, at : at + w.size].reshape(p, *w.shape))
            at += w.size
            biases.append(flat[:, at : at + b.size].reshape(p, b.size))
            at += b.size
        for w, b in list(zip(self.base.weights, self.base.biases, strict=True))[self.free_layers :]:
            weights.append(np.broadcast_to(w, (p, *w.shape)))
            biases.append(np.broadcast_to(b, (p, b.size)))
        return weights, biases

    def actor(self, flat: np.ndarray, **metadata: object) -> MLPActor:
        """One actor from one flat vector (size,), with the base's metadata updated by ``metadata``."""
        weights, biases = self.stacked(np.asarray(flat, dtype=np.float32)[None, :])
        return MLPActor(
            tuple(np.array(w[0]) for w in weights),
            tuple(np.array(b[0]) for b in biases),
            {**self.base.metadata, **metadata},
        )


class ActorPopulation:
    """``P`` actors of one architecture, evaluated together with batched matrix products (``numpy.matmul``).

    Every candidate drives the same number ``K`` of rollouts; rows are candidate-major (row ``c K + k`` is
    candidate ``c``'s rollout ``k``). A candidate's actions do not depend on the other candidates: ``matmul``
    multiplies each candidate's (K, in) block with its own matrices by the same BLAS product as a population of
    one, or `workbench.controllers.sac.MLPActor` on K rows (below its torch threshold), so all three agree bit for bit.

    Parameters
    ----------
    layout : ActorLayout
    flat : ndarray, shape (P, layout.size)
        The candidates' free parameters.
    rows_per_candidate : int
        ``K``.
    """

    def __init__(self, layout: ActorLayout, flat: np.ndarray, rows_per_candidate: int = 1) -> None:
        if rows_per_candidate < 1:
            raise ConfigError(f"rows_per_candidate must be >= 1, got {rows_per_candidate}")
        weights, biases = layout.stacked(flat)
        self.size = int(np.asarray(flat).shape[0])
        self.rows_per_candidate = int(rows_per_candidate)
        self.features = layout.base.features
        self._w = [np.ascontiguousarray(np.swapaxes(w, 1, 2)) for w in weights]  # (P, in, out)
        self._b = [np.ascontiguousarray(b)[:, None, :] for b in biases]  # (P, 1, out)

    @property
    def n_rows(self) -> int:
        return self.size * self.rows_per_candidate

    def preactivation(self, obs: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Pre-tanh action (B,) float32 of each row: ``obs`` (B, 4) for ``rows`` (B,) (default: all rows in order).

        A subset of rows is computed inside the full batch (the other rows see zeros), so a row's value never
        depends on which other rows are still running.
        """
        obs = np.ascontiguousarray(obs, dtype=np.float32)
        if rows is not None:
            full = np.zeros((self.n_rows, obs.shape[1]), dtype=np.float32)
            full[rows] = obs
            return self.preactivation(full)[rows]
        h = observation_features(obs, self.features).reshape(self.size, self.rows_per_candidate, -1)
        last = len(self._w) - 1
        for i, (w, b) in enumerate(zip(self._w, self._b, strict=True)):
            h = np.matmul(h, w)
            h += b
            if i < last:
                np.maximum(h, 0.0, out=h)
        return h.reshape(-1)


class PopulationController(BatchControllerBase):
    """A population of actors as one batch controller, with the paper's fine-tuning noise.

    At every call (every 2 ms in the protocol) each row takes its candidate's greedy action, adds Gaussian
    noise of standard deviation ``action_noise`` before the tanh squashing (``a = tanh(atanh(a_greedy) + σ ε)``,
    i.e. on the pre-activation) and scales it to ``torque``.

    Parameters
    ----------
    population : ActorPopulation
    system : {"acrobot", "pendubot"}
    action_noise : float or sequence of float
        σ, one for all rows or one per candidate (0: the greedy action).
    noise_seed : int
        Seed of the action noise.
    noise_keys : sequence of int, optional
        Noise stream of each of a candidate's ``K`` rollouts (default ``0..K-1``): row ``c K + k`` draws from
        ``SeedSequence(noise_seed, spawn_key=(noise_keys[k],))``, the same for every candidate (common random
        numbers, which make the candidates' ranking less noisy).
    n_steps : int
        Steps per rollout (noise is drawn up front).
    dt : float
        Control period [s] (maps the call time to the step).
    torque, max_velocity : float
        Action scale [Nm] and observation velocity scale [rad/s].
    """

    def __init__(
        self,
        population: ActorPopulation,
        system: str,
        *,
        action_noise: float | Sequence[float] = 0.0,
        noise_seed: int = 0,
        noise_keys: Sequence[int] | None = None,
        n_steps: int = 5000,
        dt: float = 0.002,
        torque: float = 3.0,
        max_velocity: float = 50.0,
    ) -> None:
        self.population = population
        self.system = check_system(system)
        k = population.rows_per_candidate
        sigma = np.broadcast_to(np.asarray(action_noise, dtype=float), (population.size,))
        if not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
            raise ConfigError(f"action_noise must be finite and >= 0, got {action_noise!r}")
        self.noise_keys = list(range(k)) if noise_keys is None else [int(v) for v in noise_keys]
        if len(self.noise_keys) != k:
            raise ConfigError(f"noise_keys has {len(self.noise_keys)} entries for {k} rollouts per candidate")
        self.n_steps, self.dt = int(n_steps), float(dt)
        self.torque, self.max_velocity = float(torque), float(max_velocity)
        self._joint = actuated_joint(system)
        self._sigma_rows = np.repeat(sigma, k)
        self._noise = None
        if np.any(sigma > 0):
            per_key = np.stack(
                [np.random.default_rng(np.random.SeedSequence(noise_seed, spawn_key=(key,))).standard_normal(
                    self.n_steps + 1) for key in self.noise_keys]
            )  # fmt: skip
            self._noise = np.ascontiguousarray((np.tile(per_key, (population.size, 1)) * self._sigma_rows[:, None]).T)

    def reset_batch(self, n: int) -> None:
        if n != self.population.n_rows:
            raise ConfigError(f"this population drives {self.population.n_rows} rollouts, the simulator has {n}")

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        obs = normalize_observation(np.asarray(x, dtype=float), self.max_velocity)
        all_rows = index.size == self.population.n_rows
        pre = self.population.preactivation(obs, None if all_rows else index)
        if self._noise is None:
            a = np.tanh(pre)  # float32, as the deployed actor
        else:
            step = min(round(t / self.dt), self.n_steps)
            a = np.tanh(pre + (self._noise[step] if all_rows else self._noise[step, index]))
        u = np.zeros((pre.size, 2))
        u[:, self._joint] = self.torque * a
        return u
