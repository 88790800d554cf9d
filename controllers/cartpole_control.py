"""Model-based cart-pole swing-ups (issue 20): the time-optimal swing-up tracked by TVLQR, and energy shaping + LQR.

Both take the batch states ``x`` shape (B, 4), ``[s, theta, ds, dtheta]`` in [m, rad, m/s, rad/s] (``theta = 0``
hangs, ``pi`` is upright, `workbench.models.cartpole`), and return the cart force shape (B, 1) [N], clipped to the
plant's
``force_limit`` (2.5 N). Their gains are discrete: designed on the exact Jacobians of the CasADi twin's RK4 step
at the system's control step (0.01 s), the step the simulator holds the force over.

`min_time_tvlqr`
    The minimum-time swing-up (`workbench.controllers.min_time.cartpole_min_time`) under a force bound a little below
    the
    plant's (`MinTimeTVLQRConfig.force_fraction`): the reference is bang-bang at its bound, so the feedback
    needs a margin to act in both directions. Sampled on the control grid (`workbench.controllers.cartpole_reference`),
    tracked by a TVLQR (`workbench.controllers.tvlqr.riccati_gains`, terminal cost the upright's discrete LQR cost),
    then
    held at the top (``s = 0, theta = pi``) by that discrete LQR after the reference ends
    (`workbench.controllers.trajectory.StoredGainController` holds its last sample).
`energy_lqr`
    The classic energy-shaping swing-up: a cart acceleration pumping the pole's energy towards the upright
    energy, with a cart position and velocity term bringing the cart back over the origin, turned into a force
    by the model's inverse dynamics and clipped; the discrete LQR of the top takes over near it (within
    `EnergyLQRConfig.switch_angle` of the upright and below `EnergyLQRConfig.switch_cost`, a stateless rule).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np

from workbench.controllers.base import BatchControllerBase, rowwise_gain, wrap_angle_errors
from workbench.controllers.cartpole_reference import min_time_reference, sample_on_grid
from workbench.controllers.trajectory import ReferenceTrajectory, StoredGainController
from workbench.controllers.tvlqr import riccati_gains
from workbench.models.cartpole import CartPoleParameters, cartpole_symbolic
from workbench.models.errors import ConfigError, SolverError
from workbench.models.systems import CARTPOLE, SYSTEMS, System

__all__ = [
    "UPRIGHT",
    "EnergyLQRConfig",
    "EnergyShapingLQR",
    "MinTimeTVLQRConfig",
    "UprightLQRConfig",
    "energy_lqr",
    "min_time_tvlqr",
    "pole_energy",
    "tvlqr_reference",
    "upright_lqr",
]

#: The goal: upright at rest over the rail's origin, ``[s, theta, ds, dtheta]``.
UPRIGHT = (0.0, math.pi, 0.0, 0.0)
_THETA = slice(1, 2)  # the angle component of the state


def _weights(value: object, n: int, name: str) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float).ravel()
    if arr.shape != (n,) or not np.isfinite(arr).all() or (arr < 0).any():
        raise ConfigError(f"{name} must be {n} finite numbers >= 0, got {value!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True, kw_only=True)
class UprightLQRConfig:
    """Weights of a discrete LQR on the cart-pole (``sum x'Qx + u'Ru`` per control step).

    Attributes
    ----------
    Q : tuple of 4 float
        Diagonal weights on the errors of ``[s, theta, ds, dtheta]`` [1/m^2, 1/rad^2, s^2/m^2, s^2/rad^2], >= 0.
    R : float
        Weight on the force [1/N^2], > 0.
    """

    Q: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)
    R: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "Q", _weights(self.Q, 4, "Q"))
        if not (math.isfinite(self.R) and self.R > 0):
            raise ConfigError(f"R must be a finite number > 0, got {self.R!r}")

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """``Q`` (4, 4) and ``R`` (1, 1)."""
        return np.diag(self.Q), np.array([[self.R]])


def upright_lqr(params: CartPoleParameters, dt: float, config: UprightLQRConfig) -> tuple[np.ndarray, np.ndarray]:
    """Discrete LQR of the upright on the RK4 step of length ``dt`` [s] (python-control's ``dlqr``).

    Returns
    -------
    K : ndarray, shape (1, 4)
        Gain of ``u = -K (x - UPRIGHT)`` [N/m, N/rad, N s/m, N s/rad].
    S : ndarray, shape (4, 4)
        Cost-to-go of the error.
    """
    Ad, Bd = cartpole_symbolic().rk4_jacobians(np.array(UPRIGHT), [0.0], params.vector(), dt)
    Q, R = config.matrices()
    try:
        K, S, _ = control.dlqr(np.array(Ad), np.array(Bd), Q, R)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise SolverError("the discrete Riccati equation of the upright has no stabilising solution",
                          status=str(exc)) from exc  # fmt: skip
    return np.asarray(K), np.asarray(S)


def _cartpole(system: System) -> tuple[System, CartPoleParameters]:
    if system.model is not CARTPOLE:
        raise ConfigError(f"this controller is defined for the cart-pole, not the {system.name}")
    return system, system.nominal_parameters()


# -- the time-optimal swing-up tracked by TVLQR ----------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class MinTimeTVLQRConfig:
    """The time-optimal reference's margin and the tracking weights.

    Attributes
    ----------
    force_fraction : float
        Force bound of the minimum-time reference as a fraction of the plant's limit, in (0, 1]: the rest is the
        feedback's margin (the reference is bang-bang at its bound). The default's measured cost and benefit are
        in the README ("Cart-pole"); a fraction without a shipped solution is solved at construction (2-3 s).
    tracking : UprightLQRConfig
        TVLQR weights along the reference; the same weights give the terminal cost and the LQR that holds the
        top after the reference ends.
    hold_steps : int
        Reference samples appended at the top after ``T`` (the TVLQR's last gains converge to the LQR's).
    """

    force_fraction: float = 0.98
    tracking: UprightLQRConfig = field(default_factory=UprightLQRConfig)
    hold_steps: int = 20

    def __post_init__(self) -> None:
        if not (0 < self.force_fraction <= 1):
            raise ConfigError(f"force_fraction must be in (0, 1], got {self.force_fraction!r}")
        if self.hold_steps < 1:
            raise ConfigError(f"hold_steps must be >= 1, got {self.hold_steps!r}")


def tvlqr_reference(params: CartPoleParameters, dt: float, config: MinTimeTVLQRConfig) -> ReferenceTrajectory:
    """The minimum-time swing-up on the grid ``k dt`` with its TVLQR gains (the last sample's: the upright LQR).

    Parameters
    ----------
    params : CartPoleParameters
        The controller's model (reference, Jacobians, LQR); the reference's bound is ``force_fraction`` of its
        ``force_limit``.
    dt : float
        Control step [s].
    config : MinTimeTVLQRConfig

    Returns
    -------
    ReferenceTrajectory
        ``x`` (M + 1, 4), ``u`` (M + 1, 1) [N], ``K`` (M + 1, 1, 4) in the stored convention
        ``u = u_ref - K (x_ref - x)``: ``-K[k]`` for ``k < M`` from the Riccati recursion on the RK4 Jacobians at
        ``(x_k, u_k)``, ``-K[M]`` the upright's discrete LQR gain.
    """
    solution = min_time_reference(params, config.force_fraction * params.force_limit)
    ref = sample_on_grid(solution, params, dt, config.hold_steps)
    m = ref.u.shape[0] - 1
    Ad, Bd = cartpole_symbolic().rk4_jacobians.map(m)(ref.x[:-1].T, ref.u[:-1].T, params.vector(), dt)
    A = np.array(Ad).reshape(4, m, 4).transpose(1, 0, 2)  # CasADi's map stacks the outputs side by side
    B = np.array(Bd).reshape(4, m, 1).transpose(1, 0, 2)
    K_top, S_top = upright_lqr(params, dt, config.tracking)
    Q, R = config.tracking.matrices()
    K, _ = riccati_gains(A, B, Q, R, S_top)
    # the stored convention is u = u_ref - K (x_ref - x): the Riccati gains with the opposite sign
    gains = -np.concatenate([K, K_top[None]], axis=0)
    return ReferenceTrajectory(t=ref.t, x=ref.x, u=ref.u, K=gains, k=np.zeros_like(ref.u))


def min_time_tvlqr(
    system: System = SYSTEMS["cartpole"], config: MinTimeTVLQRConfig | None = None
) -> StoredGainController:
    """The cart-pole's time-optimal swing-up tracked by TVLQR, then held at the top by LQR (registry factory).

    Parameters
    ----------
    system : System
        A cart-pole system (its nominal plant and control step ``dt``).
    config : MinTimeTVLQRConfig, optional

    Returns
    -------
    StoredGainController
        ``get_control_output_batch(x (B, 4), t, index) -> (B, 1)`` [N]: ``u_k - K_k (x - x_k)`` at the sample
        ``k = round(t / dt)`` (the last one after the reference ends), the angle error wrapped, clipped to
        ``force_limit``.
    """
    target, params = _cartpole(system)
    reference = tvlqr_reference(params, target.dt, config if config is not None else MinTimeTVLQRConfig())
    return StoredGainController(reference, (params.force_limit,), wrap_angles=True, angles=_THETA)


# -- energy shaping + LQR ------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class EnergyLQRConfig:
    """Gains of the energy-shaping swing-up and its switch to the upright LQR.

    Away from the top the cart acceleration is
    ``a = k_E (E - E_top) sign(dtheta cos theta) - k_s s - k_v ds`` [m/s^2] (``sign(0) = +1``, so that the
    hanging pole at rest gets a first push), with ``E`` the pole's energy (`pole_energy`): as
    ``dE/dt = -mp lc cos(theta) dtheta a``, the first term raises the energy below the upright energy and lowers
    it above; the cart terms bring the cart back over the origin. The force realising ``a`` on the model (its
    inverse dynamics) is clipped to the plant's limit.

    Switching rule: the LQR acts where the pole is within ``switch_angle`` of the upright (``theta - pi``
    wrapped) **and** the cost-to-go ``y' S y`` of the error ``y = x - UPRIGHT`` is below ``switch_cost``; the
    energy law elsewhere. The cost alone is not enough: its velocity cross terms make it small at some fast states
    near the bottom. The rule is stateless (no switch memory), so a rollout and a batch row depend only on the
    measured state.

    Attributes
    ----------
    energy_gain : float
        ``k_E`` [m/s^2 per J], >= 0.
    cart_gain : float
        ``k_s`` [1/s^2], >= 0: pulls the cart back over the origin.
    cart_damping : float
        ``k_v`` [1/s], >= 0.
    lqr : UprightLQRConfig
        Weights of the discrete LQR of the top.
    switch_angle : float
        Largest ``|theta - pi|`` (wrapped) where the LQR acts [rad], > 0.
    switch_cost : float
        Largest cost-to-go ``y' S y`` where the LQR acts (S of the LQR's weights, dimensionless), > 0.
    """

    # a random search on the nominal plant, kept for its spread over cart and pole masses +-5 % and an initial
    # angle of +-1 mrad (1.8-2.05 s); the landscape is rough: +-10 % on the gains often loses the first catch
    energy_gain: float = 84.3
    cart_gain: float = 12.6
    cart_damping: float = 4.93
    lqr: UprightLQRConfig = field(default_factory=lambda: UprightLQRConfig(Q=(93.8, 31.6, 1.0, 1.0), R=0.772))
    switch_angle: float = 1.0
    switch_cost: float = 1210.0

    def __post_init__(self) -> None:
        values = (self.energy_gain, self.cart_gain, self.cart_damping)
        if not all(math.isfinite(v) and v >= 0 for v in values):
            raise ConfigError(f"the energy, cart and damping gains must be finite and >= 0, got {values}")
        if not (math.isfinite(self.switch_cost) and self.switch_cost > 0):
            raise ConfigError(f"switch_cost must be a finite number > 0, got {self.switch_cost!r}")
        if not (math.isfinite(self.switch_angle) and self.switch_angle > 0):
            raise ConfigError(f"switch_angle must be a finite number > 0 [rad], got {self.switch_angle!r}")


def pole_energy(x: np.ndarray, params: CartPoleParameters) -> np.ndarray:
    """Pole energy about its pivot ``(Ic + mp lc^2) dtheta^2 / 2 + mp g lc (1 - cos theta)`` [J], (B, 4) -> (B,).

    Zero hanging at rest, ``2 mp g lc`` upright at rest (the cart's motion left out: the energy law shapes the
    pole's swing).
    """
    x = np.asarray(x, dtype=float)
    inertia = params.Ic + params.mp * params.lc**2
    return 0.5 * inertia * x[..., 3] ** 2 + params.mp * params.g * params.lc * (1.0 - np.cos(x[..., 1]))


class EnergyShapingLQR(BatchControllerBase):
    """Energy-shaping swing-up with an LQR at the top (see `EnergyLQRConfig`); stateless.

    Parameters
    ----------
    params : CartPoleParameters
        The controller's model (inverse dynamics, energy, LQR) and its force clip ``force_limit`` [N].
    dt : float
        Control step [s] of the discrete LQR.
    config : EnergyLQRConfig, optional

    Attributes
    ----------
    K : ndarray, shape (1, 4)
        The upright's discrete LQR gain.
    S : ndarray, shape (4, 4)
        Its cost-to-go.
    """

    def __init__(self, params: CartPoleParameters, dt: float, config: EnergyLQRConfig | None = None) -> None:
        self.params = params
        self.config = config if config is not None else EnergyLQRConfig()
        self.K, self.S = upright_lqr(params, dt, self.config.lqr)
        self._minus_K = -self.K
        self._goal = np.array(UPRIGHT)
        self._top_energy = 2.0 * params.mp * params.g * params.lc

    def error(self, x: np.ndarray) -> np.ndarray:
        """Error to the top, shape (B, 4), ``theta - pi`` wrapped into [-pi, pi)."""
        return wrap_angle_errors(x - self._goal, _THETA)

    def cart_acceleration(self, x: np.ndarray) -> np.ndarray:
        """The energy law's cart acceleration [m/s^2], (B, 4) -> (B,)."""
        c = self.config
        pump = x[:, 3] * np.cos(x[:, 1])
        direction = np.where(pump >= 0.0, 1.0, -1.0)
        excess = pole_energy(x, self.params) - self._top_energy
        return c.energy_gain * excess * direction - c.cart_gain * x[:, 0] - c.cart_damping * x[:, 2]

    def force_for(self, x: np.ndarray, accel: np.ndarray) -> np.ndarray:
        """Force [N] giving the cart acceleration ``accel`` (B,) on the model (before the clip), (B,)."""
        p = self.params
        inertia = p.Ic + p.mp * p.lc**2
        sin, cos = np.sin(x[:, 1]), np.cos(x[:, 1])
        # the pole's equation gives its angular acceleration under that cart acceleration
        alpha = -(p.mp * p.lc * cos * accel + p.mp * p.g * p.lc * sin + p.bp * x[:, 3]) / inertia
        return (p.mc + p.mp) * accel + p.mp * p.lc * (cos * alpha - sin * x[:, 3] ** 2) + p.bc * x[:, 2]

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        y = self.error(x)
        near = (np.abs(y[:, 1]) < self.config.switch_angle) & (
            np.einsum("bi,ij,bj->b", y, self.S, y) < self.config.switch_cost
        )
        u = self.force_for(x, self.cart_acceleration(x))[:, None]
        if near.any():
            u[near] = rowwise_gain(self._minus_K, y[near])
        return np.clip(u, -self.params.force_limit, self.params.force_limit)


def energy_lqr(system: System = SYSTEMS["cartpole"], config: EnergyLQRConfig | None = None) -> EnergyShapingLQR:
    """The cart-pole's energy-shaping swing-up with an LQR at the top (registry factory).

    Parameters
    ----------
    system : System
        A cart-pole system (its nominal plant and control step ``dt``).
    config : EnergyLQRConfig, optional

    Returns
    -------
    EnergyShapingLQR
        ``get_control_output_batch(x (B, 4), t, index) -> (B, 1)`` [N].
    """
    target, params = _cartpole(system)
    return EnergyShapingLQR(params, target.dt, config)
