"""EvolSAC: SNES on a toy objective, exact resume, batched population fitness, and the fine-tuning CLI."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench.controllers.evolsac import ActorLayout, ActorPopulation, PopulationController
from workbench.controllers.sac import MLPActor, load_actor, normalize_observation
from workbench.errors import ConfigError, DataFormatError
from workbench.models.systems import get_system
from workbench.training.evolsac import EvolSACConfig, PopulationFitness, SNESSearch, robust_conditions

#: The population's products equal the deployed actor's bit for bit only where the BLAS gives the same bits for
#: the same row whatever the batch's shape: OpenBLAS does (numpy's PyPI wheels ship it); MKL without its CNR mode
#: does not promise it.
same_bits_across_shapes = pytest.mark.skipif(
    "openblas" not in np.show_config(mode="dicts")["Build Dependencies"]["blas"]["name"].lower(),
    reason="numpy's BLAS is not OpenBLAS: bit equality across batch shapes is not promised",
)

ROOT = Path(__file__).resolve().parents[1]


def _actor(hidden=(16, 16), seed=0, system="acrobot", features="raw"):
    rng = np.random.default_rng(seed)
    sizes = [4 if features == "raw" else 6, *hidden, 1]
    weights = tuple(rng.normal(0, 1 / np.sqrt(i), (o, i)).astype(np.float32) for i, o in zip(sizes, sizes[1:]))
    biases = tuple(rng.normal(0, 0.1, o).astype(np.float32) for o in sizes[1:])
    return MLPActor(weights, biases, {"system": system, "torque": 3.0, "max_velocity": 50.0, "features": features})


def test_snes_improves_a_toy_objective():
    target = np.linspace(-1, 1, 10).astype(np.float32)

    def fitness(cands, centre, generation):
        return -np.sum((cands - target) ** 2, axis=1)

    search = SNESSearch(fitness, np.zeros(10), 0.5, popsize=20, seed=0)
    start = np.sum(target**2)
    for _ in range(60):
        search.step()
    assert np.sum((search.centre - target) ** 2) < 0.01 * start


def test_snes_resume_continues_the_same_run():
    def fitness(cands, centre, generation):
        return -np.sum((cands - 0.3) ** 2, axis=1) + 0.01 * generation

    straight = SNESSearch(fitness, np.zeros(6), 0.2, popsize=8, seed=3)
    for _ in range(6):
        straight_last = straight.step()
    first = SNESSearch(fitness, np.zeros(6), 0.2, popsize=8, seed=3)
    for _ in range(3):
        first.step()
    state = {k: v.copy() for k, v in first.state().items()}
    resumed = SNESSearch(fitness, np.zeros(6), 0.2, popsize=8, seed=3)
    resumed.load_state(state)
    for _ in range(3):
        last = resumed.step()
    assert resumed.generation == straight.generation == 6
    np.testing.assert_array_equal(resumed.centre, straight.centre)
    np.testing.assert_array_equal(resumed.stdev, straight.stdev)
    np.testing.assert_array_equal(last, straight_last)
    np.testing.assert_array_equal(resumed.state()["next_mu"], straight.state()["next_mu"])


def test_snes_checkpoint_holds_the_distribution_not_the_population(tmp_path):
    """The state is the next distribution and the generator: its size does not grow with the population."""

    def fitness(cands, centre, generation):
        return -np.sum((cands - 0.3) ** 2, axis=1)

    n = 67072  # the hidden-layer parameters of a [256, 256] actor
    search = SNESSearch(fitness, np.zeros(n), 0.0075, popsize=40, seed=0)
    search.step()
    state = search.state()
    assert set(state) == {"format", "next_mu", "next_sigma", "generation", "generator"}
    path = tmp_path / "checkpoint.npz"
    np.savez(path, **state)
    assert path.stat().st_size <= 2 * 4 * n + 10_000  # two float32 vectors and the generator: 0.54 MB, not 11.3


def test_snes_resumes_bit_for_bit_from_a_checkpoint_that_holds_the_population():
    """Format 1 (before the population was dropped): mu and sigma it was drawn from, values, evals."""

    def fitness(cands, centre, generation):
        return -np.sum((cands - 0.3) ** 2, axis=1) + 0.01 * generation

    straight = SNESSearch(fitness, np.zeros(6), 0.2, popsize=8, seed=3)
    for _ in range(5):
        straight_last = straight.step()
    first = SNESSearch(fitness, np.zeros(6), 0.2, popsize=8, seed=3)
    for _ in range(3):
        first.step()
    population = first._searcher.population
    legacy = {
        "mu": first.centre, "sigma": first.stdev, "values": population.values.numpy().copy(),
        "evals": population.evals.numpy().copy(), "generation": np.array(first.generation),
        "generator": first.problem.generator.get_state().numpy().copy(),
    }  # fmt: skip
    resumed = SNESSearch(fitness, np.zeros(6), 0.2, popsize=8, seed=3)
    resumed.load_state(legacy)
    for _ in range(2):
        last = resumed.step()
    np.testing.assert_array_equal(resumed.centre, straight.centre)
    np.testing.assert_array_equal(resumed.stdev, straight.stdev)
    np.testing.assert_array_equal(last, straight_last)
    with pytest.raises(ValueError, match="format 7"):
        resumed.load_state({**resumed.state(), "format": np.array(7)})
    with pytest.raises(ValueError, match="shape"):
        SNESSearch(fitness, np.zeros(5), 0.2, popsize=8, seed=3).load_state(resumed.state())


def test_layout_round_trip_and_the_papers_parameter_count():
    big = _actor((256, 256))
    layout = ActorLayout(big, "hidden")
    assert layout.size == 67_072  # latent_pi of [256, 256], as the paper
    assert ActorLayout(big, "all").size == big.n_parameters
    small = _actor()
    for which in ("hidden", "all"):
        lay = ActorLayout(small, which)
        back = lay.actor(lay.flatten())
        for w, w0 in zip(back.weights + back.biases, small.weights + small.biases, strict=True):
            np.testing.assert_array_equal(w, w0)
    with pytest.raises(ConfigError, match="shape"):
        ActorLayout(small).stacked(np.zeros((2, 3)))


@same_bits_across_shapes
@pytest.mark.parametrize("features", ["raw", "trig"])
def test_population_actions_and_the_papers_noise(features):
    actor = _actor(features=features)
    layout = ActorLayout(actor, "all")
    flat = np.stack([layout.flatten(), layout.flatten(_actor(seed=1, features=features))])
    pop = ActorPopulation(layout, flat, rows_per_candidate=3)
    x = np.random.default_rng(0).normal(0, 2, (6, 4))
    obs = normalize_observation(x, 50.0)
    pre = pop.preactivation(obs)
    np.testing.assert_array_equal(np.tanh(pre[:3]), actor(obs[:3]))  # the deployed actor's products, bit for bit
    np.testing.assert_array_equal(np.tanh(pre[3:]), _actor(seed=1, features=features)(obs[3:]))
    np.testing.assert_array_equal(pop.preactivation(obs[[1, 4]], np.array([1, 4])), pre[[1, 4]])
    ctrl = PopulationController(pop, "acrobot", action_noise=0.3, noise_seed=5, n_steps=10)
    ctrl.reset_batch(6)
    u = ctrl.get_control_output_batch(x, 0.004, np.arange(6))
    assert np.all(u[:, 0] == 0.0)
    eps = [np.random.default_rng(np.random.SeedSequence(5, spawn_key=(k,))).standard_normal(11)[2] for k in range(3)]
    expected = 3.0 * np.tanh(np.arctanh(np.tanh(pre.astype(float))) + 0.3 * np.tile(eps, 2))
    np.testing.assert_allclose(u[:, 1], expected, rtol=1e-6)
    with pytest.raises(ConfigError, match="drives 6 rollouts"):
        ctrl.reset_batch(5)


@same_bits_across_shapes
@pytest.mark.parametrize("objective, resample", [("performance", False), ("robust", False), ("robust", True)])
def test_batched_fitness_equals_the_candidate_alone(objective, resample):
    actor = _actor(seed=2)
    layout = ActorLayout(actor, "hidden")
    config = EvolSACConfig(system="acrobot", objective=objective, robust_conditions=3, action_noise=0.2,
                           resample_conditions=resample)  # fmt: skip
    fit = PopulationFitness(layout, config)
    rng = np.random.default_rng(0)
    flat = layout.flatten() + 0.05 * rng.standard_normal((4, layout.size)).astype(np.float32)
    together = fit.simulate(flat, generation=7)
    alone = fit.simulate(flat[2:3], generation=7)
    k = len(fit.scenarios)
    np.testing.assert_array_equal(alone.x, together.x[2 * k : 3 * k])
    np.testing.assert_array_equal(
        fit.evaluate(flat[2:3], generation=7).fitness, fit.evaluate(flat, generation=7).fitness[2:3]
    )
    threaded = PopulationFitness(layout, config, threads=2).simulate(flat, generation=7)  # two batches in threads
    np.testing.assert_array_equal(threaded.x, together.x)
    other = fit.simulate(flat[2:3], generation=8)  # another generation draws other action noise
    assert not np.array_equal(other.x, alone.x)
    if objective == "robust":
        return
    # without noise, the performance rollout is the deployed controller's, bit for bit (with one rollout per
    # candidate; with K the products run on K rows at once and may round differently)
    from workbench.controllers.sac import SACController
    from workbench.suites.v2.performance import run_performance

    quiet = fit.simulate(flat[2:3], generation=0, action_noise=0.0)
    deployed = run_performance(SACController(layout.actor(flat[2]), "acrobot"), get_system("acrobot")).trajectory
    np.testing.assert_array_equal(quiet.x[0], deployed.x)


def test_robust_conditions_are_a_fixed_stratified_sample():
    a = robust_conditions("pendubot", 12, seed=4)
    b = robust_conditions("pendubot", 12, seed=4)
    assert [i for i, _ in a] == [i for i, _ in b] and len({i for i, _ in a}) == 12
    tests = {s.label.split(":")[0] for _, s in a}
    assert tests == {"model", "measurement_noise", "torque_noise", "responsiveness", "delay", "perturbation"}
    assert [i for i, _ in robust_conditions("pendubot", 12, seed=5)] != [i for i, _ in a]
    # a fresh sample per generation (resample_conditions), the same for the same generation
    g3 = [i for i, _ in robust_conditions("pendubot", 12, seed=4, generation=3)]
    assert g3 == [i for i, _ in robust_conditions("pendubot", 12, seed=4, generation=3)]
    assert g3 != [i for i, _ in robust_conditions("pendubot", 12, seed=4, generation=4)] and g3 != [i for i, _ in a]
    fit = PopulationFitness(
        ActorLayout(_actor(seed=2), "hidden"),
        EvolSACConfig(system="pendubot", objective="robust", seed=4, resample_conditions=True),
    )
    assert fit.conditions(3)[0][1:] == g3 and fit.keys[1:] == [i for i, _ in a]
    fixed = PopulationFitness(ActorLayout(_actor(seed=2), "hidden"),
                              EvolSACConfig(system="pendubot", objective="robust", seed=4))  # fmt: skip
    assert fixed.conditions(3)[0][1:] == [i for i, _ in a]


def test_smoke_finetuning_through_the_cli(tmp_path):
    start = tmp_path / "start.npz"
    _actor(seed=4, system="pendubot").save(start)
    out = tmp_path / "evo"
    args = [sys.executable, "-m", "workbench.cli", "finetune", "evolsac", "--system", "pendubot", "--from",
            str(start), "--generations", "2", "--popsize", "4", "--out", str(out)]  # fmt: skip
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert len((out / "generations.csv").read_text().splitlines()) == 3
    from workbench.registry import bound_of

    config = json.loads((out / "config.json").read_text())
    assert config["plant_torque"] == bound_of("evolsac") == 3.0  # the fitness' plant is the leaderboard's
    best = load_actor(out / "best" / "actor.npz")
    assert best.metadata["finetuned"] == "evolsac" and best.metadata["system"] == "pendubot"
    again = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert again.returncode == 2 and "--resume" in again.stderr
    args[args.index("2")] = "3"
    resumed = subprocess.run([*args, "--resume"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert len((out / "generations.csv").read_text().splitlines()) == 4
    assert (out / "finetuning_curve.png").stat().st_size > 0
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"garbage")
    broken = subprocess.run([*args[:6], str(bad), "--out", str(tmp_path / "x")], capture_output=True, text=True,
                            cwd=ROOT, timeout=600)  # fmt: skip
    assert broken.returncode == 2 and "broken.npz" in broken.stderr


def test_ship_a_finetuning_run_and_load_it_as_a_controller(tmp_path, monkeypatch):
    from workbench.controllers import sac
    from workbench.training.evolsac import finetune_evolsac
    from workbench.training.shipping import ship_run

    run = tmp_path / "run"
    config = EvolSACConfig(system="pendubot", generations=1, popsize=2)
    finetune_evolsac(config, _actor(seed=6, system="pendubot"), run, progress_bar=False, log=None,
                     command="workbench finetune evolsac --system pendubot ...")  # fmt: skip
    dest = ship_run(run, "evolsac", root=tmp_path / "policies")
    assert dest == tmp_path / "policies" / "pendubot" / "evolsac"
    readme = (dest / "README.md").read_text()
    assert "workbench finetune evolsac --system pendubot ..." in readme and "seed 0" in readme
    assert "a SAC actor (`start_actor.npz`)" in readme
    monkeypatch.setattr(
        sac, "shipped_policy_path", lambda system, name: tmp_path / "policies" / system / name / "actor.npz"
    )
    ctrl = sac.shipped_evolsac(get_system("pendubot"))
    assert ctrl.get_control_output(np.zeros(4), 0.0).shape == (2,)
    with pytest.raises(ConfigError, match="config.json"):
        ship_run(tmp_path, "evolsac", root=tmp_path / "policies")
    with pytest.raises(ConfigError, match="cannot be shipped as 'sac'"):
        ship_run(run, "sac", root=tmp_path / "policies")
    with pytest.raises(ConfigError, match="evolsac-robust"):
        ship_run(run, "evolsca", root=tmp_path / "policies")
    (run / "start_actor.npz").unlink()  # a failed ship leaves nothing behind
    with pytest.raises(DataFormatError, match="start_actor.npz"):
        ship_run(run, "evolsac-robust", root=tmp_path / "policies")
    assert not (tmp_path / "policies" / "pendubot" / "evolsac-robust").exists()


def test_kept_centres_are_selected_on_the_full_protocols_and_shipped_by_generation(tmp_path, monkeypatch):
    """A run keeps every N-th centre; `finetune select` scores them as the leaderboard would (here checked
    against `run_performance` / `run_robustness` of the same actor); `ship --generation` ships that centre."""
    from workbench.controllers.sac import SACController
    from workbench.suites.v2.grid import run_robustness
    from workbench.suites.v2.performance import run_performance
    from workbench.training.evolsac import centre_path, finetune_evolsac
    from workbench.training.shipping import ship_run

    run = tmp_path / "run"
    config = EvolSACConfig(system="pendubot", generations=2, popsize=2)
    finetune_evolsac(config, _actor(hidden=(4, 4), seed=7, system="pendubot"), run, progress_bar=False, log=None,
                     command="workbench finetune evolsac ...", keep_every=1)  # fmt: skip
    assert sorted(p.name for p in (run / "centres").iterdir()) == ["g00000.npz", "g00001.npz"]
    assert load_actor(centre_path(run, 1)).metadata["generation"] == 1
    with pytest.raises(ConfigError, match="keep_every"):
        finetune_evolsac(config, None, tmp_path / "other", keep_every=-1)

    args = [sys.executable, "-m", "workbench.cli", "finetune", "select", str(run)]
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert proc.returncode == 0, proc.stderr
    assert "best final score: generation" in proc.stdout
    from workbench.training.runlog import read_rows

    rows = {int(r["generation"]): r for r in read_rows(run / "selection.csv")}
    assert set(rows) == {0, 1} and (run / "selection.png").stat().st_size > 0
    actor = load_actor(centre_path(run, 1))
    perf = run_performance(SACController(actor, "pendubot"), get_system("pendubot"), bound=3.0).criteria.score
    rob = run_robustness(SACController(actor, "pendubot"), get_system("pendubot"), bound=3.0).scores.overall
    assert rows[1]["performance"] == pytest.approx(perf, abs=1e-12)
    assert rows[1]["robustness"] == pytest.approx(rob, abs=1e-12)
    assert rows[1]["final"] == pytest.approx((perf + rob) / 2, abs=1e-12)
    again = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=900)  # nothing left to score
    assert again.returncode == 0 and len(read_rows(run / "selection.csv")) == len(rows)
    # a running fine-tuning rewrites best/actor.npz after the listing: the row is the generation read
    from workbench.training import selection

    stale = {7: run / "best" / "actor.npz"}
    monkeypatch.setattr(selection, "kept_centres", lambda _run: stale)
    assert [int(r["generation"]) for r in selection.select_centres(run)] == sorted(rows)
    monkeypatch.undo()
    # rows record their protocol; a file from before that is upgraded with the defaults it was scored with
    from workbench.training.runlog import append_row

    log = run / "selection.csv"
    assert {(r["seed"], r["plant_torque"]) for r in read_rows(log)} == {(0.0, 3.0)}
    lines = [line.split(",") for line in log.read_text().splitlines()]
    log.write_text("".join(",".join(cells[:1] + cells[3:]) + "\n" for cells in lines))
    assert "seed" not in log.read_text().splitlines()[0]
    assert [int(r["generation"]) for r in selection.select_centres(run)] == sorted(rows)  # nothing re-scored
    assert log.read_text().splitlines()[0].startswith("generation,seed,plant_torque,")
    other = {**rows[1], "seed": 0, "plant_torque": 6.0, "performance": 0.999}  # as if `--bound 6`
    append_row(log, selection.SELECTION_FIELDS, other)
    assert all(r["plant_torque"] == 3.0 for r in selection.select_centres(run))

    dest = ship_run(run, "evolsac", generation=1, root=tmp_path / "policies")
    assert load_actor(dest / "actor.npz").metadata["generation"] == 1
    readme = (dest / "README.md").read_text()
    assert "generation 1, chosen by its scores on the full protocols" in readme and "selection.csv" in readme
    assert f"(3 Nm plant, grid seed 0): performance / robustness / final | {rows[1]['performance']:.4f}" in readme
    with pytest.raises(ConfigError, match="kept: 0, 1"):
        ship_run(run, "evolsac", generation=5, root=tmp_path / "policies")
    bad = subprocess.run([sys.executable, "-m", "workbench.cli", "finetune", "select", str(tmp_path)],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)  # fmt: skip
    assert bad.returncode == 2 and "config.json" in bad.stderr
