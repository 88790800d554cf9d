"""``tvlqr-robust-limit``: the robust front and catch of ``tvlqr-robust-adaptive`` tracking the near-limit swing-up.

The reference is the shipped limit run of the v2 performance score (`workbench.controllers.v2_score_limit`, made by
``benchmarks/v2_score_limit.py``) up to where it is at the upright at rest. The tracking weights, the catch and
the front are those of ``tvlqr-robust-adaptive`` (`workbench.controllers.robust.tvlqr_robust_catch`, `TUNED_FRONT`
``["tvlqr-robust-adaptive"]``), except the box where the catch takes over early (`LIMIT_SWITCH_EPS`) and, on the
acrobot, the delay predictor's lead (`LIMIT_FRONT`). On the
nominal plant the tracking error is round-off, so the performance is the limit run's up to the hand-over.

Measured (issue 35; ``benchmarks/robust_entries.py --entries tvlqr-robust-limit --seeds 100``, held-out seed 100
only, one grid each): acrobot performance 0.7132, robustness 0.907 (model 0.681, velocity noise 0.762, the
others 1.000), final 0.810; pendubot performance 0.6959, robustness 0.969 (model 0.814, the others 1.000),
final 0.832. ``tvlqr-robust-adaptive`` on held-out seeds 100-109: robustness 0.929 / 0.973.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from workbench.controllers.baselines import tvlqr_reference
from workbench.controllers.combined import GoalBox
from workbench.controllers.estimation import KalmanConfig
from workbench.controllers.robust import TUNED_FRONT, TUNED_ROBUST_GAINS, FrontConfig, robust_front
from workbench.controllers.robust_catch import CatchConfig, DeadlineSwitchingController, robust_catch
from workbench.controllers.trajectory import ReferenceTrajectory, StoredGainController
from workbench.controllers.v2_score_limit import read_shipped_limit
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import DOUBLE_PENDULUM, System, check_system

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


#: The box where the catch takes over before the reference ends, per system: small, since the reference itself
#: comes to rest at the upright (entering ``tvlqr-robust-adaptive``'s box, the LQR's torque differs from the
#: reference's by up to 0.44 Nm, one step that costs the pendubot's smoothness term 0.02 of the score); none on
#: the acrobot, where even a 0.02 rad box costs 0.003 (nominal performance, measured; the catch then takes over at
#: the reference's end).
LIMIT_SWITCH_EPS: dict[str, tuple[float, float, float, float]] = {
    "acrobot": (0.0, 0.0, 0.0, 0.0),
    "pendubot": (0.02, 0.02, 0.1, 0.1),
}
#: The front per system: ``tvlqr-robust-adaptive``'s, except that on the acrobot the predictor leads the identified
#: delay by 0 steps instead of 2. The lead stands in the last commands for those not sent yet, and the acrobot's
#: limit run steps its torque at once (0 -> several Nm at t = 0): with a lead of 2 the prediction is off there
#: and the tracking's corrections cost 0.04 of the nominal score (0.674 against 0.713; lead 1: 0.690). Chosen on
#: the nominal performance only; robustness on held-out seed 100 in the report of issue 35.
LIMIT_FRONT: dict[str, FrontConfig] = {
    "acrobot": FrontConfig(kalman=KalmanConfig(), delay_steps=0, identify_delay=20),
    "pendubot": TUNED_FRONT["tvlqr-robust-adaptive"]["pendubot"],
}


def tvlqr_robust_limit(system: System, front: FrontConfig | None = None, catch: CatchConfig | None = None,
                       switch_eps: tuple[float, float, float, float] | None = None) -> Any:  # fmt: skip
    """``tvlqr-robust-adaptive`` (tracking weights `TUNED_ROBUST_GAINS`, catch) along `limit_reference` instead of
    the shipped minimum-effort swing-up, behind the front ``front`` (default `LIMIT_FRONT`), handing over to the
    catch in the box ``switch_eps`` (default `LIMIT_SWITCH_EPS`) or at the reference's end."""
    name = system.require_model(DOUBLE_PENDULUM).name
    tracking = TUNED_ROBUST_GAINS[name]
    params = v2_parameters(name)
    reference = tvlqr_reference(limit_reference(name), name, tracking)
    tracker = StoredGainController(reference, params.torque_limit, wrap_angles=True)
    deadline = float(reference.t[-1]) + reference.dt  # the catch takes what has not reached the box by then
    box = GoalBox(eps=switch_eps if switch_eps is not None else LIMIT_SWITCH_EPS[name])
    inner = DeadlineSwitchingController(tracker, robust_catch(name, catch), box, deadline)
    config = front if front is not None else LIMIT_FRONT[name]
    return robust_front(inner, name, config)
