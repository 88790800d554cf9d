"""The workbench's exception types (defined in `workbench.models.errors`, shared by all three packages)."""

from workbench.models.errors import (
    ConfigError,
    DataFormatError,
    SolverError,
    UnknownControllerError,
    UnknownSystemError,
    UnsupportedProtocolError,
    WorkbenchError,
    did_you_mean,
)

__all__ = [
    "ConfigError",
    "ControllerError",
    "DataFormatError",
    "SolverError",
    "UnknownControllerError",
    "UnknownSystemError",
    "UnsupportedProtocolError",
    "WorkbenchError",
    "did_you_mean",
]


class ControllerError(WorkbenchError, RuntimeError):
    """A controller raised, or returned a torque of the wrong shape or a non-finite torque."""
