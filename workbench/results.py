"""What every result of the API shows and how it converts, written once (`ResultView`).

A result (`workbench.suites.v2.performance.PerformanceResult`, `workbench.suites.v2.grid.RobustnessResult`,
`workbench.suites.v2.combined.CombinedResult`, `workbench.suites.cartpole.protocol.SwingupResult`,
`workbench.suites.cartpole.protocol.CartPoleRobustnessResult`) names its headline figures (`ResultView.figures`)
and, for a protocol of many runs, how many ran and failed (`ResultView.counts`). From them come a ``repr`` of a
few lines (``print(result)`` in a terminal), the table of a notebook (``_repr_html_``) and the default
``to_frame()`` and ``to_json()``; a result with more to give (per-run rows, the perturbation profiles)
overrides those two. A result of many runs (`RunsView`: the v2 grid, our combined test, the cart-pole grid) has
its runs' table, counts and scores' row from its ``runs`` and ``summary()``.
"""

from __future__ import annotations

import json
import math
import textwrap
from collections.abc import Sequence
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["ResultView", "RunsView", "profiles_json", "run_counts"]

#: Width of a result's ``repr`` lines.
WIDTH = 100


class ResultView:
    """The shared views of a result: ``repr``, notebook table, ``to_frame``, ``to_json``, ``dumps``.

    Subclasses (frozen dataclasses declared with ``repr=False``, so that this ``__repr__`` is theirs) define
    `figures`, and `identity` and `counts` where they have more to say.
    """

    system: str

    def figures(self) -> dict[str, Any]:
        """The headline figures by name (numbers, booleans, None)."""
        raise NotImplementedError

    def identity(self) -> dict[str, Any]:
        """What identifies the result besides its figures (the system; a robustness result's seed)."""
        return {"system": self.system}

    def counts(self) -> str | None:
        """One line on the runs behind the figures (how many, how many failed), or None."""
        return None

    def to_frame(self) -> pd.DataFrame:
        """One row: the identity and the figures."""
        import pandas as pd

        return pd.DataFrame([{**self.identity(), **self.figures()}])

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict of the identity and the figures (a non-finite number is None)."""
        return {k: _json_value(v) for k, v in {**self.identity(), **self.figures()}.items()}

    def dumps(self) -> str:
        """`to_json` as indented JSON text."""
        return json.dumps(self.to_json(), indent=1)

    def _repr_html_(self) -> str:
        import pandas as pd

        table = pd.DataFrame([{**self.identity(), **self.figures()}]).to_html(index=False)
        counts = self.counts()
        return str(table) + (f"<p>{_html_escape(counts)}</p>" if counts else "")

    def __repr__(self) -> str:
        head = ", ".join(f"{k}={v!r}" for k, v in self.identity().items())
        body = ", ".join(f"{k}={_short(v)}" for k, v in self.figures().items())
        lines = [f"{type(self).__name__}({head})"]
        lines += textwrap.wrap(body, WIDTH, initial_indent="  ", subsequent_indent="  ")
        counts = self.counts()
        if counts:
            lines += textwrap.wrap(counts, WIDTH, initial_indent="  ", subsequent_indent="  ")
        return "\n".join(lines)


class RunsView(ResultView):
    """The views of a result of many runs under one seed: figures from `summary`, the system and the seed as its
    identity, the runs counted (`run_counts`), ``to_frame()`` one row per run (`run_row`) and ``scores_frame()``
    one row of the scores.

    Subclasses (frozen dataclasses with ``system``, ``seed`` and ``runs``, each run a dataclass) define `summary`.
    """

    seed: int
    runs: Sequence[Any]

    def summary(self) -> dict[str, float]:
        """The result's scores by name."""
        raise NotImplementedError

    def figures(self) -> dict[str, Any]:
        """The scores of `summary`."""
        return dict(self.summary())

    def identity(self) -> dict[str, Any]:
        return {"system": self.system, "seed": self.seed}

    def counts(self) -> str:
        return run_counts(self.runs)

    def run_row(self, run: Any) -> dict[str, Any]:
        """One run as a row of `to_frame` (its fields)."""
        return asdict(run)

    def to_frame(self) -> pd.DataFrame:
        """One row per run (`run_row`)."""
        import pandas as pd

        return pd.DataFrame([self.run_row(r) for r in self.runs])

    def scores_frame(self) -> pd.DataFrame:
        """One row: the system, the seed and the scores of `summary`."""
        import pandas as pd

        return pd.DataFrame([{"system": self.system, "seed": self.seed, **self.summary()}])


def profiles_json(profiles: Sequence[Any]) -> dict[str, list[Any]]:
    """The perturbation profiles a result used (`workbench.perturbations.PerturbationProfile`), by field, so that
    its runs can be replayed: ``{"mu": [...], "sigma": [...], "amplitude": [...]}``."""
    return {k: [getattr(p, k).tolist() for p in profiles] for k in ("mu", "sigma", "amplitude")}


def run_counts(runs: Any, what: str = "runs") -> str:
    """``"722 runs: 530 successful, 2 failed in the controller (e.g. ...)"`` of runs with ``success`` and
    ``failure``; ``.to_frame()`` has one row per run."""
    runs = list(runs)
    ok = sum(bool(getattr(r, "success", False)) for r in runs)
    failed = [r.failure for r in runs if getattr(r, "failure", None)]
    text = f"{len(runs)} {what}: {ok} successful"
    if failed:
        example = failed[0] if len(failed[0]) <= 80 else failed[0][:77] + "..."
        text += f", {len(failed)} failed in the controller (e.g. {example})"
    return text + "; .to_frame() has one row per run"


def _short(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    text = str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _json_value(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _html_escape(text: str) -> str:
    import html

    return html.escape(text)
