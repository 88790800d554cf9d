"""The official leaderboard's published v2 rows, as records the leaderboard shows beside the computed ones.

The figures ship as package data (``workbench/data/published_v2.json``, source in ``workbench/data/README.md``)
and are never recomputed: a published row has one robustness value per sub-score (one seed), no interval.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

from workbench.models.systems import DOUBLE_PENDULUM, System

__all__ = ["PUBLISHED_SOURCE", "published_records"]

PUBLISHED_SOURCE = "RealAIGym AI Olympics leaderboard, 2nd edition (v2), as published"


@cache
def _table() -> dict[str, list[dict[str, Any]]]:
    data: dict[str, list[dict[str, Any]]] = json.loads(
        resources.files("workbench").joinpath("data/published_v2.json").read_text()
    )
    return data


def published_records(system: System) -> tuple[dict[str, Any], ...]:
    """One record per official entry of ``system`` (7), in the form `workbench.comparison` writes, with
    ``source="published"``; the controller name gets a ``(published)`` suffix so that it never shadows ours."""
    name = system.require_model(DOUBLE_PENDULUM).name
    table = _table()
    robustness = {r["controller"]: r for r in table["robustness_v2"] if r["system"] == name}
    records = []
    for perf in table["performance_v2"]:
        if perf["system"] != name:
            continue
        entry = perf["controller"]
        rob = {k: v for k, v in robustness[entry].items() if k not in ("system", "controller")}
        records.append({
            "controller": f"{entry} (published)", "system": name, "protocol": "ai-olympics-v2", "status": "ok",
            "source": "published", "performance": {"success": 1, **{k: v for k, v in perf.items()
                                                                     if k not in ("system", "controller")}},
            "robustness_published": rob, "provenance": {"platform": PUBLISHED_SOURCE},
        })  # fmt: skip
    return tuple(records)
