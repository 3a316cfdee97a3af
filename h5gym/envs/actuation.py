"""Actuation of the H5 environments: servo targets of the plan, feed-forward, torso-offset IK.

- :class:`ServoPlan`: the joint targets of the plan at every physics step (linear interpolation of
  the trajectory's samples), and the feed-forward torques of the plan's inverse dynamics applied
  as a target offset τ_ff / k_p (the same torque from the PD servo).
- :class:`TorsoOffsetIK`: the joint-angle change that moves the torso horizontally by an offset
  while the end effectors of the contact limbs stay at their planned poses (the closed-form limb
  IK of one sample, in floats; every other joint keeps its planned angle), and optionally moves
  single end effectors: a height offset and a tilt of the sole (:class:`FootAdjustment`), and
  rotates the torso about its origin or about the hip joints' midpoint (the upper body's hip
  strategy; :func:`tilt_rotation`, :data:`TILT_PIVOTS`).

World frame, z up; m, s, rad, N·m.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from h5gym.dynamics.kinematics import LimbTargets, quaternion_to_rotation
from h5gym.dynamics.numeric_ik import NumericLimbTargets
from h5gym.dynamics.scalar import limb_ik_sample
from h5gym.envs.commands import FootAdjustment
from h5gym.envs.plan import MotionPlan
from h5gym.errors import H5GymError
from h5gym.sim.playback import JointTargets

#: The points a torso tilt turns the upper body about: ``"torso"``, the torso origin; ``"hips"``,
#: the midpoint of the legs' hip joints (the legs' first joints), which then stays where the plan
#: has it (the torso origin moves by (δR − I)(o − p_hips)).
TILT_PIVOTS = ("torso", "hips")
#: The limbs (robot-file roles) whose first joints are the hips.
LEG_ROLES = ("left_leg", "right_leg")


class ServoPlan:
    """The plan's joint targets at the physics rate, with the feed-forward torques.

    Attributes:
        targets: joint angle and rate targets per physics step (:class:`JointTargets`).
        t: motion time of each physics step, s, (N,) (0 at the first sample).
        torque_ff: feed-forward torques per physics step, N·m, (N, n) (zeros without feed-forward).
    """

    def __init__(self, plan: MotionPlan, physics_hz: float, *, feedforward: bool) -> None:
        self.targets = JointTargets.from_trajectory(plan.traj, plan.robot.joint_names, physics_hz)
        self.t = self.targets.t - self.targets.t[0]
        ff = np.stack(
            [np.interp(self.targets.t, plan.t, plan.torque_ff[:, j]) for j in range(plan.torque_ff.shape[1])],
            axis=1,
        )
        self.torque_ff = ff if feedforward else np.zeros_like(ff)

    def servo_targets(self, kp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per physics step the servo's angle targets (N, n), rad, for stiffnesses ``kp`` (n,), N·m/rad.

        The planned angles plus the offset whose spring torque is the feed-forward torque; also
        that offset alone (N, n), rad.
        """
        offset = np.divide(self.torque_ff, kp, out=np.zeros_like(self.torque_ff), where=kp > 0)
        return self.targets.q + offset, offset


class TorsoOffsetIK:
    """Joint-angle changes that move the torso horizontally with the contact limbs' end effectors fixed.

    The IK limbs of the plan (every limb whose end effector touches the environment at some
    sample) are re-solved at the samples on either side of a time and the changes interpolated;
    a time within 1e-9 of a sample takes that sample alone.

    A torso rotated by δR about its origin (R_t' = δR R_t) changes two parts of the closed form's
    rows (R_dᵀ, anchor = R_dᵀ (R_t o − p_d), rel0 = R_tᵀ R_d; o the limb's root in the torso
    frame): anchor' = anchor + R_dᵀ (δR − I) R_t o and rel0' = R_t'ᵀ R_d = (R_tᵀ δRᵀ R_t) rel0,
    computed per call for the samples it solves (the plan's rows are left as they are). Turned
    about the hips' midpoint p_h instead (``tilt_pivot="hips"``), the torso origin o also moves by
    (δR − I)(o − p_h), vertical part included, so that p_h stays where the plan (and the offset)
    has it.
    """

    def __init__(self, plan: MotionPlan) -> None:
        self.n_joints = len(plan.robot.joint_names)
        self.dt = plan.traj.dt
        self.n_samples = len(plan.t)
        # Per IK limb: its joint columns, its IK's torso-independent part and its planned angles,
        # per sample, as floats; the planned torso positions and sample times.
        self._limbs = [
            (ik.limb, ik.columns.tolist(), _sample_solver(ik.targets), ik.planned.tolist())
            for ik in plan.ik_limbs
        ]
        self._torso: list[list[float]] = plan.torso.tolist()
        self._times: list[float] = plan.t.tolist()
        #: The planned torso orientations R_t, (T, 3, 3), and per IK limb its root in the world
        #: frame relative to the torso origin, R_t o, m, (T, 3): what a torso tilt changes.
        self._torso_rot = quaternion_to_rotation(np.asarray(plan.traj.q[:, 3:7]))
        self._roots = [self._torso_rot @ ik.limb.root_offset for ik in plan.ik_limbs]
        legs = [plan.robot.limb_for(role).root_offset for role in LEG_ROLES]
        #: The hips' midpoint (the legs' first joints) relative to the torso origin, world, m, per
        #: sample, (T, 3) as floats: the pivot of ``tilt_pivot="hips"``.
        self.hips_m: list[list[float]] = (self._torso_rot @ np.mean(legs, axis=0)).tolist()

    @property
    def limb_names(self) -> tuple[str, ...]:
        """The IK limbs, in the order :meth:`correction` takes their adjustments."""
        return tuple(limb.name for limb, *_ in self._limbs)

    def correction(
        self,
        time_s: float,
        offset: Sequence[float] | npt.NDArray[np.float64],
        feet: Mapping[str, FootAdjustment] | None = None,
        *,
        torso_tilt_rad: Sequence[float] | npt.NDArray[np.float64] | None = None,
        tilt_pivot: str = "torso",
    ) -> np.ndarray:
        """Joint-angle change (n,), rad, that moves the torso by ``offset`` (world x, y, m) at ``time_s``.

        ``feet`` moves single end effectors by limb name (:class:`FootAdjustment`): a limb's IK
        is solved with its end effector moved by (``x_m``, ``y_m``, ``height_m``) (the torso
        moved the other way for that limb alone), and its tilts are added to its two distal
        joints. ``torso_tilt_rad`` (pitch about world y, roll about world x, rad; None or zeros:
        none) rotates the torso by :func:`tilt_rotation` about ``tilt_pivot``
        (:data:`TILT_PIVOTS`: its origin, or the hips' midpoint, which the offset alone then
        moves); the joints of the limbs that are not re-solved keep their planned angles, so they
        turn with it.

        Raises:
            InfeasibleMotionError: an end effector is out of reach (names the limb and the time).
            H5GymError: a torso tilt with a limb solved by the numeric IK (which takes the
                plan's torso orientation); a ``tilt_pivot`` not in :data:`TILT_PIVOTS`.
        """
        dx, dy = float(offset[0]), float(offset[1])
        tilt = (0.0, 0.0) if torso_tilt_rad is None else (float(torso_tilt_rad[0]), float(torso_tilt_rad[1]))
        tilted = tilt != (0.0, 0.0)
        if dx == 0.0 and dy == 0.0 and not feet and not tilted:
            return np.zeros(self.n_joints)
        out = [0.0] * self.n_joints  # a list, one array at the end: numpy's calls cost more here
        feet = feet or {}
        samples, weights = self._samples(time_s)
        # δR, and per sample δR in the planned torso frame transposed: R_tᵀ δRᵀ R_t (rel0' = it · rel0).
        delta: np.ndarray | None = None
        turns: dict[int, np.ndarray] = {}
        # Per sample the torso origin's move about the hips, (δR − I)(o − p_h), m (none about o).
        moves: dict[int, tuple[float, float, float]] = {}
        if tilt_pivot not in TILT_PIVOTS:
            raise H5GymError(
                f"torso tilt: tilt_pivot must be one of {', '.join(TILT_PIVOTS)}, got {tilt_pivot!r}"
            )
        if tilted:
            delta = tilt_rotation(*tilt)
            turns = {k: self._torso_rot[k].T @ delta.T @ self._torso_rot[k] for k in samples}
            if tilt_pivot == "hips":
                for k in samples:
                    hips = self.hips_m[k]
                    turned = (delta @ np.array(hips)).tolist()
                    moves[k] = (hips[0] - turned[0], hips[1] - turned[1], hips[2] - turned[2])
        for (limb, columns, rows, planned), roots in zip(self._limbs, self._roots, strict=True):
            foot = feet.get(limb.name)
            fx, fy, fz = (foot.x_m, foot.y_m, foot.height_m) if foot is not None else (0.0, 0.0, 0.0)
            change = [0.0] * 6
            for k, w in zip(samples, weights, strict=True):
                x, y, z = self._torso[k]
                if moves:
                    mx, my, mz = moves[k]
                    x, y, z = x + mx, y + my, z + mz
                if isinstance(rows, NumericLimbTargets):  # warm-started at the planned angles
                    if tilted:
                        raise H5GymError(
                            f"torso tilt: limb {limb.name!r} uses the numeric IK, which keeps the "
                            "plan's torso orientation (hip strategy off: hip_gain 0)"
                        )
                    angles = tuple(
                        rows.solve_sample(k, (x + dx - fx, y + dy - fy, z - fz), np.array(planned[k]))
                    )
                else:
                    row = rows[k] if delta is None else _tilted_row(rows[k], roots[k], delta, turns[k])
                    angles = limb_ik_sample(limb, row, (x + dx - fx, y + dy - fy, z - fz), self._times[k])
                for j, (solved, before) in enumerate(zip(angles, planned[k], strict=True)):
                    change[j] += w * (solved - before)
            if foot is not None:
                change[4] += foot.pitch_rad
                change[5] += foot.roll_rad
            for column, value in zip(columns, change, strict=True):
                out[column] = value
        return np.array(out)

    def _samples(self, time_s: float) -> tuple[tuple[int, ...], tuple[float, ...]]:
        """The samples on either side of ``time_s`` and their interpolation weights (one sample
        within 1e-9 of it)."""
        f = time_s / self.dt
        i = min(round(f), self.n_samples - 1)
        if abs(f - i) <= 1e-9:
            return (i,), (1.0,)
        i = min(int(f), self.n_samples - 2)
        return (i, i + 1), (i + 1.0 - f, f - i)


def tilt_rotation(pitch_rad: float, roll_rad: float) -> np.ndarray:
    """δR = R_y(pitch) R_x(roll), (3, 3): the torso tilt of
    :attr:`~h5gym.controllers.base.Command.torso_tilt_rad` (world axes; positive pitch turns +z
    towards +x, positive roll turns +z towards −y)."""
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    return np.array([[cp, sp * sr, sp * cr], [0.0, cr, -sr], [-sp, cp * sr, cp * cr]])


def _tilted_row(row: Sequence[float], root: np.ndarray, delta: np.ndarray, turn: np.ndarray) -> list[float]:
    """A closed-form row (R_dᵀ, anchor, rel0) for the torso turned by ``delta`` about its origin:
    ``root`` = R_t o (m, (3,)), ``turn`` = R_tᵀ δRᵀ R_t (see :class:`TorsoOffsetIK`)."""
    r = np.asarray(row)
    distal_t = r[:9].reshape(3, 3)
    anchor = r[9:12] + distal_t @ (delta @ root - root)
    rel0 = turn @ r[12:].reshape(3, 3)
    return [*row[:9], *anchor.tolist(), *rel0.ravel().tolist()]


def _sample_solver(targets: LimbTargets) -> list[tuple[float, ...]] | NumericLimbTargets:
    """What :meth:`TorsoOffsetIK.correction` solves one sample with: the closed form's rows
    (:func:`limb_ik_sample`), or the numeric targets themselves."""
    return targets if isinstance(targets, NumericLimbTargets) else targets.sample_rows()


@dataclass(frozen=True)
class UpperBody:
    """What a torso tilt turns: every body but those of the IK limbs (the upper body), at a posture.

    Attributes:
        mass_kg: the whole robot's mass m, kg.
        inertia_kgm2: the upper body's moment of inertia about the lines through the tilt's pivot
            (the torso origin or the hips' midpoint, :data:`TILT_PIVOTS`) along the world y and x
            axes (pitch, roll), kg·m².
        cog_lever_m: the horizontal COG shift per radian of tilt, m_u h / m, m/rad (m_u the upper
            body's mass, h the height of its COM above the pivot).
    """

    mass_kg: float
    inertia_kgm2: tuple[float, float]
    cog_lever_m: float

    @classmethod
    def of_plan(cls, plan: MotionPlan, sample: int = 0, *, pivot: str = "torso") -> UpperBody:
        """The upper body of ``plan`` at its sample ``sample`` (Pinocchio's inertias), turning
        about ``pivot``."""
        if pivot not in TILT_PIVOTS:
            raise H5GymError(f"upper body: pivot must be one of {', '.join(TILT_PIVOTS)}, got {pivot!r}")
        model = plan.robot.model
        data = model.createData()
        q = np.concatenate([plan.traj.q[sample, :7], plan.joints[sample]])
        pin.forwardKinematics(model, data, q)
        limb_joints = {model.getJointId(name) for ik in plan.ik_limbs for name in ik.limb.joints}
        body = pin.Inertia.Zero()
        for j in range(1, model.njoints):
            if not limb_joints.intersection(model.supports[j]):
                body += data.oMi[j].act(model.inertias[j])
        if pivot == "hips":
            hips = [model.getJointId(plan.robot.limb_for(role).joints[0]) for role in LEG_ROLES]
            point = np.mean([data.oMi[j].translation for j in hips], axis=0)
        else:
            point = q[:3]
        c = np.asarray(body.lever) - point  # its COM from the pivot, world, m
        about = np.asarray(body.inertia) + body.mass * (float(c @ c) * np.eye(3) - np.outer(c, c))
        mass = plan.robot.mass
        return cls(mass, (float(about[1, 1]), float(about[0, 0])), float(body.mass * c[2] / mass))
