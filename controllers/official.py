"""Re-implementations of official AI Olympics v2 baseline entries, used to prove conformance.

``ref-ilqr-riccati`` is the pendubot ``ilqr_riccati_lqr`` entry (spec 4.2): the official iLQR trajectory
tracked with its stored gains, switching to LQR near the top.
"""

from __future__ import annotations

from importlib import resources

from workbench.controllers.combined import GoalBox, SwitchingController
from workbench.controllers.lqr import LQRConfig, LQRController
from workbench.controllers.trajectory import ReferenceTrajectory, StoredGainController, read_reference_csv
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.errors import ConfigError
from workbench.models.systems import DOUBLE_PENDULUM, SYSTEMS, System, check_system

__all__ = ["official_reference_trajectory", "ref_ilqr_riccati"]


#: The official reference trajectories shipped, by system.
_SHIPPED_REFERENCES = {"pendubot": "pendubot_ilqr_trajectory.csv.gz"}


def official_reference_trajectory(system: str) -> ReferenceTrajectory:
    """The official iLQR reference trajectory shipped with the package (pendubot only)."""
    shipped = _SHIPPED_REFERENCES.get(check_system(system))
    if shipped is None:
        raise ConfigError(f"the official iLQR reference trajectory is shipped for the pendubot only, not {system!r}")
    resource = resources.files("workbench.controllers").joinpath("data").joinpath("reference")
    with resources.as_file(resource.joinpath(shipped)) as path:
        return read_reference_csv(path)


def ref_ilqr_riccati(system: System = SYSTEMS["pendubot"]) -> SwitchingController:
    """The official ``ilqr_riccati_lqr`` entry: stored gains, then LQR inside ``eps = [0.05, 0.05, 0.1, 0.1]``.

    Both parts use the v2 nominal model with a 6 Nm limit on the actuated joint (their own clip).
    """
    name = system.require_model(DOUBLE_PENDULUM).name
    params = v2_parameters(name)
    tracker = StoredGainController(official_reference_trajectory(name), params.torque_limit)
    lqr = LQRController(params, LQRConfig())
    return SwitchingController(tracker, lqr, GoalBox(eps=(0.05, 0.05, 0.1, 0.1)))
