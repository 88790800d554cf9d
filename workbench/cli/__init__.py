"""The ``workbench`` command line: a thin layer over the public API (`workbench.api`).

`workbench.cli.evaluate` holds the evaluation commands (simulate, score, robustness, compare, check, list,
trajopt), `workbench.cli.training` the learning pipelines' (train, finetune, ship); `workbench.cli.common` what
they share.
"""

from __future__ import annotations

from workbench.cli import evaluate as evaluate  # its commands register on `app` when imported
from workbench.cli import training as training
from workbench.cli.common import app, polish

__all__ = ["app", "main"]


def main() -> None:
    """Console-script entry point: the app's click command, its help polished (`workbench.cli.common.polish`)."""
    import typer

    polish(typer.main.get_command(app)).main(prog_name="workbench")
