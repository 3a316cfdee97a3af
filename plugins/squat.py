"""Squatting down with the right leg stepped forward, then rising (the paper's section 5.2, fig. 7).

From standing (soles side by side at x = 0, ``step_width`` apart), the robot shifts its weight onto
the left foot, then squats down while the right foot swings ``step_length`` forward (a
``step_height`` arc, sole flat) and the weight moves to the middle between the feet: the torso goes
down by ``depth`` over the swing and that weight shift. It holds at the bottom for ``hold_time``,
then rises over as long; with ``return_foot`` it rises while the weight moves back onto the left
foot and the right foot returns beside it, then it shifts to the middle and comes to rest.

Desired ZMP: on the floor (z = 0, ``support_normal`` vertical), at the middle of the soles while
standing and squatting, at the left sole's centre while the right foot swings, moving between them
by C2 blends over ``shift_time``. The torso stays upright; its height follows C2 keyframes and its
horizontal path is placed by :func:`~h5gym.equilibrium.static.static_balance`, so the COG lies over
the desired ZMP at every sample. The arms hang (joint angles).
"""

from __future__ import annotations

from typing import cast

import numpy as np
from pydantic import Field

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.equilibrium.static import static_balance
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
from h5gym.motion.plugin import MotionParams, MotionPlugin
from h5gym.scene import Scene


class SquatParams(MotionParams):
    """Parameters of a squat with the right leg stepped forward."""

    step_length: float = Field(0.2, ge=0.0, le=0.33, description="how far the right foot steps forward, m")
    step_width: float = Field(0.18, gt=0.0, le=0.28, description="lateral distance between the soles, m")
    step_height: float = Field(0.04, ge=0.0, le=0.3, description="swing foot clearance, m")
    depth: float = Field(0.18, ge=0.0, le=0.2, description="how far the torso goes down, m")
    shift_time: float = Field(
        0.5,
        ge=0.2,
        le=4.5,
        description="duration of each weight shift, s (the torso goes down over the swing and the "
        "next shift: the slower the shift, the less it is down when the foot lands ahead)",
    )
    swing_time: float = Field(1.0, ge=0.2, le=10.0, description="duration of each swing of the right foot, s")
    hold_time: float = Field(1.0, ge=0.0, le=20.0, description="time spent at the bottom, s")
    return_foot: bool = Field(True, description="bring the right foot back beside the left one at the end")
    settle_time: float = Field(1.0, ge=0.1, le=10.0, description="standing still at start and end, s")
    torso_height: float | None = Field(
        None, gt=0.0, description="standing torso height above the floor, m (default: robot's)"
    )


class Squat(MotionPlugin):
    """Squatting down and rising with the right leg stepped forward."""

    name = "squat"
    Params = SquatParams
    pose_params = ("step_length", "step_width", "step_height", "depth", "torso_height")

    def build(self, params: MotionParams, robot: Robot, scene: Scene, dt: float) -> WholeBodyTrajectory:
        p = cast(SquatParams, params)
        check_step_width(robot, p.step_width)
        left, right = robot.limb_for("left_leg"), robot.limb_for("right_leg")
        half_w = 0.5 * p.step_width
        on_left = [0.0, half_w]
        # Keyframes of the desired ZMP (x, y) and of the torso height, and the right foot's swings.
        zmp_times, zmp_vals = [0.0], [[0.0, 0.0]]
        swings: list[tuple[float, float, float, float]] = []  # (lift, land, x before, x after)
        clock = p.settle_time

        def hold_zmp(duration: float) -> None:
            nonlocal clock
            clock += duration
            zmp_times.append(clock)
            zmp_vals.append(zmp_vals[-1])

        def move_zmp(target: list[float]) -> None:
            nonlocal clock
            zmp_times.append(clock)
            zmp_vals.append(zmp_vals[-1])
            clock += p.shift_time
            zmp_times.append(clock)
            zmp_vals.append(target)

        def swing(x_before: float, x_after: float) -> None:
            swings.append((clock, clock + p.swing_time, x_before, x_after))
            hold_zmp(p.swing_time)

        move_zmp(on_left)
        down = clock
        swing(0.0, p.step_length)
        move_zmp([0.5 * p.step_length, 0.0])
        bottom = clock
        hold_zmp(p.hold_time)
        rise = clock
        if p.return_foot:
            move_zmp(on_left)
            swing(p.step_length, 0.0)
            up = clock
            move_zmp([0.0, 0.0])
        else:
            hold_zmp(bottom - down)
            up = clock
        duration = clock + p.settle_time
        zmp_times.append(duration)
        zmp_vals.append(zmp_vals[-1])

        t = time_grid(duration, dt)
        zmp = np.zeros((len(t), 3))
        zmp[:, :2] = keyframes(t, zmp_times, zmp_vals)
        left_pos = np.tile([0.0, half_w, 0.0], (len(t), 1))
        right_pos = np.tile([0.0, -half_w, 0.0], (len(t), 1))
        right_contact = np.ones(len(t), dtype=bool)
        for lift, land, x0, x1 in swings:
            sel = t >= lift
            tau = (t[sel] - lift) / (land - lift)
            right_pos[sel, 0] = x0 + smoothstep(tau) * (x1 - x0)
            right_pos[sel, 2] = p.step_height * bump(tau)
            right_contact &= ~((t > lift) & (t < land))
        stand_z = robot.standing_torso_height if p.torso_height is None else p.torso_height
        torso = np.zeros((len(t), 3))
        torso[:, :2] = zmp[:, :2]
        torso[:, 2] = keyframes(
            t,
            [down, bottom, rise, up],
            [stand_z, stand_z - p.depth, stand_z - p.depth, stand_z],
        )
        wbt = assemble(
            robot,
            t,
            torso_pos=torso,
            end_effectors={left.name: flat(left_pos), right.name: flat(right_pos)},
            contacts={left.end_effector: np.ones(len(t), dtype=bool), right.end_effector: right_contact},
            zmp_ref=zmp,
            joints=arms_down(robot),
            name="squat",
            meta={"depth_m": p.depth, "step_length_m": p.step_length},
        )
        return static_balance(wbt)
