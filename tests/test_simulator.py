"""The batched simulator: reproduction of the published run, per-step order, disturbances, failures, seeds."""

import numpy as np
import pytest

from workbench.controllers.base import BatchControllerBase
from workbench.controllers.official import ref_ilqr_riccati
from workbench.errors import ConfigError
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import get_system
from workbench.perturbations import PerturbationProfile
from workbench.scores import performance_criteria
from workbench.simulator import Disturbances, Scenario, SimulationConfig, simulate, time_grid
from workbench.suites.v2.performance import performance_scenario, run_performance
from workbench.trajectory import read_trajectory_csv, write_trajectory_csv

PENDU = v2_parameters("pendubot")


class Constant(BatchControllerBase):
    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def get_control_output_batch(self, x, t, index):
        return np.tile(self.u, (len(index), 1))


class Recorder:
    """Scalar controller that records what it measures."""

    def __init__(self, u=(0.0, 0.0)):
        self.u = np.asarray(u, dtype=float)
        self.seen = []

    def reset(self):
        self.seen = []

    def get_control_output(self, x, t):
        self.seen.append((t, x.copy()))
        return self.u


def test_time_grid_is_the_accumulated_float_loop():
    times, t_end = time_grid(SimulationConfig())
    assert len(times) == 5000
    assert t_end == 10.000000000000009
    assert times[-1] == 9.998000000000008
    lag = np.array([int(t / 0.002) for t in times]) - np.arange(5000)
    assert set(np.flatnonzero(lag == -1)) == set(range(1007, 4986))  # the official one-sample lag
    assert (lag[:1007] == 0).all() and (lag[4986:] == 0).all()


def test_reproduces_the_published_pendubot_riccati_simulation_to_1e8(data_dir):
    published = read_trajectory_csv(data_dir / "pendubot_riccati_sim.csv.gz")
    result = run_performance(ref_ilqr_riccati(get_system("pendubot")), get_system("pendubot"))
    traj = result.trajectory
    assert traj.failure is None
    np.testing.assert_array_equal(traj.t, published.t)
    np.testing.assert_allclose(traj.x, published.x, rtol=0, atol=1e-8)
    np.testing.assert_allclose(traj.u, published.u, rtol=0, atol=1e-8)
    assert result.criteria.score == pytest.approx(0.5360782661781311, abs=1e-9)


def test_csv_round_trip(tmp_path):
    traj = run_performance(ref_ilqr_riccati(get_system("pendubot")), get_system("pendubot")).trajectory
    path = write_trajectory_csv(traj, tmp_path / "t.csv")
    back = read_trajectory_csv(path)
    np.testing.assert_array_equal(back.x, traj.x)
    np.testing.assert_array_equal(back.u, traj.u)
    header = path.read_text().splitlines()[0]
    assert header == "time,pos_meas1,pos_meas2,vel_meas1,vel_meas2,tau_con1,tau_con2"
    assert performance_criteria(back) == performance_criteria(traj)


def _scenarios():
    base = PENDU
    return [
        Scenario(plant=base, actuation="selection"),
        Scenario(plant=base.replace(m2=0.7), actuation="selection"),
        Scenario(plant=base, actuation="selection", disturbances=Disturbances(measurement_noise=(0, 0, 0.1, 0.1))),
        Scenario(plant=base, actuation="selection", disturbances=Disturbances(torque_noise=(0.3, 0.0))),
        Scenario(plant=base, actuation="selection", disturbances=Disturbances(delay=0.01)),
        Scenario(plant=base, actuation="selection", disturbances=Disturbances(responsiveness=0.7)),
    ]


def test_a_batch_equals_its_rollouts_run_alone_and_both_backends_agree():
    scen = _scenarios()
    batch = simulate(ref_ilqr_riccati(get_system("pendubot")), scen, seed=7)
    for i, s in enumerate(scen):
        alone = simulate(ref_ilqr_riccati(get_system("pendubot")), [s], seed=7, seed_keys=[i])
        np.testing.assert_array_equal(alone.x[0], batch.x[i])
        np.testing.assert_array_equal(alone.u[0], batch.u[i])
    vm = simulate(ref_ilqr_riccati(get_system("pendubot")), scen[:2], seed=7, backend="casadi")
    np.testing.assert_allclose(vm.x, batch.x[:2], rtol=0, atol=1e-9)


def test_per_rollout_initial_states_equal_rollouts_started_alone():
    scen = _scenarios()[:3]
    starts = np.array([[0.1, -0.2, 0.5, 0.0], [np.pi, 0.05, 0.0, -1.0], [3.0, 0.3, 0.2, 0.1]])
    config = SimulationConfig(t_final=1.0)
    batch = simulate(ref_ilqr_riccati(get_system("pendubot")), scen, config=config, seed=7, x0=starts)
    for i, s in enumerate(scen):
        own = SimulationConfig(t_final=1.0, x0=tuple(starts[i]))
        alone = simulate(ref_ilqr_riccati(get_system("pendubot")), [s], config=own, seed=7, seed_keys=[i])
        np.testing.assert_array_equal(alone.x[0], batch.x[i])
        np.testing.assert_array_equal(alone.u[0], batch.u[i])
    with pytest.raises(ConfigError, match=r"x0 must be a finite array of shape \(3, 4\)"):
        simulate(Constant((0.0, 0.0)), scen, config=config, x0=starts[:2])
    with pytest.raises(ConfigError, match="x0 must be a finite"):
        simulate(Constant((0.0, 0.0)), scen, config=config, x0=np.full((3, 4), np.nan))


def test_same_seed_same_bits_other_seed_other_noise():
    scen = _scenarios()[2:4]
    a = simulate(ref_ilqr_riccati(get_system("pendubot")), scen, seed=3)
    b = simulate(ref_ilqr_riccati(get_system("pendubot")), scen, seed=3)
    c = simulate(ref_ilqr_riccati(get_system("pendubot")), scen, seed=4)
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)


def test_measurement_delay_reads_the_recorded_true_states():
    cfg = SimulationConfig(t_final=0.05)
    plant = PENDU.replace(torque_limit=(6.0, 6.0))
    for mode in ("posvel", "vel"):
        rec = Recorder(u=(0.4, -0.2))
        scen = Scenario(plant=plant, disturbances=Disturbances(delay=0.006, delay_mode=mode))
        truth = simulate(Constant([0.4, -0.2]), Scenario(plant=plant), config=cfg)
        # scalar controllers are deep-copied per rollout: record through a shared list
        seen = []
        rec.get_control_output = lambda x, t, _s=seen: (_s.append(x.copy()), np.array([0.4, -0.2]))[1]
        simulate(rec, scen, config=cfg)
        seen = np.array(seen)
        for s in range(len(seen)):
            delayed = truth.x[0][max(s - 3, 0)]
            expected = delayed if mode == "posvel" else np.r_[truth.x[0][s][:2], delayed[2:]]
            np.testing.assert_array_equal(seen[s], expected)


def test_responsiveness_acts_on_the_last_applied_torque_before_the_clip():
    cfg = SimulationConfig(t_final=0.01)
    plant = PENDU.replace(torque_limit=(6.0, 6.0))
    r = simulate(Constant([4.0, 8.0]), Scenario(plant=plant, disturbances=Disturbances(responsiveness=0.5)), config=cfg)
    u = r.u[0]
    np.testing.assert_allclose(u[:3, 0], [2.0, 3.0, 3.5])
    np.testing.assert_allclose(u[:3, 1], [4.0, 6.0, 6.0])  # 4 + 0.5 * (8 - 4) = 6, then clipped at 6


def _pulses(amplitude_passive):
    return PerturbationProfile(mu=[[0.5], [0.5]], sigma=[[0.05], [0.05]], amplitude=[[3.0], [amplitude_passive]])


def _run_pulses(actuation, amplitude_passive=2.0):
    scenario = Scenario(
        plant=PENDU, actuation=actuation, disturbances=Disturbances(perturbation=_pulses(amplitude_passive))
    )
    return simulate(Constant([9.0, 9.0]), scenario, config=SimulationConfig(t_final=1.0))


def test_passive_torque_is_clipped_and_perturbation_comes_after_the_clip():
    full, sel = _run_pulses("full"), _run_pulses("selection")
    k = 250  # t = 0.5 s, the pulse centre
    np.testing.assert_allclose(full.u[0][k], [6.0 + 3.0, 0.0 + 2.0], atol=1e-12)
    np.testing.assert_array_equal(sel.u[0], full.u[0])  # the record holds the perturbation either way
    # with the selection matrix the passive joint's perturbation has no effect on the motion
    np.testing.assert_array_equal(_run_pulses("selection", amplitude_passive=1e-300).x, sel.x)
    assert not np.allclose(full.x, sel.x)


def test_failures_are_recorded_and_the_batch_goes_on():
    class Flaky(BatchControllerBase):
        def get_control_output_batch(self, x, t, index):
            u = np.zeros((len(index), 2))
            u[index == 1] = np.nan if t > 0.1 else 0.0
            if t > 0.2 and (index == 2).any():
                return np.zeros((len(index), 3))  # wrong shape fails the rows of this call
            return u

    scen = [Scenario(plant=PENDU)] * 3
    r = simulate(Flaky(), scen, config=SimulationConfig(t_final=0.5))
    assert r.failures[0] is not None and "shape" in r.failures[0]  # failed together with row 2
    assert "non-finite" in r.failures[1] and "t=0.1" in r.failures[1]
    assert "shape" in r.failures[2]
    assert np.isnan(r.x_final).all()

    class Raises:
        def reset(self):
            pass

        def get_control_output(self, x, t):
            if x[2] != 0.0:
                raise RuntimeError("saw a moving pendulum")
            return np.zeros(2)

    scen = [Scenario(plant=PENDU), Scenario(plant=PENDU, disturbances=Disturbances(measurement_noise=(0, 0, 1, 1)))]
    r = simulate(Raises(), scen, config=SimulationConfig(t_final=0.5))
    assert r.failures[0] is None and np.isfinite(r.x_final[0]).all()
    assert "RuntimeError: saw a moving pendulum" in r.failures[1]


def test_not_a_controller():
    from workbench.errors import ConfigError

    with pytest.raises(ConfigError, match="get_control_output"):
        simulate(object(), performance_scenario(get_system("pendubot")))


def test_euler_step_and_process_noise():
    cfg = SimulationConfig(t_final=0.002, integrator="euler", x0=(0.3, 0.1, 0.0, 0.0))
    from workbench.models.double_pendulum.symbolic import symbolic_dynamics

    r = simulate(Constant([1.0, 0.0]), Scenario(plant=PENDU), config=cfg)
    x0 = np.array(cfg.x0)
    expected = x0 + 0.002 * np.array(symbolic_dynamics().rhs(x0, [1.0, 0.0], PENDU.vector())).ravel()
    np.testing.assert_allclose(r.x_final[0], expected, rtol=1e-14)
    noisy = simulate(Constant([1.0, 0.0]), Scenario(plant=PENDU, disturbances=Disturbances(process_noise=(1e-3,) * 4)),
                     config=cfg)  # fmt: skip
    assert 0 < np.abs(noisy.x_final[0] - expected).max() < 1e-2


def test_reset_determinism_of_a_stateful_controller():
    ctrl = ref_ilqr_riccati(get_system("pendubot"))
    a = simulate(ctrl, performance_scenario(get_system("pendubot")))
    b = simulate(ctrl, performance_scenario(get_system("pendubot")))
    np.testing.assert_array_equal(a.x, b.x)
