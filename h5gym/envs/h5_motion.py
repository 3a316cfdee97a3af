"""The H5 playing a dynamically equilibrated motion in PyBullet, as a Gymnasium environment."""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import pinocchio as pin
from gymnasium import spaces

from h5gym.dynamics.kinematics import limb_ik_sample, quaternion_product
from h5gym.dynamics.support import floor_margin
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.plan import MotionPlan, load_plan
from h5gym.errors import H5GymError, InfeasibleMotionError
from h5gym.scene import Box
from h5gym.sim.exceptions import DisplayUnavailableError
from h5gym.sim.playback import FallCriterion, JointTargets
from h5gym.sim.world import H5World

#: Render modes that work on this machine: "human" needs a display (a PyBullet GUI window).
_HAS_DISPLAY = not sys.platform.startswith("linux") or bool(os.environ.get("DISPLAY"))
#: Margin added on each side of the sole for the early-touchdown box, m.
TOUCHDOWN_BOX_MARGIN_M = 0.01
#: Share of the motion at whose start and end a random push never happens.
PUSH_WINDOW_MARGIN = 0.1


@dataclass(frozen=True)
class Push:
    """A push on the torso: a constant force (world frame, N, (3,)) from ``time_s`` for ``duration_s``.

    ``time_s`` is motion time (0 at the first sample); the push starts at the first control step
    that begins at or after it and lasts ``duration_s`` rounded to whole physics steps.
    """

    time_s: float
    force_N: np.ndarray
    duration_s: float

    @classmethod
    def parse(cls, value: Mapping[str, Any] | Push) -> Push:
        """A push from a mapping ``{time_s, force_N, duration_s}``."""
        if isinstance(value, Push):
            return value
        try:
            force = np.asarray(value["force_N"], dtype=float).reshape(3)
            push = cls(float(value["time_s"]), force, float(value["duration_s"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise H5GymError(f"push: expected {{time_s, force_N (3,), duration_s}}, got {value!r}") from exc
        if push.duration_s <= 0 or push.time_s < 0:
            raise H5GymError(f"push: time_s must be >= 0 and duration_s > 0, got {value!r}")
        return push


def _pushes(value: Mapping[str, Any] | Sequence[Mapping[str, Any]] | None) -> tuple[Push, ...]:
    if value is None:
        return ()
    if isinstance(value, Mapping | Push):
        return (Push.parse(value),)
    return tuple(Push.parse(v) for v in value)


def _noise(value: float | Mapping[str, float]) -> dict[str, float]:
    keys = ("zmp_m", "imu_rad", "gyro_rad_s", "force_N")
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(keys))
        if unknown:
            raise H5GymError(f"sensor_noise: unknown key {', '.join(unknown)} (keys: {', '.join(keys)})")
        out = {k: float(value.get(k, 0.0)) for k in keys}
    else:
        out = {"zmp_m": float(value), "imu_rad": float(value), "gyro_rad_s": float(value), "force_N": 0.0}
    if any(v < 0 for v in out.values()):
        raise H5GymError("sensor_noise: standard deviations must be non-negative")
    return out


def _small_rotation(quat: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) ``quat`` rotated by the world-frame rotation vector ``rotvec``, rad."""
    angle = float(np.linalg.norm(rotvec))
    if angle == 0.0:
        return quat
    axis = rotvec / angle
    dq = np.append(axis * math.sin(0.5 * angle), math.cos(0.5 * angle))
    return np.array(quaternion_product(dq, quat))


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
    The registered environments (``H5Walk-v0`` ...) wrap this one in the paper's online
    torso-position compliance, :class:`h5gym.wrappers.TorsoCompliance`.

    Feed-forward: the joint torques of the plan (inverse dynamics of the rigid model with the
    contact wrench split between the supporting patches, :func:`~h5gym.envs.plan.feedforward_torques`)
    are added to the PD law, τ = k_p (q* − q) + k_d (q̇* − q̇) + τ_ff (applied as the target offset
    τ_ff / k_p, which is the same torque). Without it the servo must sag by τ / k_p to carry the
    body, which tilts the torso in single support: on the built-in walk, bare playback misses the
    desired ZMP by 39 mm RMS without feed-forward and by 3 mm with it (at H5World's default gains;
    at a tenth of those gains it falls without feed-forward and misses by 38 mm with it).

    **Action** (float32 ``Box(-1, 1)``), shape (2,) or (2 + 24,) with ``joint_residual``:

    ====== ========================================================== =========================
    index  meaning                                                    unit after scaling
    ====== ========================================================== =========================
    0, 1   torso offset from the plan along world x, y                × ``action_scale_m``, m
    2..    joint-target residuals of the 24 limb joints (legs, arms), × ``joint_residual_rad``,
           in ``joint_residual_names`` order (robot joint order)      rad
    ====== ========================================================== =========================

    Besides the action, :attr:`compensation_m` (m, (2,)) is added to the torso offset unclipped
    and unscaled; :class:`~h5gym.wrappers.TorsoCompliance` sets it at each step (0 otherwise).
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
    ``truncated`` at the end of the motion (after :attr:`max_episode_steps` steps; the
    registrations set the same ``max_episode_steps``).

    **Info**: ``time_s`` (motion time, s), ``zmp_measured`` and ``zmp_desired`` (world, m, (3,);
    measured with the sensor noise, NaN when airborne), ``cog`` and ``cog_velocity`` (the COG the
    robot's sensors give: Pinocchio model on the measured base pose and joint angles, m, m/s, (3,)),
    ``cog_desired``, ``cog_velocity_desired`` (plan), ``cog_height_m`` (planned COG height above the
    desired ZMP, m), ``k_cog`` (Δtorso/Δcog of the plan, (2,)), ``zmp_margin_m`` (signed distance,
    m, of the true measured ZMP inside the floor support polygon of the loaded contact patches,
    corners from the robot's actual link poses; −inf when airborne), ``torso_position`` (true, m,
    (3,)), ``torso_position_desired``, ``torso_offset_m`` (applied, m, (2,)), ``compensation_m``,
    ``normal_force`` (N, (k,)), ``fallen``, ``ik_failed`` (the offset put an end effector out of
    reach, the previous correction was kept) and the four reward terms.

    Args:
        motion: a built-in motion name (``walk``, ``step_down``, ``squat``, ``stand_up_arms``), a
            motion file (YAML) or a trajectory file (``.npz``, played as it is). Default ``"walk"``.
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
            (:attr:`touchdown_boxes`); a motion without one is not perturbed.
        floor_error_landing: which of :attr:`touchdown_boxes` (in time order, 0: the first) is laid,
            or None (default) for one drawn from the seed at each reset.
        link_mass_error: model error: every URDF link's mass and inertia are scaled by a factor
            drawn uniformly from [1 − e, 1 + e] at each reset (default 0: none; 0.1: ±10 %).
        mass_scale: a fixed factor on every link's mass (default 1.0), applied with the above.
        sensor_noise: Gaussian sensor noise standard deviations: a float σ for ZMP σ m,
            orientation σ rad and angular velocity σ rad/s, or a mapping with keys ``zmp_m``,
            ``imu_rad``, ``gyro_rad_s``, ``force_N`` (default 0: noiseless).
        action_scale_m: largest torso offset the action commands, m (default 0.03).
        joint_residual: add the 24 limb joint-target residual dimensions (default False).
        joint_residual_rad: largest joint-target residual, rad (default 0.05).
        healthy_reward: reward per step while standing (default 1.0).
        zmp_cost_weight: weight of the ZMP distance, 1/m (default 10).
        cog_cost_weight: weight of the COG distance, 1/m (default 10).
        ctrl_cost_weight: weight of ‖a‖² (default 0.1).
        zmp_error_cap_m: ZMP distance at which the ZMP cost saturates, m (default 0.1).
        settle_s: time the first posture is held before the motion starts, s (default 0.5).
        kp, kd: joint PD gains passed to :class:`~h5gym.sim.H5World` (default None: its defaults).
        world_options: further keyword arguments of :class:`~h5gym.sim.H5World` (e.g.
            ``floor_friction``, ``solver_iterations``, ``contact_stiffness``), default None.
        render_mode: ``"rgb_array"`` (PyBullet's CPU TinyRenderer, a camera following the torso)
            or ``"human"`` (a PyBullet GUI window; needs a display, else
            :class:`~h5gym.sim.DisplayUnavailableError`), default None.
        render_width, render_height: image size of ``rgb_array``, pixels (default 320 × 240).
        camera_distance_m, camera_yaw_deg, camera_pitch_deg: the camera (default 2.2 m, 50°, −15°).

    ``metadata["render_modes"]`` lists ``"human"`` only where a display exists, so that tools which
    try every listed mode (``gymnasium.utils.env_checker.check_env``) stay safe on a headless machine.

    Raises:
        H5GymError: a bad kwarg (control rate, push, noise) or motion (see :func:`load_plan`).
        DisplayUnavailableError: ``render_mode="human"`` without a display.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's convention)
        "render_modes": ["rgb_array", "human"] if _HAS_DISPLAY else ["rgb_array"],
        "render_fps": 200,
    }

    def __init__(
        self,
        motion: str | Path = "walk",
        *,
        control_hz: float = 200.0,
        physics_hz: float = 1000.0,
        equilibrate: bool = True,
        gain: float | None = None,
        tol_mm: float | None = None,
        feedforward: bool = True,
        push: Mapping[str, Any] | Sequence[Mapping[str, Any]] | None = None,
        push_impulse_Ns: float = 0.0,
        push_duration_s: float = 0.1,
        push_direction: Literal["any", "lateral", "sagittal"] = "any",
        floor_height_error_m: float = 0.0,
        floor_error_landing: int | None = None,
        link_mass_error: float = 0.0,
        mass_scale: float = 1.0,
        sensor_noise: float | Mapping[str, float] = 0.0,
        action_scale_m: float = 0.03,
        joint_residual: bool = False,
        joint_residual_rad: float = 0.05,
        healthy_reward: float = 1.0,
        zmp_cost_weight: float = 10.0,
        cog_cost_weight: float = 10.0,
        ctrl_cost_weight: float = 0.1,
        zmp_error_cap_m: float = 0.1,
        settle_s: float = 0.5,
        kp: float | Mapping[str, float] | None = None,
        kd: float | Mapping[str, float] | None = None,
        world_options: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
        camera_distance_m: float = 2.2,
        camera_yaw_deg: float = 50.0,
        camera_pitch_deg: float = -15.0,
    ) -> None:
        if render_mode not in (None, "rgb_array", "human"):
            raise H5GymError(f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        if render_mode == "human" and not _HAS_DISPLAY:
            raise DisplayUnavailableError(
                "render_mode='human' opens a PyBullet window and needs a display (DISPLAY is unset); "
                "use render_mode='rgb_array'"
            )
        substeps = physics_hz / control_hz
        if control_hz <= 0 or abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise H5GymError(
                f"physics_hz ({physics_hz}) must be a positive multiple of control_hz ({control_hz})"
            )
        if push_direction not in ("any", "lateral", "sagittal"):
            raise H5GymError(f"push_direction must be 'any', 'lateral' or 'sagittal', got {push_direction!r}")
        if floor_height_error_m < 0 or not 0 <= link_mass_error < 1:
            raise H5GymError("floor_height_error_m must be >= 0 and link_mass_error in [0, 1)")
        self.render_mode = render_mode
        self.plan: MotionPlan = load_plan(motion, equilibrate=equilibrate, gain=gain, tol_mm=tol_mm)
        plan, robot = self.plan, self.plan.robot
        self.control_hz = float(control_hz)
        self.physics_hz = float(physics_hz)
        self.substeps = round(substeps)
        self.feedforward = bool(feedforward)
        self.pushes = _pushes(push)
        self.push_impulse_Ns = float(push_impulse_Ns)
        self.push_duration_s = float(push_duration_s)
        self.push_direction = push_direction
        self.floor_height_error_m = float(floor_height_error_m)
        self.floor_error_landing = floor_error_landing
        self.link_mass_error = float(link_mass_error)
        self.mass_scale = float(mass_scale)
        self.sensor_noise = _noise(sensor_noise)
        self.action_scale_m = float(action_scale_m)
        self.joint_residual = bool(joint_residual)
        self.joint_residual_rad = float(joint_residual_rad)
        self.healthy_reward = float(healthy_reward)
        self.zmp_cost_weight = float(zmp_cost_weight)
        self.cog_cost_weight = float(cog_cost_weight)
        self.ctrl_cost_weight = float(ctrl_cost_weight)
        self.zmp_error_cap_m = float(zmp_error_cap_m)
        self.settle_s = float(settle_s)
        self._world_kwargs: dict[str, Any] = {"kp": kp, "kd": kd, **dict(world_options or {})}
        self._render = {
            "width": int(render_width),
            "height": int(render_height),
            "distance_m": float(camera_distance_m),
            "yaw_deg": float(camera_yaw_deg),
            "pitch_deg": float(camera_pitch_deg),
        }
        self.metadata = {**type(self).metadata, "render_fps": self.control_hz}
        #: Torso offset added to the action's each step, world x, y, m; set by TorsoCompliance.
        self.compensation_m = np.zeros(2)

        self._targets = JointTargets.from_trajectory(plan.traj, robot.joint_names, self.physics_hz)
        self._t_phys = self._targets.t - self._targets.t[0]
        self._t_list: list[float] = self._t_phys.tolist()
        #: The plan's torso orientation at the sample nearest each physics step (the fall test's).
        nearest = np.minimum(np.round(self._t_phys / plan.traj.dt), len(plan.t) - 1).astype(int)
        self._planned_quaternion: list[list[float]] = plan.traj.q[nearest, 3:7].tolist()
        #: Share of a control step's target change applied at each of its physics steps.
        self._ramp = (np.arange(self.substeps) / self.substeps)[:, None]
        #: Number of control steps of the motion: the episode is truncated after this many.
        self.max_episode_steps = math.ceil((len(self._t_phys) - 1) / self.substeps)
        ff = np.stack(
            [
                np.interp(self._targets.t, plan.t, plan.torque_ff[:, j])
                for j in range(plan.torque_ff.shape[1])
            ],
            axis=1,
        )
        self._ff_torque = ff if self.feedforward else np.zeros_like(ff)
        self._fall = FallCriterion.for_robot(robot)
        self._n_joints = len(robot.joint_names)
        self._model = robot.model
        self._data = self._model.createData()
        self._contact_names = tuple(robot.contacts)
        self.joint_residual_names: tuple[str, ...] = tuple(
            name for name in robot.joint_names if any(name in limb.joints for limb in robot.limbs.values())
        )
        self._residual_columns = np.array([robot.joint_names.index(n) for n in self.joint_residual_names])
        #: The boxes ``floor_height_error_m`` can put under a touchdown (see _touchdown_boxes).
        self.touchdown_boxes = self._touchdown_boxes() if self.floor_height_error_m > 0 else ()
        if (
            self.touchdown_boxes
            and floor_error_landing is not None
            and not 0 <= floor_error_landing < len(self.touchdown_boxes)
        ):
            raise H5GymError(
                f"floor_error_landing {floor_error_landing}: the motion has "
                f"{len(self.touchdown_boxes)} clean touchdowns"
            )
        self._link_names = tuple(f.name for f in self._model.frames if f.type == pin.FrameType.BODY)

        self._n_actions = 2 + (len(self._residual_columns) if self.joint_residual else 0)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self._n_actions,), dtype=np.float32)
        n_obs = 2 * len(robot.joint_names) + 4 + 3 + 2 + 2 + len(self._contact_names) + 1
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)

        self._world: H5World | None = None
        self._world_config: tuple[Any, ...] | None = None
        self._settled_state: int | None = None
        self._weight = robot.mass * GRAVITY
        # The plan's per-sample quantities side by side, interpolated at once each step.
        columns = [
            np.asarray(c, dtype=float).reshape(len(plan.t), -1)
            for c in (plan.traj.zmp_ref, plan.cog, plan.cog_velocity, plan.torso, plan.k_cog, plan.cog_height)
        ]
        self._plan_rows = np.hstack(columns)
        ends = np.cumsum([c.shape[1] for c in columns])
        self._plan_row_slices = tuple(
            (int(e) - c.shape[1], int(e)) for e, c in zip(ends, columns, strict=True)
        )
        # The per-step IK runs on floats: per IK limb, its joint columns, its IK's torso-independent
        # part and its planned angles, per sample; the planned torso positions and sample times.
        self._ik_rows = [
            (ik.limb, ik.columns, ik.targets.sample_rows(), ik.planned.tolist()) for ik in plan.ik_limbs
        ]
        self._torso_rows: list[list[float]] = plan.torso.tolist()
        self._sample_times: list[float] = plan.t.tolist()
        self._episode: dict[str, Any] = {}
        self._last_frame_time = 0.0

    # ----------------------------------------------------------------------------------------------
    # episode set-up

    def _touchdown_boxes(self) -> tuple[Box, ...]:
        """The early-touchdown boxes of the motion's clean touchdowns, in time order.

        A box covers the sole's rectangle at a touchdown plus ``TOUCHDOWN_BOX_MARGIN_M`` (x, y
        bounding box, ``floor_height_error_m`` high, on the planned sole height). Touchdowns whose
        box would reach under another stance of any contact (a short closing step lands where the
        same foot stood before) are left out: there the box would tilt a stance foot instead.
        """
        traj, robot = self.plan.traj, self.plan.robot
        contacts = traj.contacts
        stances = []  # (contact column, first sample, x-y bounds (2, 2), sole z) of every contact interval
        for k, name in enumerate(traj.contact_names):
            contact = robot.contacts[name]
            edges = np.flatnonzero(np.diff(np.r_[0, contacts[:, k].astype(int), 0]))
            for start, stop in zip(edges[::2], edges[1::2], strict=True):
                mid = (start + stop - 1) // 2
                q = np.concatenate([traj.q[mid, :7], self.plan.joints[mid]])
                pin.framesForwardKinematics(self._model, self._data, q)
                pose = self._data.oMf[robot.frame_id(contact.frame)]
                corners = contact.corners(np.asarray(pose.translation), np.asarray(pose.rotation))
                bounds = np.stack([corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)])
                stances.append((k, int(start), bounds, float(pose.translation[2])))
        h, margin = self.floor_height_error_m, TOUCHDOWN_BOX_MARGIN_M
        boxes = []
        for k, start, bounds, z in sorted(stances, key=lambda s: s[1]):
            if start == 0:
                continue  # standing there from the beginning: not a touchdown
            low, high = bounds[0] - margin, bounds[1] + margin
            if any(
                ((low < other[1]) & (other[0] < high)).all()
                for kk, ss, other, _ in stances
                if (kk, ss) != (k, start)
            ):
                continue
            centre = 0.5 * (low + high)
            boxes.append(
                Box(
                    name="touchdown_error",
                    size=(float(high[0] - low[0]), float(high[1] - low[1]), h),
                    position=(float(centre[0]), float(centre[1]), z + 0.5 * h),
                )
            )
        return tuple(boxes)

    def _draw_episode(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """Draw this episode's perturbations from ``self.np_random``, in a fixed order."""
        rng = self.np_random
        unknown = sorted(set(options) - {"push"})
        if unknown:
            raise H5GymError(f"reset options: unknown key {', '.join(unknown)} (known: push)")
        pushes = list(_pushes(options["push"])) if "push" in options else list(self.pushes)
        if self.push_impulse_Ns > 0:
            duration = self.plan.duration_s
            when = rng.uniform(PUSH_WINDOW_MARGIN * duration, (1 - PUSH_WINDOW_MARGIN) * duration)
            if self.push_direction == "any":
                angle = rng.uniform(0.0, 2 * math.pi)
            else:
                angle = (0.5 * math.pi if self.push_direction == "lateral" else 0.0) + math.pi * rng.integers(
                    2
                )
            force = (
                self.push_impulse_Ns
                / self.push_duration_s
                * np.array([math.cos(angle), math.sin(angle), 0.0])
            )
            pushes.append(Push(float(when), force, self.push_duration_s))
        scale: dict[str, float] = {}
        if self.link_mass_error > 0:
            e = self.link_mass_error
            factors = rng.uniform(1 - e, 1 + e, size=len(self._link_names))
            scale = {
                name: self.mass_scale * float(f) for name, f in zip(self._link_names, factors, strict=True)
            }
        box = None
        if self.floor_height_error_m > 0 and self.touchdown_boxes:
            if self.floor_error_landing is None:
                box = self.touchdown_boxes[int(rng.integers(len(self.touchdown_boxes)))]
            else:
                box = self.touchdown_boxes[self.floor_error_landing]
        mass: float | tuple[tuple[str, float], ...] = (
            tuple(sorted(scale.items())) if scale else self.mass_scale
        )
        return {"pushes": sorted(pushes, key=lambda p: p.time_s), "mass": mass, "box": box}

    def _build_world(self, mass: float | tuple[tuple[str, float], ...], box: Box | None) -> H5World:
        if self._world is not None:
            self._world.close()
        scene = [*self.plan.scene, *([box] if box is not None else [])]
        world = H5World(
            self.plan.robot,
            physics_hz=self.physics_hz,
            scene=scene,
            mass_scale=dict(mass) if isinstance(mass, tuple) else mass,
            gui=self.render_mode == "human",
            **self._world_kwargs,
        )
        self._kp = world.kp.copy()
        self._ff_offset = np.divide(
            self._ff_torque, self._kp, out=np.zeros_like(self._ff_torque), where=self._kp > 0
        )
        #: Servo targets of the plan at every physics step: the planned angles plus the offset
        #: whose spring torque is the feed-forward torque.
        self._q_servo = self._targets.q + self._ff_offset
        q0 = np.concatenate([self.plan.traj.q[0, :7], self._targets.q[0]])
        world.reset(q0)
        hold = self._targets.q[0] + self._ff_offset[0]
        for _ in range(round(self.settle_s * self.physics_hz)):
            world.step(hold)
        self._settled_state = world.client.saveState()
        return world

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start the motion again; ``seed`` seeds this episode's perturbations and noise.

        ``options`` may hold ``push`` (same format as the kwarg) to replace the pushes of the
        kwarg for this episode. The settled first posture is restored from a saved PyBullet state
        when the world is unchanged (bit-identical episodes), else the world is rebuilt.
        """
        super().reset(seed=seed)
        episode = self._draw_episode(options or {})
        config = (episode["mass"], episode["box"])
        if self._world is None or config != self._world_config or self._settled_state is None:
            self._world = self._build_world(episode["mass"], episode["box"])
            self._world_config = config
        else:
            self._world.client.restoreState(self._settled_state)
        world = self._world
        world.time_s = 0.0
        world.apply_push(np.zeros(3), 0.0)
        self._episode = episode
        self._pending = list(episode["pushes"])
        self._k = 0
        self._correction = np.zeros(self._n_joints)
        self._offset = np.zeros(2)
        self.compensation_m = np.zeros(2)
        self._ik_failed = False
        return self._observe(np.zeros(self._n_actions), *world.state(), fallen=False)

    # ----------------------------------------------------------------------------------------------
    # stepping

    def _limb_correction(self, s: int, offset: np.ndarray) -> np.ndarray:
        """Joint-angle change (n,) that moves the torso by ``offset`` (m, (2,)) at physics step s.

        The IK limbs are re-solved at the samples on either side of the step's time, and the
        changes interpolated; a time within ``1e-9`` of a sample takes that sample alone.
        """
        out = np.zeros(self._n_joints)
        dx, dy = float(offset[0]), float(offset[1])
        if dx == 0.0 and dy == 0.0:
            return out
        plan = self.plan
        f = self._t_list[s] / plan.traj.dt
        i = min(round(f), len(plan.t) - 1)
        samples: tuple[int, ...]
        weights: tuple[float, ...]
        if abs(f - i) <= 1e-9:
            samples, weights = (i,), (1.0,)
        else:
            i = min(int(f), len(plan.t) - 2)
            samples, weights = (i, i + 1), (i + 1.0 - f, f - i)
        for limb, columns, rows, planned in self._ik_rows:
            change = [0.0] * 6
            for k, w in zip(samples, weights, strict=True):
                x, y, z = self._torso_rows[k]
                angles = limb_ik_sample(limb, rows[k], (x + dx, y + dy, z), self._sample_times[k])
                for j, (solved, before) in enumerate(zip(angles, planned[k], strict=True)):
                    change[j] += w * (solved - before)
            out[columns] = change
        return out

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control step: ``physics_hz / control_hz`` physics steps with the torso offset."""
        if self._world is None:
            raise H5GymError("call reset() before step()")
        world = self._world
        a = np.minimum(
            np.maximum(np.asarray(action, dtype=np.float64).reshape(self.action_space.shape), -1.0), 1.0
        )
        offset = a[:2] * self.action_scale_m + np.asarray(self.compensation_m, dtype=np.float64).reshape(2)
        last = len(self._t_phys) - 1
        start = self._k * self.substeps
        end = min(start + self.substeps, last)
        try:
            target = self._limb_correction(end, offset)
            self._ik_failed = False
        except InfeasibleMotionError:
            target = self._correction.copy()  # keep the last reachable correction
            offset = self._offset
            self._ik_failed = True
        if self.joint_residual:
            target[self._residual_columns] += a[2:] * self.joint_residual_rad
        t_start = self._t_phys[start]
        while self._pending and self._pending[0].time_s < t_start + self.substeps / self.physics_hz - 1e-12:
            push = self._pending.pop(0)
            world.apply_push(push.force_N, push.duration_s)
        n = end - start
        change = target - self._correction
        v_servo = self._targets.v[start:end] + change * self.control_hz
        ramp = self._ramp if n == self.substeps else (np.arange(n) / n)[:, None]
        q_servo = self._q_servo[start:end] + (self._correction + ramp * change)
        world.run(q_servo, v_servo)
        self._correction = target
        self._offset = offset
        self._k += 1
        q, v = world.state()
        fallen = self._fall.fallen(q, world.floor_height, self._planned_quaternion[end])
        obs, info = self._observe(a, q, v, fallen=fallen)
        reward = info["reward_alive"] + info["reward_zmp"] + info["reward_cog"] + info["reward_action"]
        truncated = end >= last and not fallen
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), fallen, truncated, info

    # ----------------------------------------------------------------------------------------------
    # sensing

    def _observe(
        self, action: np.ndarray, q: np.ndarray, v: np.ndarray, *, fallen: bool
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Observation and info after a step (or reset): ``q``, ``v`` are the world's state."""
        assert self._world is not None
        world, plan, rng, noise = self._world, self.plan, self.np_random, self.sensor_noise
        sensing = world.sensing()
        s = min(self._k * self.substeps, len(self._t_phys) - 1)
        f = self._t_list[s] / plan.traj.dt
        i = min(int(f), len(plan.t) - 2)
        frac = f - i
        row = (1.0 - frac) * self._plan_rows[i] + frac * self._plan_rows[i + 1]
        zmp_desired, cog_desired, cog_velocity_desired, torso_desired, k_cog, cog_height = (
            row[a:b] for a, b in self._plan_row_slices
        )

        zmp_true = sensing.zmp
        zmp = zmp_true.copy()
        if noise["zmp_m"] > 0:
            zmp[:2] += rng.normal(0.0, noise["zmp_m"], 2)
        force = sensing.normal_force.copy()
        if noise["force_N"] > 0:
            force = np.maximum(force + rng.normal(0.0, noise["force_N"], force.shape), 0.0)
        q_meas, v_meas = q, v
        if noise["imu_rad"] > 0:
            q_meas = q.copy()
            q_meas[3:7] = _small_rotation(q[3:7], rng.normal(0.0, noise["imu_rad"], 3))
        if noise["gyro_rad_s"] > 0:
            v_meas = v.copy()
            v_meas[3:6] += rng.normal(0.0, noise["gyro_rad_s"], 3)
        quat, gyro = q_meas[3:7], v_meas[3:6]
        model, data = self._model, self._data
        cog = pin.centerOfMass(model, data, q_meas, v_meas)
        cog_vel = data.vcom[0].copy()
        # The ZMP is NaN on all axes when airborne, with or without noise.
        airborne = math.isnan(zmp_true[0])
        margin = -math.inf
        if sensing.support_corners and not airborne:
            margin = floor_margin(zmp_true, sensing.support_corners)

        torso = q[:3]
        (zx, zy, _), (dx, dy, _) = zmp.tolist(), zmp_desired.tolist()
        err = math.inf if airborne else math.hypot(zx - dx, zy - dy)
        reward_zmp = -self.zmp_cost_weight * min(err, self.zmp_error_cap_m)
        (cx, cy, _), (ex, ey, _) = cog.tolist(), cog_desired.tolist()
        reward_cog = -self.cog_cost_weight * math.hypot(cx - ex, cy - ey)
        reward_action = -self.ctrl_cost_weight * sum(x * x for x in action.tolist())
        zmp_rel = np.zeros(2) if airborne else zmp[:2] - torso[:2]
        obs = np.concatenate(
            [
                q[7:],
                v[6:],
                quat,
                gyro,
                zmp_rel,
                zmp_desired[:2] - torso[:2],
                force / self._weight,
                [self._t_list[s] / self._t_list[-1]],
            ]
        ).astype(np.float32)
        info = {
            "time_s": self._t_list[s],
            "zmp_measured": zmp,
            "zmp_desired": zmp_desired,
            "cog": cog,
            "cog_velocity": cog_vel,
            "cog_desired": cog_desired,
            "cog_velocity_desired": cog_velocity_desired,
            "cog_height_m": float(cog_height[0]),
            "k_cog": k_cog,
            "zmp_margin_m": margin,
            "torso_position": torso.copy(),
            "torso_position_desired": torso_desired,
            "torso_offset_m": self._offset.copy(),
            "compensation_m": np.asarray(self.compensation_m, dtype=float).copy(),
            "normal_force": force,
            "fallen": bool(fallen),
            "ik_failed": self._ik_failed,
            "reward_alive": 0.0 if fallen else self.healthy_reward,
            "reward_zmp": reward_zmp,
            "reward_cog": reward_cog,
            "reward_action": reward_action,
        }
        return obs, info

    # ----------------------------------------------------------------------------------------------
    # rendering and lifetime

    def render(self) -> np.ndarray | None:
        """``rgb_array``: an image (height, width, 3) uint8; ``human``: the GUI camera follows the torso."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._world is None:
            raise H5GymError("call reset() before render()")
        if self.render_mode == "rgb_array":
            return self._world.render(**self._render)  # type: ignore[arg-type]
        world = self._world
        world.client.resetDebugVisualizerCamera(
            self._render["distance_m"],
            self._render["yaw_deg"],
            self._render["pitch_deg"],
            list(world.configuration()[:3]),
        )
        delay = 1.0 / self.control_hz - (time.perf_counter() - self._last_frame_time)
        if delay > 0:
            time.sleep(delay)
        self._last_frame_time = time.perf_counter()
        return None

    def close(self) -> None:
        """Disconnect the physics client (safe to call twice)."""
        if self._world is not None:
            self._world.close()
            self._world = None
            self._settled_state = None
