"""What a batched SNES fitness returns, whatever the system (`workbench.training.evolsac.PopulationFitness` for
the double pendulum, `workbench.training.cartpole_fitness.CartPoleFitness` for the cart-pole)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FitnessResult"]


@dataclass(frozen=True)
class FitnessResult:
    """Fitness of ``P`` candidates.

    Attributes
    ----------
    fitness : ndarray (P,)
        The objective, maximised (0 for failed or non-finite double-pendulum rollouts; minus the swing-up time
        [s] on the cart-pole).
    performance : ndarray (P,)
        The protocol's score of the performance rollout: the v2 performance score, or the cart-pole's swing-up
        time [s] (the horizon when it never swings up).
    success_fraction : ndarray (P,)
        Successes over the robustness conditions (NaN for the performance objective and the cart-pole).
    """

    fitness: np.ndarray
    performance: np.ndarray
    success_fraction: np.ndarray
