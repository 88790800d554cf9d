"""``tvlqr-robust-limit``: the robust front and catch of ``tvlqr-robust-adaptive`` tracking the near-limit swing-up.

The reference is the shipped limit run of the v2 performance score (`controllers.v2_score_limit`, made by
``benchmarks/v2_score_limit.py``) up to ``settle`` after its swing-up time, where the run is at the upright at
rest; the tracking, switch box, catch and front are those of ``tvlqr-robust-adaptive``
(`controllers.robust.tvlqr_robust_catch` with `TUNED_FRONT` ``["tvlqr-robust-adaptive"]``). On the nominal plant
the tracking error is round-off, so the performance is the limit run's up to the front's estimation error; the
robustness comes from the same parts as that entry's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.baselines import tvlqr_reference
from controllers.combined import GoalBox
from controllers.robust import TUNED_FRONT, TUNED_ROBUST_GAINS, FrontConfig, robust_front
from controllers.robust_catch import CatchConfig, DeadlineSwitchingController, robust_catch
from controllers.trajectory import ReferenceTrajectory, StoredGainController
from controllers.v2_score_limit import V2LimitConfig, first_up_sample, read_shipped_limit
from models.errors import ConfigError
from models.parameters import v2_parameters
from models.systems import check_system

__all__ = ["limit_reference", "tvlqr_robust_limit"]


def limit_reference(system: str, settle: float = 0.8) -> ReferenceTrajectory:
    """The shipped limit run of ``system`` up to ``settle`` [s] after its swing-up time, gains zeroed.

    Raises
    ------
    ConfigError
        ``settle`` is not positive.
    DataFormatError
        The shipped run is missing.
    """
    if not settle > 0:
        raise ConfigError(f"settle must be > 0 s, got {settle!r}")
    run, _ = read_shipped_limit(check_system(system))
    j = first_up_sample(V2LimitConfig(system=system), run.x)
    end = min(run.t.size, j + round(settle / run.dt) + 1)
    return ReferenceTrajectory(t=run.t[:end], x=run.x[:end], u=run.u[:end], K=np.zeros((end, 2, 4)),
                               k=np.zeros((end, 2)))  # fmt: skip


def tvlqr_robust_limit(system: str, front: FrontConfig | None = None, catch: CatchConfig | None = None) -> Any:
    """``tvlqr-robust-adaptive`` (tracking weights `TUNED_ROBUST_GAINS`, its switch box, catch and front) along
    `limit_reference` instead of the shipped minimum-effort swing-up."""
    system = check_system(system)
    tracking = TUNED_ROBUST_GAINS[system]
    params = v2_parameters(system)
    reference = tvlqr_reference(limit_reference(system), system, tracking)
    tracker = StoredGainController(reference, params.torque_limit, wrap_angles=True)
    deadline = float(reference.t[-1]) + reference.dt  # the catch takes what has not reached the box by then
    inner = DeadlineSwitchingController(
        tracker, robust_catch(system, catch), GoalBox(eps=tracking.switch_eps), deadline
    )
    config = front if front is not None else TUNED_FRONT["tvlqr-robust-adaptive"][system]
    return robust_front(inner, system, config)
