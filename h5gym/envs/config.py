"""The validated configuration of an H5 environment: every knob, with its unit and range.

:class:`EnvConfig` holds what :class:`~h5gym.envs.h5_motion.H5MotionEnv` takes besides the motion:
rates, the generator settings, the perturbations, the action, the reward weights, the servo and
the camera. ``gymnasium.make("H5Walk-v0", **kwargs)`` builds one from its keyword arguments; a
misspelt name gets a "did you mean" error and a value out of range names the field and what it
expects (:class:`~h5gym.errors.EnvConfigError`), never a traceback from deep inside the simulator.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from h5gym.errors import EnvConfigError, unknown_name_hint


class EnvConfig(BaseModel):
    """Every keyword argument of the H5 environments (the motion aside), validated.

    Units are in the field names or descriptions; world frame, z up. See
    :class:`~h5gym.envs.h5_motion.H5MotionEnv` for what each one does.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)

    # rates and the plan
    control_hz: float = Field(200.0, gt=0, description="agent step rate, Hz")
    physics_hz: float = Field(
        1000.0, gt=0, description="physics and joint servo rate, Hz (unset: the robot file's servo_hz)"
    )
    equilibrate: bool = Field(True, description="play the equilibrated motion (False: the input)")
    gain: float | None = Field(None, gt=0, lt=1, description="generator gain K (None: the file's)")
    tol_mm: float | None = Field(None, gt=0, description="generator tolerance, mm (None: the file's)")
    feedforward: bool = Field(True, description="add the plan's inverse-dynamics torques to the servo")
    # perturbations
    push: Any = Field(None, description="pushes: a mapping {time_s, force_N, duration_s} or a list")
    push_impulse_Ns: float = Field(0.0, ge=0, description="impulse of one random push per episode, N·s")
    push_duration_s: float = Field(0.1, gt=0, description="duration of the random push, s")
    push_direction: Literal["any", "lateral", "sagittal"] = "any"
    floor_height_error_m: float = Field(0.0, ge=0, description="early-touchdown box height, m")
    floor_error_landing: int | None = Field(None, ge=0, description="which clean touchdown (None: drawn)")
    link_mass_error: float = Field(0.0, ge=0, lt=1, description="link masses × U(1 ± e)")
    mass_scale: float = Field(1.0, gt=0, description="fixed factor on every link's mass")
    sensor_noise: float | dict[str, float] = Field(0.0, description="noise standard deviations")
    floor_friction: float | None = Field(
        None, gt=0, description="floor Coulomb friction (None: the engine's default or world_options')"
    )
    # action and reward
    actions: Literal["torso", "torso+feet", "torso+step"] = Field(
        "torso", description="the action's parts, by name (H5MotionEnv's action table)"
    )
    action_scale_m: float = Field(0.03, gt=0, description="largest torso offset of the action, m")
    foot_action_rad: float = Field(0.05, gt=0, description="largest sole tilt of the torso+feet action, rad")
    step_action_m: float = Field(
        0.05, gt=0, description="largest next-foothold offset of the torso+step action, m"
    )
    joint_residual: bool = Field(False, description="add the 24 limb joint-target residuals")
    joint_residual_rad: float = Field(0.05, gt=0, description="largest joint-target residual, rad")
    healthy_reward: float = Field(1.0, description="reward per step while standing")
    zmp_cost_weight: float = Field(10.0, ge=0, description="weight of the ZMP distance, 1/m")
    cog_cost_weight: float = Field(10.0, ge=0, description="weight of the COG distance, 1/m")
    ctrl_cost_weight: float = Field(0.1, ge=0, description="weight of ‖a‖²")
    zmp_error_cap_m: float = Field(0.1, gt=0, description="ZMP distance where its cost saturates, m")
    # simulator
    engine: Literal["pybullet", "mujoco"] = Field(
        "pybullet", description="physics engine (mujoco: the extra h5gym[mujoco], make setup-mujoco)"
    )
    settle_s: float = Field(0.5, ge=0, description="time the first posture is held, s")
    kp: float | dict[str, float] | None = Field(None, description="joint PD stiffness, N·m/rad")
    kd: float | dict[str, float] | None = Field(None, description="joint PD damping, N·m·s/rad")
    world_options: dict[str, Any] | None = Field(None, description="further H5World keyword arguments")
    # rendering
    render_mode: Literal["rgb_array", "rgb_array_list", "human"] | None = None
    render_width: int = Field(640, gt=0, description="rgb_array width, pixels")
    render_height: int = Field(480, gt=0, description="rgb_array height, pixels")
    render_fps: float = Field(25.0, gt=0, description="video frame rate, Hz (at most control_hz is used)")
    render_overlay: bool = Field(True, description="draw the ZMPs, support polygon and time on frames")
    camera: Literal["follow", "fixed"] = Field("follow", description="camera following the torso, or fixed")
    camera_distance_m: float = Field(2.5, gt=0, description="camera distance from the torso, m")
    camera_yaw_deg: float = Field(50.0, description="camera yaw, degrees")
    camera_pitch_deg: float = Field(-25.0, description="camera pitch, degrees")

    @model_validator(mode="after")
    def _rates(self) -> EnvConfig:
        substeps = self.physics_hz / self.control_hz
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ValueError(
                f"physics_hz ({self.physics_hz}) must be a positive multiple of "
                f"control_hz ({self.control_hz})"
            )
        return self

    @property
    def frame_every(self) -> int:
        """Control steps per video frame: the frame rate ``render_fps`` rounded to a divisor of the
        control rate (one frame per step when ``render_fps`` exceeds the control rate)."""
        return max(1, round(self.control_hz / self.render_fps))

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.physics_hz / self.control_hz)

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any], *, where: str = "environment") -> EnvConfig:
        """The config of keyword arguments, with a "did you mean" error for an unknown name.

        Raises:
            EnvConfigError: an unknown name, a wrong type or a value out of range; the message
                names the field, the value given and what was expected.
        """
        for key in kwargs:
            if key not in cls.model_fields:
                hint = unknown_name_hint(key, list(cls.model_fields))
                raise EnvConfigError(f"{where}: unknown keyword argument {key!r}{hint}", field=key)
        try:
            return cls.model_validate(dict(kwargs))
        except ValidationError as exc:
            field, message = validation_message(exc)
            raise EnvConfigError(f"{where}: {field}: {message}", field=field) from None

    def replace(self, **changes: Any) -> EnvConfig:
        """A copy with ``changes``, validated like :meth:`from_kwargs`."""
        return type(self).from_kwargs({**self.model_dump(exclude_unset=True), **changes})


def validation_message(exc: ValidationError) -> tuple[str, str]:
    """The first error of a pydantic ValidationError as (field path, "expected …, got …")."""
    err = exc.errors()[0]
    field = ".".join(str(p) for p in err["loc"]) or "value"
    return field, f"{err['msg']} (got {err.get('input')!r})"
