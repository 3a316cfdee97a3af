"""The observation of a residual policy: the environment's, plus what its base controller acts on."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

#: Names of the entries appended to the observation, in order (world frame).
EXTRA_OBSERVATION: tuple[str, ...] = (
    "cog_error_x_m",
    "cog_error_y_m",
    "cog_velocity_error_x_m_s",
    "cog_velocity_error_y_m_s",
    "compensation_x_m",
    "compensation_y_m",
    "zmp_command_error_x_m",
    "zmp_command_error_y_m",
)


class CompensatorObservation(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Appends the state of :class:`~h5gym.wrappers.TorsoCompliance` to the observation.

    The environment's observation holds no COG and no compensator state, which a residual on top of
    the compensator needs to know what it corrects. Appended, world x and y each
    (:data:`EXTRA_OBSERVATION`):

    - the COG error c − c* from the plan, m, and its rate ċ − ċ*, m/s, as the sensors give them
      (``info["cog"]``, ``info["cog_velocity"]`` and the plan's ``*_desired``);
    - the compensator's torso offset for the next step, m (``info["compensation_next_m"]``);
    - its ZMP error, commanded minus filtered measured ZMP, m (``info["zmp_command"]`` −
      ``info["zmp_filtered"]``).

    Without a compensator in the stack (``compensator=False``) the last four entries are 0.
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray]) -> None:
        super().__init__(env)
        base = env.observation_space
        assert isinstance(base, spaces.Box)
        n = base.shape[0] + len(EXTRA_OBSERVATION)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)

    @staticmethod
    def extra(info: dict[str, Any]) -> np.ndarray:
        """The appended entries (8,) from a step's or a reset's ``info``."""
        zero = np.zeros(2)
        cog = np.asarray(info["cog"][:2]) - np.asarray(info["cog_desired"][:2])
        cog_rate = np.asarray(info["cog_velocity"][:2]) - np.asarray(info["cog_velocity_desired"][:2])
        offset = np.asarray(info.get("compensation_next_m", zero))
        zmp = np.asarray(info.get("zmp_command", zero)) - np.asarray(info.get("zmp_filtered", zero))
        return np.concatenate([cog, cog_rate, offset, zmp])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environment; the observation gains :data:`EXTRA_OBSERVATION`."""
        obs, info = self.env.reset(seed=seed, options=options)
        return np.concatenate([obs, self.extra(info)]).astype(np.float32), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the environment; the observation gains :data:`EXTRA_OBSERVATION`."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return np.concatenate([obs, self.extra(info)]).astype(np.float32), reward, terminated, truncated, info
