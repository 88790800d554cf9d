"""A combined-disturbance robustness test of our own (not part of the AI Olympics protocol).

The v2 grid (`workbench.suites.v2.grid`) changes one thing at a time. Here every run changes everything at
once, within a fraction of the grid's ranges: each model parameter of the grid's model tests is drawn
uniformly in ``fraction`` of its range around the nominal value, and the run has a small velocity noise, a
small torque noise on the actuated joint, a few milliseconds of delay, a responsiveness near 1 and one v2
perturbation profile. A run succeeds by the grid's rule (final state in the success box, no controller
failure); the score is the fraction of successful runs.

Everything is drawn from ``seed`` (each run from its own generator, so a run's conditions do not depend on
how many runs there are), and the runs are one batch of `workbench.simulator.simulate`: the same seed on the
same machine gives the same result bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.models.double_pendulum.parameters import DoublePendulumParameters, v2_parameters
from workbench.models.errors import ConfigError
from workbench.models.systems import COMBINED, DOUBLE_PENDULUM, System
from workbench.perturbations import PerturbationProfile, random_profile
from workbench.results import ResultView, run_counts
from workbench.scores import final_state_success
from workbench.simulator import Disturbances, Scenario, SimulationConfig, simulate
from workbench.suites.v2.grid import MODEL_TESTS, model_parameter_values, vary_parameter

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["PROTOCOL", "CombinedConfig", "CombinedResult", "CombinedRun", "combined_runs", "run_combined"]

#: Name of the protocol in results and reports (ours, not the official one).
PROTOCOL = COMBINED
#: Spawn keys: run ``i`` draws its conditions from ``SeedSequence(seed, spawn_key=(CONDITIONS_KEY, i))`` and
#: its noise from the simulator's streams of ``NOISE_KEY_OFFSET + i`` (away from the grid's 722 runs).
CONDITIONS_KEY = 2_000_000
NOISE_KEY_OFFSET = 2_000_000
#: The grid's mass test changes m alone; it is applied before the ``m r`` tests so that those keep their
#: drawn product ``m r`` (r is set from the varied m).
_APPLY_ORDER = ("m2", *(name for name in MODEL_TESTS if name != "m2"))


@dataclass(frozen=True, kw_only=True)
class CombinedConfig:
    """Settings of the combined test.

    Attributes
    ----------
    runs : int
        Number of runs, > 0.
    fraction : float
        Share of each grid model range the parameters are drawn from, centred on the nominal value (0.25:
        a quarter, e.g. ``m1 r1`` within ±6.25 %, ``b1`` within ±0.025 Nm s/rad, ``Ir`` in [0, 2.5e-5]).
    velocity_noise : tuple of 2 float
        Range of the velocity measurement noise sigma [rad/s] (drawn uniformly per run).
    torque_noise : tuple of 2 float
        Range of the torque noise sigma on the actuated joint [Nm].
    delay_steps : tuple of 2 int
        Range of the measurement delay, in 2 ms steps (both ends included; positions and velocities).
    responsiveness : tuple of 2 float
        Range of the torque responsiveness.
    """

    runs: int = 200
    fraction: float = 0.25
    velocity_noise: tuple[float, float] = (0.0, 0.1)
    torque_noise: tuple[float, float] = (0.0, 0.2)
    delay_steps: tuple[int, int] = (0, 3)
    responsiveness: tuple[float, float] = (0.9, 1.1)

    def __post_init__(self) -> None:
        if int(self.runs) != self.runs or self.runs < 1:
            raise ConfigError(f"runs must be an integer > 0, got {self.runs!r}")
        if not 0.0 <= self.fraction <= 1.0:
            raise ConfigError(f"fraction must be in [0, 1], got {self.fraction!r}")
        for name in ("velocity_noise", "torque_noise", "delay_steps", "responsiveness"):
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
                raise ConfigError(f"{name} must be a range (low, high) with 0 <= low <= high, got {(lo, hi)!r}")
        if any(int(v) != v for v in self.delay_steps):
            raise ConfigError(f"delay_steps must be integers, got {self.delay_steps!r}")


@dataclass(frozen=True)
class CombinedRun:
    """The conditions of one run and its outcome."""

    index: int
    parameters: dict[str, float]
    velocity_noise: float
    torque_noise: float
    delay: float
    responsiveness: float
    success: bool
    failure: str | None


@dataclass(frozen=True, repr=False)
class CombinedResult(ResultView):
    """Outcome of the combined test: the success fraction and each run (``print`` shows the fraction and the
    number of runs and failures; ``to_frame()`` one row per run)."""

    system: str
    seed: int
    config: CombinedConfig
    runs: tuple[CombinedRun, ...]
    perturbations: tuple[PerturbationProfile, ...] = field(repr=False)

    @property
    def success_fraction(self) -> float:
        """Successful runs / runs."""
        return sum(r.success for r in self.runs) / len(self.runs)

    def summary(self) -> dict[str, float]:
        """The success fraction of the runs."""
        return {"success_fraction": self.success_fraction}

    def figures(self) -> dict[str, Any]:
        """The success fraction of the runs."""
        return dict(self.summary())

    def identity(self) -> dict[str, Any]:
        return {"system": self.system, "seed": self.seed}

    def counts(self) -> str:
        return run_counts(self.runs)

    def to_frame(self) -> pd.DataFrame:
        """One row per run: its drawn conditions (model parameters by name), success and failure."""
        import pandas as pd

        return pd.DataFrame([{**{k: v for k, v in asdict(r).items() if k != "parameters"}, **r.parameters}
                             for r in self.runs])  # fmt: skip

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict: protocol, settings, success fraction, each run and its perturbation profile."""
        return {
            "protocol": PROTOCOL,
            "system": self.system,
            "seed": self.seed,
            "config": asdict(self.config),
            "success_fraction": self.success_fraction,
            "runs": [asdict(r) for r in self.runs],
            "perturbation": {
                k: [getattr(p, k).tolist() for p in self.perturbations] for k in ("mu", "sigma", "amplitude")
            },
        }


@dataclass(frozen=True)
class _Conditions:
    plant: DoublePendulumParameters
    parameters: dict[str, float]
    velocity_noise: float
    torque_noise: float
    delay_steps: int
    responsiveness: float
    perturbation: PerturbationProfile


def _draw(system: System, seed: int, i: int, config: CombinedConfig, bound: float) -> _Conditions:
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(CONDITIONS_KEY, i)))
    nominal = v2_parameters(system.name, bound)
    drawn = {}
    for name in MODEL_TESTS:  # drawn in the grid's order, applied in _APPLY_ORDER
        values = model_parameter_values(name, nominal)
        low, high = float(values[0]), float(values[-1])
        if name == "Ir":  # the grid's range starts at the nominal 0: its first fraction
            lo, hi = low, low + (high - low) * config.fraction
        else:  # the other ranges are centred on the nominal value
            centre, half = 0.5 * (low + high), 0.5 * (high - low) * config.fraction
            lo, hi = centre - half, centre + half
        drawn[name] = float(rng.uniform(lo, hi))
    plant = nominal
    for name in _APPLY_ORDER:
        plant = vary_parameter(plant, name, drawn[name])
    return _Conditions(
        plant=plant,
        parameters=drawn,
        velocity_noise=float(rng.uniform(*config.velocity_noise)),
        torque_noise=float(rng.uniform(*config.torque_noise)),
        delay_steps=int(rng.integers(config.delay_steps[0], config.delay_steps[1] + 1)),
        responsiveness=float(rng.uniform(*config.responsiveness)),
        perturbation=random_profile(rng),
    )


def combined_runs(system: System, *, seed: int = 0, config: CombinedConfig | None = None, bound: float = 6.0
                  ) -> list[tuple[_Conditions, Scenario]]:  # fmt: skip
    """The drawn conditions of every run and its scenario (robustness plant: actuation selection matrix)."""
    system.require_protocol(COMBINED)
    system.require_model(DOUBLE_PENDULUM)
    config = config if config is not None else CombinedConfig()
    dt = SimulationConfig().dt
    (active,) = system.actuated
    out = []
    for i in range(config.runs):
        c = _draw(system, seed, i, config, bound)
        torque_noise = [0.0, 0.0]
        torque_noise[active] = c.torque_noise
        dist = Disturbances(
            measurement_noise=(0.0, 0.0, c.velocity_noise, c.velocity_noise),
            torque_noise=(torque_noise[0], torque_noise[1]),
            responsiveness=c.responsiveness,
            delay=c.delay_steps * dt,
            delay_mode="posvel",
            perturbation=c.perturbation,
        )
        out.append((c, Scenario(plant=c.plant, actuation="selection", disturbances=dist, label=f"combined#{i}")))
    return out


def run_combined(
    controller: Any,
    system: System,
    *,
    seed: int = 0,
    config: CombinedConfig | None = None,
    bound: float = 6.0,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "auto",
) -> CombinedResult:
    """Run the combined-disturbance test on ``controller`` (all runs as one batch).

    Parameters
    ----------
    controller : object
        Batch or scalar controller (see `workbench.simulator.simulate`).
    system : System
        The acrobot or the pendubot.
    seed : int
        Seed of the conditions, the perturbation profiles and the noise.
    config : CombinedConfig, optional
        Default: 200 runs, a quarter of the grid's model ranges, velocity noise 0-0.1 rad/s, torque noise
        0-0.2 Nm, delay 0-3 steps (0-6 ms), responsiveness 0.9-1.1, one v2 perturbation profile per run.
    bound : float
        Plant torque limit on the actuated joint [Nm].
    progress : callable, optional
        ``progress(steps_done, n_steps)``.
    backend : {"auto", "c", "casadi"}
        The plant step's evaluation (see `workbench.simulator.simulate`).
    """
    system.require_model(DOUBLE_PENDULUM)
    config = config if config is not None else CombinedConfig()
    drawn = combined_runs(system, seed=seed, config=config, bound=bound)
    rollouts = simulate(controller, [s for _, s in drawn], config=SimulationConfig(), seed=seed, progress=progress,
                        backend=backend, seed_keys=[NOISE_KEY_OFFSET + i for i in range(len(drawn))])  # type: ignore[arg-type]  # fmt: skip
    ok = final_state_success(rollouts.x_final) & np.array([f is None for f in rollouts.failures])
    dt = SimulationConfig().dt
    runs = tuple(
        CombinedRun(
            index=i,
            parameters=c.parameters,
            velocity_noise=c.velocity_noise,
            torque_noise=c.torque_noise,
            delay=c.delay_steps * dt,
            responsiveness=c.responsiveness,
            success=bool(ok[i]),
            failure=rollouts.failures[i],
        )
        for i, (c, _) in enumerate(drawn)
    )
    return CombinedResult(system=system.name, seed=seed, config=config, runs=runs,
                          perturbations=tuple(c.perturbation for c, _ in drawn))  # fmt: skip
