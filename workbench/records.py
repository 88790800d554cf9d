"""One row of a board as a value: `BoardRecord`, from the suites to the leaderboard, ``records.json`` and the site.

A suite's `workbench.suites.base.Suite.entry` (and ``failed``, ``references``, ``published``) gives one record per
row; the leaderboard (`workbench.leaderboard`) and the site (`workbench.site`) read it, and ``records.json`` is
its `BoardRecord.to_json`, read back by `BoardRecord.from_json`. The fields every suite has are typed; what only
one suite has (the v2 performance criteria and combined test, the cart-pole swing-up, the v3 official and seeded
figures, a published row's robustness) is in `BoardRecord.figures`, by the key it has in ``records.json``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["SOURCES", "BoardRecord", "as_record"]

#: Where a row comes from: computed here (a registered entry or a plug-in), the official leaderboard's published
#: figures, or a reference (a limit of the board's score, not an entry).
SOURCES = ("workbench", "published", "reference")
#: The names the control bound had in a ``records.json`` written before it was ``bound`` (read, never written).
_OLD_BOUND_NAMES = ("plant_torque", "force_limit")
_COMMON = {"controller", "system", "protocol", "source", "status", "error", "bound", "key", "seeds",
           "robustness_seeds", "provenance", "platforms", "dependencies", "note", *_OLD_BOUND_NAMES}  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class BoardRecord:
    """One row of a board: what was run, how it went, its figures and what produced them.

    Attributes
    ----------
    controller : str
        The row's name (a spec, a plug-in's ``file.py:Class``, ``"... (published)"``, a reference's name).
    system, protocol : str
        The system and the suite's protocol version.
    source : {"workbench", "published", "reference"}
        Computed here, the official leaderboard's figures, or a reference row (not ranked on the v2 boards).
    status : {"ok", "failed", "skipped"}
    error : str
        Why a row failed or was skipped ("" when ok).
    bound : float or None
        The control bound it ran under, in the plant's control unit (the double pendulum's torque [Nm], the
        cart-pole's force [N]).
    key : str
        The cache key of its first part (`workbench.record_cache.controller_key`).
    seeds : tuple of int
        The robustness seeds it ran.
    robustness_seeds : mapping
        Each seed's robustness sub-scores (and ``overall``) as fractions, by the seed as a string.
    figures : mapping
        The suite's own parts (``performance``, ``combined``, ``robustness_published``, ``swingup``, ``t_star``,
        ``official``, ``seeded``, ...), JSON-ready.
    provenance : mapping
        Versions, git commit and platform of the computation (`workbench.provenance`).
    platforms : tuple of str
        Every platform that computed a part (Ray: the workers').
    dependencies : mapping or None
        The files its parts depended on (left out of ``records.json``).
    note : str
        What a reference row is, for the board's reader ("" otherwise).
    """

    controller: str
    system: str
    protocol: str
    source: str = "workbench"
    status: str = "ok"
    error: str = ""
    bound: float | None = None
    key: str = ""
    seeds: tuple[int, ...] = ()
    robustness_seeds: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    figures: Mapping[str, Any] = field(default_factory=dict)
    provenance: Mapping[str, Any] = field(default_factory=dict)
    platforms: tuple[str, ...] = ()
    dependencies: Any = None
    note: str = ""

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ValueError(f"a record's source is one of {', '.join(SOURCES)}, got {self.source!r}")
        extra = _COMMON & set(self.figures)
        if extra:
            raise ValueError(f"{', '.join(sorted(extra))}: a record's own fields, not figures")

    @property
    def ok(self) -> bool:
        """Whether the row ran."""
        return self.status == "ok"

    def figure(self, name: str) -> Mapping[str, Any]:
        """The part ``name`` of `figures` (an empty mapping when the row has none)."""
        value = self.figures.get(name)
        return value if isinstance(value, Mapping) else {}

    def to_json(self, *, dependencies: bool = True) -> dict[str, Any]:
        """The record as ``records.json`` holds it (the common fields, then the figures; empty ones left out)."""
        data: dict[str, Any] = {"controller": self.controller, "system": self.system, "protocol": self.protocol,
                                "source": self.source, "bound": self.bound}  # fmt: skip
        if self.key:
            data["key"] = self.key
        data |= dict(self.figures)
        if self.provenance:
            data["provenance"] = dict(self.provenance)
        if dependencies and self.dependencies is not None:
            data["dependencies"] = self.dependencies
        data["status"] = self.status
        if self.error:
            data["error"] = self.error
        data["seeds"] = list(self.seeds)
        if self.robustness_seeds:
            data["robustness_seeds"] = {k: dict(v) for k, v in self.robustness_seeds.items()}
        if self.platforms:
            data["platforms"] = list(self.platforms)
        if self.note:
            data["note"] = self.note
        return data

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> BoardRecord:
        """A record from `to_json`'s form (or a ``records.json`` written before the typed record: same keys)."""
        bound = next((data[n] for n in ("bound", *_OLD_BOUND_NAMES) if n in data), None)
        return cls(
            controller=str(data["controller"]), system=str(data.get("system", "")),
            protocol=str(data.get("protocol", "")), source=str(data.get("source", "workbench")),
            status=str(data.get("status", "")), error=str(data.get("error") or ""),
            bound=float(bound) if bound is not None else None, key=str(data.get("key", "")),
            seeds=tuple(int(s) for s in data.get("seeds") or ()),
            robustness_seeds={str(k): dict(v) for k, v in (data.get("robustness_seeds") or {}).items()},
            figures={k: v for k, v in data.items() if k not in _COMMON},
            provenance=dict(data.get("provenance") or {}), platforms=tuple(data.get("platforms") or ()),
            dependencies=data.get("dependencies"), note=str(data.get("note") or ""),
        )  # fmt: skip


def as_record(value: BoardRecord | Mapping[str, Any]) -> BoardRecord:
    """``value`` as a `BoardRecord` (a mapping: `BoardRecord.from_json`)."""
    return value if isinstance(value, BoardRecord) else BoardRecord.from_json(value)
