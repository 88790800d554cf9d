"""Physical parameters of the RealAIGym double pendulum (acrobot and pendubot).

Conventions (spec section 1.2): state ``x = [q1, q2, dq1, dq2]`` in [rad, rad, rad/s, rad/s]; ``q1`` is the
absolute angle of link 1 from the downward vertical, ``q2`` the angle of link 2 relative to link 1; ``x = 0``
hangs down and ``[pi, 0, 0, 0]`` is upright. Torques ``u = [u1, u2]`` in Nm.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from workbench.models.data_files import read_parameter_file
from workbench.models.errors import ConfigError, UnknownSystemError, UnsupportedProtocolError, did_you_mean

__all__ = [
    "ACTUATED_JOINT",
    "PARAMETER_NAMES",
    "SYSTEMS",
    "DoublePendulumParameters",
    "SystemName",
    "as_double_pendulum",
    "load_parameters",
    "v2_parameters",
]

SystemName = Literal["acrobot", "pendubot"]
SYSTEMS: tuple[SystemName, ...] = ("acrobot", "pendubot")
#: The actuated joint of each double pendulum: the elbow (1) for the acrobot, the shoulder (0) for the pendubot
#: (`workbench.models.systems.System.actuated` is made from it).
ACTUATED_JOINT: dict[SystemName, int] = {"acrobot": 1, "pendubot": 0}

#: Order of the parameter vector ``p`` used by the symbolic and compiled dynamics.
PARAMETER_NAMES: tuple[str, ...] = (
    "m1", "m2", "l1", "l2", "r1", "r2", "I1", "I2", "Ir", "gr", "b1", "b2", "cf1", "cf2", "g",
)  # fmt: skip

_YAML_KEYS = frozenset(PARAMETER_NAMES) | {"tl1", "tl2"}


@dataclass(frozen=True, kw_only=True)
class DoublePendulumParameters:
    """Immutable physical parameters of a double pendulum.

    Attributes
    ----------
    m1, m2 : float
        Link masses [kg], > 0.
    l1, l2 : float
        Link lengths [m], > 0 (``l1`` is the distance shoulder -> elbow).
    r1, r2 : float
        Distance of each link's centre of mass from its joint [m].
    I1, I2 : float
        Link inertias about their **joint** axes [kg m^2] (they already contain ``m r^2``), > 0. They are not
        required to exceed ``m r^2``: the robustness protocol raises ``m r`` by 25 % with ``I`` fixed, which
        makes the inertia about the centre of mass slightly negative for link 1, and reproduces that.
    Ir : float
        Motor rotor inertia [kg m^2], >= 0.
    gr : float
        Gear ratio of the motors [-].
    b1, b2 : float
        Viscous friction [Nm s/rad]; negative values are allowed (the robustness grid uses them).
    cf1, cf2 : float
        Coulomb friction [Nm], entering as ``cf * arctan(100 dq)``; negative values are allowed.
    g : float
        Gravity [m/s^2], >= 0.
    torque_limit : tuple of float, shape (2,)
        Torque limit of each joint [Nm], >= 0; 0 marks a passive joint.
    """

    m1: float
    m2: float
    l1: float
    l2: float
    r1: float
    r2: float
    I1: float
    I2: float
    Ir: float = 0.0
    gr: float = 6.0
    b1: float = 0.0
    b2: float = 0.0
    cf1: float = 0.0
    cf2: float = 0.0
    g: float = 9.81
    torque_limit: tuple[float, float] = (10.0, 10.0)

    def __post_init__(self) -> None:
        for name in PARAMETER_NAMES:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ConfigError(f"parameter {name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("m1", "m2", "l1", "l2", "I1", "I2"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(f"parameter {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("Ir", "g"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"parameter {name} must be >= 0, got {getattr(self, name)!r}")
        tl = tuple(self.torque_limit)
        if len(tl) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in tl):
            raise ConfigError(f"torque_limit must be two finite numbers >= 0, got {self.torque_limit!r}")
        object.__setattr__(self, "torque_limit", (float(tl[0]), float(tl[1])))

    def vector(self) -> np.ndarray:
        """Parameter vector ``p``, shape (15,), in the order of `PARAMETER_NAMES`."""
        return np.array([getattr(self, name) for name in PARAMETER_NAMES], dtype=float)

    def replace(self, **changes: object) -> DoublePendulumParameters:
        """Return a copy with some fields changed (validated like a new instance)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def for_system(self, system: str, torque: float) -> DoublePendulumParameters:
        """Copy with torque limit ``torque`` on the system's actuated joint and 0 on the passive one."""
        if system not in ACTUATED_JOINT:
            # workbench.models.systems.check_system names the other systems and their protocols
            raise UnknownSystemError(
                f"a double pendulum is one of {', '.join(SYSTEMS)}, got {system!r}" + did_you_mean(system, SYSTEMS)
            )
        limit = [0.0, 0.0]
        limit[ACTUATED_JOINT[system]] = float(torque)  # type: ignore[index]
        return self.replace(torque_limit=(limit[0], limit[1]))


def as_double_pendulum(params: object) -> DoublePendulumParameters:
    """``params`` if it is a double pendulum's parameters (the v2 protocols read ``l1``, ``l2``).

    Raises
    ------
    UnsupportedProtocolError
        ``params`` are another model's (the cart-pole's).
    """
    if not isinstance(params, DoublePendulumParameters):
        raise UnsupportedProtocolError(f"this needs double-pendulum parameters, got {type(params).__name__}")
    return params


def load_parameters(name_or_path: str | Path = "model_1.0") -> DoublePendulumParameters:
    """Load parameters from a RealAIGym ``model_parameters.yml``.

    Parameters
    ----------
    name_or_path : str or Path
        ``"model_1.0"`` or ``"model_1.1"`` (design C.1, shipped with the package), or the path of a YAML file
        with the keys m1, m2, l1, l2, r1, r2, I1, I2, Ir, gr, b1, b2, cf1, cf2, g, tl1, tl2.
    """
    data = read_parameter_file("design_C.1", name_or_path, _YAML_KEYS, "parameter file")
    values = {k: data[k] for k in PARAMETER_NAMES}
    return DoublePendulumParameters(**values, torque_limit=(data["tl1"], data["tl2"]))


def v2_parameters(system: str, torque: float = 6.0) -> DoublePendulumParameters:
    """Plant model of the AI Olympics v2 leaderboards (spec 1.5).

    model_1.0 with motor inertia, damping and Coulomb friction zeroed (numerically model_1.1) and the torque
    limit ``torque`` [Nm] on the actuated joint, 0 on the passive one.
    """
    base = load_parameters("model_1.0").replace(Ir=0.0, b1=0.0, b2=0.0, cf1=0.0, cf2=0.0)
    return base.for_system(system, torque)
