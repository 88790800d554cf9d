"""Whether this checkout keeps valid the cached parts that are valid in another checkout (e.g. ``main``'s).

Reads every cached part under ``OTHER/reports`` and counts those whose dependencies hold in ``OTHER`` but not here:
the parts a merge of this checkout would make the next compare recompute. Run:
``python benchmarks/cache_check.py /work/main``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from workbench.record_cache import ROOT, unchanged

other = Path(sys.argv[1]).resolve()
parts = sorted((other / "reports").glob("*/cache/**/*.json"))
valid = stale = 0
for path in parts:
    try:
        stored = json.loads(path.read_text())
    except (json.JSONDecodeError, OSError):
        continue
    deps = stored.get("dependencies") if isinstance(stored, dict) else None
    if not unchanged(deps, root=other):
        continue
    valid += 1
    if not unchanged(deps, root=ROOT):
        stale += 1
        changed = [rel for rel in deps if not unchanged({rel: deps[rel]}, root=ROOT)]
        print(f"  {path.relative_to(other)}: {', '.join(changed)}")
print(f"cached parts under {other}/reports: {len(parts)}; valid there: {valid}; of those stale here: {stale}")
sys.exit(1 if stale else 0)
