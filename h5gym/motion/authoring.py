"""Building blocks for motion plugins: smooth (C2) keyframe paths, swing arcs, WBT assembly.

Every path here has continuous accelerations, so the multibody ZMP of a motion built from them is
continuous too. Times in s, positions in m, angles in rad, world frame (z up).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from h5gym.dynamics.blend import smoothstep
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.support import candidate_planes
from h5gym.dynamics.wbt import EndEffectorTrajectory, WholeBodyTrajectory
from h5gym.errors import MotionSpecError


def bump(tau: np.ndarray) -> np.ndarray:
    """Swing-height profile 64 τ³ (1 - τ)³ on [0, 1]: 1 at τ = 0.5, C2 zero at the ends."""
    tau = np.clip(tau, 0.0, 1.0)
    return 64.0 * tau**3 * (1.0 - tau) ** 3


def keyframes(t: np.ndarray, times: Sequence[float], values: ArrayLike) -> np.ndarray:
    """Path through ``values`` (K, ...) at ``times`` (K,), at rest at each keyframe, sampled at t.

    Between consecutive keyframes the path blends with :func:`smoothstep`; before the first and after
    the last it holds. Shape (T, ...).
    """
    vals = np.asarray(values, dtype=float)
    times_arr = np.asarray(times, dtype=float)
    if len(times_arr) != len(vals) or np.any(np.diff(times_arr) < 0):
        raise ValueError("keyframes: times must be non-decreasing, one per value")
    k = np.clip(np.searchsorted(times_arr, t, side="right") - 1, 0, len(times_arr) - 1)
    k1 = np.minimum(k + 1, len(times_arr) - 1)
    span = times_arr[k1] - times_arr[k]
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(span > 0, (t - times_arr[k]) / span, 1.0)
    s = smoothstep(tau).reshape((-1,) + (1,) * (vals.ndim - 1))
    return vals[k] + s * (vals[k1] - vals[k])


def time_grid(duration_s: float, dt: float) -> np.ndarray:
    """Uniform grid 0, Δt, ..., covering ``duration_s`` (T,)."""
    return np.arange(round(duration_s / dt) + 1) * dt


def rot_z(yaw: np.ndarray) -> np.ndarray:
    """Rotations about z by ``yaw`` (T,) rad, (T, 3, 3)."""
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros((len(yaw), 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -s, s, c, 1.0
    return out


def rot_y(pitch: np.ndarray) -> np.ndarray:
    """Rotations about y by ``pitch`` (T,) rad, (T, 3, 3)."""
    c, s = np.cos(pitch), np.sin(pitch)
    out = np.zeros((len(pitch), 3, 3))
    out[:, 0, 0], out[:, 0, 2], out[:, 2, 0], out[:, 2, 2], out[:, 1, 1] = c, s, -s, c, 1.0
    return out


def flat(position: np.ndarray, rotation: np.ndarray | None = None) -> EndEffectorTrajectory:
    """End-effector path with positions (T, 3) and the given (or upright) orientation."""
    rot = np.broadcast_to(np.eye(3), (len(position), 3, 3)).copy() if rotation is None else rotation
    return EndEffectorTrajectory(position=np.asarray(position, dtype=float), rotation=rot)


def joint_array(robot: Robot, t: np.ndarray, angles: Mapping[str, float | np.ndarray]) -> np.ndarray:
    """Joint angles (T, n) in ``robot.joint_names`` order: the robot's standing angles, then ``angles``."""
    names = robot.joint_names
    out = np.zeros((len(t), len(names)))
    for source in (robot.standing_joints, angles):
        for name, value in source.items():
            if name not in names:
                raise ValueError(f"robot {robot.name} has no joint {name!r}")
            out[:, names.index(name)] = value
    return out


def assemble(
    robot: Robot,
    t: np.ndarray,
    *,
    torso_pos: np.ndarray,
    torso_rot: np.ndarray | None = None,
    end_effectors: Mapping[str, EndEffectorTrajectory],
    contacts: Mapping[str, np.ndarray],
    zmp_ref: np.ndarray,
    support_normal: np.ndarray | None = None,
    joints: Mapping[str, float | np.ndarray] | None = None,
    name: str = "motion",
    meta: Mapping[str, object] | None = None,
) -> WholeBodyTrajectory:
    """A validated :class:`WholeBodyTrajectory` from its parts (orientation and normal default upright)."""
    n = len(t)
    wbt = WholeBodyTrajectory(
        robot=robot,
        t=t,
        torso_pos=np.asarray(torso_pos, dtype=float),
        torso_rot=np.broadcast_to(np.eye(3), (n, 3, 3)).copy() if torso_rot is None else torso_rot,
        joints=joint_array(robot, t, joints or {}),
        end_effectors=dict(end_effectors),
        contacts={k: np.asarray(v, dtype=bool) for k, v in contacts.items()},
        zmp_ref=np.asarray(zmp_ref, dtype=float),
        support_normal=(
            np.tile([0.0, 0.0, 1.0], (n, 1))
            if support_normal is None
            else np.asarray(support_normal, dtype=float)
        ),
        name=name,
        meta=dict(meta or {}),
    )
    wbt.validate()
    return wbt


def arms_down(robot: Robot) -> dict[str, float]:
    """Joint angles, rad, by joint name, of arms hanging slightly away from the body, elbows a little bent.

    For the limbs ``left_arm`` and ``right_arm`` when the robot has them: shoulder roll ±0.12 rad
    (outwards), middle (elbow) joint 0.3 rad in its flexing direction.
    """
    out: dict[str, float] = {}
    for side, sign in (("left_arm", 1.0), ("right_arm", -1.0)):
        if side in robot.limbs:
            joints = robot.limbs[side].joints
            out[joints[1]] = sign * 0.12
            out[joints[3]] = robot.limbs[side].bend * 0.3
    return out


def contact_plane(
    robot: Robot, poses: Mapping[str, tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray]:
    """The support plane spanned by contact patches: a point on it (m, (3,)) and its unit normal (3,).

    ``poses`` gives each contact's frame position (3,), m, and rotation (3, 3), world frame. The plane
    is the one :func:`h5gym.dynamics.support.candidate_planes` spans with all of them: the patches'
    own plane when they are coplanar (two feet on the floor), else the plane through the patch
    centres (for two centres, the plane through their line closest to horizontal): the slanted
    plane of the enhanced ZMP (paper, section 3.4). The normal points up.

    Raises:
        ValueError: the contacts span no plane that can carry the weight (a vertical plane).
    """
    corners = {
        name: robot.contacts[name].corners(np.asarray(pos), np.asarray(rot))
        for name, (pos, rot) in poses.items()
    }
    planes = [plane for plane in candidate_planes(corners) if set(plane.contacts) == set(corners)]
    if not planes:
        raise ValueError(f"contacts {', '.join(corners)} span no plane that can carry the weight")
    return planes[0].origin, planes[0].normal


def plane_height(xy: np.ndarray, origin: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Height z, m, (T,), above points xy (T, 2) of the plane through ``origin`` (3,) with ``normal`` (3,)."""
    return origin[2] - ((xy - origin[:2]) @ normal[:2]) / normal[2]


def blend_normals(start: np.ndarray, end: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Unit vectors (T, 3) turning from ``start`` (3,) to ``end`` (3,) as ``weight`` (T,) goes from 0 to 1.

    The normalised linear blend; with a C2 weight (:func:`keyframes`, :func:`smoothstep`) the normal is C2.
    """
    n = (1.0 - weight)[:, None] * start + weight[:, None] * end
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def check_step_width(robot: Robot, width_m: float, field: str = "params.step_width") -> None:
    """Raise :class:`~h5gym.errors.MotionSpecError` on ``field`` when soles side by side, their
    centres ``width_m`` m apart, would overlap (closer than the mean of the two soles' widths, m)."""
    legs = (robot.limb_for("left_leg"), robot.limb_for("right_leg"))
    soles = 0.5 * sum(float(robot.contacts[leg.end_effector].size[1]) for leg in legs)
    if width_m < soles:
        raise MotionSpecError(
            f"{width_m:.3f} m puts the soles ({soles:.3f} m wide) into each other; "
            f"use at least {soles:.3f} m",
            field=field,
        )
