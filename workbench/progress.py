"""Progress: one small protocol for every long call, and the two displays of the command line.

Every verb that runs for more than a moment takes ``progress(task, done, total)``: ``task`` names what runs
(``"performance"``, a grid test such as ``"model"``, or in a compare ``"<entry>: <stage>"``), ``done`` of ``total``
simulation steps are finished. The command line shows it as rich bars on a terminal (`display`) and as plain
lines elsewhere (`LineProgress`: a log file, CI); a notebook may pass any function.
"""

from __future__ import annotations

from typing import Any, Protocol

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

__all__ = ["LineProgress", "ProgressCallback", "display", "entry_of"]


class ProgressCallback(Protocol):
    """``progress(task, done, total)``: ``done`` of ``total`` steps of ``task`` are finished."""

    def __call__(self, task: str, done: int, total: int) -> None: ...


def entry_of(task: str) -> str:
    """The entry of a compare's task ``"<entry>: <stage>"`` (an entry's spec never holds ``": "``)."""
    return task.partition(": ")[0]


def display(console: Console, *, lines: bool = False) -> Progress | LineProgress:
    """Rich bars on a terminal; elsewhere (a log file, CI) nothing, or with ``lines`` (the commands that run for
    minutes) a line per stage and every half minute."""
    if lines and not console.is_terminal:
        return LineProgress(console.file)
    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        TimeRemainingColumn(), console=console, disable=not console.is_terminal,
    )  # fmt: skip


class LineProgress:
    """The part of `rich.progress.Progress` the commands use, as plain lines for a stream that is no terminal.

    A task's line is written when it starts, when its description (its stage) changes, when it completes, and
    otherwise at most every ``every`` seconds: ``description  done/total (percent)  elapsed``.
    """

    def __init__(self, stream: Any, every: float = 30.0, clock: Any = None) -> None:
        import time

        self.stream, self.every = stream, every
        self._clock = clock if clock is not None else time.monotonic
        self._tasks: dict[TaskID, dict[str, Any]] = {}

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def add_task(self, description: str, total: float | None = None) -> TaskID:
        task = TaskID(len(self._tasks))
        now = self._clock()
        self._tasks[task] = {
            "description": description,
            "total": total,
            "completed": 0,
            "start": now,
            "shown": now,
            "finished": False,
        }
        self._write(task)
        return task

    def update(self, task: TaskID, *, completed: float | None = None, total: float | None = None,
               description: str | None = None) -> None:  # fmt: skip
        state = self._tasks[task]
        changed = description is not None and description != state["description"]
        state.update({k: v for k, v in (("completed", completed), ("total", total), ("description", description))
                      if v is not None})  # fmt: skip
        now = self._clock()
        done = state["total"] is not None and state["completed"] >= state["total"]
        newly_done, state["finished"] = done and not state["finished"], done
        if changed or newly_done or now - state["shown"] >= self.every:
            state["shown"] = now
            self._write(task)

    def _write(self, task: TaskID) -> None:
        state = self._tasks[task]
        total, completed = state["total"], state["completed"]
        share = f"{completed:.0f}/{total:.0f} ({100 * completed / total:.0f} %)" if total else f"{completed:.0f}"
        elapsed = self._clock() - state["start"]
        print(f"{state['description']}  {share}  {elapsed:.0f} s", file=self.stream, flush=True)
