"""Registrations of the built-in controllers (entry points only: nothing heavy is imported here).

Every entry says which systems it is defined for (default the acrobot and the pendubot); a factory is called as
``factory(system)`` (the cart-pole's as ``factory(system, config=None)``).
"""

from workbench.registry import register

register(
    "lqr",
    "controllers.factories:lqr",
    description="LQR around the upright (spec 4.1 weights); a stabiliser, it does not swing up",
)
register(
    "ref-ilqr-riccati",
    "controllers.official:ref_ilqr_riccati",
    systems=("pendubot",),
    description="official ilqr_riccati_lqr entry: stored iLQR trajectory and gains, then LQR (spec 4.2)",
)
register(
    "tvlqr",
    "controllers.baselines:tvlqr",
    description="TVLQR along our optimised swing-up (IPOPT + iLQR, 5 Nm), then LQR",
)
register(
    "ilqr-riccati",
    "controllers.baselines:ilqr_riccati",
    description="iLQR Riccati feedback gains along our optimised swing-up, then LQR",
)
register(
    "ilqr-mpc",
    "controllers.baselines:ilqr_mpc",
    description="iLQR model-predictive control along our optimised swing-up (replans at 50 Hz), then LQR",
)
register(
    "sac",
    "controllers.sac:shipped_sac",
    description="SAC (stable-baselines3) on the paper's surrogate reward, 3 Nm (controllers/data/policies)",
    plant_torque=3.0,
)
register(
    "evolsac",
    "controllers.sac:shipped_evolsac",
    description="EvolSAC: the SAC policy fine-tuned by SNES on the v2 score, 3 Nm (controllers/data/policies)",
    plant_torque=3.0,
)
register(
    "evolsac-robust",
    "controllers.sac:shipped_evolsac_robust",
    description="EvolSAC fine-tuned further on the robust objective (v2 score and grid successes), 3 Nm",
    plant_torque=3.0,
)
register(
    "tvlqr-robust",
    "controllers.robust:tvlqr_robust",
    description="our TVLQR behind a model Kalman filter and a delay predictor (controllers/robust.py, issue 17)",
)
register(
    "tvlqr-robust-gains",
    "controllers.robust:tvlqr_robust_gains",
    description="tvlqr-robust with TVLQR gains designed over a spread of models, heavier on positions (issue 17)",
)
register(
    "tvlqr-robust-catch",
    "controllers.robust:tvlqr_robust_catch",
    description="tvlqr-robust-gains whose LQR hands the states it cannot hold to a 1 s iLQR-MPC (issue 17)",
)
register(
    "tvlqr-robust-adaptive",
    "controllers.robust:tvlqr_robust_adaptive",
    description="tvlqr-robust-catch whose delay predictor identifies the measurement delay online (issue 17)",
)
register(
    "tvlqr-robust-limit",
    "controllers.robust_limit:tvlqr_robust_limit",
    description="tvlqr-robust-adaptive tracking the near-limit swing-up of the v2 score (issue 35)",
    data_files=tuple(
        f"controllers/data/score_limit/{s}_v2_limit.{ext}"
        for s in ("acrobot", "pendubot")
        for ext in ("csv.gz", "json")
    ),
)
register(
    "evolsac-robust-kf",
    "controllers.robust:evolsac_robust_kf",
    description="evolsac-robust behind a model Kalman filter and a delay predictor, 3 Nm (issue 17)",
    plant_torque=3.0,
)

# -- the cart-pole (issue 20): its protocols run every entry under the nominal 2.5 N force bound --------------
register(
    "cartpole-min-time-tvlqr",
    "controllers.cartpole_control:min_time_tvlqr",
    systems=("cartpole",),
    description="TVLQR along the time-optimal swing-up (CasADi minimum-time, IPOPT) under the force bound",
)
register(
    "cartpole-energy-lqr",
    "controllers.cartpole_control:energy_lqr",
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
        f"controllers.cartpole_policy:{_factory}",
        systems=("cartpole",),
        description=f"{_what} (controllers/data/cartpole/{_file}.npz)",
        data_files=(f"controllers/data/cartpole/{_file}.npz",),
    )
