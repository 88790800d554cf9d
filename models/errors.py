"""Exception hierarchy shared by ``models``, ``controllers`` and ``workbench``.

It lives in the bottom package so that all three can raise the same types without breaking the one
import direction (models <- controllers <- workbench). ``workbench.errors`` re-exports it.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "ConfigError",
    "DataFormatError",
    "SolverError",
    "UnknownControllerError",
    "UnknownSystemError",
    "UnsupportedProtocolError",
    "WorkbenchError",
    "did_you_mean",
]


class WorkbenchError(Exception):
    """Base class of every error the workbench raises on purpose."""


class ConfigError(WorkbenchError, ValueError):
    """A parameter, configuration or option has an invalid value."""


class DataFormatError(WorkbenchError, ValueError):
    """A file (trajectory CSV, parameter YAML, perturbation JSON) does not have the expected content."""


class UnknownSystemError(WorkbenchError, KeyError):
    """A system name that is not registered (`workbench.models.systems.SYSTEMS`)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class UnsupportedProtocolError(ConfigError):
    """A registered system asked for a protocol or a function it does not have (the v2 protocols of the
    cart-pole, say); the message names what the system has."""


class UnknownControllerError(WorkbenchError, KeyError):
    """A controller spec that names no registered controller, module, file or attribute."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class SolverError(WorkbenchError, RuntimeError):
    """A numerical solver (Riccati, IPOPT, iLQR) failed; ``status`` holds the solver's own status."""

    def __init__(self, message: str, *, status: str) -> None:
        super().__init__(f"{message} (solver status: {status})")
        self.status = status


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """Return ``" Did you mean 'x'?"`` for the closest known name, or ``""``."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" Did you mean {close[0]!r}?" if close else ""
