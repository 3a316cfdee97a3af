"""Actuation of the H5 environments: servo targets of the plan, feed-forward, torso-offset IK.

- :class:`ServoPlan`: the joint targets of the plan at every physics step (linear interpolation of
  the trajectory's samples), and the feed-forward torques of the plan's inverse dynamics applied
  as a target offset τ_ff / k_p (the same torque from the PD servo).
- :class:`TorsoOffsetIK`: the joint-angle change that moves the torso horizontally by an offset
  while the end effectors of the contact limbs stay at their planned poses (the closed-form limb
  IK of one sample, in floats; every other joint keeps its planned angle), and optionally moves
  single end effectors: a height offset and a tilt of the sole (:class:`FootAdjustment`).

World frame, z up; m, s, rad, N·m.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from h5gym.dynamics.kinematics import LimbTargets
from h5gym.dynamics.numeric_ik import NumericLimbTargets
from h5gym.dynamics.scalar import limb_ik_sample
from h5gym.envs.commands import FootAdjustment
from h5gym.envs.plan import MotionPlan
from h5gym.sim.playback import JointTargets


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
    """

    def __init__(self, plan: MotionPlan) -> None:
        self.n_joints = len(plan.robot.joint_names)
        self.dt = plan.traj.dt
        self.n_samples = len(plan.t)
        # Per IK limb: its joint columns, its IK's torso-independent part and its planned angles,
        # per sample, as floats; the planned torso positions and sample times.
        self._limbs = [
            (ik.limb, ik.columns, _sample_solver(ik.targets), ik.planned.tolist()) for ik in plan.ik_limbs
        ]
        self._torso: list[list[float]] = plan.torso.tolist()
        self._times: list[float] = plan.t.tolist()

    @property
    def limb_names(self) -> tuple[str, ...]:
        """The IK limbs, in the order :meth:`correction` takes their adjustments."""
        return tuple(limb.name for limb, *_ in self._limbs)

    def correction(
        self,
        time_s: float,
        offset: Sequence[float] | npt.NDArray[np.float64],
        feet: Mapping[str, FootAdjustment] | None = None,
    ) -> np.ndarray:
        """Joint-angle change (n,), rad, that moves the torso by ``offset`` (world x, y, m) at ``time_s``.

        ``feet`` moves single end effectors by limb name (:class:`FootAdjustment`): a limb's IK
        is solved with its end effector moved by (``x_m``, ``y_m``, ``height_m``) (the torso
        moved the other way for that limb alone), and its tilts are added to its two distal
        joints.

        Raises:
            InfeasibleMotionError: an end effector is out of reach (names the limb and the time).
        """
        out = np.zeros(self.n_joints)
        dx, dy = float(offset[0]), float(offset[1])
        if dx == 0.0 and dy == 0.0 and not feet:
            return out
        feet = feet or {}
        samples, weights = self._samples(time_s)
        for limb, columns, rows, planned in self._limbs:
            foot = feet.get(limb.name)
            fx, fy, fz = (foot.x_m, foot.y_m, foot.height_m) if foot is not None else (0.0, 0.0, 0.0)
            change = [0.0] * 6
            for k, w in zip(samples, weights, strict=True):
                x, y, z = self._torso[k]
                if isinstance(rows, NumericLimbTargets):  # warm-started at the planned angles
                    angles = tuple(
                        rows.solve_sample(k, (x + dx - fx, y + dy - fy, z - fz), np.array(planned[k]))
                    )
                else:
                    angles = limb_ik_sample(limb, rows[k], (x + dx - fx, y + dy - fy, z - fz), self._times[k])
                for j, (solved, before) in enumerate(zip(angles, planned[k], strict=True)):
                    change[j] += w * (solved - before)
            if foot is not None:
                change[4] += foot.pitch_rad
                change[5] += foot.roll_rad
            out[columns] = change
        return out

    def _samples(self, time_s: float) -> tuple[tuple[int, ...], tuple[float, ...]]:
        """The samples on either side of ``time_s`` and their interpolation weights (one sample
        within 1e-9 of it)."""
        f = time_s / self.dt
        i = min(round(f), self.n_samples - 1)
        if abs(f - i) <= 1e-9:
            return (i,), (1.0,)
        i = min(int(f), self.n_samples - 2)
        return (i, i + 1), (i + 1.0 - f, f - i)


def _sample_solver(targets: LimbTargets) -> list[tuple[float, ...]] | NumericLimbTargets:
    """What :meth:`TorsoOffsetIK.correction` solves one sample with: the closed form's rows
    (:func:`limb_ik_sample`), or the numeric targets themselves."""
    return targets if isinstance(targets, NumericLimbTargets) else targets.sample_rows()
