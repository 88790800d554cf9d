"""What the command line's modules share: the app, the consoles, the common options and the error edge."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from workbench.errors import WorkbenchError
from workbench.models.systems import SYSTEMS
from workbench.progress import LineProgress, display

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Optimal-control comparison workbench for the AI Olympics acrobot and pendubot (protocol v2).",
)
out = Console()
err = Console(stderr=True)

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
    typer.Option(help="Ray: run on a pool of workers kept on the cluster for the next call (needs --address)"),
]
SystemOpt = Annotated[str, typer.Option("--system", "-s", help=f"one of: {', '.join(SYSTEMS)}")]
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
    traceback. Any other exception is a bug and keeps its traceback."""
    try:
        yield
    except WorkbenchError as exc:
        err.print(f"[red]error:[/red] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(2) from None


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


__all__ = ["DEFAULT_SEEDS", "AddressOpt", "BackendOpt", "ChunkOpt", "ControllerOpt", "KeepOpt", "LineProgress",
           "SystemOpt", "app", "criteria_table", "err", "invocation", "out", "progress_display", "ray_backend",
           "user_errors", "write_results"]  # fmt: skip
