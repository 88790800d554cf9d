"""``tvlqr-robust-limit``: the robust front and catch of ``tvlqr-robust-adaptive`` tracking the near-limit swing-up.

The reference is the shipped limit run of the v2 performance score (`controllers.v2_score_limit`, made by
``benchmarks/v2_score_limit.py``) up to where it is at the upright at rest. The tracking weights, the catch and
the front are those of ``tvlqr-robust-adaptive`` (`controllers.robust.tvlqr_robust_catch`, `TUNED_FRONT`
``["tvlqr-robust-adaptive"]``); the box where the catch takes over early is smaller (`LIMIT_SWITCH_EPS`). On the
nominal plant the tracking error is round-off, so the performance is the limit run's up to the hand-over.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.baselines import tvlqr_reference
from controllers.combined import GoalBox
from controllers.robust import TUNED_FRONT, TUNED_ROBUST_GAINS, FrontConfig, robust_front
from controllers.robust_catch import CatchConfig, DeadlineSwitchingController, robust_catch
from controllers.trajectory import ReferenceTrajectory, StoredGainController
from controllers.v2_score_limit import read_shipped_limit
from models.parameters import v2_parameters
from models.systems import check_system

__all__ = ["limit_reference", "tvlqr_robust_limit"]


def limit_reference(system: str, rest: float = 1e-8) -> ReferenceTrajectory:
    """The shipped limit run of ``system`` up to where it comes to rest at the upright, gains zeroed.

    The run ends at the step after its last actuated torque above ``rest`` [Nm] (after it, the recording's
    corrections of round-off size), so the hand-over to the catch at the reference's end is smooth.

    Raises
    ------
    DataFormatError
        The shipped run is missing.
    """
    run, _ = read_shipped_limit(check_system(system))
    active = np.flatnonzero(np.abs(run.u).max(axis=1) > rest)
    end = min(run.t.size, int(active[-1]) + 2 if active.size else 2)
    return ReferenceTrajectory(t=run.t[:end], x=run.x[:end], u=run.u[:end], K=np.zeros((end, 2, 4)),
                               k=np.zeros((end, 2)))  # fmt: skip


#: The box where the catch takes over before the reference ends: small, since the reference itself comes to rest at
#: the upright (entering ``tvlqr-robust-adaptive``'s box, the LQR's torque differs from the reference's by up to
#: 0.44 Nm, one step that costs the smoothness term 0.02 of the score on the nominal pendubot).
LIMIT_SWITCH_EPS = (0.02, 0.02, 0.1, 0.1)


def tvlqr_robust_limit(system: str, front: FrontConfig | None = None, catch: CatchConfig | None = None,
                       switch_eps: tuple[float, float, float, float] = LIMIT_SWITCH_EPS) -> Any:  # fmt: skip
    """``tvlqr-robust-adaptive`` (tracking weights `TUNED_ROBUST_GAINS`, catch and front) along `limit_reference`
    instead of the shipped minimum-effort swing-up, handing over to the catch in the box ``switch_eps`` or at the
    reference's end."""
    system = check_system(system)
    tracking = TUNED_ROBUST_GAINS[system]
    params = v2_parameters(system)
    reference = tvlqr_reference(limit_reference(system), system, tracking)
    tracker = StoredGainController(reference, params.torque_limit, wrap_angles=True)
    deadline = float(reference.t[-1]) + reference.dt  # the catch takes what has not reached the box by then
    inner = DeadlineSwitchingController(tracker, robust_catch(system, catch), GoalBox(eps=switch_eps), deadline)
    config = front if front is not None else TUNED_FRONT["tvlqr-robust-adaptive"][system]
    return robust_front(inner, system, config)
