"""Controllers that run a trained SAC actor (deterministic mean action, tanh-squashed), batched in numpy.

The actor is stored as an ``.npz`` export of the stable-baselines3 policy's ``latent_pi`` MLP and ``mu`` head
(written by `workbench.training.sac`), so that running a policy needs neither torch nor stable-baselines3. An
SB3 SAC zip is read too (`load_policy`): its actor's tensors and input layer, with torch but without
stable-baselines3, so that no pickled object of the zip is executed (loading a whole SB3 model, to train it,
is `workbench.training.sb3_zips`).
Observations follow spec 2.7 (state representation 2): wrapped angles scaled to [-1, 1), velocities clipped at
``max_velocity`` and scaled; the action in [-1, 1] is scaled to ``torque`` on the actuated joint.
"""

from __future__ import annotations

import io
import json
import os
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench.controllers.base import BatchControllerBase
from workbench.models.errors import DataFormatError
from workbench.models.systems import System, actuated_joint, check_system

__all__ = [
    "MLPActor", "SACController", "load_actor", "load_policy", "normalize_observation",
    "shipped_evolsac", "shipped_policy_path", "shipped_sac",
]  # fmt: skip


#: Action scale [Nm] of an actor whose metadata does not give one (the SAC and EvolSAC entries' 3 Nm).
DEFAULT_TORQUE = 3.0


def normalize_observation(x: np.ndarray, max_velocity: float) -> np.ndarray:
    """Observation of spec 2.7 for states ``x`` (B, 4) -> (B, 4) in [-1, 1), float32.

    ``[(q1 mod 2pi - pi)/pi, (q2 mod 2pi - pi)/pi, clip(dq1)/vmax, clip(dq2)/vmax]``: hanging maps to -1.
    """
    obs = np.empty(x.shape, dtype=np.float64)
    np.mod(x[:, :2], 2 * np.pi, out=obs[:, :2])
    obs[:, :2] -= np.pi
    obs[:, :2] /= np.pi
    np.clip(x[:, 2:], -max_velocity, max_velocity, out=obs[:, 2:])
    obs[:, 2:] /= max_velocity
    return obs.astype(np.float32)


#: Input layers an actor may start with: the observation itself, or its trigonometric features (velocities in
#: the observation's units of ``max_velocity``, or ``trig10``: in units of 10 rad/s).
FEATURES = ("raw", "trig", "trig10")

#: Gain on the velocity observations of each input layer (the observation's velocity is ``dq / max_velocity``).
VELOCITY_GAIN = {"raw": 1.0, "trig": 1.0, "trig10": 5.0}


def observation_features(obs: np.ndarray, features: str) -> np.ndarray:
    """The actor's input for observations ``obs`` (B, 4) float32: themselves (``raw``) or (B, 6) ``trig``.

    ``trig``: ``[cos q1, sin q1, cos q2, sin q2, o3, o4]`` with ``q = pi o + pi`` (representation 3 of spec 2.7
    from representation 2; see `workbench.training.features`), float32. ``trig10``: the same with ``5 o3, 5 o4``
    (velocities in units of 10 rad/s when ``max_velocity`` is 50: near the upright they are then of order 0.1
    instead of 0.01, so a stabilising law needs no large first-layer weights).
    """
    if features == "raw":
        return obs
    q = np.float32(np.pi) * obs[:, :2] + np.float32(np.pi)
    out = np.empty((obs.shape[0], 6), dtype=np.float32)
    out[:, 0], out[:, 1] = np.cos(q[:, 0]), np.sin(q[:, 0])
    out[:, 2], out[:, 3] = np.cos(q[:, 1]), np.sin(q[:, 1])
    out[:, 4:] = obs[:, 2:]
    if VELOCITY_GAIN[features] != 1.0:
        out[:, 4:] *= np.float32(VELOCITY_GAIN[features])
    return out


#: Batch size from which the actor runs through torch instead of numpy.
_TORCH_FROM_BATCH = 32


@dataclass(frozen=True)
class MLPActor:
    """ReLU MLP with a tanh-squashed linear head: ``a = tanh(W_out relu(... relu(W_0 f(o) + b_0)) + b_out)``.

    ``f`` is the input layer named by ``metadata["features"]`` (``raw``: identity, the default; ``trig``: see
    `observation_features`).

    Attributes
    ----------
    weights : tuple of ndarray
        Layer matrices, shape (out, in), float32; the last one is the action head.
    biases : tuple of ndarray
        Layer biases, shape (out,), float32.
    metadata : dict
        ``system``, ``torque`` [Nm], ``max_velocity`` [rad/s], ``features`` and provenance.
    """

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    metadata: dict

    def __post_init__(self) -> None:
        if len(self.weights) != len(self.biases) or len(self.weights) < 1:
            raise DataFormatError("an actor needs as many weight matrices as bias vectors")
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.ndim != 2 or b.shape != (w.shape[0],):
                raise DataFormatError(f"layer {i}: weight {w.shape} and bias {b.shape} do not match")
            if i and w.shape[1] != self.weights[i - 1].shape[0]:
                given = self.weights[i - 1].shape[0]
                raise DataFormatError(f"layer {i} takes {w.shape[1]} inputs, layer {i - 1} gives {given}")
        features = self.features
        if features not in FEATURES:
            raise DataFormatError(f"unknown input features {features!r}; known: {', '.join(FEATURES)}")
        # raw: the observation itself, 4 wide for the double pendulum or ``metadata["inputs"]`` (the cart-pole's 5)
        n_in = int(self.metadata.get("inputs", 4)) if features == "raw" else 6
        if self.weights[0].shape[1] != n_in or self.weights[-1].shape[0] != 1:
            raise DataFormatError(f"the actor must map {n_in} inputs ({features} features) to 1 action")

    @property
    def features(self) -> str:
        """The input layer: ``raw`` (the observation), ``trig`` or ``trig10`` (see `observation_features`)."""
        return str(self.metadata.get("features", "raw"))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions in [-1, 1], shape (B,), for observations (B, 4) float32.

        Large batches go through torch (about 3x faster than numpy's BLAS on this kind of machine), small ones
        through numpy (lower call overhead) with the same products as `workbench.controllers.evolsac.ActorPopulation`,
        so a policy's performance rollout here equals, bit for bit, its rollout as the centre of an EvolSAC
        population; torch is imported only when first needed.
        """
        obs = observation_features(np.asarray(obs, dtype=np.float32), self.features)
        if obs.shape[0] >= _TORCH_FROM_BATCH:
            return self._torch_forward(obs)
        layers = self.__dict__.get("_numpy_layers")
        if layers is None:  # contiguous (in, out) matrices: the products EvolSAC's population uses, bit for bit
            layers = [(np.ascontiguousarray(w.T), b) for w, b in zip(self.weights, self.biases, strict=True)]
            object.__setattr__(self, "_numpy_layers", layers)
        h = np.asarray(obs, dtype=np.float32)
        last = len(layers) - 1
        for i, (wt, b) in enumerate(layers):
            h = h @ wt
            h += b
            if i < last:
                np.maximum(h, 0.0, out=h)
        return np.tanh(h[:, 0])

    def _torch_forward(self, obs: np.ndarray) -> np.ndarray:
        import torch

        layers = self.__dict__.get("_torch_layers")
        if layers is None:  # the dataclass is frozen; the tensors are a cache derived from the weights
            layers = [
                (torch.from_numpy(w), torch.from_numpy(b)) for w, b in zip(self.weights, self.biases, strict=True)
            ]
            object.__setattr__(self, "_torch_layers", layers)
        with torch.no_grad():
            h = torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))
            for i, (w, b) in enumerate(layers):
                h = torch.nn.functional.linear(h, w, b)
                if i < len(layers) - 1:
                    h = torch.relu(h)
            return torch.tanh(h[:, 0]).numpy()

    @property
    def n_parameters(self) -> int:
        return int(sum(w.size + b.size for w, b in zip(self.weights, self.biases, strict=True)))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write an ``.npz`` (weights ``W0..``, biases ``b0..``, ``metadata`` as JSON)."""
        path = Path(path)
        arrays = {f"W{i}": w for i, w in enumerate(self.weights)} | {f"b{i}": b for i, b in enumerate(self.biases)}
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp.npz")
        arrays["metadata"] = np.array(json.dumps(self.metadata))
        np.savez(tmp, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, path)
        return path


def load_actor(path: str | os.PathLike[str]) -> MLPActor:
    """Load an actor ``.npz``; a missing or corrupt file raises `DataFormatError` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(f"{path}: no such policy file")
    try:
        with np.load(path, allow_pickle=False) as data:
            n = sum(1 for k in data.files if k.startswith("W"))
            weights = tuple(np.asarray(data[f"W{i}"], dtype=np.float32) for i in range(n))
            biases = tuple(np.asarray(data[f"b{i}"], dtype=np.float32) for i in range(n))
            metadata = json.loads(str(data["metadata"]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise DataFormatError(f"{path}: not a valid actor file ({type(exc).__name__}: {exc})") from exc
    try:
        return MLPActor(weights, biases, metadata)
    except DataFormatError as exc:
        raise DataFormatError(f"{path}: {exc}") from exc


def load_policy(path: str | os.PathLike[str], system: str) -> MLPActor:
    """Load an exported actor (``.npz``) or the actor of a stable-baselines3 SAC zip (``.zip``, needs torch).

    A missing or corrupt file raises `DataFormatError` naming the file.
    """
    path = Path(path)
    if path.suffix != ".zip":
        return load_actor(path)
    if not path.is_file():
        raise DataFormatError(f"{path}: no such policy file")
    try:
        weights, biases, features = _actor_from_zip(path)
    except (OSError, KeyError, ValueError, RuntimeError, EOFError, zipfile.BadZipFile, pickle.UnpicklingError) as exc:
        raise DataFormatError(
            f"{path}: not a loadable stable-baselines3 SAC policy ({type(exc).__name__}: {exc})"
        ) from exc
    try:
        return MLPActor(weights, biases, {"system": system, "source": str(path), "features": features})
    except DataFormatError as exc:
        raise DataFormatError(f"{path}: {exc}") from exc


def _actor_from_zip(path: Path) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...], str]:
    """The deterministic actor's weights, biases and input layer in an SB3 SAC zip (``actor.latent_pi``, ``mu``).

    The tensors are ``policy.pth``'s; the input layer comes from the readable copy of ``policy_kwargs`` SB3
    writes beside its pickle in ``data`` (``features_extractor_class`` by name, ``features_extractor_kwargs``):
    the classes stay unpickled, so a zip from another SB3 version, or naming the input layer by a module path
    that has moved, reads the same.
    The hidden layers are ReLU (SB3's SAC default, the only one the workbench trains).
    """
    import torch

    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
        state = torch.load(io.BytesIO(archive.read("policy.pth")), map_location="cpu", weights_only=True)
    kwargs = data.get("policy_kwargs") or {}
    extractor = str(kwargs.get("features_extractor_class", "FlattenExtractor"))
    if "TrigFeatures" in extractor:
        features = str((kwargs.get("features_extractor_kwargs") or {}).get("name", "trig"))
    elif "FlattenExtractor" in extractor:
        features = "raw"
    else:
        raise ValueError(f"input layer {extractor}; known: FlattenExtractor (raw), TrigFeatures (trig, trig10)")
    hidden = sorted(
        int(k.split(".")[2]) for k in state if k.startswith("actor.latent_pi.") and k.endswith(".weight")
    )  # fmt: skip
    names = [f"actor.latent_pi.{i}" for i in hidden] + ["actor.mu"]
    weights = tuple(state[f"{n}.weight"].numpy().astype(np.float32) for n in names)
    biases = tuple(state[f"{n}.bias"].numpy().astype(np.float32) for n in names)
    return weights, biases, features


class SACController(BatchControllerBase):
    """Run an actor at every call (500 Hz in the protocol, no action hold), as spec 4.6.

    Parameters
    ----------
    actor : MLPActor
    system : {"acrobot", "pendubot"}
    torque : float, optional
        Action scale [Nm] (default: the actor's metadata, else 3).
    max_velocity : float, optional
        Observation velocity scale [rad/s] (default: the actor's metadata, else 50).
    """

    def __init__(self, actor: MLPActor, system: str, *, torque: float | None = None, max_velocity: float | None = None):
        self.actor = actor
        self.system = check_system(system)
        if actor.metadata.get("system", system) != system:
            raise DataFormatError(f"the actor was trained for the {actor.metadata['system']}, not the {system}")
        self.torque = float(torque if torque is not None else actor.metadata.get("torque", DEFAULT_TORQUE))
        vmax = max_velocity if max_velocity is not None else actor.metadata.get("max_velocity", 50.0)
        self.max_velocity = float(vmax)
        self._joint = actuated_joint(system)

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        a = self.actor(normalize_observation(np.asarray(x, dtype=float), self.max_velocity))
        u = np.zeros((a.shape[0], 2))
        u[:, self._joint] = self.torque * a
        return u


def shipped_policy_path(system: str, name: str) -> Path:
    """Path of a shipped actor: ``controllers/data/policies/<system>/<name>/actor.npz``."""
    from importlib import resources

    base = resources.files("workbench.controllers").joinpath("data").joinpath("policies")
    return Path(str(base.joinpath(check_system(system)).joinpath(name).joinpath("actor.npz")))


def shipped_sac(system: System) -> SACController:
    """The shipped SAC policy of ``system`` (``controllers/data/policies/<system>/sac``, README there)."""
    return SACController(load_actor(shipped_policy_path(system.name, "sac")), system.name)


def shipped_evolsac(system: System) -> SACController:
    """The shipped EvolSAC policy (the SAC policy fine-tuned by SNES on the v2 score)."""
    return SACController(load_actor(shipped_policy_path(system.name, "evolsac")), system.name)


def shipped_evolsac_robust(system: System) -> SACController:
    """The shipped EvolSAC policy fine-tuned with the robust objective (performance and grid successes)."""
    return SACController(load_actor(shipped_policy_path(system.name, "evolsac-robust")), system.name)


def policy_controller(path: str | os.PathLike[str], system: System) -> SACController:
    """The controller of a learned-policy file (an exported actor ``.npz`` or an SB3 ``.zip``) on ``system``
    (the double pendulum's `workbench.models.systems.PlantModel.policy_loader`)."""
    return SACController(load_policy(path, system.name), system.name)
