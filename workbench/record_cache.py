"""The cache behind `workbench compare`: keys, dependencies and the stored parts of a record.

A part (one entry's performance run, one seed's grid, ...) is stored with its key and the files it depended on,
each with its hash, and is reused while the key is the same and none of those files changed. The key names what
was asked (spec, system, seed, protocol, plant torque, the entry's registration, a plug-in file's hash). The
dependencies are what the answer was computed from:

- the **import closure** of the part's code: the module that defines the entry (its factory, plug-in file or
  policy loader) and the modules that run the protocol (`evaluation roots`), followed through every ``import``
  in them (at any depth, lazy ones inside functions included) and through ``"package.module:attr"`` strings
  (the registry's lazy references), within the project's packages;
- the files opened while the part ran and while its controller was built (trajectories, policies, data files,
  and the source of any module imported for the first time then).

So an edit to one controller module makes stale only the records of the entries that import it, and an edit to
the registrations (``workbench/builtin_controllers.py``) only the entries whose registration changed. Modules
that hand arguments on and cannot change a number (`NOT_RESULT_MODULES`) are never dependencies.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import re
import sys
from collections.abc import Callable, Collection, Iterable
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench import registry
from workbench.models.systems import PLANT_MODELS, System
from workbench.models.tables import atomic_write
from workbench.provenance import provenance
from workbench.registry import slug

if TYPE_CHECKING:
    from workbench.registry import ControllerSource

__all__ = [
    "NOT_RESULT_MODULES",
    "Built",
    "computed_part",
    "controller_key",
    "dependencies",
    "import_closure",
    "load_cached",
    "reused_or_computed",
    "seed_cache",
    "unchanged",
]

ROOT = Path(__file__).resolve().parents[1]
#: The project's package (an import of anything else is not followed).
PACKAGES = ("workbench",)
#: The top-level folders that are subpackages of `workbench` (``workbench/models`` links to ``models/``):
#: folder -> module name. Files are named by their real path (``models/double_pendulum/parameters.py``).
MOUNTED = {"models": "workbench.models", "controllers": "workbench.controllers"}
#: Directories under the project whose files are outputs or environments, never dependencies.
NOT_DEPENDENCIES = (".venv", ".cache", ".git", "reports", "out")
#: Modules on the way to a compare that cannot change a result: the command line, the public API's entrance,
#: the comparison loop and the suites' compare steps (`workbench.comparison`, `workbench.suites.base` and each
#: suite's ``suite.py``: the parts they compute are listed with the modules that compute them), this cache, the
#: Ray backend (it hands the arguments on; what a result depends on is in its key, and Ray's results are the
#: local ones, tested), the leaderboard, its statistics, the published rows, the site (built from the stored
#: records every time) and the registrations (each entry's own registration is part of its key). They are
#: neither hashed nor followed.
NOT_RESULT_MODULES = ("workbench/__init__.py", "workbench/api.py", "workbench/cli/__init__.py",
                      "workbench/cli/__main__.py", "workbench/cli/common.py", "workbench/cli/evaluate.py",
                      "workbench/cli/training.py", "workbench/comparison.py",
                      "workbench/suites/__init__.py", "workbench/suites/base.py", "workbench/suites/v2/suite.py",
                      "workbench/suites/cartpole/suite.py", "workbench/record_cache.py", "workbench/progress.py",
                      "workbench/distributed.py", "workbench/leaderboard.py", "workbench/provenance.py",
                      "workbench/suites/v2/published.py", "workbench/site.py", "workbench/statistics.py",
                      "workbench/builtin_controllers.py")  # fmt: skip
#: Modules of which only the imports run at import time are followed, not those inside functions nor the
#: ``"module:attr"`` strings: the registry loads every kind of spec (policy files with `workbench.controllers.sac` or
#: the
#: cart-pole's loader), and what one spec uses is that spec's own start (`workbench.registry.source_modules`).
TOP_LEVEL_ONLY = ("workbench/registry.py",)
#: A ``"package.module"`` or ``"package.module:attr"`` string naming a project module (a lazy reference).
_REFERENCE = re.compile(rf"^(?:{'|'.join(PACKAGES)})(?:\.\w+)*(?::\w+)?$")
#: References that are not followed: the plant models' policy-file loaders
#: (`workbench.models.systems.PlantModel.policy_loader`), which only a policy-file spec uses; that spec's own start
#: names its loader (`workbench.registry.source_modules`).
NOT_FOLLOWED = frozenset(model.policy_loader for model in PLANT_MODELS)


# -- the import closure ----------------------------------------------------------------------------------------


def module_file(name: str, root: Path = ROOT) -> Path | None:
    """The project file of module ``name`` (``a/b.py`` or the package's ``a/b/__init__.py``), or None."""
    parts = name.split(".")
    if parts[0] not in PACKAGES:
        return None
    if len(parts) > 1 and f"workbench.{parts[1]}" in MOUNTED.values():
        parts = parts[1:]  # workbench.models.x lives in models/x.py
    base = root.joinpath(*parts)
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


@lru_cache(maxsize=512)
def _references(path: Path, stamp: tuple[int, int]) -> tuple[tuple[str, ...], tuple[str, ...], dict[str, str]]:
    """Modules ``path`` imports when it is imported, modules it imports later (in functions) or names in a
    reference string, and its lazy re-exports (name -> module), from its syntax tree (``stamp``: size and
    mtime, so an edited file is read again)."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    package = _package_of(path)
    now: list[str] = []
    later: list[str] = []
    exports: dict[str, str] = {}
    in_functions = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
                    for n in ast.walk(f) if n is not f}  # fmt: skip
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node.module, node.level, package)
            names = [base, *(f"{base}.{alias.name}" for alias in node.names)]  # submodules imported by name
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str) and _REFERENCE.match(node.value)
              and node.value not in NOT_FOLLOWED):  # fmt: skip
            module, _, attr = node.value.partition(":")
            later.append(module)
            if attr:
                exports.setdefault(attr, module)
        (later if id(node) in in_functions else now).extend(names)
    return tuple(dict.fromkeys(now)), tuple(dict.fromkeys(later)), exports


def _package_of(path: Path) -> str:
    """The package a project file is in ("" outside the project: its relative imports are not followed)."""
    path = path.resolve()
    return _dotted(path.relative_to(ROOT).parts[:-1]) if path.is_relative_to(ROOT) else ""


def _dotted(parts: tuple[str, ...] | list[str]) -> str:
    """The module name of a project folder's path parts (``("models", "x")`` -> ``"workbench.models.x"``)."""
    if parts and parts[0] in MOUNTED:
        return ".".join([MOUNTED[parts[0]], *parts[1:]])
    return ".".join(parts)


def _absolute(module: str | None, level: int, package: str) -> str:
    if level == 0:
        return module or ""
    if not package:
        return ""
    base = package.split(".")[: len(package.split(".")) - (level - 1)]
    return ".".join([*base, module] if module else base)


def _stamp(path: Path) -> tuple[int, int]:
    stat = path.stat()
    return stat.st_size, stat.st_mtime_ns


def import_closure(roots: Iterable[str | Path], *, skip: Collection[str] = NOT_RESULT_MODULES) -> set[Path]:
    """Project files reachable from ``roots`` (module names or Python files) through their imports.

    A package's ``__init__.py`` is included with every module under it (importing the module runs it). An
    ``from package import name`` whose ``name`` is not a module follows the package's lazy re-export of it (a
    ``"module:name"`` string in the package's ``__init__``), else the package itself. Files of ``skip`` (paths
    relative to the project) are neither included nor followed; of `TOP_LEVEL_ONLY` only the imports that run
    when the module is imported.
    """
    seen: set[Path] = set()
    todo: list[str | Path] = list(roots)
    while todo:
        item = todo.pop()
        path = Path(item) if isinstance(item, Path) else module_file(item)
        if path is None:
            if isinstance(item, str) and "." in item:  # ``from package import name``: a re-exported name?
                todo.extend(_reexport(*item.rsplit(".", 1)))
            continue
        path = path.resolve()
        inside = path.is_relative_to(ROOT)
        rel = path.relative_to(ROOT).as_posix() if inside else ""
        if path in seen or rel in skip or path.suffix != ".py" or not path.is_file():
            continue
        seen.add(path)  # a plug-in file outside the project is followed (`dependencies` leaves it out)
        now, later, _ = _references(path, _stamp(path))
        todo.extend(now)
        todo.extend(later if rel not in TOP_LEVEL_ONLY else ())
        todo.extend(_parents(rel) if inside else ())
    return seen


def _parents(rel: str) -> list[str]:
    """The packages above a project file (their ``__init__`` runs when it is imported)."""
    parts = rel.removesuffix(".py").split("/")[:-1]
    names = [_dotted(parts[: i + 1]) for i in range(len(parts))]
    return ["workbench", *names] if parts and parts[0] in MOUNTED else names


def _reexport(package: str, name: str) -> list[str]:
    init = module_file(package)
    if init is None or init.name != "__init__.py":
        return []
    _, _, exports = _references(init, _stamp(init))
    return [exports[name]] if name in exports else []


# -- dependencies and keys --------------------------------------------------------------------------------------


class Opened:
    """Paths opened while `paths` is a set (a ``sys`` audit hook, installed once and then only gated)."""

    paths: set[str] | None = None
    installed = False

    @classmethod
    def start(cls) -> None:
        if not cls.installed:

            def hook(event: str, args: tuple[Any, ...]) -> None:
                if event == "open" and cls.paths is not None and args and isinstance(args[0], (str, os.PathLike)):
                    cls.paths.add(os.path.abspath(os.fspath(args[0])))

            sys.addaudithook(hook)
            cls.installed = True
        cls.paths = set()

    @classmethod
    def stop(cls) -> set[str]:
        paths, cls.paths = cls.paths or set(), None
        return paths


def dependencies(files: Iterable[str | Path], outputs: Path, root: Path = ROOT) -> dict[str, str]:
    """Hashes of the project files among ``files``, by path relative to the project (outputs, environments and
    `NOT_RESULT_MODULES` left out)."""
    out = outputs.resolve()
    deps = {}
    for name in files:
        path = Path(name).resolve()
        if not path.is_file() or not _in_project(path, root) or path.is_relative_to(out) or path.suffix == ".pyc":
            continue
        rel = path.relative_to(root)
        if rel.as_posix() in NOT_RESULT_MODULES:
            continue
        deps[rel.as_posix()] = hashlib.sha256(path.read_bytes()).hexdigest()
    return dict(sorted(deps.items()))


def unchanged(deps: Any, root: Path = ROOT) -> bool:
    """True when every recorded dependency still has its hash (a record without the list is stale)."""
    if not isinstance(deps, dict) or not deps:
        return False
    for rel, digest in deps.items():
        if rel in NOT_RESULT_MODULES:
            continue
        path = root / rel
        if not path.is_file() or hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            return False
    return True


def _hash_paths(paths: Iterable[Path]) -> str:
    h = hashlib.sha256()
    for path in sorted(paths):
        if path.is_file():
            h.update(str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def controller_key(spec: str, *, system: System, seed: int | None, bound: float, robustness: bool,
                   protocol: str) -> str:  # fmt: skip
    """Cache key of a part of a controller's record: what was asked (the dependencies are checked apart).

    ``protocol``: the protocol's version (and the part's name where one protocol has several parts); a
    registered entry's registration and a plug-in file's hash are part of the key.
    """
    parts: dict[str, Any] = {"spec": spec, "system": system.name, "seed": seed, "bound": bound,
                             "robustness": robustness, "protocol": protocol}  # fmt: skip
    registration = registry.registration(spec)
    if registration is not None:
        parts["registration"] = registration
    plugin = registry.plugin_file(spec)
    if plugin is not None and plugin.is_file():
        parts["plugin"] = _hash_paths([plugin.resolve()])
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


# -- parts ------------------------------------------------------------------------------------------------------


class Built:
    """A controller built on first use, with the files its construction opened (policies, trajectories) and the
    module that defines it: every cached part that ran it depends on them."""

    def __init__(self, source: ControllerSource, system: System) -> None:
        self.source, self.system = source, system
        self.controller: Any = None
        self.opened: set[str] = set()

    def get(self) -> Any:
        if self.controller is None:
            outer = Opened.paths
            Opened.start()
            try:
                self.controller, _ = registry.build(self.source, self.system)
            finally:
                self.opened = Opened.stop()
                if outer is not None:
                    Opened.paths = outer | self.opened
        return self.controller

    def roots(self) -> list[str | Path]:
        """Where the controller's code starts: the defining module of a spec, else the loaded modules (an
        object or a factory is never cached; its record lists everything it could have used)."""
        if isinstance(self.source, str):
            return list(registry.source_modules(self.source, self.system))
        files = (Path(f).resolve() for m in list(sys.modules.values()) if (f := getattr(m, "__file__", None)))
        return [f for f in files if _in_project(f)]


def _in_project(path: Path, root: Path = ROOT) -> bool:
    """Whether a resolved file is the project's own (not under `NOT_DEPENDENCIES`: an environment inside the
    project holds thousands of loaded modules that are never dependencies, and reading each costs a parse)."""
    return path.is_relative_to(root) and path.relative_to(root).parts[0] not in NOT_DEPENDENCIES


def computed_part(work: Callable[[], dict[str, Any]], built: Built, outputs: Path,
                  evaluation: Iterable[str]) -> dict[str, Any]:  # fmt: skip
    """Run ``work`` and add its dependencies: the import closure of the controller's and the ``evaluation``
    modules, and the files it and the controller opened."""
    Opened.start()
    try:
        part = work()
    except BaseException:
        Opened.stop()
        raise
    opened = Opened.stop() | built.opened
    code = import_closure([*built.roots(), "workbench.registry", *evaluation])
    part["dependencies"] = dependencies(code | {Path(p) for p in opened}, outputs)
    return part


def load_cached(path: Path, key: str) -> dict[str, Any] | None:
    """The stored part at ``path`` if it was made for ``key`` and none of its dependencies changed."""
    if not path.is_file():
        return None
    try:
        stored = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    return stored if stored.get("key") == key and unchanged(stored.get("dependencies")) else None


def reused_or_computed(path: Path, key: str, work: Callable[[], dict[str, Any]], built: Built, *,
                       evaluation: Iterable[str], outputs: Path, force: bool, cached: bool,
                       store_if: Callable[[dict[str, Any]], bool] | None = None
                       ) -> tuple[dict[str, Any], bool]:  # fmt: skip
    """A cached part at ``path`` made for ``key``, or ``work``'s (stored there when ``cached`` and, if given,
    ``store_if(part)``: e.g. a failed run is not stored, so that it is retried next time); and whether it was
    computed."""
    part = None if force or not cached else load_cached(path, key)
    if part is not None:
        return part, False
    part = computed_part(work, built, outputs, evaluation) | {"key": key, "provenance": provenance()}
    if cached and (store_if is None or store_if(part)):
        atomic_write(path, json.dumps(part, indent=1))
    return part, True


def seed_cache(base: Path, spec: str, seed: int) -> Path:
    """Where one seed's robustness part of ``spec`` is stored under a system's reports."""
    return base / "cache" / slug(spec) / f"seed-{seed}.json"
