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
    from workbench.models.parameters import DoublePendulumParameters

__all__ = ["Disturbances", "Scenario", "SimulationConfig", "simulate", "time_grid"]

Actuation = Literal["full", "selection"]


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


def simulate(
    controller: Any,
    scenarios: Scenario | Sequence[Scenario],
    *,
    config: SimulationConfig | None = None,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    backend: Literal["auto", "c", "casadi"] = "auto",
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
    scen = [scenarios] if isinstance(scenarios, Scenario) else list(scenarios)
    if not scen:
        raise ConfigError("simulate needs at least one scenario")
    if not all(isinstance(s, Scenario) for s in scen):
        raise ConfigError("scenarios must be Scenario objects")
    model = _batch_model(scen)
    nx, nu, nq = model.nx, model.nu, model.n_positions
    n = len(scen)
    dt = config.dt
    times, t_end = time_grid(config)
    n_steps = len(times)
    dist = [s.disturbances for s in scen]
    keys = list(range(n)) if seed_keys is None else [int(k) for k in seed_keys]
    if len(keys) != n:
        raise ConfigError(f"seed_keys has {len(keys)} entries for {n} scenarios")
    _check_widths(model, config, dist)

    plant = BatchPlantStep(n, config.integrator, backend, model=model)
    plant.set_static("p", np.stack([s.plant.vector() for s in scen]))
    plant.set_static("torque_limit", [s.control_limit() for s in scen])
    plant.set_static("selection", [s.selection() for s in scen])
    plant.set_static("k_resp", [d.responsiveness for d in dist])
    plant.set_static("dt", np.full(n, dt))
    inp, out = plant.inputs, plant.outputs

    X = np.empty((n_steps + 1, n, nx))  # time-major: each step writes one contiguous block
    U = np.empty((n_steps, n, nu))
    if x0 is None:
        X[0] = config.x0
    else:
        starts = np.asarray(x0, dtype=float)
        if starts.shape != (n, nx) or not np.all(np.isfinite(starts)):
            what = f"shape {starts.shape}" if starts.shape != (n, nx) else "non-finite values"
            raise ConfigError(f"x0 must be a finite array of shape ({n}, {nx}) (one state per scenario), got {what}")
        X[0] = starts

    # noise, drawn up front per rollout from its own generator
    def noise_block(attr: str, stream: int, width: int) -> tuple[np.ndarray, np.ndarray | None]:
        rows = np.array([i for i, d in enumerate(dist) if any(getattr(d, attr))], dtype=int)
        if rows.size == 0:
            return rows, None
        block = np.stack(
            [_normal_draws(seed, keys[i], stream, (n_steps, width)) * getattr(dist[i], attr) for i in rows]
        )
        return rows, np.ascontiguousarray(block.transpose(1, 0, 2))

    meas_rows, meas_noise = noise_block("measurement_noise", 0, nx)
    torque_rows, torque_noise = noise_block("torque_noise", 1, nu)
    proc_rows, proc_noise = noise_block("process_noise", 2, nx)

    delay_steps = np.array([int(d.delay / dt) for d in dist])
    posvel_rows = np.flatnonzero((delay_steps > 0) & np.array([d.delay_mode == "posvel" for d in dist]))
    vel_rows = np.flatnonzero((delay_steps > 0) & np.array([d.delay_mode == "vel" for d in dist]))

    pert_rows = np.array([i for i, d in enumerate(dist) if d.perturbation is not None], dtype=int)
    if pert_rows.size:
        grid = np.arange(0.0, config.t_final, dt)  # the reference's pulse grid
        pert = np.zeros((grid.size, n, nu))
        for i in pert_rows:
            pert[:, i, :] = dist[i].perturbation.signal(grid).T  # type: ignore[union-attr]
        pert_index = [int(t / dt) for t in times]  # accumulated float time, as the reference (spec 2.3)

    if is_batch_controller(controller):
        controller.reset_batch(n)
        adapter = None
        policy = controller.get_control_output_batch
    else:
        if not is_scalar_controller(controller):
            raise ConfigError(
                f"{type(controller).__name__} is not a controller: it needs reset() and get_control_output(x, t), "
                "or reset_batch(n) and get_control_output_batch(x, t, index)"
            )
        adapter = _ScalarAdapter(controller, n, nu)
        policy = adapter

    failures: list[str | None] = [None] * n
    active = np.ones(n, dtype=bool)
    index = np.arange(n)
    report_every = max(1, n_steps // 100)
    x_buf, u_cmd, u_applied = inp["x"], inp["u_cmd"], out["u_applied"]
    x_buf[:] = X[0]
    step = plant.step_in_place  # also copies x_next into x and u_applied into u_last

    def check(u: Any, called: np.ndarray, t: float, exc: Exception | None) -> np.ndarray:
        """Slow path: find the failing rows, record why, return the torques with failed rows zeroed."""
        nonlocal index
        reason = None
        if exc is not None:
            reason = f"controller raised {type(exc).__name__}: {exc} at t={t:.4f} s"
        else:
            try:
                u = np.asarray(u, dtype=float)
            except (TypeError, ValueError):
                reason = f"controller returned a {type(u).__name__}, not an array of numbers, at t={t:.4f} s"
            else:
                if u.shape != (called.size, nu):
                    reason = f"controller returned shape {u.shape}, expected ({called.size}, {nu}) at t={t:.4f} s"
        if reason is not None:  # the whole call failed: every row of it
            bad = np.ones(called.size, dtype=bool)
            u = np.zeros((called.size, nu))
        else:
            bad = ~np.isfinite(u).all(axis=1)
        if adapter is not None:  # a scalar controller's own exceptions, row by row
            for i, msg in adapter.errors.items():
                failures[i] = failures[i] or msg
            adapter.errors.clear()
        for row in np.flatnonzero(bad):
            i = int(called[row])
            failures[i] = (
                failures[i] or reason or f"controller returned a non-finite torque {u[row].tolist()} at t={t:.4f} s"
            )
        active[called[bad]] = False
        index = np.flatnonzero(active)
        return np.where(bad[:, None], 0.0, u)

    for s in range(n_steps):
        t = float(times[s])
        xm = x_buf.copy()
        if posvel_rows.size:
            xm[posvel_rows] = X[np.maximum(s - delay_steps[posvel_rows], 0), posvel_rows]
        if vel_rows.size:
            xm[vel_rows, nq:] = X[np.maximum(s - delay_steps[vel_rows], 0), vel_rows, nq:]
        if meas_noise is not None:
            xm[meas_rows] += meas_noise[s]

        called = index
        all_active = called.size == n
        try:
            u = policy(xm if all_active else xm[called], t, called)
            if type(u) is not np.ndarray or u.shape != (called.size, nu) or not math.isfinite(u.sum()):
                u = check(u, called, t, None)
        except Exception as exc:  # noqa: BLE001 - recorded as the rollouts' failure reason
            u = check(None, called, t, exc)
        if all_active:
            u_cmd[:] = u
        else:
            u_cmd[called] = u  # rows failed earlier keep the zero torque they got when they failed
        if torque_noise is not None:
            inp["u_noise"][torque_rows] = torque_noise[s]
        if pert_rows.size:
            k = pert_index[s]
            inp["perturbation"][:] = pert[k] if k < grid.size else 0.0
        step()
        if proc_noise is not None:
            x_buf[proc_rows] += proc_noise[s]
        if index.size != n:
            x_buf[~active] = np.nan
            u_applied[~active] = np.nan
        X[s + 1] = x_buf
        U[s] = u_applied
        if progress is not None and (s + 1) % report_every == 0:
            progress(s + 1, n_steps)

    return Rollouts(
        t=times,
        x=np.ascontiguousarray(X[:-1].transpose(1, 0, 2)),
        u=np.ascontiguousarray(U.transpose(1, 0, 2)),
        x_final=X[-1].copy(),
        t_final=t_end,
        failures=tuple(failures),
        metadata=tuple({"label": sc.label} for sc in scen),
    )
