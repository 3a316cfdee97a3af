"""Standing up with the arms from sitting (the paper's section 5.3, fig. 11): seated, the seat as a
contact of the enhanced ZMP.

The robot needs seat contacts: robot-file contacts on a link (``link:``, docs/robots.md), the
thighs' undersides or the pelvis, named by ``seat_contacts`` (default: every contact of the robot
that is not a limb's end effector). H5's are in the robot ``h5_seated`` (``l_thigh``, ``r_thigh``).

Start: seated on a seat whose top is at ``seat_height`` and whose front edge is at x = 0: the seat
contacts lie level on the seat top with their front ends on the edge, the soles flat on the floor
``step_width`` apart where the legs put them (found by the legs' IK: the seat contacts level at
the seat's height, the knees bent beyond the square, the feet drawn back under them), the torso
pitched forward by ``sit_pitch``, the palms held ``hand_raise`` above their places on the seat,
``palm_forward`` ahead of the hip joints and ``palm_width`` apart. The seat and the feet carry the
body.

Motion, after ``settle_time`` seated at rest, in four phases:

1. lean (``lean_time``): the hip joints stay where the seat holds them (the seat contacts do not
   move) while the torso pitches forward to ``lean_pitch`` and the palms come down onto the seat,
   arriving at rest; the COG moves forward with the torso;
2. hands placed, weight shift (``shift_time``): seat contacts, palms and soles loaded; the desired
   ZMP's plane turns from the seat contacts' and soles' plane to the palms' and soles' plane while
   the hips rise by ``SEAT_RELEASE_M`` (a position servo passes load by position): at the end the
   seat contacts carry nothing. The palms take up their share of the feed-forward over
   ``LINK_FADE_S`` from touching (meta ``fade_contacts``), as the seat contacts give theirs up over
   the shift's last ``LINK_FADE_S``;
3. lift-off (``push_time``): carried by the hands and the feet on two planes (seat top, floor), the
   pelvis rises by ``push_rise`` and the COG moves to ``lift_margin`` ahead of the heels while the
   torso pitches on to ``push_pitch``; then, at rest, the plane turns to the floor (``turn_time``);
4. rise (``rise_time``): the hands leave the seat and hang (over ``lift_time``, as in
   ``stand_up_arms``), the torso rises to its standing height and becomes upright, the COG moves to
   the middle of the soles; rest for ``settle_time``.

Desired ZMP and its planes (section 3.4). The supporting points lie on two planes (seat top,
floor); the desired ZMP is taken on the plane spanned by the loaded contacts: seated, the plane
through the seat contacts' and the soles' centres (slanted, it contains the soles' centre line);
with the hands carrying, the plane through the palms' and the soles' centres; standing, the floor.
Between them, with the body at rest, the normal turns by a C2 blend while ``zmp_ref`` stays on the
vertical through the COG (the ZMP of every plane of the pencil through the soles' line, the static
one). While seated the torso cannot move horizontally (the seat holds the hips), so the desired ZMP
is where the posture puts the COG; from lift-off on the torso's horizontal path is placed by
:func:`~h5gym.equilibrium.static.static_balance` so that the COG lies over the keyframed desired
ZMP. Every path is a C2 keyframe blend, at rest at each phase boundary. The trajectory's meta
``zmp_plane: support`` has the environments measure the ZMP on the same plane (``zmp_measured``;
the floor ZMP is ``zmp_floor``).

Sizes in m, angles in rad, times in s; world frame x forward, z up.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from h5gym_plugins.stand_up_arms import RiseParams, check_seat, hand_path
from pydantic import Field

from h5gym.dynamics.feedforward import LINK_FADE_S
from h5gym.dynamics.kinematics import frame_poses
from h5gym.dynamics.robot import Limb, Robot
from h5gym.dynamics.support import ZMP_ON_SUPPORT_PLANE, contact_corners, zmp_margin_on_floor
from h5gym.dynamics.wbt import EndEffectorTrajectory, WholeBodyTrajectory
from h5gym.dynamics.zmp import cog_positions
from h5gym.equilibrium.static import static_balance
from h5gym.errors import InfeasibleMotionError, MotionSpecError
from h5gym.motion.authoring import (
    arms_down,
    assemble,
    blend_normals,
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

#: The seat: a slab ``SEAT_THICKNESS_M`` thick (the feet, drawn back, may go under it) whose middle
#: part holds the seat contacts and ends at x = 0 and whose sides, ``SEAT_GAP_M`` inside the palms'
#: centres and ``SEAT_SIDE_M`` beyond them, reach ``HAND_BLOCK_LIP_M`` further forward under the palms
#: (blocks for the hands, like a chair's arms at the seat's height). Its depth behind x = 0, m.
SEAT_DEPTH_M = 0.45
SEAT_THICKNESS_M = 0.05
SEAT_GAP_M = 0.06
SEAT_SIDE_M = 0.08
HAND_BLOCK_LIP_M = 0.15
#: The seat contacts' front ends lie this far behind the seat's front edge, m (a contact point at
#: the edge is still on the patch).
SEAT_EDGE_M = 0.0
#: How far the hips rise over the weight shift while the seat contacts give up their load, m: enough
#: for the servo's stiffness to pass the load to the palms and the soles (a millimetre or two of
#: joint deflection).
SEAT_RELEASE_M = 0.002
#: Tolerance of the seated pose: seat contacts on the seat top and level, m and rad.
SEAT_TOL = 1e-9
#: Smallest distance of the COG inside the palms' and soles' polygon when the hands take over, m.
HANDS_MARGIN_M = 0.01
_UP = np.array([0.0, 0.0, 1.0])


class StandUpSeatedParams(RiseParams):
    """Parameters of standing up with the arms from sitting (``push_time``: the lift-off's duration)."""

    seat_height: float = Field(
        0.32,
        gt=0.0,
        le=1.0,
        description="seat top above the floor, m (the build checks that the legs reach the floor "
        "with the seat contacts level on it)",
    )
    seat_contacts: list[str] | None = Field(
        None,
        description="robot-file contacts the seat carries (default: every contact on a link that is "
        "not a limb's end effector)",
    )
    step_width: float | None = Field(
        None,
        ge=0.13,
        le=0.25,
        description="lateral distance between the soles, m (default: the hip joints', the thighs parallel)",
    )
    palm_forward: float = Field(
        0.10, ge=0.05, le=0.13, description="how far ahead of the hip joints the palms rest on the seat, m"
    )
    # The ranges of the rise's parameters that H5 reaches from sitting (tighter than standing up
    # from the front of the seat): each bound a little inside the limit with the others at the
    # built-in motion's values.
    palm_width: float = Field(
        0.44, ge=0.23, le=0.68, description="lateral distance between the palm centres, m"
    )
    push_pitch: float = Field(
        0.8, ge=0.35, le=0.92, description="forward pitch of the torso at the end of the push, rad"
    )
    hand_raise: float = Field(
        0.08, ge=0.0, le=0.2, description="palms above their places on the seat while seated, m"
    )
    sit_pitch: float = Field(0.1, ge=0.0, le=0.7, description="forward pitch of the torso seated, rad")
    lean_pitch: float = Field(
        0.2, ge=0.0, le=0.7, description="forward pitch of the torso when the hands take the weight, rad"
    )
    push_rise: float = Field(
        0.03, ge=0.0, le=0.07, description="how much the pelvis rises while the hands and feet carry it, m"
    )
    lean_time: float = Field(
        3.0, ge=0.2, le=20.0, description="duration of the lean and the hands' placing, s"
    )
    shift_time: float = Field(  # at least the feed-forward's fade of the seat contacts
        1.0, ge=LINK_FADE_S, le=10.0, description="duration of the weight shift from the seat to the hands, s"
    )


class StandUpSeated(MotionPlugin):
    """Standing up from sitting on a seat, the hands placed on it and pushing."""

    name = "stand_up_seated"
    Params = StandUpSeatedParams
    pose_params = (
        "seat_height",
        "step_width",
        "palm_forward",
        "palm_width",
        "hand_raise",
        "sit_pitch",
        "lean_pitch",
        "push_pitch",
        "push_rise",
        "lift_margin",
        "hang_reach",
        "torso_height",
    )

    def default_scene(self, params: MotionParams) -> Scene:
        """The seat, top at ``seat_height``: its middle (front edge at x = 0) and the hands' two
        blocks beside it, fixed in the air (a chair's top without its legs)."""
        p = cast(StandUpSeatedParams, params)
        z = p.seat_height - 0.5 * SEAT_THICKNESS_M
        inner = 0.5 * p.palm_width - SEAT_GAP_M
        outer = 0.5 * p.palm_width + SEAT_SIDE_M
        depth = SEAT_DEPTH_M + HAND_BLOCK_LIP_M
        middle = Box(
            name="seat",
            size=(SEAT_DEPTH_M, 2.0 * inner, SEAT_THICKNESS_M),
            position=(-0.5 * SEAT_DEPTH_M, 0.0, z),
        )
        sides = [
            Box(
                name="seat",
                size=(depth, outer - inner, SEAT_THICKNESS_M),
                position=(HAND_BLOCK_LIP_M - 0.5 * depth, side * 0.5 * (inner + outer), z),
            )
            for side in (1.0, -1.0)
        ]
        return [middle, *sides]

    def build(self, params: MotionParams, robot: Robot, scene: Scene, dt: float) -> WholeBodyTrajectory:
        p = cast(StandUpSeatedParams, params)
        legs = [robot.limb_for("left_leg"), robot.limb_for("right_leg")]
        arms = [robot.limb_for("left_arm"), robot.limb_for("right_arm")]
        seat_names = _seat_contacts(robot, p)
        lean_end = p.settle_time + p.lean_time
        shift_end = lean_end + p.shift_time
        push_end = shift_end + p.push_time
        lift = push_end + p.turn_time
        stand = lift + max(p.rise_time, p.lift_time)
        t = time_grid(stand + p.settle_time, dt)
        n = len(t)
        seated = t <= shift_end
        keys = [p.settle_time, lean_end, shift_end, push_end, lift, stand]
        torso_rot = rot_y(
            keyframes(t, keys, [p.sit_pitch, p.lean_pitch, p.lean_pitch, p.push_pitch, p.push_pitch, 0.0])
        )
        hip_offset = np.mean([leg.root_offset for leg in legs], axis=0)  # hip joints, torso frame

        # The seated pose: hip joints and soles (relative to the soles' middle), then placed so that
        # the seat contacts' front ends are on the seat's front edge (x = 0).
        hip_rel, front, feet_rel = _seated_pose(robot, p, legs, seat_names, torso_rot[0], hip_offset)
        shift = np.array([-SEAT_EDGE_M - front, 0.0, 0.0])
        hip_pos = hip_rel + shift
        sole_pos = {leg.name: feet_rel[leg.name] + shift for leg in legs}
        soles_x = float(np.mean([pos[0] for pos in sole_pos.values()]))
        palm_pos = {
            arm.name: np.array([hip_pos[0] + p.palm_forward, s * 0.5 * p.palm_width, p.seat_height])
            for arm, s in zip(arms, (1.0, -1.0), strict=True)
        }
        check_seat(robot, p.seat_height, palm_pos, scene)

        # Torso: while seated the hip joints stay put; after, its height follows keyframes.
        torso = hip_pos - np.einsum("tij,j->ti", torso_rot, hip_offset)
        # ... but for the release: over the weight shift the hips rise by SEAT_RELEASE_M, so that the
        # servo, which follows positions, unloads the seat contacts gradually (their share of the
        # feed-forward fades out at the end of the shift, h5gym.dynamics.feedforward.link_fade).
        torso[:, 2] += SEAT_RELEASE_M * smoothstep((t - lean_end) / p.shift_time)
        k_off = int(np.flatnonzero(seated)[-1])  # the last seated sample
        z_off = torso[k_off, 2]
        stand_z = robot.standing_torso_height if p.torso_height is None else p.torso_height
        height = keyframes(
            t, [shift_end, push_end, lift, stand], [z_off, z_off + p.push_rise, z_off + p.push_rise, stand_z]
        )
        torso[~seated, 2] = height[~seated]
        feet = {leg.name: flat(np.tile(sole_pos[leg.name], (n, 1))) for leg in legs}
        placing = smoothstep((t - p.settle_time) / p.lean_time)
        lowering = {
            arm.name: palm_pos[arm.name] + np.outer(1.0 - placing, [0.0, 0.0, p.hand_raise]) for arm in arms
        }
        soles = {robot.limbs[name].end_effector: np.ones(n, dtype=bool) for name in sole_pos}
        palms = {arm.end_effector: (t >= lean_end) & (t <= lift) for arm in arms}
        seat = {name: seated.copy() for name in seat_names}

        def trajectory(
            torso_xy: np.ndarray,
            hands: dict[str, EndEffectorTrajectory] | None,
            zmp: np.ndarray,
            normal: np.ndarray,
        ) -> WholeBodyTrajectory:
            return assemble(
                robot,
                t,
                torso_pos=np.column_stack([torso_xy, torso[:, 2]]),
                torso_rot=torso_rot,
                end_effectors={**feet, **(hands or {})},
                contacts={**soles, **seat, **(palms if hands else {})},
                zmp_ref=zmp,
                support_normal=normal,
                joints=None if hands else arms_down(robot),
                name="stand_up_seated",
                # The env measures the ZMP on the plane of the desired one where it is not the floor.
                meta={
                    "seat_height_m": p.seat_height,
                    "seat_contacts": list(seat_names),
                    "seat_off_s": shift_end,
                    "lift_off_s": lift,
                    # When each phase starts, s (seated from 0).
                    "phase_times_s": {
                        "lean": p.settle_time,
                        "shift": lean_end,
                        "lift-off": shift_end,
                        "turn": push_end,
                        "rise": lift,
                        "standing": stand,
                    },
                    "zmp_plane": ZMP_ON_SUPPORT_PLANE,
                    # The palms take up (and give up) their share of the feed-forward gradually.
                    "fade_contacts": [arm.end_effector for arm in arms],
                },
            )

        # The seated samples' COG (the hands coming down onto the seat) and the planes: seat contacts
        # and soles (seated), palms and soles (the hands carrying).
        sit = np.flatnonzero(seated)
        still = {arm.name: flat(lowering[arm.name]) for arm in arms}
        q_sit = (
            trajectory(torso[:, :2], still, np.zeros((n, 3)), np.tile(_UP, (n, 1))).at(sit).configurations()
        )
        cog_sit = cog_positions(robot, q_sit)
        sole_names = list(soles)
        seat_plane = contact_plane(robot, _poses(robot, q_sit[0], [*seat_names, *sole_names]))
        palm_poses = {arm.end_effector: (palm_pos[arm.name], np.eye(3)) for arm in arms}
        hands_plane = contact_plane(robot, {**palm_poses, **_poses(robot, q_sit[0], sole_names)})
        k_lean = int(np.searchsorted(t, lean_end))
        _check_hands_take_over(robot, p, q_sit[k_lean], cog_sit[k_lean], [*palm_poses, *sole_names])

        # Desired ZMP: seated, where the COG is; from the weight shift on keyframed, on the palms'
        # and soles' plane to over the feet, then on the floor to the soles' middle.
        heel = soles_x - 0.5 * float(robot.contacts[legs[0].end_effector].size[0])
        over_feet = [heel + p.lift_margin, 0.0]
        zmp = np.zeros((n, 3))
        zmp[sit, :2] = cog_sit[:, :2]
        zmp[~seated, :2] = keyframes(
            t[~seated],
            [shift_end, push_end, lift, stand],
            np.array([cog_sit[k_off, :2], over_feet, over_feet, [soles_x, 0.0]]),
        )
        to_hands = keyframes(t, [lean_end, shift_end], [0.0, 1.0])
        to_floor = keyframes(t, [push_end, lift], [0.0, 1.0])
        on_planes = (1.0 - to_hands) * plane_height(zmp[:, :2], *seat_plane) + to_hands * plane_height(
            zmp[:, :2], *hands_plane
        )
        zmp[:, 2] = (1.0 - to_floor) * on_planes
        normal = np.where(
            (t < push_end)[:, None],
            blend_normals(seat_plane[1], hands_plane[1], to_hands),
            blend_normals(hands_plane[1], _UP, to_floor),
        )

        # The hands' path after lift-off follows the torso path, which depends on the arms: a first
        # torso path balanced with the arms hanging places it (within a centimetre).
        rough = static_balance(trajectory(torso[:, :2], None, zmp, normal)).torso_pos
        hands = {
            arm.name: hand_path(t, arm, palm_pos[arm.name], rough, torso_rot, lift, p.lift_time, p.hang_reach)
            for arm in arms
        }
        for arm in arms:  # seated, the palms come down onto the seat
            hands[arm.name].position[t <= lean_end] = lowering[arm.name][t <= lean_end]
        start = rough[:, :2].copy()
        start[sit] = torso[sit, :2]  # seated the torso is where the seat holds the hips
        return static_balance(trajectory(start, hands, zmp, normal))


def _seat_contacts(robot: Robot, p: StandUpSeatedParams) -> tuple[str, ...]:
    """The contacts the seat carries; a one-line error without any or with an unknown one."""
    if p.seat_contacts is None:
        if not robot.link_contacts:
            raise MotionSpecError(
                f"robot {robot.name!r} has no contact on a link to sit on; give it seat patches "
                "(contacts with link:, docs/robots.md; H5's: robot h5_seated)",
                field="robot",
            )
        return robot.link_contacts
    for name in p.seat_contacts:
        if name not in robot.contacts:
            raise MotionSpecError(
                f"robot {robot.name!r} has no contact {name!r} (contacts: {', '.join(robot.contacts)})",
                field="params.seat_contacts",
            )
    if not p.seat_contacts:
        raise MotionSpecError("expected at least one contact", field="params.seat_contacts")
    return tuple(p.seat_contacts)


def _poses(robot: Robot, q: np.ndarray, names: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World frame poses (position (3,), m; rotation (3, 3)) of contacts ``names`` at ``q``."""
    pos, rot = frame_poses(robot, q[None], [robot.contacts[c].frame for c in names])
    return {c: (pos[0, k], rot[0, k]) for k, c in enumerate(names)}


def _seated_pose(
    robot: Robot,
    p: StandUpSeatedParams,
    legs: list[Limb],
    seat_names: tuple[str, ...],
    torso_rot: np.ndarray,
    hip_offset: np.ndarray,
) -> tuple[np.ndarray, float, dict[str, np.ndarray]]:
    """The hip joints' middle (world, m, (3,)) with the soles' middle at the origin such that the
    seat contacts lie level (normals vertical) with their centres at ``seat_height``, the front end
    x of the seat contacts (m), and the sole centres by leg name (m, (3,)), soles flat on the floor.

    Newton's method on the hips' (x, z) from the feet drawn back under level thighs: two residuals,
    the seat contacts' mean height over the seat and the mean forward tilt of their normals.

    Raises:
        MotionSpecError: naming ``params.seat_height`` when the legs cannot sit so (the seat too
            high for the feet to reach the floor, too low for the knees to fold).
    """
    width = abs(legs[0].root_offset[1] - legs[1].root_offset[1]) if p.step_width is None else p.step_width
    check_step_width(robot, width)
    feet = {leg.name: np.array([0.0, s * 0.5 * width, 0.0]) for leg, s in zip(legs, (1.0, -1.0), strict=True)}
    names = list(seat_names)

    def residual(hip_xz: np.ndarray) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, np.ndarray]]]:
        hip = np.array([hip_xz[0], 0.0, hip_xz[1]])
        wbt = assemble(
            robot,
            np.arange(3.0),
            torso_pos=np.tile(hip - torso_rot @ hip_offset, (3, 1)),
            torso_rot=np.repeat(torso_rot[None], 3, axis=0),
            end_effectors={name: flat(np.tile(pos, (3, 1))) for name, pos in feet.items()},
            contacts={robot.limbs[name].end_effector: np.ones(3, dtype=bool) for name in feet},
            zmp_ref=np.zeros((3, 3)),
        )
        poses = _poses(robot, wbt.configurations()[0], names)
        centre = np.mean([pos for pos, _ in poses.values()], axis=0)
        tilt = np.mean([rot[0, 2] for _, rot in poses.values()])
        return np.array([centre[2] - p.seat_height, tilt]), poses

    # Start: the hips above the seat by the seat contacts' depth below them, the feet drawn back.
    depth = float(
        np.mean([-robot.contacts[c].link_position @ robot.contacts[c].link_rotation[:, 2] for c in names])
    )
    leg = legs[0]
    x = np.array([-0.7 * leg.upper_length, p.seat_height + depth])
    reason = "the seat contacts do not come level on it"
    try:
        for _ in range(30):
            r, poses = residual(x)
            if np.abs(r).max() < SEAT_TOL:
                break
            jac = np.column_stack(
                [(residual(x + h)[0] - r) / 1e-6 for h in (np.array([1e-6, 0.0]), np.array([0.0, 1e-6]))]
            )
            x = x - np.linalg.solve(jac, r)
        else:
            raise InfeasibleMotionError(reason)
    except (InfeasibleMotionError, np.linalg.LinAlgError) as exc:
        reason = str(getattr(exc, "reason", exc))
        raise MotionSpecError(
            f"the legs cannot sit on a seat {p.seat_height:.3f} m high with the soles flat on the floor and "
            f"{', '.join(names)} level on the seat ({reason})",
            field="params.seat_height",
        ) from exc
    front = max(float(robot.contacts[c].corners(*poses[c])[:, 0].max()) for c in names)
    return np.array([x[0], 0.0, x[1]]), front, feet


def _check_hands_take_over(
    robot: Robot,
    p: StandUpSeatedParams,
    q: np.ndarray,
    cog: np.ndarray,
    names: list[str],
) -> None:
    """Raise :class:`MotionSpecError` naming ``params.lean_pitch`` unless, leaning (configuration
    ``q``), the vertical through the COG (m, (3,)) meets the hull of the palms' and soles' patches
    (``names``) ``HANDS_MARGIN_M`` inside."""

    corners = contact_corners(robot, q, names)
    margin = float(
        zmp_margin_on_floor(
            cog[None], np.stack([corners[n] for n in names])[None], np.ones((1, len(names)), dtype=bool)
        )[0]
    )
    if margin < HANDS_MARGIN_M:
        raise MotionSpecError(
            f"leaning by {p.lean_pitch:.2f} rad puts the COG {margin * 1e3:.0f} mm inside the palms' and "
            f"soles' polygon (at least {HANDS_MARGIN_M * 1e3:.0f} mm): lean further or put the palms back "
            "(palm_forward)",
            field="params.lean_pitch",
        )
