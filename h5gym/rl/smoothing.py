"""A smooth residual: the policy's action drives the environment's through a second-order filter."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from h5gym.errors import H5GymError
from h5gym.rl.multi import active_env

#: Default natural frequency of :class:`ResidualFilter`, rad/s.
DEFAULT_OMEGA_RAD_S = 15.0


class ResidualFilter(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """The action is the target of a critically damped second-order filter whose output is played.

    The ZMP moves with the torso's acceleration (about z_c / g per m/s²), so a torso offset that
    jumps at the control rate moves it by metres: white exploration noise of a few millimetres at
    200 Hz makes the robot fall. Here the offset y passed to the environment follows the action u by

    ``ÿ = ω² (u − y) − 2 ω ẏ``

    for every action entry (torso offset, sole tilts, foothold offset: each moves the ZMP when it
    jumps), semi-implicit Euler at the control rate, Δt = 1 / ``control_hz``, so a step of u is reached in
    about 5 / ω s without overshoot and the torso's acceleration stays bounded by ω² |u − y| (times
    ``action_scale_m``). Zero actions keep y = 0: the residual starts from the base controller.
    The observation gains the filter's state y and ẏ / ω (dimensionless, each (n,), n the action's
    size) so that the policy's problem stays Markov.

    Args:
        env: an H5 environment (or :class:`~h5gym.rl.multi.MultiMotionEnv`) without ``joint_residual``.
        omega_rad_s: natural frequency ω, rad/s (default :data:`DEFAULT_OMEGA_RAD_S`).

    Raises:
        H5GymError: ``env`` is not an H5 environment, has joint residuals, or ω <= 0.
    """

    def __init__(
        self, env: gym.Env[np.ndarray, np.ndarray], omega_rad_s: float = DEFAULT_OMEGA_RAD_S
    ) -> None:
        super().__init__(env)
        base = active_env(env)
        shape = env.action_space.shape
        if shape is None or base.joint_residual:
            raise H5GymError(
                "ResidualFilter wraps an H5MotionEnv without joint residuals (joint_residual=False)"
            )
        n = shape[0]
        if omega_rad_s <= 0:
            raise H5GymError(f"ResidualFilter: omega_rad_s must be positive, got {omega_rad_s}")
        self.omega_rad_s = float(omega_rad_s)
        self.dt = 1.0 / base.control_hz
        box = env.observation_space
        assert isinstance(box, spaces.Box)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(box.shape[0] + 2 * n,), dtype=np.float32)
        self._n = n
        self._y = np.zeros(n)
        self._rate = np.zeros(n)

    def _obs(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self._y, self._rate / self.omega_rad_s]).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environment and the filter (y = ẏ = 0)."""
        self._y = np.zeros(self._n)
        self._rate = np.zeros(self._n)
        obs, info = self.env.reset(seed=seed, options=options)
        return self._obs(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Advance the filter towards ``action`` (clipped to [-1, 1]) and step with its output."""
        u = np.clip(np.asarray(action, dtype=np.float64).reshape(self._n), -1.0, 1.0)
        w = self.omega_rad_s
        self._rate = self._rate + self.dt * (w * w * (u - self._y) - 2.0 * w * self._rate)
        self._y = self._y + self.dt * self._rate
        obs, reward, terminated, truncated, info = self.env.step(self._y.astype(np.float32))
        info["residual_target"] = u
        return self._obs(obs), reward, terminated, truncated, info
