"""The model-based baselines built on the shipped swing-up trajectories: TVLQR and iLQR with Riccati gains.

Both track the reference of `workbench.controllers.swingup` (stored in ``controllers/data/trajectories/``) at the
nearest 2 ms sample with wrapped angle errors and switch once and for all to LQR near the upright.
TVLQR computes its own gains at construction: a discrete Riccati recursion on the exact RK4 linearisation
along the reference; iLQR-Riccati uses the gains of the converged iLQR's backward pass stored with it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from importlib import resources

import numpy as np

from workbench.controllers.combined import GoalBox, SwitchingController
from workbench.controllers.ilqr import pendulum_dynamics
from workbench.controllers.lqr import LQRConfig, LQRController
from workbench.controllers.mpc import ILQRMPC, MPCConfig
from workbench.controllers.trajectory import ReferenceTrajectory, StoredGainController, read_reference_csv
from workbench.controllers.tvlqr import multi_model_riccati_gains, riccati_gains
from workbench.models.double_pendulum.parameters import DoublePendulumParameters, v2_parameters
from workbench.models.errors import ConfigError, DataFormatError
from workbench.models.systems import DOUBLE_PENDULUM, System, actuated_joint, check_system

__all__ = [
    "SPREAD_PARAMETERS",
    "TUNED_MPC",
    "TUNED_TVLQR",
    "ModelSpread",
    "TVLQRConfig",
    "ilqr_mpc",
    "ilqr_riccati",
    "shipped_reference",
    "tvlqr",
    "tvlqr_reference",
]


def shipped_reference(system: str) -> ReferenceTrajectory:
    """The shipped optimised swing-up of ``system`` (made by ``workbench trajopt``)."""
    name = f"{check_system(system)}_swingup.csv.gz"
    resource = resources.files("workbench.controllers").joinpath("data").joinpath("trajectories").joinpath(name)
    with resources.as_file(resource) as path:
        if not path.is_file():
            raise DataFormatError(f"{path}: the shipped trajectory is missing; regenerate it with "
                                  f"'workbench trajopt --system {system} --out {path}'")  # fmt: skip
        return read_reference_csv(path)


#: Parameters a `ModelSpread` can vary, each with its v2 grid range (spec 3.2) as (relative, absolute) half-width
#: around the nominal value: ``m r``, I and m2 +-25 %, b +-0.1 Nm s/rad, cf +-0.2 Nm; Ir from 0 to 1e-4 kg m^2.
SPREAD_PARAMETERS: dict[str, tuple[float, float]] = {
    "m1r1": (0.25, 0.0), "m2r2": (0.25, 0.0), "I1": (0.25, 0.0), "I2": (0.25, 0.0), "m2": (0.25, 0.0),
    "b1": (0.0, 0.1), "b2": (0.0, 0.1), "cf1": (0.0, 0.2), "cf2": (0.0, 0.2), "Ir": (0.0, 1e-4),
}  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class ModelSpread:
    """The models robust TVLQR gains are designed over (`workbench.controllers.tvlqr.multi_model_riccati_gains`): the
    nominal one and, one parameter at a time, each of ``parameters`` at both ends of ``fraction`` of its v2 grid
    range (`SPREAD_PARAMETERS`; Ir, whose range starts at the nominal 0, at its one end).

    Attributes
    ----------
    fraction : float
        Share of each grid range, in (0, 1].
    parameters : tuple of str
        Keys of `SPREAD_PARAMETERS`. The friction terms are left out by default: their linearisation at rest
        is the steep arctan of the Coulomb model (slope 100 cf), not what the plant does on average.
    nominal_weight : float
        Weight of the nominal model in the cost, in [0, 1); the others share the rest equally.
    """

    fraction: float = 0.5
    parameters: tuple[str, ...] = ("m1r1", "m2r2", "I1", "I2", "m2", "Ir")
    nominal_weight: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.fraction <= 1.0:
            raise ConfigError(f"fraction must be in (0, 1], got {self.fraction!r}")
        unknown = [name for name in self.parameters if name not in SPREAD_PARAMETERS]
        if unknown or not self.parameters:
            raise ConfigError(f"parameters must be some of {', '.join(SPREAD_PARAMETERS)}, got {self.parameters!r}")
        if not 0.0 <= self.nominal_weight < 1.0:
            raise ConfigError(f"nominal_weight must be in [0, 1), got {self.nominal_weight!r}")

    def models(self, nominal: DoublePendulumParameters) -> tuple[list[DoublePendulumParameters], np.ndarray]:
        """The design models (the nominal first) and their weights, shape (M,), summing to 1."""
        models = [nominal]
        for name in self.parameters:
            relative, absolute = SPREAD_PARAMETERS[name]
            for side in (-1.0, 1.0) if name != "Ir" else (1.0,):
                models.append(_varied(nominal, name, side * self.fraction, relative, absolute))
        others = (1.0 - self.nominal_weight) / (len(models) - 1)
        return models, np.array([self.nominal_weight] + [others] * (len(models) - 1))


def _varied(nominal: DoublePendulumParameters, name: str, side: float, relative: float, absolute: float
            ) -> DoublePendulumParameters:  # fmt: skip
    """``nominal`` with ``name`` moved by ``side`` (in -1..1) of its half-range (as the grid: ``m r`` through r)."""
    if name in ("m1r1", "m2r2"):
        r = "r1" if name == "m1r1" else "r2"
        return nominal.replace(**{r: getattr(nominal, r) * (1.0 + side * relative)})
    if name == "Ir":
        return nominal.replace(Ir=nominal.Ir + side * absolute)
    value = getattr(nominal, name)
    return nominal.replace(**{name: value * (1.0 + side * relative) + side * absolute})


@dataclass(frozen=True, kw_only=True)
class TVLQRConfig:
    """TVLQR weights (per 2 ms step) and the switch to LQR.

    Attributes
    ----------
    Q : tuple of 4 float
    R : float
    Qf_scale : float
        Terminal weight as a multiple of the LQR cost-to-go ``S``.
    switch_eps : tuple of 4 float
        Box around the upright where the LQR takes over.
    spread : ModelSpread or None
        Design the gains over these models at once (robust gains); None: on the nominal model alone.
    """

    Q: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)
    R: float = 1.0
    Qf_scale: float = 1.0
    switch_eps: tuple[float, float, float, float] = (0.1, 0.1, 0.5, 0.5)
    spread: ModelSpread | None = None


def tvlqr_reference(reference: ReferenceTrajectory, system: str, config: TVLQRConfig) -> ReferenceTrajectory:
    """``reference`` with its gains replaced by TVLQR gains (official sign convention ``u = u_ref + K e``)."""
    params = v2_parameters(system)
    j = actuated_joint(system)
    S = LQRController(params).S
    Q, R = np.diag(config.Q), np.array([[config.R]])
    if config.spread is None:
        A, B = pendulum_dynamics(system, params, reference.dt).jacobians(reference.x, reference.u[:, j : j + 1])
        K, _ = riccati_gains(A, B, Q, R, config.Qf_scale * S)
    else:  # every model linearised along the same reference (the nominal model's swing-up)
        models, weights = config.spread.models(params)
        pairs = [pendulum_dynamics(system, m, reference.dt).jacobians(reference.x, reference.u[:, j : j + 1])
                 for m in models]  # fmt: skip
        A, B = np.stack([a for a, _ in pairs]), np.stack([b for _, b in pairs])
        K, _ = multi_model_riccati_gains(A, B, weights, Q, R, config.Qf_scale * S)
    K_full = np.zeros_like(reference.K)
    K_full[:, j, :] = -K[:, 0, :]
    return replace(reference, K=K_full)


def _switching(
    reference: ReferenceTrajectory, system: str, eps: tuple[float, float, float, float]
) -> SwitchingController:
    params = v2_parameters(system)
    tracker = StoredGainController(reference, params.torque_limit, wrap_angles=True)
    return SwitchingController(tracker, LQRController(params, LQRConfig()), GoalBox(eps=eps))


#: TVLQR settings tuned on the v2 robustness grid (seed 0); see the note in the README's baseline table.
TUNED_TVLQR = {
    "acrobot": TVLQRConfig(Q=(10.0, 10.0, 1.0, 1.0), R=0.1, switch_eps=(0.1, 0.1, 0.5, 0.5)),
    "pendubot": TVLQRConfig(Q=(100.0, 100.0, 10.0, 10.0), R=1.0, switch_eps=(0.2, 0.2, 1.0, 1.0)),
}
#: iLQR-MPC settings (horizon 0.1 s, replanning every 20 ms).
TUNED_MPC = MPCConfig(horizon=50, replan_every=10, iterations=1, Q=(10.0, 10.0, 1.0, 1.0), R=1.0)


def tvlqr(system: System, config: TVLQRConfig | None = None) -> SwitchingController:
    """TVLQR along the shipped swing-up, then LQR (default: the tuned settings of `TUNED_TVLQR`)."""
    name = system.require_model(DOUBLE_PENDULUM).name
    config = config if config is not None else TUNED_TVLQR[name]
    return _switching(tvlqr_reference(shipped_reference(name), name, config), name, config.switch_eps)


def ilqr_riccati(
    system: System, switch_eps: tuple[float, float, float, float] = (0.1, 0.1, 0.5, 0.5)
) -> SwitchingController:
    """The stored iLQR feedback gains along the shipped swing-up, then LQR."""
    return _switching(shipped_reference(system.name), system.name, switch_eps)


def ilqr_mpc(system: System, config: MPCConfig | None = None,
             switch_eps: tuple[float, float, float, float] = (0.1, 0.1, 0.5, 0.5)) -> SwitchingController:  # fmt: skip
    """iLQR-MPC tracking the shipped swing-up, then LQR near the top (default settings `TUNED_MPC`)."""
    params = v2_parameters(system.name)
    mpc = ILQRMPC(shipped_reference(system.name), system.name, config if config is not None else TUNED_MPC)
    return SwitchingController(mpc, LQRController(params, LQRConfig()), GoalBox(eps=switch_eps))
