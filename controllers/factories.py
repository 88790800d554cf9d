"""Factories of the registered controllers: ``factory(system) -> controller`` (``system`` a `System`), v2 settings."""

from __future__ import annotations

from workbench.controllers.lqr import LQRConfig, LQRController
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import System

__all__ = ["lqr"]


def lqr(system: System) -> LQRController:
    """LQR on the v2 nominal model (6 Nm on the actuated joint), weights and cut of spec 4.1."""
    return LQRController(v2_parameters(system.name), LQRConfig())
