"""The robustness grid on Ray: chunks of runs sent as tasks to workers on one machine or a cluster.

A worker builds the controller from its **spec** (`workbench.registry.make`, imported there), so registered
names, plug-in files and policy files work without pickling a live controller. It rebuilds the grid from the
seed (the official grid's, or with ``protocol="v2-resampled"`` our resampled grid's,
`workbench.suites.v2.resampled`), simulates its chunk of grid positions with
`workbench.suites.v2.grid.evaluate_runs` (the same function the local path runs) and returns the runs' results.
Each run draws its noise from its grid position, so the result is the same bit for bit whatever the chunk size
and the number of workers, for every controller whose rows do not depend on the batch (all built-ins except the
float32 networks, see `workbench.check`).

Faults: a worker process that dies is retried by Ray (``max_retries``); a controller that raises in a run
fails that run, as locally; a spec that cannot be built raises the same typed error as locally.
"""

from __future__ import annotations

import itertools
import os
import socket
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from typing import Any

from workbench.models.errors import ConfigError, WorkbenchError
from workbench.models.systems import System

__all__ = [
    "GRID", "RESAMPLED", "ClusterError", "GridWorker", "PendingGrid", "RayBackend", "chunks", "code_fingerprint",
    "grid_runs", "ray_session", "run_robustness_ray", "submit_grid", "worker_pool",
]  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class RayBackend:
    """Where and how to run the grid on Ray.

    Attributes
    ----------
    address : str or None
        A running cluster (``"127.0.0.1:6379"``, ``"auto"``); None starts a local Ray instance with one worker
        per core for the duration of the call.
    chunk_size : int or None
        Grid runs per task; None: the grid in two tasks per worker of the cluster (large batches for a batch
        controller, and work for every worker).
    max_retries : int
        Retries of a task whose worker process died.
    keep_workers : bool
        Run the chunks on a pool of named, detached actors (one per CPU of every node) that stays on the cluster
        after the call, so that the next call skips the workers' start-up, imports and controller builds (about
        2 s per call). The pool belongs to this version of the workbench: it is replaced when a file of the
        workbench changes, and a controller is rebuilt when its plug-in file changes (installed packages are not
        watched: restart the cluster after editing one). Needs ``address``.
    """

    address: str | None = None
    chunk_size: int | None = None
    max_retries: int = 3
    keep_workers: bool = False

    def __post_init__(self) -> None:
        if self.chunk_size is not None and self.chunk_size < 1:
            raise ConfigError(f"chunk_size must be >= 1, got {self.chunk_size}")
        if self.max_retries < 0:
            raise ConfigError(f"max_retries must be >= 0, got {self.max_retries}")
        if self.keep_workers and self.address is None:
            raise ConfigError(
                "keep_workers needs the address of a running cluster (a local instance ends with the call)"
            )


class ClusterError(WorkbenchError, ConnectionError):
    """The Ray cluster at ``--address`` cannot be reached."""


@contextmanager
def ray_session(backend: RayBackend) -> Iterator[None]:
    """Connect to ``backend.address`` (or start a local instance), and disconnect at the end.

    A Ray session already open in this process is used as it is.
    """
    if backend.address is not None and backend.address != "auto":
        _check_reachable(backend.address)
    # a local instance, and a cluster given on loopback, stay on loopback: without this Ray swaps 127.0.0.1
    # for the machine's network address (it must be set before ray is imported)
    loopback = backend.address is None or backend.address.startswith(("127.", "localhost"))
    if loopback and "ray" not in sys.modules:
        os.environ.setdefault(_LOOPBACK_ENV, "0")
    import ray

    if ray.is_initialized():
        yield
        return
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if backend.address is None:
        kwargs |= {"num_cpus": os.cpu_count() or 1, "_node_ip_address": "127.0.0.1"}
    else:
        kwargs["address"] = backend.address
    try:
        ray.init(**kwargs)
    except (ConnectionError, TimeoutError, RuntimeError, ValueError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if backend.address is None:
            raise ClusterError(f"cannot start a local Ray instance: {why}") from None
        hint = "start one with `ray start --head`, or leave --address out for a local one"
        raise ClusterError(f"cannot reach the Ray cluster at {backend.address!r}: {why} ({hint})") from None
    try:
        yield
    finally:
        ray.shutdown()


#: Ray's switch that keeps "localhost" on the loopback address (its name speaks of Windows and macOS).
_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """One clear error, at once, for an address nothing listens on (Ray itself waits minutes)."""
    host, _, port = address.rpartition(":")
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except ValueError:
        raise ClusterError(f"--address must be HOST:PORT (or 'auto'), got {address!r}") from None
    except OSError as exc:
        raise ClusterError(f"cannot reach the Ray cluster at {address!r}: {exc.strerror or exc} (start one with "
                           "`ray start --head`, or leave --address out for a local one)") from None  # fmt: skip


def chunks(positions: Sequence[int], size: int) -> list[list[int]]:
    """``positions`` cut into consecutive chunks of at most ``size``."""
    return [list(positions[i : i + size]) for i in range(0, len(positions), size)]


#: The grids a worker rebuilds: the official v2 grid and our resampled one (`workbench.suites.v2.resampled`).
GRID, RESAMPLED = "v2", "v2-resampled"


@cache
def _worker_controller(spec: str, system: System) -> Any:
    """The controller of ``spec`` in this worker process, built once (a batch controller's ``reset_batch``
    and a scalar one's copies make every chunk start from a fresh state)."""
    from workbench.registry import make

    return make(spec, system)


def _run_chunk(spec: str, system: System, seed: int, bound: float, profiles: Any, positions: list[int],
               protocol: str = GRID) -> tuple[str, list[Any]]:  # fmt: skip
    """A task: the worker's platform and the results of the grid runs at ``positions`` (in a worker process)."""
    return _chunk_results(_worker_controller(spec, system), system, seed, bound, profiles, positions, protocol)


def grid_runs(protocol: str, system: System, seed: int, bound: float, profiles: Any) -> list[Any]:
    """The runs of grid ``protocol`` (`GRID` or `RESAMPLED`) under ``seed`` with the perturbation ``profiles``:
    what a worker rebuilds, the same list as the local path's."""
    if protocol == RESAMPLED:
        from workbench.suites.v2.resampled import resampled_runs

        return resampled_runs(system, seed=seed, bound=bound, perturbations=profiles)
    if protocol != GRID:
        raise ConfigError(f"a grid on Ray is {GRID!r} or {RESAMPLED!r}, got {protocol!r}")
    from workbench.suites.v2.grid import grid_scenarios

    return grid_scenarios(system, perturbations=profiles, bound=bound)


def _chunk_results(controller: Any, system: System, seed: int, bound: float, profiles: Any,
                   positions: list[int], protocol: str = GRID) -> tuple[str, list[Any]]:  # fmt: skip
    """This process's platform and ``controller``'s results of the grid runs at ``positions`` (a task's or a kept
    worker's chunk: the grid rebuilt from its seed (`grid_runs`), then `workbench.suites.v2.grid.evaluate_runs`)."""
    from workbench.provenance import platform_description
    from workbench.suites.v2.grid import evaluate_runs

    runs = grid_runs(protocol, system, seed, bound, profiles)
    return platform_description(), evaluate_runs(controller, runs, positions, seed=seed)


class GridWorker:
    """A kept worker (a Ray actor of `RayBackend.keep_workers`): runs chunks like `_run_chunk`, keeping the last
    controller it built, keyed by spec, system and the plug-in file's hash."""

    def __init__(self, fingerprint: str) -> None:
        self.fingerprint = fingerprint
        self._controller: tuple[tuple[str, System, str], Any] | None = None

    def pid(self) -> int:
        return os.getpid()

    def run_chunk(self, spec: str, system: System, seed: int, bound: float, profiles: Any, positions: list[int],
                  stamp: str, protocol: str = GRID) -> tuple[str, list[Any]]:  # fmt: skip
        from workbench.registry import make

        key = (spec, system, stamp)
        if self._controller is None or self._controller[0] != key:
            self._controller = (key, make(spec, system))
        return _chunk_results(self._controller[1], system, seed, bound, profiles, positions, protocol)


#: Namespace and name prefix of the kept workers.
POOL_NAMESPACE, POOL_PREFIX = "workbench", "wb-grid-"

#: The project's packages whose files make the pool's fingerprint.
_PACKAGES = ("workbench", "controllers", "models")


def code_fingerprint() -> str:
    """A hash of this interpreter and of every file of the workbench's packages (paths, sizes, mtimes)."""
    import hashlib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256(sys.executable.encode())
    for package in _PACKAGES:
        for path in sorted((root / package).rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts:
                stat = path.stat()
                digest.update(f"{path.relative_to(root)}:{stat.st_size}:{stat.st_mtime_ns};".encode())
    return digest.hexdigest()[:16]


def _spec_stamp(spec: str) -> str:
    """The hash of a plug-in file spec's file ("" for names and modules): a changed file is rebuilt."""
    import hashlib

    from workbench.registry import plugin_file

    path = plugin_file(spec)
    return hashlib.sha256(path.read_bytes()).hexdigest() if path is not None and path.is_file() else ""


#: The kept workers found by this driver, per (Ray job, code version, retries): looked up once per job, not per grid.
_POOLS: dict[tuple[str, str, int], list[Any]] = {}


def worker_pool(max_retries: int = 3) -> list[Any]:
    """The kept workers of this code version: one per CPU of every alive node, made where missing; the kept
    workers of any other version are killed. Looked up once per Ray job (a killed worker is restarted by Ray
    under the same handle). Needs a session (`ray_session`)."""
    import ray

    fingerprint = code_fingerprint()
    key = (ray.get_runtime_context().get_job_id(), fingerprint, max_retries)
    if key not in _POOLS:
        _POOLS[key] = _find_or_make_pool(fingerprint, max_retries)
    return _POOLS[key]


def _find_or_make_pool(fingerprint: str, max_retries: int) -> list[Any]:
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    prefix = f"{POOL_PREFIX}{fingerprint}-"
    for entry in ray.util.list_named_actors(all_namespaces=True):
        name = entry["name"] if isinstance(entry, dict) else entry
        if entry.get("namespace") == POOL_NAMESPACE and name.startswith(POOL_PREFIX) and not name.startswith(prefix):
            ray.kill(ray.get_actor(name, namespace=POOL_NAMESPACE))
    actor_class = ray.remote(GridWorker)
    pool = []
    for node in ray.nodes():
        if not node.get("Alive"):
            continue
        for i in range(int(node.get("Resources", {}).get("CPU", 0))):
            pool.append(actor_class.options(
                name=f"{prefix}{node['NodeID'][:12]}-{i}", namespace=POOL_NAMESPACE, get_if_exists=True,
                lifetime="detached", num_cpus=0, max_restarts=-1, max_task_retries=max_retries,
                scheduling_strategy=NodeAffinitySchedulingStrategy(node["NodeID"], soft=False),
            ).remote(fingerprint))  # fmt: skip
    if not pool:
        raise ClusterError("the Ray cluster has no node with a CPU for the kept workers")
    return pool


@dataclass
class PendingGrid:
    """A grid sent to Ray: call it to wait for its `workbench.suites.v2.grid.RobustnessResult`; then
    ``platforms`` holds the platforms of the workers that ran it (`workbench.provenance.platform_description`)."""

    futures: list[Any]
    system: System
    seed: int
    profiles: list[Any]
    platforms: tuple[str, ...] = ()
    protocol: str = GRID

    def __call__(self) -> Any:
        import ray

        from workbench.suites.v2.grid import assemble

        try:
            parts = ray.get(self.futures)
        except ray.exceptions.RayTaskError as exc:  # the worker's own exception, as it would be raised locally
            cause = getattr(exc, "cause", None)
            raise (cause if isinstance(cause, Exception) else exc) from None
        self.platforms = tuple(sorted({platform for platform, _ in parts}))
        result = assemble(self.system.name, self.seed, [r for _, runs in parts for r in runs], self.profiles)
        if self.protocol == RESAMPLED:
            from workbench.suites.v2.resampled import ResampledResult

            return ResampledResult.of(result)
        return result


@cache
def _remote() -> Any:
    import ray

    return ray.remote(num_cpus=1)(_run_chunk)


def submit_grid(spec: str, system: System, *, seed: int, bound: float, backend: RayBackend,
                tests: Sequence[str] | None = None, perturbations: Sequence[Any] | None = None,
                protocol: str = GRID) -> PendingGrid:  # fmt: skip
    """Send the grid of ``spec`` as tasks; returns the `PendingGrid` that waits for them (so that several grids
    can run at once). ``protocol``: the official grid (`GRID`) or our resampled one (`RESAMPLED`, its points
    drawn from ``seed``; ``perturbations`` must then be None). Needs a session (`ray_session`)."""
    import ray

    from workbench.suites.v2.grid import TESTS, check_tests, perturbation_profiles

    tests = tuple(tests) if tests is not None else TESTS
    check_tests(tests)
    if protocol == RESAMPLED and perturbations is not None:
        raise ConfigError("the resampled grid draws its own perturbation profiles from the seed: give none")
    profiles = list(perturbations) if perturbations is not None else perturbation_profiles(seed)
    runs = grid_runs(protocol, system, seed, bound, profiles)
    positions = [i for i, r in enumerate(runs) if r.test in tests]
    shared = ray.put(profiles)
    if backend.keep_workers:
        pool = worker_pool(backend.max_retries)
        size = backend.chunk_size or max(1, -(-len(positions) // (2 * len(pool))))
        stamp, first = _spec_stamp(spec), next(_ROTATION)
        futures = [pool[(first + i) % len(pool)].run_chunk.remote(spec, system, seed, bound, shared, c, stamp,
                                                                  protocol)
                   for i, c in enumerate(chunks(positions, size))]  # fmt: skip
        return PendingGrid(futures, system, seed, profiles, protocol=protocol)
    task = _remote().options(max_retries=backend.max_retries, retry_exceptions=False)
    workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
    size = backend.chunk_size or max(1, -(-len(positions) // (2 * workers)))
    futures = [task.remote(spec, system, seed, bound, shared, c, protocol) for c in chunks(positions, size)]
    return PendingGrid(futures, system, seed, profiles, protocol=protocol)


#: Where the next grid's first chunk goes in the kept pool (grids in one call start on different workers).
_ROTATION = itertools.count()


def run_robustness_ray(spec: str, system: System, *, seed: int = 0, bound: float = 6.0,
                       backend: RayBackend | None = None, tests: Sequence[str] | None = None,
                       perturbations: Sequence[Any] | None = None, protocol: str = GRID) -> Any:  # fmt: skip
    """`workbench.suites.v2.grid.run_robustness` of a controller spec, on Ray (see the module docstring);
    ``protocol=RESAMPLED``: `workbench.suites.v2.resampled.run_resampled`'s grid."""
    backend = backend or RayBackend()
    with ray_session(backend):
        return submit_grid(spec, system, seed=seed, bound=bound, backend=backend, tests=tests,
                           perturbations=perturbations, protocol=protocol)()  # fmt: skip
