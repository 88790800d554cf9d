"""``tvlqr-robust-limit-margin``: ``tvlqr-robust-limit``'s controller along a margined near-limit swing-up.

The controller is ``tvlqr-robust-limit``'s (`workbench.controllers.robust_limit`: TVLQR tracking, the catch of
``tvlqr-robust-adaptive``, the limit entry's front and switch box), along a reference with some margin from the
limit run, made by
``benchmarks/v2_score_limit.py --starts shipped --first-up J --torque-limit 5.4`` (the shipped limit run as the
start, the height required from the later first up sample ``J`` instead of the optimum's, the torque bounded by
0.9 of the plant's 6 Nm; `read_margin_run`, ``controllers/data/score_limit_margin/``):

========  ==========  ============  ==================  ===========  =============  ================
system    J required  swing-up [s]  limit run's [s]     score        limit's score  max |u| [Nm]
========  ==========  ============  ==================  ===========  =============  ================
acrobot   700         1.314         1.210               0.712698     0.713247       1.63
pendubot  720         1.428         1.252               0.697437     0.699365       3.02
========  ==========  ============  ==================  ===========  =============  ================

The torque bound is not active: the limit runs use at most 1.61 Nm (acrobot) and 2.94 Nm (pendubot) of the 6 Nm,
since the score's torque and energy terms keep them low, so a margin of 0.85-0.95 of the bound gives the same run
and the tracking already has 4.4 / 3.0 Nm of headroom for its corrections. What the margin buys is time: the
swing-up may come later (the optimiser brings it up before the required sample, 0.10 / 0.18 s after the limit
run's).

On the acrobot the tracking gains are designed over a spread of models (`MARGIN_TRACKING`), which the pendubot's
already are. Chosen on in-sample data only (the model test, whose runs are the same under every seed, and the
performance run; the figures in ``docs/results/robust-entries.md``): of the model test's 147 runs over the
parameters where ``tvlqr-robust-limit`` fails (m1r1, I1, b1, cf1, m2r2, m2, I2; it passes every Ir, b2, cf2 run),
``tvlqr-robust-limit`` fails 67, the spread gains along the limit run 60, 3x heavier positions (Q = 300, 900, 1, 1)
72, the later reference with the limit entry's gains 68.
"""

from __future__ import annotations

from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from workbench.controllers.baselines import ModelSpread, TVLQRConfig, tvlqr_reference
from workbench.controllers.combined import GoalBox
from workbench.controllers.estimation import KalmanConfig
from workbench.controllers.robust import TUNED_ROBUST_GAINS, FrontConfig, robust_front
from workbench.controllers.robust_catch import CatchConfig, DeadlineSwitchingController, robust_catch
from workbench.controllers.robust_limit import LIMIT_FRONT, LIMIT_SWITCH_EPS
from workbench.controllers.trajectory import ReferenceTrajectory, StoredGainController
from workbench.controllers.v2_score_limit import read_shipped_limit
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import DOUBLE_PENDULUM, System, check_system

__all__ = ["MARGIN_FRONT", "MARGIN_SWITCH_EPS", "MARGIN_TRACKING", "margin_data_dir", "margin_reference",
           "read_margin_run", "tvlqr_robust_limit_margin"]  # fmt: skip


def margin_data_dir() -> Path:
    """The folder of the shipped margined runs (``controllers/data/score_limit_margin``)."""
    data = resources.files("workbench.controllers").joinpath("data").joinpath("score_limit_margin")
    with resources.as_file(data) as path:
        return Path(path)


def read_margin_run(system: str) -> tuple[ReferenceTrajectory, dict[str, Any]]:
    """The shipped margined run of ``system`` (5000 rows at 2 ms, gains zero) and its sidecar (score,
    criteria, the optimiser's torque bound and first up sample, the command that made it).

    Raises
    ------
    DataFormatError
        The files are missing.
    """
    return read_shipped_limit(check_system(system), margin_data_dir())


def margin_reference(system: str, rest: float = 1e-8) -> ReferenceTrajectory:
    """The shipped margined run of ``system`` up to where it comes to rest at the upright, gains zeroed.

    The run ends at the step after its last actuated torque above ``rest`` [Nm] (as
    `workbench.controllers.robust_limit.limit_reference` cuts the limit run).

    Raises
    ------
    DataFormatError
        The shipped run is missing.
    """
    run, _ = read_margin_run(system)
    active = np.flatnonzero(np.abs(run.u).max(axis=1) > rest)
    end = min(run.t.size, int(active[-1]) + 2 if active.size else 2)
    return ReferenceTrajectory(t=run.t[:end], x=run.x[:end], u=run.u[:end], K=np.zeros((end, 2, 4)),
                               k=np.zeros((end, 2)))  # fmt: skip


#: TVLQR weights of the tracking, per system: `TUNED_ROBUST_GAINS`, with the acrobot's gains designed over a spread
#: of models (`ModelSpread`, the nominal model weighted 0.2, as the pendubot's already are). Chosen on the model
#: test (the same runs under every seed) and the performance run, see the module docstring.
MARGIN_TRACKING: dict[str, TVLQRConfig] = {
    "acrobot": replace(TUNED_ROBUST_GAINS["acrobot"], spread=ModelSpread(nominal_weight=0.2)),
    "pendubot": TUNED_ROBUST_GAINS["pendubot"],
}
#: The front per system: ``tvlqr-robust-limit``'s (`LIMIT_FRONT`), with the acrobot's Kalman filter assuming a
#: velocity measurement noise of 1.0 rad/s instead of 0.2 (it then leans more on the model and the exact angles).
#: Chosen on the tuning seeds 0-4 of the velocity-noise test (mean 0.886 -> 1.000; 0.5 rad/s did the same) and on
#: the in-sample model test and performance run (model 0.643 -> 0.652, 0.5 rad/s: 0.643; performance unchanged).
MARGIN_FRONT: dict[str, FrontConfig] = {
    "acrobot": replace(LIMIT_FRONT["acrobot"], kalman=KalmanConfig(velocity_noise=1.0)),
    "pendubot": LIMIT_FRONT["pendubot"],
}
#: The box where the catch takes over before the reference ends, per system: ``tvlqr-robust-limit``'s
#: (`LIMIT_SWITCH_EPS`; ``tvlqr-robust-adaptive``'s box (0.1, 0.1, 0.5, 0.5) costs the acrobot 0.074 of its
#: performance, 0.639 against 0.713, measured).
MARGIN_SWITCH_EPS: dict[str, tuple[float, float, float, float]] = dict(LIMIT_SWITCH_EPS)


def tvlqr_robust_limit_margin(system: System, front: FrontConfig | None = None, catch: CatchConfig | None = None,
                              switch_eps: tuple[float, float, float, float] | None = None,
                              tracking: TVLQRConfig | None = None) -> Any:  # fmt: skip
    """The TVLQR (weights ``tracking``, default `MARGIN_TRACKING`) along `margin_reference`, handing over to
    ``tvlqr-robust-adaptive``'s catch in the box ``switch_eps`` (default `MARGIN_SWITCH_EPS`) or at the
    reference's end, behind the front ``front`` (default `MARGIN_FRONT`)."""
    name = system.require_model(DOUBLE_PENDULUM).name
    config = tracking if tracking is not None else MARGIN_TRACKING[name]
    reference = tvlqr_reference(margin_reference(name), name, config)
    tracker = StoredGainController(reference, v2_parameters(name).torque_limit, wrap_angles=True)
    deadline = float(reference.t[-1]) + reference.dt  # the catch takes what has not reached the box by then
    box = GoalBox(eps=switch_eps if switch_eps is not None else MARGIN_SWITCH_EPS[name])
    inner = DeadlineSwitchingController(tracker, robust_catch(name, catch), box, deadline)
    return robust_front(inner, name, front if front is not None else MARGIN_FRONT[name])
