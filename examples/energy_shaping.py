"""Energy-shaping swing-up and LQR balance: a plug-in controller written only against ``import workbench``.

Try it::

    workbench simulate --system pendubot --controller examples/energy_shaping.py:EnergyShapingLQR --json
    workbench simulate --system pendubot --controller examples/energy_shaping.py:EnergyShapingLQR --plot p.png
    workbench robustness --system pendubot --controller examples/energy_shaping.py:EnergyShapingLQRBatch
    workbench compare --system pendubot --controller examples/energy_shaping.py:EnergyShapingLQR
    workbench simulate --system acrobot --controller examples/energy_shaping.py:AcrobotEnergyShapingLQR --json

The swing-up is the energy-based law of Fantoni, Lozano and Spong (pendubot) and of Xin and Kaneda (acrobot).
With ``E~ = E - E_upright`` the energy gap, ``qa`` the actuated joint and ``e`` its wrapped angle error to the
upright, the torque ``u`` solves ``kE E~ u + kD ddqa(u) + kP e = -kV dqa``, which makes

    V = kE/2 E~^2 + kD/2 dqa^2 + kP/2 e^2    decrease as    dV/dt = -kV dqa^2

(``dE/dt = dqa u`` without friction): the energy climbs to the upright's while the actuated link goes to its
upright angle. ``ddqa(u)`` comes from the double pendulum's equations, written out below. When the LQR
cost-to-go of the wrapped error falls below ``catch_cost`` the torque blends into the LQR's within
``blend_time``; a disturbance that throws the pendulum out of the LQR's reach (``release_cost``) hands it back
to the swing-up.

``EnergyShapingLQR`` is the scalar form (one object per rollout, its run state in one `Episode`);
``EnergyShapingLQRBatch`` runs the same arithmetic on a batch of rollouts, with one run-state entry per
rollout. Both default to the pendubot; ``AcrobotEnergyShapingLQR`` and ``AcrobotEnergyShapingLQRBatch`` use
`ACROBOT_CONFIG` (zero-argument classes, as a ``file.py:Class`` spec needs).

The default gains came from a random search on the v2 performance score and the robustness grid (seed 0),
keeping only gains whose swing-up also succeeds with 1 % changes of m2, I1 and r2. Measured: pendubot
performance 0.535 (swing-up 1.55 s), robustness 0.735; acrobot performance 0.434 (1.62 s), robustness 0.660.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

import workbench as wb

__all__ = [
    "ACROBOT_CONFIG",
    "AcrobotEnergyShapingLQR",
    "AcrobotEnergyShapingLQRBatch",
    "EnergyShapingConfig",
    "EnergyShapingLQR",
    "EnergyShapingLQRBatch",
    "EnergyShapingLaw",
    "Episode",
    "bias_torques",
    "mass_matrix",
    "mechanical_energy",
    "upright_energy",
    "upright_linearisation",
]

UPRIGHT = np.array([np.pi, 0.0, 0.0, 0.0])


# -- the double pendulum, by hand ---------------------------------------------------------------------------
# Inertias I1, I2 are about the joint axes; q = 0 hangs down; V = 0 at the shoulder's height.


def mass_matrix(q2: np.ndarray, p: wb.DoublePendulumParameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entries ``M11, M12, M22`` [kg m^2] of the symmetric mass matrix.

    Parameters
    ----------
    q2 : ndarray, shape (...)
        Elbow angle [rad].
    p : DoublePendulumParameters

    Returns
    -------
    M11, M12, M22 : ndarray, shape (...)
        ``M11 = I1 + I2 + m2 l1^2 + 2 m2 l1 r2 cos q2``, ``M12 = I2 + m2 l1 r2 cos q2``, ``M22 = I2``.
    """
    coupling = p.m2 * p.l1 * p.r2 * np.cos(q2)
    m22 = np.full_like(coupling, p.I2)
    return p.I1 + p.I2 + p.m2 * p.l1**2 + 2.0 * coupling, p.I2 + coupling, m22


def mechanical_energy(x: np.ndarray, p: wb.DoublePendulumParameters) -> np.ndarray:
    """Kinetic plus potential energy [J], ``x`` shape (..., 4) ``[q1, q2, dq1, dq2]`` -> shape (...).

    ``T = 1/2 dq^T M dq`` and ``V = -g (m1 r1 + m2 l1) cos q1 - g m2 r2 cos(q1 + q2)``.
    """
    q1, q2, dq1, dq2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    m11, m12, m22 = mass_matrix(q2, p)
    kinetic = 0.5 * (m11 * dq1**2 + 2.0 * m12 * dq1 * dq2 + m22 * dq2**2)
    potential = -p.g * (p.m1 * p.r1 + p.m2 * p.l1) * np.cos(q1) - p.g * p.m2 * p.r2 * np.cos(q1 + q2)
    return kinetic + potential  # type: ignore[no-any-return]


def upright_energy(p: wb.DoublePendulumParameters) -> float:
    """Energy of the upright at rest [J]."""
    return float(mechanical_energy(UPRIGHT, p))


def bias_torques(x: np.ndarray, p: wb.DoublePendulumParameters) -> tuple[np.ndarray, np.ndarray]:
    """``h = C(q, dq) dq - G(q) + friction``, so that ``M ddq = u - h``; ``x`` (..., 4) -> ``h1, h2`` (...) [Nm].

    ``G = -dV/dq`` is the gravity torque, friction ``b dq + cf arctan(100 dq)`` as the workbench's plant.
    """
    q1, q2, dq1, dq2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    coupling = p.m2 * p.l1 * p.r2 * np.sin(q2)
    gravity_2 = -p.g * p.m2 * p.r2 * np.sin(q1 + q2)
    gravity_1 = -p.g * (p.m1 * p.r1 + p.m2 * p.l1) * np.sin(q1) + gravity_2
    h1 = -coupling * (2.0 * dq1 * dq2 + dq2**2) - gravity_1 + p.b1 * dq1 + p.cf1 * np.arctan(100.0 * dq1)
    h2 = coupling * dq1**2 - gravity_2 + p.b2 * dq2 + p.cf2 * np.arctan(100.0 * dq2)
    return h1, h2


def upright_linearisation(p: wb.DoublePendulumParameters, actuated: int) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``dx/dt = A dx + B du`` at the upright for a torque on joint ``actuated`` (0 or 1).

    Returns
    -------
    A : ndarray, shape (4, 4)
    B : ndarray, shape (4, 1)
        The state is ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s], the input the actuated torque [Nm].
    """
    m11, m12, m22 = mass_matrix(np.array(0.0), p)
    mass = np.array([[m11, m12], [m12, m22]])
    g2 = p.g * p.m2 * p.r2
    gravity_stiffness = np.array([[p.g * (p.m1 * p.r1 + p.m2 * p.l1) + g2, g2], [g2, g2]])  # dG/dq at the top
    damping = np.diag([p.b1 + 100.0 * p.cf1, p.b2 + 100.0 * p.cf2])
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = np.linalg.solve(mass, gravity_stiffness)
    A[2:, 2:] = -np.linalg.solve(mass, damping)
    B = np.zeros((4, 1))
    B[2:, 0] = np.linalg.solve(mass, np.eye(2)[actuated])
    return A, B


# -- the controller -----------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class EnergyShapingConfig:
    """Gains of the swing-up and of the LQR, and the switching thresholds.

    Attributes
    ----------
    system : {"pendubot", "acrobot"}
        Pendubot: torque on the shoulder, which is brought to ``q1 = pi``. Acrobot: torque on the elbow, which
        is brought to ``q2 = 0``.
    k_energy : float
        ``kE``, weight of the energy gap in ``V`` [1/J^2] (``V`` is unitless). The four gains ``kE, kD, kP,
        kV`` matter through their ratios, the denominator floor and the torque limit.
    k_velocity : float
        ``kD``, weight of the actuated joint's velocity in ``V`` [s^2/rad^2].
    k_angle : float
        ``kP``, weight of the actuated joint's angle error in ``V`` [1/rad^2].
    k_damping : float
        ``kV``, the decay ``dV/dt = -kV dqa^2`` [s/rad^2].
    min_denominator : float
        Floor of ``kE E~ + kD M_pp / det M``, which the law divides by [1/J].
    kick : float
        Torque [Nm] added near the hanging rest, ``kick exp(-(E - E_rest) / kick_energy)``: the hanging rest
        is an equilibrium of the acrobot's law (its actuated angle error is zero there), the kick leaves it.
    kick_energy : float
        Energy above the hanging rest over which the kick fades [J].
    lqr_q : tuple of 4 float
        Diagonal LQR weights of the ``[q1, q2, dq1, dq2]`` errors.
    lqr_r : float
        LQR weight of the actuated torque.
    catch_cost : float
        Hand over to the LQR when ``y^T S y`` falls below this (``y`` the wrapped error to the upright,
        ``S`` the Riccati solution).
    release_cost : float
        Hand back to the swing-up when ``y^T S y`` exceeds this (> ``catch_cost``).
    blend_time : float
        After a catch the torque moves linearly from the swing-up's to the LQR's over this time [s] (>= 0):
        a jump of several Nm in one step would cost more torque smoothness than the whole swing-up.
    """

    system: str = "pendubot"
    k_energy: float = 1.0
    k_velocity: float = 1.6
    k_angle: float = 16.0
    k_damping: float = 4.4
    min_denominator: float = 0.5
    kick: float = 0.0
    kick_energy: float = 0.4
    lqr_q: tuple[float, float, float, float] = (4.0, 1.0, 0.04, 0.04)
    lqr_r: float = 0.8
    catch_cost: float = 2.5
    release_cost: float = 100.0
    blend_time: float = 0.4

    def __post_init__(self) -> None:
        if self.system not in ("pendubot", "acrobot"):
            raise wb.ConfigError(f"system must be 'pendubot' or 'acrobot', got {self.system!r}")
        positive = ("k_energy", "k_velocity", "k_angle", "k_damping", "min_denominator", "kick_energy", "lqr_r",
                    "catch_cost")  # fmt: skip
        for name in positive:
            if not getattr(self, name) > 0:
                raise wb.ConfigError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if not self.blend_time >= 0:
            raise wb.ConfigError(f"blend_time must be >= 0 s, got {self.blend_time!r}")
        if len(self.lqr_q) != 4 or not min(self.lqr_q) >= 0:
            raise wb.ConfigError(f"lqr_q must be 4 numbers >= 0, got {self.lqr_q!r}")
        if not self.release_cost > self.catch_cost:
            raise wb.ConfigError(f"release_cost ({self.release_cost}) must exceed catch_cost ({self.catch_cost})")

    @property
    def actuated(self) -> int:
        """Index of the actuated joint: 0 (the pendubot's shoulder) or 1 (the acrobot's elbow)."""
        return 0 if self.system == "pendubot" else 1


class EnergyShapingLaw:
    """The design shared by the scalar and batch controllers: model, energies, LQR gain. Holds no run state.

    Every method takes states of shape (..., 4), so one rollout (4,) and a batch (B, 4) run the same
    arithmetic.

    Parameters
    ----------
    config : EnergyShapingConfig, optional

    Attributes
    ----------
    params : DoublePendulumParameters
        The controller's model: the v2 nominal pendulum of ``config.system``.
    torque_limit : float
        Clip of the actuated torque [Nm], the model's (6 Nm in v2).
    K : ndarray, shape (4,)
        LQR gain, ``u = -K y`` [Nm per unit of error].
    S : ndarray, shape (4, 4)
        Solution of the continuous algebraic Riccati equation.
    """

    def __init__(self, config: EnergyShapingConfig | None = None) -> None:
        self.config = config if config is not None else EnergyShapingConfig()
        self.params = wb.parameters(self.config.system)
        self.actuated = self.config.actuated
        self.torque_limit = self.params.torque_limit[self.actuated]
        self.upright_energy = upright_energy(self.params)
        self.rest_energy = float(mechanical_energy(np.zeros(4), self.params))
        A, B = upright_linearisation(self.params, self.actuated)
        Q, R = np.diag(self.config.lqr_q), np.array([[self.config.lqr_r]])
        self.S = scipy.linalg.solve_continuous_are(A, B, Q, R)
        self.K = np.linalg.solve(R, B.T @ self.S)[0]

    def error(self, x: np.ndarray) -> np.ndarray:
        """Error to the upright, shape (..., 4), angles wrapped into [-pi, pi)."""
        return wb.wrap_angle_errors(x - UPRIGHT)

    def cost_to_go(self, y: np.ndarray) -> np.ndarray:
        """``y^T S y`` of errors ``y`` (..., 4) -> (...)."""
        return np.einsum("...i,ij,...j->...", y, self.S, y)  # type: ignore[no-any-return]

    def balance(self, y: np.ndarray) -> np.ndarray:
        """LQR torque ``-K y`` [Nm] of errors ``y`` (..., 4) -> (...), clipped."""
        return self.clip(-np.einsum("i,...i->...", self.K, y))

    def swing_up(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Energy-shaping torque [Nm] of states ``x`` (..., 4) and their wrapped errors ``y`` -> (...), clipped.

        Solves ``kE E~ u + kD ddqa(u) + kP e = -kV dqa`` for ``u``, where ``ddqa(u) = (M_pp (u - h_a) + M_ap
        h_p) / det M`` is the actuated row of ``M ddq = [u, 0] - h`` (``a`` actuated, ``p`` passive joint).
        """
        c = self.config
        m11, m12, m22 = mass_matrix(x[..., 1], self.params)
        det = m11 * m22 - m12 * m12
        h1, h2 = bias_torques(x, self.params)
        if self.actuated == 0:
            m_pp, h_a, h_p, velocity = m22, h1, h2, x[..., 2]
        else:
            m_pp, h_a, h_p, velocity = m11, h2, h1, x[..., 3]
        energy = mechanical_energy(x, self.params)
        acceleration_at_zero_torque = (m12 * h_p - m_pp * h_a) / det
        denominator = np.maximum(c.k_energy * (energy - self.upright_energy) + c.k_velocity * m_pp / det,
                                 c.min_denominator)  # fmt: skip
        u = -(c.k_damping * velocity + c.k_angle * y[..., self.actuated]
              + c.k_velocity * acceleration_at_zero_torque) / denominator  # fmt: skip
        if c.kick:
            u = u + c.kick * np.exp(-(energy - self.rest_energy) / c.kick_energy)
        return self.clip(u)

    def blend(self, u_swing: np.ndarray, u_balance: np.ndarray, since_catch: np.ndarray | float) -> np.ndarray:
        """Torque moving from ``u_swing`` to ``u_balance`` [Nm] within ``blend_time`` of a catch ``since_catch`` [s]
        ago (all of one shape (...))."""
        if self.config.blend_time == 0:
            return u_balance
        weight = np.minimum(since_catch / self.config.blend_time, 1.0)
        return np.where(weight >= 1.0, u_balance, u_swing + weight * (u_balance - u_swing))  # type: ignore[no-any-return]

    def clip(self, u: np.ndarray) -> np.ndarray:
        """Actuated torque clipped to the torque limit [Nm]."""
        return np.clip(u, -self.torque_limit, self.torque_limit)  # type: ignore[no-any-return]

    def joint_torques(self, u_actuated: np.ndarray) -> np.ndarray:
        """Actuated torques (...) -> joint torques (..., 2) [Nm], 0 on the passive joint."""
        u = np.zeros((*np.shape(u_actuated), 2))
        u[..., self.actuated] = u_actuated
        return u


@dataclass
class Episode:
    """Run state of one rollout, rebuilt by ``reset()``.

    Attributes
    ----------
    balancing : bool
        The LQR is in charge (after a catch, until a release).
    caught_at : float
        Time of the last catch [s] (NaN before the first).
    """

    balancing: bool = False
    caught_at: float = float("nan")


class EnergyShapingLQR:
    """Energy-shaping swing-up, then LQR at the upright: the scalar form, one object per rollout.

    Parameters
    ----------
    config : EnergyShapingConfig, optional
        Gains and thresholds; the default swings up the pendubot.
    """

    def __init__(self, config: EnergyShapingConfig | None = None) -> None:
        self.law = EnergyShapingLaw(config)
        self.reset()

    def reset(self) -> None:
        """Start a new rollout in the swing-up."""
        self.episode = Episode()

    def get_control_output(self, x: np.ndarray, t: float) -> np.ndarray:
        """Joint torques.

        Parameters
        ----------
        x : ndarray, shape (4,)
            Measured state ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s].
        t : float
            Time [s] (only the blend after a catch uses it).

        Returns
        -------
        ndarray, shape (2,)
            ``[u1, u2]`` [Nm], 0 on the passive joint.
        """
        law, episode = self.law, self.episode
        x = np.asarray(x, dtype=float)
        y = law.error(x)
        cost = law.cost_to_go(y)
        if episode.balancing and cost > law.config.release_cost:
            episode.balancing = False
        elif not episode.balancing and cost < law.config.catch_cost:
            episode.balancing, episode.caught_at = True, t
        u = law.swing_up(x, y)
        if episode.balancing:
            u = law.blend(u, law.balance(y), t - episode.caught_at)
        return law.joint_torques(u)


class EnergyShapingLQRBatch(wb.BatchControllerBase):
    """`EnergyShapingLQR` on a batch of rollouts in one call per step (the same numbers, row by row).

    Parameters
    ----------
    config : EnergyShapingConfig, optional
    """

    def __init__(self, config: EnergyShapingConfig | None = None) -> None:
        self.law = EnergyShapingLaw(config)
        self.reset_batch(1)

    def reset_batch(self, n: int) -> None:
        """Start ``n`` rollouts in the swing-up.

        The run state is one `Episode` field per rollout: ``balancing`` shape (n,) bool and ``caught_at``
        shape (n,) [s].
        """
        self.balancing = np.zeros(n, dtype=bool)
        self.caught_at = np.full(n, np.nan)

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        """Joint torques (B, 2) [Nm] for measured states ``x`` (B, 4) of the rollouts ``index`` (B,) int."""
        law = self.law
        x = np.asarray(x, dtype=float)
        y = law.error(x)
        cost = law.cost_to_go(y)
        was = self.balancing[index]
        released = was & (cost > law.config.release_cost)
        caught = ~was & (cost < law.config.catch_cost)
        balancing = (was & ~released) | caught
        self.balancing[index] = balancing
        self.caught_at[index[caught]] = t
        u = law.swing_up(x, y)
        if balancing.any():
            rows = np.flatnonzero(balancing)
            u[rows] = law.blend(u[rows], law.balance(y[rows]), t - self.caught_at[index[rows]])
        return law.joint_torques(u)


#: Gains of the acrobot's swing-up (torque on the elbow).
ACROBOT_CONFIG = EnergyShapingConfig(
    system="acrobot",
    k_energy=5.2,
    k_velocity=0.47,
    k_angle=1.35,
    k_damping=2.1,
    kick=1.7,
    kick_energy=0.4,
    lqr_q=(6.9, 0.23, 0.016, 0.016),
    lqr_r=0.24,
    catch_cost=9.3,
    release_cost=19.0,
    blend_time=0.35,
)


class AcrobotEnergyShapingLQR(EnergyShapingLQR):
    """`EnergyShapingLQR` with the acrobot's gains `ACROBOT_CONFIG` by default."""

    def __init__(self, config: EnergyShapingConfig | None = None) -> None:
        super().__init__(config if config is not None else ACROBOT_CONFIG)


class AcrobotEnergyShapingLQRBatch(EnergyShapingLQRBatch):
    """`EnergyShapingLQRBatch` with the acrobot's gains `ACROBOT_CONFIG` by default."""

    def __init__(self, config: EnergyShapingConfig | None = None) -> None:
        super().__init__(config if config is not None else ACROBOT_CONFIG)
