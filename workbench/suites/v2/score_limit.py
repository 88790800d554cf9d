"""The v2 performance score's limit as the simulator and the scorer see it: record, replay, reference row.

`workbench.controllers.v2_score_limit` finds a torque sequence by optimising the score on the symbolic model. Its run
is then **recorded** through the project's simulator under the performance protocol, with a TVLQR along the
optimum (`record_limit_run`): the corrections are of the size of the optimiser's dynamics tolerance, and the
recorded applied torques are what ships. Replayed open loop (`replay_open_loop`, `workbench.controllers.trajectory.
OpenLoop`), they give the recorded run bit for bit on the same arithmetic; that replayed score is the limit
row's figure.

Why not replay the optimiser's torques directly: after the swing-up the run holds the upright for about 8 s,
an unstable equilibrium (its unstable mode grows as e^(9.35 t), on both systems), so open loop the last bits of
difference between two RK4 implementations grow past the 0.45 m threshold within a few seconds. For the
same reason the open-loop replay is exact only where the arithmetic is the recording's; on another CPU (other
SIMD paths for sin and cos) `replay_stabilised` replays the shipped run under a TVLQR along it instead, which
keeps the hold and reproduces the score to round-off.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from workbench.controllers.baselines import TVLQRConfig, tvlqr_reference
from workbench.controllers.trajectory import (
    OpenLoop,
    ReferenceTrajectory,
    StoredGainController,
    write_reference_csv,
)
from workbench.controllers.v2_score_limit import limit_data_dir, read_shipped_limit
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import DOUBLE_PENDULUM, System
from workbench.suites.v2.performance import PerformanceResult, run_performance

__all__ = [
    "LimitRow",
    "limit_reference_row",
    "record_limit_run",
    "replay_open_loop",
    "replay_stabilised",
    "write_limit",
]

#: Weights of the recording's TVLQR (any stabilising weights do: it corrects only round-off-sized errors).
RECORDING_TVLQR = TVLQRConfig(Q=(10.0, 10.0, 1.0, 1.0), R=1.0)


def _reference(x: np.ndarray, u: np.ndarray, dt: float) -> ReferenceTrajectory:
    n = x.shape[0]
    return ReferenceTrajectory(t=np.arange(n) * dt, x=x, u=u, K=np.zeros((n, 2, 4)), k=np.zeros((n, 2)))


def record_limit_run(system: System, x: np.ndarray, u: np.ndarray, *, dt: float = 0.002
                     ) -> tuple[PerformanceResult, ReferenceTrajectory]:  # fmt: skip
    """Run the optimiser's solution through the performance protocol, TVLQR-stabilised.

    Parameters
    ----------
    system : System
        The acrobot or the pendubot.
    x : ndarray, shape (5000, 4)
        The optimiser's states at ``k dt`` [rad, rad, rad/s, rad/s].
    u : ndarray, shape (5000, 2)
        Its torques [Nm] on ``[k dt, (k + 1) dt)``.
    dt : float
        The protocol's step [s].

    Returns
    -------
    result : PerformanceResult
        The recorded run and its criteria.
    recorded : ReferenceTrajectory
        The recorded states and applied torques (gains zero: `replay_stabilised` recomputes the recording's):
        what ships.
    """
    name = system.require_model(DOUBLE_PENDULUM).name
    reference = tvlqr_reference(_reference(np.asarray(x, float), np.asarray(u, float), dt), name, RECORDING_TVLQR)
    params = v2_parameters(name)
    result = run_performance(StoredGainController(reference, params.torque_limit), system)
    traj = result.trajectory
    recorded = _reference(traj.x, traj.u, dt)
    return result, recorded


def replay_open_loop(system: System, u: np.ndarray, *, dt: float = 0.002) -> PerformanceResult:
    """The torques ``u`` (5000, 2) [Nm], one per step, replayed open loop under the performance protocol."""
    return run_performance(OpenLoop(np.asarray(u, float), dt), system.require_model(DOUBLE_PENDULUM))


def replay_stabilised(system: System, recorded: ReferenceTrajectory) -> PerformanceResult:
    """``recorded`` replayed with a TVLQR along it (`RECORDING_TVLQR`): on the recorded states the feedback is
    zero, so on the recording's arithmetic this is the open-loop replay; elsewhere it keeps the hold."""
    name = system.require_model(DOUBLE_PENDULUM).name
    reference = tvlqr_reference(recorded, name, RECORDING_TVLQR)
    return run_performance(StoredGainController(reference, v2_parameters(name).torque_limit), system)


def write_limit(system: System, recorded: ReferenceTrajectory, meta: dict[str, Any], directory: Path | None = None
                ) -> tuple[Path, Path]:  # fmt: skip
    """Write the recorded run (gzip CSV, `workbench.controllers.trajectory.REFERENCE_COLUMNS`) and its JSON sidecar."""
    directory = directory if directory is not None else limit_data_dir()
    directory.mkdir(parents=True, exist_ok=True)
    csv = write_reference_csv(recorded, directory / f"{system.name}_v2_limit.csv.gz")
    sidecar = directory / f"{system.name}_v2_limit.json"
    sidecar.write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return csv, sidecar


@dataclass(frozen=True)
class LimitRow:
    """The reference row of a v2 board: the best performance score found (a lower estimate of the limit).

    Attributes
    ----------
    system : str
    score : float
        The replayed run's RealAI score.
    criteria : dict
        Its criteria (`workbench.scores.PerformanceCriteria.as_dict`).
    how : str
        How it was found, one line for the board.
    meta : dict
        The sidecar (starts, scan, wall time, command).
    """

    system: str
    score: float
    criteria: dict[str, float]
    how: str
    meta: dict[str, Any]


def limit_reference_row(system: System) -> LimitRow:
    """The reference row's data from the shipped run (the sidecar's figures, made by the replay)."""
    _, meta = read_shipped_limit(system.name)
    how = (f"direct optimisation of S (IPOPT, RK4 multiple shooting), swing-up time scanned on the 2 ms grid, "
           f"best of {meta['starts']} starts, replayed open loop: a lower estimate of the limit")  # fmt: skip
    return LimitRow(system=meta["system"], score=float(meta["score"]), criteria=dict(meta["criteria"]), how=how,
                    meta=meta)  # fmt: skip
