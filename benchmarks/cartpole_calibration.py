"""The cart-pole plant calibrated to the EvolSAC paper's limit: a scan of the mass divisor against the score's limit.

The rule: Barto, Sutton and Anderson (1983) (`models/data/cartpole/barto1983.yml`: 1 kg cart, 0.1 kg uniform pole
of length 1 m) with both masses (and the pole's inertia) divided by ``k``, under the paper's 2.5 N. The geometry and
the mass ratio stay; the motion depends on the force only through ``u / k``, so divisor ``k`` at 2.5 N is the 1983
plant at ``2.5 k`` N (``k = 4``: the workbench's default plant ``barto1983_quarter``). For each ``k`` the limit of
the paper's score (`workbench.controllers.cartpole_score_limit.cartpole_score_limit`) is computed; the target is the
paper's
asymptote 1.12 s, within one step of the score's 0.05 s grid.

Run ``python -m benchmarks.cartpole_calibration --out reports/cartpole/calibration`` (about 15-40 s per divisor).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

from workbench.controllers.cartpole_score_limit import cartpole_score_limit
from workbench.models.cartpole import CartPoleParameters, load_cartpole_parameters

__all__ = ["divided_plant", "main"]

#: The paper's asymptote of the swing-up time [s] (its figure), and the tolerance: one step of the 0.05 s grid.
TARGET, TOLERANCE = 1.12, 0.05


def divided_plant(k: float, force_limit: float = 2.5) -> CartPoleParameters:
    """Barto et al. (1983) with the cart mass, pole mass and pole inertia divided by ``k`` (> 0).

    Parameters
    ----------
    k : float
        Mass divisor (4: the default plant ``barto1983_quarter``; 7: ``barto1983_seventh``).
    force_limit : float
        Force bound [N] (the paper's 2.5 N).
    """
    base = load_cartpole_parameters("barto1983")
    return base.replace(mc=base.mc / k, mp=base.mp / k, Ic=base.Ic / k, force_limit=force_limit)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--divisors", default="4,5,6,6.5,7,7.5,8,9,10", help="comma-separated mass divisors k")
    parser.add_argument("--out", type=Path, default=Path("reports/cartpole/calibration"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for k in (float(v) for v in args.divisors.split(",")):
        began = time.perf_counter()
        limit = cartpole_score_limit(divided_plant(k))
        seconds = round(time.perf_counter() - began, 1)
        rows.append({"divisor": k, "mc": 1.0 / k, "mp": 0.1 / k, "equivalent_1983_force_N": 2.5 * k,
                     "t_star": round(limit.t_star, 4), "t_star_score": limit.t_star_score, "limit": limit.score,
                     "attempts": json.dumps(limit.attempts), "seconds": seconds})  # fmt: skip
        print(rows[-1], flush=True)
        with (args.out / "scan.csv").open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
