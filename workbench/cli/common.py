"""What the command line's modules share: the app, the consoles, the common options and the error edge."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, Literal

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from workbench.errors import WorkbenchError
from workbench.models.systems import CARTPOLE, DOUBLE_PENDULUM, SYSTEMS
from workbench.progress import LineProgress, display

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # click's plain help: option names are never cut, flags show no placeholder
    help="Optimal-control comparison workbench for underactuated robots: the AI Olympics v2 acrobot and "
    "pendubot, and a cart-pole.",
)
out = Console()
err = Console(stderr=True)


class _State:
    """The global options of this invocation (``--debug``)."""

    debug = False


def _version(value: bool) -> None:
    if value:
        from workbench import __version__

        print(f"workbench {__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    version: Annotated[
        bool, typer.Option("--version", help="print the version and exit", callback=_version, is_eager=True)
    ] = False,
    debug: Annotated[bool, typer.Option("--debug", help="show the full traceback of an error")] = False,
) -> None:
    """Optimal-control comparison workbench for underactuated robots: the AI Olympics v2 acrobot and pendubot,
    and a cart-pole. Run a command with --help for its options."""
    _State.debug = debug


#: Robustness seeds of `workbench compare` (and so of `make compare`): 5 seeds, see the README for the cost.
DEFAULT_SEEDS = "0-4"
BackendOpt = Annotated[
    str, typer.Option("--backend", help="local (this process, batched) or ray (chunks of runs on Ray workers)")
]
AddressOpt = Annotated[
    str | None, typer.Option("--address", help="a running Ray cluster HOST:PORT or 'auto' (default: start one here)")
]
ChunkOpt = Annotated[int | None, typer.Option("--chunk-size", help="grid runs per Ray task (default: 2 per worker)")]
KeepOpt = Annotated[
    bool,
    typer.Option(
        "--keep-workers", help="Ray: run on a pool of workers kept on the cluster for the next call (needs --address)"
    ),
]
SystemOpt = Annotated[str, typer.Option("--system", "-s", help=f"one of: {', '.join(SYSTEMS)}")]
#: The control bound of the actuated component, in the model's control unit.
BoundOpt = Annotated[
    float | None,
    typer.Option(
        "--bound",
        help=f"control bound of the actuated component [{DOUBLE_PENDULUM.control_units[0]} on the acrobot and "
        f"pendubot, {CARTPOLE.control_units[0]} on the cart-pole] (default: the entry's, 6 or 3 Nm; 2.5 N)",
    ),
]
#: The systems of the double pendulum's commands (trajectory optimisation): the acrobot and the pendubot.
PendulumSystemOpt = Annotated[Literal["acrobot", "pendubot"], typer.Option("--system", "-s", help="the system")]
ControllerOpt = Annotated[
    str,
    typer.Option(
        "--controller", "-c", help="registered name, package.module:attr, path/file.py:attr or a policy .npz/.zip"
    ),
]


def ray_backend(backend: str, address: str | None, chunk_size: int | None, keep_workers: bool = False) -> Any:
    """The `workbench.distributed.RayBackend` of the options, or None for the local backend."""
    if backend not in ("local", "ray"):
        raise WorkbenchError(f"--backend must be 'local' or 'ray', got {backend!r}")
    if backend == "local":
        if address is not None or chunk_size is not None or keep_workers:
            raise WorkbenchError("--address, --chunk-size and --keep-workers need --backend ray")
        return None
    from workbench.distributed import RayBackend

    if keep_workers and address is None:
        raise WorkbenchError("--keep-workers needs --address (a Ray instance started here ends with the call)")
    return RayBackend(address=address, chunk_size=chunk_size, keep_workers=keep_workers)


@contextmanager
def user_errors() -> Iterator[None]:
    """Print a workbench error (the typed errors of `workbench.errors`) as one line and exit 2, without a
    traceback (with ``--debug``: raise it, with its traceback). Any other exception is a bug and keeps its
    traceback."""
    try:
        yield
    except WorkbenchError as exc:
        if _State.debug:
            raise
        err.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False, soft_wrap=True)
        raise typer.Exit(2) from None


def say(text: str) -> None:
    """A line on the error console, as it is (no rich markup: brackets in it stay)."""
    err.print(text, markup=False, highlight=False, soft_wrap=True)


_CODE = re.compile(r"``([^`]+)``|`([^`]+)`")


def plain(text: str | None) -> str | None:
    """Help text without the docstrings' reST literals (````--x````, ```workbench.api```)."""
    return None if text is None else _CODE.sub(lambda m: m[1] or m[2], text)


def polish(command: Any) -> Any:
    """The command tree as the help shows it: plain help (no reST backticks), arguments in the usage line
    without braces."""
    command.help = plain(command.help)
    command.short_help = plain(command.short_help)
    for param in command.params:
        if getattr(param, "help", None):
            param.help = plain(param.help)
    original = command.collect_usage_pieces

    def usage(ctx: Any, _original: Any = original) -> list[str]:
        return [piece.strip("{}") for piece in _original(ctx)]

    command.collect_usage_pieces = usage
    if hasattr(command, "rich_markup_mode"):
        command.rich_markup_mode = None
    for sub in getattr(command, "commands", {}).values():
        polish(sub)
    return command


def write_results(path: Path, results: dict[int, Any]) -> None:
    """``--json``: one seed's result as it is, several as ``{seed: result}``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = (
        next(iter(results.values())).to_json()
        if len(results) == 1
        else {str(s): r.to_json() for s, r in results.items()}
    )
    path.write_text(json.dumps(data, indent=1))


def criteria_table(title: str, values: dict[str, Any]) -> Table:
    table = Table(title=title, show_header=True)
    table.add_column("criterion")
    table.add_column("value", justify="right")
    for k, v in values.items():
        table.add_row(k, f"{v:.6g}" if isinstance(v, float) else str(v))
    return table


def invocation() -> str:
    """The command line as typed (``workbench ...``), shell-quoted."""
    import shlex
    import sys

    return shlex.join(["workbench", *sys.argv[1:]])


def progress_display(*, lines: bool = False) -> Any:
    """`workbench.progress.display` on the error console (rich bars, or plain lines off a terminal)."""
    return display(err, lines=lines)


__all__ = ["DEFAULT_SEEDS", "AddressOpt", "BackendOpt", "BoundOpt", "ChunkOpt", "ControllerOpt", "KeepOpt",
           "LineProgress", "PendulumSystemOpt", "SystemOpt", "app", "criteria_table", "err", "invocation", "out",
           "plain", "polish", "progress_display", "ray_backend", "say", "user_errors", "write_results"]  # fmt: skip
