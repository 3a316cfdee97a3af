"""Several motions as one environment: each episode plays one of them, drawn from its seed.

A policy trained on :class:`MultiMotionEnv` sees which motion it plays in its observation (the
one-hot of :data:`MOTIONS` in :class:`~h5gym.rl.observation.BalanceObservation`) and the motion's
phase t / T (the environment's own last entry).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.errors import H5GymError

#: The motions of the observation's one-hot, in its order: fixed, so that a built-in motion added
#: later does not change the layout of the trained policies (it plays with an all-zero one-hot).
MOTIONS: tuple[str, ...] = ("walk", "step_down", "squat", "stand_up_arms")
#: Mixed into the episode seed for the draw of the motion.
_SEED_SALT = 0x3071


def active_env(env: gym.Env[Any, Any]) -> H5MotionEnv:
    """The H5 environment that plays now under ``env`` (a wrapped one, or a multi-motion one's current).

    Raises:
        H5GymError: ``env`` holds no H5 environment.
    """
    base = env.unwrapped
    if isinstance(base, MultiMotionEnv):
        base = base.current.unwrapped
    if not isinstance(base, H5MotionEnv):
        raise H5GymError(f"expected an H5 environment, got {type(base).__name__}")
    return base


class MultiMotionEnv(gym.Env[np.ndarray, np.ndarray]):
    """Environments of several motions (same robot, same action and observation spaces), one per episode.

    ``reset(seed=s)`` draws the motion uniformly from s (unless ``options["motion"]`` names it) and
    resets that environment with s; ``step`` steps it. ``info["motion"]`` is the motion's name.

    Args:
        envs: the environments, one per motion (each possibly wrapped, e.g. by a controller).

    Raises:
        H5GymError: fewer than one environment, or spaces that differ.
    """

    def __init__(self, envs: Sequence[gym.Env[np.ndarray, np.ndarray]]) -> None:
        if not envs:
            raise H5GymError("MultiMotionEnv: no environments")
        self.envs = list(envs)
        self.motions = [active_env(e).plan.name for e in self.envs]
        first = self.envs[0]
        for name, env in zip(self.motions, self.envs, strict=True):
            if env.action_space != first.action_space or env.observation_space != first.observation_space:
                raise H5GymError(f"MultiMotionEnv: {name}'s spaces differ from {self.motions[0]}'s")
        self.action_space = first.action_space
        self.observation_space = first.observation_space
        self.index = 0
        self._rng = np.random.default_rng()

    @property
    def current(self) -> gym.Env[np.ndarray, np.ndarray]:
        """The environment of the episode being played."""
        return self.envs[self.index]

    @property
    def max_episode_steps(self) -> int:
        """The current motion's number of control steps."""
        return active_env(self.current).max_episode_steps

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw the motion and reset its environment with ``seed`` and the other ``options``.

        Raises:
            H5GymError: ``options["motion"]`` names a motion this environment does not hold.
        """
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng([seed, _SEED_SALT])
        options = dict(options or {})
        motion = options.pop("motion", None)
        if motion is None:
            self.index = int(self._rng.integers(len(self.envs)))
        elif motion in self.motions:
            self.index = self.motions.index(motion)
        else:
            raise H5GymError(f"MultiMotionEnv: no motion {motion!r} (holds {', '.join(self.motions)})")
        obs, info = self.current.reset(seed=seed, options=options or None)
        info["motion"] = self.motions[self.index]
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the current motion's environment."""
        obs, reward, terminated, truncated, info = self.current.step(action)
        info["motion"] = self.motions[self.index]
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        """Close every environment."""
        for env in self.envs:
            env.close()
