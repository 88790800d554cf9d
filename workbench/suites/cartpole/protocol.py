"""The cart-pole's protocols: the paper's swing-up run (``cartpole-swingup``) and a robustness grid of our own.

``cartpole-swingup`` (the EvolSAC paper, section 4.1; settings in `workbench.suites.cartpole.scores`)
    One rollout of the nominal cart-pole (`workbench.models.systems.System.nominal_parameters`, force bound 2.5 N) from
    hanging at rest over the rail's origin, through the common simulator at the system's time step (0.01 s,
    RK4) for ``T = 3 s``. The simulator runs ``while t < T + dt / 2``, so the state at ``T`` is the last row of
    the trajectory (301 rows; the force of that row acts after ``T`` and enters no score). The score is
    `workbench.suites.cartpole.scores.swingup_time` of the states sampled on the evaluation grid ``k * 0.05 s``,
    ``k = 0 .. 60`` (rows ``5 k``): ``inf`` without a swing-up that lasts to ``T``.

``workbench-cartpole-robustness-v1`` (ours, not the paper's: the paper has no robustness test)
    In the spirit of the AI Olympics v2 grid (`workbench.suites.v2.grid`): one factor at a time, the others
    nominal, each run a rollout of the swing-up protocol; a run succeeds when it swings up within ``T`` (a
    finite swing-up time, the tip distance measured for the run's own pole length). Factors and their seven
    values each (`FACTORS`, `factor_values`): cart mass, pole mass and pole length (0.7 .. 1.3 times the
    nominal; the length scales ``L`` and ``lc`` together and ``Ic`` by the square, the same uniform rod), cart
    and pole viscous friction ``bc`` 0 .. 0.3 N s/m, ``bp`` 0 .. 0.006 N m s/rad, Gaussian noise on both measured
    velocities 0 .. 0.6 (m/s, rad/s) and on the commanded force 0 .. 1.2 N (3 seeded repetitions per level),
    and a measurement delay of 0 .. 6 steps (0 .. 60 ms, positions and velocities). 84 runs, one simulator batch.
    Sub-score of a factor: its fraction of successes; overall: their mean. Run ``i`` of the grid (in the order
    of `grid_runs`) draws its noise from ``SeedSequence(seed, spawn_key=(i, stream))``
    (`workbench.suites.v2.grid.simulate_runs`), so the same seed gives the same result bit for bit.

The controller keeps its own nominal model: only the plant changes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.errors import ConfigError, DataFormatError
from workbench.models.systems import CARTPOLE_ROBUSTNESS, CARTPOLE_SWINGUP, SYSTEMS, System
from workbench.results import ResultView, run_counts
from workbench.simulator import Disturbances, Scenario, SimulationConfig, simulate
from workbench.suites.cartpole.scores import CartPoleSwingupProtocol, swingup_time, tip_distance
from workbench.suites.v2.grid import GridRun, simulate_runs

if TYPE_CHECKING:
    import pandas as pd

    from workbench.models.cartpole import CartPoleParameters
    from workbench.trajectory import Trajectory

__all__ = [
    "FACTORS",
    "ROBUSTNESS_VERSION",
    "SWINGUP_VERSION",
    "CartPoleRobustnessResult",
    "SwingupResult",
    "SwingupRun",
    "evaluation_samples",
    "factor_values",
    "grid_runs",
    "run_cartpole_robustness",
    "run_swingup",
    "score_limit_reference",
    "score_swingup",
    "swingup_config",
    "swingup_scenario",
    "time_optimal_reference",
]

#: Version strings of the two protocols (in every result and cache key).
SWINGUP_VERSION = CARTPOLE_SWINGUP
ROBUSTNESS_VERSION = CARTPOLE_ROBUSTNESS
#: Factors of our robustness grid, in the grid's order.
FACTORS = ("cart_mass", "pole_mass", "pole_length", "cart_friction", "pole_friction", "velocity_noise",
           "force_noise", "delay")  # fmt: skip
NOISE_FACTORS = ("velocity_noise", "force_noise")
N_VALUES = 7
N_REPETITIONS = 3
_PROTOCOL = CartPoleSwingupProtocol()


def _system(system: System) -> System:
    system.require_protocol(CARTPOLE_SWINGUP)
    return system


def swingup_scenario(system: System = SYSTEMS["cartpole"], bound: float | None = None) -> Scenario:
    """The swing-up protocol's plant: the system's nominal cart-pole under ``bound`` [N] (None: 2.5 N).

    Raises
    ------
    UnsupportedProtocolError
        ``system`` has no ``cartpole-swingup`` protocol (the double pendulum).
    """
    target = _system(system)
    return Scenario(plant=target.nominal_parameters(bound), actuation="full", label=CARTPOLE_SWINGUP)


def swingup_config(system: System = SYSTEMS["cartpole"]) -> SimulationConfig:
    """The protocol's time grid: the system's ``dt`` from hanging at rest until ``T`` included."""
    target = _system(system)
    _stride(target.dt)
    return SimulationConfig(dt=target.dt, t_final=_PROTOCOL.t_final + target.dt / 2, x0=(0.0,) * target.nx)


def _stride(dt: float) -> int:
    """Simulation steps per evaluation sample (the evaluation step must be a multiple of ``dt``)."""
    stride = round(_PROTOCOL.dt / dt)
    if stride < 1 or abs(stride * dt - _PROTOCOL.dt) > 1e-9:
        raise ConfigError(f"the evaluation step {_PROTOCOL.dt} s must be a multiple of the time step, got {dt} s")
    return stride


def evaluation_samples(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory's states on the evaluation grid ``k * 0.05 s`` up to the last grid time it covers.

    Each grid time is matched to the row (or the final state, `Trajectory.x_final`) within half a time step
    of it; the grid stops at the last time the trajectory reaches, so a short run stays short (and scores
    ``inf``).

    Returns
    -------
    t : ndarray, shape (K,)
        Grid times ``k * 0.05`` [s].
    x : ndarray, shape (K, 4)
        States ``[s, theta, ds, dtheta]`` at ``t`` [m, rad, m/s, rad/s].

    Raises
    ------
    DataFormatError
        The trajectory has another state width, fewer than two rows, or no row near a grid time it spans.
    """
    if traj.x.shape[1] != 4 or len(traj) < 2:
        raise DataFormatError(f"a cart-pole trajectory has states (N >= 2, 4), got {traj.x.shape}")
    times, states = traj.t, traj.x
    if traj.x_final is not None and traj.t_final is not None and traj.t_final > times[-1]:
        times, states = np.append(times, traj.t_final), np.vstack([states, traj.x_final])
    dt = float(times[1] - times[0])
    grid = _PROTOCOL.times()
    grid = grid[grid <= times[-1] + dt / 2]
    rows = np.searchsorted(times, grid - dt / 2)
    rows = np.minimum(rows, times.size - 1)
    if np.any(np.abs(times[rows] - grid) > dt / 2):
        bad = grid[np.argmax(np.abs(times[rows] - grid) > dt / 2)]
        raise DataFormatError(f"the trajectory has no sample within {dt / 2:g} s of the evaluation time {bad:g} s")
    return grid, states[rows]


@dataclass(frozen=True, repr=False)
class SwingupResult(ResultView):
    """A ``cartpole-swingup`` run: its score and trajectory.

    Attributes
    ----------
    system : str
    swingup_time : float
        The paper's score [s] (`workbench.suites.cartpole.scores.swingup_time`), ``inf`` without a swing-up.
    trajectory : Trajectory
        The simulated (or given) trajectory at the system's time step.
    times : ndarray, shape (K,)
        Evaluation grid [s] (``k * 0.05``).
    states : ndarray, shape (K, 4)
        States on the grid [m, rad, m/s, rad/s].
    tip_distance : ndarray, shape (K,)
        Distance of the pole tip to the upright tip on the grid [m].
    bound : float
        Force bound of the plant [N].
    pole_length : float
        Pole length ``L`` of the plant [m] (the tip of the score).
    """

    system: str
    swingup_time: float
    trajectory: Trajectory
    times: np.ndarray
    states: np.ndarray
    tip_distance: np.ndarray
    bound: float
    pole_length: float

    @property
    def success(self) -> bool:
        """Swung up within the horizon (a finite swing-up time)."""
        return math.isfinite(self.swingup_time)

    @property
    def score(self) -> float:
        """The swing-up time [s] (lower is better; ``inf`` without a swing-up)."""
        return self.swingup_time

    def as_dict(self) -> dict[str, Any]:
        """Swing-up time (None without a swing-up), success, force bound, final tip distance, failure."""
        return {"swingup_time": self.swingup_time if self.success else None, "success": self.success,
                "bound": self.bound, "final_tip_distance": float(self.tip_distance[-1]),
                "max_cart_excursion": float(np.abs(self.states[:, 0]).max()),
                "failure": self.trajectory.failure}  # fmt: skip

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict: the protocol, the figures of `as_dict` and the evaluation grid's samples."""
        return {"protocol": SWINGUP_VERSION, "system": self.system, **self.as_dict(),
                "threshold": _PROTOCOL.threshold, "horizon": _PROTOCOL.t_final, "times": self.times.tolist(),
                "states": self.states.tolist(), "tip_distance": self.tip_distance.tolist()}  # fmt: skip

    def figures(self) -> dict[str, Any]:
        """The figures of `as_dict` but the failure."""
        return {k: v for k, v in self.as_dict().items() if k != "failure"}

    def counts(self) -> str | None:
        failure = self.trajectory.failure
        return f"the controller failed: {failure}" if failure else None

    def to_frame(self) -> pd.DataFrame:
        """One row: system and the figures of `as_dict`."""
        import pandas as pd

        return pd.DataFrame([{"system": self.system, **self.as_dict()}])


def score_swingup(traj: Trajectory, params: CartPoleParameters, system: System = SYSTEMS["cartpole"]) -> SwingupResult:
    """Score a trajectory (simulated, or read from a CSV) under the swing-up protocol on plant ``params``."""
    target = _system(system)
    times, states = evaluation_samples(traj)
    score = swingup_time(times, states, params.L, protocol=_PROTOCOL)
    if traj.failure is not None:
        score = math.inf
    return SwingupResult(system=target.name, swingup_time=score, trajectory=traj, times=times, states=states,
                         tip_distance=tip_distance(states, params.L), bound=params.force_limit,
                         pole_length=params.L)  # fmt: skip


def run_swingup(
    controller: Any,
    system: System = SYSTEMS["cartpole"],
    *,
    bound: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "auto",
) -> SwingupResult:
    """Simulate ``controller`` (batch or scalar, see `workbench.simulator.simulate`) under ``cartpole-swingup``.

    Parameters
    ----------
    controller : object
        Returns the cart force, shape (1,) [N] (a batch controller: (B, 1)), from ``[s, theta, ds, dtheta]``.
    system : System
        A system with the ``cartpole-swingup`` protocol.
    bound : float, optional
        Force bound of the plant [N] (None: the system's nominal 2.5 N).
    progress : callable, optional
        ``progress(steps_done, n_steps)``.
    """
    scenario = swingup_scenario(system, bound)
    rollouts = simulate(controller, scenario, config=swingup_config(system), progress=progress,
                        backend=backend)  # type: ignore[arg-type]  # fmt: skip
    return score_swingup(rollouts[0], scenario.plant, system)  # type: ignore[arg-type]


def time_optimal_reference(
    system: System = SYSTEMS["cartpole"], bound: float | None = None
) -> tuple[SwingupResult, float]:
    """The physical limit of the score: the time-optimal swing-up (`workbench.controllers.min_time.cartpole_min_time`,
    hanging at rest to upright at rest over the origin under the force bound) scored like an entry.

    Its states on the protocol's time grid come from `workbench.controllers.min_time.sample_solution` (the solution's
    own RK4 trajectory; held at the goal after ``T*``), its force is the solution's (0 after ``T*``).

    Returns
    -------
    result : SwingupResult
        The swing-up protocol's score of that trajectory (1.45 s on the default plant).
    t_star : float
        The minimum time ``T*`` [s] (1.615 s on the default plant).
    """
    from workbench.controllers.min_time import cartpole_min_time, cartpole_rhs, sample_solution
    from workbench.simulator import time_grid
    from workbench.trajectory import Trajectory

    target = _system(system)
    params = target.nominal_parameters(bound)
    solution = cartpole_min_time(params)
    times, _ = time_grid(swingup_config(target))
    n = solution.u.shape[0]
    h = solution.T / n
    force = np.array([solution.u[min(int(t // h), n - 1), 0] if t < solution.T else 0.0 for t in times])
    traj = Trajectory(t=times, x=sample_solution(solution, cartpole_rhs(params), times), u=force[:, None],
                      metadata={"source": "workbench.controllers.min_time.cartpole_min_time"})  # fmt: skip
    return score_swingup(traj, params, target), float(solution.T)


def score_limit_reference(
    system: System = SYSTEMS["cartpole"], bound: float | None = None
) -> tuple[SwingupResult, Any]:
    """The physical limit of the score: the earliest grid time from which the tip can stay in the ball
    (`workbench.controllers.cartpole_score_limit.cartpole_score_limit`), its forces replayed open loop through the
    common
    simulator and scored like an entry (so the row is a run of the protocol, not a claim about one).

    Returns
    -------
    result : SwingupResult
        The protocol's score of the replayed run (1.40 s on the default plant).
    limit : ScoreLimit
        The search's result (``t_star``: the time-optimal swing-up to the upright at rest, 1.615 s, whose own
        score is 1.45 s).
    """
    from workbench.controllers.cartpole_score_limit import ScoreLimitConfig, cartpole_score_limit
    from workbench.controllers.trajectory import OpenLoop

    target = _system(system)
    params = target.nominal_parameters(bound)
    config = ScoreLimitConfig(dt=target.dt, horizon=target.horizon)
    limit = cartpole_score_limit(params, config)
    return run_swingup(OpenLoop(limit.u, config.dt), target, bound=bound), limit


# -- our robustness grid ---------------------------------------------------------------------------------------
def factor_values(factor: str) -> np.ndarray:
    """The seven values of one factor (`FACTORS`): scales of the nominal for the masses and the length, else
    absolute values (friction [N s/m, N m s/rad], noise std [m/s and rad/s, N], delay [steps])."""
    match factor:
        case "cart_mass" | "pole_mass" | "pole_length":
            return np.linspace(0.7, 1.3, N_VALUES)
        case "cart_friction":
            return np.linspace(0.0, 0.3, N_VALUES)
        case "pole_friction":
            return np.linspace(0.0, 0.006, N_VALUES)
        case "velocity_noise":
            return np.linspace(0.0, 0.6, N_VALUES)
        case "force_noise":
            return np.linspace(0.0, 1.2, N_VALUES)
        case "delay":
            return np.arange(N_VALUES, dtype=float)
    raise ConfigError(f"unknown cart-pole robustness factor {factor!r}; known: {', '.join(FACTORS)}")


def _varied(nominal: CartPoleParameters, factor: str, value: float) -> CartPoleParameters:
    """``nominal`` with a model factor at ``value`` (the length scales ``L``, ``lc`` and ``Ic`` as one rod)."""
    match factor:
        case "cart_mass":
            return nominal.replace(mc=value * nominal.mc)
        case "pole_mass":
            return nominal.replace(mp=value * nominal.mp, Ic=value * nominal.Ic)
        case "pole_length":
            return nominal.replace(L=value * nominal.L, lc=value * nominal.lc, Ic=value**2 * nominal.Ic)
        case "cart_friction":
            return nominal.replace(bc=value)
        case "pole_friction":
            return nominal.replace(bp=value)
    return nominal


def _disturbances(factor: str, value: float, dt: float) -> Disturbances:
    match factor:
        case "velocity_noise":
            return Disturbances(measurement_noise=(0.0, 0.0, value, value))
        case "force_noise":
            return Disturbances(torque_noise=(value,))
        case "delay":  # k steps: a hair above k dt, so that the simulator's int(delay / dt) is k, not k - 1
            return Disturbances(delay=(value + 1e-6) * dt, delay_mode="posvel")
    return Disturbances()


def grid_runs(system: System = SYSTEMS["cartpole"], bound: float | None = None) -> list[GridRun]:
    """The grid's runs in order: each factor's values (the noise factors' repeated `N_REPETITIONS` times)."""
    target = _system(system)
    nominal = target.nominal_parameters(bound)
    runs = []
    for factor in FACTORS:
        reps = N_REPETITIONS if factor in NOISE_FACTORS else 1
        for value in factor_values(factor):
            for rep in range(reps):
                label = f"{factor}={value:.6g}" + (f"#{rep}" if reps > 1 else "")
                scen = Scenario(plant=_varied(nominal, factor, float(value)), actuation="full",
                                disturbances=_disturbances(factor, float(value), target.dt), label=label)  # fmt: skip
                runs.append(GridRun(factor, factor, float(value), rep, scen))
    return runs


@dataclass(frozen=True)
class SwingupRun:
    """One run of the grid: factor, value, repetition, success and swing-up time [s] (None: none)."""

    factor: str
    value: float
    repetition: int
    success: bool
    swingup_time: float | None
    failure: str | None


@dataclass(frozen=True, repr=False)
class CartPoleRobustnessResult(ResultView):
    """Sub-scores (success fraction per factor) and per-run results of our cart-pole robustness grid (``print``
    shows the scores and the number of runs and failures; ``to_frame()`` one row per run)."""

    system: str
    seed: int
    bound: float
    runs: tuple[SwingupRun, ...]

    @property
    def scores(self) -> dict[str, float]:
        """Each factor's fraction of successes (NaN for a factor not run) and ``overall``, their mean."""
        out = {}
        for factor in FACTORS:
            flags = [r.success for r in self.runs if r.factor == factor]
            out[factor] = sum(flags) / len(flags) if flags else math.nan
        ran = [v for v in out.values() if not math.isnan(v)]
        out["overall"] = sum(ran) / len(ran) if ran else math.nan
        return out

    @property
    def overall(self) -> float:
        """Mean of the factors' success fractions."""
        return self.scores["overall"]

    def summary(self) -> dict[str, float]:
        """The success fraction per factor and ``overall``."""
        return dict(self.scores)

    def figures(self) -> dict[str, Any]:
        """The success fraction per factor and ``overall``."""
        return self.summary()

    def identity(self) -> dict[str, Any]:
        return {"system": self.system, "seed": self.seed, "bound": self.bound}

    def counts(self) -> str:
        return run_counts(self.runs)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict: protocol, seed, scores and the per-run results."""
        return {"protocol": ROBUSTNESS_VERSION, "system": self.system, "seed": self.seed,
                "bound": self.bound, "scores": self.scores,
                "runs": [{**asdict(r), "test": r.factor} for r in self.runs]}  # fmt: skip

    def to_frame(self) -> pd.DataFrame:
        """One row per run."""
        import pandas as pd

        return pd.DataFrame([asdict(r) for r in self.runs])

    def scores_frame(self) -> pd.DataFrame:
        """One row: the sub-scores and the overall score."""
        import pandas as pd

        return pd.DataFrame([{"system": self.system, "seed": self.seed, **self.scores}])


def run_cartpole_robustness(
    controller: Any,
    system: System = SYSTEMS["cartpole"],
    *,
    seed: int = 0,
    bound: float | None = None,
    factors: Sequence[str] = FACTORS,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "auto",
) -> CartPoleRobustnessResult:
    """Run our cart-pole robustness grid (see the module docstring) on ``controller`` as one batch.

    Parameters
    ----------
    controller : object
        Batch or scalar controller returning the cart force [N].
    seed : int
        Seed of the noise (run ``i`` draws from ``SeedSequence(seed, spawn_key=(i, stream))``).
    bound : float, optional
        Force bound of every plant [N] (None: the nominal 2.5 N).
    factors : sequence of str
        Subset of `FACTORS` (the others score NaN and stay out of the overall mean).
    progress : callable, optional
        ``progress(steps_done, n_steps)`` of the batch.
    """
    unknown = sorted(set(factors) - set(FACTORS))
    if unknown:
        raise ConfigError(f"unknown cart-pole robustness factor(s) {unknown}; known: {', '.join(FACTORS)}")
    target = _system(system)
    runs = grid_runs(target, bound)
    positions = [i for i, r in enumerate(runs) if r.test in factors]
    rollouts = simulate_runs(controller, runs, positions, seed=seed, config=swingup_config(target),
                             progress=progress, backend=backend)  # fmt: skip
    results = []
    for k, i in enumerate(positions):
        run = runs[i]
        scored = score_swingup(rollouts[k], run.scenario.plant, target)  # type: ignore[arg-type]
        time = scored.swingup_time if scored.success else None
        results.append(SwingupRun(run.test, run.value, run.repetition, scored.success, time, rollouts.failures[k]))
    bound = target.nominal_parameters(bound).force_limit
    return CartPoleRobustnessResult(system=target.name, seed=seed, bound=bound, runs=tuple(results))
