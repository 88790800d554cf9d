"""The cart-pole's protocols (workbench.suites.cartpole.protocol), its registry entries, CSV, CLI and compare.

The controllers are this file's own (the registered model-based and learned entries are other modules'): a
zero force, an energy-pumping law with a cart-centring term (the contract test's subject), and a TVLQR along a
time-optimal swing-up under 90 % of the force bound (the one that swings up).
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench import registry
from workbench.errors import DataFormatError, UnknownSystemError, UnsupportedProtocolError
from workbench.models.systems import CARTPOLE, get_system
from workbench.registry import ControllerEntry, UnsupportedSystemError
from workbench.suites.cartpole.protocol import (
    FACTORS,
    ROBUSTNESS_VERSION,
    evaluation_samples,
    factor_values,
    grid_runs,
    run_cartpole_robustness,
    run_swingup,
    score_limit_reference,
    score_swingup,
    swingup_config,
    time_optimal_reference,
)
from workbench.trajectory import read_trajectory_csv, write_trajectory_csv

ROOT = Path(__file__).resolve().parents[1]


class ZeroForce:
    """Never pushes: the pole hangs for the whole run."""

    def reset(self) -> None:
        pass

    def get_control_output(self, x, t):
        return np.zeros(1)


class EnergyPump:
    """``u = clip(k (E* - E) sign(dtheta cos theta) - kp s - kd ds)``: pumps the pole's energy towards the
    upright's and keeps the cart near the origin (a scalar controller; it need not swing up in 3 s)."""

    def __init__(self, gain: float = 20.0, limit: float = 2.5) -> None:
        self.params = get_system("cartpole").nominal_parameters()
        self.gain, self.limit = gain, limit

    def reset(self) -> None:
        pass

    def get_control_output(self, x, t):
        p = self.params
        s, theta, ds, dtheta = x
        energy = 0.5 * (p.Ic + p.mp * p.lc**2) * dtheta**2 - p.mp * p.g * p.lc * math.cos(theta)
        pump = self.gain * (p.mp * p.g * p.lc - energy) * np.sign(dtheta * math.cos(theta) + 1e-12)
        return np.clip([pump - 1.0 * s - 0.5 * ds], -self.limit, self.limit)


class ReferenceTVLQR:
    """``u = clip(u_ref - K (x - x_ref))`` along a time-optimal swing-up under 2.25 N (a batch controller)."""

    def __init__(self) -> None:
        from scipy.linalg import solve_discrete_are

        from workbench.controllers.min_time import (
            CartPoleMinTimeConfig,
            MinTimeConfig,
            cartpole_min_time,
            cartpole_rhs,
            sample_solution,
        )
        from workbench.controllers.tvlqr import riccati_gains
        from workbench.models.cartpole import cartpole_symbolic

        p, sym, dt, n = get_system("cartpole").nominal_parameters(), cartpole_symbolic(), 0.01, 300
        solver = MinTimeConfig(intervals=120, time_bounds=(0.2, 10.0))
        ref = cartpole_min_time(p, CartPoleMinTimeConfig(force_limit=0.9 * p.force_limit, pumps=(3,), solver=solver))
        t = np.arange(n + 1) * dt
        self.x_ref = sample_solution(ref, cartpole_rhs(p), t)
        h = ref.T / ref.u.shape[0]
        self.u_ref = np.array([ref.u[min(int(tk // h), ref.u.shape[0] - 1), 0] if tk < ref.T else 0.0 for tk in t])
        jac = [sym.rk4_jacobians(self.x_ref[k], [self.u_ref[k]], p.vector(), dt) for k in range(n)]
        A, B = np.array([np.array(a) for a, _ in jac]), np.array([np.array(b) for _, b in jac])
        Q, R = np.diag([10.0, 10.0, 1.0, 1.0]), np.array([[0.1]])
        K, S = riccati_gains(A, B, Q, R, solve_discrete_are(A[-1], B[-1], Q, R))
        self.K = np.concatenate([K, K[-1:]])
        self.dt, self.limit = dt, p.force_limit

    def reset_batch(self, n: int) -> None:
        pass

    def get_control_output_batch(self, x, t, index):
        k = min(round(t / self.dt), self.u_ref.size - 1)
        u = self.u_ref[k] - (x - self.x_ref[k]) @ self.K[k][0]
        return np.clip(u, -self.limit, self.limit)[:, None]


@pytest.fixture(scope="module")
def tvlqr():
    return ReferenceTVLQR()


# -- the swing-up protocol -------------------------------------------------------------------------------------
def test_zero_force_never_swings_up():
    result = run_swingup(ZeroForce())
    assert result.swingup_time == math.inf and not result.success  # the score's inf (no swing-up)
    traj = result.trajectory
    assert len(traj) == 301 and traj.x.shape == (301, 4) and traj.u.shape == (301, 1)
    np.testing.assert_allclose(traj.t[-1], 3.0, atol=1e-9)  # the state at T is a row
    np.testing.assert_allclose(result.times, np.arange(61) * 0.05)
    np.testing.assert_array_equal(result.states, 0.0)  # hanging at rest stays at rest
    np.testing.assert_allclose(result.tip_distance, 2.0)  # tip at (0, -L), the upright tip at (0, L)
    assert result.to_json()["swingup_time"] is None and json.dumps(result.to_json())
    assert wb.score(ZeroForce(), "cartpole").swingup_time == math.inf


def test_a_tvlqr_swings_up_and_stays_above_the_time_optimal_score(tvlqr):
    result = wb.score(tvlqr, "cartpole")
    assert result.success and result.trajectory.failure is None
    reference, t_star = time_optimal_reference()
    # the time-optimal swing-up's own score on the default plant (README: T* 1.615 s, score 1.45 s); the
    # solver's tolerance moves T* in its last digits and the grid score by at most one 0.05 s step
    assert t_star == pytest.approx(1.615, abs=0.005)
    assert reference.swingup_time == pytest.approx(1.45, abs=0.051)
    # under 90 % of the force the tracked swing-up is slower than the bound, and far inside the horizon
    assert reference.swingup_time < result.swingup_time < 2.0
    assert result.tip_distance[-1] < 0.01 and abs(result.states[-1, 0]) < 0.01
    # the score is the protocol's on the sampled states: every later sample inside the 0.1 m ball
    k = int(np.flatnonzero(result.times == result.swingup_time)[0])
    assert (result.tip_distance[k:] < 0.1).all() and result.tip_distance[k - 1] >= 0.1


def test_a_short_or_failed_run_scores_inf(tvlqr):
    full = run_swingup(tvlqr).trajectory
    short = wb.Trajectory(t=full.t[:200], x=full.x[:200], u=full.u[:200])  # ends at 1.99 s
    assert evaluation_samples(short)[0][-1] == pytest.approx(1.95)
    assert score_swingup(short, get_system("cartpole").nominal_parameters()).swingup_time == math.inf
    failed = wb.Trajectory(t=full.t, x=full.x, u=full.u, failure="controller raised")
    assert score_swingup(failed, get_system("cartpole").nominal_parameters()).swingup_time == math.inf
    with pytest.raises(DataFormatError, match=r"states \(N >= 2, 4\)"):
        evaluation_samples(wb.Trajectory(t=full.t, x=full.x[:, :2], u=full.u))
    with pytest.raises(UnsupportedProtocolError, match="cartpole-swingup"):
        swingup_config(get_system("acrobot"))


def test_csv_round_trip_and_the_cli(tvlqr, tmp_path):
    result = run_swingup(tvlqr)
    path = write_trajectory_csv(result.trajectory, tmp_path / "swingup.csv", model=CARTPOLE)
    assert path.read_text().splitlines()[0] == "time,s,theta,ds,dtheta,force"
    back = read_trajectory_csv(path, n_rows=None, model=CARTPOLE)
    np.testing.assert_array_equal(back.x, result.trajectory.x)
    np.testing.assert_array_equal(back.u, result.trajectory.u)
    assert wb.score(back, "cartpole").swingup_time == result.swingup_time
    assert list(result.trajectory.to_frame(CARTPOLE).columns) == ["time", "s", "theta", "ds", "dtheta", "force"]
    with pytest.raises(DataFormatError, match="pass the plant model"):
        write_trajectory_csv(result.trajectory, tmp_path / "wrong.csv")  # the double pendulum's columns
    spec = f"{Path(__file__)}:ReferenceTVLQR"
    csv, plot = tmp_path / "cli.csv", tmp_path / "cli.png"
    cli = [sys.executable, "-m", "workbench.cli"]
    sim = subprocess.run([*cli, "simulate", "-s", "cartpole", "-c", spec, "--csv", str(csv), "--plot", str(plot),
                          "--json"], capture_output=True, text=True, cwd=ROOT, timeout=600)  # fmt: skip
    assert sim.returncode == 0, sim.stderr
    assert json.loads(sim.stdout)["swingup_time"] == result.swingup_time and plot.stat().st_size > 10_000
    scored = subprocess.run([*cli, "score", str(csv), "-s", "cartpole", "--json"], capture_output=True, text=True,
                            cwd=ROOT, timeout=600)  # fmt: skip
    assert scored.returncode == 0, scored.stderr
    assert json.loads(scored.stdout) == json.loads(sim.stdout)


# -- our robustness grid ---------------------------------------------------------------------------------------
def test_the_grid_varies_one_factor_at_a_time():
    runs = grid_runs()
    nominal = get_system("cartpole").nominal_parameters()
    assert len(runs) == 5 * 7 + 2 * 7 * 3 + 7
    assert [r.test for r in runs[:7]] == ["cart_mass"] * 7 and len(factor_values("delay")) == 7
    longest = [r for r in runs if r.test == "pole_length"][-1].scenario.plant
    assert (longest.L, longest.lc) == pytest.approx((1.3 * nominal.L, 1.3 * nominal.lc))
    assert longest.Ic == pytest.approx(1.69 * nominal.Ic) and longest.mp == nominal.mp
    delays = [r.scenario.disturbances.delay for r in runs if r.test == "delay"]
    assert [int(d / 0.01) for d in delays] == list(range(7))  # k steps exactly, as the simulator counts them
    noisy = [r for r in runs if r.test == "force_noise"]
    assert noisy[-1].scenario.disturbances.torque_noise == (1.2,) and noisy[-1].repetition == 2


def test_robustness_grid_scores_and_determinism(tvlqr):
    result = run_cartpole_robustness(tvlqr, seed=3)
    scores = result.scores
    assert list(scores) == [*FACTORS, "overall"] and len(result.runs) == 84
    assert all(0.0 <= v <= 1.0 for v in scores.values())
    assert scores["overall"] == pytest.approx(np.mean([scores[f] for f in FACTORS]))
    nominal = [r for r in result.runs if r.value == (1.0 if r.factor.endswith(("mass", "length")) else 0.0)]
    assert nominal and all(r.success for r in nominal)  # every nominal point of a factor swings up
    assert all(r.swingup_time is None or 0 < r.swingup_time <= 3.0 for r in result.runs)
    again = wb.robustness(tvlqr, "cartpole", seed=3)
    assert again.runs == result.runs  # same seed, same machine: bit for bit
    part = run_cartpole_robustness(tvlqr, seed=3, factors=("force_noise",))
    assert part.runs == tuple(r for r in result.runs if r.factor == "force_noise")  # batching-independent noise
    assert math.isnan(part.scores["delay"]) and part.overall == scores["force_noise"]
    assert json.loads(result.dumps())["protocol"] == ROBUSTNESS_VERSION


class FailsLate:
    """Pushes, then raises after 1 s: every rollout fails (and no run scores)."""

    def reset(self) -> None:
        pass

    def get_control_output(self, x, t):
        if t > 1.0:
            raise RuntimeError("lost the encoder")
        return np.ones(1)


def test_a_failing_controller_fails_every_run():
    result = run_cartpole_robustness(FailsLate(), factors=("delay",))
    assert len(result.runs) == 7 and not any(r.success for r in result.runs)
    assert all("lost the encoder" in r.failure for r in result.runs) and result.scores["delay"] == 0.0
    single = run_swingup(FailsLate())
    assert single.swingup_time == math.inf and "lost the encoder" in single.as_dict()["failure"]


# -- registry, contract, errors --------------------------------------------------------------------------------
def test_check_controller_on_the_cartpole():
    from workbench.check import check_controller

    report = check_controller(EnergyPump(), "cartpole")
    assert report.passed, str(report)
    assert "(1,) on 50 states" in str(report) and "N" in str(report)
    over = check_controller(EnergyPump(limit=3.0), "cartpole")
    assert [i.name for i in over.failures] == ["torque limit"] and "2.5 N" in str(over)


def test_a_policy_file_is_a_cartpole_spec(tmp_path):
    """An exported actor (.npz) runs on the cart-pole as `workbench.controllers.cartpole_policy.CartPolePolicy`."""
    from workbench.check import check_controller
    from workbench.controllers.cartpole_policy import CartPolePolicy
    from workbench.controllers.sac import MLPActor

    rng = np.random.default_rng(0)
    shapes = [(8, 5), (1, 8)]
    weights = tuple(rng.normal(0, 0.5, s).astype(np.float32) for s in shapes)
    biases = tuple(np.zeros(s[0], np.float32) for s in shapes)
    actor = MLPActor(weights, biases, {"system": "cartpole", "force": 2.5, "inputs": 5})
    path = str(actor.save(tmp_path / "actor.npz"))
    assert isinstance(wb.make(path, "cartpole"), CartPolePolicy)
    assert check_controller(path, "cartpole").passed
    with pytest.raises(DataFormatError, match="gone.npz"):
        wb.make(str(tmp_path / "gone.npz"), "cartpole")


def test_an_entry_for_another_system_is_a_typed_error(monkeypatch):
    with pytest.raises(UnsupportedSystemError, match="'tvlqr' is defined for acrobot, pendubot, not the cartpole; "
                                                     "registered controllers for the cartpole: "):  # fmt: skip
        wb.make("tvlqr", "cartpole")
    with pytest.raises(UnknownSystemError, match="known systems: acrobot, pendubot, cartpole"):
        registry.register("x-new", "workbench.controllers.factories:lqr", systems=("cartpol",))
    assert "x-new" not in registry.names()
    entry = ControllerEntry(name="x-cartpole-missing", entry_point="workbench.controllers.factories:lqr",
                            systems=("cartpole",),
                            data_files=("controllers/data/cartpole/no-such-policy.npz",))  # fmt: skip
    monkeypatch.setitem(registry._REGISTRY, entry.name, entry)
    assert "x-cartpole-missing" in registry.names("cartpole") and "x-cartpole-missing" not in registry.names("acrobot")
    assert registry.missing_files(entry.name) == entry.data_files
    with pytest.raises(DataFormatError, match="no-such-policy.npz, which is not there"):
        wb.make(entry.name, "cartpole")


def test_compare_cartpole(tvlqr, tmp_path, monkeypatch):
    """Through the CLI on a plug-in, then through the API with an entry whose policy file is missing."""
    spec = f"{Path(__file__)}:ReferenceTVLQR"
    cli = [sys.executable, "-m", "workbench.cli", "compare", "-s", "cartpole", "--no-registered", "-c", spec,
           "--seeds", "0-1", "--out", str(tmp_path)]  # fmt: skip
    proc = subprocess.run(cli, capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert proc.returncode == 0, proc.stderr
    base = tmp_path / "cartpole"
    board = __import__("pandas").read_csv(base / "leaderboard.csv")
    assert list(board["Controller"]) == ["time-optimal limit", registry.label(spec)]  # the limit ranks first
    row = board.iloc[1]
    expected = run_swingup(tvlqr).swingup_time
    assert row["Swing-up Time [s]"] == expected and row["Status"] == "ok" and row["Seeds"] == "0 1"
    assert 0.0 <= row["Overall Robustness"] <= 1.0 and row["Bound [N]"] == 2.5
    assert board.iloc[0]["Source"] == "reference" and board.iloc[0]["Swing-up Time [s]"] == pytest.approx(
        1.45, abs=0.051
    )
    folders = [p for p in base.iterdir() if p.is_dir() and p.name != "cache"]
    entry_folder = next(p for p in folders if p.name.endswith("ReferenceTVLQR"))
    for name in ("trajectory.csv.gz", "timeseries.png", "robustness.png", "swingup.gif"):
        assert (entry_folder / name).is_file(), name
    assert len(list(base.glob("*/swingup.gif"))) == 1  # the best entry's only
    # the API: a second call reuses every cached part; an entry whose file is missing is skipped with a note
    entry = ControllerEntry(name="x-cartpole-missing", entry_point="workbench.controllers.factories:lqr",
                            systems=("cartpole",),
                            data_files=("controllers/data/cartpole/no-such-policy.npz",))  # fmt: skip
    monkeypatch.setitem(registry._REGISTRY, entry.name, entry)
    result = wb.compare([spec, entry.name], "cartpole", out=tmp_path, seeds=(0, 1))
    assert registry.label(spec) in result.reused and "time-optimal limit" in result.reused and not result.computed
    assert result.notes == ("x-cartpole-missing: skipped (controllers/data/cartpole/no-such-policy.npz not there yet)",)
    frame = result.to_frame()
    skipped = frame[frame["Controller"] == entry.name].iloc[0]
    assert skipped["Status"].startswith("skipped: ") and skipped["Rank"] == 3
    markdown = result.leaderboard_md.read_text()
    assert "Left out" in markdown
    table = [line for line in markdown.splitlines() if line.startswith("|")]
    assert len(table) == 2 + 3 and len({line.count("|") for line in table}) == 1  # one cell per column


def test_score_limit_is_a_run_of_the_protocol_and_beats_the_time_optimal_swingups_score():
    """The limit of the score: its forces replayed open loop through the simulator score what the search
    found (1.40 s on the default plant; one 0.05 s step of tolerance across machines), below the score of the
    time-optimal swing-up to the upright at rest (1.45 s), with the ball's margin kept."""
    result, limit = score_limit_reference()
    assert result.success and result.swingup_time == pytest.approx(limit.score, abs=1e-9)
    assert limit.score < limit.t_star_score and limit.t_star == pytest.approx(1.615, abs=0.005)
    assert limit.score == pytest.approx(1.40, abs=0.051)
    k = int(np.flatnonzero(np.isclose(result.times, result.swingup_time))[0])
    assert (result.tip_distance[k:] < 0.1 - 5e-4).all()
    assert np.abs(limit.u).max() <= 2.5 + 1e-6
    assert "feasible" in limit.attempts.values() and any(v != "feasible" for v in limit.attempts.values())
