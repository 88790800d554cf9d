"""The model-based baselines built on the shipped swing-up trajectories: TVLQR and iLQR with Riccati gains.

Both track the reference of `controllers.swingup` (stored in ``controllers/data/trajectories/``) at the
nearest 2 ms sample with wrapped angle errors and switch once and for all to LQR near the upright.
TVLQR computes its own gains at construction: a discrete Riccati recursion on the exact RK4 linearisation
along the reference; iLQR-Riccati uses the gains of the converged iLQR's backward pass stored with it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from importlib import resources

import numpy as np

from controllers.combined import GoalBox, SwitchingController
from controllers.ilqr import pendulum_dynamics
from controllers.lqr import LQRConfig, LQRController
from controllers.mpc import ILQRMPC, MPCConfig
from controllers.trajectory import ReferenceTrajectory, StoredGainController, read_reference_csv
from controllers.tvlqr import riccati_gains
from models.errors import DataFormatError
from models.parameters import actuated_joint, check_system, v2_parameters

__all__ = [
    "TUNED_MPC",
    "TUNED_TVLQR",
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
    resource = resources.files("controllers").joinpath("data").joinpath("trajectories").joinpath(name)
    with resources.as_file(resource) as path:
        if not path.is_file():
            raise DataFormatError(f"{path}: the shipped trajectory is missing; regenerate it with "
                                  f"'workbench trajopt --system {system} --out {path}'")  # fmt: skip
        return read_reference_csv(path)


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
    """

    Q: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)
    R: float = 1.0
    Qf_scale: float = 1.0
    switch_eps: tuple[float, float, float, float] = (0.1, 0.1, 0.5, 0.5)


def tvlqr_reference(reference: ReferenceTrajectory, system: str, config: TVLQRConfig) -> ReferenceTrajectory:
    """``reference`` with its gains replaced by TVLQR gains (official sign convention ``u = u_ref + K e``)."""
    params = v2_parameters(system)
    dyn = pendulum_dynamics(system, params, reference.dt)
    j = actuated_joint(system)
    A, B = dyn.jacobians(reference.x, reference.u[:, j : j + 1])
    S = LQRController(params).S
    K, _ = riccati_gains(A, B, np.diag(config.Q), np.array([[config.R]]), config.Qf_scale * S)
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


def tvlqr(system: str, config: TVLQRConfig | None = None) -> SwitchingController:
    """TVLQR along the shipped swing-up, then LQR (default: the tuned settings of `TUNED_TVLQR`)."""
    config = config if config is not None else TUNED_TVLQR[check_system(system)]
    return _switching(tvlqr_reference(shipped_reference(system), system, config), system, config.switch_eps)


def ilqr_riccati(
    system: str, switch_eps: tuple[float, float, float, float] = (0.1, 0.1, 0.5, 0.5)
) -> SwitchingController:
    """The stored iLQR feedback gains along the shipped swing-up, then LQR."""
    return _switching(shipped_reference(system), system, switch_eps)


def ilqr_mpc(system: str, config: MPCConfig | None = None,
             switch_eps: tuple[float, float, float, float] = (0.1, 0.1, 0.5, 0.5)) -> SwitchingController:  # fmt: skip
    """iLQR-MPC tracking the shipped swing-up, then LQR near the top (default settings `TUNED_MPC`)."""
    params = v2_parameters(system)
    mpc = ILQRMPC(shipped_reference(system), system, config if config is not None else TUNED_MPC)
    return SwitchingController(mpc, LQRController(params, LQRConfig()), GoalBox(eps=switch_eps))
