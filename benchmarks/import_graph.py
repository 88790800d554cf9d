"""The project's import graph: modules, import edges, layers and cycles, read from the source (nothing is run).

    .venv/bin/python benchmarks/import_graph.py [ROOT]

Nodes are the project's files under ``models/``, ``controllers/`` and ``workbench/`` (the first two are the
packages ``workbench.models`` and ``workbench.controllers``; a checkout from before they were, with top-level
``models`` and ``controllers`` packages, reads the same). An edge is an ``import`` (or an
``importlib.import_module`` of a literal name) of another project file: at import time (module level, outside
``if TYPE_CHECKING:``) or later (inside a function). Printed: the counts, the
cycles (strongly connected components) of the import-time graph and of the whole one, each module's layer (the
longest chain of import-time imports below it) and the imports against the direction models <- controllers <-
workbench.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from pathlib import Path

FOLDERS = ("models", "controllers", "workbench")
#: Folders that are subpackages of `workbench` (links inside ``workbench/``).
MOUNTED = {"workbench.models": "models", "workbench.controllers": "controllers"}


def project_files(root: Path) -> list[Path]:
    """Every Python file of the three folders (the links inside ``workbench/`` not followed twice)."""
    files = []
    for folder in FOLDERS:
        for path in sorted((root / folder).rglob("*.py")):
            rel = path.relative_to(root)
            if rel.parts[0] == "workbench" and len(rel.parts) > 1 and rel.parts[1] in ("models", "controllers"):
                continue
            files.append(rel)
    return files


def module_name(rel: Path) -> str:
    """``models/double_pendulum/symbolic.py`` -> ``workbench.models.double_pendulum.symbolic``."""
    parts = list(rel.with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    if parts[0] in ("models", "controllers"):
        parts = ["workbench", *parts]
    return ".".join(parts)


def resolve(name: str, modules: dict[str, Path]) -> Path | None:
    """The project file an imported name is in (a legacy top-level ``models.x`` too), or None."""
    if name.split(".")[0] in ("models", "controllers"):
        name = f"workbench.{name}"
    while name:
        if name in modules:
            return modules[name]
        name = name.rpartition(".")[0]
    return None


def _type_checking_nodes(tree: ast.Module) -> set[int]:
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            inside |= {id(n) for child in node.body for n in ast.walk(child)}
    return inside


def imports(root: Path, rel: Path) -> tuple[list[str], list[str]]:
    """Names imported at import time and later (in functions) by one file; ``TYPE_CHECKING`` ones left out."""
    tree = ast.parse((root / rel).read_text(), filename=str(rel))
    skip = _type_checking_nodes(tree)
    in_functions = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                    for n in ast.walk(f) if n is not f}  # fmt: skip
    package = module_name(rel) if rel.name == "__init__.py" else module_name(rel).rpartition(".")[0]
    now: list[str] = []
    later: list[str] = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join([*package.split(".")[: len(package.split(".")) - node.level + 1], base]).strip(".")
            names = [f"{base}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Call) and ast.unparse(node.func).endswith("import_module") and node.args:
            first = node.args[0]  # importlib.import_module("a.b"): a lazy import by name
            names = [first.value] if isinstance(first, ast.Constant) and isinstance(first.value, str) else []
        (later if id(node) in in_functions else now).extend(names)
    return now, later


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's components with more than one node (or a self-loop)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    sys.setrecursionlimit(10_000)

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def layers(graph: dict[str, set[str]]) -> dict[str, int]:
    """The longest chain of imports below each module (0: imports no project module); cycles counted once."""
    depth: dict[str, int] = {}

    def walk(v: str, seen: frozenset[str]) -> int:
        if v in depth:
            return depth[v]
        below = [walk(w, seen | {v}) + 1 for w in graph.get(v, ()) if w not in seen and w != v]
        depth[v] = max(below, default=0)
        return depth[v]

    for v in sorted(graph):
        walk(v, frozenset())
    return depth


def _family(path: str) -> int:
    return {"models": 0, "controllers": 1}.get(path.split("/")[0], 2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", default=".", help="the checkout (default: here)")
    args = parser.parse_args()
    root = Path(args.root).resolve()
    files = project_files(root)
    modules = {module_name(rel): rel for rel in files}
    now_graph: dict[str, set[str]] = defaultdict(set)
    all_graph: dict[str, set[str]] = defaultdict(set)
    for rel in files:
        now, later = imports(root, rel)
        for names, graphs in ((now, (now_graph, all_graph)), (later, (all_graph,))):
            for name in names:
                target = resolve(name, modules)
                if target is not None and target != rel:
                    for graph in graphs:
                        graph[rel.as_posix()].add(target.as_posix())
    n_now = sum(len(v) for v in now_graph.values())
    n_all = sum(len(v) for v in all_graph.values())
    print(f"modules {len(files)}, import edges {n_all} ({n_now} at import time, {n_all - n_now} in functions)")
    for label, graph in (("import-time", now_graph), ("all imports", all_graph)):
        cycles = strongly_connected(graph)
        print(f"cycles ({label}): {len(cycles)}")
        for cycle in cycles:
            print("  " + " <-> ".join(cycle))
    depth = layers(now_graph)
    print(f"layers (import time): {max(depth.values(), default=0) + 1}")
    against = [(a, b) for a, targets in all_graph.items() for b in targets if _family(b) > _family(a)]
    print(f"imports against models <- controllers <- workbench: {len(against)}")
    for a, b in sorted(against):
        print(f"  {a} -> {b}")


if __name__ == "__main__":
    main()
