"""The AI Olympics v2 performance protocol (spec 1.5, 2.2, 3.1)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from workbench.models.double_pendulum.parameters import as_double_pendulum, v2_parameters
from workbench.models.systems import AI_OLYMPICS_V2, System
from workbench.results import ResultView
from workbench.scores import PerformanceCriteria, performance_criteria
from workbench.simulator import Scenario, SimulationConfig, simulate
from workbench.trajectory import Trajectory

__all__ = ["PROTOCOL_VERSION", "PerformanceResult", "performance_scenario", "run_performance"]

PROTOCOL_VERSION = AI_OLYMPICS_V2


def performance_scenario(system: System, bound: float = 6.0) -> Scenario:
    """The performance leaderboard's plant: v2 nominal model, B = identity, passive torque clipped to 0.

    Raises
    ------
    UnsupportedProtocolError
        ``system`` (the cart-pole) has no v2 performance protocol.
    """
    system.require_protocol(AI_OLYMPICS_V2)
    return Scenario(plant=v2_parameters(system.name, bound), actuation="full", label="performance")


@dataclass(frozen=True, repr=False)
class PerformanceResult(ResultView):
    """A performance run: the trajectory (5000 rows) and its criteria and score (``print`` shows the criteria,
    ``to_frame()`` them as one row, as the leaderboard's performance columns)."""

    system: str
    trajectory: Trajectory
    criteria: PerformanceCriteria

    @property
    def score(self) -> float:
        """The RealAI score (0 without a swing-up)."""
        return self.criteria.score

    def as_dict(self) -> dict[str, float]:
        """The criteria and the score by name."""
        return self.criteria.as_dict()

    def figures(self) -> dict[str, Any]:
        """The criteria and the score."""
        return dict(self.criteria.as_dict())

    def counts(self) -> str | None:
        failure = self.trajectory.failure
        return f"the controller failed: {failure}" if failure else None


def run_performance(
    controller: Any,
    system: System,
    *,
    bound: float = 6.0,
    progress: Callable[[int, int], None] | None = None,
) -> PerformanceResult:
    """Simulate ``controller`` under the v2 performance protocol and score it.

    10 s from the hanging state at dt 0.002 s with RK4 (5000 steps), plant limit ``bound`` [Nm] on the
    actuated joint (6; the published EvolSAC runs used 3, spec 1.5).
    """
    scenario = performance_scenario(system, bound)
    rollouts = simulate(controller, scenario, config=SimulationConfig(), progress=progress)
    traj = rollouts[0]
    params = as_double_pendulum(scenario.plant)
    return PerformanceResult(system.name, traj, performance_criteria(traj, l1=params.l1, l2=params.l2))
