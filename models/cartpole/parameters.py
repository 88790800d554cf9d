"""The cart-pole's parameters (`CartPoleParameters`, the shipped sets) and its tip geometry; the conventions are
`workbench.models.cartpole`'s."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench.models.data_files import read_parameter_file
from workbench.models.errors import ConfigError

__all__ = ["CARTPOLE_PARAMETER_NAMES", "POLE_AXIS", "CartPoleParameters", "load_cartpole_parameters", "tip_position",
           "upright_tip"]  # fmt: skip

#: Order of the parameter vector ``p`` of the symbolic dynamics.
CARTPOLE_PARAMETER_NAMES: tuple[str, ...] = ("mc", "mp", "L", "lc", "Ic", "bc", "bp", "g")
_YAML_KEYS = frozenset(CARTPOLE_PARAMETER_NAMES) | {"force_limit"}

#: Rotation axis of the pole joint in its frame (as the double pendulum's joints).
POLE_AXIS = np.array([0.0, -1.0, 0.0])


@dataclass(frozen=True, kw_only=True)
class CartPoleParameters:
    """Immutable physical parameters of a cart-pole.

    Attributes
    ----------
    mc : float
        Cart mass [kg], > 0.
    mp : float
        Pole mass [kg], > 0.
    L : float
        Pole length, pivot to tip [m], > 0 (the tip enters the swing-up score).
    lc : float
        Distance pivot -> pole centre of mass [m], > 0.
    Ic : float
        Pole inertia about its centre of mass, about the pivot axis [kg m^2], >= 0 (a uniform rod: mp L^2 / 12;
        Pinocchio takes inertias about the centre of mass).
    bc : float
        Viscous friction of the cart [N s/m] (force ``-bc ds``).
    bp : float
        Viscous friction of the pole joint [N m s/rad] (torque ``-bp dtheta``).
    g : float
        Gravity [m/s^2], >= 0.
    force_limit : float
        Bound on the cart force [N], > 0.
    """

    mc: float
    mp: float
    L: float
    lc: float
    Ic: float
    bc: float = 0.0
    bp: float = 0.0
    g: float = 9.81
    force_limit: float = 2.5

    def __post_init__(self) -> None:
        for name in (*CARTPOLE_PARAMETER_NAMES, "force_limit"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ConfigError(f"cart-pole parameter {name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("mc", "mp", "L", "lc", "force_limit"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(f"cart-pole parameter {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("Ic", "g"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"cart-pole parameter {name} must be >= 0, got {getattr(self, name)!r}")

    def vector(self) -> np.ndarray:
        """Parameter vector ``p``, shape (8,), in the order of `CARTPOLE_PARAMETER_NAMES`."""
        return np.array([getattr(self, name) for name in CARTPOLE_PARAMETER_NAMES], dtype=float)

    def replace(self, **changes: object) -> CartPoleParameters:
        """Return a copy with some fields changed (validated like a new instance)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


def load_cartpole_parameters(name_or_path: str | Path = "barto1983_quarter") -> CartPoleParameters:
    """Load cart-pole parameters from a YAML file.

    Parameters
    ----------
    name_or_path : str or Path
        A shipped set (each file names its source): ``"barto1983_quarter"`` (the default, the EvolSAC task's
        plant: Barto, Sutton and Anderson 1983 with the masses divided by 4 and the paper's 2.5 N force bound,
        dynamically identical to the 1983 cart-pole under 10 N) or ``"barto1983"`` (the 1983 values, 1 kg cart,
        0.1 kg pole, half-length 0.5 m, 10 N); or the path of a YAML file with the keys mc, mp, L, lc, Ic, bc,
        bp, g, force_limit.

    Raises
    ------
    DataFormatError
        No such file, not YAML, or missing / unknown keys.
    """
    data = read_parameter_file("cartpole", name_or_path, _YAML_KEYS, "cart-pole parameter file")
    return CartPoleParameters(**data)


def tip_position(x: np.ndarray, L: float) -> np.ndarray:
    """Pole tip ``(s + L sin theta, -L cos theta)`` [m], ``x`` shape (..., 4) -> (..., 2)."""
    x = np.asarray(x, dtype=float)
    return np.stack([x[..., 0] + L * np.sin(x[..., 1]), -L * np.cos(x[..., 1])], axis=-1)


def upright_tip(L: float) -> np.ndarray:
    """Tip position of the upright pole over the rail's origin, ``(0, L)`` [m], shape (2,)."""
    return np.array([0.0, float(L)])
