"""A tour of the Python API, as a notebook would use it: ``python examples/api_tour.py [--out DIR]``.

Builds a controller, simulates and scores it, runs the robustness grid, checks an in-memory controller
against the contract, runs a controller written for the official ``double_pendulum`` API, and ranks an
object beside a registered name. About half a minute on one core.
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np
import pandas as pd

import workbench as wb


class SaturatedTVLQR:
    """An in-memory controller: the registered TVLQR with its torque scaled down (a user's variant)."""

    def __init__(self, scale: float = 0.9) -> None:
        self.inner = wb.make("tvlqr", "pendubot")
        self.scale = scale

    def reset(self) -> None:
        self.inner.reset()

    def get_control_output(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.scale * np.asarray(self.inner.get_control_output(x, t))


class OfficialStyleTVLQR(wb.OfficialController):
    """A controller in the official API's style: only its base class comes from the workbench."""

    def __init__(self) -> None:
        super().__init__()
        self.inner = wb.make("tvlqr", "pendubot")

    def init_(self) -> None:
        self.inner.reset()

    def get_control_output_(self, x: np.ndarray, t: float | None = None) -> np.ndarray:
        return np.asarray(self.inner.get_control_output(x, t))


def main(out: str) -> None:
    pd.set_option("display.width", 160)
    pd.set_option("display.max_columns", 12)
    print(f"workbench {wb.__version__}; systems' controllers: {', '.join(wb.names('pendubot'))}")

    ctrl = wb.make("tvlqr", "pendubot")
    result = wb.score(ctrl, "pendubot")
    print("\n# wb.score(tvlqr): the v2 performance protocol")
    print(result.to_frame().to_string(index=False))
    print(result.trajectory.to_frame().iloc[::1000].to_string(index=False))

    rob = wb.robustness(ctrl, "pendubot", seed=0)
    print("\n# wb.robustness(tvlqr): the 722-run grid")
    print(rob.scores_frame().to_string(index=False))
    print(rob.to_frame().groupby("test")["success"].mean().to_string())

    print("\n# wb.check_controller(SaturatedTVLQR()): the contract")
    print(wb.check_controller(SaturatedTVLQR(), "pendubot"))

    official = wb.score(OfficialStyleTVLQR(), "pendubot")
    same = np.array_equal(official.trajectory.x, result.trajectory.x)
    print(f"\n# an official-style controller: score {official.score:.6f}, trajectory identical to tvlqr's: {same}")

    board = wb.compare([SaturatedTVLQR(), "tvlqr"], "pendubot", out=out, robustness=False, animations=False)
    print("\n# wb.compare([SaturatedTVLQR(), 'tvlqr']): a leaderboard (performance only)")
    print(board.to_frame()[["Rank", "Controller", "RealAI Score", "Swingup Time [s]", "Status"]].to_string(index=False))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="folder of the leaderboard (default: a temporary one)")
    args = parser.parse_args()
    if args.out is None:
        with tempfile.TemporaryDirectory() as tmp:
            main(tmp)
    else:
        main(args.out)
