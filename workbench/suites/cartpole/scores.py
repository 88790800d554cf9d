"""The cart-pole swing-up protocol of the EvolSAC paper (section 4.1) and its pure score functions.

Protocol ``cartpole-swingup``: from hanging at rest over the rail's origin (``x = 0``), ``T = 3 s`` with the
force bound ``|u| <= 2.5 N`` (the plant's `CartPoleParameters.force_limit`), evaluated on the grid
``t_k = k * 0.05 s``, ``k = 0 .. 60`` (the paper trains at 0.01 s and evaluates at 0.05 s).

Score, the **swing-up time**: the earliest sample time ``tau`` such that the pole tip stays within ``0.1 m``
(strictly) of the upright tip ``(0, L)`` at every sample ``t_k >= tau``. The tip distance involves the cart
position: the cart has to come back over the origin. Conventions (see `workbench.models.cartpole`): ``theta = 0`` hangs,
``theta = pi`` is upright, tip ``(s + L sin theta, -L cos theta)``. The paper writes the tip as
``[x - l sin theta, l cos theta]`` with the target ``theta = +-pi``, which is not consistent with itself; ours
is the house convention of the double pendulum, with the same distances.

A trajectory whose last sample is outside the ball never swung up and scores ``inf`` (as the double
pendulum's `workbench.scores.swingup_time`); to average over runs as the paper does, replace ``inf`` by ``T``
explicitly (`swingup_time_or_horizon`). A trajectory that ends before ``0.99 T`` (a failed rollout) also scores
``inf``. The surrogate reward of the paper's RL training, minus the tip's distance to the upright tip, is
`tip_reward`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workbench.errors import ConfigError, DataFormatError
from workbench.models.cartpole import tip_position, upright_tip
from workbench.models.systems import CARTPOLE_SWINGUP

__all__ = [
    "CARTPOLE_PROTOCOL",
    "CartPoleSwingupProtocol",
    "swingup_time",
    "swingup_time_or_horizon",
    "tip_distance",
    "tip_reward",
]

CARTPOLE_PROTOCOL = CARTPOLE_SWINGUP


@dataclass(frozen=True, kw_only=True)
class CartPoleSwingupProtocol:
    """The evaluation settings of the EvolSAC cart-pole swing-up (paper section 4.1).

    Attributes
    ----------
    name : str
        Protocol name, ``"cartpole-swingup-v1"``.
    dt : float
        Evaluation sampling step [s] (0.05; training uses 0.01).
    t_final : float
        Episode length ``T`` [s].
    threshold : float
        Radius of the ball around the upright tip [m] (the tip must be strictly inside).
    bound : float
        Bound on the cart force [N].
    """

    name: str = CARTPOLE_PROTOCOL
    dt: float = 0.05
    t_final: float = 3.0
    threshold: float = 0.1
    bound: float = 2.5

    def __post_init__(self) -> None:
        for field_name in ("dt", "t_final", "threshold", "bound"):
            value = getattr(self, field_name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"{field_name} of the cart-pole protocol must be a finite number > 0, got {value!r}")
        if self.dt > self.t_final:
            raise ConfigError(f"dt ({self.dt} s) must not exceed t_final ({self.t_final} s)")

    def times(self) -> np.ndarray:
        """The evaluation grid ``k dt`` for ``k = 0 .. round(T / dt)``, shape (round(T / dt) + 1,) [s]."""
        n = round(self.t_final / self.dt)
        return np.arange(n + 1) * self.dt


def _checked(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if t.ndim != 1 or x.shape != (t.size, 4) or t.size == 0:
        raise DataFormatError(f"expected times shape (N,) and states shape (N, 4), got {t.shape} and {x.shape}")
    if np.any(np.diff(t) <= 0):
        raise DataFormatError("times must be strictly increasing")
    return t, x


def tip_distance(x: np.ndarray, L: float) -> np.ndarray:
    """Distance of the pole tip to the upright tip ``(0, L)`` [m], ``x`` shape (..., 4) -> (...).

    Parameters
    ----------
    x : ndarray, shape (..., 4)
        States ``[s, theta, ds, dtheta]`` [m, rad, m/s, rad/s].
    L : float
        Pole length, pivot to tip [m].
    """
    return np.linalg.norm(tip_position(x, L) - upright_tip(L), axis=-1)


def tip_reward(x: np.ndarray, L: float) -> np.ndarray:
    """The paper's surrogate RL reward: minus `tip_distance` [m], ``x`` shape (..., 4) -> (...)."""
    return -tip_distance(x, L)


def swingup_time(t: np.ndarray, x: np.ndarray, L: float, *, protocol: CartPoleSwingupProtocol | None = None) -> float:
    """Swing-up time [s]: the first sample time from which the tip stays strictly within the threshold.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times [s], increasing (the protocol's grid ``k * 0.05 s``).
    x : ndarray, shape (N, 4)
        States ``[s, theta, ds, dtheta]`` at ``t`` [m, rad, m/s, rad/s].
    L : float
        Pole length, pivot to tip [m].
    protocol : CartPoleSwingupProtocol, optional
        Threshold and horizon; default the paper's (0.1 m, 3 s).

    Returns
    -------
    float
        ``t[k]`` for the smallest ``k`` with every sample ``k..N-1`` inside the ball; ``inf`` when the last
        sample is outside (never swung up, or fell again) or when ``t`` ends before ``0.99 T``.

    Raises
    ------
    DataFormatError
        Shapes that do not match, or times not increasing.
    """
    protocol = protocol if protocol is not None else CartPoleSwingupProtocol()
    t, x = _checked(t, x)
    if t[-1] < 0.99 * protocol.t_final:
        return math.inf
    inside = tip_distance(x, L) < protocol.threshold
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1]) + 1
    return float(t[k]) if k < t.size else math.inf


def swingup_time_or_horizon(
    t: np.ndarray, x: np.ndarray, L: float, *, protocol: CartPoleSwingupProtocol | None = None
) -> float:
    """`swingup_time` with ``inf`` replaced by the horizon ``T`` (for means over runs, as the paper plots)."""
    protocol = protocol if protocol is not None else CartPoleSwingupProtocol()
    value = swingup_time(t, x, L, protocol=protocol)
    return protocol.t_final if math.isinf(value) else value
