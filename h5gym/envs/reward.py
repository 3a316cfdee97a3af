"""The reward of the H5 environments, term by term (each term is reported in ``info``).

``reward = reward_alive + reward_zmp + reward_cog + reward_action`` with

- ``reward_alive = healthy_reward`` while the robot has not fallen, else 0;
- ``reward_zmp = −zmp_cost_weight · min(‖p − p*‖, zmp_error_cap_m)``: horizontal distance of the
  measured ZMP from the desired one, m (the cap also when airborne);
- ``reward_cog = −cog_cost_weight · ‖c − c*‖``: horizontal COG distance from the plan, m;
- ``reward_action = −ctrl_cost_weight · ‖a‖²``: the agent's action only, not a controller's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from h5gym.envs.config import EnvConfig

#: The names of the reward terms, in the order they are summed.
REWARD_TERMS = ("reward_alive", "reward_zmp", "reward_cog", "reward_action")


@dataclass(frozen=True)
class RewardWeights:
    """The weights of the reward terms (see the module docstring; units 1/m, 1/m, 1)."""

    healthy_reward: float = 1.0
    zmp_cost_weight: float = 10.0
    cog_cost_weight: float = 10.0
    ctrl_cost_weight: float = 0.1
    zmp_error_cap_m: float = 0.1

    @classmethod
    def of(cls, config: EnvConfig) -> RewardWeights:
        """The weights of an environment's configuration."""
        return cls(
            config.healthy_reward,
            config.zmp_cost_weight,
            config.cog_cost_weight,
            config.ctrl_cost_weight,
            config.zmp_error_cap_m,
        )

    def terms(
        self,
        zmp: Sequence[float],
        zmp_desired: Sequence[float],
        cog: Sequence[float],
        cog_desired: Sequence[float],
        action: Sequence[float],
        *,
        fallen: bool,
    ) -> dict[str, float]:
        """The four terms, by name, from world x, y (z ignored) of the measured (NaN when airborne)
        and desired ZMP, the measured and planned COG (m), and the agent's action."""
        zx, zy = zmp[0], zmp[1]
        err = math.inf if math.isnan(zx) else math.hypot(zx - zmp_desired[0], zy - zmp_desired[1])
        return {
            "reward_alive": 0.0 if fallen else self.healthy_reward,
            "reward_zmp": -self.zmp_cost_weight * min(err, self.zmp_error_cap_m),
            "reward_cog": -self.cog_cost_weight
            * math.hypot(cog[0] - cog_desired[0], cog[1] - cog_desired[1]),
            "reward_action": -self.ctrl_cost_weight * sum(x * x for x in action),
        }
