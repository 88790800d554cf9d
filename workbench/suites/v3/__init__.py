"""The AI Olympics v3 suite (3rd AI Olympics, ICRA 2025; acrobot, pendubot): a 60 s global-policy run from the
hanging state, interrupted by 15 random resets (a PID with gravity compensation drives the links for 0.2 s towards
a random configuration), scored by the uptime of the end effector (`workbench.suites.v3.score`).

Modules: `resets` (the reset schedules and targets, official and seeded, and the reset PID), `supervisor` (the
batch wrapper that runs the reset PID inside the reset windows and the entry outside them), `score` (uptime,
number of swing-ups, score), `protocol` (the 60 s run through `workbench.simulator.simulate`), `published` (the
published rows) and `suite` (the `workbench.suites.base.Suite`).
"""
