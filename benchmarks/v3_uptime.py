"""Our global controller on the v3 protocol (issue 36): its uptime, the cost of a run, and how far from the best.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/v3_uptime.py --system pendubot

1. **Official mode**: one run under the official rules and the legacy schedule of seed 333 (acrobot) / 777
   (pendubot), the published ``mcpilco`` / ``prx_*`` schedules (spec §4.4).
2. **Seeded (ours)**: one run per held-out seed (default 100-104; the controller was tuned on seeds 0-4 only),
   in one batch; the mean with its 95 % Student t interval.
3. **Where the time goes**, from the seeded runs: the time before the first swing-up, the down time inside the
   reset windows (the entry is not called there: the PID's 0.2 s from the held upright, controller-independent
   up to the state at the reset's start) and the recovery after each window (first up sample after it). The
   best possible uptime is below ``(60 - in-window down) / 60`` (a swing-up from hanging and every recovery
   instantaneous; the in-window loss measured from our held upright); our estimate of what is reachable takes
   our first swing-up and the 10th percentile of our recoveries for every reset.
4. With ``--official-extra``: the official rules under the legacy seeds of the seeded runs (one batch), and
   under the schedules the published ``vimppi`` and ``ar_eapo`` runs got (the legacy seed after the prior words
   inferred in spec §4.4), in one batch of two: the noise of our MPPI is keyed by the rollout's place in the
   batch, so a schedule's figure depends on the batch it ran in (a measure of the run-to-run spread).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from workbench.controllers.v3_global import make
from workbench.statistics import mean_interval
from workbench.suites.v3.protocol import OFFICIAL_SEEDS, run_official, run_seeded, run_v3
from workbench.suites.v3.resets import official_schedule
from workbench.suites.v3.score import is_up

#: 32-bit words drawn before the wrapper of the published ``vimppi`` and ``ar_eapo`` runs (spec §4.4, inferred).
_PRIOR_WORDS = {"acrobot": {"vimppi": 763_706, "ar_eapo": 2_293_134},
                "pendubot": {"vimppi": 764_086, "ar_eapo": 2_291_318}}  # fmt: skip


def _breakdown(runs: tuple) -> tuple[float, float, np.ndarray]:  # type: ignore[type-arg]
    """Mean time before the first up sample, mean in-window down time per run [s], and all recoveries [s]."""
    firsts, forced, recoveries = [], [], []
    for run in runs:
        t, up = run.trajectory.t, is_up(run.trajectory.x, 0.2, 0.3)
        firsts.append(t[np.argmax(up)] if up.any() else 60.0)
        inside = np.zeros(t.size, dtype=bool)
        for a, b in zip(run.starts, run.ends, strict=True):
            inside |= (t >= a - 1e-9) & (t < b - 1e-9)
            after = np.flatnonzero((t >= b - 1e-9) & up)
            recoveries.append(t[after[0]] - b if after.size else 60.0 - b)
        forced.append(float(np.sum(inside & ~up) * 0.002))
    return float(np.mean(firsts)), float(np.mean(forced)), np.array(recoveries)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", choices=("acrobot", "pendubot"), required=True)
    parser.add_argument("--seeds", default="100,101,102,103,104", help="held-out seeds of the seeded variant")
    parser.add_argument("--official-extra", action="store_true", help="also the official rules over the seeds and "
                        "the published entries' schedules")  # fmt: skip
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    start = time.perf_counter()
    official = run_official(make(args.system), args.system)
    cost_official = time.perf_counter() - start
    print(
        f"{args.system} official mode (legacy seed {official.schedule.seed}): score {official.score:.4f}, uptime "  # type: ignore[union-attr]
        f"{official.criteria.uptime:.3f} s, {official.criteria.swingups} swing-ups ({cost_official:.0f} s)"
    )
    start = time.perf_counter()
    seeded = run_seeded(make(args.system), args.system, seeds)
    cost_seeded = time.perf_counter() - start
    iv = seeded.interval
    print(
        f"{args.system} v3-seeded (ours), seeds {args.seeds}: "
        + ", ".join(f"{r.score:.4f}" for r in seeded.runs)
        + f"; mean {iv.mean:.4f} [{iv.low:.4f}, {iv.high:.4f}] ({cost_seeded:.0f} s for {len(seeds)} runs)"
    )
    first, forced, rec = _breakdown(seeded.runs)
    bound = (60.0 - forced) / 60.0
    estimate = (60.0 - first - forced - 15 * np.percentile(rec, 10)) / 60.0
    print(
        f"  first swing-up {first:.2f} s, in-window down {forced:.2f} s per run, recovery after a window: median "
        f"{np.median(rec):.2f} s, 10th percentile {np.percentile(rec, 10):.2f} s, max {rec.max():.2f} s"
    )
    print(f"  best possible uptime < {bound:.3f} (instant swing-ups); reachable estimate {estimate:.3f}")
    if args.official_extra:
        runs = run_v3(make(args.system), args.system, [official_schedule(s) for s in seeds], mode="official")
        iv = mean_interval([r.score for r in runs])
        print(
            f"{args.system} official rules, legacy seeds {args.seeds}: "
            + ", ".join(f"{r.score:.4f}" for r in runs)
            + f"; mean {iv.mean:.4f} [{iv.low:.4f}, {iv.high:.4f}]"
        )
        words = _PRIOR_WORDS[args.system]
        runs = run_v3(make(args.system), args.system,
                      [official_schedule(OFFICIAL_SEEDS[args.system], prior_words=w) for w in words.values()],
                      mode="official")  # fmt: skip
        print(
            f"{args.system} official rules, the published entries' schedules: "
            + ", ".join(f"{name} {r.score:.4f}" for name, r in zip(words, runs, strict=True))
        )


if __name__ == "__main__":
    main()
