"""Where a result came from: package versions, git commit and the platform that may change its last bits.

Recorded beside every computed result (`workbench.comparison`, the Ray workers of `workbench.distributed`,
the cart-pole experiment's table); none of it changes a result.
"""

from __future__ import annotations

import os
import subprocess
from functools import cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

__all__ = ["platform_description", "provenance"]

_ROOT = Path(__file__).resolve().parents[1]
#: Packages whose versions are recorded with a result.
_VERSIONED = ("numpy", "casadi", "pin", "control", "torch", "stable-baselines3")


def _versions() -> dict[str, str]:
    out = {}
    for name in _VERSIONED:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "-"
    return out


def _git_commit() -> str:
    try:
        proc = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=_ROOT, capture_output=True, text=True,
                              timeout=10)  # fmt: skip
        return proc.stdout.strip() if proc.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        return ""


@cache
def platform_description() -> str:
    """What may change the last bits of a result: CPU model and instruction sets, numpy's BLAS, torch's build."""
    import platform

    import numpy as np

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    config = np.show_config(mode="dicts")
    blas = config.get("Build Dependencies", {}).get("blas", {})
    simd = config.get("SIMD Extensions", {}).get("found", [])
    coretype = os.environ.get("OPENBLAS_CORETYPE")
    parts = [f"{cpu} ({platform.machine()}{', ' + '/'.join(simd[:2]) if simd else ''})",
             f"numpy {np.__version__} {blas.get('name', '?')} {blas.get('version', '?')}"
             + (f" OPENBLAS_CORETYPE={coretype}" if coretype else ""),
             f"torch {_versions()['torch']}"]  # fmt: skip
    return "; ".join(parts)


def provenance() -> dict[str, Any]:
    """Package versions, git commit and platform of a result computed now."""
    return {"versions": _versions(), "git_commit": _git_commit(), "platform": platform_description()}
