"""What a v3 board keeps of an entry's official-mode run: every 10th step (50 Hz) and a compact plot.

The full run (30 000 rows at 2 ms, 1.8 MB gzipped in the official CSV format, 160 KB as the default plot) does
not fit the committed boards, and nothing on a board reads it: the record holds its criteria, schedule and reset
windows. It is recomputed bit for bit by ``run_official(make(spec, target), target).trajectory``
(`workbench.suites.v3.protocol.run_official`; ``target`` a `workbench.models.systems.System`) and written in the
official format by `workbench.trajectory.write_trajectory_csv`.
"""

from __future__ import annotations

import gzip
import io
import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from workbench.models.tables import atomic_write

if TYPE_CHECKING:
    from workbench.trajectory import Trajectory

__all__ = ["THIN", "TRAJECTORY_FILE", "thinned", "write_compact_plot", "write_thinned_csv"]

#: An entry's official-mode run on the board is every `THIN`-th step of it (50 Hz), in `TRAJECTORY_FILE`.
THIN = 10
TRAJECTORY_FILE = "trajectory-50hz.csv.gz"


def thinned(trajectory: Trajectory, every: int = THIN) -> Trajectory:
    """Every ``every``-th sample of ``trajectory`` (the first one included), for a plot."""
    return replace(trajectory, t=trajectory.t[::every], x=trajectory.x[::every], u=trajectory.u[::every])


def write_thinned_csv(trajectory: Trajectory, path: Path, every: int = THIN) -> Path:
    """Write every ``every``-th sample of a 2 ms run in the official columns, rounded to 1e-4, behind a first
    line (``#``) that says so; ``.gz`` compresses. Read it with ``pandas.read_csv(path, comment="#")``."""
    import numpy as np

    from workbench.trajectory import CSV_COLUMNS

    short = thinned(trajectory, every)
    buf = io.StringIO()
    hz = 1 / (every * float(trajectory.t[1] - trajectory.t[0])) if len(trajectory.t) > 1 else math.nan
    buf.write(f"# one sample in {every} of the run ({hz:.0f} Hz), rounded to 1e-4, for plots; not the full run "
              "(workbench.suites.v3.artefacts says how to recompute it)\n")  # fmt: skip
    np.savetxt(buf, np.column_stack([short.t, short.x, short.u]), delimiter=",", header=",".join(CSV_COLUMNS),
               comments="", fmt="%.4f")  # fmt: skip
    data = buf.getvalue().encode()
    return atomic_write(path, gzip.compress(data, mtime=0) if path.suffix == ".gz" else data)


def write_compact_plot(trajectory: Trajectory, path: Path, title: str) -> Path:
    """The run's time series (`workbench.plotting.plot_trajectory`) from its thinned samples, 630 x 490 px in 64
    colours (about 25 KB instead of 160 KB)."""
    from PIL import Image

    from workbench.plotting import plot_trajectory

    plot_trajectory(thinned(trajectory), path, title=title, dpi=70, size=(9, 7))
    with Image.open(path) as image:
        small = image.convert("RGB").quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    buf = io.BytesIO()
    small.save(buf, format="PNG", optimize=True)
    return atomic_write(path, buf.getvalue())
