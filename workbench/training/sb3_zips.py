"""Loading stable-baselines3 SAC zips as whole models (to resume, to start a run from, to read the policy's noise).

SB3 keeps some of a model's attributes in its zip as cloudpickle and unpickles them on `SAC.load`. Two of them
are replaced here through SB3's own ``custom_objects`` argument, so that a zip loads quietly and the same way
whichever version wrote it:

``lr_schedule``
    A pickled schedule object (a closure before SB3 2.6, `FloatSchedule` since): a zip from another SB3 or Python
    version may not unpickle, and SB3 then warns "Could not deserialize object lr_schedule". SAC rebuilds it
    from ``learning_rate`` (plain JSON in the zip) in ``_setup_model``, so the placeholder given here is never
    used.
``policy_kwargs``
    Names the input layer's class by its module path. The class moved from ``controllers.sb3_features`` to
    `workbench.training.features` (the torch module of the training belongs to the training, and
    ``controllers/`` may not import ``workbench/``); the zip's own ``policy_kwargs`` are unpickled here with the
    old path read as the new one (`RENAMED_MODULES`). No module alias is registered in ``sys.modules``: the
    renaming stays inside this loader.

Running a policy needs none of this: `workbench.controllers.sac.load_policy` reads a zip's actor tensors without
stable-baselines3.
"""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

from workbench.controllers.sac import MLPActor
from workbench.errors import DataFormatError

__all__ = ["RENAMED_MODULES", "actor_from_sb3", "custom_objects", "load_sac", "load_sb3", "read_sac_zip"]

#: Module paths that zips saved by earlier versions of the workbench name, and where those classes live now.
RENAMED_MODULES = {"controllers.sb3_features": "workbench.training.features"}


class _RenamingUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        return super().find_class(RENAMED_MODULES.get(module, module), name)


def _no_schedule(progress_remaining: float) -> float:
    """Stands in for a zip's ``lr_schedule`` while SB3 loads it; SAC's ``_setup_model`` replaces it."""
    raise RuntimeError("SAC rebuilds lr_schedule from learning_rate when it loads a zip; this one was kept")


def custom_objects(path: str | os.PathLike[str]) -> dict[str, Any]:
    """SB3 ``custom_objects`` for loading the zip ``path``: a placeholder ``lr_schedule``, the renamed
    ``policy_kwargs``.

    Raises ``OSError``, ``KeyError``, ``ValueError``, ``zipfile.BadZipFile`` or ``pickle.UnpicklingError``
    on a file that is not an SB3 zip, ``ImportError`` / ``AttributeError`` when its input layer is unknown.
    """
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    objects: dict[str, Any] = {"lr_schedule": _no_schedule}
    kwargs = data.get("policy_kwargs")
    if isinstance(kwargs, dict) and ":serialized:" in kwargs:
        objects["policy_kwargs"] = _RenamingUnpickler(io.BytesIO(base64.b64decode(kwargs[":serialized:"]))).load()
    return objects


def load_sb3(path: str | os.PathLike[str], algorithm: str = "sac", *, env: Any = None) -> Any:
    """``stable_baselines3.SAC.load(path, env, device="cpu")`` (or ``TD3.load``) with `custom_objects`.

    Raises
    ------
    DataFormatError
        ``path`` is missing or not a loadable SB3 zip of ``algorithm`` (the message names the file).
    """
    from stable_baselines3 import SAC, TD3

    path = Path(path)
    name = algorithm.upper()
    if not path.is_file():
        raise DataFormatError(f"{path}: no such {name} zip")
    try:
        algorithm_class: Any = {"sac": SAC, "td3": TD3}[algorithm]
        return algorithm_class.load(path, env=env, device="cpu", custom_objects=custom_objects(path))
    except Exception as exc:  # SB3 raises many types on a bad zip; all mean "not loadable"
        raise DataFormatError(
            f"{path}: not a loadable stable-baselines3 {name} model ({type(exc).__name__}: {exc})"
        ) from exc


def load_sac(path: str | os.PathLike[str], *, env: Any = None) -> Any:
    """`load_sb3` of a SAC zip."""
    return load_sb3(path, "sac", env=env)


def read_sac_zip(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """A zip's ``(data, params, pytorch_variables)`` as SB3's ``load_from_zip_file`` reads them, with
    `custom_objects`. Raises what ``load_from_zip_file`` raises."""
    from stable_baselines3.common.save_util import load_from_zip_file

    data, params, variables = load_from_zip_file(Path(path), device="cpu", custom_objects=custom_objects(path))
    return data or {}, params, variables or {}


def actor_from_sb3(model: Any, metadata: dict[str, Any]) -> MLPActor:
    """The deterministic actor of a stable-baselines3 SAC model (its ``latent_pi`` layers and ``mu`` head) or TD3
    model (the linear layers of its ``mu`` network, which ends in a tanh as the SAC actor's squashing)."""
    import torch

    from workbench.training.features import TrigFeatures

    actor = model.policy.actor
    if hasattr(actor, "latent_pi"):
        layers = [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)] + [actor.mu]
    else:
        layers = [m for m in actor.mu if isinstance(m, torch.nn.Linear)]
    metadata = dict(metadata)
    extractor = model.policy.actor.features_extractor
    metadata["features"] = extractor.name if isinstance(extractor, TrigFeatures) else "raw"
    weights = tuple(m.weight.detach().cpu().numpy().astype("float32") for m in layers)
    biases = tuple(m.bias.detach().cpu().numpy().astype("float32") for m in layers)
    return MLPActor(weights, biases, metadata)
