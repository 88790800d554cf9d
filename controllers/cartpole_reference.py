"""The cart-pole's time-optimal swing-up as a reference: solved once, shipped with its provenance, sampled on a grid.

`workbench.controllers.min_time.cartpole_min_time` solves the minimum-time problem in 0.3-1 s per initial guess (2 s for
the four default guesses); the tracking entry `workbench.controllers.cartpole_control.min_time_tvlqr` would pay that at
every construction, and IPOPT's last bits may differ between machines. So the solutions the entries use are
shipped in ``controllers/data/cartpole/min_time_*.json`` (the plant's parameter vector, the force bound, the
discretisation, ``T``, the controls and the node states at full precision, and the command, package versions
and solver facts that produced them). `min_time_reference` returns a shipped solution when its key (plant
vector, force bound, intervals, sub-steps) equals the request exactly, and solves otherwise.

Regenerate the shipped file(s)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python -m workbench.controllers.cartpole_reference
"""

from __future__ import annotations

import json
import math
import platform
from dataclasses import dataclass
from importlib import resources
from importlib.metadata import version
from pathlib import Path

import numpy as np

from workbench.controllers.min_time import CartPoleMinTimeConfig, MinTimeConfig, MinTimeSolution, cartpole_min_time
from workbench.models.cartpole import CartPoleParameters, load_cartpole_parameters
from workbench.models.errors import ConfigError, DataFormatError

__all__ = [
    "MinTimeReferenceKey",
    "SampledReference",
    "min_time_reference",
    "sample_on_grid",
    "shipped_references",
    "write_min_time_reference",
]

_FOLDER = ("data", "cartpole")
_FORMAT = "workbench cart-pole minimum-time reference v1"


@dataclass(frozen=True, kw_only=True)
class MinTimeReferenceKey:
    """What identifies a minimum-time solution: the plant, the force bound and the discretisation.

    Attributes
    ----------
    plant : tuple of 8 float
        The plant's parameter vector (`CartPoleParameters.vector`).
    force_bound : float
        Bound on the reference's force [N] (at most the plant's limit: the rest is the tracker's margin).
    intervals : int
        Shooting intervals of the solve.
    substeps : int
        RK4 sub-steps per interval.
    """

    plant: tuple[float, ...]
    force_bound: float
    intervals: int
    substeps: int

    @classmethod
    def of(cls, params: CartPoleParameters, force_bound: float, solver: MinTimeConfig) -> MinTimeReferenceKey:
        """The key of a solve of ``params`` under ``force_bound`` [N] with ``solver``'s discretisation."""
        return cls(plant=tuple(float(v) for v in params.vector()), force_bound=float(force_bound),
                   intervals=solver.intervals, substeps=solver.substeps)  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class SampledReference:
    """A minimum-time solution on a uniform control grid, ready for tracking.

    Attributes
    ----------
    t : ndarray, shape (M + 1,)
        ``k dt`` [s].
    x : ndarray, shape (M + 1, 4)
        Reference states ``[s, theta, ds, dtheta]`` at ``t`` [m, rad, m/s, rad/s]; after ``T`` the goal.
    u : ndarray, shape (M + 1, 1)
        Force [N] to hold on ``[t_k, t_k + dt)``: the mean of the solution's piecewise-constant force over that
        step (so the impulse of each step equals the solution's); 0 after ``T`` (the last row too).
    T : float
        The solution's final time [s].
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    T: float


def _force_integral(solution: MinTimeSolution, times: np.ndarray) -> np.ndarray:
    """``int_0^t u`` [N s] of the piecewise-constant solution force at ``times`` (constant after ``T``)."""
    u = solution.u[:, 0]
    h = solution.T / u.size
    cumulative = np.concatenate([[0.0], np.cumsum(u * h)])
    j = np.clip(np.floor(times / h).astype(int), 0, u.size - 1)
    inside = cumulative[j] + u[j] * (np.minimum(times, solution.T) - j * h)
    return np.where(times >= solution.T, cumulative[-1], inside)


def sample_on_grid(
    solution: MinTimeSolution, params: CartPoleParameters, dt: float, hold_steps: int
) -> SampledReference:
    """Sample a cart-pole minimum-time solution on the grid ``k dt`` up to ``ceil(T / dt) + hold_steps``.

    Parameters
    ----------
    solution : MinTimeSolution
        From `workbench.controllers.min_time.cartpole_min_time` (rest to upright at rest).
    params : CartPoleParameters
        The plant it was solved for (its states between the nodes are integrated with it).
    dt : float
        Control step [s] (the system's, 0.01 s for the cart-pole).
    hold_steps : int
        Steps appended after ``T`` at the goal with zero force, >= 1.
    """
    from workbench.controllers.min_time import cartpole_rhs, sample_solution

    if not (dt > 0 and hold_steps >= 1):
        raise ConfigError(f"need dt > 0 and hold_steps >= 1, got dt={dt!r}, hold_steps={hold_steps!r}")
    m = math.ceil(solution.T / dt - 1e-9) + hold_steps
    t = np.arange(m + 1) * dt
    x = sample_solution(solution, cartpole_rhs(params), t)
    impulse = _force_integral(solution, np.append(t, t[-1] + dt))
    u = (np.diff(impulse) / dt)[:, None]
    return SampledReference(t=t, x=x, u=u, T=solution.T)


# -- the shipped files --------------------------------------------------------------------------------------------
def _folder() -> Path:
    return Path(str(resources.files("workbench.controllers").joinpath(*_FOLDER)))


def _read(path: Path) -> tuple[MinTimeReferenceKey, MinTimeSolution]:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DataFormatError(f"{path}: not a readable JSON file ({exc})") from exc
    if not isinstance(data, dict) or data.get("format") != _FORMAT:
        raise DataFormatError(f"{path}: expected a JSON object with format {_FORMAT!r}")
    try:
        key = MinTimeReferenceKey(plant=tuple(float(v) for v in data["plant"]), force_bound=float(data["force_bound"]),
                                  intervals=int(data["intervals"]), substeps=int(data["substeps"]))  # fmt: skip
        T, status, iterations = float(data["T"]), str(data["status"]), int(data["iterations"])
        u = np.array(data["u"], dtype=float).reshape(key.intervals, 1)
        x = np.array(data["x"], dtype=float).reshape(key.intervals + 1, 4)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataFormatError(f"{path}: not a minimum-time reference of the expected shape ({exc!r})") from exc
    solution = MinTimeSolution(T=T, t=np.linspace(0.0, T, key.intervals + 1), x=x, u=u, substeps=key.substeps,
                               iterations=iterations, solve_time=float(data.get("solve_time", math.nan)),
                               status=status, extras={"source": path.name})  # fmt: skip
    return key, solution


def shipped_references() -> dict[MinTimeReferenceKey, MinTimeSolution]:
    """Every shipped minimum-time solution, by key."""
    return dict(_read(p) for p in sorted(_folder().glob("min_time_*.json")))


def min_time_reference(params: CartPoleParameters, force_bound: float,
                       solver: MinTimeConfig | None = None) -> MinTimeSolution:  # fmt: skip
    """The cart-pole's minimum-time swing-up under ``force_bound`` [N]: the shipped one if its key matches.

    Parameters
    ----------
    params : CartPoleParameters
        The plant (the key compares its parameter vector exactly).
    force_bound : float
        Bound on the reference force [N], > 0.
    solver : MinTimeConfig, optional
        Discretisation (default `CartPoleMinTimeConfig`'s: 150 intervals, 2 RK4 sub-steps).

    Returns
    -------
    MinTimeSolution
        ``extras["source"]``: the shipped file's name, or ``"solved"``.
    """
    config = CartPoleMinTimeConfig(force_limit=force_bound) if solver is None else \
        CartPoleMinTimeConfig(force_limit=force_bound, solver=solver)  # fmt: skip
    key = MinTimeReferenceKey.of(params, force_bound, config.solver)
    shipped = shipped_references().get(key)
    if shipped is not None:
        return shipped
    solution = cartpole_min_time(params, config)
    return MinTimeSolution(T=solution.T, t=solution.t, x=solution.x, u=solution.u, substeps=solution.substeps,
                           iterations=solution.iterations, solve_time=solution.solve_time, status=solution.status,
                           extras={**solution.extras, "source": "solved"})  # fmt: skip


def write_min_time_reference(params: CartPoleParameters, force_bound: float, path: Path, *, plant_name: str) -> Path:
    """Solve (all default guesses) and write one reference file with its provenance; returns ``path``."""
    config = CartPoleMinTimeConfig(force_limit=force_bound)
    solution = cartpole_min_time(params, config)
    key = MinTimeReferenceKey.of(params, force_bound, config.solver)
    data = {
        "format": _FORMAT,
        "made_by": "python -m workbench.controllers.cartpole_reference "
                   "(workbench.controllers.min_time.cartpole_min_time, "
                   "default CartPoleMinTimeConfig with force_limit = force_bound)",
        "plant_name": plant_name,
        "plant_order": ["mc", "mp", "L", "lc", "Ic", "bc", "bp", "g"],
        "plant": list(key.plant), "force_bound": key.force_bound, "intervals": key.intervals,
        "substeps": key.substeps, "T": solution.T, "status": solution.status, "iterations": solution.iterations,
        "solve_time": round(solution.solve_time, 3), "winning_guess_half_swings": solution.extras["pumps"],
        "attempts": {str(k): v for k, v in solution.extras["attempts"].items()},
        "versions": {"casadi": version("casadi"), "numpy": np.__version__, "python": platform.python_version()},
        "u": solution.u[:, 0].tolist(), "x": solution.x.tolist(),
    }  # fmt: skip
    path.write_text(json.dumps(data, indent=1) + "\n")
    return path


#: The shipped references: the entry's default margin (see `workbench.controllers.cartpole_control.MinTimeTVLQRConfig`).
SHIPPED_FRACTIONS: tuple[float, ...] = (0.98,)


def main() -> None:
    """Regenerate the shipped references of the default plant."""
    params = load_cartpole_parameters()
    for fraction in SHIPPED_FRACTIONS:
        bound = fraction * params.force_limit
        path = _folder() / f"min_time_barto1983_quarter_{round(100 * fraction)}pct.json"
        write_min_time_reference(params, bound, path, plant_name="barto1983_quarter")
        print(f"wrote {path} (force bound {bound:g} N)")


if __name__ == "__main__":
    main()
