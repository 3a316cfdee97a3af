"""Building blocks for motion plugins: smooth (C2) keyframe paths, swing arcs, WBT assembly.

Every path here has continuous accelerations, so the multibody ZMP of a motion built from them is
continuous too. Times in s, positions in m, angles in rad, world frame (z up).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.wbt import EndEffectorTrajectory, WholeBodyTrajectory


def smoothstep(tau: np.ndarray) -> np.ndarray:
    """Quintic blend 10τ³ - 15τ⁴ + 6τ⁵ on [0, 1] (zero velocity and acceleration at both ends)."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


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


def assemble(robot: Robot, t: np.ndarray, *, torso_pos: np.ndarray, torso_rot: np.ndarray | None = None,
             end_effectors: Mapping[str, EndEffectorTrajectory], contacts: Mapping[str, np.ndarray],
             zmp_ref: np.ndarray, support_normal: np.ndarray | None = None,
             joints: Mapping[str, float | np.ndarray] | None = None, name: str = "motion",
             meta: Mapping[str, object] | None = None) -> WholeBodyTrajectory:
    """A validated :class:`WholeBodyTrajectory` from its parts (orientation and normal default upright)."""
    n = len(t)
    wbt = WholeBodyTrajectory(
        robot=robot, t=t, torso_pos=np.asarray(torso_pos, dtype=float),
        torso_rot=np.broadcast_to(np.eye(3), (n, 3, 3)).copy() if torso_rot is None else torso_rot,
        joints=joint_array(robot, t, joints or {}), end_effectors=dict(end_effectors),
        contacts={k: np.asarray(v, dtype=bool) for k, v in contacts.items()},
        zmp_ref=np.asarray(zmp_ref, dtype=float),
        support_normal=(np.tile([0.0, 0.0, 1.0], (n, 1)) if support_normal is None
                        else np.asarray(support_normal, dtype=float)),
        name=name, meta=dict(meta or {}),
    )
    wbt.validate()
    return wbt
