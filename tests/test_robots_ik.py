"""The numeric limb IK: equal to the closed form on H5, FK(IK(x)) = x where the closed form does not
apply (a hip with offset axes, Unitree G1), out-of-reach and out-of-limit poses named, dispatch."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml
from robots_extra import needs_robots

from h5gym.dynamics.kinematics import LimbTargets, frame_poses, rotation_to_quaternion
from h5gym.dynamics.numeric_ik import NumericLimbTargets, chain_fk, numeric_limb_ik
from h5gym.dynamics.robot import Limb, Robot, build_robot
from h5gym.errors import InfeasibleMotionError, RobotDescriptionError
from h5gym.robots import BUILTIN, load_robot

N = 200


def _torso(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Torso positions (n, 3), m, near 0.7 m high and orientations (n, 3, 3) within 0.3 rad of upright."""
    pos = rng.uniform([-0.2, -0.2, 0.5], [0.2, 0.2, 0.9], (n, 3))
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(0.0, 0.3, n)
    k = np.zeros((n, 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k -= np.swapaxes(k, 1, 2)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return pos, np.eye(3) + s * k + (1.0 - c) * (k @ k)


def _fk(robot: Robot, limb: Limb, torso_pos: np.ndarray, torso_rot: np.ndarray, angles: np.ndarray):
    """End-effector poses by Pinocchio's forward kinematics: positions (n, 3), rotations (n, 3, 3)."""
    q = np.tile(robot.neutral(), (len(angles), 1))
    q[:, :3] = torso_pos
    q[:, 3:7] = rotation_to_quaternion(torso_rot)
    q[:, limb.q_index] = angles
    pos, rot = frame_poses(robot, q, [limb.end_effector])
    return pos[:, 0], rot[:, 0]


def _near_start(limb: Limb, rng: np.random.Generator, n: int, start: np.ndarray) -> np.ndarray:
    """Angles (n, 6) within 0.3 rad of ``start``, inside the limits, the middle joint bent >= 0.2 rad."""
    angles = np.clip(start + rng.uniform(-0.3, 0.3, (n, 6)), limb.lower, limb.upper)
    angles[:, 3] = limb.bend * np.maximum(limb.bend * angles[:, 3], 0.2)
    return angles


def _start(limb: Limb) -> np.ndarray:
    """A bent starting posture: the limb's standing angles, or the elbow bent for an arm without any."""
    start = limb.q_start.copy()
    if abs(start[3]) < 0.2:
        start[3] = 0.8 * limb.bend
    return start


def _offset_hip_robot() -> Robot:
    """H5 with each hip roll axis 2 cm outward and 3 cm below the hip yaw axis: no closed form."""
    h5 = load_robot("h5")
    root = ET.fromstring(h5.urdf)
    for joint in root.iter("joint"):
        if joint.get("name") in ("l_hip_roll", "r_hip_roll"):
            side = 1.0 if joint.get("name", "").startswith("l") else -1.0
            origin = joint.find("origin")
            assert origin is not None
            origin.set("xyz", f"0 {0.02 * side} -0.03")
    return build_robot(ET.tostring(root, encoding="unicode"), yaml.safe_load(BUILTIN["h5"].read_text()))


@pytest.mark.parametrize("limb_name", ["left_leg", "right_leg", "left_arm", "right_arm"])
def test_numeric_ik_equals_the_closed_form_on_h5(h5: Robot, limb_name: str) -> None:
    limb = h5.limbs[limb_name]
    assert limb.ik == "closed_form"
    rng = np.random.default_rng(17)
    start = _start(limb)
    angles = _near_start(limb, rng, N, start)
    torso_pos, torso_rot = _torso(rng, N)
    end_pos, end_rot = _fk(h5, limb, torso_pos, torso_rot, angles)
    closed = LimbTargets.from_poses(limb, torso_rot, end_pos, end_rot).solve(torso_pos)
    numeric = numeric_limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot, q0=np.tile(start, (N, 1)))
    np.testing.assert_allclose(numeric, closed, rtol=0.0, atol=1e-6)
    np.testing.assert_allclose(numeric, angles, rtol=0.0, atol=1e-6)


def test_chain_fk_is_pinocchios(h5: Robot) -> None:
    """The numeric IK's own forward kinematics against Pinocchio's, off the closed form's geometry."""
    robot = _offset_hip_robot()
    limb = robot.limbs["left_leg"]
    rng = np.random.default_rng(3)
    angles = rng.uniform(limb.lower, limb.upper, (N, 6))
    torso_pos, torso_rot = _torso(rng, N)
    pos, rot, _, _ = chain_fk(limb, torso_pos, torso_rot, angles)
    ref_pos, ref_rot = _fk(robot, limb, torso_pos, torso_rot, angles)
    np.testing.assert_allclose(pos, ref_pos, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(rot, ref_rot, rtol=0.0, atol=1e-12)


def _check_fk_of_ik(robot: Robot, limb: Limb, seed: int) -> None:
    rng = np.random.default_rng(seed)
    angles = _near_start(limb, rng, N, limb.q_start)
    torso_pos, torso_rot = _torso(rng, N)
    end_pos, end_rot = _fk(robot, limb, torso_pos, torso_rot, angles)
    targets = LimbTargets.from_poses(limb, torso_rot, end_pos, end_rot)
    assert isinstance(targets, NumericLimbTargets)  # dispatched: the closed form does not apply
    solved = targets.solve(torso_pos, check_limits=False)
    pos, rot = _fk(robot, limb, torso_pos, torso_rot, solved)
    np.testing.assert_allclose(pos, end_pos, rtol=0.0, atol=1e-6)
    np.testing.assert_allclose(rot, end_rot, rtol=0.0, atol=1e-6)
    # Warm-started from that solution, a second solve gives the same angles.
    np.testing.assert_allclose(targets.solve(torso_pos, check_limits=False), solved, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("limb_name", ["left_leg", "right_leg"])
def test_fk_of_numeric_ik_is_the_target_with_offset_hips(limb_name: str) -> None:
    robot = _offset_hip_robot()
    limb = robot.limbs[limb_name]
    assert (limb.ik, limb.ik_reason) == ("numeric", "proximal and distal axes do not intersect")
    _check_fk_of_ik(robot, limb, 5)


@needs_robots
@pytest.mark.parametrize("limb_name", ["left_leg", "right_leg"])
def test_fk_of_numeric_ik_is_the_target_on_g1(limb_name: str) -> None:
    robot = load_robot("g1")
    limb = robot.limbs[limb_name]
    assert limb.ik == "numeric"
    _check_fk_of_ik(robot, limb, 11)


def test_out_of_reach_names_the_limb_and_the_time(h5: Robot) -> None:
    limb = h5.limbs["left_leg"]
    n = 5
    torso_pos = np.tile([0.0, 0.0, 0.7], (n, 1))
    rot = np.tile(np.eye(3), (n, 1, 1))
    end_pos = np.tile([0.0, 0.09, 0.0], (n, 1))
    end_pos[3, 2] = -0.5  # 1.2 m below the torso: the leg reaches 0.6 m + the foot
    t = np.arange(n) * 0.1
    with pytest.raises(InfeasibleMotionError) as info:
        numeric_limb_ik(limb, torso_pos, rot, end_pos, rot, t=t)
    assert info.value.limb == "left_leg" and info.value.time_s == pytest.approx(0.3)
    assert "out of reach" in info.value.reason


def test_a_pose_beyond_the_joint_limits_names_the_joint(h5: Robot) -> None:
    limb = h5.limbs["left_leg"]
    angles = np.array([[0.0, 0.0, -0.4, limb.upper[3] + 0.3, -0.4, 0.0]])  # knee past its limit
    torso_pos, torso_rot = np.array([[0.0, 0.0, 0.7]]), np.eye(3)[None]
    end_pos, end_rot = _fk(h5, limb, torso_pos, torso_rot, angles)
    with pytest.raises(InfeasibleMotionError) as info:
        numeric_limb_ik(limb, torso_pos, torso_rot, end_pos, end_rot, q0=angles - 0.1, t=np.array([2.5]))
    assert info.value.limb == "left_leg" and info.value.time_s == pytest.approx(2.5)
    assert info.value.reason.startswith(f"joint {limb.joints[3]} needs ")


def test_one_sample_solve_is_the_trajectory_solve_at_that_sample() -> None:
    robot = _offset_hip_robot()
    limb = robot.limbs["left_leg"]
    rng = np.random.default_rng(8)
    angles = _near_start(limb, rng, 20, limb.q_start)
    torso_pos, torso_rot = _torso(rng, 20)
    end_pos, end_rot = _fk(robot, limb, torso_pos, torso_rot, angles)
    targets = NumericLimbTargets.from_poses(limb, torso_rot, end_pos, end_rot)
    moved = torso_pos + np.array([0.01, -0.02, 0.0])
    whole = targets.solve(moved, check_limits=False)
    for k in (0, 7, 19):
        one = targets.solve_sample(k, tuple(moved[k]), limb.q_start)
        np.testing.assert_allclose(one, whole[k], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(targets.subset(slice(5, 9)).solve(moved[5:9]), whole[5:9], atol=1e-9)


def test_the_robot_file_chooses_the_ik(tmp_path) -> None:
    robot = _offset_hip_robot()
    description = yaml.safe_load(BUILTIN["h5"].read_text())
    description["limbs"]["left_leg"]["ik"] = "closed_form"
    with pytest.raises(RobotDescriptionError) as info:
        build_robot(robot.urdf, description)
    assert str(info.value) == (
        "limbs: left_leg: ik: closed_form needs another geometry: proximal and distal axes do not intersect"
    )
    description = yaml.safe_load(BUILTIN["h5"].read_text())
    description["limbs"]["left_arm"]["ik"] = "numeric"
    h5 = build_robot(load_robot("h5").urdf, description)
    assert (h5.limbs["left_arm"].ik, h5.limbs["left_arm"].ik_reason) == (
        "numeric",
        "requested in the robot file",
    )
    assert h5.limbs["right_arm"].ik == "closed_form"
