"""The cart-pole swing-up time of learned actors: one policy (the RL runs' evaluations) or a whole SNES population
simulated as one batch (the fine-tuning's fitness).

A run is the protocol's: from hanging at rest over the origin, ``T = 3 s`` at the system's ``dt = 0.01 s`` in the
common simulator (`workbench.simulator.simulate`, RK4, the system's nominal plant under its 2.5 N bound, no
disturbance), scored by `workbench.suites.cartpole.scores.swingup_time_or_horizon` on the protocol's grid (every
0.05 s): a run that never swings up (or fails) scores the horizon, 3 s. The SNES fitness is minus that time.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from workbench.controllers.cartpole_policy import DEFAULT_FORCE, CartPolePolicy, CartPolePopulationController
from workbench.controllers.evolsac import ActorLayout, ActorPopulation
from workbench.controllers.sac import MLPActor
from workbench.errors import ConfigError
from workbench.models.systems import CARTPOLE_SWINGUP, get_system
from workbench.simulator import Scenario, SimulationConfig, simulate
from workbench.suites.cartpole.scores import CartPoleSwingupProtocol, swingup_time_or_horizon, tip_distance
from workbench.training.cartpole_env import cartpole_plant
from workbench.training.fitness import FitnessResult
from workbench.trajectory import Rollouts

__all__ = [
    "TIE_CLIP",
    "TIE_WEIGHT",
    "CartPoleFitness",
    "evaluate_cartpole_actor",
    "on_protocol_grid",
    "protocol_runs",
    "swingup_times",
]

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


def protocol_runs(controller: Any, n: int, plant: str | None = None) -> Rollouts:
    """``n`` runs of ``controller`` as the protocol's (from hanging at rest, 3 s at 0.01 s, no disturbance) on the
    parameter set ``plant`` (`workbench.training.cartpole_env.cartpole_plant`; None: the nominal plant)."""
    system = get_system(SYSTEM)
    scenario = Scenario(plant=cartpole_plant(plant), label=CARTPOLE_SWINGUP)
    config = SimulationConfig(dt=system.dt, t_final=system.horizon)
    return simulate(controller, [scenario] * n, config=config)


def swingup_times(
    rollouts: Rollouts, protocol: CartPoleSwingupProtocol | None = None, *, plant: str | None = None
) -> np.ndarray:
    """`swingup_time_or_horizon` [s] of every rollout (B,) of a cart-pole batch, on the protocol's grid.

    ``plant`` names the parameter set the rollouts ran on (its pole length places the upright tip); None: the
    nominal plant.
    """
    protocol = protocol if protocol is not None else CartPoleSwingupProtocol()
    length = cartpole_plant(plant).L
    times, x = on_protocol_grid(rollouts.t, rollouts.x, protocol)
    return np.array([swingup_time_or_horizon(times, xi, length, protocol=protocol) for xi in x])


def evaluate_cartpole_actor(actor: MLPActor, plant: str | None = None) -> float:
    """Swing-up time [s] (3 s when never up) of an actor's deterministic run from hanging, on the parameter set
    ``plant`` (`workbench.training.cartpole_env.cartpole_plant`; None: the nominal plant)."""
    return float(swingup_times(protocol_runs(CartPolePolicy(actor), 1, plant), plant=plant)[0])


#: Weight [s/m] of the mean tip distance in the tie-broken fitness, and the distance it is clipped at [m]: at
#: most 0.004 * 10 = 0.04 s, less than one step of the protocol's 0.05 s grid, so it orders only equal times.
TIE_WEIGHT, TIE_CLIP = 0.004, 10.0


class CartPoleFitness:
    """The SNES fitness of a population of cart-pole actors: minus each candidate's swing-up time [s].

    With ``tie_break``, candidates of equal swing-up time (most of all the many that never swing up and score
    the horizon) are ordered by their run's mean tip distance to the upright tip (the paper's surrogate reward):
    fitness ``-(time + TIE_WEIGHT * min(mean distance, TIE_CLIP))``, which never reorders different times.

    All candidates run together, one row each, as one batch of the common simulator (`swingup_times`); the run
    is deterministic (no action noise: the fitness is the protocol's own score), so a candidate's fitness does
    not depend on its population.

    Parameters
    ----------
    layout : ActorLayout
        Maps flat parameter vectors to actors (the start actor's architecture).
    tie_break : bool
        Break ties of the swing-up time by the mean tip distance.
    plant : str or None
        Parameter set of the fitness runs (`workbench.training.cartpole_env.cartpole_plant`; None: nominal).
    """

    #: A candidate's fitness is its own noiseless score (`workbench.training.evolsac` keeps the best candidate).
    deterministic = True

    def __init__(self, layout: ActorLayout, *, tie_break: bool = False, plant: str | None = None) -> None:
        self.layout = layout
        self.tie_break = bool(tie_break)
        self.plant = plant
        self.force = float(layout.base.metadata.get("force", DEFAULT_FORCE))

    def _rollouts(self, flat: np.ndarray) -> Rollouts:
        flat = np.atleast_2d(np.asarray(flat, dtype=np.float32))
        population = ActorPopulation(self.layout, flat)
        return protocol_runs(CartPolePopulationController(population, force=self.force), flat.shape[0], self.plant)

    def swingup_times(self, flat: np.ndarray) -> np.ndarray:
        """Swing-up times [s] (P,) of the candidates ``flat`` (P, layout.size)."""
        return swingup_times(self._rollouts(flat), plant=self.plant)

    def _times_and_fitness(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rollouts = self._rollouts(flat)
        times = swingup_times(rollouts, plant=self.plant)
        if not self.tie_break:
            return times, -times
        length = cartpole_plant(self.plant).L
        distance = np.nan_to_num(tip_distance(rollouts.x, length).mean(axis=1), nan=TIE_CLIP)
        return times, -(times + TIE_WEIGHT * np.minimum(distance, TIE_CLIP))

    def __call__(self, flat: np.ndarray, generation: int = 0) -> np.ndarray:
        """Fitness (P,) = minus the swing-up times (tie-broken, see the class); ``generation`` is unused."""
        return self._times_and_fitness(flat)[1]

    def evaluate(
        self, flat: np.ndarray, *, generation: int, action_noise: float | Sequence[float] | None = None
    ) -> FitnessResult:
        """The fine-tuning's result of the candidates ``flat`` (P, layout.size) (`workbench.training.evolsac`).

        ``fitness`` is minus the swing-up time (tie-broken, see the class), ``performance`` the swing-up time [s]
        itself, ``success_fraction`` NaN. ``action_noise`` must be 0 (or None): the fitness run has no noise.
        """
        if action_noise is not None and np.any(np.asarray(action_noise, dtype=float) != 0.0):
            raise ConfigError("the cart-pole fitness is the deterministic swing-up run: action_noise must be 0")
        times, fitness = self._times_and_fitness(flat)
        return FitnessResult(fitness, times, np.full(times.size, np.nan))
