"""A fixed input layer for SB3 SAC policies: the spec 2.7 observation (representation 2) as trigonometric features.

Representation 2 maps ``q2 = 0`` to the ends of [-1, 1): at the upright the second angle's observation jumps
from -1 to +1, and a policy can only stabilise through that seam with a discontinuous law. Its cosine and sine
(representation 3 of spec 2.7, computed inside the network from the same observation) have no seam. The
policy still takes the spec's observation; the features are part of the network, with no parameters.

This module imports stable-baselines3 and torch; `workbench.controllers.sac.observation_features` computes the same
features with numpy for the exported actor. Zips saved before this class moved here name it
``controllers.sb3_features.TrigFeatures``; `workbench.training.sb3_zips` maps that name to this one.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from workbench.controllers.sac import VELOCITY_GAIN

__all__ = ["TrigFeatures"]


class TrigFeatures(BaseFeaturesExtractor):  # type: ignore[misc]
    """``[o1, o2, o3, o4] -> [cos q1, sin q1, cos q2, sin q2, g o3, g o4]`` with ``q = pi o + pi``.

    Parameters
    ----------
    observation_space : gymnasium.spaces.Box
    name : {"trig", "trig10"}
        The input layer of `workbench.controllers.sac.observation_features` it computes; sets the velocity gain ``g``
        (`workbench.controllers.sac.VELOCITY_GAIN`: 1, or 5 for velocities in units of 10 rad/s).
    """

    def __init__(self, observation_space: gym.spaces.Box, name: str = "trig") -> None:
        if name not in ("trig", "trig10"):
            raise ValueError(f"TrigFeatures computes 'trig' or 'trig10', not {name!r}")
        super().__init__(observation_space, features_dim=6)
        self.name = name
        self.velocity_gain = float(VELOCITY_GAIN[name])

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        q = torch.pi * observations[:, :2] + torch.pi
        dq = observations[:, 2:] if self.velocity_gain == 1.0 else observations[:, 2:] * self.velocity_gain
        return torch.cat([torch.cos(q[:, :1]), torch.sin(q[:, :1]), torch.cos(q[:, 1:2]), torch.sin(q[:, 1:2]),
                          dq], dim=1)  # fmt: skip
