"""A global controller for the v3 protocol (issue 36): a sampling MPC (MPPI) from any state into an LQR hold.

The v3 run resets the pendulum 15 times to a random configuration; the score is the time with the end effector
above 90 % of its reach. Away from the upright a model-predictive path-integral controller (MPPI) plans the
actuated torque over a short horizon on the nominal model (closed-form double-pendulum dynamics, RK4 at the
planning step): ``samples`` perturbed torque sequences around the previous plan, each rolled out for
``horizon`` planning steps, weighted by ``exp(-cost / temperature)``; the cost rewards height (the deficit
``0.5 - h`` of the end effector integrated over the horizon) and ends in the LQR's cost-to-go, so that plans
arrive where the hold can take over. Near the upright (LQR cost-to-go ``y' S y`` below ``enter``) the LQR of
`workbench.controllers.lqr` holds, and hands back above ``leave`` (hysteresis).

The whole batch plans at once (rows of all rollouts in MPPI mode stacked); each rollout draws its noise from
its own generator (``SeedSequence(seed, spawn_key=(rollout,))``), so a rollout's torques do not depend on the
batch around it. A plan is held for ``replan_every`` simulation steps; a rollout that comes back after a gap
in its calls (a v3 reset) starts from a fresh plan.

Measured (``benchmarks/v3_uptime.py``; tuned on the seeded variant's seeds 0-4 only: height weight, temperature,
samples, horizon): official mode (legacy seed 333 / 777) acrobot 0.827, pendubot 0.838; v3-seeded over the
held-out seeds 100-104 acrobot 0.803 [0.796, 0.811], pendubot 0.836 [0.826, 0.845] (95 %). Best published:
0.658 and 0.799. A 60 s run costs about 15 s alone, 70-80 s for five seeds in one batch (2 shared cores).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.controllers.base import BatchControllerBase
from workbench.controllers.lqr import LQRConfig, LQRController
from workbench.models.double_pendulum.parameters import DoublePendulumParameters, v2_parameters
from workbench.models.errors import ConfigError
from workbench.models.systems import System, actuated_joint

__all__ = ["GlobalConfig", "GlobalController", "make", "pendulum_rhs"]


def pendulum_rhs(params: DoublePendulumParameters, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """State derivative of the frictionless double pendulum without rotor inertia, ``x`` (N, 4), ``u`` (N, 2)
    joint torques [Nm] -> (N, 4) [rad/s, rad/s, rad/s^2, rad/s^2]. (The v2 / v3 plant; friction and ``Ir`` are
    ignored: they are zero there.)"""
    p = params
    q1, q2, dq1, dq2 = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    c2, s2 = np.cos(q2), np.sin(q2)
    s1, s12 = np.sin(q1), np.sin(q1 + q2)
    coupling = p.m2 * p.l1 * p.r2
    m11 = p.I1 + p.I2 + p.m2 * p.l1**2 + 2 * coupling * c2
    m12 = p.I2 + coupling * c2
    m22 = p.I2
    g2 = p.g * p.m2 * p.r2 * s12
    g1 = p.g * (p.m1 * p.r1 + p.m2 * p.l1) * s1 + g2
    f1 = u[:, 0] + coupling * s2 * (2 * dq1 * dq2 + dq2**2) - g1
    f2 = u[:, 1] - coupling * s2 * dq1**2 - g2
    det = m11 * m22 - m12**2
    out = np.empty_like(x)
    out[:, 0], out[:, 1] = dq1, dq2
    out[:, 2] = (m22 * f1 - m12 * f2) / det
    out[:, 3] = (m11 * f2 - m12 * f1) / det
    return out


def _rk4(params: DoublePendulumParameters, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    k1 = pendulum_rhs(params, x, u)
    k2 = pendulum_rhs(params, x + 0.5 * dt * k1, u)
    k3 = pendulum_rhs(params, x + 0.5 * dt * k2, u)
    k4 = pendulum_rhs(params, x + dt * k3, u)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


@dataclass(frozen=True, kw_only=True)
class GlobalConfig:
    """Settings of the global controller.

    Attributes
    ----------
    samples : int
        MPPI samples per rollout and plan.
    horizon : int
        Planning steps.
    plan_dt : float
        Planning step [s] (torque held over it).
    replan_every : int
        Simulation steps between plans (``plan_dt / 0.002`` keeps plan and execution in step).
    sigma : float
        Standard deviation of the torque noise [Nm].
    temperature : float
        MPPI temperature, relative to the spread ``mean(cost) - min(cost)`` of a plan's samples.
    height_weight : float
        Weight of the integrated height deficit ``(0.5 - h) dt`` [1/(m s)].
    terminal_weight : float
        Weight of the final LQR cost-to-go (capped at ``terminal_cap``).
    terminal_cap : float
    torque : float
        Torque bound of the actuated joint [Nm].
    enter, leave : float
        LQR cost-to-go below which the LQR holds, and above which MPPI takes over again.
    seed : int
        Seed of the MPPI noise.
    """

    samples: int = 512
    horizon: int = 40
    plan_dt: float = 0.02
    replan_every: int = 10
    sigma: float = 3.0
    temperature: float = 0.01
    height_weight: float = 300.0
    terminal_weight: float = 0.05
    terminal_cap: float = 200.0
    torque: float = 6.0
    enter: float = 2.0
    leave: float = 8.0
    seed: int = 0

    def __post_init__(self) -> None:
        if min(self.samples, self.horizon, self.replan_every) < 1:
            raise ConfigError(f"samples, horizon and replan_every must be >= 1, got {self}")
        if not (self.plan_dt > 0 and self.sigma >= 0 and self.temperature > 0 and 0 < self.torque):
            raise ConfigError(f"plan_dt, temperature and torque must be > 0 and sigma >= 0, got {self}")
        if not 0 <= self.enter < self.leave:
            raise ConfigError(f"need 0 <= enter < leave, got {self.enter} and {self.leave}")


class GlobalController(BatchControllerBase):
    """MPPI swing-up from any state into the LQR hold at the upright (module docstring).

    Parameters
    ----------
    system : {"acrobot", "pendubot"}
    config : GlobalConfig, optional
    """

    def __init__(self, system: str, config: GlobalConfig | None = None) -> None:
        self.system = system
        self.config = config if config is not None else GlobalConfig()
        self.joint = actuated_joint(system)
        self.params = v2_parameters(system, self.config.torque)
        self.lqr = LQRController(self.params, LQRConfig(cost_to_go_cut=np.inf))
        self.reset_batch(1)

    def reset_batch(self, n: int) -> None:
        c = self.config
        self._rngs = [np.random.default_rng(np.random.SeedSequence(c.seed, spawn_key=(i,))) for i in range(n)]
        self._plan = np.zeros((n, c.horizon))
        self._holding = np.zeros(n, dtype=bool)
        self._next_plan = np.zeros(n, dtype=int)  # simulation step of each rollout's next plan
        self._last_k = np.full(n, -10, dtype=int)
        self._u = np.zeros(n)

    def cost_to_go(self, x: np.ndarray) -> np.ndarray:
        """LQR cost-to-go ``y' S y`` of the wrapped error to the upright, ``x`` (B, 4) -> (B,)."""
        y = self.lqr.error(x)
        return np.einsum("bi,ij,bj->b", y, self.lqr.S, y)  # type: ignore[no-any-return]

    def _costs(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Cost of torque sequences ``u`` (R, K, H) from states ``x0`` (R, 4) -> (R, K).

        A sampled rollout that enters the LQR's basin (cost-to-go below ``enter``) follows the LQR from then on,
        as the controller itself would: a plan only has to reach the basin.
        """
        c, p = self.config, self.params
        r, k, h = u.shape
        x = np.repeat(x0, k, axis=0)
        torque = np.zeros((r * k, 2))
        cost = np.zeros(r * k)
        caught = np.zeros(r * k, dtype=bool)
        flat = u.reshape(r * k, h)
        gain = self.lqr.K[self.joint]
        for step in range(h):
            y = self.lqr.error(x)
            caught |= np.einsum("bi,ij,bj->b", y, self.lqr.S, y) < c.enter
            torque[:, self.joint] = np.where(caught, np.clip(-y @ gain, -c.torque, c.torque), flat[:, step])
            x = _rk4(p, x, torque, c.plan_dt)
            height = -p.l1 * np.cos(x[:, 0]) - p.l2 * np.cos(x[:, 0] + x[:, 1])
            cost += (0.5 - height) * (c.height_weight * c.plan_dt)
        cost += c.terminal_weight * np.minimum(self.cost_to_go(x), c.terminal_cap)
        return cost.reshape(r, k)

    def _replan(self, x: np.ndarray, rows: np.ndarray, fresh: np.ndarray) -> None:
        c = self.config
        shift = self._plan[rows]
        mean = np.where(fresh[:, None], 0.0, np.concatenate([shift[:, 1:], shift[:, -1:]], axis=1))
        noise = np.stack([self._rngs[i].standard_normal((c.samples, c.horizon)) for i in rows]) * c.sigma
        noise[:, 0] = 0.0  # the previous plan itself is a sample
        u = np.clip(mean[:, None, :] + noise, -c.torque, c.torque)
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging sample: its cost is inf, its weight 0
            cost = self._costs(x, u)
        cost[~np.isfinite(cost)] = np.inf
        low = np.minimum(cost.min(axis=1, keepdims=True), 1e300)
        finite = np.isfinite(cost)
        mean_cost = np.where(finite, cost, 0.0).sum(axis=1, keepdims=True) / np.maximum(
            finite.sum(axis=1, keepdims=True), 1
        )
        spread = np.maximum(mean_cost - low, 1e-9)
        w = np.exp(-(cost - low) / (c.temperature * spread))
        w[~finite.any(axis=1)] = 1.0  # every sample diverged: their plain mean
        w /= w.sum(axis=1, keepdims=True)
        self._plan[rows] = np.einsum("rk,rkh->rh", w, u)

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        c = self.config
        rows = np.asarray(index)
        k = round(t / 0.002)
        ctg = self.cost_to_go(x)
        holding = self._holding[rows]
        holding = np.where(holding, ctg < c.leave, ctg < c.enter)
        self._holding[rows] = holding
        gap = k - self._last_k[rows] > 1  # first call, or back from a reset
        self._last_k[rows] = k
        u = np.zeros((rows.size, 2))
        if holding.any():
            u[holding] = self.lqr.get_control_output_batch(x[holding], t, rows[holding])
        swing = ~holding
        due = swing & (gap | (k >= self._next_plan[rows]))
        if due.any():
            r = rows[due]
            self._replan(x[due], r, gap[due] | (self._next_plan[r] < 0))
            self._next_plan[r] = k + c.replan_every
            self._u[r] = self._plan[r, 0]
        self._next_plan[rows[holding]] = -1  # a fresh plan when the hold lets go
        u[swing, self.joint] = self._u[rows[swing]]
        return u


def make(system: System) -> GlobalController:
    """The tuned global controller of ``system`` (seed 0), for the registry: ``make(get_system("acrobot"))``."""
    return GlobalController(system.name, GlobalConfig())
