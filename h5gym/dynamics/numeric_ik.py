"""Numeric inverse kinematics of 6-DOF limbs over whole trajectories: damped least squares.

For limbs whose geometry breaks the closed form's assumptions (Unitree G1's hips are pitch-roll-yaw
with offsets between the axes, for example). The chain is the Pinocchio model's: each joint's
placement in its parent joint frame, its axis and limits (:class:`~h5gym.dynamics.robot.Limb`);
the forward kinematics and the geometric Jacobian of all T samples are evaluated at once in numpy,
and every sample takes the damped least-squares (Levenberg-Marquardt) step

    Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e,    λ = ``DAMPING`` · |e|,

with e = (p* - p, log(R* Rᵀ)) the end effector's pose error in the world (m, rad); the damping
vanishes with the error, so the last steps are Gauss-Newton steps and converge quadratically. The
iteration starts from the previous solution of the same targets (the generator re-solves the limbs
for many torso paths) or else from the limb's standing angles (:attr:`Limb.q_start`), which picks
the branch (knee bent forward). A sample that does not converge is out of reach; a solution outside
the joint limits is infeasible: both raise :class:`~h5gym.errors.InfeasibleMotionError`, naming the
limb and the first offending time.

Frames: world; positions in m, rotations as (3, 3) matrices, angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from h5gym.dynamics.kinematics import LimbTargets, check_joint_limits, rotation_to_quaternion
from h5gym.dynamics.robot import Limb
from h5gym.errors import InfeasibleMotionError

#: Pose error at which a sample has converged: position, m, and rotation, rad.
TOL = 1e-10
#: Damping per unit of pose error (λ = DAMPING · |e|), dimensionless.
DAMPING = 0.05
#: Largest joint step of one iteration, rad (keeps far starts from jumping branches).
MAX_STEP_RAD = 0.3
#: Iterations before a sample counts as out of reach.
MAX_ITER = 100


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (T, 3, 3) by ``angle`` (T,), rad, about the unit ``axis`` (3,) (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def _log3(rot: np.ndarray) -> np.ndarray:
    """Rotation vectors (T, 3), rad, of rotations (T, 3, 3): axis times angle in [0, π]."""
    quat = rotation_to_quaternion(rot)
    quat *= np.where(quat[:, 3:] < 0.0, -1.0, 1.0)
    sin_half = np.linalg.norm(quat[:, :3], axis=1)
    angle = 2.0 * np.arctan2(sin_half, quat[:, 3])
    # angle / sin(angle / 2) -> 2 as the angle -> 0.
    scale = np.where(sin_half > 1e-12, angle / np.maximum(sin_half, 1e-300), 2.0)
    return quat[:, :3] * scale[:, None]


def chain_fk(
    limb: Limb, torso_pos: np.ndarray, torso_rot: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Forward kinematics of ``limb`` at T samples.

    Args:
        limb: the limb.
        torso_pos: torso origin, world, m, (T, 3).
        torso_rot: torso orientation, world, (T, 3, 3).
        q: the limb's joint angles, rad, (T, 6).

    Returns:
        End-effector position (T, 3), m, and rotation (T, 3, 3); joint origins (T, 6, 3), m, and
        axes (T, 6, 3), world.
    """
    rot = torso_rot
    pos = torso_pos
    origins = np.empty((len(q), 6, 3))
    axes = np.empty((len(q), 6, 3))
    for k in range(6):
        pos = pos + np.einsum("tij,j->ti", rot, limb.placement_translation[k])
        rot = rot @ limb.placement_rotation[k]
        origins[:, k] = pos
        axes[:, k] = rot @ limb.axes[k]
        rot = rot @ _axis_rotation(limb.axes[k], q[:, k])
    end_pos = pos + np.einsum("tij,j->ti", rot, limb.end_position)
    return end_pos, rot @ limb.end_rotation, origins, axes


def numeric_limb_ik(
    limb: Limb,
    torso_pos: np.ndarray,
    torso_rot: np.ndarray,
    end_pos: np.ndarray,
    end_rot: np.ndarray,
    q0: np.ndarray | None = None,
    t: np.ndarray | None = None,
    check_limits: bool = True,
) -> np.ndarray:
    """Joint angles (T, 6) that put ``limb``'s end effector at (end_pos, end_rot), by damped least squares.

    Args:
        limb: the limb.
        torso_pos: torso origin, world, m, (T, 3).
        torso_rot: torso orientation, world, (T, 3, 3).
        end_pos: end-effector frame origin, world, m, (T, 3).
        end_rot: end-effector frame orientation, world, (T, 3, 3).
        q0: starting angles, rad, (T, 6) (default: :attr:`Limb.q_start` at every sample).
        t: sample times, s, (T,), used only to say when a pose is infeasible.
        check_limits: raise if a solution leaves the joint limits.

    Raises:
        InfeasibleMotionError: a pose is out of reach (no convergence) or needs angles beyond the
            joint limits.
    """
    n = len(torso_pos)
    q = np.tile(limb.q_start, (n, 1)) if q0 is None else np.array(q0, dtype=float)
    todo = np.arange(n)
    err_norm = np.zeros(n)
    for _ in range(MAX_ITER):
        p, r, origins, axes = chain_fk(limb, torso_pos[todo], torso_rot[todo], q[todo])
        e = np.empty((len(todo), 6))
        e[:, :3] = end_pos[todo] - p
        e[:, 3:] = _log3(end_rot[todo] @ np.swapaxes(r, -1, -2))
        norm = np.abs(e).max(axis=1)
        err_norm[todo] = norm
        active = norm > TOL
        if not active.any():
            break
        todo, e, norm = todo[active], e[active], norm[active]
        origins, axes, p = origins[active], axes[active], p[active]
        jac = np.empty((len(todo), 6, 6))
        jac[:, :3, :] = np.swapaxes(np.cross(axes, p[:, None, :] - origins), -1, -2)
        jac[:, 3:, :] = np.swapaxes(axes, -1, -2)
        lam2 = (DAMPING * np.linalg.norm(e, axis=1)) ** 2
        jjt = jac @ np.swapaxes(jac, -1, -2) + lam2[:, None, None] * np.eye(6)
        step = np.einsum("tji,tj->ti", jac, np.linalg.solve(jjt, e[:, :, None])[:, :, 0])
        scale = np.minimum(1.0, MAX_STEP_RAD / np.maximum(np.abs(step).max(axis=1), 1e-300))
        q[todo] += scale[:, None] * step
    else:
        p, r, _, _ = chain_fk(limb, torso_pos[todo], torso_rot[todo], q[todo])
        pos_err = np.linalg.norm(end_pos[todo] - p, axis=1)
        rot_err = np.linalg.norm(_log3(end_rot[todo] @ np.swapaxes(r, -1, -2)), axis=1)
        bad = (pos_err > TOL) | (rot_err > TOL)
        if bad.any():
            k = int(todo[np.argmax(bad)])
            i = int(np.argmax(bad))
            raise InfeasibleMotionError(
                f"end effector {limb.end_effector} out of reach: the numeric IK stops "
                f"{pos_err[i] * 1e3:.1f} mm and {np.degrees(rot_err[i]):.2f}° from the pose",
                time_s=None if t is None else float(t[k]),
                limb=limb.name,
            )
    if check_limits:
        check_joint_limits(limb, q, t)
    return q


@dataclass(frozen=True)
class NumericLimbTargets(LimbTargets):
    """:class:`LimbTargets` of a limb solved numerically: the poses, and the last solution as warm start.

    The inherited fields are computed as for the closed form (they hold for any chain); the
    numeric solve uses the poses below.

    Attributes:
        torso_rot: torso orientation, world, (T, 3, 3).
        end_pos: end-effector frame origin, world, m, (T, 3).
        end_rot: end-effector frame orientation, world, (T, 3, 3).
        warm: the last solution, rad, (T, 6) (empty until the first solve); replaced by each solve.
    """

    torso_rot: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    end_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    end_rot: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    warm: list[np.ndarray] = field(default_factory=list, repr=False, compare=False)

    @classmethod
    def from_poses(
        cls, limb: Limb, torso_rot: np.ndarray, end_pos: np.ndarray, end_rot: np.ndarray
    ) -> NumericLimbTargets:
        """Targets for torso orientations (T, 3, 3) and end-effector poses (T, 3), (T, 3, 3)."""
        base = LimbTargets.closed_form_targets(limb, torso_rot, end_pos, end_rot)
        return cls(
            limb,
            base.distal_rot_t,
            base.anchor,
            base.rel0,
            np.asarray(torso_rot, dtype=float),
            np.asarray(end_pos, dtype=float),
            np.asarray(end_rot, dtype=float),
        )

    def solve(
        self, torso_pos: np.ndarray, t: np.ndarray | None = None, check_limits: bool = True
    ) -> np.ndarray:
        """Joint angles (T, 6) for torso positions (T, 3), m; see :func:`numeric_limb_ik`."""
        q0 = self.warm[0] if self.warm else None
        q = numeric_limb_ik(
            self.limb, torso_pos, self.torso_rot, self.end_pos, self.end_rot, q0, t, check_limits=False
        )
        self.warm[:] = [q.copy()]
        if check_limits:
            check_joint_limits(self.limb, q, t)
        return q

    def subset(self, index: np.ndarray | slice) -> NumericLimbTargets:
        """The targets of the samples ``index`` (the warm start follows them)."""
        out = NumericLimbTargets(
            self.limb,
            self.distal_rot_t[index],
            self.anchor[index],
            self.rel0[index],
            self.torso_rot[index],
            self.end_pos[index],
            self.end_rot[index],
        )
        if self.warm:
            out.warm.append(self.warm[0][index].copy())
        return out

    def solve_sample(self, k: int, torso_pos: tuple[float, float, float], start: np.ndarray) -> np.ndarray:
        """Joint angles (6,), rad, of sample ``k`` for one torso position (3,), m, starting at ``start``
        (6,) (e.g. the planned angles); no limit check.

        Raises:
            InfeasibleMotionError: the end effector is out of reach from that torso position.
        """
        sel = slice(k, k + 1)
        return numeric_limb_ik(
            self.limb,
            np.asarray(torso_pos, dtype=float)[None],
            self.torso_rot[sel],
            self.end_pos[sel],
            self.end_rot[sel],
            np.asarray(start, dtype=float)[None],
            check_limits=False,
        )[0]
