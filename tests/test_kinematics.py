"""Analytic limb IK against Pinocchio's forward kinematics, on H5 and on the second humanoid.

Reachable targets are the FK (``pin.framesForwardKinematics``) of random in-limit joint angles with a
random torso pose, so they are reachable by construction.
"""

from __future__ import annotations

import math
import re
import zlib
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from h5gym.dynamics.kinematics import LimbTargets, limb_ik, limb_ik_sample
from h5gym.dynamics.robot import Limb, Robot
from h5gym.errors import InfeasibleMotionError

LIMBS = ("left_leg", "right_leg", "left_arm", "right_arm")
N_SAMPLES = 150
#: Keep sampled roll joints and the middle joint this far from their branch boundaries, rad.
BRANCH_CLEARANCE = 0.1


def _seed(*parts: str) -> int:
    """A seed fixed by the test's parameters (``hash`` of a str changes from run to run)."""
    return zlib.crc32("/".join(parts).encode())


def _torso(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    pos = rng.uniform(-1.0, 1.0, (n, 3))
    rot = Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()
    return pos, rot


def _fk(
    robot: Robot, limb: Limb, torso_pos: np.ndarray, torso_rot: np.ndarray, angles: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """End-effector poses (T, 3), (T, 3, 3) of the limb angles (T, 6), by Pinocchio."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(limb.end_effector)
    pos = np.empty((len(angles), 3))
    rot = np.empty((len(angles), 3, 3))
    for i in range(len(angles)):
        q = robot.neutral()
        q[:3] = torso_pos[i]
        q[3:7] = Rotation.from_matrix(torso_rot[i]).as_quat()
        q[limb.q_index] = angles[i]
        pin.framesForwardKinematics(model, data, q)
        pos[i] = data.oMf[fid].translation
        rot[i] = data.oMf[fid].rotation
    return pos, rot


def _unique_branch_angles(limb: Limb, rng: np.random.Generator, n: int) -> np.ndarray:
    """In-limit angles on the IK's branch: |rolls| < π/2, middle joint flexed by ``limb.bend``."""
    low, high = limb.lower.copy(), limb.upper.copy()
    roll_max = np.pi / 2 - BRANCH_CLEARANCE
    for k in (1, 5):
        low[k], high[k] = max(low[k], -roll_max), min(high[k], roll_max)
    if limb.bend > 0:
        low[3] = max(low[3], BRANCH_CLEARANCE)
    else:
        high[3] = min(high[3], -BRANCH_CLEARANCE)
    return rng.uniform(low, high, (n, 6))


@pytest.mark.parametrize("limb_name", LIMBS)
def test_fk_of_ik_is_the_target(robot: Robot, limb_name: str) -> None:
    limb = robot.limbs[limb_name]
    rng = np.random.default_rng(_seed(robot.name, limb_name))
    angles = rng.uniform(limb.lower, limb.upper, (N_SAMPLES, 6))
    torso_pos, torso_rot = _torso(rng, N_SAMPLES)
    end_pos, end_rot = _fk(robot, limb, torso_pos, torso_rot, angles)
    solved = limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot, check_limits=False)
    pos, rot = _fk(robot, limb, torso_pos, torso_rot, solved)
    np.testing.assert_allclose(pos, end_pos, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(rot, end_rot, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("limb_name", LIMBS)
def test_ik_reproduces_unique_joint_angles(robot: Robot, limb_name: str) -> None:
    limb = robot.limbs[limb_name]
    rng = np.random.default_rng(_seed(robot.name, limb_name, "unique"))
    angles = _unique_branch_angles(limb, rng, N_SAMPLES)
    torso_pos, torso_rot = _torso(rng, N_SAMPLES)
    end_pos, end_rot = _fk(robot, limb, torso_pos, torso_rot, angles)
    solved = limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot)  # limits checked: must not raise
    np.testing.assert_allclose(solved, angles, rtol=0.0, atol=1e-7)


def test_ik_solves_reachable_arm_pose_with_shoulder_roll_past_90_degrees(h5: Robot) -> None:
    limb = h5.limbs["left_arm"]
    angles = np.array([[0.2, 1.7, -0.5, -1.0, 0.3, 0.2]])  # every angle inside the limits
    assert np.all((angles >= limb.lower) & (angles <= limb.upper))
    torso_pos, torso_rot = np.zeros((1, 3)), np.eye(3)[None]
    end_pos, end_rot = _fk(h5, limb, torso_pos, torso_rot, angles)
    solved = limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot)
    np.testing.assert_allclose(solved, angles, atol=1e-7)


def test_distal_pitch_is_wrapped_into_minus_pi_pi(second_humanoid: Robot) -> None:
    """Deep elbow flexion with upper arm longer than forearm: the wrist pitch must not come out 2π off.

    With a > b and the elbow past arccos(-b/a), the angle of the bent segment pair exceeds π/2 and
    ``-atan2(...) - alpha`` leaves (-π, π]; the IK then returned 4.78 rad for a -1.50 rad wrist
    pitch and raised "joint LeftWristPitch needs 4.780 rad, outside its limits" for a reachable pose.
    """
    arm = second_humanoid.limbs["left_arm"]
    assert arm.upper_length > arm.lower_length
    lower = arm.lower.copy()
    lower[3] = -3.0  # an elbow that folds further, as a robot may have
    limb = replace(arm, lower=lower)
    angles = np.array([[-0.2, 0.7, 0.3, -2.7, -1.5, 0.4]])
    torso_pos, torso_rot = np.zeros((1, 3)), np.eye(3)[None]
    end_pos, end_rot = _fk(second_humanoid, limb, torso_pos, torso_rot, angles)
    np.testing.assert_allclose(limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot), angles, atol=1e-7)
    row = LimbTargets.from_poses(limb, torso_rot, end_pos, end_rot).sample_rows()[0]
    np.testing.assert_allclose(limb_ik_sample(limb, row, (0.0, 0.0, 0.0)), angles[0], atol=1e-7)


@pytest.mark.parametrize("limb_name", LIMBS)
def test_single_sample_ik_is_the_vectorised_ik(robot: Robot, limb_name: str) -> None:
    """The control loop's float IK gives the vectorised IK's angles, and FK puts them on target.

    All in-limit angles (so both proximal branches occur; the distal-pitch wrap is checked with
    the deep elbow flexion above), the torso moved up to 5 cm from where the targets were made, as
    the compensator moves it.
    """
    limb = robot.limbs[limb_name]
    rng = np.random.default_rng(_seed(robot.name, limb_name, "sample"))
    angles = rng.uniform(limb.lower, limb.upper, (N_SAMPLES, 6))
    torso_pos, torso_rot = _torso(rng, N_SAMPLES)
    end_pos, end_rot = _fk(robot, limb, torso_pos, torso_rot, angles)
    targets = LimbTargets.from_poses(limb, torso_rot, end_pos, end_rot)
    moved = torso_pos + rng.uniform(-0.05, 0.05, (N_SAMPLES, 3))
    reach = np.linalg.norm(np.einsum("tij,tj->ti", targets.distal_rot_t, moved) + targets.anchor, axis=1)
    ok = np.abs(reach**2 - limb.upper_length**2 - limb.lower_length**2) < (
        2.0 * limb.upper_length * limb.lower_length
    )
    assert ok.sum() > N_SAMPLES // 2
    reachable = LimbTargets(limb, targets.distal_rot_t[ok], targets.anchor[ok], targets.rel0[ok])
    vectorised = reachable.solve(moved[ok], check_limits=False)
    rows = [row for row, keep in zip(targets.sample_rows(), ok, strict=True) if keep]
    single = np.array([limb_ik_sample(limb, row, tuple(x)) for row, x in zip(rows, moved[ok], strict=True)])
    np.testing.assert_allclose(single, vectorised, rtol=0.0, atol=1e-12)
    pos, rot = _fk(robot, limb, moved[ok], torso_rot[ok], single)
    np.testing.assert_allclose(pos, end_pos[ok], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(rot, end_rot[ok], rtol=0.0, atol=1e-9)


def test_single_sample_ik_out_of_reach_names_limb_and_time(h5: Robot) -> None:
    limb = h5.limbs["right_leg"]
    angles = np.array([[0.0, 0.0, -0.4, 0.8, -0.4, 0.0]])
    torso_pos, torso_rot = np.array([[0.0, 0.0, 0.6]]), np.eye(3)[None]
    end_pos, end_rot = _fk(h5, limb, torso_pos, torso_rot, angles)
    row = LimbTargets.from_poses(limb, torso_rot, end_pos, end_rot).sample_rows()[0]
    with pytest.raises(InfeasibleMotionError) as info:
        limb_ik_sample(limb, row, (0.0, 0.0, 2.0), 1.25)
    assert info.value.limb == "right_leg" and info.value.time_s == pytest.approx(1.25)
    assert "out of reach" in info.value.reason


def _valid_targets(robot: Robot, limb: Limb, n: int, seed: int):
    rng = np.random.default_rng(seed)
    angles = _unique_branch_angles(limb, rng, n)
    torso_pos = np.tile([0.1, -0.2, 0.8], (n, 1))
    torso_rot = np.tile(Rotation.from_euler("xyz", [0.1, 0.2, -0.3]).as_matrix(), (n, 1, 1))
    end_pos, end_rot = _fk(robot, limb, torso_pos, torso_rot, angles)
    return angles, torso_pos, torso_rot, end_pos, end_rot


@pytest.mark.parametrize("limb_name", LIMBS)
def test_unreachable_pose_names_limb_and_first_time(robot: Robot, limb_name: str) -> None:
    limb = robot.limbs[limb_name]
    _, torso_pos, torso_rot, end_pos, end_rot = _valid_targets(robot, limb, 8, 1)
    t = 0.25 + 0.01 * np.arange(8)
    proximal = torso_pos + np.einsum("tij,j->ti", torso_rot, limb.root_offset)
    for k in (3, 5):  # 2 m below the hip or shoulder
        end_pos[k] = proximal[k] - [0.0, 0.0, 2.0]
    with pytest.raises(InfeasibleMotionError) as info:
        limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot, t)
    assert info.value.limb == limb.name
    assert info.value.time_s == pytest.approx(t[3])
    assert "out of reach" in info.value.reason


def test_too_close_pose_is_unreachable(second_humanoid: Robot) -> None:
    limb = second_humanoid.limbs["left_leg"]
    assert limb.upper_length != limb.lower_length
    _, torso_pos, torso_rot, end_pos, end_rot = _valid_targets(second_humanoid, limb, 4, 2)
    t = np.arange(4) * 0.1
    proximal = torso_pos + np.einsum("tij,j->ti", torso_rot, limb.root_offset)
    distal = end_pos - np.einsum("tij,jk,k->ti", end_rot, limb.end_rotation.T, limb.end_position)
    end_pos[2] += proximal[2] - distal[2]  # the ankle at the hip: closer than |a - b|
    with pytest.raises(InfeasibleMotionError) as info:
        limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot, t)
    assert info.value.limb == "left_leg" and info.value.time_s == pytest.approx(0.2)


def _beyond_limit(limb: Limb, k: int) -> float:
    """An angle 0.2 rad past one of joint k's limits that the IK's branch can still return."""
    for value in (limb.upper[k] + 0.2, limb.lower[k] - 0.2):
        if k in (1, 5) and abs(value) >= np.pi / 2 - BRANCH_CLEARANCE:
            continue
        if k == 3 and limb.bend * value <= BRANCH_CLEARANCE:
            continue
        return float(value)
    pytest.skip(f"{limb.joints[k]}: its limits reach past the IK branch boundary")


@pytest.mark.parametrize("limb_name", LIMBS)
@pytest.mark.parametrize("joint", range(6))
def test_joint_limit_violation_names_the_joint(robot: Robot, limb_name: str, joint: int) -> None:
    limb = robot.limbs[limb_name]
    angles, torso_pos, torso_rot, _, _ = _valid_targets(robot, limb, 6, 3)
    t = 1.0 + 0.005 * np.arange(6)
    angles[[2, 4], joint] = _beyond_limit(limb, joint)
    end_pos, end_rot = _fk(robot, limb, torso_pos, torso_rot, angles)
    np.testing.assert_allclose(
        limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot, check_limits=False), angles, atol=1e-7
    )
    with pytest.raises(InfeasibleMotionError) as info:
        limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot, t)
    assert info.value.limb == limb.name
    assert info.value.time_s == pytest.approx(t[2])
    assert f"joint {limb.joints[joint]} " in info.value.reason


def _vertical_hint_mm(reason: str) -> float:
    """The torso's vertical move the out-of-reach reason gives, mm, signed (up positive)."""
    match = re.search(r"the torso ([0-9.e+-]+) mm (higher|lower) there would reach it", reason)
    assert match, reason
    return float(match.group(1)) * (1.0 if match.group(2) == "higher" else -1.0)


def _up(height_m: float) -> np.ndarray:
    """A vertical move of the torso, m, world frame."""
    return np.array([0.0, 0.0, height_m])


def _check_vertical_hint(limb: Limb, targets: LimbTargets, torso_pos: np.ndarray, side: str) -> None:
    """The reason's vertical move, applied with its printed precision to spare, reaches the pose (the
    IK solves it) and the same move short by that precision does not, in both closed forms, which
    give the same reason."""
    row = targets.sample_rows()[0]
    reasons = []
    for solve in (lambda p: targets.solve(p, check_limits=False), lambda p: limb_ik_sample(limb, row, p[0])):
        with pytest.raises(InfeasibleMotionError) as info:
            solve(torso_pos)
        reasons.append(info.value.reason)
        assert side in info.value.reason
        h_mm = _vertical_hint_mm(info.value.reason)
        slack_mm = 0.5 if abs(h_mm) >= 10.0 else 0.05 * abs(h_mm)  # the printed precision
        solve(torso_pos + _up((h_mm + math.copysign(slack_mm, h_mm)) * 1e-3))
        with pytest.raises(InfeasibleMotionError):
            solve(torso_pos + _up((h_mm - math.copysign(slack_mm, h_mm)) * 1e-3))
    assert reasons[0] == reasons[1]


def _tilted_pose(robot: Robot, limb: Limb, mid_rad: float) -> tuple[LimbTargets, np.ndarray]:
    """Targets of a pose with the middle joint at ``mid_rad`` (the other joints off zero, the torso
    turned), and its torso position."""
    angles = np.array([[0.05, 0.1, -0.2, limb.bend * mid_rad, -0.3, 0.1]])
    torso_pos = np.array([[0.1, -0.2, 0.8]])
    torso_rot = Rotation.from_euler("xyz", [0.1, 0.2, -0.3]).as_matrix()[None]
    end_pos, end_rot = _fk(robot, limb, torso_pos, torso_rot, angles)
    return LimbTargets.from_poses(limb, torso_rot, end_pos, end_rot), torso_pos


@pytest.mark.parametrize("limb_name", LIMBS)
def test_out_of_reach_says_how_far_down_the_torso_would_reach(robot: Robot, limb_name: str) -> None:
    """A nearly straight limb with the torso 30 mm higher: the reason says how much lower (about
    30 mm, less for the tilted limb) would reach, and that move does."""
    limb = robot.limbs[limb_name]
    targets, torso_pos = _tilted_pose(robot, limb, 0.02)
    _check_vertical_hint(limb, targets, torso_pos + _up(0.03), "beyond")


@pytest.mark.parametrize("limb_name", LIMBS)
def test_too_close_reason_says_how_far_the_torso_would_move(second_humanoid: Robot, limb_name: str) -> None:
    """The second humanoid's limbs (a != b) with the distal joint half-way into the |a - b| the
    folded limb reaches: the reason's vertical move reaches the pose."""
    limb = second_humanoid.limbs[limb_name]
    targets, torso_pos = _tilted_pose(second_humanoid, limb, 0.5)
    r = targets.distal_rot_t[0].T @ (targets.distal_rot_t[0] @ torso_pos[0] + targets.anchor[0])
    distance = float(np.linalg.norm(r))  # proximal minus distal joint, world frame
    near = abs(limb.upper_length - limb.lower_length)
    torso_in = torso_pos - r * (1.0 - 0.5 * near / distance)
    _check_vertical_hint(limb, targets, torso_in, "short of")
