"""Sitting: contact patches on links that are not limb end effectors (thighs, pelvis), the enhanced ZMP
with the seat as a contact (paper section 3.4), and the env's ZMP measured on the desired plane.

The seated robot is H5 with a patch under each thigh (the thigh link's underside: its cylinder's
radius below the axis, halfway down the thigh) and one under the pelvis (the torso box's bottom).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import linprog
from test_support import _lp_feasible

from h5gym.dynamics.kinematics import frame_poses, rotation_to_quaternion
from h5gym.dynamics.robot import Robot, build_robot
from h5gym.dynamics.support import contact_corners, equilibrium_check
from h5gym.dynamics.zmp import GRAVITY, multibody_zmp
from h5gym.errors import MotionSpecError, RobotDescriptionError
from h5gym.motion.loader import load_motion
from h5gym.scene import Box
from h5gym.sim import ENGINES, engine_available, world_class

UP = np.array([0.0, 0.0, 1.0])
#: Thigh cylinder radius of H5 (h5_params.yaml), m; the seated patch's centre from the hip, m.
THIGH_RADIUS_M = 0.05
THIGH_PATCH_CENTRE_M = 0.07
#: The seated contacts: the back of each thigh's underside, from 0.02 to 0.12 m below the hip
#: (patch x along the thigh, z out of the seat when the thigh is horizontal), and the pelvis (the
#: torso box's bottom).
_THIGH = {
    "size": [0.10, 0.04],
    "xyz": [-THIGH_RADIUS_M, 0.0, -THIGH_PATCH_CENTRE_M],
    "rpy": [0, math.pi / 2, 0],
}
SEAT_CONTACTS = {
    "l_thigh": {**_THIGH, "link": "l_leg3_link"},
    "r_thigh": {**_THIGH, "link": "r_leg3_link"},
    "pelvis": {"size": [0.18, 0.30], "link": "torso", "xyz": [0.0, 0.0, -0.08]},
}
#: Torso pitch of the seated start (leaning a little forward), rad.
SIT_PITCH_RAD = 0.5
#: Shoulder pitch of the seated posture: the arms forward over the thighs, rad.
ARMS_FORWARD_RAD = 0.6
#: Largest random COG acceleration of the LP comparison along x and y, m/s²: about half the
#: wrenches leave the seat-and-feet polygon.
ACC_X, ACC_Y = 8.0, 6.0
#: Friction coefficient of the linear programme. The check tests no friction (as the paper): the
#: cones are wide enough for every wrench drawn (|f_xy| / f_z < 1.3).
MU = 3.0


@pytest.fixture(scope="module")
def seated(h5: Robot) -> Robot:
    """H5 with the thigh and pelvis patches."""
    description = copy.deepcopy(h5.description)
    description["contacts"].update(copy.deepcopy(SEAT_CONTACTS))
    return build_robot(h5.urdf, description)


def _seated_posture(robot: Robot, torso_pitch: float, knee: float, seat: float) -> np.ndarray:
    """Thighs horizontal on a seat at ``seat`` (m), shanks at ``knee`` (rad), soles flat on the floor,
    arms reaching forward over the thighs (clear of the seat).

    The hip pitch makes the thighs horizontal whatever the torso pitch; the ankle pitch makes the
    soles level; the torso is placed so that the thigh undersides are at ``seat`` and the soles'
    height is what it is (the seat is chosen to put them on the floor by :func:`_seat_for`).
    """
    q = robot.neutral()
    q[3:7] = rotation_to_quaternion(pin.rpy.rpyToMatrix(0.0, torso_pitch, 0.0)[None])[0]
    for side in ("l", "r"):
        q[robot.q_index(f"{side}_hip_pitch")] = -math.pi / 2 - torso_pitch
        q[robot.q_index(f"{side}_knee_pitch")] = knee
        q[robot.q_index(f"{side}_ankle_pitch")] = math.pi / 2 - knee
        q[robot.q_index(f"{side}_shoulder_pitch")] = -ARMS_FORWARD_RAD
    pos, _ = frame_poses(robot, q[None], ["l_thigh"])
    q[2] += seat - pos[0, 0, 2]
    return q


def _on_floor(robot: Robot, torso_pitch: float, knee: float) -> tuple[np.ndarray, float]:
    """The seated posture whose soles are on the floor, and its seat height, m."""
    q = _seated_posture(robot, torso_pitch, knee, 0.0)
    sole, _ = frame_poses(robot, q[None], ["l_sole"])
    seat = -float(sole[0, 0, 2])
    q[2] += seat
    return q, seat


def _parallel_lp(force: np.ndarray, moment_o: np.ndarray, corners: np.ndarray, normal: np.ndarray) -> bool:
    """Forces λ_k f (λ_k ≥ 0) at the corners (N, 3) and a free couple about ``normal`` balancing the
    wrench: the section 3.4 criterion on one plane, as a linear programme."""
    ref = corners.mean(axis=0)
    unit = force / np.linalg.norm(force)
    a_eq = np.zeros((4, len(corners) + 1))
    a_eq[0, :-1] = 1.0
    a_eq[1:, :-1] = np.cross(corners - ref, unit).T
    a_eq[1:, -1] = normal
    b_eq = np.concatenate([[1.0], (moment_o - np.cross(ref, force)) / np.linalg.norm(force)])
    bounds = [(0.0, None)] * len(corners) + [(None, None)]
    result = linprog(np.zeros(a_eq.shape[1]), A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
    assert result.status in (0, 2), result.message
    return bool(result.status == 0)


@pytest.mark.parametrize("seat", [("l_thigh", "r_thigh"), ("pelvis",)], ids=["thighs", "pelvis"])
def test_seated_check_agrees_with_the_lp(seated: Robot, seat: tuple[str, ...]) -> None:
    """Thighs on a seat (or the pelvis, its patch pitched with the torso), soles on the floor, random
    seated postures (torso pitch 0-0.6 rad, knee 1.2-2.0 rad, arms anywhere) and COG accelerations.

    The check agrees both ways, off a 1 mm band at the polygon edges, with the linear programme of
    its own criterion (forces parallel to f at the corners of some candidate plane's contacts, a
    free couple about that plane's normal); and it is sound against contact forces in friction
    cones (μ = MU): it never claims a wrench they cannot carry. It is not necessary: measured with
    this seed, on the thighs, it misses 72 of the 200 wrenches the cones carry (friction at the seat
    and the feet, 0.33 m apart in height, adds couples the plane test does not use).
    """
    rng = np.random.default_rng(31)
    model = seated.model
    data = model.createData()
    arms = [seated.limb_for(r) for r in ("left_arm", "right_arm")]
    names = ["l_sole", "r_sole", *seat]
    counts = {"equilibrated": 0, "not": 0, "band": 0, "two_planes": 0}
    for _ in range(200):
        q, seat_z = _on_floor(seated, rng.uniform(0.0, 0.6), rng.uniform(1.2, 2.0))
        for arm in arms:
            q[arm.q_index] = rng.uniform(arm.lower, arm.upper)
        corners = contact_corners(seated, q, names)
        for name in ("l_sole", "r_sole", "l_thigh", "r_thigh"):
            points = contact_corners(seated, q, [name])[name]
            assert np.allclose(points[:, 2], 0.0 if "sole" in name else seat_z, atol=1e-9)
        cog = pin.centerOfMass(model, data, q)
        acc = rng.uniform(-1.0, 1.0, 3) * [ACC_X, ACC_Y, 2.0]
        force = seated.mass * (acc + GRAVITY * UP)
        moment = np.cross(cog, force) + rng.uniform(-1.0, 1.0, 3)
        result = equilibrium_check(force, moment, corners)
        _, rot = frame_poses(seated, q[None], names)
        normals = {name: rot[0, k][:, 2] for k, name in enumerate(names)}  # the pelvis's is pitched
        assert result.equilibrated <= _lp_feasible(force, moment, corners, normals, MU)
        if abs(result.margin) < 1e-3:
            counts["band"] += 1
            continue
        lp = any(
            force @ plane.normal > 0.0 and _parallel_lp(force, moment, plane.corners, plane.normal)
            for plane in result.planes
        )
        assert result.equilibrated == lp, f"margin {result.margin:.4f} m, LP {lp}"
        counts["equilibrated" if lp else "not"] += 1
        counts["two_planes"] += result.equilibrated and not result.plane.coplanar
    assert counts["equilibrated"] > 25 and counts["not"] > 25 and counts["two_planes"] > 20, counts


def test_seated_start_is_statically_stable(seated: Robot) -> None:
    """At rest, seated leaning a little forward with the shanks vertical, the COG's vertical meets the slanted
    plane of seat and feet well inside the seat-and-feet polygon, and inside no smaller one: the
    seat and the feet both carry the body."""
    q, seat = _on_floor(seated, SIT_PITCH_RAD, math.pi / 2)
    assert 0.30 < seat < 0.40
    cog = pin.centerOfMass(seated.model, seated.model.createData(), q)
    force = seated.mass * GRAVITY * UP
    names = ["l_sole", "r_sole", "l_thigh", "r_thigh"]
    result = equilibrium_check(force, np.cross(cog, force), contact_corners(seated, q, names))
    assert result.equilibrated and result.margin > 0.03, result.margin
    assert result.plane is not None and set(result.plane.contacts) >= {"l_thigh", "r_thigh"}
    feet_only = [
        m
        for p, m in zip(result.planes, result.margins, strict=True)
        if set(p.contacts) <= {"l_sole", "r_sole"}
    ]
    assert max(feet_only) < 0.0, "the feet alone would hold the body: not sitting"


@pytest.mark.parametrize("engine", ENGINES)
def test_engines_sense_the_thighs_on_a_seat(seated: Robot, engine: str) -> None:
    """Held seated on a box (put 2 mm above it and let down, not dropped), the thigh
    patches and the soles carry the weight between them, each thigh's centre of pressure is on its
    patch, and the ZMP on the plane of seat and feet is the check's, inside their polygon."""
    q, seat = _on_floor(seated, SIT_PITCH_RAD, math.pi / 2)
    hip, _ = frame_poses(seated, q[None], ["l_leg3_link"])
    front = float(hip[0, 0, 0]) + 0.12  # the seat's front edge under the thigh patches' front
    box = Box(name="seat", size=(0.3, 0.28, seat), position=(front - 0.15, 0.0, 0.5 * seat))
    q[2] += 0.002  # settle, not dropped: 2 mm above
    if not engine_available(engine):
        pytest.skip(f"{engine} is not installed")
    with world_class(engine)(seated, scene=[box]) as world:
        world.reset(q)
        targets = np.tile(q[7:], (1000, 1))
        world.run(targets, np.zeros_like(targets))
        sensing = world.sensing()
        q_end, _ = world.state()
        if engine == "pybullet":  # the pelvis's patch frame, from the base pose, as Pinocchio's
            pelvis = world._placed_patch_frames()[list(seated.contacts).index("pelvis")]  # type: ignore[attr-defined]
            pos, rot = frame_poses(seated, q_end[None], ["pelvis"])
            np.testing.assert_allclose(pelvis[0], pos[0, 0], atol=1e-6)
            np.testing.assert_allclose(np.reshape(pelvis[1], (3, 3)), rot[0, 0], atol=1e-6)
    k = {n: i for i, n in enumerate(sensing.contact_names)}
    # The thighs' contact points lie on their patches (patch coordinates 0-1: the placed frames).
    on_thighs = [
        (u, w) for patch, u, w, _ in sensing.pressure_points if patch in (k["l_thigh"], k["r_thigh"])
    ]
    assert on_thighs and all(-0.01 <= u <= 1.01 and abs(w - 0.5) < 0.1 for u, w in on_thighs), on_thighs
    force = sensing.normal_force
    weight = seated.mass * GRAVITY
    assert force[k["l_thigh"]] > 0.15 * weight and force[k["r_thigh"]] > 0.15 * weight, force
    assert force[k["l_sole"]] > 0.08 * weight and force[k["r_sole"]] > 0.08 * weight, force
    assert force[k["pelvis"]] < 1.0 and force[k["l_palm"]] < 1.0
    np.testing.assert_allclose(force.sum(), weight, rtol=0.02)
    assert np.linalg.norm(q_end[:3] - q[:3]) < 0.01, "the robot did not stay seated"
    corners = contact_corners(seated, q_end, ["l_sole", "r_sole", "l_thigh", "r_thigh"])
    for name in ("l_thigh", "r_thigh"):
        lo, hi = corners[name].min(axis=0), corners[name].max(axis=0)
        assert np.all(sensing.cop[k[name], :2] >= lo[:2] - 1e-6) and np.all(
            sensing.cop[k[name], :2] <= hi[:2] + 1e-6
        )
    result = equilibrium_check(sensing.total_force, sensing.total_moment, corners)
    assert result.equilibrated and not result.plane.coplanar
    np.testing.assert_allclose(
        sensing.zmp_on(result.plane.origin, result.plane.normal), result.zmp, atol=1e-9
    )


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        (
            {"size": [0.2, 0.04], "link": "l_thigh_link"},
            "contacts: l_thigh: link: no link 'l_thigh_link' in the URDF",
        ),
        (
            {"size": [0.2, 0.04], "link": "torso", "xyz": [0.0, 0.0]},
            "contacts: l_thigh: xyz: expected three numbers",
        ),
        ({"size": [0.2, 0.04], "lnk": "torso"}, "contacts: l_thigh: unknown field 'lnk'"),
        ({"size": [0.2, 0.04]}, "contacts: l_thigh: not the end effector of a limb"),
    ],
)
def test_bad_link_contact_is_one_line(h5: Robot, spec: dict, needle: str) -> None:
    description = copy.deepcopy(h5.description)
    description["contacts"]["l_thigh"] = spec
    with pytest.raises(RobotDescriptionError) as err:
        build_robot(h5.urdf, description)
    assert needle in str(err.value) and "\n" not in str(err.value), str(err.value)


@pytest.mark.slow
def test_env_measures_the_zmp_on_the_slanted_plane() -> None:
    """The stand-up's played motion at zero action: where the desired ZMP is on the slanted plane
    of soles and palms, ``zmp_measured`` (the contact wrench's ZMP on that plane) matches the
    generator's multibody ZMP of the plan on it within the servo's tracking error, and closer than
    the floor ZMP (``zmp_floor``) does.

    Bound: 4 mm RMS and 20 mm at any control step. The joint PD servo tracks the planned COG to
    0.7 mm (measured: 0.3 mm RMS), but the ZMP also carries the COG's acceleration error times
    (COG height / g) ≈ 0.07 s²: the servo's lag at the phase boundaries of the push and the turn
    (accelerations changing over 0.1 s) gives up to 14 mm there (measured: 2.1 mm RMS, 13.7 mm
    at the end of the push, t = 1.65 s).
    """
    env = gym.make("H5StandUpArms-v0", compensator=False)
    plan = env.unwrapped.plan
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    rows = []
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        rows.append((info["time_s"], info["zmp_measured"], info["zmp_floor"]))
        if terminated or truncated:
            break
    env.close()
    assert not terminated
    t = np.array([r[0] for r in rows])
    measured, floor = np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
    q = np.concatenate([plan.traj.q[:, :7], plan.joints], axis=1)
    reference, _ = multibody_zmp(plan.robot, q, plan.traj.dt, plan.traj.zmp_ref, plan.traj.support_normal)
    i = np.minimum(np.round(t / plan.traj.dt).astype(int), len(plan.t) - 1)
    slanted = plan.traj.support_normal[i, 2] < 1.0 - 1e-12
    slanted[:5] = False  # the first steps: the contacts are still being loaded
    assert slanted.sum() > 300
    error = np.linalg.norm(measured[slanted, :2] - reference[i[slanted], :2], axis=1)
    floor_error = np.linalg.norm(floor[slanted, :2] - reference[i[slanted], :2], axis=1)
    rms = float(np.sqrt(np.mean(error**2)))
    assert rms < 0.004 and error.max() < 0.02, (rms, error.max())
    assert rms < float(np.sqrt(np.mean(floor_error**2)))
    # On the floor the measured ZMP is the floor ZMP.
    np.testing.assert_array_equal(measured[~slanted & (t > 3.0)], floor[~slanted & (t > 3.0)])


def test_a_seat_too_low_is_one_line(tmp_path: Path) -> None:
    """A seat below the stand-up's range is one line naming the field; nothing is built. (Below
    0.32 m the hips would flex past l_hip_pitch's limit, -2.3 rad, while rising: the build of a
    0.30 m seat, bypassing the range, fails at t = 2.02 s.)"""
    path = tmp_path / "low_seat.yaml"
    path.write_text("plugin: stand_up_arms\nrobot: h5\nparams: {seat_height: 0.25}\n")
    with pytest.raises(MotionSpecError) as err:
        load_motion(path)
    message = str(err.value)
    assert message == f"{path}:3: params.seat_height: must be >= 0.32, got 0.25", message
