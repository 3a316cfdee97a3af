"""Gymnasium environments: H5 playing the built-in motions (and any motion file) in PyBullet.

======================= ===================== =====================================================
id                      motion                notes
======================= ===================== =====================================================
``H5Walk-v0``           ``walk``              straight walk (paper section 5.1)
``H5StepDown-v0``       ``step_down``         walk off a platform
``H5Squat-v0``          ``squat``             step forward and squat down (section 5.2)
``H5StandUpArms-v0``    ``stand_up_arms``     stand up from a seat with the hands (section 5.3)
``H5StandUpSeated-v0``  ``stand_up_seated``   the same from sitting, the seat a contact (fig. 11)
``H5Motion-v0``         ``motion=``           any built-in name, motion file (YAML) or trajectory
======================= ===================== =====================================================

Every id builds :class:`~h5gym.envs.h5_motion.H5MotionEnv` with the given kwargs (validated by
:class:`~h5gym.envs.config.EnvConfig`) and runs the balance controller named by ``controller=``
beside it (:class:`~h5gym.wrappers.ControlledEnv`): ``"torso_compliance"`` (the paper's online
compensator, default) or None (bare playback); its gains via ``controller_gains={...}``. The older
``compensator=False`` and ``compensator_gains=`` mean ``controller=None`` and ``controller_gains=``.
``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point", engine="mujoco")``
builds N environments stepped together in MuJoCo (:mod:`h5gym.envs.vector`), in bare playback
unless ``controller="torso_compliance"`` is given.
``gymnasium.make("H5Walk-v0")`` works after ``import h5gym``, and ``gymnasium.make("h5gym:H5Walk-v0")``
imports h5gym on the fly. Registration does no work: episodes end at the end of the motion because
the environment truncates itself (no ``TimeLimit``; ``env.unwrapped.max_episode_steps`` is the
number of control steps).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym

if TYPE_CHECKING:
    from h5gym.controllers import Controller

#: The registered environments of the built-in motions: id -> motion name.
BUILTIN_ENVS: dict[str, str] = {
    "H5Walk-v0": "walk",
    "H5StepDown-v0": "step_down",
    "H5Squat-v0": "squat",
    "H5StandUpArms-v0": "stand_up_arms",
    "H5StandUpSeated-v0": "stand_up_seated",
}
#: The generic environment, taking ``motion=``.
GENERIC_ENV = "H5Motion-v0"
#: Control rate of the registered environments, Hz (the trajectories' 5 ms grid).
DEFAULT_CONTROL_HZ = 200.0
#: Marks "argument not given" (None is a value of ``controller``).
_UNSET: Any = object()


def make_env(
    motion: str | Path = "walk",
    *,
    controller: str | Controller | None = _UNSET,
    controller_gains: Mapping[str, float] | None = None,
    compensator: bool | None = None,
    compensator_gains: Mapping[str, float] | None = None,
    **kwargs: Any,
) -> gym.Env[Any, Any]:
    """An :class:`~h5gym.envs.h5_motion.H5MotionEnv` for ``motion`` with a balance controller beside it.

    Args:
        motion: built-in motion name, motion file (YAML) or trajectory file (.npz).
        controller: a controller name (:func:`h5gym.controllers.controller_names`), a controller
            object, or None for bare playback (plus the agent's action). Default
            ``"torso_compliance"``.
        controller_gains: keyword arguments of the named controller (default: the motion file's
            ``controller:`` block for that controller, see :func:`motion_controller_gains`).
        compensator: the older switch: False is ``controller=None``, True the default controller.
        compensator_gains: the older name of ``controller_gains``.
        **kwargs: fields of :class:`~h5gym.envs.config.EnvConfig`.

    Raises:
        EnvConfigError: an unknown or out-of-range keyword argument.
        H5GymError: an unknown controller or gain, or contradicting arguments.
    """
    from h5gym.controllers import DEFAULT_CONTROLLER, make_controller
    from h5gym.envs.h5_motion import H5MotionEnv
    from h5gym.errors import H5GymError
    from h5gym.wrappers import ControlledEnv, TorsoCompliance

    controller, controller_gains = controller_choice(
        controller, controller_gains, compensator, compensator_gains, default=DEFAULT_CONTROLLER
    )
    env: gym.Env[Any, Any] = H5MotionEnv(motion, **kwargs)
    if controller is None:
        return env
    if isinstance(controller, str) and controller_gains is None:
        # The motion file's gains for this controller, checked by the controller with the file named.
        file_gains = motion_controller_gains(motion, controller)
        try:
            make_controller(controller, **file_gains)
        except H5GymError as exc:
            raise H5GymError(f"{motion}: controller.{controller}: {exc}") from None
        controller_gains = file_gains
    if controller == DEFAULT_CONTROLLER:
        return TorsoCompliance(env, **dict(controller_gains or {}))
    if isinstance(controller, str):
        controller = make_controller(controller, **dict(controller_gains or {}))
    elif controller_gains:
        raise H5GymError("controller_gains go with a controller name, not a controller object")
    return ControlledEnv(env, controller)


def controller_choice(
    controller: Any,
    controller_gains: Mapping[str, float] | None,
    compensator: bool | None,
    compensator_gains: Mapping[str, float] | None,
    *,
    default: str | None,
) -> tuple[Any, Mapping[str, float] | None]:
    """The controller and its gains of :func:`make_env`'s arguments, the older ``compensator``
    switches folded in (``controller`` left out: ``default``).

    Raises:
        H5GymError: both gains' names, a contradicting ``compensator``, or gains for bare playback.
    """
    from h5gym.controllers import DEFAULT_CONTROLLER
    from h5gym.errors import H5GymError

    if compensator_gains is not None:
        if controller_gains is not None:
            raise H5GymError("give controller_gains or its older name compensator_gains, not both")
        controller_gains = compensator_gains
    if compensator is not None:
        if controller is not _UNSET and (controller is None) == bool(compensator):
            raise H5GymError(f"compensator={compensator} contradicts controller={controller!r}")
        if controller is _UNSET:
            controller = DEFAULT_CONTROLLER if compensator else None
    if controller is _UNSET:
        controller = default
    if controller is None and controller_gains:
        raise H5GymError("controller gains given for bare playback (controller=None)")
    return controller, controller_gains


def motion_controller_gains(motion: str | Path, controller: str) -> dict[str, float]:
    """The gains the ``controller:`` block of a motion file gives ``controller`` ({} if none; a
    trajectory file, .npz, has no such block).

    Raises:
        MotionSpecError: no such motion or a malformed motion file.
    """
    from h5gym.motion.builtin_files import motion_file_path
    from h5gym.motion.loader import load_motion

    if str(motion).endswith(".npz"):
        return {}
    return dict(load_motion(motion_file_path(motion)).file.controller.get(controller, {}))


def motion_steps(motion: str | Path, control_hz: float = DEFAULT_CONTROL_HZ) -> int | None:
    """Number of control steps of a built-in motion or motion file at ``control_hz``, or None.

    Builds the input motion (the equilibration keeps its time grid) unless its duration is in the
    on-disk cache; None when the motion cannot be built. Registration no longer calls it.
    """
    from h5gym.envs.cache import motion_duration_s

    try:
        duration = motion_duration_s(motion)
    except Exception:  # None means "cannot be built"; make() reports why
        return None
    return round(duration * control_hz)


def register_envs() -> None:
    """Register the H5 environments with Gymnasium (idempotent; does no work: no motion is built)."""
    vector = "h5gym.envs.vector:make_vector_env"  # make_vec(..., vectorization_mode="vector_entry_point")
    for env_id, motion in BUILTIN_ENVS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="h5gym.envs:make_env",
                vector_entry_point=vector,
                kwargs={"motion": motion},
            )
    if GENERIC_ENV not in gym.registry:
        gym.register(id=GENERIC_ENV, entry_point="h5gym.envs:make_env", vector_entry_point=vector)


__all__ = [
    "BUILTIN_ENVS",
    "GENERIC_ENV",
    "make_env",
    "motion_controller_gains",
    "motion_steps",
    "register_envs",
]
