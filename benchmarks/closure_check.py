"""Which files changed on this branch (against ``main``) lie in the import closure of a cached part.

Prints each part's code roots with the changed files in their closure (none: the committed caches stay valid),
then every registered controller's closure likewise. Run: ``python benchmarks/closure_check.py [BASE]``.
"""

from __future__ import annotations

import subprocess
import sys

from workbench import registry
from workbench.models.systems import SYSTEMS
from workbench.record_cache import ROOT, import_closure
from workbench.suites.cartpole import suite as cartpole_suite
from workbench.suites.v2 import suite as v2_suite
from workbench.suites.v3 import suite as v3_suite

base = sys.argv[1] if len(sys.argv) > 1 else "main"
changed = subprocess.run(["git", "diff", "--name-only", base], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.split()  # fmt: skip
untracked = subprocess.run(["git", "ls-files", "--others", "--exclude-standard"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()  # fmt: skip
files = {(ROOT / f).resolve() for f in [*changed, *untracked]}
print(f"changed or new files against {base}: {len(files)}")
roots = {"v2 performance": v2_suite._PERFORMANCE_CODE, "v2 grid": v2_suite._GRID_CODE,
         "v2 combined": v2_suite._COMBINED_CODE, "cartpole swingup": cartpole_suite._SWINGUP_CODE,
         "cartpole grid": cartpole_suite._GRID_CODE, "v3 official": v3_suite._OFFICIAL_CODE,
         "v3 seeded": v3_suite._SEEDED_CODE}  # fmt: skip
bad = 0
for name, code in roots.items():
    hit = sorted(str(p.relative_to(ROOT)) for p in import_closure([*code, "workbench.registry"]) & files)
    bad += len(hit)
    print(f"{name:18s} {code}: {hit or 'no changed file'}")
for system in SYSTEMS.values():
    for spec in registry.names(system):
        modules = registry.source_modules(spec, system)
        hit = sorted(str(p.relative_to(ROOT)) for p in import_closure([*modules, "workbench.registry"]) & files)
        bad += len(hit)
        if hit:
            print(f"controller {spec} ({system.name}): {hit}")
print(f"registered controllers checked on {', '.join(SYSTEMS)}; changed files in a cached part's closure: {bad}")
sys.exit(1 if bad else 0)
