"""The common batched simulator (spec section 2).

`simulate` steps B rollouts at once. Each rollout (a `Scenario`) has its own plant parameters, plant torque
limit, actuation matrix and disturbances; the plant side of a step is one compiled call for the whole batch
(`workbench.plant`). The widths of states and controls are those of the scenarios' `workbench.models.systems.PlantModel`
(found from the type of their parameters; one model per batch): ``nx`` state components ``[q, dq]`` and
``nu`` controls, 4 and 2 for the acrobot and the pendubot. Per step, in the order of spec 2.3:

1. measurement: the true state, or with a delay the recorded true state ``int(delay/dt)`` steps back (the
   initial state while the record is shorter), positions and velocities (``posvel``) or velocities only
   (``vel``); then measurement noise;
2. controller, called with the measured state and the accumulated float time at the start of the step;
3. responsiveness against the last *applied* torque, torque noise, clip to the plant limit, then the
   perturbation sample ``int(t/dt)`` of the accumulated time (the official one-sample lag, spec 2.3);
4. RK4 (or Euler) step with the torque held, then process noise.

Randomness: rollout ``i`` draws its noise from generators seeded with ``SeedSequence(seed, spawn_key=(i, k))``,
so the same seed gives bit-identical results whatever the batch composition around it.

Structure (Crocoddyl's model/data split): the scenarios and the config are the frozen design; `_set_up` builds,
once per call, the run's `_SimData` (the compiled plant step with its buffers, the record arrays, the noise
draws, the delays and perturbation samples, the failure state), and `_run` steps it: `_measure` (step 1),
`_command` (step 2 and the checks of its output, `_check`), `_advance` (steps 3-4, in the compiled call).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from workbench.controllers.base import is_batch_controller, is_scalar_controller
from workbench.errors import ConfigError
from workbench.models.systems import PlantModel, plant_model_of
from workbench.perturbations import PerturbationProfile
from workbench.plant import BatchPlantStep
from workbench.trajectory import Rollouts

if TYPE_CHECKING:
    from workbench.models.cartpole import CartPoleParameters
    from workbench.models.double_pendulum.parameters import DoublePendulumParameters

__all__ = ["Disturbances", "Scenario", "SimulationConfig", "simulate", "time_grid"]

Actuation = Literal["full", "selection"]
Backend = Literal["auto", "c", "casadi"]


def _floats(value: Sequence[float], name: str, *, nonneg: bool = True) -> tuple[float, ...]:
    """``value`` as a non-empty tuple of finite floats (>= 0 with ``nonneg``); its width is checked by `simulate`."""
    vals = tuple(float(v) for v in value)
    if not vals or not all(math.isfinite(v) and (v >= 0 or not nonneg) for v in vals):
        raise ConfigError(f"{name} must be one or more finite numbers{' >= 0' if nonneg else ''}, got {value!r}")
    return vals


@dataclass(frozen=True, kw_only=True)
class Disturbances:
    """Disturbances of one rollout (all off by default).

    The widths are the plant's (the defaults are the double pendulum's); a noise that is off (all zeros) is
    accepted whatever its width, one that is on must have the width of the simulated plant (`simulate`).

    Attributes
    ----------
    measurement_noise : tuple of nx float
        Standard deviation of Gaussian noise on the measured state, e.g. ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s,
        rad/s].
    torque_noise : tuple of nu float
        Standard deviation of Gaussian noise on the commanded controls [Nm or N].
    process_noise : tuple of nx float
        Standard deviation of Gaussian noise added to the true state after each step.
    responsiveness : float
        ``k`` of ``u <- u_last + k (u - u_last)`` (1: ideal; < 1 lag; > 1 overshoot).
    delay : float
        Measurement delay [s], ``int(delay/dt)`` steps.
    delay_mode : {"posvel", "vel"}
        Delay positions and velocities, or velocities only.
    perturbation : PerturbationProfile or None
        Torque pulses added after the clip.
    """

    measurement_noise: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    torque_noise: tuple[float, ...] = (0.0, 0.0)
    process_noise: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    responsiveness: float = 1.0
    delay: float = 0.0
    delay_mode: Literal["posvel", "vel"] = "posvel"
    perturbation: PerturbationProfile | None = None

    def __post_init__(self) -> None:
        for name in ("measurement_noise", "torque_noise", "process_noise"):
            object.__setattr__(self, name, _floats(getattr(self, name), name))
        if not math.isfinite(self.responsiveness):
            raise ConfigError(f"responsiveness must be finite, got {self.responsiveness!r}")
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ConfigError(f"delay must be a finite number of seconds >= 0, got {self.delay!r}")
        if self.delay_mode not in ("posvel", "vel"):
            raise ConfigError(f"delay_mode must be 'posvel' or 'vel', got {self.delay_mode!r}")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """What one rollout simulates: the plant and its disturbances.

    Attributes
    ----------
    plant : DoublePendulumParameters or CartPoleParameters
        Plant parameters of one of `workbench.models.systems.PLANT_MODELS` (its type selects the model); their control
        bound (``torque_limit`` [Nm], ``force_limit`` [N]) is the plant's clip.
    actuation : {"full", "selection"}
        ``"full"``: B = identity (the performance leaderboard's plant; the passive torque is clipped to 0).
        ``"selection"``: the model's rule (`PlantModel.selection`). The double pendulum's: B = diag(0, 1) when
        ``torque_limit[0] == 0``, else diag(1, 0) when ``torque_limit[1] == 0``, else identity (the robustness
        plant: perturbations on the passive joint have no effect, spec 1.4); the cart-pole's: identity.
    disturbances : Disturbances
    label : str
        Free text carried into the rollout's metadata.
    """

    plant: DoublePendulumParameters | CartPoleParameters
    actuation: Actuation = "full"
    disturbances: Disturbances = field(default_factory=Disturbances)
    label: str = ""

    def __post_init__(self) -> None:
        if self.actuation not in ("full", "selection"):
            raise ConfigError(f"actuation must be 'full' or 'selection', got {self.actuation!r}")
        plant_model_of(self.plant)  # a ConfigError for parameters of no known model

    @property
    def model(self) -> PlantModel:
        """The plant's equations and widths (from the type of `plant`)."""
        return plant_model_of(self.plant)

    def control_limit(self) -> tuple[float, ...]:
        """The plant's control bound, shape (nu,) [Nm or N]."""
        return self.model.control_limit(self.plant)

    def selection(self) -> tuple[float, ...]:
        """Diagonal of the actuation matrix B, shape (nu,)."""
        if self.actuation == "full":
            return tuple(1.0 for _ in range(self.model.nu))
        return self.model.selection(self.plant)


@dataclass(frozen=True, kw_only=True)
class SimulationConfig:
    """Time grid, initial state and integrator shared by a batch.

    Attributes
    ----------
    dt : float
        Step [s].
    t_final : float
        The loop runs ``while t < t_final`` with the accumulated float time (spec 2.2).
    t0 : float
    x0 : tuple of nx float
        Initial state, the simulated plant's width (default: the double pendulum hanging, [rad, rad, rad/s,
        rad/s]; the cart-pole's ``[s, theta, ds, dtheta]`` has the same width and the same hanging zero).
    integrator : {"rk4", "euler"}
    """

    dt: float = 0.002
    t_final: float = 10.0
    t0: float = 0.0
    x0: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    integrator: Literal["rk4", "euler"] = "rk4"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"dt must be > 0, got {self.dt!r}")
        if not (math.isfinite(self.t_final) and self.t_final > self.t0):
            raise ConfigError(f"t_final must be > t0, got t0={self.t0!r}, t_final={self.t_final!r}")
        object.__setattr__(self, "x0", _floats(self.x0, "x0", nonneg=False))
        if self.integrator not in ("rk4", "euler"):
            raise ConfigError(f"integrator must be 'rk4' or 'euler', got {self.integrator!r}")


def time_grid(config: SimulationConfig) -> tuple[np.ndarray, float]:
    """Start times of the steps (accumulated floats, as the reference loop) and the final time."""
    times = []
    t = config.t0
    while t < config.t_final:
        times.append(t)
        t += config.dt
    return np.array(times), t


class _ScalarAdapter:
    """Runs one deep copy of a scalar controller per rollout and catches errors row by row.

    Each copy returns a control of shape ``(nu,)``; the adapter stacks them to ``(len(index), nu)``.
    """

    def __init__(self, controller: Any, n: int, nu: int = 2) -> None:
        self._copies = [copy.deepcopy(controller) for _ in range(n)]
        for c in self._copies:
            c.reset()
        self.nu = nu
        self.errors: dict[int, str] = {}

    def __call__(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        out = np.empty((len(index), self.nu))
        for row, i in enumerate(index):
            try:
                u = np.asarray(self._copies[i].get_control_output(x[row].copy(), t), dtype=float)
            except Exception as exc:  # noqa: BLE001 - a controller's failure is recorded, not propagated
                self.errors[int(i)] = f"controller raised {type(exc).__name__}: {exc} at t={t:.4f} s"
                u = np.full(self.nu, np.nan)
            if u.shape != (self.nu,):
                msg = f"controller returned shape {u.shape}, expected ({self.nu},) at t={t:.4f} s"
                self.errors.setdefault(int(i), msg)
                u = np.full(self.nu, np.nan)
            out[row] = u
        return out


def _batch_model(scenarios: Sequence[Scenario]) -> PlantModel:
    """The one plant model of a batch of scenarios (a ConfigError for a mixed batch)."""
    models = {s.model.name: s.model for s in scenarios}
    if len(models) != 1:
        raise ConfigError(f"a batch simulates one plant model, got scenarios of {', '.join(sorted(models))}")
    return next(iter(models.values()))


def _check_widths(model: PlantModel, config: SimulationConfig, dist: Sequence[Disturbances]) -> None:
    """Initial state and disturbances that are on must have the model's widths (a ConfigError otherwise)."""
    if len(config.x0) != model.nx:
        raise ConfigError(f"x0 must have {model.nx} entries {list(model.state_names)}, got {config.x0!r}")
    widths = {"measurement_noise": model.nx, "torque_noise": model.nu, "process_noise": model.nx}
    for d in dist:
        for attr, width in widths.items():
            value = getattr(d, attr)
            if any(value) and len(value) != width:
                raise ConfigError(f"{attr} must have {width} entries for the {model.name}, got {value!r}")
        pulses = d.perturbation
        if pulses is not None and np.shape(pulses.amplitude)[0] != model.nu:
            raise ConfigError(
                f"the perturbation profile has {np.shape(pulses.amplitude)[0]} channels, the {model.name} {model.nu}"
            )


def _normal_draws(seed: int, i: int, stream: int, shape: tuple[int, int]) -> np.ndarray:
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, stream)))
    return rng.standard_normal(shape)


@dataclass(frozen=True, eq=False, slots=True)
class _Noise:
    """One kind of noise of a batch, drawn up front.

    Attributes
    ----------
    rows : ndarray of int, shape (k,)
        The rollouts with this noise on.
    draws : ndarray, shape (N, k, width), or None
        Step-major samples already scaled by each rollout's standard deviation (None when ``k == 0``).
    """

    rows: np.ndarray
    draws: np.ndarray | None


def _noise(
    dist: Sequence[Disturbances], attr: str, stream: int, width: int, seed: int, keys: Sequence[int], n_steps: int
) -> _Noise:
    """The noise ``attr`` of every rollout that has it on, from stream ``stream`` of its own generator."""
    rows = np.array([i for i, d in enumerate(dist) if any(getattr(d, attr))], dtype=int)
    if rows.size == 0:
        return _Noise(rows, None)
    block = np.stack([_normal_draws(seed, keys[i], stream, (n_steps, width)) * getattr(dist[i], attr) for i in rows])
    return _Noise(rows, np.ascontiguousarray(block.transpose(1, 0, 2)))


def _perturbations(
    dist: Sequence[Disturbances], config: SimulationConfig, times: np.ndarray, nu: int
) -> tuple[np.ndarray | None, list[int]]:
    """The batch's perturbation samples, shape (M, B, nu) [Nm or N] on the reference's pulse grid (None when
    no rollout has a profile), and the sample ``int(t/dt)`` of each step's accumulated time (spec 2.3)."""
    rows = [i for i, d in enumerate(dist) if d.perturbation is not None]
    if not rows:
        return None, []
    grid = np.arange(0.0, config.t_final, config.dt)  # the reference's pulse grid
    table = np.zeros((grid.size, len(dist), nu))
    for i in rows:
        table[:, i, :] = dist[i].perturbation.signal(grid).T  # type: ignore[union-attr]
    return table, [int(t / config.dt) for t in times]


def _initial_states(config: SimulationConfig, x0: ArrayLike | None, n: int, nx: int) -> np.ndarray:
    """The start of every rollout, shape (B, nx) or (nx,) (``config.x0``, broadcast over the batch)."""
    if x0 is None:
        return np.asarray(config.x0, dtype=float)
    starts = np.asarray(x0, dtype=float)
    if starts.shape != (n, nx) or not np.all(np.isfinite(starts)):
        what = f"shape {starts.shape}" if starts.shape != (n, nx) else "non-finite values"
        raise ConfigError(f"x0 must be a finite array of shape ({n}, {nx}) (one state per scenario), got {what}")
    return starts


def _plant(scen: Sequence[Scenario], model: PlantModel, config: SimulationConfig, backend: Backend) -> BatchPlantStep:
    """The compiled plant step of the batch with its per-rollout constants set."""
    plant = BatchPlantStep(len(scen), config.integrator, backend, model=model)
    plant.set_static("p", np.stack([s.plant.vector() for s in scen]))
    plant.set_static("torque_limit", [s.control_limit() for s in scen])
    plant.set_static("selection", [s.selection() for s in scen])
    plant.set_static("k_resp", [s.disturbances.responsiveness for s in scen])
    plant.set_static("dt", np.full(len(scen), config.dt))
    return plant


@dataclass(eq=False, slots=True)
class _SimData:
    """The run state of one `simulate` call, built once by `_set_up` (Crocoddyl's data beside its model).

    The design (scenarios, config, model) stays frozen; everything a step reads or writes is here.

    Attributes
    ----------
    n, nu, nq : int
        Rollouts B, controls and positions of the model.
    times : ndarray, shape (N,)
        Start time of each step [s] (accumulated floats); ``t_end`` the time after the last.
    plant : BatchPlantStep
        The compiled step; ``x``, ``u_cmd``, ``u_noise``, ``perturbation`` (its inputs, shapes (B, nx) and
        (B, nu)) and ``u_applied`` (its output) are views of its buffers.
    X : ndarray, shape (N + 1, B, nx)
        True states, time-major (each step writes one contiguous block).
    U : ndarray, shape (N, B, nu)
        Applied controls [Nm or N].
    measurement, torque, process : _Noise
    posvel_rows, vel_rows : ndarray of int
        The delayed rollouts by mode; ``posvel_delay``/``vel_delay`` their delays ``int(delay/dt)`` [steps].
    pert : ndarray, shape (M, B, nu), or None
        Perturbation samples (`_perturbations`), ``pert_index`` the sample of each step.
    failures : list of (str or None), length B
    active : ndarray of bool, shape (B,)
        Rollouts still running; ``index`` their positions (what the controller is called with).
    """

    n: int
    nu: int
    nq: int
    times: np.ndarray
    t_end: float
    plant: BatchPlantStep
    x: np.ndarray
    u_cmd: np.ndarray
    u_noise: np.ndarray
    perturbation: np.ndarray
    u_applied: np.ndarray
    X: np.ndarray
    U: np.ndarray
    measurement: _Noise
    torque: _Noise
    process: _Noise
    posvel_rows: np.ndarray
    posvel_delay: np.ndarray
    vel_rows: np.ndarray
    vel_delay: np.ndarray
    pert: np.ndarray | None
    pert_index: list[int]
    failures: list[str | None]
    active: np.ndarray
    index: np.ndarray


def _set_up(
    scen: Sequence[Scenario],
    model: PlantModel,
    config: SimulationConfig,
    *,
    seed: int,
    keys: Sequence[int],
    backend: Backend,
    x0: ArrayLike | None,
) -> _SimData:
    """Build the plant step, the buffers and the noise draws of a batch (everything the step loop uses)."""
    n, nx, nu = len(scen), model.nx, model.nu
    times, t_end = time_grid(config)
    n_steps = len(times)
    dist = [s.disturbances for s in scen]
    plant = _plant(scen, model, config, backend)
    X = np.empty((n_steps + 1, n, nx))
    X[0] = _initial_states(config, x0, n, nx)
    delay_steps = np.array([int(d.delay / config.dt) for d in dist])
    posvel_rows = np.flatnonzero((delay_steps > 0) & np.array([d.delay_mode == "posvel" for d in dist]))
    vel_rows = np.flatnonzero((delay_steps > 0) & np.array([d.delay_mode == "vel" for d in dist]))
    pert, pert_index = _perturbations(dist, config, times, nu)
    inp = plant.inputs
    inp["x"][:] = X[0]
    return _SimData(
        n=n,
        nu=nu,
        nq=model.n_positions,
        times=times,
        t_end=t_end,
        plant=plant,
        x=inp["x"],
        u_cmd=inp["u_cmd"],
        u_noise=inp["u_noise"],
        perturbation=inp["perturbation"],
        u_applied=plant.outputs["u_applied"],
        X=X,
        U=np.empty((n_steps, n, nu)),
        measurement=_noise(dist, "measurement_noise", 0, nx, seed, keys, n_steps),
        torque=_noise(dist, "torque_noise", 1, nu, seed, keys, n_steps),
        process=_noise(dist, "process_noise", 2, nx, seed, keys, n_steps),
        posvel_rows=posvel_rows,
        posvel_delay=delay_steps[posvel_rows],
        vel_rows=vel_rows,
        vel_delay=delay_steps[vel_rows],
        pert=pert,
        pert_index=pert_index,
        failures=[None] * n,
        active=np.ones(n, dtype=bool),
        index=np.arange(n),
    )


@dataclass(frozen=True, eq=False, slots=True)
class _Policy:
    """The controller as the step loop calls it: ``call(x (k, nx), t, index (k,)) -> (k, nu)``; ``adapter``
    is the scalar controller's `_ScalarAdapter` (its row errors are collected by `_check`), else None."""

    call: Callable[[np.ndarray, float, np.ndarray], Any]
    adapter: _ScalarAdapter | None


def _policy(controller: Any, n: int, nu: int) -> _Policy:
    """Reset ``controller`` for ``n`` rollouts; a scalar controller is wrapped (one deep copy per rollout)."""
    if is_batch_controller(controller):
        controller.reset_batch(n)
        return _Policy(controller.get_control_output_batch, None)
    if not is_scalar_controller(controller):
        raise ConfigError(
            f"{type(controller).__name__} is not a controller: it needs reset() and get_control_output(x, t), "
            "or reset_batch(n) and get_control_output_batch(x, t, index)"
        )
    adapter = _ScalarAdapter(controller, n, nu)
    return _Policy(adapter, adapter)


def _measure(data: _SimData, s: int) -> np.ndarray:
    """What the controller sees at step ``s``, shape (B, nx): the (delayed) true state plus measurement noise."""
    xm = data.x.copy()
    if data.posvel_rows.size:
        rows = data.posvel_rows
        xm[rows] = data.X[np.maximum(s - data.posvel_delay, 0), rows]
    if data.vel_rows.size:
        rows, nq = data.vel_rows, data.nq
        xm[rows, nq:] = data.X[np.maximum(s - data.vel_delay, 0), rows, nq:]
    noise = data.measurement
    if noise.draws is not None:
        xm[noise.rows] += noise.draws[s]
    return xm


def _failure_reason(u: Any, size: int, nu: int, t: float, exc: Exception | None) -> tuple[Any, str | None]:
    """Why a whole controller call failed (None if it did not), and its output as a float array if it is one."""
    if exc is not None:
        return u, f"controller raised {type(exc).__name__}: {exc} at t={t:.4f} s"
    try:
        u = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        return u, f"controller returned a {type(u).__name__}, not an array of numbers, at t={t:.4f} s"
    if u.shape != (size, nu):
        return u, f"controller returned shape {u.shape}, expected ({size}, {nu}) at t={t:.4f} s"
    return u, None


def _check(data: _SimData, policy: _Policy, u: Any, called: np.ndarray, t: float, exc: Exception | None) -> np.ndarray:
    """Slow path: find the failing rows, record why, stop them; return the controls with failed rows zeroed."""
    nu = data.nu
    u, reason = _failure_reason(u, called.size, nu, t, exc)
    if reason is not None:  # the whole call failed: every row of it
        bad = np.ones(called.size, dtype=bool)
        u = np.zeros((called.size, nu))
    else:
        bad = ~np.isfinite(u).all(axis=1)
    failures = data.failures
    if policy.adapter is not None:  # a scalar controller's own exceptions, row by row
        for i, msg in policy.adapter.errors.items():
            failures[i] = failures[i] or msg
        policy.adapter.errors.clear()
    for row in np.flatnonzero(bad):
        i = int(called[row])
        failures[i] = (
            failures[i] or reason or f"controller returned a non-finite torque {u[row].tolist()} at t={t:.4f} s"
        )
    data.active[called[bad]] = False
    data.index = np.flatnonzero(data.active)
    return np.where(bad[:, None], 0.0, u)


def _command(data: _SimData, policy: _Policy, xm: np.ndarray, t: float) -> None:
    """Call the controller on the running rollouts' measurements ``xm`` (B, nx) and write the commanded
    controls; a failing call or row is recorded and stopped (`_check`)."""
    called = data.index
    all_active = called.size == data.n
    nu = data.nu
    try:
        u = policy.call(xm if all_active else xm[called], t, called)
        if type(u) is not np.ndarray or u.shape != (called.size, nu) or not math.isfinite(u.sum()):
            u = _check(data, policy, u, called, t, None)
    except Exception as exc:  # noqa: BLE001 - recorded as the rollouts' failure reason
        u = _check(data, policy, None, called, t, exc)
    if all_active:
        data.u_cmd[:] = u
    else:
        data.u_cmd[called] = u  # rows failed earlier keep the zero torque they got when they failed


def _advance(data: _SimData, s: int) -> None:
    """Torque noise and perturbation in, one plant step (responsiveness, clip, integrator), process noise,
    NaN for the stopped rollouts; record state ``s + 1`` and the applied controls of step ``s``."""
    noise = data.torque
    if noise.draws is not None:
        data.u_noise[noise.rows] = noise.draws[s]
    pert = data.pert
    if pert is not None:
        k = data.pert_index[s]
        data.perturbation[:] = pert[k] if k < pert.shape[0] else 0.0
    data.plant.step_in_place()  # also copies x_next into x and u_applied into u_last
    noise = data.process
    if noise.draws is not None:
        data.x[noise.rows] += noise.draws[s]
    if data.index.size != data.n:
        stopped = ~data.active
        data.x[stopped] = np.nan
        data.u_applied[stopped] = np.nan
    data.X[s + 1] = data.x
    data.U[s] = data.u_applied


def _run(data: _SimData, policy: _Policy, progress: Callable[[int, int], None] | None) -> None:
    """The step loop (module docstring, steps 1-4), in place on ``data``."""
    times = data.times.tolist()  # Python floats, the values of the array's float64s
    n_steps = len(times)
    report_every = max(1, n_steps // 100)
    for s, t in enumerate(times):
        _command(data, policy, _measure(data, s), t)
        _advance(data, s)
        if progress is not None and (s + 1) % report_every == 0:
            progress(s + 1, n_steps)


def _rollouts(data: _SimData, scen: Sequence[Scenario]) -> Rollouts:
    """The batch's record, rollout-major."""
    return Rollouts(
        t=data.times,
        x=np.ascontiguousarray(data.X[:-1].transpose(1, 0, 2)),
        u=np.ascontiguousarray(data.U.transpose(1, 0, 2)),
        x_final=data.X[-1].copy(),
        t_final=data.t_end,
        failures=tuple(data.failures),
        metadata=tuple({"label": sc.label} for sc in scen),
    )


def _scenario_list(scenarios: Scenario | Sequence[Scenario]) -> list[Scenario]:
    scen = [scenarios] if isinstance(scenarios, Scenario) else list(scenarios)
    if not scen:
        raise ConfigError("simulate needs at least one scenario")
    if not all(isinstance(s, Scenario) for s in scen):
        raise ConfigError("scenarios must be Scenario objects")
    return scen


def simulate(
    controller: Any,
    scenarios: Scenario | Sequence[Scenario],
    *,
    config: SimulationConfig | None = None,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    backend: Backend = "auto",
    seed_keys: Sequence[int] | None = None,
    x0: ArrayLike | None = None,
) -> Rollouts:
    """Simulate ``controller`` on every scenario at once.

    Parameters
    ----------
    controller : object
        A batch controller (``reset_batch``, ``get_control_output_batch``) or a scalar one (``reset``,
        ``get_control_output``), of which one deep copy per rollout is made.
    scenarios : Scenario or sequence of Scenario
        One per rollout (B in all).
    config : SimulationConfig, optional
        Time grid, initial state and integrator (default: dt 0.002 s, 10 s, RK4, hanging state).
    seed : int
        Seed of all noise; rollout ``i`` uses ``SeedSequence(seed, spawn_key=(i, stream))``.
    progress : callable, optional
        Called as ``progress(steps_done, n_steps)`` about 100 times.
    backend : {"auto", "c", "casadi"}
        Evaluation of the plant step (see `BatchPlantStep`).
    seed_keys : sequence of int, optional
        Noise stream number of each rollout instead of its position ``i`` (the robustness grid passes the
        runs' grid positions so that a run's noise does not depend on how the grid is batched).
    x0 : array_like, optional
        Initial state of each rollout, shape (B, nx) (the double pendulum's [rad, rad, rad/s, rad/s]), instead
        of ``config.x0``.

    Returns
    -------
    Rollouts
        ``t`` (N,), ``x`` (B, N, nx) true states, ``u`` (B, N, nu) applied controls (torques [Nm] of the double
        pendulum, the cart-pole's force [N]), ``x_final`` (B, nx) and the
        failure reason of each rollout (None if it ran to the end). A controller that raises, returns a wrong
        shape or a non-finite torque fails its rollout(s); the others go on. A failed rollout's record is NaN
        from the failing step on.
    """
    config = config if config is not None else SimulationConfig()
    scen = _scenario_list(scenarios)
    model = _batch_model(scen)
    n = len(scen)
    keys = list(range(n)) if seed_keys is None else [int(k) for k in seed_keys]
    if len(keys) != n:
        raise ConfigError(f"seed_keys has {len(keys)} entries for {n} scenarios")
    _check_widths(model, config, [s.disturbances for s in scen])
    data = _set_up(scen, model, config, seed=seed, keys=keys, backend=backend, x0=x0)
    _run(data, _policy(controller, n, model.nu), progress)
    return _rollouts(data, scen)
