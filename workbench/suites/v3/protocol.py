"""The v3 run: 60 s from the hanging state under 15 resets, through `workbench.simulator.simulate`.

The plant (spec ai-olympics-v3 §1): the v2 model (model_1.1: no friction, no motor inertia), B = identity and
+-6 Nm on *both* joints (the official ``mpar_nolim``), RK4 at 0.002 s, 30 000 steps (accumulated float time).
The entry runs inside a `workbench.suites.v3.supervisor.ResetSupervisor`; one rollout per schedule, all in one
batch (a batch controller's 60 s run over B schedules costs one simulation of 30 000 steps).

Two modes:

``official`` (`run_official`)
    The official rules with the legacy draw made explicit: the schedule of the seed the run used (default 333
    acrobot / 777 pendubot with no prior draws: the schedule of the published ``mcpilco`` and ``prx_*`` runs,
    §4.4). What agreement with the official runs is possible: the schedule and the reset torques are the
    official ones (tested against hand computations from numpy's legacy generator and the PID's formula), and
    scoring a given trajectory is exact (§3). A re-simulation is not: the official runs are chaotic and already
    differ between two numpy versions of the official code after 20-40 s (§4.3), so a figure of ours in official
    mode is comparable to a published one statistically (one draw of a noisy 60 s estimate), not bit for bit.
    One deviation, in both modes: the entry's passive-joint torque is zeroed outside resets (supervisor docstring).
``seeded`` (`run_seeded`, ours, "v3-seeded", §6)
    One run per seed with the schedule of ``RandomState(seed)`` alone, windows of exactly 100 steps and the
    cleaned PID; several seeds, the mean with a 95 % Student t interval.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.errors import ConfigError
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import DOUBLE_PENDULUM, System
from workbench.simulator import Scenario, SimulationConfig, simulate
from workbench.statistics import Interval, mean_interval
from workbench.suites.v3.resets import PLANT_LIMIT, T_FINAL, ResetSchedule, official_schedule, seeded_schedule
from workbench.suites.v3.score import V3Criteria, v3_criteria
from workbench.suites.v3.supervisor import Mode, ResetSupervisor

if TYPE_CHECKING:
    import pandas as pd

    from workbench.trajectory import Trajectory

__all__ = ["OFFICIAL_SEEDS", "PROTOCOL_VERSION", "SEEDED_PROTOCOL", "V3Result", "V3Run", "run_official", "run_seeded",
           "run_v3", "score_run", "v3_config", "v3_scenario"]  # fmt: skip

PROTOCOL_VERSION = "ai-olympics-v3"
SEEDED_PROTOCOL = "workbench-v3-seeded-v1"
#: The legacy seeds of the simulation scripts (commented out there; the published schedules, §4.4).
OFFICIAL_SEEDS = {"acrobot": 333, "pendubot": 777}


def v3_scenario(system: System) -> Scenario:
    """The v3 plant: the v2 model, B = identity, +-6 Nm on both joints."""
    plant = v2_parameters(system.require_model(DOUBLE_PENDULUM).name).replace(torque_limit=(PLANT_LIMIT, PLANT_LIMIT))
    return Scenario(plant=plant, actuation="full", label="v3")


def v3_config() -> SimulationConfig:
    """60 s at 0.002 s with RK4 from the hanging state (30 000 steps)."""
    return SimulationConfig(dt=0.002, t_final=T_FINAL)


@dataclass(frozen=True)
class V3Run:
    """One 60 s run: its schedule, trajectory, criteria and the reset windows it had.

    Attributes
    ----------
    system : str
    mode : {"official", "seeded"}
    schedule : ResetSchedule or None
        None for a trajectory scored as it is (`score_run`).
    trajectory : Trajectory
        30 000 rows; row ``i`` the true state at ``t_i`` and the applied torques (reset torques included).
    criteria : V3Criteria
    starts, ends : ndarray, shape (15,)
        Time [s] of each reset's first step and of the first step after it (NaN: not reached).
    """

    system: str
    mode: Mode
    schedule: ResetSchedule | None
    trajectory: Trajectory
    criteria: V3Criteria
    starts: np.ndarray
    ends: np.ndarray

    @property
    def score(self) -> float:
        """The v3 score (uptime / 60)."""
        return self.criteria.score

    def as_dict(self) -> dict[str, Any]:
        """Criteria, mode, schedule and reset windows (JSON-ready)."""
        return {**self.criteria.as_dict(), "mode": self.mode,
                "schedule": None if self.schedule is None else self.schedule.as_dict(),
                "reset_starts": self.starts.tolist(), "reset_ends": self.ends.tolist(),
                "failure": self.trajectory.failure}  # fmt: skip

    def to_frame(self) -> pd.DataFrame:
        """One row: system, mode, seed, swing-ups, uptime [s], score."""
        import pandas as pd

        seed = None if self.schedule is None else self.schedule.seed
        return pd.DataFrame([{"system": self.system, "mode": self.mode, "seed": seed, **self.criteria.as_dict()}])

    def _repr_html_(self) -> str:
        return str(self.to_frame().to_html(index=False))


def score_run(trajectory: Trajectory, system: System) -> V3Run:
    """A given trajectory scored under the v3 rules (no schedule, no reset windows known)."""
    params = v2_parameters(system.require_model(DOUBLE_PENDULUM).name)
    return V3Run(system.name, "official", None, trajectory, v3_criteria(trajectory, l1=params.l1, l2=params.l2),
                 np.empty(0), np.empty(0))  # fmt: skip


def run_v3(controller: Any, system: System, schedules: Sequence[ResetSchedule], *, mode: Mode,
           progress: Callable[[int, int], None] | None = None) -> tuple[V3Run, ...]:  # fmt: skip
    """Simulate ``controller`` under the v3 resets, one rollout per schedule in one batch, and score each.

    Parameters
    ----------
    controller : object
        A batch or scalar controller of ``system``.
    system : System
        The acrobot or the pendubot.
    schedules : sequence of ResetSchedule
    mode : {"official", "seeded"}
        The supervisor's rules (`ResetSupervisor`).
    progress : callable, optional
        ``progress(steps_done, 30000)``.
    """
    system.require_model(DOUBLE_PENDULUM)
    if not schedules:
        raise ConfigError("run_v3 needs at least one reset schedule")
    config = v3_config()
    supervisor = ResetSupervisor(controller, system, schedules, mode=mode, dt=config.dt)
    scenario = v3_scenario(system)
    rollouts = simulate(supervisor, [scenario] * len(schedules), config=config, progress=progress)
    params = scenario.plant
    runs = []
    for i, schedule in enumerate(schedules):
        traj = rollouts[i]
        runs.append(V3Run(system.name, mode, schedule, traj, v3_criteria(traj, l1=params.l1, l2=params.l2),  # type: ignore[union-attr]
                          supervisor.starts[i].copy(), supervisor.ends[i].copy()))  # fmt: skip
    return tuple(runs)


def run_official(controller: Any, system: System, *, seed: int | None = None, prior_words: int = 0,
                 version: str = "april", progress: Callable[[int, int], None] | None = None) -> V3Run:  # fmt: skip
    """One run under the official rules and the official draw of legacy seed ``seed`` (default `OFFICIAL_SEEDS`)
    after ``prior_words`` 32-bit words (`workbench.suites.v3.resets.official_schedule`)."""
    legacy = OFFICIAL_SEEDS[system.require_model(DOUBLE_PENDULUM).name] if seed is None else seed
    schedule = official_schedule(legacy, prior_words=prior_words, version=version)  # type: ignore[arg-type]
    return run_v3(controller, system, [schedule], mode="official", progress=progress)[0]


@dataclass(frozen=True)
class V3Result:
    """Seeded runs of one entry (ours, "v3-seeded") and their mean with its 95 % interval."""

    system: str
    runs: tuple[V3Run, ...]

    @property
    def seeds(self) -> tuple[int, ...]:
        """The seed of each run."""
        return tuple(-1 if r.schedule is None else r.schedule.seed for r in self.runs)

    @property
    def interval(self) -> Interval:
        """Mean score over the seeds with its 95 % Student t interval (a seed is one sample of the schedule)."""
        return mean_interval([r.score for r in self.runs])

    def summary(self) -> dict[str, float]:
        """Mean score with its interval bounds, mean uptime [s] and swing-ups, and the number of seeds."""
        iv = self.interval
        return {"score": iv.mean, "low": iv.low, "high": iv.high, "seeds": len(self.runs),
                "uptime": float(np.mean([r.criteria.uptime for r in self.runs])),
                "swingups": float(np.mean([r.criteria.swingups for r in self.runs]))}  # fmt: skip

    def to_json(self) -> dict[str, Any]:
        """Protocol, summary and every run (criteria, schedule, reset windows)."""
        return {"protocol": SEEDED_PROTOCOL, "system": self.system, "summary": self.summary(),
                "runs": [r.as_dict() for r in self.runs]}  # fmt: skip

    def to_frame(self) -> pd.DataFrame:
        """One row per seed: seed, swing-ups, uptime [s], score."""
        import pandas as pd

        return pd.DataFrame([{"system": self.system, "seed": s, **r.criteria.as_dict()}
                             for s, r in zip(self.seeds, self.runs, strict=True)])  # fmt: skip


def run_seeded(controller: Any, system: System, seeds: Sequence[int],
               progress: Callable[[int, int], None] | None = None) -> V3Result:  # fmt: skip
    """The seeded variant (ours) over ``seeds``, all in one batch."""
    if not seeds:
        raise ConfigError("run_seeded needs at least one seed")
    runs = run_v3(controller, system, [seeded_schedule(int(s)) for s in seeds], mode="seeded", progress=progress)
    return V3Result(system.require_model(DOUBLE_PENDULUM).name, runs)
