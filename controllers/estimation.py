"""State estimation in front of any controller: what the controller sees is an estimate, not the measurement.

An estimator turns the protocol's measurement (the measured ``x`` at time ``t``) and the controller's own
past commands into a state estimate. It has the batch form of the controllers (`workbench.controllers.base`):
``reset_batch(n)`` rebuilds its run state, ``estimate(z, t, index)`` takes the measurements ``z`` shape
(B, 4) of the rollouts ``index`` and returns the estimates (B, 4), ``record(u, index)`` is told the torques
(B, 2) the controller commanded from them. `EstimatedController` puts an estimator in front of a controller,
batch or scalar (a scalar one runs one copy per rollout through `as_batch`).

Estimators here, each usable alone or composed:

* `LinearKalmanFilter`: the textbook Kalman filter of a linear system (the reference for the others);
* `ModelKalmanFilter`: an extended Kalman filter on the double-pendulum model (RK4 step of the nominal
  parameters, its exact Jacobian), driven by the controller's previous torque;
* `PositionDifferenceVelocity`: velocities from the difference of successive measured positions (encoder
  style), half a step late;
* `DelayPredictor`: an assumed measurement delay of D steps made up for by running an inner estimator on the
  commands of D steps ago and rolling the model forward over the last D commands.

None of them is told anything about the plant the rollout runs on: no true state, noise level, delay or
parameter. Their settings are fixed when they are built.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import cache
from typing import Any, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from workbench.controllers.base import BatchController, BatchControllerBase, is_batch_controller, is_scalar_controller
from workbench.controllers.lqr import actuation_selection
from workbench.models.compiled import BatchFunction
from workbench.models.double_pendulum.parameters import DoublePendulumParameters
from workbench.models.double_pendulum.symbolic import symbolic_dynamics
from workbench.models.errors import ConfigError

__all__ = [
    "DelayPredictor",
    "EstimatedController",
    "Estimator",
    "KalmanConfig",
    "LinearKalmanFilter",
    "ModelKalmanFilter",
    "ModelStep",
    "PositionDifferenceVelocity",
    "as_batch",
]


@runtime_checkable
class Estimator(Protocol):
    """Batch state estimator (see the module docstring)."""

    def reset_batch(self, n: int) -> None:
        """Rebuild the run state of ``n`` rollouts."""

    def estimate(self, z: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        """Estimates (B, 4) from the measurements ``z`` (B, 4) of rollouts ``index`` (B,) at time ``t`` [s]."""
        ...

    def record(self, u: np.ndarray, index: np.ndarray) -> None:
        """The torques ``u`` (B, 2) [Nm] commanded after the last `estimate` of the same rows."""


def _wrap_angles(e: np.ndarray) -> np.ndarray:
    """Angle components of a state difference (..., 4) wrapped into [-pi, pi), in place."""
    e[..., :2] = np.mod(e[..., :2] + np.pi, 2 * np.pi) - np.pi
    return e


# -- the linear reference ------------------------------------------------------------------------------------
class LinearKalmanFilter:
    """Kalman filter of ``x+ = A x + B u + w``, ``z = C x + v`` (``w ~ N(0, W)``, ``v ~ N(0, V)``), per rollout.

    The first measurement of a rollout updates the prior ``x0``, ``P0``; every later one is preceded by the
    prediction with the torque recorded since. Generic sizes: ``x`` (nx,), ``u`` (nu,), ``z`` (nz,).

    Parameters
    ----------
    A, B, C : ndarray, shapes (nx, nx), (nx, nu), (nz, nx)
    W, V : ndarray, shapes (nx, nx), (nz, nz)
        Process and measurement noise covariances.
    x0 : ndarray, shape (nx,)
    P0 : ndarray, shape (nx, nx)
    """

    def __init__(self, A: Any, B: Any, C: Any, W: Any, V: Any, x0: Any, P0: Any) -> None:
        self.A, self.B, self.C = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C))
        self.W, self.V, self.P0 = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (W, V, P0))
        self.x0 = np.asarray(x0, dtype=float).ravel()
        nx, nu, nz = self.A.shape[0], self.B.shape[1], self.C.shape[0]
        expected = {"A": (nx, nx), "B": (nx, nu), "C": (nz, nx), "W": (nx, nx), "V": (nz, nz), "P0": (nx, nx)}
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise ConfigError(f"{name} must have shape {shape}, got {getattr(self, name).shape}")
        if self.x0.shape != (nx,):
            raise ConfigError(f"x0 must have shape ({nx},), got {self.x0.shape}")
        self.reset_batch(1)

    def reset_batch(self, n: int) -> None:
        nx = self.A.shape[0]
        self.x = np.tile(self.x0, (n, 1))
        self.P = np.tile(self.P0, (n, 1, 1))
        self._u = np.zeros((n, self.B.shape[1]))
        self._started = np.zeros(n, dtype=bool)
        self._eye = np.eye(nx)

    def estimate(self, z: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        x, P = self.x[index], self.P[index]
        go = self._started[index]
        A = self.A
        x_pred = np.einsum("ij,bj->bi", A, x) + np.einsum("ij,bj->bi", self.B, self._u[index])
        P_pred = np.einsum("ij,bjk,lk->bil", A, P, A) + self.W
        x = np.where(go[:, None], x_pred, x)
        P = np.where(go[:, None, None], P_pred, P)
        x, P = _update(x, P, np.asarray(z, dtype=float), self.C, self.V, self._eye)
        self.x[index], self.P[index] = x, P
        self._started[index] = True
        return x.copy()

    def record(self, u: np.ndarray, index: np.ndarray) -> None:
        self._u[index] = u


def _update(x: np.ndarray, P: np.ndarray, z: np.ndarray, C: np.ndarray, V: np.ndarray, eye: np.ndarray,
            wrap: bool = False) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Measurement update of every row: gain ``K = P C^T (C P C^T + V)^-1``, Joseph-form covariance."""
    innovation = z - np.einsum("ij,bj->bi", C, x)
    if wrap:
        _wrap_angles(innovation)
    PCt = np.einsum("bij,kj->bik", P, C)
    S = np.einsum("ij,bjk->bik", C, PCt) + V
    # K^T = S^-1 (P C^T)^T: one small solve per row (batched LAPACK, the same numbers whatever the batch)
    K = np.linalg.solve(S, PCt.transpose(0, 2, 1)).transpose(0, 2, 1)
    x = x + np.einsum("bij,bj->bi", K, innovation)
    IKC = eye - np.einsum("bij,jk->bik", K, C)
    P = np.einsum("bij,bjk,blk->bil", IKC, P, IKC) + np.einsum("bij,jk,blk->bil", K, V, K)
    return x, 0.5 * (P + P.transpose(0, 2, 1))


# -- the double pendulum model ---------------------------------------------------------------------------------
@cache
def _model_step(wrt: str) -> ca.Function:
    """``(x, u, p, dt) -> (x_next, J)``: one RK4 step of the model and its Jacobian in ``wrt`` (``"x"``: 4 x 4,
    ``"u"``: 4 x 2; column-major)."""
    dyn = symbolic_dynamics()
    x, u, p, dt = ca.SX.sym("x", 4), ca.SX.sym("u", 2), ca.SX.sym("p", 15), ca.SX.sym("dt")
    xn = dyn.rk4_expr(x, u, p, dt)
    return ca.Function(f"model_step_d{wrt}", [x, u, p, dt], [xn, ca.jacobian(xn, x if wrt == "x" else u)],
                       ["x", "u", "p", "dt"], ["xn", "J"])  # fmt: skip


class ModelStep:
    """The model's RK4 step and its Jacobian for up to ``rows`` rows at once (compiled; grown to the largest
    batch seen).

    Parameters
    ----------
    params : DoublePendulumParameters
        The model (its torque limits say which joints are actuated).
    dt : float
        Step [s].
    wrt : {"x", "u"}
        The Jacobian returned: ``d x_next / d x`` (B, 4, 4), or ``d x_next / d u`` (B, 4, 2), zero on a
        passive joint's column.
    """

    def __init__(self, params: DoublePendulumParameters, dt: float, *, wrt: str = "x") -> None:
        if wrt not in ("x", "u"):
            raise ConfigError(f"wrt must be 'x' or 'u', got {wrt!r}")
        self.params, self.dt, self.wrt = params, dt, wrt
        self.selection = actuation_selection(params.torque_limit)
        self._fn: BatchFunction | None = None

    def __call__(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Next states (B, 4) and the Jacobians (B, 4, 4 or 2) for states (B, 4) and torques (B, 2) [Nm]."""
        rows = x.shape[0]
        if self._fn is None or self._fn.n < rows:
            self._fn = BatchFunction(_model_step(self.wrt), max(rows, 1))
            self._fn.set_static("p", np.tile(self.params.vector(), (self._fn.n, 1)))
            self._fn.set_static("dt", np.full(self._fn.n, self.dt))
        fn = self._fn
        fn.inputs["x"][:rows] = x
        fn.inputs["u"][:rows] = u * self.selection
        fn.evaluate(rows)
        width = 4 if self.wrt == "x" else 2
        jac = fn.outputs["J"][:rows].reshape(rows, width, 4).transpose(0, 2, 1)  # CasADi stores column-major
        if self.wrt == "u":
            jac = jac * self.selection  # the command reaches the plant through the selection
        return fn.outputs["xn"][:rows].copy(), jac.copy()

    def __deepcopy__(self, memo: dict[int, Any]) -> ModelStep:
        return ModelStep(self.params, self.dt, wrt=self.wrt)  # compiled buffers are rebuilt, not copied


@dataclass(frozen=True, kw_only=True)
class KalmanConfig:
    """Noise intensities assumed by `ModelKalmanFilter` (fixed settings, not the test's values).

    Attributes
    ----------
    position_noise, velocity_noise : float
        Standard deviation of the measurement noise assumed on the angles [rad] and velocities [rad/s], > 0.
    position_process, velocity_process : float
        Standard deviation of the model error per step on the angles [rad] and velocities [rad/s], > 0
        (parameter errors, friction, torque pulses the model does not know of).
    restart_innovation : float
        An angle innovation larger than this [rad] (no 2 ms step of the arms moves so far from the
        prediction) restarts the filter at the measurement instead of updating it, > 0.
    """

    position_noise: float = 1e-4
    velocity_noise: float = 0.2
    position_process: float = 1e-4
    velocity_process: float = 0.05
    restart_innovation: float = 0.5

    def __post_init__(self) -> None:
        for name in ("position_noise", "velocity_noise", "position_process", "velocity_process", "restart_innovation"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")

    def process_covariance(self) -> np.ndarray:
        """W, shape (4, 4)."""
        return np.diag([self.position_process**2] * 2 + [self.velocity_process**2] * 2)

    def measurement_covariance(self) -> np.ndarray:
        """V, shape (4, 4)."""
        return np.diag([self.position_noise**2] * 2 + [self.velocity_noise**2] * 2)


class ModelKalmanFilter:
    """Extended Kalman filter on the double-pendulum model, all four components measured.

    Prediction: the RK4 step of ``params`` (2 ms by default) with the controller's last recorded torque (the
    actuation selection of ``params.torque_limit`` applied) and its exact Jacobian; update with the
    measurement, angle innovations wrapped into [-pi, pi). The first measurement of a rollout is taken as
    it is (covariance: the measurement's).

    Parameters
    ----------
    params : DoublePendulumParameters
        The controller's nominal model.
    config : KalmanConfig, optional
    dt : float
        Time between two measurements [s].
    """

    def __init__(self, params: DoublePendulumParameters, config: KalmanConfig | None = None, *, dt: float = 0.002):
        self.params, self.dt = params, dt
        self.config = config if config is not None else KalmanConfig()
        self._W = self.config.process_covariance()
        self._V = self.config.measurement_covariance()
        self._step = ModelStep(params, dt)
        self.reset_batch(1)

    def reset_batch(self, n: int) -> None:
        self.x = np.zeros((n, 4))
        self.P = np.tile(self._V, (n, 1, 1))
        self._u = np.zeros((n, 2))
        self._started = np.zeros(n, dtype=bool)

    def estimate(self, z: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=float)
        go = self._started[index]
        if not go.any():
            x, P = z.copy(), np.tile(self._V, (len(index), 1, 1))
        else:
            x, F = self._step(self.x[index], self._u[index])
            jump = _wrap_angles(z - x)[:, :2]
            # restart where the measurement cannot follow from the estimate (first call, a jump, a non-finite
            # prediction): an update across such an innovation would invent velocities of hundreds of rad/s
            restart = ~go | ~np.isfinite(x).all(axis=1) | (np.abs(jump) > self.config.restart_innovation).any(axis=1)
            P = np.einsum("bij,bjk,blk->bil", F, self.P[index], F) + self._W
            x, P = _update(x, P, z, np.eye(4), self._V, np.eye(4), wrap=True)
            if restart.any():
                x[restart] = z[restart]
                P[restart] = self._V
        self.x[index], self.P[index] = x, P
        self._started[index] = True
        return x.copy()

    def record(self, u: np.ndarray, index: np.ndarray) -> None:
        self._u[index] = u


class PositionDifferenceVelocity:
    """Measured angles with velocities from their differences: ``dq_k = (q_k - q_(k-1)) / dt``.

    That is the mean velocity over the last step, the velocity of half a step before (exact for a constant
    acceleration). The first measurement of a rollout keeps its measured velocities.

    Parameters
    ----------
    dt : float
        Time between two measurements [s].
    """

    def __init__(self, *, dt: float = 0.002) -> None:
        if not dt > 0:
            raise ConfigError(f"dt must be > 0, got {dt!r}")
        self.dt = dt
        self.reset_batch(1)

    def reset_batch(self, n: int) -> None:
        self._q = np.zeros((n, 2))
        self._started = np.zeros(n, dtype=bool)

    def estimate(self, z: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        x = np.array(z, dtype=float)
        go = self._started[index]
        step = x[:, :2] - self._q[index]
        _wrap_angles(step)  # the shortest way round, should the angles come wrapped
        x[:, 2:] = np.where(go[:, None], step / self.dt, x[:, 2:])
        self._q[index] = x[:, :2]
        self._started[index] = True
        return x

    def record(self, u: np.ndarray, index: np.ndarray) -> None:
        """Velocities from positions need no torque."""


class DelayPredictor:
    """Make up for an assumed measurement delay of ``steps`` steps.

    The inner estimator estimates the state ``steps`` steps back (it is told the commands of that time);
    the model then rolls its estimate forward over the ``steps`` commands sent since. ``steps = 0`` passes
    the inner estimate on. The delay is a fixed setting: the predictor does not know the plant's.

    Parameters
    ----------
    inner : Estimator
    params : DoublePendulumParameters
        The model rolled forward (the controller's nominal one).
    steps : int
        Assumed delay [steps of ``dt``], >= 0.
    dt : float
    """

    def __init__(self, inner: Estimator, params: DoublePendulumParameters, steps: int, *, dt: float = 0.002):
        if int(steps) != steps or steps < 0:
            raise ConfigError(f"steps must be an integer >= 0, got {steps!r}")
        self.inner, self.steps = inner, int(steps)
        self._step = ModelStep(params, dt)
        self.reset_batch(1)

    def reset_batch(self, n: int) -> None:
        self.inner.reset_batch(n)
        self._commands = np.zeros((n, self.steps, 2))  # oldest first; zeros: the plant rests before t0

    def estimate(self, z: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        estimate = self.inner.estimate(z, t, index)
        commands = self._commands[index]
        x = estimate
        for k in range(self.steps):
            x = self._step(x, commands[:, k])[0]
        lost = ~np.isfinite(x).all(axis=1)
        if lost.any():  # the model ran away from a state no arm reaches: keep the inner estimate there
            x[lost] = estimate[lost]
        return x

    def record(self, u: np.ndarray, index: np.ndarray) -> None:
        if self.steps == 0:
            self.inner.record(u, index)
            return
        commands = self._commands[index]
        self.inner.record(commands[:, 0], index)  # the command of `steps` steps ago, for the delayed estimate
        self._commands[index] = np.concatenate([commands[:, 1:], np.asarray(u, dtype=float)[:, None]], axis=1)


# -- in front of a controller ----------------------------------------------------------------------------------
class _ScalarRows(BatchControllerBase):
    """A scalar controller as a batch one: one deep copy per rollout, called row by row."""

    def __init__(self, controller: Any) -> None:
        self.controller = controller
        self._copies: list[Any] = []

    def reset_batch(self, n: int) -> None:
        self._copies = [copy.deepcopy(self.controller) for _ in range(n)]
        for c in self._copies:
            c.reset()

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        return np.array([np.asarray(self._copies[i].get_control_output(x[row].copy(), t), dtype=float)
                         for row, i in enumerate(index)]).reshape(len(index), 2)  # fmt: skip


def as_batch(controller: Any) -> BatchController:
    """``controller`` if it has the batch protocol, else a batch adapter running one copy per rollout."""
    if is_batch_controller(controller):
        return controller  # type: ignore[no-any-return]
    if not is_scalar_controller(controller):
        raise ConfigError(f"{type(controller).__name__} is not a controller: it needs reset() and "
                          "get_control_output(x, t), or the batch protocol")  # fmt: skip
    return _ScalarRows(controller)


class EstimatedController(BatchControllerBase):
    """``controller`` fed the estimates of ``estimator`` instead of the measurements.

    Per call: the estimator's estimate of the measured states, the controller's torques for it, and the
    torques recorded with the estimator (the controller's own previous command is all the estimator knows
    of the input). Batch and scalar protocols (`BatchControllerBase`); a scalar ``controller`` runs one copy
    per rollout.

    Parameters
    ----------
    controller : batch or scalar controller
    estimator : Estimator
    """

    def __init__(self, controller: Any, estimator: Estimator) -> None:
        self.controller = as_batch(controller)
        self.estimator = estimator

    def reset_batch(self, n: int) -> None:
        self.estimator.reset_batch(n)
        self.controller.reset_batch(n)

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        estimate = self.estimator.estimate(x, t, index)
        u = np.array(self.controller.get_control_output_batch(estimate, t, index), dtype=float)
        self.estimator.record(u, index)
        return u
