"""Standing up from a seat with the help of the arms (the paper's section 5.3, fig. 11).

Start: the robot sits on the front of a seat (a box whose top is at ``seat_height``), its hip joints
``hip_clearance`` above the seat top and ``feet_forward`` behind the sole centres, feet flat on the
floor ``step_width`` apart, torso pitched forward by ``sit_pitch``, palms flat on the seat top
(palm frame z axis up) ``palm_forward`` ahead of the hip joints and ``palm_width`` apart. The body is
carried by the feet and the hands, the pelvis just lifting off: the seat holds only the hands, and
the COG lies behind the heels, between palms and soles. (Sitting, with the seat carrying the
thighs, needs patches on the thighs: robot-file contacts on a link, ``link:`` in docs/robots.md,
which H5's robot file does not have; this motion does not sit.) The sole centres are at
x = 0, y = ±``step_width``/2; everything else is placed from them.

Motion, after ``settle_time`` at rest:

1. push (``push_time``): hands and feet fixed, the COG moves forward from where the sitting posture
   puts it to ``lift_margin`` ahead of the heels, while the torso pitches further forward to
   ``push_pitch`` and rises by ``push_rise``;
2. turn (``turn_time``): the COG rests over the feet while the support plane turns from the slanted
   plane to the floor (the hands now carry nothing);
3. lift and rise (``rise_time``): the hands lift off the seat and move, over ``lift_time``, to hang
   beside the body, while the torso rises to its standing height and becomes upright and the COG
   moves on to the middle of the sole centres;
4. rest for ``settle_time``.

The arms are IK limbs all along: after lift-off each wrist moves in the torso frame, by a C2 blend,
from where it left the seat to ``hang_reach`` of the arm length straight below its shoulder, the
palm staying level below it.

Desired ZMP and support plane. While the hands are on the seat the support points lie on two planes
(floor, seat top); the desired ZMP is taken on the slanted plane through the soles' and palms'
contact points, the plane through the four patch centres (the enhanced ZMP of section 3.4): it
contains the line through the sole centres and rises backwards to the palms, so ``support_normal``
tilts forwards (by about 66° with the defaults: the palms are far above the soles and little behind
them), and ``zmp_ref`` moves on it (its z the plane's height at its x, y). During the turn
the ZMP rests horizontally where the push left it while its plane turns to the floor: ``zmp_ref``
descends to z = 0 as the normal turns to vertical (both by the same C2 blend; ``zmp_ref`` lies on
the plane through it with that normal). With the COG at rest over the feet the ZMP of every plane
of the turn lies on the vertical through the COG, so the desired ZMP stays the one of the input
(static) motion. After the turn the ZMP is on the floor. The trajectory's meta ``zmp_plane:
support`` has the environments measure the ZMP on the same plane (``zmp_measured``; the floor ZMP is
``zmp_floor``).

The torso pitch and height follow C2 keyframes; its horizontal path is placed by
:func:`~h5gym.equilibrium.static.static_balance` so that the COG lies over the desired ZMP at every
sample (the generator, too, moves only the torso horizontally). Sizes in m, angles in rad, times in s.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from pydantic import Field

from h5gym.dynamics.robot import Limb, Robot
from h5gym.dynamics.support import ZMP_ON_SUPPORT_PLANE
from h5gym.dynamics.wbt import EndEffectorTrajectory, WholeBodyTrajectory
from h5gym.dynamics.zmp import cog_positions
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
    plane_height,
    rot_y,
    smoothstep,
    time_grid,
)
from h5gym.motion.plugin import MotionParams, MotionPlugin
from h5gym.scene import Box, Scene

#: Seat extent behind its front edge, m; width of each of its two blocks (one under each palm), m.
SEAT_DEPTH_M = 0.45
SEAT_BLOCK_M = 0.12
#: Seat front edge ahead of the palm centres, m.
SEAT_LIP_M = 0.07
#: How far the palms rise above their blended path while leaving the seat, m.
HAND_LIFT_M = 0.04
_UP = np.array([0.0, 0.0, 1.0])


class RiseParams(MotionParams):
    """The parameters of pushing up with the hands and rising, shared by the stand-ups."""

    palm_width: float = Field(
        0.44, ge=0.18, le=0.68, description="lateral distance between the palm centres, m"
    )
    push_pitch: float = Field(
        0.8, ge=0.0, le=1.2, description="forward pitch of the torso at the end of the push, rad"
    )
    lift_margin: float = Field(
        0.05, gt=0.0, le=0.08, description="how far ahead of the heels the COG is when the hands lift off, m"
    )
    hang_reach: float = Field(
        0.9,
        gt=0.5,
        le=0.98,
        description="shoulder-to-wrist distance of the hanging arms, fraction of the arm length",
    )
    settle_time: float = Field(1.0, ge=0.1, le=10.0, description="resting at start and end, s")
    push_time: float = Field(1.2, ge=0.2, le=20.0, description="duration of the push, s")
    turn_time: float = Field(0.4, ge=0.1, le=10.0, description="duration of the turn of the support plane, s")
    lift_time: float = Field(0.8, ge=0.1, le=10.0, description="duration of the hands' move from the seat, s")
    rise_time: float = Field(1.5, ge=0.2, le=20.0, description="duration of the rise to standing, s")
    torso_height: float | None = Field(
        None, gt=0.0, description="torso height above the floor when standing, m (default: robot's)"
    )


class StandUpArmsParams(RiseParams):
    """Parameters of standing up from a seat with the arms."""

    seat_height: float = Field(0.40, ge=0.32, le=0.52, description="seat top above the floor, m")
    hip_clearance: float = Field(
        0.06,
        ge=0.0,
        le=0.09,
        description="hip joints above the seat top at the start (thigh half-thickness), m",
    )
    feet_forward: float = Field(
        0.30,
        ge=0.0,
        le=0.34,
        description="horizontal distance from the hip joints to the sole centres at start, m",
    )
    step_width: float = Field(0.18, gt=0.0, le=0.58, description="lateral distance between the soles, m")
    palm_forward: float = Field(
        0.12, ge=0.09, le=0.17, description="how far ahead of the hip joints the palms rest on the seat, m"
    )
    sit_pitch: float = Field(
        0.3, ge=0.02, le=0.95, description="forward pitch of the torso at the start, rad"
    )
    push_rise: float = Field(0.0, ge=0.0, le=0.035, description="how much the torso rises while pushing, m")


class StandUpArms(MotionPlugin):
    """Standing up from a seat, pushing with both hands on it."""

    name = "stand_up_arms"
    Params = StandUpArmsParams
    pose_params = (
        "seat_height",
        "hip_clearance",
        "feet_forward",
        "step_width",
        "palm_forward",
        "palm_width",
        "sit_pitch",
        "push_pitch",
        "push_rise",
        "lift_margin",
        "hang_reach",
        "torso_height",
    )

    def default_scene(self, params: MotionParams) -> Scene:
        """The seat under the hands: two blocks, top at ``seat_height``, one under each palm.

        Their front edges lie ``SEAT_LIP_M`` ahead of the palm centres; the gap between them leaves
        the thighs free (the motion starts with the pelvis off the seat and the thighs sloping
        down over it, so a full-width seat would hold the thighs inside its volume).
        """
        p = cast(StandUpArmsParams, params)
        front = _palm_x(p) + SEAT_LIP_M
        return [
            Box(
                name="seat",
                size=(SEAT_DEPTH_M, SEAT_BLOCK_M, p.seat_height),
                position=(front - 0.5 * SEAT_DEPTH_M, side * 0.5 * p.palm_width, 0.5 * p.seat_height),
            )
            for side in (1.0, -1.0)
        ]

    def build(self, params: MotionParams, robot: Robot, scene: Scene, dt: float) -> WholeBodyTrajectory:
        p = cast(StandUpArmsParams, params)
        check_step_width(robot, p.step_width)
        legs = [robot.limb_for("left_leg"), robot.limb_for("right_leg")]
        arms = [robot.limb_for("left_arm"), robot.limb_for("right_arm")]
        push_start = p.settle_time
        push_end = push_start + p.push_time
        lift = push_end + p.turn_time
        stand = lift + max(p.rise_time, p.lift_time)
        t = time_grid(stand + p.settle_time, dt)
        n = len(t)
        sides = (1.0, -1.0)
        sole_pos = {
            leg.name: np.array([0.0, s * 0.5 * p.step_width, 0.0]) for leg, s in zip(legs, sides, strict=True)
        }
        palm_pos = {
            arm.name: np.array([_palm_x(p), s * 0.5 * p.palm_width, p.seat_height])
            for arm, s in zip(arms, sides, strict=True)
        }
        check_seat(robot, p.seat_height, palm_pos, scene)

        # Torso pitch and height; the sitting torso pose from the hip joints' place.
        keys = [push_start, push_end, lift, stand]
        torso_rot = rot_y(keyframes(t, keys, [p.sit_pitch, p.push_pitch, p.push_pitch, 0.0]))
        hip = np.mean([leg.root_offset for leg in legs], axis=0)  # hip joints in the torso frame
        sit_torso = np.array([-p.feet_forward, 0.0, p.seat_height + p.hip_clearance]) - torso_rot[0] @ hip
        sit_z = sit_torso[2]
        stand_z = robot.standing_torso_height if p.torso_height is None else p.torso_height
        height = keyframes(t, keys, [sit_z, sit_z + p.push_rise, sit_z + p.push_rise, stand_z])
        feet = {leg.name: flat(np.tile(sole_pos[leg.name], (n, 1))) for leg in legs}
        on_seat = {arm.name: flat(np.tile(palm_pos[arm.name], (n, 1))) for arm in arms}

        # Desired ZMP: from the sitting COG, on the slanted plane, to over the feet; turn; to the middle.
        cog0 = first_cog(robot, sit_torso, torso_rot[0], {**feet, **on_seat})
        heel = -0.5 * float(robot.contacts[legs[0].end_effector].size[0])
        over_feet = np.array([heel + p.lift_margin, 0.0])
        origin, slant = contact_plane(
            robot,
            {
                robot.limbs[name].end_effector: (pos, np.eye(3))
                for name, pos in {**sole_pos, **palm_pos}.items()
            },
        )
        zmp = np.zeros((n, 3))
        zmp[:, :2] = keyframes(t, keys, np.array([cog0[:2], over_feet, over_feet, [0.0, 0.0]]))
        turned = keyframes(t, [push_end, lift], [0.0, 1.0])
        zmp[:, 2] = (1.0 - turned) * plane_height(zmp[:, :2], origin, slant)
        normal = blend_normals(slant, _UP, turned)

        soles = {robot.limbs[name].end_effector: np.ones(n, dtype=bool) for name in sole_pos}
        palms = {arm.end_effector: t <= lift for arm in arms}

        def balanced(
            torso_xy: np.ndarray, hands: dict[str, EndEffectorTrajectory] | None
        ) -> WholeBodyTrajectory:
            torso = np.column_stack([torso_xy, height])
            wbt = assemble(
                robot,
                t,
                torso_pos=torso,
                torso_rot=torso_rot,
                end_effectors={**feet, **(hands or {})},
                contacts={**soles, **(palms if hands else {})},
                zmp_ref=zmp,
                support_normal=normal,
                joints=None if hands else arms_down(robot),
                name="stand_up_arms",
                # The env measures the ZMP on the slanted plane where the desired one is on it.
                meta={"seat_height_m": p.seat_height, "lift_off_s": lift, "zmp_plane": ZMP_ON_SUPPORT_PLANE},
            )
            return static_balance(wbt)

        # The hands' path after lift-off follows the torso path, which depends on the arms: a first
        # torso path balanced with the arms hanging (joint angles) places it (within a centimetre).
        first = balanced(sit_torso[:2] + (zmp[:, :2] - zmp[0, :2]), None).torso_pos
        hands = {
            arm.name: hand_path(t, arm, palm_pos[arm.name], first, torso_rot, lift, p.lift_time, p.hang_reach)
            for arm in arms
        }
        wbt = balanced(first[:, :2], hands)
        return wbt


def _palm_x(p: StandUpArmsParams) -> float:
    """x of the palm centres on the seat, m."""
    return -p.feet_forward + p.palm_forward


def first_cog(
    robot: Robot,
    torso_pos: np.ndarray,
    torso_rot: np.ndarray,
    end_effectors: dict[str, EndEffectorTrajectory],
) -> np.ndarray:
    """COG, m, (3,), of the torso pose (3,), (3, 3) with the limbs at their first end-effector poses."""
    first = {
        name: EndEffectorTrajectory(
            np.repeat(ee.position[:1], 3, axis=0), np.repeat(ee.rotation[:1], 3, axis=0)
        )
        for name, ee in end_effectors.items()
    }
    wbt = assemble(
        robot,
        np.arange(3.0),
        torso_pos=np.tile(torso_pos, (3, 1)),
        torso_rot=np.repeat(torso_rot[None], 3, axis=0),
        end_effectors=first,
        contacts={robot.limbs[name].end_effector: np.ones(3, dtype=bool) for name in end_effectors},
        zmp_ref=np.zeros((3, 3)),
    )
    return cog_positions(robot, wbt.configurations()[:1])[0]


def hand_path(
    t: np.ndarray,
    arm: Limb,
    seat_pos: np.ndarray,
    torso_pos: np.ndarray,
    torso_rot: np.ndarray,
    lift: float,
    lift_time: float,
    hang_reach: float,
) -> EndEffectorTrajectory:
    """Palm path, level (z up): at ``seat_pos`` (3,) until ``lift`` (s), then to the hanging pose.

    After ``lift`` the wrist moves in the torso frame (torso path (T, 3), (T, 3, 3)) from where it
    was at ``lift`` to ``hang_reach`` of the arm length straight below the shoulder, by a C2 blend
    over ``lift_time`` (s), so it is never farther from the shoulder than at either end; the palm rises
    ``HAND_LIFT_M`` above that path on the way. The torso is at rest at ``lift``: the path is C2.
    """
    k = int(np.searchsorted(t, lift))
    wrist_on_seat = seat_pos - arm.end_position  # the palm frame is level: the wrist is above it
    start = torso_rot[k].T @ (wrist_on_seat - torso_pos[k])
    hang = arm.root_offset - np.array([0.0, 0.0, hang_reach * (arm.upper_length + arm.lower_length)])
    tau = (t - lift) / lift_time
    s = smoothstep(tau)[:, None]
    pos = torso_pos + np.einsum("tij,tj->ti", torso_rot, (1.0 - s) * start + s * hang) + arm.end_position
    pos[:, 2] += HAND_LIFT_M * bump(tau)
    pos[t <= lift] = seat_pos
    return flat(pos)


def check_seat(robot: Robot, seat_height: float, palm_pos: dict[str, np.ndarray], scene: Scene) -> None:
    """Raise :class:`MotionSpecError` unless the scene has a seat at ``seat_height`` (m) under both palms
    (``palm_pos``: the palm centres by arm name, world, m)."""
    seats = [box for box in scene if box.name == "seat"]
    if not seats:
        raise MotionSpecError(
            "the motion needs a box named 'seat' (leave the scene out to use the default)", field="scene"
        )
    for name, pos in palm_pos.items():
        corners = robot.contacts[robot.limbs[name].end_effector].corners(pos, np.eye(3))[:, :2]
        if not any(holds(seat, corners, seat_height) for seat in seats):
            raise MotionSpecError(
                f"the palm of {name} at ({pos[0]:.3f}, {pos[1]:.3f}, {pos[2]:.3f}) m is on no box named "
                f"'seat' with its top at {seat_height:.3f} m",
                field="scene",
            )


def holds(seat: Box, corners: np.ndarray, height: float) -> bool:
    """Whether the top of ``seat`` is at ``height`` (m) and under every corner (K, 2) of a patch."""
    lo = np.array(seat.position[:2]) - 0.5 * np.array(seat.size[:2])
    hi = np.array(seat.position[:2]) + 0.5 * np.array(seat.size[:2])
    return abs(seat.top - height) <= 1e-3 and bool(np.all(corners >= lo) and np.all(corners <= hi))
