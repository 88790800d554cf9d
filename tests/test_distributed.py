"""The robustness grid on a real Ray cluster on 127.0.0.1 (started and stopped here, by its pid): the same
results as the local backend bit for bit whatever the chunks, a killed worker retried, failures as locally."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from workbench.comparison import compare
from workbench.distributed import ClusterError, RayBackend, ray_session, run_robustness_ray, submit_grid
from workbench.errors import ConfigError, UnknownControllerError
from workbench.models.systems import get_system
from workbench.registry import make
from workbench.suites.v2.grid import run_robustness

TESTS = ("responsiveness", "delay", "perturbation")  # 92 runs: short, and every kind of disturbance but noise

PLUGINS = """
import os, time
import numpy as np

class PD:
    '''A scalar numpy controller (one copy per rollout): holds the shoulder near the hanging state.'''
    def reset(self):
        pass
    def get_control_output(self, x, t):
        return np.array([np.clip(-3.0 * x[0] - 0.3 * x[2] + 0.5 * np.sin(7 * t), -6, 6), 0.0])

class Flaky(PD):
    '''Raises in the runs whose measured elbow angle goes past 0.5 rad: a failure inside some runs.'''
    def get_control_output(self, x, t):
        if abs(x[1]) > 0.5:
            raise RuntimeError("elbow out of range")
        return super().get_control_output(x, t)

class Sleepy(PD):
    '''The call that claims the pid file (one in the whole cluster) writes its worker's pid and waits to be killed.'''
    def get_control_output(self, x, t):
        flag = os.environ["WB_TEST_PID_FILE"]
        try:
            os.close(os.open(flag + ".claim", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return super().get_control_output(x, t)
        with open(flag + ".tmp", "w") as f:
            f.write(str(os.getpid()))
        os.replace(flag + ".tmp", flag)
        time.sleep(120)
        return super().get_control_output(x, t)
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """`ray start --head` on 127.0.0.1 with its own temp dir, two CPUs; stopped by its pid at the end."""
    port = _free_port()
    temp = Path(f"/tmp/wbray-{os.getpid()}")  # Ray's socket paths must stay short
    pid_file = tmp_path_factory.mktemp("ray") / "worker.pid"
    # the head, its workers and the drivers run without a token: RAY_AUTH_MODE=disabled for the whole test process
    # (tests/conftest.py; Ray reads it once per process, and `ray start` aborts without a token otherwise)
    env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "WB_TEST_PID_FILE": str(pid_file)}
    ray_cli = str(Path(sys.executable).with_name("ray"))
    head = subprocess.Popen(
        [ray_cli, "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}",
         f"--temp-dir={temp}", "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    address = f"127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            if time.monotonic() > deadline or head.poll() is not None:
                head.kill()
                pytest.fail("the Ray head did not start")
            time.sleep(0.5)
    os.environ["WB_TEST_PID_FILE"] = str(pid_file)
    try:
        with ray_session(RayBackend(address=address)):
            yield address, pid_file
    finally:
        head.send_signal(signal.SIGTERM)  # `ray start --block` stops the processes it started
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            head.kill()
        shutil.rmtree(temp, ignore_errors=True)


@pytest.fixture(scope="module")
def plugins(tmp_path_factory):
    path = tmp_path_factory.mktemp("plugins") / "grid_plugins.py"
    path.write_text(PLUGINS)
    return path


@pytest.mark.parametrize("name", ["PD", "tvlqr"])
def test_ray_gives_the_local_results_bit_for_bit_whatever_the_chunks(cluster, plugins, name):
    address, _ = cluster
    spec = f"{plugins}:{name}" if name == "PD" else name
    local = run_robustness(make(spec, "pendubot"), get_system("pendubot"), seed=7, tests=TESTS).dumps()
    for size in (1 if name == "tvlqr" else 13, 50, None):
        backend = RayBackend(address=address, chunk_size=size)
        remote = run_robustness_ray(spec, get_system("pendubot"), seed=7, backend=backend, tests=TESTS).dumps()
        assert remote == local, size


def test_the_resampled_grid_on_ray_is_the_local_one_bit_for_bit(cluster):
    """Our resampled grid (its points drawn from the seed) on Ray: the workers rebuild the same runs from the seed,
    so the result is the local one whatever the chunks."""
    from workbench.distributed import RESAMPLED
    from workbench.suites.v2.resampled import run_resampled

    address, _ = cluster
    system = get_system("pendubot")
    local = run_resampled(make("tvlqr", system), system, seed=101, tests=TESTS)
    for size in (7, None):
        remote = run_robustness_ray("tvlqr", system, seed=101, backend=RayBackend(address=address, chunk_size=size),
                                    tests=TESTS, protocol=RESAMPLED)  # fmt: skip
        assert remote.dumps() == local.dumps(), size
        assert remote.to_json()["protocol"] == local.to_json()["protocol"] != "ai-olympics-v2"


def test_a_killed_worker_is_retried_and_nothing_is_lost(cluster, plugins):
    address, pid_file = cluster
    spec = f"{plugins}:Sleepy"
    backend = RayBackend(address=address, chunk_size=23)
    pending = submit_grid(spec, get_system("pendubot"), seed=3, bound=6.0, backend=backend, tests=TESTS)
    deadline = time.monotonic() + 120
    while not pid_file.is_file():
        assert time.monotonic() < deadline, "no worker started the grid"
        time.sleep(0.2)
    os.kill(int(pid_file.read_text()), signal.SIGKILL)  # the worker process, by its pid, in the middle of a task
    result = pending()
    local = run_robustness(make(f"{plugins}:PD", "pendubot"), get_system("pendubot"), seed=3, tests=TESTS)
    assert result.dumps() == local.dumps()  # Sleepy is PD once the flag exists: the retried chunk is complete


def test_failures_are_the_local_ones(cluster, plugins):
    address, _ = cluster
    backend = RayBackend(address=address, chunk_size=30)
    spec = f"{plugins}:Flaky"
    local = run_robustness(make(spec, "pendubot"), get_system("pendubot"), seed=1, tests=TESTS)
    remote = run_robustness_ray(spec, get_system("pendubot"), seed=1, backend=backend, tests=TESTS)
    assert any(r.failure for r in local.runs) and remote.dumps() == local.dumps()  # the same failed runs, same reason
    with pytest.raises(UnknownControllerError, match="tvlqx"):  # the worker's typed error, as locally
        run_robustness_ray("tvlqx", get_system("pendubot"), backend=backend, tests=TESTS)


def test_an_unreachable_address_is_one_clear_error():
    started = time.monotonic()
    with pytest.raises(ClusterError, match="cannot reach the Ray cluster at '127.0.0.1:9'"):
        with ray_session(RayBackend(address="127.0.0.1:9")):
            pass
    assert time.monotonic() - started < 30
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "robustness", "-s", "pendubot", "-c", "tvlqr",
                           "--backend", "ray", "--address", "127.0.0.1:9"], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.count("\n") <= 2 and "Traceback" not in proc.stderr
    out = Path(os.environ.get("TMPDIR", "/tmp")) / f"wb-unreachable-{os.getpid()}"
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "finetune", "evolsac", "-s", "pendubot", "--from",
                           "controllers/data/policies/pendubot/evolsac/actor.npz", "--out", str(out), "--backend",
                           "ray", "--address", "127.0.0.1:9"], capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).resolve().parents[1])  # fmt: skip
    assert proc.returncode == 2 and "cannot reach the Ray cluster" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()  # nothing made before the cluster answered


def test_compare_on_ray_matches_local_and_resumes_from_the_cache(cluster, tmp_path):
    address, _ = cluster
    backend = RayBackend(address=address)
    local = compare(get_system("pendubot"), ["tvlqr"], out=tmp_path / "local", seeds=(0, 1), animations=False)
    first = compare(get_system("pendubot"), ["tvlqr"], out=tmp_path / "ray", seeds=(0,), animations=False, ray=backend)
    assert first.computed == ("tvlqr",)
    more = compare(get_system("pendubot"), ["tvlqr"], out=tmp_path / "ray", seeds=(0, 1), animations=False, ray=backend)
    assert more.records[0].robustness_seeds == local.records[0].robustness_seeds
    assert more.records[0].platforms and "numpy" in more.records[0].platforms[0]  # the workers' platform
    seed_record = json.loads((tmp_path / "ray" / "pendubot" / "cache" / "tvlqr" / "seed-1.json").read_text())
    assert "controllers/baselines.py" in seed_record["dependencies"]  # built here too: its code is a dependency
    seed_files = sorted(p.name for p in (tmp_path / "ray" / "pendubot" / "cache" / "tvlqr").glob("seed-*.json"))
    assert seed_files == ["seed-0.json", "seed-1.json"]
    again = compare(
        get_system("pendubot"), ["tvlqr"], out=tmp_path / "ray", seeds=(0, 1), animations=False, ray=backend
    )
    assert again.reused == ("tvlqr",)  # nothing sent: every grid is cached


class Sphere:
    """A picklable toy fitness with a maximum at 0.5 in every coordinate (sent to the Ray actors by value)."""

    def __call__(self, candidates, generation):

        return -((candidates - 0.5) ** 2).sum(axis=1) + 1e-3 * generation


def test_snes_on_ray_actors_draws_and_moves_as_locally(cluster):
    import numpy as np
    from ray import cloudpickle

    from workbench.training.evolsac import SNESSearch

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import this test module
    fitness = Sphere()
    local = SNESSearch(lambda c, mu, g: fitness(c, g), np.zeros(6), 0.3, popsize=8, seed=5)
    remote = SNESSearch(None, np.zeros(6), 0.3, popsize=8, seed=5, remote=fitness, actors=2)
    for _ in range(4):
        assert np.array_equal(local.step(), remote.step())  # the same populations, the same generation number
    for key, value in local.state().items():
        assert np.array_equal(value, remote.state()[key]), key
    assert len(remote.problem.actors) == 2  # EvoTorch's own actors did the evaluations


def test_finetuning_on_ray_matches_local_and_resumes_on_either_backend(cluster, tmp_path):
    import numpy as np

    from workbench.controllers.sac import load_actor, shipped_policy_path
    from workbench.training.evolsac import EvolSACConfig, finetune_evolsac
    from workbench.training.runlog import read_rows

    address, _ = cluster
    base = load_actor(shipped_policy_path("pendubot", "evolsac"))
    short, full = (EvolSACConfig(system="pendubot", generations=g, popsize=4) for g in (1, 2))
    finetune_evolsac(full, base, tmp_path / "local", progress_bar=False, log=None)
    backend = RayBackend(address=address)
    finetune_evolsac(short, base, tmp_path / "mixed", progress_bar=False, log=None, backend=backend)
    finetune_evolsac(full, None, tmp_path / "mixed", resume=True, progress_bar=False, log=None)  # resumed locally
    finetune_evolsac(full, base, tmp_path / "ray", progress_bar=False, log=None, backend=backend)
    local = read_rows(tmp_path / "local" / "generations.csv")
    assert local[0]["centre_performance"] > 0.5 and local[0]["best"] != local[0]["mean"]  # a real, varied fitness
    for run in ("mixed", "ray"):
        rows = read_rows(tmp_path / run / "generations.csv")
        for key in ("best", "mean", "centre_fitness", "centre_performance"):
            # float32 rows may differ in the last bits between batch shapes off OpenBLAS (see workbench.check)
            np.testing.assert_allclose([r[key] for r in rows], [r[key] for r in local], rtol=1e-6, err_msg=key)
        with np.load(tmp_path / run / "checkpoint.npz") as a, np.load(tmp_path / "local" / "checkpoint.npz") as b:
            np.testing.assert_allclose(a["next_mu"], b["next_mu"], atol=1e-6)


def test_the_cli_reports_a_spec_the_workers_cannot_build_in_one_line(cluster):
    address, _ = cluster
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "robustness", "-s", "pendubot", "-c", "tvlqx",
                           "--backend", "ray", "--address", address], capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 2 and "tvlqx" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_kept_workers_give_the_local_results_and_are_reused_rebuilt_and_retried(cluster, plugins, tmp_path):
    import ray

    from workbench.distributed import worker_pool

    address, pid_file = cluster
    backend = RayBackend(address=address, keep_workers=True, chunk_size=23)
    local = run_robustness(make(f"{plugins}:PD", "pendubot"), get_system("pendubot"), seed=7, tests=TESTS).dumps()
    assert (
        run_robustness_ray(f"{plugins}:PD", get_system("pendubot"), seed=7, backend=backend, tests=TESTS).dumps()
        == local
    )
    pids = ray.get([w.pid.remote() for w in worker_pool()])
    assert len(pids) == 2 and run_robustness_ray(f"{plugins}:PD", get_system("pendubot"), seed=7, backend=backend,
                                                 tests=TESTS).dumps() == local  # fmt: skip
    assert ray.get([w.pid.remote() for w in worker_pool()]) == pids  # the same processes, kept between calls
    edited = tmp_path / "edited.py"  # a plug-in file edited between two calls is rebuilt from its new text
    edited.write_text(PLUGINS)
    before = run_robustness_ray(f"{edited}:PD", get_system("pendubot"), seed=7, backend=backend, tests=TESTS)
    edited.write_text(PLUGINS.replace("-3.0 * x[0]", "-4.0 * x[0]"))
    after = run_robustness_ray(f"{edited}:PD", get_system("pendubot"), seed=7, backend=backend, tests=TESTS)
    fresh = run_robustness(make(f"{edited}:PD", "pendubot"), get_system("pendubot"), seed=7, tests=TESTS)
    assert before.dumps() == local and after.dumps() == fresh.dumps() != local
    pid_file.unlink(missing_ok=True)  # a kept worker killed in the middle of a chunk: restarted, the chunk retried
    Path(f"{pid_file}.claim").unlink(missing_ok=True)
    pending = submit_grid(f"{plugins}:Sleepy", get_system("pendubot"), seed=3, bound=6.0, backend=backend, tests=TESTS)
    deadline = time.monotonic() + 120
    while not pid_file.is_file():
        assert time.monotonic() < deadline, "no kept worker started the grid"
        time.sleep(0.2)
    os.kill(int(pid_file.read_text()), signal.SIGKILL)
    expected = run_robustness(make(f"{plugins}:PD", "pendubot"), get_system("pendubot"), seed=3, tests=TESTS)
    assert pending().dumps() == expected.dumps()
    for worker in worker_pool():  # the kept workers outlive drivers: this test stops the ones it made
        ray.kill(worker)
    with pytest.raises(ConfigError, match="address"):
        RayBackend(keep_workers=True)
