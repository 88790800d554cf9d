"""Robust entries: an estimator and friction compensation in front of an existing controller.

`robust_front` composes the parts of `workbench.controllers.estimation` and `workbench.controllers.friction` around any
controller: the measured state goes through a model-based Kalman filter (optionally behind a delay predictor)
and the controller with its friction compensation acts on the estimate. `tvlqr_robust` puts that front on our
TVLQR, `tvlqr_robust_gains` on a TVLQR with robust gains (`TUNED_ROBUST_GAINS`), `evolsac_robust_kf` on the
shipped ``evolsac-robust`` policy; `tvlqr_robust_catch` is ``tvlqr-robust-gains`` with the LQR catch backed by a
long-horizon MPC (`workbench.controllers.robust_catch`), and `tvlqr_robust_adaptive` that entry with a predictor that
identifies the measurement delay online (`workbench.controllers.delay_identification`). The settings (`TUNED_FRONT`)
were
chosen on robustness seeds 0-4 (`benchmarks/robust_entries.py`; the README gives the held-out seeds beside them).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from workbench.controllers.baselines import (
    TUNED_TVLQR,
    ModelSpread,
    TVLQRConfig,
    shipped_reference,
    tvlqr,
    tvlqr_reference,
)
from workbench.controllers.combined import GoalBox
from workbench.controllers.delay_identification import DelayIdentifyingPredictor
from workbench.controllers.estimation import (
    DelayPredictor,
    EstimatedController,
    Estimator,
    KalmanConfig,
    ModelKalmanFilter,
)
from workbench.controllers.friction import FrictionCompensated, FrictionModel
from workbench.controllers.robust_catch import CatchConfig, DeadlineSwitchingController, robust_catch
from workbench.controllers.trajectory import StoredGainController
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.errors import ConfigError
from workbench.models.systems import DOUBLE_PENDULUM, System, check_system

__all__ = [
    "TUNED_FRONT",
    "TUNED_ROBUST_GAINS",
    "TUNED_ROBUST_TVLQR",
    "FrontConfig",
    "evolsac_robust_kf",
    "robust_front",
    "tvlqr_robust",
    "tvlqr_robust_adaptive",
    "tvlqr_robust_catch",
    "tvlqr_robust_gains",
]


@dataclass(frozen=True, kw_only=True)
class FrontConfig:
    """What sits in front of the controller.

    Attributes
    ----------
    kalman : KalmanConfig or None
        The model Kalman filter's noise settings; None: no filter (the controller sees the measurement).
    delay_steps : int
        Delay assumed by the predictor [2 ms steps]; 0: no predictor. Needs ``kalman``.
    identify_delay : int
        Largest delay [2 ms steps] the predictor identifies online (`DelayIdentifyingPredictor`); it then
        predicts ``delay_steps`` beyond the identified delay (at no delay, what the fixed predictor of
        ``delay_steps`` does). 0: no identification, the delay assumed is ``delay_steps``. Needs ``kalman``.
    friction : FrictionModel or None
        Friction compensated on the actuated joint; None: none.
    """

    kalman: KalmanConfig | None = field(default_factory=KalmanConfig)
    delay_steps: int = 0
    identify_delay: int = 0
    friction: FrictionModel | None = None

    def __post_init__(self) -> None:
        if int(self.delay_steps) != self.delay_steps or self.delay_steps < 0:
            raise ConfigError(f"delay_steps must be an integer >= 0, got {self.delay_steps!r}")
        if int(self.identify_delay) != self.identify_delay or self.identify_delay < 0:
            raise ConfigError(f"identify_delay must be an integer >= 0, got {self.identify_delay!r}")
        if (self.delay_steps or self.identify_delay) and self.kalman is None:
            raise ConfigError("the delay predictor rolls a filtered estimate forward: it needs kalman settings")


def robust_front(controller: Any, system: str, config: FrontConfig, *, torque: float = 6.0) -> Any:
    """``controller`` behind friction compensation and an estimator (see `FrontConfig`).

    Parameters
    ----------
    controller : batch or scalar controller
    system : {"acrobot", "pendubot"}
    config : FrontConfig
    torque : float
        The controller's torque limit on the actuated joint [Nm] (the compensation's clip; the model's
        actuated joint).
    """
    params = v2_parameters(check_system(system), torque)
    if config.friction is not None:
        controller = FrictionCompensated(controller, config.friction, params.torque_limit)
    if config.kalman is None:
        return controller
    estimator: Estimator = ModelKalmanFilter(params, config.kalman)
    if config.identify_delay:
        estimator = DelayIdentifyingPredictor(estimator, params, config.identify_delay, lead=config.delay_steps)
    elif config.delay_steps:
        estimator = DelayPredictor(estimator, params, config.delay_steps)
    return EstimatedController(controller, estimator)


#: Front settings of the registered entries, per entry and system. ``tvlqr-robust``: the predictor's delay chosen
#: among 0, 2, 3, 4 steps on robustness seeds 0-4 (final score); no friction compensation: the grid's friction
#: range is centred on the nominal 0 and a compensation gain only shifts the window of passing values (measured:
#: b 0.02 moves it by 0.02), so the gain robust over the +-b, +-cf range is 0. ``evolsac-robust-kf``: the same
#: front; on the acrobot its delay chosen among 0, 2, 4, 6 steps on seeds 0-4 (final 0.667, 0.677, 0.674, 0.677).
TUNED_FRONT: dict[str, dict[str, FrontConfig]] = {
    "tvlqr-robust": {
        "acrobot": FrontConfig(kalman=KalmanConfig(), delay_steps=2),
        "pendubot": FrontConfig(kalman=KalmanConfig(), delay_steps=2),
    },
    "evolsac-robust-kf": {
        "acrobot": FrontConfig(kalman=KalmanConfig(), delay_steps=2),
        "pendubot": FrontConfig(kalman=KalmanConfig(), delay_steps=2),
    },
    # the delay identified among 0-20 steps (0-40 ms, the v2 grid's range) and tvlqr-robust's 2 steps predicted
    # beyond it; the identifier's settings are its defaults, chosen before any grid run (not tuned)
    "tvlqr-robust-adaptive": {
        "acrobot": FrontConfig(kalman=KalmanConfig(), delay_steps=2, identify_delay=20),
        "pendubot": FrontConfig(kalman=KalmanConfig(), delay_steps=2, identify_delay=20),
    },
}
#: TVLQR weights of ``tvlqr-robust`` (the tracking behind the front; `TUNED_TVLQR` unless stated).
TUNED_ROBUST_TVLQR: dict[str, TVLQRConfig] = dict(TUNED_TVLQR)


def tvlqr_robust(system: System, front: FrontConfig | None = None, tracking: TVLQRConfig | None = None) -> Any:
    """Our TVLQR (weights `TUNED_ROBUST_TVLQR`) behind the tuned front (`TUNED_FRONT`)."""
    name = system.require_model(DOUBLE_PENDULUM).name
    inner = tvlqr(system, tracking if tracking is not None else TUNED_ROBUST_TVLQR[name])
    return robust_front(inner, name, front if front is not None else TUNED_FRONT["tvlqr-robust"][name])


#: TVLQR weights of ``tvlqr-robust-gains`` (issue 17, part 3), chosen on the model sub-score (noise-free: the same
#: on every seed) and then checked on robustness seeds 0-4: heavier position than velocity weights, and the gains
#: designed over a spread of models (`ModelSpread`: half of each inertial grid range, the nominal model weighted
#: 0.2) where that helped. Held-out seeds 100-109 in the README.
TUNED_ROBUST_GAINS: dict[str, TVLQRConfig] = {
    "acrobot": replace(TUNED_TVLQR["acrobot"], Q=(100.0, 300.0, 1.0, 1.0)),
    "pendubot": replace(TUNED_TVLQR["pendubot"], Q=(1000.0, 3000.0, 1.0, 1.0), spread=ModelSpread(nominal_weight=0.2)),
}


def tvlqr_robust_gains(system: System, front: FrontConfig | None = None) -> Any:
    """``tvlqr-robust`` with the robust-gain TVLQR weights `TUNED_ROBUST_GAINS` behind the same front."""
    return tvlqr_robust(system, front, TUNED_ROBUST_GAINS[system.require_model(DOUBLE_PENDULUM).name])


def tvlqr_robust_catch(system: System, front: FrontConfig | None = None, catch: CatchConfig | None = None) -> Any:
    """``tvlqr-robust-gains`` (same tracking, switch box and front) whose LQR hands the states it cannot hold to a
    long-horizon iLQR-MPC (`workbench.controllers.robust_catch.CatchSupervisor`, default `CatchConfig`); the catch also
    takes over when the reference ends, wherever the swing-up is (`DeadlineSwitchingController`)."""
    name = system.require_model(DOUBLE_PENDULUM).name
    tracking = TUNED_ROBUST_GAINS[name]
    params = v2_parameters(name)
    reference = tvlqr_reference(shipped_reference(name), name, tracking)
    tracker = StoredGainController(reference, params.torque_limit, wrap_angles=True)
    # the catch also takes the swing-ups that have not reached the switch box when the reference ends
    deadline = float(reference.t[-1]) + reference.dt
    inner = DeadlineSwitchingController(tracker, robust_catch(name, catch), GoalBox(eps=tracking.switch_eps), deadline)
    return robust_front(inner, name, front if front is not None else TUNED_FRONT["tvlqr-robust"][name])


def tvlqr_robust_adaptive(system: System, front: FrontConfig | None = None, catch: CatchConfig | None = None) -> Any:
    """``tvlqr-robust-catch`` whose delay predictor identifies the measurement delay online
    (`workbench.controllers.delay_identification.DelayIdentifyingPredictor`, 0-40 ms) instead of assuming none; both
    predict
    2 steps (4 ms) beyond it."""
    name = system.require_model(DOUBLE_PENDULUM).name
    config = front if front is not None else TUNED_FRONT["tvlqr-robust-adaptive"][name]
    return tvlqr_robust_catch(system, config, catch)


def evolsac_robust_kf(system: System, front: FrontConfig | None = None) -> Any:
    """The shipped ``evolsac-robust`` policy (3 Nm) behind the tuned front (`TUNED_FRONT`)."""
    from workbench.controllers.sac import DEFAULT_TORQUE, shipped_evolsac_robust

    name = system.require_model(DOUBLE_PENDULUM).name
    config = front if front is not None else TUNED_FRONT["evolsac-robust-kf"][name]
    return robust_front(shipped_evolsac_robust(system), name, config, torque=DEFAULT_TORQUE)
