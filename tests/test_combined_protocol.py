"""Our combined-disturbance test (workbench.suites.v2.combined)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench.controllers.baselines import tvlqr
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.errors import ConfigError
from workbench.models.systems import get_system
from workbench.suites.v2.combined import PROTOCOL, CombinedConfig, combined_runs, run_combined
from workbench.suites.v2.grid import MODEL_TESTS, model_parameter_values


def test_conditions_are_seeded_and_do_not_depend_on_the_number_of_runs() -> None:
    few = combined_runs(get_system("acrobot"), seed=3, config=CombinedConfig(runs=5))
    many = combined_runs(get_system("acrobot"), seed=3, config=CombinedConfig(runs=20))
    other = combined_runs(get_system("acrobot"), seed=4, config=CombinedConfig(runs=5))
    for (a, sa), (b, sb) in zip(few, many[:5], strict=True):
        assert a.parameters == b.parameters and sa.plant == sb.plant
        np.testing.assert_array_equal(a.perturbation.mu, b.perturbation.mu)
    assert few[0][0].parameters != other[0][0].parameters


def test_every_parameter_within_the_fraction_of_the_grid_range() -> None:
    config = CombinedConfig(runs=50)
    nominal = v2_parameters("pendubot")
    drawn = combined_runs(get_system("pendubot"), seed=0, config=config)
    for name in MODEL_TESTS:
        grid = model_parameter_values(name, nominal)
        width = grid[-1] - grid[0]
        values = np.array([c.parameters[name] for c, _ in drawn])
        lo, hi = (
            (grid[0], grid[0] + width / 4) if name == "Ir" else (np.mean(grid) - width / 8, np.mean(grid) + width / 8)
        )
        assert values.min() >= lo and values.max() <= hi, name
        assert values.max() - values.min() > 0.5 * (hi - lo), name  # spread over the range, not stuck
    plants = [s.plant for _, s in drawn]
    # m r products as drawn: r follows the varied mass
    np.testing.assert_allclose([p.m2 * p.r2 for p in plants], [c.parameters["m2r2"] for c, _ in drawn], rtol=1e-12)
    np.testing.assert_allclose([p.m1 * p.r1 for p in plants], [c.parameters["m1r1"] for c, _ in drawn], rtol=1e-12)
    dist = [s.disturbances for _, s in drawn]
    assert all(d.torque_noise[1] == 0.0 for d in dist)  # only the actuated joint of the pendubot
    assert all(0.0 <= d.delay <= 0.006 + 1e-12 and d.perturbation is not None for d in dist)
    assert all(0.9 <= d.responsiveness <= 1.1 and d.measurement_noise[:2] == (0.0, 0.0) for d in dist)


def test_the_combined_test_is_deterministic_on_one_machine() -> None:
    config = CombinedConfig(runs=8)
    a = run_combined(tvlqr(get_system("pendubot")), get_system("pendubot"), seed=1, config=config)
    b = run_combined(tvlqr(get_system("pendubot")), get_system("pendubot"), seed=1, config=config)
    assert a.to_json() == b.to_json()
    data = json.loads(a.dumps())
    assert data["protocol"] == PROTOCOL and len(data["runs"]) == 8
    assert data["success_fraction"] == sum(r["success"] for r in data["runs"]) / 8


@pytest.mark.parametrize(("system", "band"), [("acrobot", (0.0, 0.15)), ("pendubot", (0.3, 0.6))])
def test_tvlqr_success_fraction_in_its_band(system: str, band: tuple[float, float]) -> None:
    """Measured on this machine, seed 0: acrobot 0.03, pendubot 0.43 (a band, not an exact float: a chaotic run
    can flip on another CPU)."""
    fraction = run_combined(tvlqr(get_system(system)), get_system(system), seed=0).success_fraction
    assert band[0] <= fraction <= band[1]


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ConfigError):
        CombinedConfig(runs=0)
    with pytest.raises(ConfigError):
        CombinedConfig(delay_steps=(3, 1))
    with pytest.raises(ConfigError):
        CombinedConfig(fraction=1.5)


def test_cli_runs_the_combined_protocol(tmp_path: Path) -> None:
    out = tmp_path / "combined.json"
    args = ["robustness", "-s", "pendubot", "-c", "tvlqr", "--protocol", "combined", "--json", str(out)]
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", *args], capture_output=True, text=True,
                          env={**os.environ, "COLUMNS": "200"}, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "success fraction" in proc.stdout and "not official" in proc.stdout
    data = json.loads(out.read_text())
    assert data["protocol"] == PROTOCOL and len(data["runs"]) == 200
    bad = subprocess.run([sys.executable, "-m", "workbench.cli", *args[:5], "--protocol", "v3"], capture_output=True,
                         text=True, timeout=600)  # fmt: skip
    assert bad.returncode != 0 and "--protocol must be one of v2, combined" in bad.stderr
