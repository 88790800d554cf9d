"""A small, strict, lazy registry of controllers (in the manner of Gymnasium's ``register``/``make``).

Built-in controllers are registered by name with an entry-point string ``"module:factory"``; nothing is
imported until `make` asks for it, so ``import workbench`` stays light (no torch, no stable-baselines3).
A registered factory is called as ``factory(system)``: a built-in one with the `System`, one registered by
`register` with the system's name (the documented plug-in contract).

A controller spec given to `make` is one of

* a registered name (see `names`),
* ``package.module:attr`` or ``path/to/file.py:attr``, where ``attr`` is a zero-argument callable (a class or
  a factory) returning a controller,
* the name of a ``workbench.controllers`` entry point of an installed package (also a zero-argument callable),
* a learned policy file, ``path/to/actor.npz`` (an exported actor) or ``path/to/model.zip`` (a stable-baselines3
  SAC zip), run as `workbench.controllers.sac.SACController` (e.g. a training checkpoint, without shipping it); on the
  cart-pole an exported actor, run as `workbench.controllers.cartpole_policy.CartPolePolicy`.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

from workbench.errors import ConfigError, DataFormatError, UnknownControllerError, did_you_mean
from workbench.models.double_pendulum.parameters import SYSTEMS
from workbench.models.systems import System, get_system

__all__ = [
    "ControllerEntry",
    "ControllerSource",
    "RowName",
    "UnsupportedSystemError",
    "bound_of",
    "build",
    "entry",
    "label",
    "load_attr",
    "make",
    "missing_files",
    "named",
    "names",
    "register",
    "registered",
    "registration",
    "source_modules",
    "spec_of",
]

if TYPE_CHECKING:
    from workbench.controllers.base import BatchController, Controller

#: What the API's functions accept as a controller: a spec, a controller, or a factory returning one.
ControllerSource: TypeAlias = "str | Controller | BatchController | Callable[..., Controller | BatchController]"

ENTRY_POINT_GROUP = "workbench.controllers"


class RowName(str):
    """A controller's name in reports that stands for a spec of another spelling: a plug-in file's
    ``file.py:attr`` for ``../path/to/file.py:attr``, or a name the user gave (`named`).

    It is the name (a `str`: the row, its folder, its cache files) and remembers the spec it names in
    ``spec``; every function of this module that takes a spec reads ``spec`` (`spec_of`), so it builds, keys
    and caches as the spec does, and it survives pickling (a Ray worker builds it as the spec).
    """

    spec: str

    def __new__(cls, name: str, spec: str) -> RowName:
        made = super().__new__(cls, name)
        made.spec = str(spec_of(spec))
        return made

    def __reduce__(self) -> tuple[Any, ...]:
        return (RowName, (str(self), self.spec))

    def __repr__(self) -> str:
        return str.__repr__(str(self))


def spec_of(spec: str) -> str:
    """The spec a name stands for (a `RowName`'s ``spec``; any other string is its own spec)."""
    return spec.spec if isinstance(spec, RowName) else spec


class UnsupportedSystemError(UnknownControllerError):
    """A registered controller asked for a system it is not defined for (a double-pendulum entry for the
    cart-pole, say); the message lists the registered controllers of that system."""


DEFAULT_BOUND = 6.0


@dataclass(frozen=True, kw_only=True)
class ControllerEntry:
    """A registered controller.

    Attributes
    ----------
    name : str
    entry_point : str
        ``"module:factory"``; the factory takes the system (see ``factory_argument``).
    systems : tuple of str
        Systems it is defined for (`workbench.models.systems.SYSTEMS` names; default the acrobot and the pendubot).
    description : str
    bound : float
        Plant torque limit on the actuated joint [Nm] under which the v2 protocols run it: 6 for every v2 entry
        except the 3 Nm learned policies (as the published EvolSAC runs, spec 1.5). The cart-pole's protocols
        run every entry under the system's nominal force bound and do not read it.
    data_files : tuple of str
        Files the factory loads (e.g. a learned policy), relative to the project root: while one is missing
        the entry cannot be built, and `workbench compare` and the contract test skip it (`missing_files`).
    suites : tuple of str
        The suites (`workbench.suites.base.Suite.key`) whose boards rank it; empty: its systems' own suites.
    factory_argument : {"name", "system"}
        What the factory is called with: the system's name (an entry of `register`, as documented) or the
        `System` itself (the built-ins of `workbench.builtin_controllers`).
    """

    name: str
    entry_point: str
    systems: tuple[str, ...] = SYSTEMS
    description: str = ""
    bound: float = DEFAULT_BOUND
    data_files: tuple[str, ...] = ()
    suites: tuple[str, ...] = ()
    factory_argument: Literal["name", "system"] = "name"

    def ranked_on(self, suite: str, own: bool) -> bool:
        """Whether a board of suite ``suite`` ranks it (``own``: the suite is the system's own)."""
        return suite in self.suites if self.suites else own


_REGISTRY: dict[str, ControllerEntry] = {}


def register(
    name: str,
    entry_point: str,
    *,
    systems: tuple[str, ...] = SYSTEMS,
    description: str = "",
    bound: float = DEFAULT_BOUND,
    data_files: tuple[str, ...] = (),
    suites: tuple[str, ...] = (),
) -> None:
    """Register a built-in controller under ``name`` (an error if the name is taken).

    ``systems``: the registered systems it is defined for (`workbench.models.systems.get_system` names: ``"acrobot"``,
    ``"pendubot"``, ``"cartpole"``); its factory is called as ``factory(system)``. ``data_files``: the files
    it loads, relative to the project root (see `ControllerEntry`).
    """
    if name in _REGISTRY:
        raise ConfigError(f"controller {name!r} is already registered (by {_REGISTRY[name].entry_point})")
    if ":" not in entry_point:
        raise ConfigError(f"entry_point must be 'module:attr', got {entry_point!r}")
    if not systems:
        raise ConfigError(f"controller {name!r} must be defined for at least one system")
    systems = tuple(get_system(s).name for s in systems)  # UnknownSystemError with the known names
    if not bound > 0:
        raise ConfigError(f"bound must be > 0 Nm, got {bound!r}")
    _REGISTRY[name] = ControllerEntry(name=name, entry_point=entry_point, systems=systems, description=description,
                                      bound=float(bound), data_files=tuple(data_files),
                                      suites=tuple(suites))  # fmt: skip


_ROOT = Path(__file__).resolve().parents[1]


def missing_files(spec: str) -> tuple[str, ...]:
    """The `ControllerEntry.data_files` of a registered ``spec`` that do not exist yet (empty for other specs)."""
    _ensure_builtins()
    e = _REGISTRY.get(spec_of(spec))
    return tuple(f for f in e.data_files if not (_ROOT / f).is_file()) if e is not None else ()


def registered(system: str | System | None = None) -> list[ControllerEntry]:
    """Registered controllers (for one system, or all), sorted by name."""
    _ensure_builtins()
    items = sorted(_REGISTRY.values(), key=lambda e: e.name)
    wanted = system.name if isinstance(system, System) else system
    return [e for e in items if wanted is None or wanted in e.systems]


def names(system: str | System | None = None) -> list[str]:
    """Names of the registered controllers."""
    return [e.name for e in registered(system)]


def entry(name: str) -> ControllerEntry:
    """The registry entry of ``name`` (`UnknownControllerError` with the known names otherwise)."""
    _ensure_builtins()
    if name not in _REGISTRY:
        raise UnknownControllerError(_unknown_message(name))
    return _REGISTRY[name]


def bound_of(spec: ControllerSource, given: float | None = None) -> float:
    """The plant torque limit [Nm] a controller spec runs under: ``given`` when not None; else its registry
    entry's; for a policy file its action scale (the learned entries' convention,
    `workbench.controllers.sac.DEFAULT_TORQUE` unless the exported actor says otherwise); else (other
    specs, objects, factories) 6 Nm."""
    if given is not None:
        return float(given)
    if not isinstance(spec, str):
        return DEFAULT_BOUND
    spec = spec_of(spec)
    _ensure_builtins()
    e = _REGISTRY.get(spec)
    if e is not None:
        return e.bound
    policy = _policy_file(spec)
    if policy is not None:
        from workbench.controllers.sac import DEFAULT_TORQUE, load_actor

        if policy.suffix.lower() == ".npz":
            return float(load_actor(policy).metadata.get("torque", DEFAULT_TORQUE))
        return DEFAULT_TORQUE
    return DEFAULT_BOUND


def registration(spec: str) -> dict[str, Any] | None:
    """What a registered ``spec`` is registered as (entry point, systems, plant torque, data files), as a
    JSON-ready dict for cache keys; None for the other forms of spec."""
    _ensure_builtins()
    e = _REGISTRY.get(spec_of(spec))
    if e is None:
        return None
    found = {"entry_point": e.entry_point, "systems": list(e.systems), "bound": e.bound,
             "data_files": list(e.data_files)}  # fmt: skip
    return found | ({"suites": list(e.suites)} if e.suites else {})


def source_modules(spec: str, system: System) -> tuple[str | Path, ...]:
    """Where the code of ``spec`` starts: the module (name) or Python file (path) that defines it.

    A registered name: its entry point's module; ``module:attr``: the module; ``file.py:attr``: the file; an
    installed plug-in: its entry point's module; a policy file: the system's policy loader's module. Empty for
    a spec that names none of these (building it fails).
    """
    spec = spec_of(spec)
    _ensure_builtins()
    if spec in _REGISTRY:
        return (_REGISTRY[spec].entry_point.partition(":")[0],)
    if _policy_file(spec) is not None:
        return (system.model.policy_loader.partition(":")[0],)
    path = plugin_file(spec)
    if path is not None:
        return (path.resolve(),)
    if ":" in spec:
        return (spec.rpartition(":")[0],)
    plugins = _plugin_entry_points()
    return (plugins[spec].module,) if spec in plugins else ()


def _unknown_message(spec: str) -> str:
    known = names() + sorted(_plugin_entry_points())
    return (
        f"unknown controller {spec!r}; registered: {', '.join(known)}. Plug-ins are given as "
        "'package.module:attr' or 'path/to/file.py:attr'." + did_you_mean(spec, known)
    )


def _plugin_entry_points() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def slug(spec: str) -> str:
    """File-system name of a controller's name (its folder under ``<out>/<system>/``; never hidden: no leading
    dot)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", spec).strip("_.") or "controller"


def plugin_file(spec: str) -> Path | None:
    """The Python file a ``path/to/file.py:attr`` spec names (None for names and ``module:attr`` specs); the file
    need not exist."""
    target = spec_of(spec).rpartition(":")[0]
    return Path(target) if target.endswith(".py") or "/" in target or "\\" in target else None


def load_attr(spec: str) -> Any:
    """Load ``attr`` from ``module:attr`` or ``path/to/file.py:attr``."""
    spec = spec_of(spec)
    target, _, attr = spec.rpartition(":")
    if not target or not attr:
        raise UnknownControllerError(f"controller spec {spec!r} must look like 'module:attr' or 'file.py:attr'")
    path = plugin_file(spec)
    if path is not None:
        if not path.is_file():
            raise UnknownControllerError(f"controller file {target!r} does not exist (from spec {spec!r})")
        module_name = f"workbench_plugin_{abs(hash(str(path.resolve())))}"
        folder = str(path.resolve().parent)
        if folder not in sys.path:  # its own modules beside it import as they do when it runs as a script
            sys.path.insert(0, folder)
        module_spec = importlib.util.spec_from_file_location(module_name, path)
        if module_spec is None or module_spec.loader is None:
            raise UnknownControllerError(f"cannot load {target!r} as a Python file")
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[module_name] = module
        try:
            module_spec.loader.exec_module(module)
        except Exception as exc:
            del sys.modules[module_name]
            raise ConfigError(f"importing {target!r} failed: {type(exc).__name__}: {exc}") from exc
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise UnknownControllerError(f"cannot import module {target!r} of spec {spec!r}: {exc}") from exc
    if not hasattr(module, attr):
        public = [n for n in dir(module) if not n.startswith("_")]
        raise UnknownControllerError(f"{target!r} has no attribute {attr!r}" + did_you_mean(attr, public))
    return getattr(module, attr)


def _call(factory: Callable[..., Any], spec: str, *args: Any) -> Any:
    if not callable(factory):
        raise ConfigError(f"{spec!r} is not callable: it must be a class or a factory returning a controller")
    try:
        inspect.signature(factory).bind(*args)
    except TypeError as exc:
        expected = "factory(system)" if args else "a zero-argument callable"
        raise ConfigError(f"{spec!r} must be {expected}: {exc}") from exc
    except ValueError:  # builtins without a signature
        pass
    return factory(*args)


POLICY_SUFFIXES = (".npz", ".zip")


def _policy_file(spec: str) -> Path | None:
    """``spec`` as a learned-policy file path, or None when it is another form of spec."""
    return Path(spec) if spec.lower().endswith(POLICY_SUFFIXES) and ":" not in spec else None


def _policy_controller(policy: Path, system: System) -> Any:
    """The controller of a learned-policy file on ``system``: its plant model's loader
    (`workbench.models.systems.PlantModel.policy_loader`)."""
    return load_attr(system.model.policy_loader)(policy, system)


def make(spec: str, system: str | System) -> Any:
    """Build the controller named by ``spec`` for ``system`` (a name or a `System`; see the module docstring for
    the forms)."""
    spec = spec_of(spec)
    system = get_system(system)
    _ensure_builtins()
    policy = _policy_file(spec)
    if policy is not None and spec not in _REGISTRY:
        return _policy_controller(policy, system)
    if spec in _REGISTRY:
        e = _REGISTRY[spec]
        if system.name not in e.systems:
            raise UnsupportedSystemError(
                f"controller {spec!r} is defined for {', '.join(e.systems)}, not the {system.name}; registered "
                f"controllers for the {system.name}: {', '.join(names(system)) or 'none'}"
            )
        missing = missing_files(spec)
        if missing:
            raise DataFormatError(f"controller {spec!r} needs {', '.join(missing)}, which is not there (yet)")
        made = _call(load_attr(e.entry_point), spec, system if e.factory_argument == "system" else system.name)
        _name(made, spec)
        return made
    if ":" in spec:
        return _call(load_attr(spec), spec)
    plugins = _plugin_entry_points()
    if spec in plugins:
        return _call(plugins[spec].load(), spec)
    raise UnknownControllerError(_unknown_message(spec))


def _name(controller: object, name: str) -> None:
    """Let a built-in controller show the registered name it was built under in its ``repr``."""
    from workbench.controllers.base import BatchControllerBase

    if isinstance(controller, BatchControllerBase):
        controller.registered_as = name


def _is_controller(obj: object) -> bool:
    from workbench.controllers.base import is_batch_controller, is_scalar_controller

    if isinstance(obj, type):  # a class has the methods too, unbound: it is a factory
        return False
    return is_batch_controller(obj) or is_scalar_controller(obj)


def label(controller: ControllerSource) -> str:
    """The name a controller goes by in reports.

    A spec is its own name, except a plug-in file's ``path/to/file.py:attr``, which is ``file.py:attr`` (a
    `RowName`: the same row whatever the path it was typed with); a controller object goes by its class's name
    and a short digest of its settings (``EnergyLQR-3fa2c1``: two configurations of one class are two rows); a
    factory by its name.
    """
    if isinstance(controller, RowName):
        return controller
    if isinstance(controller, str):
        path = plugin_file(controller)
        if path is None:
            return controller
        return RowName(f"{path.name}:{controller.rpartition(':')[2]}", controller)
    if _is_controller(controller):
        digest = settings_digest(controller)
        return type(controller).__name__ + (f"-{digest}" if digest else "")
    return (
        getattr(controller, "__qualname__", None) or getattr(controller, "__name__", None) or type(controller).__name__
    )


def named(controller: ControllerSource, name: str) -> ControllerSource:
    """``controller`` under the row name ``name`` in a compare: a spec as a `RowName` (built, keyed and cached
    as the spec), an object or a factory as a factory of that name."""
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"a controller's name must be a non-empty string, got {name!r}")
    if isinstance(controller, str):
        return RowName(name, controller)

    def factory(system: str) -> Any:  # called by `build` with the system's name, as a user's factory is
        return build(controller, get_system(system))[0]

    factory.__qualname__ = factory.__name__ = name
    return factory


def settings_digest(controller: object, length: int = 6) -> str:
    """A short digest of a controller object's settings: its attributes that are numbers, strings, arrays,
    dataclasses and containers of them (not its modules, functions or solver objects); "" without any."""
    import hashlib

    import numpy as np

    def canonical(value: Any, depth: int) -> Any:
        if value is None or isinstance(value, bool | int | float | complex | str | bytes):
            return repr(value)
        if isinstance(value, np.generic):
            return repr(value.item())
        if isinstance(value, np.ndarray):
            if value.dtype == object or value.size > 1_000_000:
                return None
            return (str(value.dtype), value.shape, hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest())
        if depth <= 0:
            return None
        if isinstance(value, list | tuple):
            return [canonical(v, depth - 1) for v in value]
        if isinstance(value, dict):
            return sorted((str(k), canonical(v, depth - 1)) for k, v in value.items())
        fields = getattr(value, "__dict__", None)
        if isinstance(fields, dict) and not isinstance(value, type) and not callable(value):
            return (type(value).__qualname__, canonical(fields, depth - 1))
        return None

    state = getattr(controller, "__dict__", None)
    found = canonical(state, 4) if isinstance(state, dict) else None
    if not found:
        return ""
    return hashlib.sha256(repr(found).encode()).hexdigest()[:length]


def build(controller: ControllerSource, system: System) -> tuple[Any, str]:
    """A controller and its `label` from a spec, a controller object or a factory.

    Parameters
    ----------
    controller : str, controller or callable
        A spec (see `make`); an object with the scalar or batch protocol (returned as it is); or a callable
        returning one, called as ``factory(system)`` with the system's name when one positional argument binds
        to its signature, else ``factory()``.
    system : System
        The system (any: objects and factories are not model-bound).

    Raises
    ------
    UnsupportedSystemError
        A registered name that is not defined for ``system`` (the message lists those that are).
    ConfigError
        ``controller`` is none of these, or the factory returned something that is not a controller.
    """
    if isinstance(controller, str):
        made = make(controller, system)
        if not _is_controller(made):
            raise ConfigError(f"{spec_of(controller)!r} gave {_not_a_controller(made)}")
        return made, label(controller)
    if _is_controller(controller):
        return controller, label(controller)
    if callable(controller):
        name = label(controller)
        made = _call(controller, name, system.name) if _takes_system(controller) else _call(controller, name)
        if not _is_controller(made):
            raise ConfigError(f"factory {name!r} returned {_not_a_controller(made)}")
        return made, name
    if callable(getattr(controller, "get_control_output", None)) or callable(
        getattr(controller, "get_control_output_batch", None)
    ):
        raise ConfigError(f"the controller is {_not_a_controller(controller)}")
    raise ConfigError(
        f"a controller must be a spec string, a controller object or a factory, got {_not_a_controller(controller)}"
    )


def _not_a_controller(obj: object) -> str:
    """What ``obj`` is, as no controller: ``"a NoReset, which has no reset() method (...)"``, or ``"an int,
    not a controller (...)"``."""
    kind = type(obj).__name__
    article = "an" if kind[:1].lower() in "aeiou" else "a"
    protocol = ("a controller needs reset() and get_control_output(x, t), or reset_batch(n) and "
                "get_control_output_batch(x, t, index)")  # fmt: skip
    scalar = [m for m in ("reset", "get_control_output") if not callable(getattr(obj, m, None))]
    batch = [m for m in ("reset_batch", "get_control_output_batch") if not callable(getattr(obj, m, None))]
    if len(scalar) == 1 or len(batch) == 1:
        missing = scalar if len(scalar) == 1 else batch
        return f"{article} {kind}, which has no {missing[0]}() method ({protocol})"
    return f"{article} {kind}, not a controller ({protocol})"


def _takes_system(factory: Callable[..., Any]) -> bool:
    """True when one positional argument binds to ``factory``'s signature (``f(system)``, ``f(system="acrobot")``,
    ``f(system, config=None)``, ``f(*args)``); False for ``f()``, for required keyword-only parameters and for a
    callable whose signature cannot be read."""
    try:
        inspect.signature(factory).bind("acrobot")
    except (TypeError, ValueError):
        return False
    return True


_BUILTINS_LOADED = False


def _ensure_builtins() -> None:
    global _BUILTINS_LOADED
    if not _BUILTINS_LOADED:
        _BUILTINS_LOADED = True
        builtins = importlib.import_module("workbench.builtin_controllers")
        for args, options in builtins.BUILTINS:
            register(*args, **options)
            _REGISTRY[args[0]] = replace(_REGISTRY[args[0]], factory_argument="system")
