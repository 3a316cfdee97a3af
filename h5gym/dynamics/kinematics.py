"""Analytic inverse kinematics of 6-DOF limbs, vectorised over whole trajectories.

The limbs have three intersecting proximal axes (yaw z, roll x, pitch y), a middle pitch joint and
a distal pitch-roll pair (Kajita et al., *Introduction to Humanoid Robotics*, sec. 2.5). Given the
torso pose and the end-effector pose at T samples, :func:`limb_ik` returns the T x 6 joint angles in
closed form; a pose out of reach or outside the joint limits raises
:class:`~h5gym.errors.InfeasibleMotionError` naming the limb and the first offending time.

Frames: world; positions in m, rotations as (3, 3) matrices, angles in rad.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from h5gym.dynamics.robot import Limb, Robot
from h5gym.errors import InfeasibleMotionError

#: Joint-limit tolerance, rad: angles this far past a limit are still accepted (rounding).
LIMIT_TOL_RAD = 1e-9


def _rot_x(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1], out[..., 1, 2], out[..., 2, 1], out[..., 2, 2] = c, -s, s, c
    return out


def _rot_y(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    out[..., 1, 1] = 1.0
    out[..., 0, 0], out[..., 0, 2], out[..., 2, 0], out[..., 2, 2] = c, s, -s, c
    return out


def limb_ik(limb: Limb, torso_pos: np.ndarray, torso_rot: np.ndarray, end_pos: np.ndarray,
            end_rot: np.ndarray, t: np.ndarray | None = None, check_limits: bool = True) -> np.ndarray:
    """Joint angles (T, 6) that put ``limb``'s end effector at (end_pos, end_rot).

    Args:
        limb: the limb.
        torso_pos: torso (root) origin in the world, m, shape (T, 3).
        torso_rot: torso orientation in the world, shape (T, 3, 3).
        end_pos: end-effector frame origin in the world, m, shape (T, 3).
        end_rot: end-effector frame orientation in the world, shape (T, 3, 3).
        t: sample times, s, (T,), used only to say when a pose is infeasible.
        check_limits: raise if a solution leaves the joint limits.

    Raises:
        InfeasibleMotionError: a pose is out of reach or needs angles beyond the joint limits.
    """
    a, b = limb.upper_length, limb.lower_length
    distal_rot = end_rot @ limb.end_rotation.T
    distal_pos = end_pos - np.einsum("tij,j->ti", distal_rot, limb.end_position)
    hip = torso_pos + np.einsum("tij,j->ti", torso_rot, limb.root_offset)
    r = np.einsum("tji,tj->ti", distal_rot, hip - distal_pos)  # distal joint -> proximal, distal frame
    c = np.linalg.norm(r, axis=-1)
    cos_mid = (c * c - a * a - b * b) / (2.0 * a * b)
    bad = ~(np.abs(cos_mid) <= 1.0)
    if bad.any():
        k = int(np.argmax(bad))
        when = None if t is None else float(t[k])
        raise InfeasibleMotionError(
            f"end effector {limb.end_effector} out of reach: {c[k]:.3f} m from the proximal joint, "
            f"the limb reaches {abs(a - b):.3f} to {a + b:.3f} m",
            time_s=when, limb=limb.name,
        )
    mid = limb.bend * np.arccos(cos_mid)
    # Distal roll on the branch |roll| <= pi/2; then the distal->proximal vector lies in the
    # pitch plane, and the distal pitch is its angle minus the angle of the bent segment pair.
    side = np.where(r[:, 2] < 0.0, -1.0, 1.0)
    roll = np.arctan2(side * r[:, 1], side * r[:, 2])
    alpha = np.arctan2(a * np.sin(mid), b + a * np.cos(mid))
    pitch = -np.arctan2(r[:, 0], side * np.hypot(r[:, 1], r[:, 2])) - alpha
    # Orientation of the hip-pitch link relative to the torso, then yaw-roll-pitch angles from it.
    rel = np.einsum("tji,tjk->tik", torso_rot, distal_rot)
    rel = rel @ np.swapaxes(_rot_x(roll), -1, -2) @ np.swapaxes(_rot_y(mid + pitch), -1, -2)
    yaw = np.arctan2(-rel[:, 0, 1], rel[:, 1, 1])
    hip_roll = np.arctan2(rel[:, 2, 1], -rel[:, 0, 1] * np.sin(yaw) + rel[:, 1, 1] * np.cos(yaw))
    hip_pitch = np.arctan2(-rel[:, 2, 0], rel[:, 2, 2])
    q = np.stack([yaw, hip_roll, hip_pitch, mid, pitch, roll], axis=-1)
    if check_limits:
        check_joint_limits(limb, q, t)
    return q


def check_joint_limits(limb: Limb, q: np.ndarray, t: np.ndarray | None = None) -> None:
    """Raise :class:`InfeasibleMotionError` at the first sample where ``q`` (T, 6) leaves the limits."""
    low = q < limb.lower - LIMIT_TOL_RAD
    high = q > limb.upper + LIMIT_TOL_RAD
    bad = (low | high).any(axis=-1)
    if bad.any():
        k = int(np.argmax(bad))
        j = int(np.argmax(low[k] | high[k]))
        when = None if t is None else float(t[k])
        raise InfeasibleMotionError(
            f"joint {limb.joints[j]} needs {q[k, j]:.3f} rad, outside its limits "
            f"[{limb.lower[j]:.3f}, {limb.upper[j]:.3f}]",
            time_s=when, limb=limb.name,
        )


def rotation_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (T, 3, 3), shape (T, 4)."""
    return np.asarray(Rotation.from_matrix(rot).as_quat())


def quaternion_to_rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (T, 3, 3) of unit quaternions (x, y, z, w), shape (T, 4)."""
    return np.asarray(Rotation.from_quat(quat).as_matrix())


def frame_poses(robot: Robot, q: np.ndarray, frames: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, F, 3) and rotations (T, F, 3, 3) of ``frames`` along ``q`` (T, nq)."""
    model = robot.model
    data = model.createData()
    ids = [robot.frame_id(f) for f in frames]
    pos = np.empty((len(q), len(ids), 3))
    rot = np.empty((len(q), len(ids), 3, 3))
    for i, qi in enumerate(q):
        pin.forwardKinematics(model, data, qi)
        for k, fid in enumerate(ids):
            placement = pin.updateFramePlacement(model, data, fid)
            pos[i, k] = placement.translation
            rot[i, k] = placement.rotation
    return pos, rot
