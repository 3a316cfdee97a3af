"""A trajectory prepared for playback in an environment: cached, with everything per-sample precomputed.

The environments play a trajectory file (``h5gym.trajfile``) on a simulated robot and move its torso
online. What does not depend on the simulation is computed here once per trajectory and shared
(read-only) by every environment of the process:

- the trajectory itself: a built-in motion or motion file equilibrated by
  :func:`h5gym.pipeline.generate`, cached in memory and on disk (:func:`load_plan`);
- the inverse kinematics of the limbs that touch the environment (:class:`IkLimb`), so that a torso
  offset re-solves one sample's legs (and arms, for palm contacts) in closed form;
- the planned COG and its velocity (Pinocchio), and ``k_cog`` = Δtorso/Δcog per sample;
- feed-forward joint torques by inverse dynamics of the plan (:func:`feedforward_torques`, the
  core's :mod:`h5gym.dynamics.feedforward`).

The on-disk cache (``$H5GYM_CACHE``, default ``~/.cache/h5gym``) is described in
:mod:`h5gym.envs.cache`.

Frames and units: world frame, z up; m, s, rad, N, N·m.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from h5gym.dynamics.feedforward import feedforward_torques as core_feedforward
from h5gym.dynamics.k_cog import K_COG_PROBE_M, k_cog_from_probes, stride_index
from h5gym.dynamics.kinematics import LimbTargets, frame_poses, quaternion_to_rotation
from h5gym.dynamics.robot import Limb, Robot
from h5gym.dynamics.wbt import EndEffectorTrajectory, WholeBodyTrajectory
from h5gym.dynamics.zmp import central_difference
from h5gym.envs.cache import cache_dir, motion_key, sha256
from h5gym.errors import H5GymError
from h5gym.motion.builtin_files import motion_file_path
from h5gym.motion.loader import load_motion
from h5gym.pipeline import generate, generator_settings
from h5gym.scene import Box
from h5gym.sim.playback import joints_of
from h5gym.trajfile import TrajectoryFile, load_trajectory, save_trajectory

_MEMO: dict[str, MotionPlan] = {}
_MEMO_LOCK = threading.Lock()


@dataclass(frozen=True)
class IkLimb:
    """A limb re-solved by IK when the torso moves: its end effector stays at the planned pose.

    Attributes:
        limb: the limb.
        targets: the torso-independent part of its IK at every sample.
        columns: indices of its six joints in the joint arrays (``q[7:]`` order), (6,).
        planned: its joint angles on the planned torso path, rad, (T, 6), as :meth:`solve` gives them.
    """

    limb: Limb
    targets: LimbTargets
    columns: np.ndarray
    planned: np.ndarray

    def solve(self, index: np.ndarray | slice, torso_pos: np.ndarray) -> np.ndarray:
        """Joint angles (m, 6) at the m samples ``index`` for torso positions (m, 3), m.

        Raises:
            InfeasibleMotionError: an end effector is out of reach from that torso position.
        """
        return self.targets.subset(index).solve(torso_pos, check_limits=False)


@dataclass(frozen=True)
class MotionPlan:
    """A trajectory and what playing it needs, per sample of its grid (T samples, Δt).

    Attributes:
        name: motion name.
        traj: the trajectory file.
        robot: the robot it was made for.
        scene: static boxes of the motion (platform, seat).
        joints: planned joint angles in ``robot.joint_names`` order, rad, (T, n).
        ik_limbs: the limbs whose end effector touches the environment at some sample.
        cog: planned COG, world, m, (T, 3).
        cog_velocity: its time derivative (central differences), m/s, (T, 3).
        k_cog: Δtorso/Δcog per horizontal axis (x, y), dimensionless, (T, 2), measured on the model
            with the IK limbs' end effectors fixed.
        torque_ff: feed-forward joint torques of the plan, N·m, (T, n) (:func:`feedforward_torques`).
        contact_position: planned frame origin of every robot contact (``robot.contacts`` order),
            world, m, (T, k, 3).
        contact_rotation: their planned rotations, (T, k, 3, 3).
        contact_active: which of them the plan loads, bool, (T, k) (the trajectory's schedule;
            contacts it does not name are never loaded).
        equilibrated: whether the trajectory went through the equilibration.
    """

    name: str
    traj: TrajectoryFile
    robot: Robot
    scene: tuple[Box, ...]
    joints: np.ndarray
    ik_limbs: tuple[IkLimb, ...]
    cog: np.ndarray
    cog_velocity: np.ndarray
    k_cog: np.ndarray
    torque_ff: np.ndarray
    contact_position: np.ndarray
    contact_rotation: np.ndarray
    contact_active: np.ndarray
    equilibrated: bool

    @property
    def t(self) -> np.ndarray:
        """Sample times, s, (T,)."""
        return self.traj.t

    @property
    def duration_s(self) -> float:
        """Duration of the motion, s."""
        return float(self.traj.t[-1] - self.traj.t[0])

    @property
    def torso(self) -> np.ndarray:
        """Planned torso (root) position, world, m, (T, 3)."""
        return self.traj.q[:, :3]

    @property
    def distance_m(self) -> float:
        """Planned horizontal travel of the torso from the first to the last sample, m."""
        return float(np.linalg.norm(self.traj.q[-1, :2] - self.traj.q[0, :2]))

    @cached_property
    def wbt(self) -> WholeBodyTrajectory:
        """The plan as a whole-body trajectory: its torso path, the IK limbs' end effectors at their
        planned poses, the other joints as planned, its contact schedule and desired ZMP.

        ``wbt.configurations()`` gives the plan's configurations back (the same closed-form IK).
        """
        names = list(self.robot.contacts)
        end_effectors = {}
        for ik in self.ik_limbs:
            k = next(
                i
                for i, name in enumerate(names)
                if self.robot.contacts[name].limb == ik.limb.name and self.contact_active[:, i].any()
            )
            end_effectors[ik.limb.name] = EndEffectorTrajectory(
                self.contact_position[:, k], self.contact_rotation[:, k]
            )
        traj = self.traj
        return WholeBodyTrajectory(
            robot=self.robot,
            t=traj.t,
            torso_pos=self.torso,
            torso_rot=quaternion_to_rotation(traj.q[:, 3:7]),
            joints=self.joints,
            end_effectors=end_effectors,
            contacts={name: traj.contacts[:, i] for i, name in enumerate(traj.contact_names)},
            zmp_ref=traj.zmp_ref,
            support_normal=traj.support_normal,
            name=self.name,
            meta=dict(traj.meta),
        )

    @property
    def zmp_residual(self) -> np.ndarray:
        """What the offline generator left of the ZMP error, p* − p (multibody), world, m, (T, 3)."""
        return np.asarray(self.traj.zmp_ref - self.traj.zmp)

    @property
    def cog_height(self) -> np.ndarray:
        """Planned COG height above the desired ZMP's plane (along z), m, (T,)."""
        return np.asarray(self.cog[:, 2] - self.traj.zmp_ref[:, 2])

    @classmethod
    def from_trajectory(
        cls, traj: TrajectoryFile, scene: Sequence[Box] = (), *, equilibrated: bool = True
    ) -> MotionPlan:
        """Precompute everything per sample for ``traj``."""
        robot = traj.robot()
        joints = joints_of(traj, robot.joint_names)
        q = np.concatenate([traj.q[:, :7], joints], axis=1)
        rot = quaternion_to_rotation(q[:, 3:7])
        model = robot.model
        data = model.createData()
        cog = np.array([pin.centerOfMass(model, data, qi, False) for qi in q])
        names = list(robot.contacts)
        contact_position, contact_rotation = frame_poses(robot, q, [robot.contacts[n].frame for n in names])
        contact_active = np.zeros((len(q), len(names)), dtype=bool)
        for column, name in enumerate(traj.contact_names):
            contact_active[:, names.index(name)] = traj.contacts[:, column]
        ik_limbs = _ik_limbs(robot, q, rot, (contact_position, contact_rotation), contact_active)
        plan = cls(
            name=str(traj.meta.get("motion", "motion")),
            traj=traj,
            robot=robot,
            scene=tuple(scene),
            joints=joints,
            ik_limbs=ik_limbs,
            cog=cog,
            cog_velocity=central_difference(cog, traj.dt),
            k_cog=_k_cog(robot, q, ik_limbs, traj.dt),
            torque_ff=feedforward_torques(robot, traj),
            contact_position=contact_position,
            contact_rotation=contact_rotation,
            contact_active=contact_active,
            equilibrated=equilibrated,
        )
        for value in plan.__dict__.values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        return plan


def _ik_limbs(
    robot: Robot,
    q: np.ndarray,
    rot: np.ndarray,
    contact_pose: tuple[np.ndarray, np.ndarray],
    active: np.ndarray,
) -> tuple[IkLimb, ...]:
    """IK of every limb whose end effector is in contact at some sample, end effectors as planned.

    ``contact_pose`` holds the planned frames of every robot contact (``robot.contacts`` order,
    (T, k, 3) and (T, k, 3, 3)); a contact's frame is its limb's end effector; ``active`` (T, k) the
    schedule.
    """
    pos, frot = contact_pose
    out = []
    for k, name in enumerate(robot.contacts):
        if not active[:, k].any() or not robot.contacts[name].on_limb:
            continue
        limb = robot.limb_of(name)
        targets = LimbTargets.from_poses(limb, rot, pos[:, k], frot[:, k])
        planned = targets.solve(q[:, :3], check_limits=False)
        out.append(IkLimb(limb, targets, np.asarray(limb.q_index) - 7, planned))
    return tuple(out)


def _k_cog(robot: Robot, q: np.ndarray, limbs: tuple[IkLimb, ...], dt: float) -> np.ndarray:
    """Δtorso/Δcog (T, 2) of the plan (:mod:`h5gym.dynamics.k_cog`): the torso probed along x and y
    with the IK limbs' end effectors fixed, strided in time."""
    idx = stride_index(len(q), dt)
    model = robot.model
    data = model.createData()

    def moved_cog(axis: int, probe_m: float) -> np.ndarray:
        moved = q[idx].copy()
        moved[:, axis] += probe_m
        for ik in limbs:
            moved[:, 7 + ik.columns] = ik.solve(idx, moved[:, :3])
        return np.array([pin.centerOfMass(model, data, qi, False) for qi in moved])

    base = np.array([pin.centerOfMass(model, data, q[i], False) for i in idx])
    return k_cog_from_probes(base, moved_cog, idx, len(q), K_COG_PROBE_M)


def feedforward_torques(robot: Robot, traj: TrajectoryFile) -> np.ndarray:
    """Joint torques that realise ``traj`` on the rigid model, N·m, (T, n) in ``robot.joint_names`` order.

    :func:`h5gym.dynamics.feedforward.feedforward_torques` on the file's configurations, contact
    schedule and multibody ZMP; the contacts named in the meta ``fade_contacts`` take up and give
    up their share over ``LINK_FADE_S`` like a seat patch.
    """
    q = np.concatenate([traj.q[:, :7], joints_of(traj, robot.joint_names)], axis=1)
    faded = tuple(traj.meta.get("fade_contacts", ()))
    return core_feedforward(robot, q, traj.dt, traj.contact_names, traj.contacts, traj.zmp, faded)


# --------------------------------------------------------------------------------------------------
# loading and caching


def _scene_of(meta: dict[str, Any]) -> tuple[Box, ...]:
    return tuple(Box.model_validate(obj) for obj in meta.get("scene", []))


def load_plan(
    motion: str | Path,
    *,
    equilibrate: bool = True,
    gain: float | None = None,
    tol_mm: float | None = None,
    use_cache: bool = True,
) -> MotionPlan:
    """The plan of a built-in motion name, a motion file (YAML) or a trajectory file (``.npz``).

    A motion file is equilibrated by :func:`h5gym.pipeline.generate` (with ``max_iter=0`` when
    ``equilibrate`` is False: the statically stable input as it is); ``gain`` and ``tol_mm``
    override the file's generator settings. Plans are memoised in the process and, with
    ``use_cache``, their trajectories cached on disk (see the module docstring). A trajectory file
    is played as it is (``equilibrate``, ``gain`` and ``tol_mm`` do not apply).

    Raises:
        MotionSpecError: no such motion or a malformed motion file.
        InfeasibleMotionError, NotConvergedError: the motion cannot be generated.
        H5GymError: a trajectory file that does not load.
    """
    if str(motion).endswith(".npz"):
        path = Path(motion)
        if not path.is_file():
            raise H5GymError(f"no trajectory file {str(motion)!r}")
        key = "npz:" + sha256(path.read_bytes())
        with _MEMO_LOCK:
            if key in _MEMO:
                return _MEMO[key]
        given = load_trajectory(path)
        iterations = given.meta.get("iterations")
        plan = MotionPlan.from_trajectory(
            given, _scene_of(given.meta), equilibrated=iterations is None or iterations > 0
        )
        with _MEMO_LOCK:
            return _MEMO.setdefault(key, plan)
    path = motion_file_path(motion)
    loaded = load_motion(path)
    settings = generator_settings(
        loaded.generator, {"gain": gain, "tol_mm": tol_mm, "max_iter": None if equilibrate else 0}
    )
    key = motion_key(loaded, settings.model_dump(mode="json"))
    with _MEMO_LOCK:
        if key in _MEMO:
            return _MEMO[key]
    file = cache_dir() / f"{loaded.path.stem}-{key[:32]}.npz"
    traj: TrajectoryFile | None = None
    if use_cache and file.is_file():
        try:
            traj = load_trajectory(file)
        except H5GymError:
            traj = None  # a damaged cache entry is regenerated
    if traj is None:
        traj = generate(
            path,
            gain=settings.gain,
            tol_mm=settings.tol_mm,
            max_iter=settings.max_iter,
            method=settings.method,
        ).trajectory
        if use_cache:
            try:
                save_trajectory(file, traj)
            except OSError as exc:
                warnings.warn(f"h5gym: cannot write the motion cache {file}: {exc}", stacklevel=2)
    plan = MotionPlan.from_trajectory(traj, tuple(loaded.scene), equilibrated=settings.max_iter > 0)
    with _MEMO_LOCK:
        return _MEMO.setdefault(key, plan)
