"""Registrations of the built-in controllers (entry points only: nothing heavy is imported here).

Every entry says which systems it is defined for (default the acrobot and the pendubot); a factory is called as
``factory(system)`` (the cart-pole's as ``factory(system, config=None)``). This module is data: `BUILTINS` holds
the arguments of `workbench.registry.register` for each entry, and the registry registers them when it is first
asked (so the registry imports this module and never the other way round).
"""

from __future__ import annotations

from typing import Any

#: The built-in entries: the positional and keyword arguments of `workbench.registry.register`, in order.
BUILTINS: list[tuple[tuple[str, str], dict[str, Any]]] = []


def register(
    name: str,
    entry_point: str,
    *,
    systems: tuple[str, ...] | None = None,
    description: str = "",
    bound: float | None = None,
    data_files: tuple[str, ...] = (),
    suites: tuple[str, ...] = (),
) -> None:
    """Add a built-in entry to `BUILTINS`; the registry's defaults where an option is None (`systems`: the
    acrobot and the pendubot; `bound`: 6 Nm). Checked when the registry registers it."""
    options: dict[str, Any] = {"description": description, "data_files": data_files, "suites": suites}
    options |= {k: v for k, v in (("systems", systems), ("bound", bound)) if v is not None}
    BUILTINS.append(((name, entry_point), options))


def _limit_runs(folder: str) -> tuple[str, ...]:
    """The shipped near-limit runs under ``controllers/data/<folder>/``: per double pendulum, the run and its
    sidecar."""
    return tuple(
        f"controllers/data/{folder}/{s}_v2_limit.{ext}" for s in ("acrobot", "pendubot") for ext in ("csv.gz", "json")
    )


register(
    "lqr",
    "workbench.controllers.factories:lqr",
    description="LQR around the upright (the official weights); a stabiliser, it does not swing up",
)
register(
    "ref-ilqr-riccati",
    "workbench.controllers.official:ref_ilqr_riccati",
    systems=("pendubot",),
    description="official ilqr_riccati_lqr entry: stored iLQR trajectory and gains, then LQR",
)
register(
    "tvlqr",
    "workbench.controllers.baselines:tvlqr",
    description="TVLQR along our optimised swing-up (IPOPT + iLQR, 5 Nm), then LQR",
)
register(
    "ilqr-riccati",
    "workbench.controllers.baselines:ilqr_riccati",
    description="iLQR Riccati feedback gains along our optimised swing-up, then LQR",
)
register(
    "ilqr-mpc",
    "workbench.controllers.baselines:ilqr_mpc",
    description="iLQR model-predictive control along our optimised swing-up (replans at 50 Hz), then LQR",
)
register(
    "sac",
    "workbench.controllers.sac:shipped_sac",
    description="SAC (stable-baselines3) on the paper's surrogate reward, 3 Nm (controllers/data/policies)",
    bound=3.0,
)
register(
    "evolsac",
    "workbench.controllers.sac:shipped_evolsac",
    description="EvolSAC: the SAC policy fine-tuned by SNES on the v2 score, 3 Nm (controllers/data/policies)",
    bound=3.0,
)
register(
    "evolsac-robust",
    "workbench.controllers.sac:shipped_evolsac_robust",
    description="EvolSAC fine-tuned further on the robust objective (v2 score and grid successes), 3 Nm",
    bound=3.0,
)
register(
    "tvlqr-robust",
    "workbench.controllers.robust:tvlqr_robust",
    description="our TVLQR behind a model Kalman filter and a delay predictor (controllers/robust.py)",
)
register(
    "tvlqr-robust-gains",
    "workbench.controllers.robust:tvlqr_robust_gains",
    description="tvlqr-robust with TVLQR gains designed over a spread of models, heavier on positions",
)
register(
    "tvlqr-robust-catch",
    "workbench.controllers.robust:tvlqr_robust_catch",
    description="tvlqr-robust-gains whose LQR hands the states it cannot hold to a 1 s iLQR-MPC",
)
register(
    "tvlqr-robust-adaptive",
    "workbench.controllers.robust:tvlqr_robust_adaptive",
    description="tvlqr-robust-catch whose delay predictor identifies the measurement delay online",
)
register(
    "v3-global",
    "workbench.controllers.v3_global:make",
    description="a global policy for the v3 resets: MPPI (512 samples, 0.8 s) into the LQR's basin, then the LQR",
    suites=("v3",),
)
register(
    "tvlqr-robust-limit",
    "workbench.controllers.robust_limit:tvlqr_robust_limit",
    description="tvlqr-robust-adaptive tracking the near-limit swing-up of the v2 score",
    data_files=_limit_runs("score_limit"),
)
register(
    "tvlqr-robust-limit-margin",
    "workbench.controllers.robust_limit_margin:tvlqr_robust_limit_margin",
    description="tvlqr-robust-limit along a later near-limit swing-up, with model-robust tracking gains and (acrobot) "
    "a Kalman filter made for velocity noise",
    data_files=_limit_runs("score_limit_margin"),
)
register(
    "evolsac-robust-kf",
    "workbench.controllers.robust:evolsac_robust_kf",
    description="evolsac-robust behind a model Kalman filter and a delay predictor, 3 Nm",
    bound=3.0,
)

# -- the cart-pole: its protocols run every entry under the nominal 2.5 N force bound --------------
register(
    "cartpole-min-time-tvlqr",
    "workbench.controllers.cartpole_control:min_time_tvlqr",
    systems=("cartpole",),
    description="TVLQR along the time-optimal swing-up (CasADi minimum-time, IPOPT) under the force bound",
)
register(
    "cartpole-energy-lqr",
    "workbench.controllers.cartpole_control:energy_lqr",
    systems=("cartpole",),
    description="energy-shaping swing-up, then LQR around the upright over the rail's origin",
)
# The learned cart-pole entries (workbench/training/cartpole_paper.py): SAC and TD3 on the paper's tip reward at
# episode 1000 and each fine-tuned by SNES on the swing-up time. Their shipped policy files are data_files: while
# one is missing, compare and the contract test skip the entry with the reason.
for _name, _factory, _file, _what in (
    ("cartpole-sac", "cartpole_sac", "sac", "SAC (stable-baselines3) on the paper's tip reward, episode 1000"),
    ("cartpole-td3", "cartpole_td3", "td3", "TD3 (stable-baselines3) on the paper's tip reward, episode 1000"),
    ("cartpole-sac-snes", "cartpole_sac_snes", "sac-snes", "cartpole-sac fine-tuned by SNES on the swing-up time"),
    ("cartpole-td3-snes", "cartpole_td3_snes", "td3-snes", "cartpole-td3 fine-tuned by SNES on the swing-up time"),
):
    register(
        _name,
        f"workbench.controllers.cartpole_policy:{_factory}",
        systems=("cartpole",),
        description=f"{_what} (controllers/data/cartpole/{_file}.npz)",
        data_files=(f"controllers/data/cartpole/{_file}.npz",),
    )
