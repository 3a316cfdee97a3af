"""Straight walking (the paper's section 5.1): a statically stable walk and its desired ZMP.

The robot stands, shifts its weight onto the right foot and walks ``steps`` steps, each putting the
swing foot ``step_length`` ahead of the other foot, then closes with the trailing foot and comes to
rest: it advances ``steps * step_length``. The desired ZMP rests at each support sole's centre during
single support and moves from sole to sole during the double-support transfers (C2 blends). The
input torso path is statically balanced: the COG lies over the desired ZMP at every sample.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from pydantic import Field

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.equilibrium.static import static_balance
from h5gym.motion.authoring import arms_down, assemble, bump, flat, keyframes, smoothstep, time_grid
from h5gym.motion.plugin import MotionParams, MotionPlugin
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
        p = cast(WalkParams, params)
        left, right = robot.limb_for("left_leg"), robot.limb_for("right_leg")
        n_steps = p.steps + 1  # the last step closes the feet
        duration = 2 * p.settle_time + n_steps * p.step_time + p.double_support_ratio * p.step_time
        t = time_grid(duration, dt)
        ds = p.double_support_ratio * p.step_time
        half_w = 0.5 * p.step_width
        # Sole centres: x of each foot after each step; the left foot swings first.
        feet = {left.name: [0.0], right.name: [0.0]}
        swings = []
        for k in range(1, n_steps + 1):
            swing = left.name if k % 2 == 1 else right.name
            x_new = min(k, p.steps) * p.step_length
            swings.append(swing)
            feet[swing].append(x_new)
        sole_y = {left.name: half_w, right.name: -half_w}
        pos = {name: np.zeros((len(t), 3)) for name in feet}
        contact = {name: np.ones(len(t), dtype=bool) for name in feet}
        zmp_times, zmp_vals = [0.0, p.settle_time], [[0.0, 0.0], [0.0, 0.0]]
        index = {name: 0 for name in feet}
        for name in feet:
            pos[name][:, 1] = sole_y[name]
        for k, swing in enumerate(swings):
            support = right.name if swing == left.name else left.name
            start = p.settle_time + k * p.step_time
            lift, land = start + ds, start + p.step_time
            x_old, x_new = feet[swing][index[swing]], feet[swing][index[swing] + 1]
            index[swing] += 1
            sel = t >= lift
            tau = (t[sel] - lift) / (land - lift)
            pos[swing][sel, 0] = x_old + smoothstep(tau) * (x_new - x_old)
            pos[swing][sel, 2] = p.step_height * bump(tau)
            contact[swing] &= ~((t > lift) & (t < land))
            support_xy = [feet[support][index[support]], sole_y[support]]
            zmp_times += [lift, land]
            zmp_vals += [support_xy, support_xy]
        end = p.settle_time + n_steps * p.step_time
        final = [p.steps * p.step_length, 0.0]
        zmp_times += [end + ds, duration]
        zmp_vals += [final, final]
        zmp = np.zeros((len(t), 3))
        zmp[:, :2] = keyframes(t, zmp_times, zmp_vals)
        torso = np.zeros((len(t), 3))
        torso[:, :2] = zmp[:, :2]
        torso[:, 2] = robot.standing_torso_height if p.torso_height is None else p.torso_height
        arms = arms_down(robot)
        wbt = assemble(
            robot,
            t,
            torso_pos=torso,
            end_effectors={name: flat(pos[name]) for name in feet},
            contacts={robot.limbs[name].end_effector: contact[name] for name in feet},
            zmp_ref=zmp,
            joints=arms,
            name="walk",
            meta={"distance_m": p.steps * p.step_length},
        )
        return static_balance(wbt)
