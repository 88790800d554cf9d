"""The workbench's exception types (defined in `workbench.models.errors`, shared by all three packages), and
`ControllerError`, the failure of a controller during a simulation."""

from __future__ import annotations

import re
from types import TracebackType
from typing import Any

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
    "user_location",
]

#: The simulator's failure text (`workbench.trajectory.Trajectory.failure`): ``controller <reason> at t=<time> s``.
_FAILURE = re.compile(r"^controller (?P<reason>.*?),? at t=(?P<time>\S+) s$", re.DOTALL)
_VALUES = re.compile(r"non-finite (?:torque|control) \[(?P<values>[^\]]*)\]")


class ControllerError(WorkbenchError, RuntimeError):
    """A controller raised, or returned a control of the wrong shape or type or a non-finite control.

    Attributes
    ----------
    reason : str
        What went wrong, e.g. ``"returned a non-finite torque [nan, 0.0]"`` or ``"raised RuntimeError: ..."``.
    time : float
        Simulation time of the failing call [s] (NaN when the failure text gives none).
    value : object
        What the controller returned at that call (an array, a float, ...); None when it raised.
    controller : str
        The controller's name.
    rollout : int or None
        The failing rollout of a batch (None for a single rollout).
    location : str or None
        ``file:line`` of the innermost frame of the controller's own code when it raised.

    The exception the controller raised, if any, is the ``__cause__`` (its traceback leads into the
    controller's code).
    """

    def __init__(self, message: str, *, reason: str, time: float, value: Any = None, controller: str = "",
                 rollout: int | None = None, location: str | None = None) -> None:  # fmt: skip
        super().__init__(message)
        self.reason, self.time, self.value = reason, time, value
        self.controller, self.rollout, self.location = controller, rollout, location

    @classmethod
    def from_failure(cls, failure: str, *, controller: str = "", value: Any = None, rollout: int | None = None,
                     cause: BaseException | None = None) -> ControllerError:  # fmt: skip
        """The error of a rollout's failure text (`workbench.trajectory.Trajectory.failure`).

        ``value``: what the controller returned at the failing call when the caller saw it (else it is read
        from the text where the text holds it: the non-finite control); ``cause``: the exception it raised.
        """
        match = _FAILURE.match(failure)
        reason, time = (match["reason"], _number(match["time"])) if match else (failure, float("nan"))
        if value is None and cause is None:
            values = _VALUES.search(failure)
            if values:
                value = [_number(v) for v in values["values"].split(",") if v.strip()]
        location = user_location(cause.__traceback__) if cause is not None else None
        who = f"controller {controller!r}" if controller else "the controller"
        where = f" (rollout {rollout})" if rollout is not None else ""
        text = f"{who}{where} {reason} at t={time:.4f} s"
        if value is not None and cause is None and "[" not in reason:
            text += f"; it returned {_shown(value)}"
        if location is not None:
            text += f" (in {location})"
        return cls(text, reason=reason, time=time, value=value, controller=controller, rollout=rollout,
                   location=location)  # fmt: skip


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return float("nan")


def _shown(value: Any) -> str:
    """A short text of a returned value: its type, shape and (for a few numbers) its values."""
    import numpy as np

    if isinstance(value, np.ndarray):
        body = np.array2string(value, threshold=6, precision=4, separator=", ")
        return f"an array of shape {value.shape}: {body}"
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    kind = type(value).__name__
    return f"an {kind} {text}" if kind[:1] in "aeiou" else f"a {kind} {text}"


def user_location(tb: TracebackType | None) -> str | None:
    """``file:line`` of the innermost frame of ``tb`` outside the workbench's packages, the standard library and
    installed packages: where in a user's own code an exception came from (None without such a frame)."""
    import sysconfig
    import traceback
    from pathlib import Path

    ours = [Path(__file__).resolve().parents[1] / name for name in ("workbench", "controllers", "models")]
    library = [Path(p).resolve() for p in {sysconfig.get_path("stdlib"), sysconfig.get_path("purelib"),
                                           sysconfig.get_path("platlib")} if p]  # fmt: skip
    found = None
    for frame in traceback.extract_tb(tb):
        path = Path(frame.filename).resolve()
        if frame.filename.startswith("<") or any(path.is_relative_to(p) for p in (*ours, *library)):
            continue
        found = f"{frame.filename}:{frame.lineno}"
    return found
