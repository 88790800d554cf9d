"""What limits an entry on our combined-disturbance test: the test with one part switched off at a time, and the
success rate by each model parameter's drawn deviation (lower / upper half of its range).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/combined_factors.py --system acrobot \
        --entry tvlqr-robust-adaptive --seed 0

Parts: ``model`` (fraction 0: the nominal model), ``noise`` (no velocity or torque noise), ``delay`` (no delay),
``responsiveness`` (exactly 1). The perturbation profile cannot be switched off (one per run, as in the test).
The table of deviations reads the full test's runs: a parameter whose low and high halves succeed alike does not
limit the entry; one whose one side fails is what the entry's model gets wrong.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import workbench as wb
from workbench.registry import bound_of
from workbench.suites.v2.combined import CombinedConfig, run_combined

#: Each part of the test and the settings that switch it off.
PARTS = {
    "model": {"fraction": 0.0},
    "noise": {"velocity_noise": (0.0, 0.0), "torque_noise": (0.0, 0.0)},
    "delay": {"delay_steps": (0, 0)},
    "responsiveness": {"responsiveness": (1.0, 1.0)},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", default="acrobot")
    parser.add_argument("--entry", default="tvlqr-robust-adaptive")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torque = bound_of(args.entry)
    ctrl = wb.make(args.entry, args.system)
    base = CombinedConfig()
    start = time.perf_counter()
    full = run_combined(ctrl, args.system, seed=args.seed, config=base, bound=torque)
    print(f"{args.entry} on the {args.system}, seed {args.seed}: full test {full.success_fraction:.3f} "
          f"({time.perf_counter() - start:.0f} s)", flush=True)  # fmt: skip
    for part, off in PARTS.items():
        result = run_combined(ctrl, args.system, seed=args.seed, config=dataclasses.replace(base, **off),
                              bound=torque)  # fmt: skip
        print(f"  without {part:15s}: {result.success_fraction:.3f}", flush=True)
    print(
        "  success by each parameter's draw (full test's runs), split at its median (the nominal value's "
        "neighbourhood): low half / high half"
    )
    names = sorted(full.runs[0].parameters)
    ok = np.array([r.success for r in full.runs])
    for name in names:
        values = np.array([r.parameters[name] for r in full.runs])
        centre = float(np.median(values))
        low, high = ok[values <= centre], ok[values > centre]
        print(f"    {name:6s} {low.mean():.3f} / {high.mean():.3f}  (split at {centre:.4g})")


if __name__ == "__main__":
    main()
