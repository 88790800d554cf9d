"""The cart-pole swing-up time of learned actors: one policy (the RL runs' evaluations) or a whole SNES population
simulated as one batch (the fine-tuning's fitness).

A run is the protocol's: from hanging at rest over the origin, ``T = 3 s`` at the system's ``dt = 0.01 s`` in the
common simulator (`workbench.simulator.simulate`, RK4, the system's nominal plant under its 2.5 N bound, no
disturbance), scored by `workbench.cartpole_scores.swingup_time_or_horizon` on the protocol's grid (every
0.05 s): a run that never swings up (or fails) scores the horizon, 3 s. The SNES fitness is minus that time.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers.cartpole_policy import DEFAULT_FORCE, CartPolePolicy, CartPolePopulationController
from controllers.evolsac import ActorLayout, ActorPopulation
from controllers.sac import MLPActor
from models.systems import get_system
from workbench.cartpole_scores import CartPoleSwingupProtocol, swingup_time_or_horizon
from workbench.errors import ConfigError
from workbench.simulator import Scenario, SimulationConfig, simulate
from workbench.training.fitness import FitnessResult
from workbench.trajectory import Rollouts

__all__ = ["CartPoleFitness", "evaluate_cartpole_actor", "on_protocol_grid", "swingup_times"]

SYSTEM = "cartpole"


def on_protocol_grid(t: np.ndarray, x: np.ndarray, protocol: CartPoleSwingupProtocol) -> tuple[np.ndarray, np.ndarray]:
    """The samples of a run at the protocol's times (every 0.05 s).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Simulation times [s] (a finer grid holding the protocol's, e.g. every 0.01 s).
    x : ndarray, shape (..., N, 4)
        States at ``t``.

    Returns
    -------
    (ndarray (M,), ndarray (..., M, 4))
        `CartPoleSwingupProtocol.times` and the states there.

    Raises
    ------
    ConfigError
        ``t`` does not hold every protocol time (to 1e-6 s).
    """
    times = protocol.times()
    idx = np.clip(np.searchsorted(t, times - 1e-6), 0, t.size - 1)
    if not np.allclose(t[idx], times, atol=1e-6, rtol=0.0):
        raise ConfigError(f"the run's times do not hold the protocol's grid of {protocol.dt} s")
    return times, x[..., idx, :]


def _run(controller: Any, n: int) -> Rollouts:
    system = get_system(SYSTEM)
    scenario = Scenario(plant=system.nominal_parameters(), label="cartpole-swingup")
    config = SimulationConfig(dt=system.dt, t_final=system.horizon)
    return simulate(controller, [scenario] * n, config=config)


def swingup_times(rollouts: Rollouts, protocol: CartPoleSwingupProtocol | None = None) -> np.ndarray:
    """`swingup_time_or_horizon` [s] of every rollout (B,) of a cart-pole batch, on the protocol's grid."""
    protocol = protocol if protocol is not None else CartPoleSwingupProtocol()
    length = get_system(SYSTEM).nominal_parameters().L
    times, x = on_protocol_grid(rollouts.t, rollouts.x, protocol)
    return np.array([swingup_time_or_horizon(times, xi, length, protocol=protocol) for xi in x])


def evaluate_cartpole_actor(actor: MLPActor) -> float:
    """Swing-up time [s] (3 s when never up) of an actor's deterministic run from hanging."""
    return float(swingup_times(_run(CartPolePolicy(actor), 1))[0])


class CartPoleFitness:
    """The SNES fitness of a population of cart-pole actors: minus each candidate's swing-up time [s].

    All candidates run together, one row each, as one batch of the common simulator (`swingup_times`); the run
    is deterministic (no action noise: the fitness is the protocol's own score), so a candidate's fitness does
    not depend on its population.

    Parameters
    ----------
    layout : ActorLayout
        Maps flat parameter vectors to actors (the start actor's architecture).
    """

    #: A candidate's fitness is its own noiseless score (`workbench.training.evolsac` keeps the best candidate).
    deterministic = True

    def __init__(self, layout: ActorLayout) -> None:
        self.layout = layout
        self.force = float(layout.base.metadata.get("force", DEFAULT_FORCE))

    def swingup_times(self, flat: np.ndarray) -> np.ndarray:
        """Swing-up times [s] (P,) of the candidates ``flat`` (P, layout.size)."""
        flat = np.atleast_2d(np.asarray(flat, dtype=np.float32))
        population = ActorPopulation(self.layout, flat)
        return swingup_times(_run(CartPolePopulationController(population, force=self.force), flat.shape[0]))

    def __call__(self, flat: np.ndarray, generation: int = 0) -> np.ndarray:
        """Fitness (P,) = minus the swing-up times; ``generation`` is unused (the run has no noise)."""
        return -self.swingup_times(flat)

    def evaluate(
        self, flat: np.ndarray, *, generation: int, action_noise: float | Sequence[float] | None = None
    ) -> FitnessResult:
        """The fine-tuning's result of the candidates ``flat`` (P, layout.size) (`workbench.training.evolsac`).

        ``fitness`` is minus the swing-up time, ``performance`` the swing-up time [s] itself,
        ``success_fraction`` NaN. ``action_noise`` must be 0 (or None): the fitness run has no noise.
        """
        if action_noise is not None and np.any(np.asarray(action_noise, dtype=float) != 0.0):
            raise ConfigError("the cart-pole fitness is the deterministic swing-up run: action_noise must be 0")
        times = self.swingup_times(flat)
        return FitnessResult(-times, times, np.full(times.size, np.nan))
