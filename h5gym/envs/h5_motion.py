"""The H5 playing a dynamically equilibrated motion in PyBullet, as a Gymnasium environment.

The environment composes its pieces: the validated configuration (:mod:`h5gym.envs.config`), the
plan (:mod:`h5gym.envs.plan`), the perturbations drawn per episode (:mod:`h5gym.envs.perturbations`),
the actuation (:mod:`h5gym.envs.actuation`), the sensor noise (:mod:`h5gym.envs.sensors`), the
reward (:mod:`h5gym.envs.reward`) and the simulated world (:class:`h5gym.sim.H5World`). Balance
controllers run beside it (:mod:`h5gym.controllers`, :class:`h5gym.wrappers.ControlledEnv`).
"""

from __future__ import annotations

import importlib.util
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pinocchio as pin
from gymnasium import spaces

from h5gym.dynamics.scalar import floor_margin
from h5gym.dynamics.support import ZMP_ON_SUPPORT_PLANE
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.actuation import ServoPlan, TorsoOffsetIK, UpperBody
from h5gym.envs.commands import FootAdjustment
from h5gym.envs.config import EnvConfig
from h5gym.envs.perturbations import (
    PUSH_WINDOW_MARGIN,
    TOUCHDOWN_BOX_MARGIN_M,
    Episode,
    Push,
    TouchdownSpot,
    draw_episode,
    parse_pushes,
    touchdown_spots,
)
from h5gym.envs.plan import MotionPlan, load_plan
from h5gym.envs.reward import RewardWeights
from h5gym.envs.sensors import SensorNoise
from h5gym.errors import EnvConfigError, H5GymError, InfeasibleMotionError
from h5gym.scene import Box
from h5gym.sim.camera import camera_settings, frame_overlay
from h5gym.sim.engine import World, world_class
from h5gym.sim.exceptions import DisplayUnavailableError
from h5gym.sim.playback import FallCriterion
from h5gym.sim.world import H5World

#: Render modes that work on this machine: "human" needs a display (a PyBullet GUI window).
_HAS_DISPLAY = not sys.platform.startswith("linux") or bool(os.environ.get("DISPLAY"))

#: The limbs (robot-file roles) whose soles the ``torso+feet`` action tilts, in the action's order.
FOOT_LIMBS = ("left_leg", "right_leg")
#: Action dimensions after the torso's two, by ``actions`` name (the joint residuals come after).
ACTION_EXTRA = {"torso": 0, "torso+feet": 2 * len(FOOT_LIMBS), "torso+step": 2}

__all__ = [
    "ACTION_EXTRA",
    "FOOT_LIMBS",
    "PUSH_WINDOW_MARGIN",
    "TOUCHDOWN_BOX_MARGIN_M",
    "H5MotionEnv",
    "Push",
]


class H5MotionEnv(gym.Env[np.ndarray, np.ndarray]):
    """H5 plays a dynamically equilibrated motion in PyBullet; the agent moves its torso.

    The motion (a built-in name, a motion file or a trajectory file) is equilibrated once by
    Kagami et al.'s generator and cached (:func:`h5gym.envs.plan.load_plan`). Each episode puts the
    robot at the motion's first posture, lets the contacts load for ``settle_s`` and plays the
    motion on the simulated robot (``physics_hz`` joint PD servo loop, H5World). With a zero action
    and ``feedforward=False`` the joint targets are exactly those of open-loop playback
    (:func:`h5gym.sim.play`), and so is the episode, bit for bit. The action
    moves the torso horizontally away from its planned path: the legs (and any limb whose end
    effector touches the environment during the motion) are re-solved by inverse kinematics so that
    their end effectors stay at their planned poses; every other joint keeps its planned angle.
    The registered environments (``H5Walk-v0`` ...) run a balance controller beside this one,
    chosen by name (``controller="torso_compliance"``, the paper's online torso-position
    compliance, by default; :mod:`h5gym.controllers`, :class:`h5gym.wrappers.ControlledEnv`).

    Feed-forward: the joint torques of the plan (inverse dynamics of the rigid model with the
    contact wrench split between the supporting patches, :func:`~h5gym.envs.plan.feedforward_torques`)
    are added to the PD law, τ = k_p (q* − q) + k_d (q̇* − q̇) + τ_ff (applied as the target offset
    τ_ff / k_p, which is the same torque). Without it the servo must sag by τ / k_p to carry the
    body, which tilts the torso in single support (docs/benchmarks.md gives the ZMP error with
    and without it).

    **Action** (float32 ``Box(-1, 1)``), its parts chosen by name with ``actions`` (default
    ``"torso"``), plus the 24 joint residuals at the end with ``joint_residual``:

    ============ ====== ================================================== =========================
    ``actions``  index  meaning                                            unit after scaling
    ============ ====== ================================================== =========================
    all          0, 1   torso offset from the plan along world x, y        × ``action_scale_m``, m
    torso+feet   2, 3   left sole (``left_leg``) tilt: pitch (toe down),   × ``foot_action_rad``, rad
                        roll (+y edge up), added to the controller's
    torso+feet   4, 5   right sole (``right_leg``) tilt: pitch, roll       × ``foot_action_rad``, rad
    torso+step   2, 3   offset of the next foothold from the plan's, world × ``step_action_m``, m
                        x, y (:attr:`step_request_m`; a controller that
                        steps applies it, ``controller="online"``; the
                        others ignore it)
    any          next   joint-target residuals of the 24 limb joints in    × ``joint_residual_rad``,
                        ``joint_residual_names`` order (``joint_residual``) rad
    ============ ====== ================================================== =========================

    The sole tilts are the stabilizer's ankle admittance lever (:class:`~h5gym.envs.commands.FootAdjustment`
    pitch and roll, added to what the controller commands); the foothold offset is bounded by the
    controller's own step limits (the leg's reach).

    Besides the action, :attr:`compensation_m` (m, (2,)) is added to the torso offset unclipped
    and unscaled, :attr:`foot_adjustment` (by contact name,
    :class:`~h5gym.envs.commands.FootAdjustment`) raises or tilts single end effectors and
    :attr:`torso_tilt_rad` turns the torso about its origin or the hips (:attr:`torso_tilt_pivot`:
    the hip strategy); the controller
    (:class:`~h5gym.wrappers.ControlledEnv`) sets them at each step (0 otherwise).
    The offset is applied at the end of the control step and ramped linearly over its physics
    steps (targets and target rates), like the interpolation of the plan itself.

    **Observation** (float32 ``Box(-inf, inf)``), n = 30 joints, k = 4 contact patches for H5:

    ================= ====== ==========================================================
    slice             size   quantity
    ================= ====== ==========================================================
    0 : n             n      joint angles, rad (``H5World.joint_names`` order)
    n : 2n            n      joint rates, rad/s
    2n : 2n+4         4      torso orientation quaternion (x, y, z, w), world frame (IMU)
    2n+4 : 2n+7       3      torso angular velocity, torso frame, rad/s (gyro)
    2n+7 : 2n+9       2      measured ZMP minus torso position, world x, y, m (0 airborne)
    2n+9 : 2n+11      2      desired ZMP minus torso position, world x, y, m
    2n+11 : 2n+11+k   k      normal force on each contact patch / robot weight
    2n+11+k           1      motion phase t / T
    ================= ====== ==========================================================

    **Reward** (each term is in ``info``): ``reward = reward_alive + reward_zmp + reward_cog +
    reward_action`` with

    - ``reward_alive = healthy_reward`` while the robot has not fallen, else 0;
    - ``reward_zmp = −zmp_cost_weight · min(‖p − p*‖, zmp_error_cap_m)`` (horizontal distance of the
      measured ZMP from the desired one, m; the cap also when airborne);
    - ``reward_cog = −cog_cost_weight · ‖c − c*‖`` (horizontal COG distance from the plan, m);
    - ``reward_action = −ctrl_cost_weight · ‖a‖²`` (the agent's action only, not the compensation).

    **Episode end**: ``terminated`` when the robot falls (torso below half its standing height or
    tilted more than 45° from the planned torso orientation, :class:`~h5gym.sim.FallCriterion`);
    ``truncated`` at the end of the motion, after :attr:`max_episode_steps` steps (the environment
    truncates itself; the registrations add no ``TimeLimit``).

    **Info** of ``reset`` only: ``contact_names``, ``contact_limbs`` and ``contact_size_m`` (m, (k, 2)),
    ``mass_kg``, ``upper_body_inertia_kgm2`` and ``upper_body_cog_lever_m`` (what a torso tilt turns,
    at the first sample: :class:`~h5gym.envs.actuation.UpperBody`; ``upper_body_hips_inertia_kgm2``
    and ``upper_body_hips_cog_lever_m`` the same about the hips), what does not change during an
    episode. **Info** of every step: ``time_s`` (motion time, s),
    ``zmp_measured`` and ``zmp_desired`` (world, m, (3,); measured with the sensor noise, NaN when
    airborne; for a motion whose trajectory meta has ``zmp_plane: support`` (the stand-up with arms),
    ``zmp_measured`` is on the desired ZMP's plane: the slanted or plural-plane ZMP of all the contact
    forces where the plan's ``support_normal`` is not vertical; the floor ZMP elsewhere and for the other
    motions), ``zmp_floor`` (the floor ZMP, with the same noise; equal to ``zmp_measured`` except on a
    slanted plane of such a motion), ``cog`` and ``cog_velocity`` (the COG the robot's sensors give:
    Pinocchio model on the measured base pose and joint angles, m, m/s, (3,)), ``cog_desired``,
    ``cog_velocity_desired`` (plan), ``cog_height_m`` (planned COG height above the desired ZMP, m),
    ``k_cog`` (Δtorso/Δcog of the plan, (2,)), ``zmp_margin_m`` (signed distance, m, of the true floor ZMP
    inside the floor support polygon of the loaded contact patches, corners from the robot's actual link
    poses; −inf when airborne), ``torso_position`` (true, m, (3,)), ``torso_position_desired``,
    ``torso_offset_m`` (applied, m, (2,)), ``torso_tilt_rad`` (applied, rad, (2,)), ``compensation_m``,
    ``normal_force`` (N, (k,)), ``contact_cop`` (each patch's measured centre of pressure, world, m,
    (k, 3); zeros where the patch carries less than the sensing threshold, see ``normal_force``),
    ``contact_active_desired`` (the plan's contact schedule at the nearest sample, bool, (k,)),
    ``contact_position_desired`` and ``contact_rotation_desired`` (the planned patch frames, world, m,
    (k, 3) and (k, 3, 3)), ``fallen``, ``ik_failed`` (the offset put an end effector out of reach, the
    previous correction was kept), the four reward terms and, with ``actions="torso+step"``,
    ``step_request_m`` (:attr:`step_request_m`).

    Args:
        motion: a built-in motion name (``walk``, ``step_down``, ``squat``, ``stand_up_arms``), a
            motion file (YAML) or a trajectory file (``.npz``, played as it is). Default ``"walk"``.
        config: an :class:`~h5gym.envs.config.EnvConfig` instead of the keyword arguments below
            (each keyword is a field of it, validated there: an unknown name gets a "did you mean").
        control_hz: agent step rate, Hz (default 200: the trajectory's 5 ms grid); ``physics_hz``
            must be a multiple of it.
        physics_hz: physics and joint servo rate, Hz (default 1000: H5's 1 ms servo loop).
        equilibrate: play the equilibrated motion (default True); False plays the statically
            stable input motion at speed (the generator with ``max_iter=0``).
        gain: generator gain K, 0 < K < 1 (default None: the motion file's).
        tol_mm: generator tolerance on the mean ZMP error, mm (default None: the motion file's).
        feedforward: add the plan's inverse-dynamics torques to the servo (default True).
        push: pushes on the torso: None (default), one or a list of mappings
            ``{time_s, force_N (3,), duration_s}`` (world frame, N, s; motion time).
        push_impulse_Ns: magnitude of one extra push per episode, N·s (default 0: none); its time
            is uniform in the middle 80 % of the motion and its direction drawn by
            ``push_direction``, from the episode's seed.
        push_duration_s: duration of that push, s (default 0.1); force = impulse / duration.
        push_direction: ``"any"`` (uniform horizontal angle, default), ``"lateral"`` (±y) or
            ``"sagittal"`` (±x).
        floor_height_error_m: height of a thin static box (default 0: none), m, laid under the
            spot where one swing foot lands (the sole plus ``TOUCHDOWN_BOX_MARGIN_M`` on each
            side): that foot touches down early, as in the paper's walking experiment. Not a
            global floor offset, which would change nothing once the robot starts on the floor.
            Only touchdowns whose spot overlaps no other footprint of the motion get a box
            (:attr:`touchdown_spots`); a motion without one is not perturbed. The box is built
            in the world per episode, so ``reset(options={"floor_height_error_m": h})`` lays
            one of any height for that episode (as do the other reset options, see :meth:`reset`).
        floor_error_landing: which of :attr:`touchdown_boxes` (in time order, 0: the first) is laid,
            or None (default) for one drawn from the seed at each reset.
        link_mass_error: model error: every URDF link's mass and inertia are scaled by a factor
            drawn uniformly from [1 − e, 1 + e] at each reset (default 0: none; 0.1: ±10 %).
        mass_scale: a fixed factor on every link's mass (default 1.0), applied with the above.
        floor_friction: the floor's Coulomb friction coefficient, > 0 (default None: the engine's
            default, or ``world_options["floor_friction"]``).
        sensor_noise: Gaussian sensor noise standard deviations: a float σ for ZMP σ m,
            orientation σ rad and angular velocity σ rad/s, or a mapping with keys ``zmp_m``,
            ``imu_rad``, ``gyro_rad_s``, ``force_N`` (default 0: noiseless).
        actions: the action's parts, ``"torso"`` (default), ``"torso+feet"`` or ``"torso+step"``
            (the action table above).
        action_scale_m: largest torso offset the action commands, m, > 0 (default 0.03).
        foot_action_rad: largest sole tilt of ``torso+feet``, rad, > 0 (default 0.05).
        step_action_m: largest foothold offset of ``torso+step``, m, > 0 (default 0.05).
        joint_residual: add the 24 limb joint-target residual dimensions (default False).
        joint_residual_rad: largest joint-target residual, rad (default 0.05).
        healthy_reward: reward per step while standing (default 1.0).
        zmp_cost_weight: weight of the ZMP distance, 1/m (default 10).
        cog_cost_weight: weight of the COG distance, 1/m (default 10).
        ctrl_cost_weight: weight of ‖a‖² (default 0.1).
        zmp_error_cap_m: ZMP distance at which the ZMP cost saturates, m (default 0.1).
        settle_s: time the first posture is held before the motion starts, s (default 0.5).
        kp, kd: joint PD gains passed to :class:`~h5gym.sim.H5World` (default None: its defaults).
        engine: the physics engine, ``"pybullet"`` (default, :class:`~h5gym.sim.H5World`) or
            ``"mujoco"`` (:class:`~h5gym.sim.mujoco_world.MujocoWorld`, the optional extra
            ``h5gym[mujoco]``): the same robot, servo, perturbations, observation and info.
        world_options: further keyword arguments of the engine's world (e.g. ``floor_friction``,
            ``solver_iterations``; PyBullet's ``contact_stiffness``, MuJoCo's ``solref``), default None.
        render_mode: ``"rgb_array"`` (PyBullet's CPU TinyRenderer: :meth:`render` returns the
            frame of now), ``"rgb_array_list"`` (the frames taken every
            ``metadata["render_fps"]``-th of a second since the last :meth:`render`, for
            ``gymnasium.wrappers.RecordVideo`` at real speed) or ``"human"`` (a PyBullet GUI
            window; needs a display, else :class:`~h5gym.sim.DisplayUnavailableError`), default None.
        render_width, render_height: image size of ``rgb_array``, pixels (default 640 × 480).
        render_fps: video frame rate, Hz (default 25): a frame every ``round(control_hz /
            render_fps)`` control steps (at least one); ``metadata["render_fps"]`` is the resulting
            real rate.
        render_overlay: draw the desired ZMP (black), the measured ZMP (red), the support polygon
            (green) on the floor and the motion time on each frame (default True).
        camera: ``"follow"`` (looks at the torso, default) or ``"fixed"`` (looks at the middle of
            the motion's torso path from far enough to see all of it: the forward progress shows).
        camera_distance_m, camera_yaw_deg, camera_pitch_deg: the camera (default 2.5 m, 50°, −25°);
            a fixed camera adds the extent of the torso path to the distance.

    ``metadata["render_modes"]`` lists ``"human"`` only where a display exists, so that tools which
    try every listed mode (``gymnasium.utils.env_checker.check_env``) stay safe on a headless machine.

    Raises:
        EnvConfigError: an unknown or out-of-range keyword argument (names it and what it expects).
        H5GymError: a bad push or motion (see :func:`load_plan`).
        DisplayUnavailableError: ``render_mode="human"`` without a display.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's convention)
        "render_modes": ["rgb_array", "rgb_array_list", *(["human"] if _HAS_DISPLAY else [])],
        "render_fps": 25,
    }

    def __init__(
        self, motion: str | Path = "walk", *, config: EnvConfig | None = None, **kwargs: Any
    ) -> None:
        if config is not None and kwargs:
            raise EnvConfigError("H5MotionEnv: give either config= or keyword arguments, not both")
        cfg = config if config is not None else EnvConfig.from_kwargs(kwargs, where="H5MotionEnv")
        if cfg.render_mode == "human" and not _HAS_DISPLAY:
            raise DisplayUnavailableError(
                "render_mode='human' opens a PyBullet window and needs a display (DISPLAY is unset); "
                "use render_mode='rgb_array'"
            )
        self.config = cfg
        self.render_mode = cfg.render_mode
        self.plan: MotionPlan = load_plan(
            motion, equilibrate=cfg.equilibrate, gain=cfg.gain, tol_mm=cfg.tol_mm
        )
        plan, robot = self.plan, self.plan.robot
        if "physics_hz" not in cfg.model_fields_set and robot.servo_hz != cfg.physics_hz:  # the robot's
            cfg = EnvConfig.model_validate(
                {**cfg.model_dump(exclude_unset=True), "physics_hz": robot.servo_hz}
            )
            self.config = cfg
        self.control_hz = float(cfg.control_hz)
        self.physics_hz = float(cfg.physics_hz)
        self.substeps = cfg.substeps
        self.pushes: tuple[Push, ...] = parse_pushes(cfg.push)
        self.sensor_noise = SensorNoise.parse(cfg.sensor_noise)
        self.reward_weights = RewardWeights.of(cfg)
        self.action_scale_m = float(cfg.action_scale_m)
        self.joint_residual = bool(cfg.joint_residual)
        self.joint_residual_rad = float(cfg.joint_residual_rad)
        self._world_kwargs: dict[str, Any] = {"kp": cfg.kp, "kd": cfg.kd, **dict(cfg.world_options or {})}
        self._world_type = world_class(cfg.engine)  # a missing extra fails here, in one line
        self._render = camera_settings(
            cfg.camera,
            cfg.render_width,
            cfg.render_height,
            cfg.camera_distance_m,
            cfg.camera_yaw_deg,
            cfg.camera_pitch_deg,
            plan.torso,
        )
        self._frame_every = cfg.frame_every
        self._frames: list[np.ndarray] = []
        self.metadata = {**type(self).metadata, "render_fps": self.control_hz / self._frame_every}
        #: Torso offset added to the action's each step, world x, y, m; set by a controller.
        self.compensation_m = np.zeros(2)
        #: End-effector adjustments by contact name (height, tilts); set by a controller.
        self.foot_adjustment: dict[str, FootAdjustment] = {}
        #: Torso rotation about its origin, (pitch about world y, roll about world x), rad; set by
        #: a controller (:attr:`~h5gym.controllers.base.Command.torso_tilt_rad`).
        self.torso_tilt_rad = np.zeros(2)
        #: The point that tilt turns about, ``"torso"`` or ``"hips"``; set by a controller.
        self.torso_tilt_pivot = "torso"
        #: Extra marks of the video overlay, set by a controller's wrapper: ``capture_point``
        #: (world x, y, m) and ``footholds`` (each a sole's corners (4, 3), m, and its colour).
        self.overlay_marks: dict[str, Any] = {}

        self._servo = ServoPlan(plan, self.physics_hz, feedforward=cfg.feedforward)
        self._ik = TorsoOffsetIK(plan)
        self._upper_body = UpperBody.of_plan(plan)
        self._upper_body_hips = UpperBody.of_plan(plan, pivot="hips")
        self._t_phys = self._servo.t
        self._t_list: list[float] = self._t_phys.tolist()
        #: The plan's torso orientation at the sample nearest each physics step (the fall test's).
        nearest = np.minimum(np.round(self._t_phys / plan.traj.dt), len(plan.t) - 1).astype(int)
        self._planned_quaternion: list[list[float]] = plan.traj.q[nearest, 3:7].tolist()
        #: Share of a control step's target change applied at each of its physics steps.
        self._ramp = (np.arange(self.substeps) / self.substeps)[:, None]
        #: Number of control steps of the motion: the episode is truncated after this many.
        self.max_episode_steps = math.ceil((len(self._t_phys) - 1) / self.substeps)
        self._fall = FallCriterion.for_robot(robot)
        self._n_joints = len(robot.joint_names)
        self._model = robot.model
        self._data = self._model.createData()
        self.joint_residual_names: tuple[str, ...] = tuple(
            name for name in robot.joint_names if any(name in limb.joints for limb in robot.limbs.values())
        )
        self._residual_columns = np.array([robot.joint_names.index(n) for n in self.joint_residual_names])
        self._spots: tuple[TouchdownSpot, ...] | None = None
        self._limb_of_contact = {name: c.limb for name, c in robot.contacts.items()}
        #: Every contact of the robot, in the sensing's and the plan's contact arrays' order.
        self.contact_names: tuple[str, ...] = tuple(robot.contacts)
        #: The limb of each contact (``left_leg``, ``right_arm``...), in :attr:`contact_names` order.
        self.contact_limbs: tuple[str, ...] = tuple(robot.contacts[n].limb for n in self.contact_names)
        self.contact_size_m = np.array([robot.contacts[n].size for n in self.contact_names], dtype=float)
        self.contact_size_m.flags.writeable = False
        self._link_names = tuple(f.name for f in self._model.frames if f.type == pin.FrameType.BODY)
        if cfg.floor_height_error_m > 0 and cfg.floor_error_landing is not None:
            self._draw(
                np.random.default_rng(0), {}
            )  # a landing the motion does not have fails here, not at reset

        #: The action's parts (the action table); the sole contacts its foot tilts act on.
        self.actions = cfg.actions
        self._sole_contacts = tuple(n for n in self.contact_names if self._limb_of_contact[n] in FOOT_LIMBS)
        if self.actions == "torso+feet" and len(self._sole_contacts) != len(FOOT_LIMBS):
            raise EnvConfigError(
                f"actions='torso+feet': the robot has {len(self._sole_contacts)} sole contacts on "
                f"{', '.join(FOOT_LIMBS)}, the action needs one on each",
                field="actions",
            )
        self._joint_start = 2 + ACTION_EXTRA[self.actions]
        #: The foothold offset the last ``torso+step`` action asks of the next step, world x, y, m.
        self.step_request_m = np.zeros(2)
        self._noise = self.sensor_noise
        self._noiseless = not any(self._noise.as_dict().values())
        self._n_actions = self._joint_start + (len(self._residual_columns) if self.joint_residual else 0)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self._n_actions,), dtype=np.float32)
        n_obs = 2 * len(robot.joint_names) + 4 + 3 + 2 + 2 + len(robot.contacts) + 1
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)
        #: Where each quantity of the observation goes (the observation table's slices).
        n, k = len(robot.joint_names), len(robot.contacts)
        self._obs_ends = tuple(int(e) for e in np.cumsum([n, n, 4, 3, 2, 2, k, 1]))

        self._world: World | None = None
        self._world_key: tuple[Any, ...] | None = None
        #: MuJoCo: step through the compiled kernels of :mod:`h5gym.envs.mujoco_step` where the step
        #: allows (the same episodes, bit for bit); False: the Python path at every step.
        self.use_compiled_step = True
        self._compiled: Any = None
        self._settled_state: Any = None
        self._weight = robot.mass * GRAVITY
        #: The last physics step's index, the plan's sample count and sample period (s).
        self._last_step = len(self._t_phys) - 1
        self._n_samples = len(plan.t)
        self._plan_dt = plan.traj.dt
        # The plan's per-sample quantities side by side, interpolated at once each step.
        columns = [
            np.asarray(c, dtype=float).reshape(len(plan.t), -1)
            for c in (plan.traj.zmp_ref, plan.cog, plan.cog_velocity, plan.torso, plan.k_cog, plan.cog_height)
        ]
        self._plan_rows = np.hstack(columns)
        self._plan_row_list: list[list[float]] = self._plan_rows.tolist()
        #: Samples whose desired ZMP is on a slanted (or plural-plane) support plane, where the
        #: measured ZMP is taken on that plane, for motions whose trajectory asks for it
        #: (meta ``zmp_plane: support``, :data:`ZMP_ON_SUPPORT_PLANE`); elsewhere on the floor.
        on_plane = plan.traj.meta.get("zmp_plane") == ZMP_ON_SUPPORT_PLANE
        self._slanted = np.asarray(plan.traj.support_normal[:, 2] < 1.0 - 1e-12) & on_plane
        self._slanted_list: list[bool] = self._slanted.tolist()
        self._support_normal = np.asarray(plan.traj.support_normal, dtype=float)
        ends = np.cumsum([c.shape[1] for c in columns])
        self._plan_row_slices = tuple(
            (int(e) - c.shape[1], int(e)) for e, c in zip(ends, columns, strict=True)
        )
        self.episode: Episode | None = None
        self._last_frame_time = 0.0

    # ----------------------------------------------------------------------------------------------
    # the configuration's values, by their kwarg names

    @property
    def push_impulse_Ns(self) -> float:
        """Impulse of the random push of each episode, N·s (0: none)."""
        return self.config.push_impulse_Ns

    @property
    def floor_height_error_m(self) -> float:
        """Height of the early-touchdown box of each episode, m (0: none); ``reset`` options override it.

        A property without a setter, so that assigning it (which once silently did nothing) fails.
        """
        return self.config.floor_height_error_m

    @property
    def link_mass_error(self) -> float:
        """Link-mass error e: each link's mass × U(1 ± e) per episode."""
        return self.config.link_mass_error

    def __getattr__(self, name: str) -> Any:
        """Any other configuration value by its kwarg name (``env.ctrl_cost_weight``)."""
        if name != "config" and name in EnvConfig.model_fields and "config" in self.__dict__:
            return getattr(self.config, name)
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    # ----------------------------------------------------------------------------------------------
    # episode set-up

    @property
    def touchdown_spots(self) -> tuple[TouchdownSpot, ...]:
        """The motion's clean touchdowns, in time order, where an early-touchdown box can go."""
        if self._spots is None:
            plan = self.plan
            q = np.concatenate([plan.traj.q[:, :7], plan.joints], axis=1)
            self._spots = touchdown_spots(plan.robot, q, plan.traj.contact_names, plan.traj.contacts)
        return self._spots

    @property
    def touchdown_boxes(self) -> tuple[Box, ...]:
        """The boxes of ``floor_height_error_m`` under each clean touchdown (empty when it is 0)."""
        h = self.config.floor_height_error_m
        return tuple(s.box(h) for s in self.touchdown_spots) if h > 0 else ()

    def planned_support(self, time_s: float) -> tuple[np.ndarray, int]:
        """The corners (world x, y, m, (4 k, 2)) of the contacts the plan loads at the sample
        nearest ``time_s`` (motion time, s), and that sample's index."""
        i = min(max(round(time_s / self.plan.traj.dt), 0), len(self.plan.t) - 1)
        corners = [
            self.plan.robot.contacts[name].corners(
                self.plan.contact_position[i, k], self.plan.contact_rotation[i, k]
            )[:, :2]
            for k, name in enumerate(self.contact_names)
            if self.plan.contact_active[i, k]
        ]
        return (np.concatenate(corners) if corners else np.zeros((0, 2))), i

    def _draw(self, rng: np.random.Generator, options: Mapping[str, Any]) -> Episode:
        return draw_episode(
            self.config,
            options,
            rng,
            duration_s=self.plan.duration_s,
            link_names=self._link_names,
            spots=lambda: self.touchdown_spots,
        )

    def _build_world(self, episode: Episode) -> World:
        if self._world is not None:
            self._world.close()
        mass = episode.mass
        kwargs = dict(self._world_kwargs)
        if episode.friction is not None:
            kwargs["floor_friction"] = episode.friction
        world = self._world_type(
            self.plan.robot,
            physics_hz=self.physics_hz,
            scene=[*self.plan.scene, *([episode.box] if episode.box is not None else [])],
            mass_scale=dict(mass) if isinstance(mass, tuple) else mass,
            gui=self.render_mode == "human",
            **kwargs,
        )
        #: Servo targets of the plan at every physics step: the planned angles plus the offset
        #: whose spring torque is the feed-forward torque.
        self._q_servo, ff_offset = self._servo.servo_targets(world.kp.copy())
        targets = self._servo.targets
        world.reset(np.concatenate([self.plan.traj.q[0, :7], targets.q[0]]))
        hold = targets.q[0] + ff_offset[0]
        for _ in range(round(self.config.settle_s * self.physics_hz)):
            world.step(hold)
        self._settled_state = world.save_state()
        self._compiled = None
        if self.config.engine == "mujoco" and importlib.util.find_spec("numba") is not None:
            from h5gym.envs.mujoco_step import compiled_step_for

            self._compiled = compiled_step_for(self, world)  # type: ignore[arg-type]
        return world

    @property
    def world(self) -> World | None:
        """The simulated world of the current episode (None before the first reset)."""
        return self._world

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start the motion again; ``seed`` seeds this episode's perturbations and noise.

        ``options`` override the configuration for this episode: ``push`` (same format as the
        kwarg; replaces the fixed pushes), ``floor_height_error_m`` (the early-touchdown box's
        height, m, any value ≥ 0), ``floor_error_landing``, ``link_mass_error``,
        ``floor_friction`` (rebuilds the world) and ``sensor_noise``. The settled
        first posture is restored from a saved PyBullet state when the world is unchanged
        (bit-identical episodes), else the world is rebuilt with the episode's box and masses.
        """
        super().reset(seed=seed)
        episode = self._draw(self.np_random, options or {})
        if self._world is None or episode.world_key != self._world_key or self._settled_state is None:
            self._world = self._build_world(episode)
            self._world_key = episode.world_key
        else:
            self._world.restore_state(self._settled_state)
        world = self._world
        world.time_s = 0.0
        world.apply_push(np.zeros(3), 0.0)
        self.episode = episode
        self._noise = episode.noise
        self._noiseless = not any(self._noise.as_dict().values())
        self.step_request_m = np.zeros(2)
        self._pending = list(episode.pushes)
        self._k = 0
        self._correction = np.zeros(self._n_joints)
        self._offset = np.zeros(2)
        self._tilt = np.zeros(2)
        self.compensation_m = np.zeros(2)
        self.foot_adjustment = {}
        self.torso_tilt_rad = np.zeros(2)
        self.torso_tilt_pivot = "torso"
        self.overlay_marks = {}
        self._ik_failed = False
        q, v = world.state()
        obs, info = self._observe([0.0] * self._n_actions, q, v, q.tolist(), fallen=False)
        if self.render_mode == "rgb_array_list":
            self._frames = [self._frame()]
        # What does not change during an episode, for the controllers (in the reset's info only).
        info.update(
            contact_names=self.contact_names,
            contact_limbs=self.contact_limbs,
            contact_size_m=self.contact_size_m.copy(),
            mass_kg=self._upper_body.mass_kg,
            upper_body_inertia_kgm2=np.array(self._upper_body.inertia_kgm2),
            upper_body_cog_lever_m=self._upper_body.cog_lever_m,
            upper_body_hips_inertia_kgm2=np.array(self._upper_body_hips.inertia_kgm2),
            upper_body_hips_cog_lever_m=self._upper_body_hips.cog_lever_m,
        )
        return obs, info

    # ----------------------------------------------------------------------------------------------
    # stepping

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control step: ``physics_hz / control_hz`` physics steps with the torso offset.

        Raises:
            H5GymError: before ``reset()``, or an action with NaN or infinite entries.
        """
        if self._world is None:
            raise H5GymError("call reset() before step()")
        compiled = self._compiled
        if compiled is not None and self.use_compiled_step and self._noiseless:
            out = compiled.step(action)  # None: this step needs the Python path
            if out is not None:
                return out
        world = self._world
        # The action's checks, clip and torso offset in floats: a few numbers, where numpy's
        # per-call cost is the whole cost (the same IEEE operations, the same values).
        a_list = np.asarray(action, dtype=np.float64).reshape(self.action_space.shape).tolist()
        if not all(map(math.isfinite, a_list)):
            raise H5GymError(f"step: the action has non-finite entries: {a_list}")
        clipped = [-1.0 if x < -1.0 else 1.0 if x > 1.0 else x for x in a_list]
        a = np.array(clipped)
        c0, c1 = np.asarray(self.compensation_m, dtype=np.float64).reshape(2).tolist()
        scale = self.action_scale_m
        offset_list = [clipped[0] * scale + c0, clipped[1] * scale + c1]
        offset = np.array(offset_list)
        last = self._last_step
        start = self._k * self.substeps
        end = min(start + self.substeps, last)
        try:
            adjustment = self._feet_with_action(a)
            feet = {self._limb_of_contact[c]: adj for c, adj in adjustment.items()} if adjustment else None
            tilt = np.asarray(self.torso_tilt_rad, dtype=np.float64).reshape(2)
            target = self._ik.correction(
                self._t_list[end],
                offset_list,
                feet,
                torso_tilt_rad=tilt.tolist(),
                tilt_pivot=self.torso_tilt_pivot,
            )
            self._ik_failed = False
        except InfeasibleMotionError:
            target = self._correction.copy()  # keep the last reachable correction
            offset, tilt = self._offset, self._tilt
            self._ik_failed = True
        if self.joint_residual:
            target[self._residual_columns] += a[self._joint_start :] * self.joint_residual_rad
        t_start = self._t_list[start]
        while self._pending and self._pending[0].time_s < t_start + self.substeps / self.physics_hz - 1e-12:
            push = self._pending.pop(0)
            world.apply_push(push.force_N, push.duration_s)
        n = end - start
        change = target - self._correction
        v_servo = self._servo.targets.v[start:end] + change * self.control_hz
        ramp = self._ramp if n == self.substeps else (np.arange(n) / n)[:, None]
        q_servo = self._q_servo[start:end] + (self._correction + ramp * change)
        world.run(q_servo, v_servo)
        self._correction = target
        self._offset = offset
        self._tilt = tilt
        self._k += 1
        q, v = world.state()
        q_list = q.tolist()
        fallen = self._fall.fallen(q_list, world.floor_height, self._planned_quaternion[end])
        obs, info = self._observe(clipped, q, v, q_list, fallen=fallen)
        reward = info["reward_alive"] + info["reward_zmp"] + info["reward_cog"] + info["reward_action"]
        truncated = end >= last and not fallen
        if self.render_mode == "human":
            self.render()
        elif self.render_mode == "rgb_array_list" and self._k % self._frame_every == 0:
            self._frames.append(self._frame())
        return obs, float(reward), fallen, truncated, info

    def _feet_with_action(self, a: np.ndarray) -> dict[str, FootAdjustment]:
        """The controller's end-effector adjustments plus the action's sole tilts (``torso+feet``);
        records the foothold offset a ``torso+step`` action asks for (:attr:`step_request_m`)."""
        if self.actions == "torso+step":
            self.step_request_m = a[2:4] * self.config.step_action_m
        if self.actions != "torso+feet":
            return self.foot_adjustment
        feet = dict(self.foot_adjustment)
        tilt = a[2:6] * self.config.foot_action_rad
        for i, contact in enumerate(self._sole_contacts):
            adj = feet.get(contact, FootAdjustment())
            feet[contact] = replace(
                adj,
                pitch_rad=adj.pitch_rad + float(tilt[2 * i]),
                roll_rad=adj.roll_rad + float(tilt[2 * i + 1]),
            )
        return feet

    # ----------------------------------------------------------------------------------------------
    # sensing

    def _observe(
        self, action: Sequence[float], q: np.ndarray, v: np.ndarray, q_list: list[float], *, fallen: bool
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Observation and info after a step (or reset): ``q``, ``v`` are the world's state
        (``q_list``: ``q`` as a list), ``action`` the clipped action."""
        assert self._world is not None
        world = self._world
        sensing = world.sensing()
        s = min(self._k * self.substeps, self._last_step)
        f = self._t_list[s] / self._plan_dt
        i = min(int(f), self._n_samples - 2)
        frac = f - i
        # The interpolation in floats (numpy's elementwise products and sum, rounded alike).
        keep = 1.0 - frac
        row_list = [keep * x + frac * y for x, y in zip(*self._plan_row_list[i : i + 2], strict=True)]
        row = np.array(row_list)
        nearest = i + 1 if frac > 0.5 else i
        zmp_desired, cog_desired, cog_velocity_desired, torso_desired, k_cog = (
            row[a:b] for a, b in self._plan_row_slices[:5]
        )
        (z0, _), (c0, _) = self._plan_row_slices[:2]
        zmp_desired_xy, cog_desired_xy = row_list[z0 : z0 + 2], row_list[c0 : c0 + 2]
        # The ZMP on the desired ZMP's plane (the enhanced ZMP of section 3.4) where that plane is
        # slanted; the floor ZMP, the same thing on the floor, elsewhere.
        floor_true = sensing.zmp
        slanted = self._slanted_list[nearest]
        zmp_true = sensing.zmp_on(zmp_desired, self._support_normal[nearest]) if slanted else floor_true
        # zeros, not NaN, for unloaded patches (gymnasium compares infos)
        cop = np.array([[0.0 if x != x else x for x in c] for c in sensing.cop.tolist()])
        if self._noiseless:  # what measure returns without noise, without its copies
            zmp, force, q_meas, v_meas = zmp_true, sensing.normal_force, q, v
        else:
            zmp, force, q_meas, v_meas = self._noise.measure(
                self.np_random, zmp_true, sensing.normal_force, q, v
            )
        cog = pin.centerOfMass(self._model, self._data, q_meas, v_meas, False)  # whole body only
        cog_vel = self._data.vcom[0].copy()
        # The ZMP is NaN on all axes when airborne, with or without noise.
        airborne = math.isnan(zmp_true[0])
        margin = -math.inf
        if sensing.support_corners and not math.isnan(floor_true[0]):
            margin = floor_margin(floor_true, sensing.support_corners)
        zmp_list = zmp.tolist()
        rewards = self.reward_weights.terms(
            zmp_list, zmp_desired_xy, cog.tolist(), cog_desired_xy, action, fallen=fallen
        )
        # The observation table's rows from floats, rounded to float32 once (as a float64 array
        # assigned into float32 slices would round them): one list, one array.
        v_list = v.tolist()
        t0, t1 = q_list[0], q_list[1]
        imu = q_list[3:7] if q_meas is q else q_meas[3:7].tolist()
        gyro = v_list[3:6] if v_meas is v else v_meas[3:6].tolist()
        weight = self._weight
        obs = np.array(
            [
                *q_list[7:],
                *v_list[6:],
                *imu,
                *gyro,
                *((0.0, 0.0) if airborne else (zmp_list[0] - t0, zmp_list[1] - t1)),
                zmp_desired_xy[0] - t0,
                zmp_desired_xy[1] - t1,
                *[x / weight for x in force.tolist()],
                self._t_list[s] / self._t_list[-1],
            ],
            dtype=np.float32,
        )
        info = {
            "time_s": self._t_list[s],
            "zmp_measured": zmp,
            "zmp_floor": floor_true + (zmp - zmp_true) if slanted else zmp,
            "zmp_desired": zmp_desired,
            "cog": cog,
            "cog_velocity": cog_vel,
            "cog_desired": cog_desired,
            "cog_velocity_desired": cog_velocity_desired,
            "cog_height_m": row_list[self._plan_row_slices[5][0]],
            "k_cog": k_cog,
            "zmp_margin_m": margin,
            "torso_position": np.array(q_list[:3]),
            "torso_position_desired": torso_desired,
            "torso_offset_m": self._offset.copy(),
            "torso_tilt_rad": self._tilt.copy(),
            "compensation_m": np.asarray(self.compensation_m, dtype=float).copy(),
            "normal_force": force,
            "contact_cop": cop,
            "contact_active_desired": self.plan.contact_active[nearest].copy(),
            "contact_position_desired": self.plan.contact_position[nearest].copy(),
            "contact_rotation_desired": self.plan.contact_rotation[nearest].copy(),
            "fallen": bool(fallen),
            "ik_failed": self._ik_failed,
            **rewards,
        }
        if self.actions == "torso+step":
            info["step_request_m"] = self.step_request_m.copy()
        return obs, info

    # ----------------------------------------------------------------------------------------------
    # rendering and lifetime

    def render(self) -> np.ndarray | list[Any] | None:
        """``rgb_array``: the frame of now, (height, width, 3) uint8; ``rgb_array_list``: the frames
        taken since the last call (one per ``metadata["render_fps"]`` period of motion time);
        ``human``: the GUI camera follows the torso (or stays fixed)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._world is None:
            raise H5GymError("call reset() before render()")
        if self.render_mode == "rgb_array":
            return self._frame()
        if self.render_mode == "rgb_array_list":
            frames, self._frames = self._frames, []
            return frames
        world = self._world
        assert isinstance(world, H5World)  # a window is PyBullet's (MuJoCo's world refuses gui=True)
        target = self._render["target_m"]
        world.client.resetDebugVisualizerCamera(
            self._render["distance_m"],
            self._render["yaw_deg"],
            self._render["pitch_deg"],
            list(world.configuration()[:3] if target is None else target),
        )
        delay = 1.0 / self.control_hz - (time.perf_counter() - self._last_frame_time)
        if delay > 0:
            time.sleep(delay)
        self._last_frame_time = time.perf_counter()
        return None

    def _frame(self) -> np.ndarray:
        """The camera's image of the world now, with the overlay
        (:func:`~h5gym.sim.camera.frame_overlay`) if ``render_overlay``."""
        assert self._world is not None
        world = self._world
        overlay = None
        if self.config.render_overlay:
            t_s = self._t_list[min(self._k * self.substeps, len(self._t_list) - 1)]
            plan, sensing = self.plan, world.sensing()
            desired = [np.interp(t_s, plan.t, plan.traj.zmp_ref[:, axis]) for axis in range(3)]
            overlay = frame_overlay(
                t_s,
                np.array(desired),
                sensing.zmp,
                sensing.support_corners,
                world.floor_height,
                plan.name,
                capture_point=self.overlay_marks.get("capture_point"),
                footholds=self.overlay_marks.get("footholds", ()),
            )
        return world.render(**self._render, overlay=overlay)

    def close(self) -> None:
        """Disconnect the physics client (safe to call twice)."""
        if self._world is not None:
            self._world.close()
            self._world = None
            self._settled_state = None
