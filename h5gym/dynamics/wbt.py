"""The whole-body trajectory WBT(t): what a motion plugin produces and the generator modifies.

A WBT fixes, on a uniform time grid: the torso pose, the end-effector pose of every limb driven by
inverse kinematics, the angles of every other joint, the contact schedule, and the desired ZMP p*(t)
with the plane it lies on. :meth:`WholeBodyTrajectory.configurations` turns it into generalized
positions ``q`` (T, nq) by solving the limbs' IK; the generator changes only ``torso_pos``.

Frames: world, z up; positions in m, rotations as (3, 3) matrices, angles in rad, time in s.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from h5gym.dynamics.kinematics import LimbTargets, rotation_to_quaternion
from h5gym.dynamics.robot import Robot
from h5gym.errors import H5GymError


@dataclass(frozen=True)
class EndEffectorTrajectory:
    """Pose of one limb's end-effector frame over time: position (T, 3), m; rotation (T, 3, 3)."""

    position: np.ndarray
    rotation: np.ndarray


@dataclass(frozen=True)
class WholeBodyTrajectory:
    """A whole-body motion on a uniform grid, with its desired ZMP.

    Attributes:
        robot: the robot the motion is for.
        t: sample times, s, (T,), uniform step Δt.
        torso_pos: torso (root link) origin, world, m, (T, 3).
        torso_rot: torso orientation, world, (T, 3, 3).
        joints: angles of every joint in ``robot.joint_names`` order, rad, (T, n); the joints of
            the limbs in ``end_effectors`` are overwritten by their IK.
        end_effectors: end-effector poses, world, by limb name: these limbs follow by IK.
        contacts: per contact name (a limb's end-effector frame), whether it supports the body, (T,).
        zmp_ref: desired ZMP p*(t), world, m, (T, 3), on the support plane.
        support_normal: unit normal of the plane the ZMP is taken on, (T, 3).
        name: motion name.
        meta: free-form facts about how the motion was made (plugin, parameters), JSON-serialisable.
    """

    robot: Robot
    t: np.ndarray
    torso_pos: np.ndarray
    torso_rot: np.ndarray
    joints: np.ndarray
    end_effectors: dict[str, EndEffectorTrajectory]
    contacts: dict[str, np.ndarray]
    zmp_ref: np.ndarray
    support_normal: np.ndarray
    name: str = "motion"
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """Sample period Δt, s."""
        return float(self.t[1] - self.t[0])

    @property
    def duration(self) -> float:
        """Duration, s."""
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return len(self.t)

    def with_torso(self, torso_pos: np.ndarray) -> WholeBodyTrajectory:
        """A copy with another torso position trajectory (T, 3), m."""
        out = replace(self, torso_pos=torso_pos)
        for key in ("_limb_targets", "torso_quat"):  # they do not depend on the torso position
            if key in self.__dict__:
                out.__dict__[key] = self.__dict__[key]
        return out

    def at(self, index: np.ndarray) -> WholeBodyTrajectory:
        """The samples ``index`` (integer array, any order, repeats allowed) of this trajectory.

        The result is for solving configurations at those samples (its ``t`` need not be a
        uniform grid): the limbs' IK targets and the torso quaternions already computed are
        taken at ``index`` rather than computed again.
        """
        out = replace(
            self,
            t=self.t[index],
            torso_pos=self.torso_pos[index],
            torso_rot=self.torso_rot[index],
            joints=self.joints[index],
            end_effectors={
                n: EndEffectorTrajectory(e.position[index], e.rotation[index])
                for n, e in self.end_effectors.items()
            },
            contacts={n: c[index] for n, c in self.contacts.items()},
            zmp_ref=self.zmp_ref[index],
            support_normal=self.support_normal[index],
        )
        if "_limb_targets" in self.__dict__:
            out.__dict__["_limb_targets"] = {n: tg.subset(index) for n, tg in self._limb_targets.items()}
        if "torso_quat" in self.__dict__:
            out.__dict__["torso_quat"] = self.torso_quat[index]
        return out

    @cached_property
    def _limb_targets(self) -> dict[str, LimbTargets]:
        return {
            name: LimbTargets.from_poses(self.robot.limbs[name], self.torso_rot, ee.position, ee.rotation)
            for name, ee in self.end_effectors.items()
        }

    @cached_property
    def torso_quat(self) -> np.ndarray:
        """Torso orientation as unit quaternions (x, y, z, w), (T, 4)."""
        return rotation_to_quaternion(self.torso_rot)

    def limb_angles(self, torso_pos: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """IK joint angles (T, 6) of every limb in ``end_effectors`` for a torso path (T, 3), m."""
        pos = self.torso_pos if torso_pos is None else torso_pos
        return {name: targets.solve(pos, self.t) for name, targets in self._limb_targets.items()}

    def configurations(self, torso_pos: np.ndarray | None = None) -> np.ndarray:
        """Generalized positions q (T, nq): torso pose, IK of the limbs, the other joints as given.

        Raises:
            InfeasibleMotionError: a limb cannot reach its end-effector pose within its limits.
        """
        pos = self.torso_pos if torso_pos is None else torso_pos
        return self.configurations_from(pos, self.limb_angles(pos))

    def configurations_from(
        self, torso_pos: np.ndarray, limb_angles: dict[str, np.ndarray], out: np.ndarray | None = None
    ) -> np.ndarray:
        """Generalized positions q (T, nq) of a torso path (T, 3), m, and its limbs' IK angles
        (:meth:`limb_angles` of that path, rad): torso pose, those angles, the other joints as given;
        written into ``out`` (T, nq) if given."""
        q = np.empty((len(self.t), self.robot.model.nq)) if out is None else out
        q[:, :3] = torso_pos
        q[:, 3:7] = self.torso_quat
        q[:, 7:] = self.joints
        for name, angles in limb_angles.items():
            q[:, _columns(self.robot.limbs[name].q_index)] = angles
        return q

    def validate(self) -> None:
        """Raise :class:`H5GymError` describing the first malformed field (shapes, grid, names)."""
        n = len(self.t)
        if n < 3:
            raise H5GymError(f"a trajectory needs at least 3 samples, got {n}")
        steps = np.diff(self.t)
        if not np.all(np.isfinite(self.t)) or np.ptp(steps) > 1e-9 * max(1.0, float(self.t[-1])):
            raise H5GymError("t must be a uniform, finite time grid")
        if steps[0] <= 0:
            raise H5GymError("t must increase")
        expect = {
            "torso_pos": (n, 3),
            "torso_rot": (n, 3, 3),
            "joints": (n, self.robot.model.njoints - 2),  # len(robot.joint_names), without its copy
            "zmp_ref": (n, 3),
            "support_normal": (n, 3),
        }
        for key, shape in expect.items():
            value = getattr(self, key)
            if np.shape(value) != shape:
                raise H5GymError(f"{key} must have shape {shape}, got {np.shape(value)}")
            if not np.all(np.isfinite(value)):
                raise H5GymError(f"{key} has non-finite values")
        for name, ee in self.end_effectors.items():
            if name not in self.robot.limbs:
                raise H5GymError(
                    f"end_effectors: unknown limb {name!r} (limbs: {', '.join(self.robot.limbs)})"
                )
            if ee.position.shape != (n, 3) or ee.rotation.shape != (n, 3, 3):
                raise H5GymError(f"end_effectors[{name}] must have shapes ({n}, 3) and ({n}, 3, 3)")
        for name, mask in self.contacts.items():
            if name not in self.robot.contacts:
                raise H5GymError(
                    f"contacts: unknown contact {name!r} (contacts: {', '.join(self.robot.contacts)})"
                )
            if np.shape(mask) != (n,):
                raise H5GymError(f"contacts[{name}] must have shape ({n},)")
            contact = self.robot.contacts[name]
            # A contact on another link (pelvis, thigh) is placed by the configuration alone.
            if contact.on_limb and contact.limb not in self.end_effectors and np.any(mask):
                raise H5GymError(f"contact {name} supports the body but its limb has no pose")
        if not np.any(np.stack(list(self.contacts.values())), axis=0).all():
            raise H5GymError("every sample needs at least one supporting contact")
        if not np.allclose(np.linalg.norm(self.support_normal, axis=1), 1.0, atol=1e-6):
            raise H5GymError("support_normal must be unit vectors")


def _columns(index: np.ndarray) -> np.ndarray | slice:
    """Column indices as a slice when they are consecutive (a copy into a slice is cheaper)."""
    if len(index) and np.all(np.diff(index) == 1):
        return slice(int(index[0]), int(index[-1]) + 1)
    return index
