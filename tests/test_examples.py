"""The example plug-ins in ``examples/``: they swing up, keep the contract, and their hand-written model is right."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench.models.systems import get_system
from workbench.simulator import SimulationConfig, simulate
from workbench.suites.v2.performance import performance_scenario, run_performance

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "energy_shaping.py"

#: Floors of the v2 performance score, 0.07 below the scores measured when the gains were chosen (pendubot
#: 0.535, acrobot 0.434): another CPU's last bits must not fail the test, a real regression must.
FLOORS = {"pendubot": 0.465, "acrobot": 0.365}
CLASSES = {
    "pendubot": ("EnergyShapingLQR", "EnergyShapingLQRBatch"),
    "acrobot": ("AcrobotEnergyShapingLQR", "AcrobotEnergyShapingLQRBatch"),
}


@pytest.fixture(scope="module")
def example():
    name = "_workbench_example_energy_shaping"
    spec = importlib.util.spec_from_file_location(name, EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while the file executes
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        del sys.modules[name]


@pytest.fixture(scope="module")
def performance(example):
    """Performance runs, one per (system, class name), shared by the tests."""
    cache = {}

    def run(system, name):
        if (system, name) not in cache:
            cache[system, name] = run_performance(getattr(example, name)(), get_system(system))
        return cache[system, name]

    return run


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_hand_written_model_matches_the_symbolic_one(example, system):
    """Energy, mass matrix and bias torques against workbench.models.double_pendulum.symbolic, the upright
    linearisation against
    workbench.controllers.lqr, at random states and with friction switched on."""
    from workbench.controllers.lqr import linearise
    from workbench.models.double_pendulum.symbolic import symbolic_dynamics

    dyn = symbolic_dynamics()
    params = wb.parameters(system).replace(b1=0.05, b2=-0.03, cf1=0.1, cf2=-0.2)
    p = params.vector()
    for x in np.random.default_rng(1).uniform([-7, -7, -10, -10], [7, 7, 10, 10], size=(20, 4)):
        kinetic, potential = dyn.energy(x, p)
        np.testing.assert_allclose(example.mechanical_energy(x, params), float(kinetic) + float(potential),
                                   rtol=0, atol=1e-10)  # fmt: skip
        m11, m12, m22 = example.mass_matrix(x[1], params)
        np.testing.assert_allclose([[m11, m12], [m12, m22]], np.array(dyn.mass_matrix(x[:2], p)), rtol=0, atol=1e-12)
        friction = params.vector()[10:12] * x[2:] + params.vector()[12:14] * np.arctan(100 * x[2:])
        expected = np.array(dyn.bias(x[:2], x[2:], p)).ravel() + friction
        np.testing.assert_allclose(example.bias_torques(x, params), expected, rtol=0, atol=1e-10)
    actuated = 0 if system == "pendubot" else 1
    A, B = example.upright_linearisation(wb.parameters(system), actuated)
    A_ref, B_ref = linearise(wb.parameters(system), np.array([np.pi, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(A, A_ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(B[:, 0], B_ref[:, actuated], rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
@pytest.mark.parametrize("form", [0, 1], ids=["scalar", "batch"])
def test_swings_up_and_balances(performance, system, form):
    criteria = performance(system, CLASSES[system][form]).criteria
    assert criteria.success == 1
    assert criteria.swingup_time < 3.0
    assert criteria.score > FLOORS[system]


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_the_batch_form_gives_the_scalar_trajectory(performance, system):
    scalar, batch = (performance(system, name).trajectory for name in CLASSES[system])
    np.testing.assert_allclose(batch.x, scalar.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(batch.u, scalar.u, rtol=0, atol=1e-9)


def test_a_batch_of_rollouts_equals_the_rollouts_run_alone(example):
    """Per-rollout run state: rows that catch at other times do not disturb each other."""
    starts = np.array([[0.0, 0.0, 0.0, 0.0], [np.pi - 0.2, 0.1, 0.0, 0.0], [0.5, -0.5, 1.0, 0.0]])
    config = SimulationConfig(t_final=2.0)
    scenarios = [performance_scenario(get_system("pendubot"))] * len(starts)
    together = simulate(example.EnergyShapingLQRBatch(), scenarios, config=config, x0=starts)
    for i, start in enumerate(starts):
        alone = simulate(example.EnergyShapingLQR(), scenarios[:1], config=config, x0=start[None])
        np.testing.assert_allclose(together.x[i], alone.x[0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
@pytest.mark.parametrize("form", [0, 1], ids=["scalar", "batch"])
def test_contract(example, system, form):
    """`workbench check`'s contract: shape, finite, torque limit, reset determinism, batch == scalar."""
    report = wb.check_controller(f"{EXAMPLE}:{CLASSES[system][form]}", system)
    assert report.passed, str(report)


def test_loads_as_a_plug_in_spec():
    ctrl = wb.make(f"{EXAMPLE}:EnergyShapingLQR", "pendubot")
    assert type(ctrl).__name__ == "EnergyShapingLQR"


def test_config_errors_say_what_was_expected(example):
    with pytest.raises(wb.ConfigError, match="release_cost"):
        example.EnergyShapingConfig(catch_cost=10.0, release_cost=5.0)
    with pytest.raises(wb.ConfigError, match="system"):
        example.EnergyShapingConfig(system="cartpole")
