"""Why Coulomb friction on the passive joint limits every linear hold at the upright (issue 17's combined test).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/passive_friction.py --system acrobot

1. **An uncontrollable damping.** The upright's linearisation with a viscous damping ``d`` on the passive joint
   loses controllability at one value ``d*``: an unstable mode there cannot be moved by the actuated joint (the
   PBH test ``rank [A - lambda I, B] < 4`` at an unstable eigenvalue ``lambda``). At ``d*`` no feedback, linear or
   smooth nonlinear, static or dynamic, can stabilise the upright (the closed loop's linearisation keeps that
   eigenvalue). The script finds ``d*`` by minimising the PBH margin (smallest singular value, relative to
   ``|B|``) over ``d``, and prints where the spec LQR's closed loop is stable as ``d`` varies.
2. **What that does with Coulomb friction.** The plant's passive Coulomb term ``cf arctan(100 dq)`` acts as a
   damping whose equivalent value (its describing function) falls from ``100 cf`` at small velocity amplitudes
   to about ``4 cf / (pi V)`` at amplitude ``V``: it sweeps through ``d*`` for any ``cf > d*/100``. A linear hold
   stable at the nominal plant (``d = 0``) then settles in a limit cycle whose amplitude grows with ``cf``. The
   script holds the spec LQR (the catch's stabiliser) from a small offset at the top on plants whose passive
   Coulomb coefficient is varied and prints the limit cycle's amplitudes (last 2 s) and the grid's success rule.
3. Optionally (``--entry``), the combined test's success per bin of the passive Coulomb coefficient drawn.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
from scipy.optimize import minimize_scalar

from workbench.controllers.lqr import LQRController, linearise
from workbench.models.double_pendulum.parameters import DoublePendulumParameters, v2_parameters
from workbench.models.systems import actuated_joint, get_system
from workbench.scores import final_state_success
from workbench.simulator import Scenario, SimulationConfig, simulate

UPRIGHT = np.array([np.pi, 0.0, 0.0, 0.0])


def passive_joint(system: str) -> int:
    """Index (0 or 1) of the unactuated joint."""
    return 1 - actuated_joint(system)


def with_passive(params: DoublePendulumParameters, system: str, **values: float) -> DoublePendulumParameters:
    """``params`` with ``b``/``cf`` of the passive joint set (keys ``b``, ``cf``)."""
    j = passive_joint(system) + 1
    return params.replace(**{f"{name}{j}": float(v) for name, v in values.items()})


def pbh_margin(A: np.ndarray, B: np.ndarray) -> tuple[float, complex]:
    """Smallest ``sigma_min([A - lambda I, B]) / |B|`` over the unstable eigenvalues ``lambda`` of ``A``, and
    that eigenvalue (0 at an uncontrollable unstable mode; inf when ``A`` has none)."""
    eig = np.linalg.eigvals(A)
    best, where = np.inf, 0j
    for lam in eig[eig.real > 0]:
        margin = np.linalg.svd(np.hstack([A - lam * np.eye(len(A)), B]), compute_uv=False)[-1] / np.linalg.norm(B)
        if margin < best:
            best, where = float(margin), complex(lam)
    return best, where


def margin_at(system: str, damping: float) -> tuple[float, complex]:
    """`pbh_margin` of the upright's linearisation with passive damping ``damping`` [Nm s/rad], actuated input."""
    A, B = linearise(with_passive(v2_parameters(system), system, b=damping), UPRIGHT)
    active = actuated_joint(system)
    return pbh_margin(A, B[:, active : active + 1])


def uncontrollable_damping(system: str) -> tuple[float, float, complex]:
    """``d*`` [Nm s/rad] in [0.01, 1] minimising the PBH margin, the margin there and the mode."""

    def margin(d: float) -> float:
        return margin_at(system, d)[0]

    grid = np.geomspace(0.01, 1.0, 200)  # the margin has local minima: scan, then refine around the best
    i = int(np.argmin([margin(d) for d in grid]))
    bounds = (grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)])
    res = minimize_scalar(margin, bounds=bounds, method="bounded", options={"xatol": 1e-12})
    value, mode = margin_at(system, float(res.x))
    return float(res.x), value, mode


def stable_dampings(system: str, dampings: np.ndarray) -> np.ndarray:
    """Whether the spec LQR's linear closed loop is stable at each passive damping, shape like ``dampings``."""
    params = v2_parameters(system)
    K = LQRController(params).K
    out = []
    for d in dampings:
        A, B = linearise(with_passive(params, system, b=d), UPRIGHT)
        out.append(np.linalg.eigvals(A - B @ K).real.max() < 0)
    return np.array(out)


def hold_test(system: str, coulomb: np.ndarray, offset: float = 0.05, t_final: float = 10.0) -> None:
    """The spec LQR held from ``(pi + offset, -offset, 0, 0)`` on plants with passive ``cf`` in ``coulomb``."""
    params = v2_parameters(system)
    scenarios = [Scenario(plant=with_passive(params, system, cf=c), actuation="selection") for c in coulomb]
    config = SimulationConfig(x0=(np.pi + offset, -offset, 0.0, 0.0), t_final=t_final)
    rollouts = simulate(LQRController(params), scenarios, config=config)
    ok = final_state_success(rollouts.x_final)
    tail = rollouts.x[:, -int(2.0 / config.dt) :].copy()
    tail[..., 0] -= np.pi
    amplitude = np.abs(tail).max(axis=1)
    print(f"  spec LQR held from an offset of {offset} rad, amplitudes over the last 2 s "
          "(|q1 - pi|, |q2| [rad], |dq1|, |dq2| [rad/s]; box 0.35, 0.35, 1, 1):")  # fmt: skip
    for c, a, s in zip(coulomb, amplitude, ok, strict=True):
        where = "in" if s else "out of"
        print(f"    cf = {c:+.3f} Nm: {a[0]:6.3f} {a[1]:6.3f} {a[2]:6.3f} {a[3]:6.3f}  {where} the box")


def combined_by_coulomb(system: str, entry: str, seed: int) -> None:
    """The combined test of ``entry`` at ``seed``, its success per bin of the passive Coulomb coefficient."""
    import workbench as wb
    from workbench.registry import bound_of
    from workbench.suites.v2.combined import run_combined

    result = run_combined(wb.make(entry, system), get_system(system), seed=seed, bound=bound_of(entry))
    name = f"cf{passive_joint(system) + 1}"
    cf = np.array([r.parameters[name] for r in result.runs])
    ok = np.array([r.success for r in result.runs])
    print(f"  combined test of {entry}, seed {seed}: {result.success_fraction:.3f}; by the drawn {name}:")
    edges = np.linspace(cf.min(), cf.max() + 1e-12, 11)
    for lo, hi in itertools.pairwise(edges):
        inside = (cf >= lo) & (cf < hi)
        print(f"    {name} in [{lo:+.3f}, {hi:+.3f}): {inside.sum():3d} runs, {ok[inside].mean():.2f} succeed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", default="acrobot", choices=("acrobot", "pendubot"))
    parser.add_argument("--entry", default=None, help="also the combined test of this entry by passive cf bins")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    d_star, margin, mode = uncontrollable_damping(args.system)
    at_zero, _ = margin_at(args.system, 0.0)
    print(f"{args.system}: passive damping d* = {d_star:.5f} Nm s/rad makes the unstable mode "
          f"{mode.real:.3f} 1/s uncontrollable (PBH margin {margin:.1e}; {at_zero:.1e} at d = 0)")  # fmt: skip
    dampings = np.array([-5.0, -1.0, -0.3, -0.1, 0.0, 0.03, 0.05, 0.07, 0.1, 0.13, 0.2, 0.5, 2.0, 10.0])
    stable = stable_dampings(args.system, dampings)
    states = (f"{d:+g} {'stable' if s else 'UNSTABLE'}" for d, s in zip(dampings, stable, strict=True))
    print("  spec LQR's linear closed loop at passive damping d: " + ", ".join(states))
    hold_test(args.system, np.array([-0.05, -0.03, -0.01, 0.0, 0.01, 0.02, 0.03, 0.04, 0.05]))
    if args.entry:
        combined_by_coulomb(args.system, args.entry, args.seed)


if __name__ == "__main__":
    main()
