"""Straight walking (the paper's section 5.1): a statically stable walk and its desired ZMP.

The robot stands, shifts its weight onto the right foot and walks ``steps`` steps, each putting the
swing foot ``step_length`` ahead of the other foot, then closes with the trailing foot and comes to
rest: it advances ``steps * step_length``. The desired ZMP rests at each support sole's centre during
single support and moves from sole to sole during the double-support transfers (C2 blends). The
input torso path is statically balanced: the COG lies over the desired ZMP at every sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
from pydantic import Field

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.equilibrium.static import static_balance
from h5gym.errors import H5GymError
from h5gym.motion.authoring import (
    arms_down,
    assemble,
    bump,
    check_step_width,
    flat,
    keyframes,
    smoothstep,
    time_grid,
)
from h5gym.motion.plugin import Foothold, MotionParams, MotionPlugin
from h5gym.scene import Scene


class WalkParams(MotionParams):
    """Parameters of a straight walk."""

    steps: int = Field(6, ge=1, le=100, description="number of forward steps (a closing step follows)")
    step_length: float = Field(
        0.15, ge=0.0, le=0.32, description="how far each step puts the swing foot ahead of the other, m"
    )
    step_width: float = Field(0.18, gt=0.0, le=0.3, description="lateral distance between the soles, m")
    step_time: float = Field(1.0, ge=0.2, le=10.0, description="duration of one step, s")
    step_height: float = Field(0.04, ge=0.0, le=0.22, description="swing foot clearance, m")
    double_support_ratio: float = Field(
        0.2, gt=0.0, lt=1.0, description="fraction of each step with both feet on the floor"
    )
    settle_time: float = Field(1.0, ge=0.1, le=10.0, description="standing still at start and end, s")
    torso_height: float | None = Field(
        None, gt=0.0, description="torso height above the floor, m (default: robot's)"
    )


class Walk(MotionPlugin):
    """Straight walking on flat ground."""

    name = "walk"
    Params = WalkParams
    pose_params = ("step_length", "step_width", "step_height", "torso_height")

    def build(self, params: MotionParams, robot: Robot, scene: Scene, dt: float) -> WholeBodyTrajectory:
        check_step_width(robot, cast(WalkParams, params).step_width)
        return self.with_footholds(params, robot, scene, dt, self.footholds(params, robot, scene))

    def footholds(self, params: MotionParams, robot: Robot, scene: Scene) -> tuple[Foothold, ...]:
        """The steps: the left foot first, each ``step_length`` ahead of the other foot, then the
        closing step; sole centres at ±``step_width``/2."""
        p = cast(WalkParams, params)
        left, right = robot.limb_for("left_leg").name, robot.limb_for("right_leg").name
        ds = p.double_support_ratio * p.step_time
        out = []
        for k in range(1, p.steps + 2):  # the last step closes the feet
            swing = left if k % 2 == 1 else right
            start = p.settle_time + (k - 1) * p.step_time
            y = 0.5 * p.step_width if swing == left else -0.5 * p.step_width
            out.append(Foothold(swing, start + ds, start + p.step_time, (min(k, p.steps) * p.step_length, y)))
        return tuple(out)

    def with_footholds(
        self,
        params: MotionParams,
        robot: Robot,
        scene: Scene,
        dt: float,
        footholds: Sequence[Foothold],
        *,
        balance: bool = True,
    ) -> WholeBodyTrajectory:
        """The walk with its steps at ``footholds``: the planned steps' limbs in their order, other
        positions and times allowed (a re-timed step and the ones after it); the motion keeps its
        duration, the robot standing longer at the end when the steps come sooner.

        Raises:
            H5GymError: other limbs or another count of steps, or times out of order: each step
                must lift after the settle time and after the previous step landed, land after it
                lifts, the last no later than the planned last.
        """
        p = cast(WalkParams, params)
        planned = self.footholds(params, robot, scene)
        if [f.limb for f in footholds] != [f.limb for f in planned]:
            raise H5GymError(
                f"walk: the footholds must keep the planned steps' limbs, in order "
                f"({len(planned)} steps, {planned[0].limb} first; got {len(footholds)})"
            )
        previous = p.settle_time
        for k, step in enumerate(footholds):
            if not previous < step.lift_s < step.land_s:
                raise H5GymError(
                    f"walk: step {k} lifts at {step.lift_s:g} s and lands at {step.land_s:g} s; it must lift "
                    f"after {previous:g} s (the settle time or the previous landing) and land after it lifts"
                )
            previous = step.land_s
        if footholds[-1].land_s > planned[-1].land_s:
            raise H5GymError(
                f"walk: the last step lands at {footholds[-1].land_s:g} s, after the planned "
                f"{planned[-1].land_s:g} s (the motion keeps its duration)"
            )
        left, right = robot.limb_for("left_leg").name, robot.limb_for("right_leg").name
        half_w = 0.5 * p.step_width
        duration = 2 * p.settle_time + len(planned) * p.step_time + p.double_support_ratio * p.step_time
        t = time_grid(duration, dt)
        # Where each foot stands: its start, then each of its landings.
        stand = {left: (0.0, half_w), right: (0.0, -half_w)}
        pos = {name: np.zeros((len(t), 3)) for name in stand}
        contact = {name: np.ones(len(t), dtype=bool) for name in stand}
        for name, (x, y) in stand.items():
            pos[name][:, :2] = x, y
        zmp_times, zmp_vals = [0.0, p.settle_time], [[0.0, 0.0], [0.0, 0.0]]
        for step in footholds:
            support = right if step.limb == left else left
            old = np.array(stand[step.limb])
            new = np.array(step.position, dtype=float)
            sel = t >= step.lift_s
            tau = (t[sel] - step.lift_s) / (step.land_s - step.lift_s)
            pos[step.limb][sel, :2] = old + smoothstep(tau)[:, None] * (new - old)
            pos[step.limb][sel, 2] = p.step_height * bump(tau)
            contact[step.limb] &= ~((t > step.lift_s) & (t < step.land_s))
            stand[step.limb] = (float(new[0]), float(new[1]))
            zmp_times += [step.lift_s, step.land_s]
            zmp_vals += [list(stand[support]), list(stand[support])]
        end = footholds[-1].land_s
        final = [0.5 * (stand[left][0] + stand[right][0]), 0.5 * (stand[left][1] + stand[right][1])]
        zmp_times += [end + p.double_support_ratio * p.step_time, duration]
        zmp_vals += [final, final]
        zmp = np.zeros((len(t), 3))
        zmp[:, :2] = keyframes(t, zmp_times, zmp_vals)
        torso = np.zeros((len(t), 3))
        torso[:, :2] = zmp[:, :2]
        torso[:, 2] = robot.standing_torso_height if p.torso_height is None else p.torso_height
        wbt = assemble(
            robot,
            t,
            torso_pos=torso,
            end_effectors={name: flat(pos[name]) for name in stand},
            contacts={robot.limbs[name].end_effector: contact[name] for name in stand},
            zmp_ref=zmp,
            joints=arms_down(robot),
            name="walk",
            meta={"distance_m": p.steps * p.step_length},
        )
        return static_balance(wbt) if balance else wbt
