"""Domain randomisation of the perturbations of an H5 environment, drawn at each reset.

The environment randomises some perturbations by itself from the episode's seed, at fixed
magnitudes given as its kwargs: the per-link mass factors (``link_mass_error``), the sensor noise
(``sensor_noise``, per step) and which touchdown lands early. :class:`PerturbationRandomizer` adds
what a kwarg holds fixed: whether the torso is pushed and with which impulse, time and direction,
and whether a touchdown lands early and how early (the height of the box under the foot).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.envs.perturbations import PUSH_WINDOW_MARGIN
from h5gym.errors import H5GymError

#: Mixed into the episode seed so that the draws here are independent of the environment's own.
_SEED_SALT = 0x5EED


@dataclass(frozen=True)
class Randomization:
    """Distributions of the perturbations drawn at each reset.

    Attributes:
        push_probability: probability that the episode has one push on the torso.
        push_impulse_Ns: (low, high) of the push's impulse, N·s, uniform; its direction is a
            uniform horizontal angle and its time uniform in the middle of the motion (the
            environment's ``PUSH_WINDOW_MARGIN`` left out at each end).
        push_duration_s: duration of the push, s (force = impulse / duration).
        floor_probability: probability that one touchdown of the motion lands early.
        floor_height_error_m: (low, high) of the height of the box under that foot, m, uniform.
    """

    push_probability: float = 0.8
    push_impulse_Ns: tuple[float, float] = (0.0, 20.0)
    push_duration_s: float = 0.1
    floor_probability: float = 0.3
    floor_height_error_m: tuple[float, float] = (0.005, 0.015)

    def __post_init__(self) -> None:
        probabilities = (self.push_probability, self.floor_probability)
        ranges = (self.push_impulse_Ns, self.floor_height_error_m)
        if not all(0.0 <= p <= 1.0 for p in probabilities):
            raise H5GymError(f"Randomization: probabilities must be in [0, 1], got {probabilities}")
        if not all(0.0 <= lo <= hi for lo, hi in ranges) or self.push_duration_s <= 0:
            raise H5GymError(f"Randomization: ranges must be 0 <= low <= high, duration > 0, got {self}")

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-serialisable mapping."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Randomization:
        """The inverse of :meth:`to_dict`."""
        fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**fields)


class PerturbationRandomizer(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Draws a push and an early touchdown for each episode of an H5 environment.

    At ``reset(seed=s)`` the wrapper's generator is re-seeded from s, so an episode is a function
    of its seed; resets without a seed continue the sequence. Both go to the environment as reset
    options (explicit ``options`` win): the push as ``push``, the early touchdown as
    ``floor_height_error_m`` (0: none), whose box the environment builds in its world for that
    episode under a landing it draws.
    ``info["randomization"]`` holds the episode's draw (push impulse N·s, angle rad, time s,
    floor height m).

    Args:
        env: an H5 environment (:class:`~h5gym.envs.h5_motion.H5MotionEnv`, possibly wrapped).
        randomization: the distributions (default :class:`Randomization`).

    Raises:
        H5GymError: ``env`` is not an H5 environment.
    """

    def __init__(
        self, env: gym.Env[np.ndarray, np.ndarray], randomization: Randomization | None = None
    ) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, H5MotionEnv):
            raise H5GymError(
                f"PerturbationRandomizer wraps an H5MotionEnv, got {type(env.unwrapped).__name__}"
            )
        self._base: H5MotionEnv = env.unwrapped
        self.randomization = randomization if randomization is not None else Randomization()
        self._rng = np.random.default_rng()

    def draw(self) -> dict[str, float]:
        """The next episode's perturbations (0 where there is none), in a fixed order of draws."""
        r, rng = self.randomization, self._rng
        pushed = rng.random() < r.push_probability
        impulse = float(rng.uniform(*r.push_impulse_Ns)) if pushed else 0.0
        angle = float(rng.uniform(0.0, 2.0 * math.pi))
        duration = self._base.plan.duration_s
        time_s = float(rng.uniform(PUSH_WINDOW_MARGIN * duration, (1.0 - PUSH_WINDOW_MARGIN) * duration))
        early = rng.random() < r.floor_probability
        height = float(rng.uniform(*r.floor_height_error_m)) if early else 0.0
        return {
            "push_impulse_Ns": impulse,
            "push_angle_rad": angle,
            "push_time_s": time_s,
            "floor_height_error_m": height,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw the episode's perturbations, then reset the environment with them."""
        if seed is not None:
            self._rng = np.random.default_rng([seed, _SEED_SALT])
        episode = self.draw()
        pushes = []
        if episode["push_impulse_Ns"] > 0:
            force = episode["push_impulse_Ns"] / self.randomization.push_duration_s
            angle = episode["push_angle_rad"]
            pushes.append(
                {
                    "time_s": episode["push_time_s"],
                    "duration_s": self.randomization.push_duration_s,
                    "force_N": [force * math.cos(angle), force * math.sin(angle), 0.0],
                }
            )
        obs, info = self.env.reset(
            seed=seed,
            options={
                "push": pushes,
                "floor_height_error_m": episode["floor_height_error_m"],
                **(options or {}),
            },
        )
        info["randomization"] = episode
        return obs, info
