"""Stepping down from a platform (the paper's section 5): walk to the edge, step down, stand.

The robot stands on a platform of height ``platform_height`` (soles at z = platform top, feet side
by side at x = 0), walks ``platform_steps`` steps of ``step_length`` (left foot first, as in
``walk``), then steps down: the rear foot swings over the edge and lands on the floor
``down_step_length`` ahead of the foot left on the platform, the torso lowering by
``platform_height + crouch`` meanwhile; the other foot follows and lands beside it. The torso then
rises back to its walking height and the robot comes to rest on the floor. The platform's front edge
lies halfway between the toe of the last foot on the platform and the heel of the first foot on the
floor, so ``down_step_length`` must exceed the sole length.

Swing feet stay flat. On the platform a swing foot follows a ``step_height`` arc; stepping down, it
rises ``step_height`` above the platform, keeps that height until its heel has passed the edge, then
descends to the floor (C2 keyframes in the swing's own time).

Desired ZMP and support plane: at rest the ZMP sits at the middle of the soles, during each single
support at the support sole's centre, and in each double support it moves from sole centre to sole
centre (C2 blends), on the surface of the moment: z = platform top on the platform, z = 0 on the
floor. In the double support with one foot on the platform and one on the floor the support points
lie on two planes; the ZMP is taken on the slanted plane through both soles (the plane through the
line joining the sole centres that is closest to horizontal: the enhanced ZMP of section 3.4), and
moves along that line, so it lies on the plane. So that ``support_normal`` is continuous too, it
turns from vertical to the slanted normal during the second half of the preceding single support,
and back during the first half of the following one: then the ZMP rests at the support sole's
centre, which lies on both planes, and a plane through the ZMP point gives that same point for the
ZMP of the input (static) motion, so the turn changes the desired ZMP nothing.

The torso is upright, its horizontal path placed by :func:`~h5gym.equilibrium.static.static_balance`
(the COG over the desired ZMP at every sample); the arms hang (joint angles).
"""

from __future__ import annotations

from typing import cast

import numpy as np
from pydantic import Field

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.equilibrium.static import static_balance
from h5gym.errors import MotionSpecError
from h5gym.motion.authoring import (
    arms_down,
    assemble,
    blend_normals,
    bump,
    check_step_width,
    contact_plane,
    flat,
    keyframes,
    smoothstep,
    time_grid,
)
from h5gym.motion.plugin import MotionParams, MotionPlugin
from h5gym.scene import Box, Scene

#: Gap, m, that the platform edge must leave to each sole when stepping down.
EDGE_GAP_M = 0.01
#: Platform extent behind the start position and across, m.
PLATFORM_BACK_M = 0.5
PLATFORM_WIDTH_M = 1.0
_UP = np.array([0.0, 0.0, 1.0])


class StepDownParams(MotionParams):
    """Parameters of a step down from a platform."""

    platform_height: float = Field(0.05, gt=0.0, le=0.08, description="platform top above the floor, m")
    platform_steps: int = Field(2, ge=0, le=50, description="steps walked on the platform before the edge")
    step_length: float = Field(
        0.15, ge=0.0, le=0.23, description="how far each step on the platform puts the swing foot ahead, m"
    )
    down_step_length: float = Field(
        0.26,
        gt=0.0,
        le=0.4,
        description="how far ahead of the foot left on the platform the first foot lands on the floor, m "
        "(the second closes beside it; must exceed the sole length: the edge lies halfway)",
    )
    step_width: float = Field(0.18, gt=0.0, le=0.28, description="lateral distance between the soles, m")
    step_time: float = Field(1.0, ge=0.4, le=10.0, description="duration of one step, s")
    step_height: float = Field(
        0.04, gt=0.0, le=0.075, description="swing foot clearance above the surface it leaves and the edge, m"
    )
    double_support_ratio: float = Field(
        0.2,
        ge=0.08,
        le=0.97,
        description="fraction of each step with both feet supporting (a shorter weight transfer needs "
        "torso excursions beyond the legs' reach)",
    )
    crouch: float = Field(
        0.06, ge=0.0, le=0.09, description="how far below its walking height the torso goes to step down, m"
    )
    settle_time: float = Field(1.0, ge=0.1, le=10.0, description="standing still at start and end, s")
    torso_height: float | None = Field(
        None, gt=0.0, description="torso height above the soles when walking, m (default: robot's)"
    )


class StepDown(MotionPlugin):
    """Walking forward and stepping down from a platform onto the floor."""

    name = "step_down"
    Params = StepDownParams
    pose_params = (
        "platform_height",
        "step_length",
        "down_step_length",
        "step_width",
        "step_height",
        "crouch",
        "torso_height",
    )

    def default_scene(self, params: MotionParams) -> Scene:
        """The platform: top at ``platform_height``, front edge halfway across the step down."""
        p = cast(StepDownParams, params)
        edge = _edge_x(p)
        return [
            Box(
                name="platform",
                size=(edge + PLATFORM_BACK_M, PLATFORM_WIDTH_M, p.platform_height),
                position=(0.5 * (edge - PLATFORM_BACK_M), 0.0, 0.5 * p.platform_height),
            )
        ]

    def build(self, params: MotionParams, robot: Robot, scene: Scene, dt: float) -> WholeBodyTrajectory:
        p = cast(StepDownParams, params)
        check_step_width(robot, p.step_width)
        left, right = robot.limb_for("left_leg"), robot.limb_for("right_leg")
        h = p.platform_height
        half_len = 0.5 * float(robot.contacts[left.end_effector].size[0])
        edge = _platform_edge(p, half_len, scene)
        ds = p.double_support_ratio * p.step_time
        n_steps = p.platform_steps + 2
        down_end = p.settle_time + n_steps * p.step_time
        duration = down_end + p.step_time + p.settle_time
        t = time_grid(duration, dt)

        # Footsteps: (swing, support, x before, x after, z before, z after), left foot first.
        x_front = p.platform_steps * p.step_length
        x_down = x_front + p.down_step_length
        feet_x = {left.name: 0.0, right.name: 0.0}
        steps = []
        for k in range(n_steps):
            swing, support = (left.name, right.name) if k % 2 == 0 else (right.name, left.name)
            if k < p.platform_steps:
                steps.append((swing, support, feet_x[swing], (k + 1) * p.step_length, h, h))
            else:
                steps.append((swing, support, feet_x[swing], x_down, h, 0.0))
            feet_x[swing] = steps[-1][3]

        sole_y = {left.name: 0.5 * p.step_width, right.name: -0.5 * p.step_width}
        pos = {name: np.tile([0.0, sole_y[name], h], (len(t), 1)) for name in sole_y}
        contact = {name: np.ones(len(t), dtype=bool) for name in sole_y}
        zmp_times = [0.0, p.settle_time]
        zmp_vals = [[0.0, 0.0, h], [0.0, 0.0, h]]
        support_at = {left.name: (0.0, h), right.name: (0.0, h)}
        lifts, lands = [], []
        for k, (swing, support, x0, x1, z0, z1) in enumerate(steps):
            lift = p.settle_time + k * p.step_time + ds
            land = p.settle_time + (k + 1) * p.step_time
            lifts.append(lift)
            lands.append(land)
            sel = t >= lift
            tau = (t[sel] - lift) / (land - lift)
            pos[swing][sel, 0] = x0 + smoothstep(tau) * (x1 - x0)
            pos[swing][sel, 2] = _swing_height(tau, x0, x1, z0, z1, p.step_height, edge, half_len)
            contact[swing] &= ~((t > lift) & (t < land))
            sx, sz = support_at[support]
            zmp_times += [lift, land]
            zmp_vals += [[sx, sole_y[support], sz], [sx, sole_y[support], sz]]
            support_at[swing] = (x1, z1)
        zmp_times += [down_end + ds, duration]
        zmp_vals += [[x_down, 0.0, 0.0], [x_down, 0.0, 0.0]]
        zmp = keyframes(t, zmp_times, zmp_vals)

        # The slanted plane of the double support with one foot up and one down.
        first_down, second_down = steps[p.platform_steps][0], steps[p.platform_steps][1]
        _, slant = contact_plane(
            robot,
            {
                robot.limbs[first_down].end_effector: (
                    np.array([x_down, sole_y[first_down], 0.0]),
                    np.eye(3),
                ),
                robot.limbs[second_down].end_effector: (
                    np.array([x_front, sole_y[second_down], h]),
                    np.eye(3),
                ),
            },
        )
        land_a, lift_b = lands[p.platform_steps], lifts[p.platform_steps + 1]
        turn = 0.5 * (land_a - lifts[p.platform_steps])
        weight = keyframes(t, [land_a - turn, land_a, lift_b, lift_b + turn], [0.0, 1.0, 1.0, 0.0])
        normal = blend_normals(_UP, slant, weight)

        walk_z = robot.standing_torso_height if p.torso_height is None else p.torso_height
        low_z = walk_z - p.crouch
        torso = np.zeros((len(t), 3))
        torso[:, :2] = zmp[:, :2]
        torso[:, 2] = keyframes(
            t,
            [0.0, lifts[p.platform_steps], land_a, down_end, down_end + p.step_time],
            [h + walk_z, h + walk_z, low_z, low_z, walk_z],
        )
        wbt = assemble(
            robot,
            t,
            torso_pos=torso,
            end_effectors={name: flat(pos[name]) for name in sole_y},
            contacts={robot.limbs[name].end_effector: contact[name] for name in sole_y},
            zmp_ref=zmp,
            support_normal=normal,
            joints=arms_down(robot),
            name="step_down",
            meta={"platform_height_m": h, "edge_x_m": edge, "distance_m": x_down},
        )
        return static_balance(wbt)


def _edge_x(p: StepDownParams) -> float:
    """x of the platform's front edge, m: halfway between the last foot up and the first foot down."""
    return p.platform_steps * p.step_length + 0.5 * p.down_step_length


def _platform_edge(p: StepDownParams, half_len: float, scene: Scene) -> float:
    """x of the platform's front edge, m: the scene's platform's, else the default one's.

    Raises:
        MotionSpecError: ``params.down_step_length`` is too short for the soles (``half_len`` m from
            centre to heel or toe) to clear the edge by :data:`EDGE_GAP_M` on both sides; or the
            scene's platform does not have the motion's height, or its front edge is not between
            the last foot on the platform and the first on the floor.
    """
    if p.down_step_length < 2.0 * (half_len + EDGE_GAP_M):
        raise MotionSpecError(
            f"{p.down_step_length:.3f} m is too short: both soles ({2 * half_len:.3f} m long) must clear "
            f"the platform edge by {EDGE_GAP_M} m; use at least {2 * (half_len + EDGE_GAP_M):.3f} m",
            field="params.down_step_length",
        )
    platforms = [box for box in scene if box.name == "platform"]
    if not platforms:
        return _edge_x(p)
    box = platforms[0]
    front = box.position[0] + 0.5 * box.size[0]
    last_up = p.platform_steps * p.step_length
    lo, hi = last_up + half_len + EDGE_GAP_M, last_up + p.down_step_length - half_len - EDGE_GAP_M
    if abs(box.top - p.platform_height) > 1e-3 or not lo <= front <= hi:
        raise MotionSpecError(
            f"the platform's top is at {box.top:.3f} m and its front edge at x = {front:.3f} m; the motion "
            f"steps down {p.platform_height:.3f} m with the edge between x = {lo:.3f} and {hi:.3f} m "
            "(leave the scene out to use the default platform)",
            field="scene",
        )
    return front


def _swing_height(
    tau: np.ndarray,
    x0: float,
    x1: float,
    z0: float,
    z1: float,
    clearance: float,
    edge: float,
    half_len: float,
) -> np.ndarray:
    """Sole height, m, over the swing's normalised time ``tau`` (T,) in [0, 1].

    Level steps follow a ``clearance`` arc. A step down rises by ``clearance``, holds until the heel
    (``half_len`` behind the sole centre) has passed the edge at x = ``edge``, then descends to ``z1``.
    """
    if z1 == z0:
        return z0 + clearance * bump(tau)
    heel_past = (edge + half_len - x0) / (x1 - x0)  # fraction of the travel when the heel passes the edge
    grid = np.linspace(0.0, 1.0, 2001)
    tau_edge = float(np.interp(heel_past, smoothstep(grid), grid))
    return keyframes(tau, [0.0, 0.5 * tau_edge, tau_edge, 1.0], [z0, z0 + clearance, z0 + clearance, z1])
