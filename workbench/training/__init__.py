"""Learning pipelines on the common simulator: Gymnasium environments, SAC training (stable-baselines3).

Importing this package registers ``workbench/Acrobot-v0`` and ``workbench/Pendubot-v0`` with Gymnasium.
"""

from workbench.training.env import register_envs

register_envs()
