"""Analytic inverse kinematics of 6-DOF limbs, vectorised over whole trajectories.

The limbs have three intersecting proximal axes (yaw z, roll x, pitch y), a middle pitch joint and
a distal pitch-roll pair (Kajita et al., *Introduction to Humanoid Robotics*, sec. 2.5). Given the
torso pose and the end-effector pose at T samples, :func:`limb_ik` returns the T x 6 joint angles in
closed form; a pose out of reach or outside the joint limits raises
:class:`~h5gym.errors.InfeasibleMotionError` naming the limb and the first offending time.

Frames: world; positions in m, rotations as (3, 3) matrices, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from h5gym.dynamics.robot import Limb, Robot
from h5gym.errors import InfeasibleMotionError

#: Joint-limit tolerance, rad: angles this far past a limit are still accepted (rounding).
LIMIT_TOL_RAD = 1e-9


@dataclass(frozen=True)
class LimbTargets:
    """The part of a limb's IK over a trajectory that does not depend on the torso position.

    The generator re-solves the limbs for many torso paths with the same torso orientation and
    end-effector poses; everything here is computed once, :meth:`solve` does the rest elementwise.

    Attributes:
        limb: the limb.
        distal_rot_t: transposed distal-link orientation R_dᵀ, (T, 3, 3).
        anchor: R_dᵀ (R_t o - p_d), m, (T, 3), with o the proximal joint in the torso frame and
            p_d the distal joint in the world.
        rel0: R_tᵀ R_d, distal-link orientation in the torso frame, (T, 3, 3).
    """

    limb: Limb
    distal_rot_t: np.ndarray
    anchor: np.ndarray
    rel0: np.ndarray

    @classmethod
    def from_poses(
        cls, limb: Limb, torso_rot: np.ndarray, end_pos: np.ndarray, end_rot: np.ndarray
    ) -> LimbTargets:
        """Targets for torso orientations (T, 3, 3) and end-effector poses (T, 3), (T, 3, 3).

        The closed form where the limb meets its assumptions (``limb.ik == "closed_form"``), else
        :class:`~h5gym.dynamics.numeric_ik.NumericLimbTargets` (same interface, solved numerically).
        """
        if limb.ik == "numeric":
            from h5gym.dynamics.numeric_ik import NumericLimbTargets

            return NumericLimbTargets.from_poses(limb, torso_rot, end_pos, end_rot)
        return cls.closed_form_targets(limb, torso_rot, end_pos, end_rot)

    @classmethod
    def closed_form_targets(
        cls, limb: Limb, torso_rot: np.ndarray, end_pos: np.ndarray, end_rot: np.ndarray
    ) -> LimbTargets:
        """The closed form's targets, whatever ``limb.ik`` says (see :meth:`from_poses`)."""
        # An orientation constant over the trajectory (the walk's torso and soles) is computed on
        # one sample and repeated: every sample's product is the same arithmetic, so the same bits.
        n = len(torso_rot)
        torso_rot = _one_if_constant(torso_rot)
        end_rot = _one_if_constant(end_rot)
        distal_rot = end_rot @ limb.end_rotation.T
        distal_pos = end_pos - _repeat(np.einsum("tij,j->ti", distal_rot, limb.end_position), n)
        hip_offset = _repeat(np.einsum("tij,j->ti", torso_rot, limb.root_offset), n)
        distal_rot_t = _repeat(np.swapaxes(distal_rot, -1, -2), n)
        anchor = np.einsum("tij,tj->ti", distal_rot_t, hip_offset - distal_pos)
        rel0 = _repeat(np.swapaxes(torso_rot, -1, -2) @ _repeat(distal_rot, len(torso_rot)), n)
        return cls(limb, distal_rot_t, anchor, rel0)

    def solve(
        self, torso_pos: np.ndarray, t: np.ndarray | None = None, check_limits: bool = True
    ) -> np.ndarray:
        """Joint angles (T, 6) for torso positions (T, 3), m; see :func:`limb_ik`."""
        limb = self.limb
        a, b = limb.upper_length, limb.lower_length
        r = np.einsum("tij,tj->ti", self.distal_rot_t, torso_pos)
        r += self.anchor
        rx, ry, rz = r[:, 0], r[:, 1], r[:, 2]
        c = np.sqrt(rx * rx + ry * ry + rz * rz)
        cos_mid = (c * c - a * a - b * b) / (2.0 * a * b)
        reached = np.abs(cos_mid) <= 1.0
        if not reached.all():
            k = int(np.argmin(reached))
            when = None if t is None else float(t[k])
            rise = float(self.distal_rot_t[k, :, 2] @ r[k])
            raise InfeasibleMotionError(out_of_reach(limb, float(c[k]), rise), time_s=when, limb=limb.name)
        mid = limb.bend * np.arccos(cos_mid)
        # Distal roll on the branch |roll| <= pi/2; then the distal->proximal vector lies in the
        # pitch plane, and the distal pitch is its angle minus the angle of the bent segment pair.
        side = np.where(rz < 0.0, -1.0, 1.0)
        roll = np.arctan2(side * ry, side * rz)
        alpha = np.arctan2(a * np.sin(mid), b + a * np.cos(mid))
        pitch = -np.arctan2(rx, side * np.sqrt(ry * ry + rz * rz)) - alpha
        pitch = _wrap(pitch)  # deep flexion with a > b leaves [-pi, pi)
        # Proximal link orientation in the torso frame: rel0 · Rx(-roll) · Ry(-(mid + pitch)),
        # of which five entries give yaw, roll and pitch; written out elementwise.
        cr, sr = np.cos(roll), np.sin(roll)
        phi = mid + pitch
        cp, sp = np.cos(phi), np.sin(phi)
        m = self.rel0
        b_col0 = (cp, sr * sp, cr * sp)
        b_col1 = (0.0, cr, -sr)
        r01 = m[:, 0, 1] * b_col1[1] + m[:, 0, 2] * b_col1[2]
        r11 = m[:, 1, 1] * b_col1[1] + m[:, 1, 2] * b_col1[2]
        r21 = m[:, 2, 1] * b_col1[1] + m[:, 2, 2] * b_col1[2]
        r20 = m[:, 2, 0] * b_col0[0] + m[:, 2, 1] * b_col0[1] + m[:, 2, 2] * b_col0[2]
        r22 = -m[:, 2, 0] * sp + m[:, 2, 1] * sr * cp + m[:, 2, 2] * cr * cp
        yaw = np.arctan2(-r01, r11)
        hip_roll = np.arctan2(r21, -r01 * np.sin(yaw) + r11 * np.cos(yaw))
        hip_pitch = np.arctan2(-r20, r22)
        q = np.stack([yaw, hip_roll, hip_pitch, mid, pitch, roll], axis=-1)
        # The proximal triple has a second solution of the same rotation, (yaw + π, π - roll,
        # pitch + π); take it where the first leaves the joint limits and the second does not.
        outside = _outside(q, limb)
        if outside.any():
            rows = np.flatnonzero(outside.any(axis=-1))
            other = np.stack(
                [_wrap(yaw[rows] + np.pi), _wrap(np.pi - hip_roll[rows]), _wrap(hip_pitch[rows] + np.pi)],
                axis=-1,
            )
            ok = np.all(
                (other >= limb.lower[:3] - LIMIT_TOL_RAD) & (other <= limb.upper[:3] + LIMIT_TOL_RAD), axis=-1
            )
            q[rows[ok], :3] = other[ok]
            if check_limits:
                check_joint_limits(limb, q, t)
        return q

    def subset(self, index: np.ndarray | slice) -> LimbTargets:
        """The targets of the samples ``index``."""
        return LimbTargets(self.limb, self.distal_rot_t[index], self.anchor[index], self.rel0[index])

    def sample_rows(self) -> list[tuple[float, ...]]:
        """Per sample, R_dᵀ, the anchor and rel0 flattened to 21 floats: :func:`limb_ik_sample`'s input."""
        flat = np.concatenate(
            [self.distal_rot_t.reshape(-1, 9), self.anchor, self.rel0.reshape(-1, 9)], axis=1
        )
        return [tuple(row) for row in flat.tolist()]


def _outside(q: np.ndarray, limb: Limb) -> np.ndarray:
    """Which angles of ``q`` (T, 6) lie outside the limb's joint limits, (T, 6)."""
    return (q < limb.lower - LIMIT_TOL_RAD) | (q > limb.upper + LIMIT_TOL_RAD)


def _one_if_constant(stack: np.ndarray) -> np.ndarray:
    """``stack`` (T, ...) or, when every sample equals the first, its first sample (1, ...)."""
    if len(stack) > 1 and np.array_equal(stack, np.broadcast_to(stack[:1], stack.shape)):
        return stack[:1]
    return stack


def _repeat(x: np.ndarray, n: int) -> np.ndarray:
    """``x`` (T, ...) as it is, or its one sample (1, ...) repeated ``n`` times (a contiguous copy)."""
    if len(x) == n:
        return np.ascontiguousarray(x)
    return np.repeat(x, n, axis=0)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """``angle`` wrapped into [-π, π): mod(angle + π, 2π) - π.

    Where every angle + π already lies in [0, 2π) the modulo returns it unchanged (fmod is exact),
    so it is skipped: the same bits, without numpy's slow float modulo.
    """
    shifted = angle + np.pi
    if len(shifted) and shifted.min() >= 0.0 and shifted.max() < 2.0 * np.pi:
        return shifted - np.pi
    return np.mod(shifted, 2.0 * np.pi) - np.pi


def limb_ik(
    limb: Limb,
    torso_pos: np.ndarray,
    torso_rot: np.ndarray,
    end_pos: np.ndarray,
    end_rot: np.ndarray,
    t: np.ndarray | None = None,
    check_limits: bool = True,
) -> np.ndarray:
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
    return LimbTargets.from_poses(limb, torso_rot, end_pos, end_rot).solve(torso_pos, t, check_limits)


def check_joint_limits(limb: Limb, q: np.ndarray, t: np.ndarray | None = None) -> None:
    """Raise :class:`InfeasibleMotionError` at the first sample where ``q`` (T, 6) leaves the limits."""
    low = q < limb.lower - LIMIT_TOL_RAD
    high = q > limb.upper + LIMIT_TOL_RAD
    bad = (low | high).any(axis=-1)
    if bad.any():
        k = int(np.argmax(bad))
        j = int(np.argmax(low[k] | high[k]))
        when = None if t is None else float(t[k])
        past = limb.lower[j] - q[k, j] if low[k, j] else q[k, j] - limb.upper[j]
        raise InfeasibleMotionError(
            f"joint {limb.joints[j]} needs {q[k, j]:.3f} rad, {past:.2g} rad past its "
            f"{'lower' if low[k, j] else 'upper'} limit (limits [{limb.lower[j]:.3f}, {limb.upper[j]:.3f}])",
            time_s=when,
            limb=limb.name,
        )


def out_of_reach(limb: Limb, distance_m: float, rise_m: float | None = None) -> str:
    """Why an end effector whose distal joint is ``distance_m`` m from the limb's proximal joint is
    out of reach: the distance and by how much it misses the limb's reach (|a - b| to a + b), so
    that a miss smaller than the printed precision still reads as a miss.

    With ``rise_m``, the proximal joint's height above the distal one along the world's vertical
    (r · R_dᵀ e_z, m), it also says how far the torso would have to move straight down or up at that
    sample to bring the distance into the reach: the root of |r + h e_z|² = R² of least |h|
    (R the bound missed), if any vertical move reaches it.
    """
    a, b = limb.upper_length, limb.lower_length
    near, far = abs(a - b), a + b
    bound = far if distance_m > far else near
    miss, side = (distance_m - far, "beyond") if distance_m > far else (near - distance_m, "short of")
    reason = (
        f"end effector {limb.end_effector} out of reach: {distance_m:.4f} m from the proximal joint, "
        f"{_millimetres(miss)} mm {side} the limb's reach of {near:.3f} to {far:.3f} m"
    )
    if rise_m is None:
        return reason
    disc = rise_m * rise_m - distance_m * distance_m + bound * bound
    if not disc >= 0.0:
        return reason
    roots = (-rise_m - math.sqrt(disc), -rise_m + math.sqrt(disc))
    h = min(roots, key=abs)
    way = "higher" if h > 0.0 else "lower"
    return f"{reason}; the torso {_millimetres(abs(h))} mm {way} there would reach it"


def _millimetres(length_m: float) -> str:
    """A length in mm with enough digits that a fraction of a millimetre still shows: 1234, 12, 0.4,
    0.0091."""
    return f"{length_m * 1e3:.0f}" if length_m >= 0.01 else f"{length_m * 1e3:.2g}"


def rotation_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (T, 3, 3), shape (T, 4).

    Markley's method, as SciPy's ``Rotation.from_matrix(rot).as_quat()`` computes it (the same
    arithmetic, so the same quaternions, sign included) without importing SciPy's ``spatial``:
    per sample, the largest of the diagonal and the trace picks the component computed first.
    The matrices must be rotations (orthonormal to rounding).
    """
    m = np.asarray(rot, dtype=float)
    if m.ndim == 3:
        # A stack of one matrix repeated (a constant orientation) is converted once.
        one = _one_if_constant(m)
        if len(one) < len(m):
            return np.repeat(rotation_to_quaternion(one), len(m), axis=0)
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    decision = np.stack([m[..., 0, 0], m[..., 1, 1], m[..., 2, 2], trace], axis=-1)
    choice = np.argmax(decision, axis=-1)
    quat = np.empty((*m.shape[:-2], 4))
    for i in range(3):  # a diagonal entry is the largest: the i-th component first
        rows = choice == i
        if rows.any():
            j, k = (i + 1) % 3, (i + 2) % 3
            sel = m[rows]
            out = np.empty((len(sel), 4))
            out[:, i] = 1.0 - trace[rows] + 2.0 * sel[:, i, i]
            out[:, j] = sel[:, j, i] + sel[:, i, j]
            out[:, k] = sel[:, k, i] + sel[:, i, k]
            out[:, 3] = sel[:, k, j] - sel[:, j, k]
            quat[rows] = out
    rows = choice == 3
    if rows.any():  # the trace is the largest: w first
        sel = m[rows]
        quat[rows] = np.stack(
            [
                sel[:, 2, 1] - sel[:, 1, 2],
                sel[:, 0, 2] - sel[:, 2, 0],
                sel[:, 1, 0] - sel[:, 0, 1],
                1.0 + trace[rows],
            ],
            axis=-1,
        )
    return _normalised(quat)


def _normalised(quat: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) divided by their norm, summed in SciPy's order (x², y², z², w²)."""
    x, y, z, w = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return quat / np.sqrt(x * x + y * y + z * z + w * w)[..., None]


def quaternion_to_rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (T, 3, 3) of quaternions (x, y, z, w), shape (T, 4), normalised first.

    SciPy's ``Rotation.from_quat(quat).as_matrix()`` arithmetic, without importing SciPy's ``spatial``.
    """
    q = _normalised(np.asarray(quat, dtype=float))
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    rows = [
        x2 - y2 - z2 + w2,
        2 * (xy - zw),
        2 * (xz + yw),
        2 * (xy + zw),
        -x2 + y2 - z2 + w2,
        2 * (yz - xw),
        2 * (xz - yw),
        2 * (yz + xw),
        -x2 - y2 + z2 + w2,
    ]
    return np.stack(rows, axis=-1).reshape(*q.shape[:-1], 3, 3)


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


#: The float twins that moved to :mod:`h5gym.dynamics.scalar`, importable here under their old names.
_MOVED_TO_SCALAR = ("limb_ik_sample", "quaternion_product")


def __getattr__(name: str) -> Any:
    """The old names of the float twins (see :mod:`h5gym.dynamics.scalar`)."""
    if name in _MOVED_TO_SCALAR:
        from h5gym.dynamics import scalar

        return getattr(scalar, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
