"""The published v3 rows (3rd AI Olympics, ICRA 2025, simulation stage), as records beside the computed ones.

The figures ship as package data (``workbench/data/published_v3.json``): 5 entries per robot, #swingups,
uptime [s] and score (uptime / 60) at full precision, as the project's spec (ai-olympics-v3 §4.1) transcribes
them from the leaderboard data (``dfki-ric-underactuated-lab/real_ai_gym_leaderboard``,
``data/<robot>/simulation_icra2025/<name>/scores_v3.csv``). Never recomputed. Each is one official run under
the schedule its place in the official process gave it (§4.4), so it has no seeded figure and no interval.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

from workbench.models.systems import DOUBLE_PENDULUM, System

__all__ = ["PUBLISHED_SOURCE", "published_records", "published_rows"]

PUBLISHED_SOURCE = "RealAIGym AI Olympics leaderboard, 3rd edition (ICRA 2025, v3 simulation), as published"


@cache
def _table() -> tuple[dict[str, Any], ...]:
    data = json.loads(resources.files("workbench").joinpath("data/published_v3.json").read_text())
    return tuple(data["simulation_v3"])


def published_rows(system: System) -> tuple[dict[str, Any], ...]:
    """The published rows of ``system`` in their rank order: controller, name, username, swingups, uptime [s],
    score."""
    name = system.require_model(DOUBLE_PENDULUM).name
    return tuple(sorted((r for r in _table() if r["system"] == name), key=lambda r: r["rank"]))


def published_records(system: System) -> tuple[dict[str, Any], ...]:
    """One record per published entry, in the form of the v3 suite's records (``source="published"``, the name
    suffixed ``(published)`` so that it never shadows ours; the official figure only)."""
    return tuple({"controller": f"{r['controller']} (published)", "system": r["system"], "protocol": "ai-olympics-v3",
                  "status": "ok", "source": "published",
                  "official": {"swingups": r["swingups"], "uptime": r["uptime"], "score": r["score"]},
                  "provenance": {"platform": PUBLISHED_SOURCE}} for r in published_rows(system))  # fmt: skip
