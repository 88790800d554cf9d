"""The controller contract as a function a user runs on their own controller (like SB3's ``check_env``).

`check_controller` runs the checks every built-in controller passes (the registry's contract test calls it
too) and returns a `CheckReport`: one `CheckItem` per check with its reason, and the time per call.

The checks, on states drawn across the whole state space (not only near the swing-up):

1. ``interface``: ``reset()`` and ``get_control_output(x, t)``, or ``reset_batch(n)`` and
   ``get_control_output_batch(x, t, index)``;
2. ``shape``: controls of the system's width per state, (2,) torques of the double pendulum, (1,) the
   cart-pole's force (a batch controller: (B, 2) or (B, 1) per call);
3. ``finite``: no NaN or infinity;
4. ``torque limit``: ``|u| <= limit`` on the actuated joint and 0 on the passive one (the plant would clip
   it anyway, but a controller that relies on the clip is reasoning about another plant);
5. ``reset determinism``: the same states after ``reset()`` give the same torques, bit for bit, and so does
   a closed-loop rollout after ``reset()``;
6. ``batch == scalar`` (batch controllers only): each rollout's torques inside a batch are those it gets
   alone (to ``BATCH_RTOL`` and ``BATCH_ATOL``: BLAS picks other kernels for other batch sizes);
7. ``time per call``: informative; it fails only when a call takes longer than ``max_seconds_per_call``.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.controllers.base import is_batch_controller, is_scalar_controller
from workbench.models.errors import ConfigError
from workbench.models.systems import DOUBLE_PENDULUM, System, get_system

if TYPE_CHECKING:
    import pandas as pd

    from workbench.registry import ControllerSource

__all__ = ["BATCH_ATOL", "BATCH_RTOL", "CheckItem", "CheckReport", "check_controller"]

#: Tolerances of the batch == scalar check. The same arithmetic in another BLAS kernel (BLAS picks kernels by
#: batch size) differs in the last bits; float32 networks amplify that: the shipped SAC/EvolSAC policies differ
#: by up to 5.3e-5 Nm between a batch of 5 and a batch of 1 (measured on 1000 states). 5e-4 Nm is ten times that
#: and far below any torque that moves the arms.
BATCH_RTOL = 1e-5
BATCH_ATOL = 5e-4
#: The state box the checks draw from for the double pendulum (each model's: `PlantModel.state_box`).
STATE_HIGH = np.array(DOUBLE_PENDULUM.state_box)
STATE_LOW = -STATE_HIGH
#: Time step between the calls [s] of the double pendulum (the protocols' 2 ms); a system's own ``dt`` else.
DT = 0.002


@dataclass(frozen=True)
class CheckItem:
    """One check: its name, whether it passed and why (or what it measured)."""

    name: str
    passed: bool
    detail: str


@dataclass(frozen=True)
class CheckReport:
    """What `check_controller` found.

    Attributes
    ----------
    controller : str
        The spec, or the class name of an object.
    system : str
    items : tuple of CheckItem
    seconds_per_call : float
        Mean wall time of one ``get_control_output`` call [s] (for a batch controller: one row of a call).
    """

    controller: str
    system: str
    items: tuple[CheckItem, ...]
    seconds_per_call: float

    @property
    def passed(self) -> bool:
        return all(item.passed for item in self.items)

    @property
    def failures(self) -> tuple[CheckItem, ...]:
        return tuple(item for item in self.items if not item.passed)

    def __str__(self) -> str:
        lines = [f"{self.controller} on the {self.system}: {'PASS' if self.passed else 'FAIL'}"]
        lines += [f"  [{'ok' if i.passed else 'FAIL'}] {i.name}: {i.detail}" for i in self.items]
        return "\n".join(lines)

    def to_frame(self) -> pd.DataFrame:
        """One row per check: ``check``, ``passed``, ``detail``."""
        import pandas as pd

        return pd.DataFrame([{"check": i.name, "passed": i.passed, "detail": i.detail} for i in self.items])

    def _repr_html_(self) -> str:
        return f"<b>{self.controller}</b> on the {self.system}: " + str(self.to_frame().to_html(index=False))


class _Stop(Exception):
    """A check failed in a way that makes the later ones meaningless."""

    def __init__(self, check: str, message: str) -> None:
        super().__init__(message)
        self.check = check


def _torques(call: Callable[..., Any], args: tuple[Any, ...], shape: tuple[int, ...], what: str) -> np.ndarray:
    """``call(*args)`` as an array of ``shape``; `_Stop` with the reason otherwise."""
    try:
        u = call(*args)
    except Exception as exc:
        from workbench.errors import user_location

        where = user_location(exc.__traceback__)
        at = f" (in {where})" if where else ""
        raise _Stop("shape", f"{what} raised {type(exc).__name__}: {exc}{at}") from exc
    try:
        arr = np.asarray(u, dtype=float)
    except (TypeError, ValueError) as exc:
        raise _Stop("shape", f"{what} returned a {type(u).__name__}, not an array of numbers") from exc
    if arr.shape != shape:
        raise _Stop("shape", f"{what} returned shape {arr.shape}, expected {shape}")
    return arr


@dataclass(frozen=True)
class _Calls:
    """What the calls of a check feed and expect: the control width, its unit and the time step [s]."""

    nu: int
    dt: float
    unit: str = "Nm"


def _scalar_outputs(ctrl: Any, xs: np.ndarray, calls: _Calls) -> tuple[np.ndarray, float]:
    """Controls (n, nu) along the states after ``reset()``, and the mean time per call [s]."""
    ctrl.reset()
    out = np.empty((len(xs), calls.nu))
    start = time.perf_counter()
    for k, x in enumerate(xs):
        t = k * calls.dt
        out[k] = _torques(ctrl.get_control_output, (x.copy(), t), (calls.nu,), f"get_control_output(x, t={t:g})")
    return out, (time.perf_counter() - start) / len(xs)


def _batch_outputs(ctrl: Any, xs: np.ndarray, rows: int, calls: _Calls) -> tuple[np.ndarray, float]:
    """Controls (n, rows, nu): ``rows`` rollouts fed the same state sequence shifted by one per rollout."""
    ctrl.reset_batch(rows)
    index = np.arange(rows)
    out = np.empty((len(xs), rows, calls.nu))
    start = time.perf_counter()
    for k in range(len(xs)):
        x = np.roll(xs, -k, axis=0)[:rows].copy()
        out[k] = _torques(ctrl.get_control_output_batch, (x, k * calls.dt, index), (rows, calls.nu),
                          f"get_control_output_batch(x (B={rows}), t={k * calls.dt:g})")  # fmt: skip
    return out, (time.perf_counter() - start) / (len(xs) * rows)


def _alone(ctrl: Any, xs: np.ndarray, row: int, calls: _Calls) -> np.ndarray:
    """Controls (n, nu) of rollout ``row`` of `_batch_outputs` when it is the only row of each call."""
    ctrl.reset_batch(row + 1)
    index = np.array([row])
    out = np.empty((len(xs), calls.nu))
    for k in range(len(xs)):
        x = np.roll(xs, -k, axis=0)[row : row + 1].copy()
        out[k] = _torques(ctrl.get_control_output_batch, (x, k * calls.dt, index), (1, calls.nu),
                          "a batch of one")[0]  # fmt: skip
    return out


def _limit_detail(u: np.ndarray, limit: np.ndarray, unit: str) -> str | None:
    rows = u.reshape(-1, limit.size)
    over = np.abs(rows) > limit + 1e-12
    if not over.any():
        return None
    k, j = np.argwhere(over)[0]
    return f"|u[{j}]| = {abs(rows[k, j]):.6g} {unit} exceeds the limit {limit[j]:g} {unit} ({over.sum()} outputs)"


def check_controller(
    controller: ControllerSource,
    system: str | System,
    *,
    bound: float | None = None,
    n_states: int = 50,
    batch_rows: int = 5,
    rollout_seconds: float = 1.0,
    max_seconds_per_call: float | None = None,
    seed: int = 0,
) -> CheckReport:
    """Check ``controller`` against the controller contract (see the module docstring).

    Parameters
    ----------
    controller : str, controller object or factory
        A spec (as `workbench.make` takes), a controller, or a callable returning one (called with the
        system name if it takes one argument, else with none).
    system : str or System
        A registered system or its name (``"acrobot"``, ``"pendubot"``, ``"cartpole"``).
    bound : float, optional
        Control bound of the actuated component: the double pendulum's torque [Nm], default a spec's own
        (`workbench.registry.bound_of`), 6 for objects; the cart-pole's force [N], default 2.5.
    n_states : int
        States drawn uniformly from the model's box (`workbench.models.systems.PlantModel.state_box`; ``seed``), fed
        as a sequence at the
        system's time step (2 ms for the double pendulum, 10 ms for the cart-pole).
    batch_rows : int
        Rollouts of the batch == scalar check.
    rollout_seconds : float
        Length of the closed-loop rollouts of the reset-determinism check [s] (0 skips them).
    max_seconds_per_call : float, optional
        Fail when a call takes longer on average [s] (for a batch controller: per row of a call); None: only
        report the time.
    seed : int

    Returns
    -------
    CheckReport
        ``report.passed``; ``str(report)`` is the human-readable report. Nothing is raised for a failing
        controller: its errors are the findings (a spec that cannot be built raises as `workbench.make`).
    """
    from workbench.api import default_scenario
    from workbench.registry import build

    target = get_system(system)
    if n_states < max(1, batch_rows) or batch_rows < 1:
        raise ConfigError(f"need batch_rows >= 1 and n_states >= batch_rows, got {n_states} states, {batch_rows} rows")
    if isinstance(controller, str) or callable(controller):
        ctrl, label = build(controller, target)
    else:  # an object that may not be a controller: the interface check says what it lacks
        ctrl, label = controller, type(controller).__name__
    scenario = default_scenario(target, controller, bound)
    high = np.array(target.model.state_box)
    xs = np.random.default_rng(seed).uniform(-high, high, size=(n_states, target.nx))
    calls = _Calls(nu=target.nu, dt=target.dt, unit=target.model.control_units[0])
    items: list[CheckItem] = []
    seconds = float("nan")
    try:
        ctrl, batch, scalar = _interface(ctrl, items)
        u, seconds = _batch_outputs(ctrl, xs, batch_rows, calls) if batch else _scalar_outputs(ctrl, xs, calls)
        items.append(CheckItem("shape", True, f"(B, {calls.nu}) for B = {batch_rows}" if batch
                               else f"({calls.nu},) on {n_states} states"))  # fmt: skip
    except _Stop as stop:
        items.append(CheckItem(stop.check, False, str(stop)))
        return CheckReport(label, target.name, tuple(items), seconds)
    bad = ~np.isfinite(u)
    first_bad = f"{bad.sum()} non-finite torques, first at call {np.argwhere(bad)[0][0]}" if bad.any() else None
    items.append(CheckItem("finite", first_bad is None, first_bad or "all torques finite"))
    limit = np.array(scenario.control_limit())
    over = _limit_detail(u, limit, calls.unit)
    items.append(CheckItem("torque limit", over is None, over or f"|u| <= {limit.tolist()} {calls.unit}"))
    items.append(_determinism(ctrl, xs, u, batch, batch_rows, scenario, rollout_seconds, target, calls))
    if batch:
        items.append(_batch_matches_alone(ctrl, xs, u, batch_rows, scalar, calls))
    items.append(_timing(seconds, batch, max_seconds_per_call, target))
    return CheckReport(label, target.name, tuple(items), seconds)


def _interface(ctrl: Any, items: list[CheckItem]) -> tuple[Any, bool, bool]:
    """The controller to check (a deep copy of a scalar one, as the simulator makes), and its protocols."""
    batch = is_batch_controller(ctrl)
    scalar = is_scalar_controller(ctrl)
    if not (batch or scalar):
        raise _Stop("interface", f"{type(ctrl).__name__} has neither reset() + get_control_output(x, t) nor "
                    "reset_batch(n) + get_control_output_batch(x, t, index)")  # fmt: skip
    items.append(
        CheckItem("interface", True, "batch and scalar" if batch and scalar else "batch" if batch else "scalar")
    )
    if batch:
        return ctrl, batch, scalar
    try:
        ctrl = copy.deepcopy(ctrl)
    except Exception as exc:
        why = f"copy.deepcopy failed ({type(exc).__name__}: {exc}); the simulator runs one copy per rollout: keep "
        why += "unpicklable resources out of the instance, or implement the batch protocol"
        raise _Stop("deep copy", why) from exc
    items.append(CheckItem("deep copy", True, "copy.deepcopy works (the simulator runs one copy per rollout)"))
    return ctrl, batch, scalar


def _timing(seconds: float, batch: bool, limit: float | None, target: System) -> CheckItem:
    per = f"{seconds * 1e3:.3g} ms per {'row of a batch call' if batch else 'call'}"
    if limit is not None and seconds > limit:
        return CheckItem("time per call", False, f"{per}, above the limit of {limit * 1e3:.3g} ms")
    n_calls = round(target.horizon / target.dt)
    return CheckItem("time per call", True, f"{per} (a {target.horizon:g} s rollout makes {n_calls} calls)")


def _determinism(ctrl: Any, xs: np.ndarray, first: np.ndarray, batch: bool, rows: int, scenario: Any,
                 rollout_seconds: float, target: System, calls: _Calls) -> CheckItem:  # fmt: skip
    from workbench.simulator import SimulationConfig, simulate

    try:
        again = _batch_outputs(ctrl, xs, rows, calls)[0] if batch else _scalar_outputs(ctrl, xs, calls)[0]
    except _Stop as stop:
        return CheckItem("reset determinism", False, f"after reset(): {stop}")
    if not np.array_equal(first, again, equal_nan=True):
        k = int(np.argwhere((first != again).reshape(len(xs), -1).any(axis=1))[0][0])
        return CheckItem("reset determinism", False, f"after reset() the torques differ from call {k} on")
    if rollout_seconds > 0:
        cfg = SimulationConfig(dt=target.dt, t_final=rollout_seconds, x0=(0.0,) * target.nx)
        a = simulate(ctrl, scenario, config=cfg)
        b = simulate(ctrl, scenario, config=cfg)
        if a.failures[0] is not None:
            return CheckItem("reset determinism", False, f"the closed-loop rollout failed: {a.failures[0]}")
        if not np.array_equal(a.x, b.x):
            return CheckItem("reset determinism", False, f"two {rollout_seconds:g} s rollouts after reset() differ")
    return CheckItem("reset determinism", True, "same torques and rollouts after reset()")


def _batch_matches_alone(ctrl: Any, xs: np.ndarray, together: np.ndarray, rows: int, scalar: bool,
                         calls: _Calls) -> CheckItem:  # fmt: skip
    """Each rollout of a batch against the same rollout alone, and the scalar methods (if any) against row 0."""
    worst = 0.0
    Case = tuple[str, int, Callable[[], np.ndarray]]
    cases: list[Case] = [("the scalar methods", 0, lambda: _scalar_outputs(ctrl, xs, calls)[0])] if scalar else []
    cases += [(f"rollout {row} alone", row, partial(_alone, ctrl, xs, row, calls)) for row in range(rows)]
    for what, row, run_alone in cases:
        try:
            alone = run_alone()
        except _Stop as stop:
            return CheckItem("batch == scalar", False, f"{what}: {stop}")
        inside = together[:, row]
        close = np.isclose(alone, inside, rtol=BATCH_RTOL, atol=BATCH_ATOL)
        if not close.all():
            k = int(np.argwhere(~close)[0][0])
            versus = f"({alone[k].tolist()} vs {inside[k].tolist()} {calls.unit})"
            return CheckItem("batch == scalar", False, f"{what} gives other torques than row {row} of a batch of "
                             f"{rows} from call {k} on {versus}")  # fmt: skip
        worst = max(worst, float(np.abs(alone - inside).max()))
    return CheckItem("batch == scalar", True, f"{len(cases)} comparisons; largest difference {worst:.1e} {calls.unit}")
