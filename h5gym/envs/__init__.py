"""Gymnasium environments: H5 playing the built-in motions (and any motion file) in PyBullet.

====================== ===================== =====================================================
id                     motion                notes
====================== ===================== =====================================================
``H5Walk-v0``          ``walk``              straight walk (paper section 5.1)
``H5StepDown-v0``      ``step_down``         walk off a platform
``H5Squat-v0``         ``squat``             step forward and squat down (section 5.2)
``H5StandUpArms-v0``   ``stand_up_arms``     stand up from a seat with the hands (section 5.3)
``H5Motion-v0``        ``motion=``           any built-in name, motion file (YAML) or trajectory
====================== ===================== =====================================================

Every id builds :class:`~h5gym.envs.h5_motion.H5MotionEnv` with the given kwargs and, with
``compensator=True`` (default), wraps it in :class:`~h5gym.wrappers.TorsoCompliance` (its gains via
``compensator_gains={...}``). ``gymnasium.make("H5Walk-v0")`` works after ``import h5gym``, and
``gymnasium.make("h5gym:H5Walk-v0")`` imports h5gym on the fly. Episodes end at the end of the
motion: ``max_episode_steps`` is the motion's number of control steps at the default 200 Hz (and
the environment truncates by itself at the end of the motion at any rate).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym

#: The registered environments of the built-in motions: id -> motion name.
BUILTIN_ENVS: dict[str, str] = {
    "H5Walk-v0": "walk",
    "H5StepDown-v0": "step_down",
    "H5Squat-v0": "squat",
    "H5StandUpArms-v0": "stand_up_arms",
}
#: The generic environment, taking ``motion=``.
GENERIC_ENV = "H5Motion-v0"
#: Control rate of the registered environments, Hz (the trajectories' 5 ms grid).
DEFAULT_CONTROL_HZ = 200.0


def make_env(
    motion: str | Path = "walk",
    *,
    compensator: bool = True,
    compensator_gains: Mapping[str, float] | None = None,
    **kwargs: Any,
) -> gym.Env[Any, Any]:
    """An :class:`~h5gym.envs.h5_motion.H5MotionEnv` for ``motion``, wrapped in the compensator.

    Args:
        motion: built-in motion name, motion file (YAML) or trajectory file (.npz).
        compensator: wrap in :class:`~h5gym.wrappers.TorsoCompliance` (default True); False gives
            bare playback (plus the agent's action).
        compensator_gains: keyword arguments of :class:`~h5gym.wrappers.TorsoCompliance`.
        **kwargs: keyword arguments of :class:`~h5gym.envs.h5_motion.H5MotionEnv`.
    """
    from h5gym.envs.h5_motion import H5MotionEnv
    from h5gym.wrappers import TorsoCompliance

    env: gym.Env[Any, Any] = H5MotionEnv(motion, **kwargs)
    if compensator:
        env = TorsoCompliance(env, **dict(compensator_gains or {}))
    elif compensator_gains:
        raise TypeError("compensator_gains given with compensator=False")
    return env


def motion_steps(motion: str | Path, control_hz: float = DEFAULT_CONTROL_HZ) -> int | None:
    """Number of control steps of a built-in motion or motion file at ``control_hz``, or None.

    Read from the on-disk cache of the equilibrated motion when it is there, else from the plugin's
    input motion (the equilibration keeps the time grid); None when the motion cannot be built.
    """
    from h5gym.envs.cache import motion_duration_s

    try:
        duration = motion_duration_s(motion)
    except Exception:  # a broken motion file must not break `import h5gym`; make() will report it
        return None
    return round(duration * control_hz)


def register_envs() -> None:
    """Register the H5 environments with Gymnasium (idempotent; called on ``import h5gym``)."""
    for env_id, motion in BUILTIN_ENVS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="h5gym.envs:make_env",
                kwargs={"motion": motion},
                max_episode_steps=motion_steps(motion),
            )
    if GENERIC_ENV not in gym.registry:
        gym.register(id=GENERIC_ENV, entry_point="h5gym.envs:make_env")


__all__ = ["BUILTIN_ENVS", "GENERIC_ENV", "make_env", "motion_steps", "register_envs"]
