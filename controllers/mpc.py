"""iLQR model-predictive control, batched over rollouts.

Every ``replan_every`` simulation steps each rollout re-solves a receding-horizon tracking problem over
``horizon`` steps of 2 ms from its measured state: the shipped reference (then the upright at rest), with
wrapped angle errors and, as the terminal weight, the TVLQR cost-to-go of the reference at the horizon's
end. One (or more) iLQR iterations per replan, warm-started by the previous plan shifted and rolled out in
closed loop with its gains. Between replans the plan's feedback gains are applied:
``u = u_plan[j] + K_plan[j] (x - x_plan[j])``. The dynamics and their exact Jacobians are compiled
(`workbench.models.compiled.BatchFunction`), and the backward pass is vectorised over rollouts, so a batch of B
rollouts costs ``horizon`` compiled calls per pass, not B times as many.

Replanning at 50 Hz with gains in between (instead of 10 iterations at every 2 ms step as the reference's
C++ MPC) keeps the full 722-run robustness grid to minutes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from workbench.controllers.base import BatchControllerBase, wrap_angle_errors
from workbench.controllers.ilqr import pendulum_dynamics
from workbench.controllers.lqr import LQRController
from workbench.controllers.trajectory import ReferenceTrajectory
from workbench.controllers.tvlqr import riccati_gains
from workbench.models.compiled import BatchFunction
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.double_pendulum.symbolic import NP, symbolic_dynamics
from workbench.models.errors import ConfigError
from workbench.models.systems import actuated_joint

__all__ = ["ILQRMPC", "MPCConfig"]

UPRIGHT = np.array([np.pi, 0.0, 0.0, 0.0])


@dataclass(frozen=True, kw_only=True)
class MPCConfig:
    """Settings of the iLQR-MPC.

    Attributes
    ----------
    horizon : int
        Steps of ``dt`` in the prediction.
    dt : float
        Prediction step [s] (the simulation step: the plan's samples line up with the simulator's).
    replan_every : int
        Simulation steps between replans (gains applied in between).
    iterations : int
        iLQR iterations per replan.
    Q : tuple of 4 float
        Stage weights of the wrapped state error (per step).
    R : float
        Stage weight of the torque error (per step).
    regularisation : float
        Added to ``Q_uu``.
    torque_limit : float
        Bound on the actuated torque in the plan [Nm].
    """

    horizon: int = 100
    dt: float = 0.002
    replan_every: int = 10
    iterations: int = 1
    Q: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)
    R: float = 0.1
    regularisation: float = 1e-6
    torque_limit: float = 6.0

    def __post_init__(self) -> None:
        if self.horizon < 2 or self.replan_every < 1 or self.iterations < 1 or self.replan_every > self.horizon:
            raise ConfigError(f"invalid MPC settings: {self}")


@cache
def _functions() -> tuple[ca.Function, ca.Function]:
    dyn = symbolic_dynamics()
    x, u, p, dt = ca.SX.sym("x", 4), ca.SX.sym("u", 2), ca.SX.sym("p", NP), ca.SX.sym("dt")
    xn = dyn.rk4_expr(x, u, p, dt)
    step = ca.Function("mpc_step", [x, u, p, dt], [xn], ["x", "u", "p", "dt"], ["xn"])
    jac = ca.Function("mpc_jac", [x, u, p, dt], [ca.vec(ca.jacobian(xn, x).T), ca.jacobian(xn, u)],
                      ["x", "u", "p", "dt"], ["A", "B"])  # fmt: skip
    return step, jac


class ILQRMPC(BatchControllerBase):
    """Receding-horizon iLQR tracking ``reference`` (see the module docstring).

    Parameters
    ----------
    reference : ReferenceTrajectory
        Sampled at ``config.dt``; after its end the target is the upright at rest with zero torque.
    system : {"acrobot", "pendubot"}
    config : MPCConfig, optional
    """

    def __init__(self, reference: ReferenceTrajectory, system: str, config: MPCConfig | None = None) -> None:
        self.config = config if config is not None else MPCConfig()
        if abs(reference.dt - self.config.dt) > 1e-12:
            raise ConfigError(
                f"the reference is sampled every {reference.dt} s, the MPC predicts every {self.config.dt} s"
            )
        self.system = system
        self.params = v2_parameters(system)
        self.joint = actuated_joint(system)
        self.S = LQRController(self.params).S
        n = self.config.horizon
        tail = n + self.config.replan_every + 1
        self._x_ref = np.vstack([reference.x, np.tile(UPRIGHT, (tail, 1))])
        self._u_ref = np.concatenate([reference.u[:, self.joint], np.zeros(tail)])
        self._Q = np.asarray(self.config.Q, dtype=float)
        # terminal weight at the horizon's end: the TVLQR cost-to-go of the reference at that time (the
        # LQR cost-to-go S beyond it), so that a short horizon still sees the rest of the swing-up
        dyn = pendulum_dynamics(system, self.params, self.config.dt)
        A, B = dyn.jacobians(reference.x, reference.u[:, self.joint : self.joint + 1])
        _, P = riccati_gains(A, B, np.diag(self._Q), np.array([[self.config.R]]), self.S)
        self._P = np.concatenate([P, np.tile(self.S, (tail, 1, 1))])
        self._sizes = 0
        self.reset_batch(1)

    # -- compiled batch functions, grown to the largest batch seen -------------------------------------------
    def _ensure(self, rows: int) -> None:
        if rows <= self._sizes:
            return
        step, jac = _functions()
        self._step = BatchFunction(step, rows)
        self._jac = BatchFunction(jac, rows * self.config.horizon)
        for f in (self._step, self._jac):
            f.set_static("p", np.tile(self.params.vector(), (f.n, 1)))
            f.set_static("dt", np.full(f.n, self.config.dt))
        self._sizes = rows

    def reset_batch(self, n: int) -> None:
        h = self.config.horizon
        self._n = n
        self._plan_u = np.zeros((n, h))
        self._plan_x = np.zeros((n, h + 1, 4))
        self._plan_K = np.zeros((n, h, 4))
        self._plan_start = np.full(n, -(10**9), dtype=int)  # step index at which each plan starts
        self._ensure(n)

    # -- the iLQR pieces -------------------------------------------------------------------------------------
    def _rollout(self, x0: np.ndarray, u: np.ndarray, x_nom: np.ndarray | None, K: np.ndarray | None,
                 k: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        rows, h = u.shape
        lim = self.config.torque_limit
        xs = np.empty((rows, h + 1, 4))
        us = np.empty((rows, h))
        xs[:, 0] = x0
        step = self._step
        tau = step.inputs["u"]
        for i in range(h):
            ui = u[:, i]
            if K is not None and x_nom is not None and k is not None:
                ui = ui + k[:, i] + np.einsum("bj,bj->b", K[:, i], wrap_angle_errors(xs[:, i] - x_nom[:, i]))
            ui = np.clip(ui, -lim, lim)
            us[:, i] = ui
            step.inputs["x"][:rows] = xs[:, i]
            tau[:rows] = 0.0
            tau[:rows, self.joint] = ui
            step.evaluate(rows)
            xs[:, i + 1] = step.outputs["xn"][:rows]
        return xs, us

    def _backward(
        self, xs: np.ndarray, us: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray, P_end: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        rows, h = us.shape
        jac = self._jac
        m = rows * h
        jac.inputs["x"][:m] = xs[:, :h].reshape(m, 4)
        jac.inputs["u"][:m] = 0.0
        jac.inputs["u"][:m, self.joint] = us.reshape(m)
        jac.evaluate(m)
        A = jac.outputs["A"][:m].reshape(rows, h, 4, 4)  # rows of A (vec of A^T)
        Bv = jac.outputs["B"][:m].reshape(rows, h, 2, 4)[:, :, self.joint, :]  # column-major (4, 2) blocks
        Q, R, mu = self._Q, self.config.R, self.config.regularisation
        Vx = np.einsum("ij,bj->bi", P_end, wrap_angle_errors(xs[:, h] - x_ref[:, h]))
        Vxx = np.broadcast_to(P_end, (rows, 4, 4)).copy()
        k = np.empty((rows, h))
        K = np.empty((rows, h, 4))
        for i in range(h - 1, -1, -1):
            Ai, Bi = A[:, i], Bv[:, i]
            lx = Q * wrap_angle_errors(xs[:, i] - x_ref[:, i])
            lu = R * (us[:, i] - u_ref[:, i])
            VxxA = np.einsum("bij,bjk->bik", Vxx, Ai)
            VxxB = np.einsum("bij,bj->bi", Vxx, Bi)
            Qx = lx + np.einsum("bji,bj->bi", Ai, Vx)
            Qu = lu + np.einsum("bj,bj->b", Bi, Vx)
            Qxx = np.einsum("bji,bjk->bik", Ai, VxxA)
            Qxx[:, range(4), range(4)] += Q
            Qux = np.einsum("bj,bjk->bk", Bi, VxxA)
            Quu = R + np.einsum("bj,bj->b", Bi, VxxB)
            inv = 1.0 / (Quu + mu)
            k[:, i] = -Qu * inv
            K[:, i] = -Qux * inv[:, None]
            # V_x = Q_x + K^T Q_uu k + K^T Q_u + Q_ux^T k ; V_xx = Q_xx + K^T Q_uu K + K^T Q_ux + Q_ux^T K
            Vx = Qx + K[:, i] * (Quu * k[:, i] + Qu)[:, None] + Qux * k[:, i][:, None]
            KQux = K[:, i][:, :, None] * Qux[:, None, :]
            Vxx = Qxx + Quu[:, None, None] * K[:, i][:, :, None] * K[:, i][:, None, :] + KQux + KQux.transpose(0, 2, 1)
            Vxx = 0.5 * (Vxx + Vxx.transpose(0, 2, 1))
        return k, K

    def _replan(self, x: np.ndarray, rows: np.ndarray, step_index: int) -> None:
        cfg = self.config
        h = cfg.horizon
        offs = step_index + np.arange(h + 1)
        offs = np.minimum(offs, self._x_ref.shape[0] - 1)
        x_ref = np.broadcast_to(self._x_ref[offs], (rows.size, h + 1, 4))
        u_ref = np.broadcast_to(self._u_ref[offs[:h]], (rows.size, h))
        # warm start: the previous plan shifted to now, padded with the reference, rolled out in closed loop
        # with the previous plan's gains (an open-loop rollout drifts away on a perturbed plant)
        shift = step_index - self._plan_start[rows]
        u = np.array(u_ref)
        x_nom = np.array(x_ref)
        K_warm = np.zeros((rows.size, h, 4))
        for r, (row, s) in enumerate(zip(rows, shift, strict=True)):
            if 0 < s < h:
                u[r, : h - s] = self._plan_u[row, s:]
                x_nom[r, : h + 1 - s] = self._plan_x[row, s:]
                K_warm[r, : h - s] = self._plan_K[row, s:]
                K_warm[r, h - s :] = self._plan_K[row, -1]
        xs, us = self._rollout(x, u, x_nom, K_warm, np.zeros_like(u))
        P_end = self._P[min(step_index + h, self._P.shape[0] - 1)]
        for _ in range(cfg.iterations):
            k, K = self._backward(xs, us, x_ref, u_ref, P_end)
            xs, us = self._rollout(x, us, xs, K, k)
        _, K = self._backward(xs, us, x_ref, u_ref, P_end)
        self._plan_u[rows] = us
        self._plan_x[rows] = xs
        self._plan_K[rows] = K
        self._plan_start[rows] = step_index

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        self._ensure(len(index))
        step_index = round(t / self.config.dt)
        due = (step_index - self._plan_start[index]) >= self.config.replan_every
        if due.any():
            self._replan(x[due], index[due], step_index)
        j = step_index - self._plan_start[index]
        e = wrap_angle_errors(x - self._plan_x[index, j])
        u_act = self._plan_u[index, j] + np.einsum("bi,bi->b", self._plan_K[index, j], e)
        u = np.zeros((len(index), 2))
        u[:, self.joint] = np.clip(u_act, -self.config.torque_limit, self.config.torque_limit)
        return u
