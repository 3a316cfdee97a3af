"""Unitree G1 and Romeo from the example-robot-data package (``make setup-robots``): the same masses
and inertias in Pinocchio and PyBullet, ``h5gym robot --json``, walks equilibrated to 1 mm (checked by
an independent ZMP) and played in PyBullet at zero action. H5 runs the engine comparison too."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from reference import link_sum_zmp
from robots_extra import needs_robots

from h5gym.cli import main
from h5gym.eval.rollout import rollout
from h5gym.pipeline import generate
from h5gym.robots import load_robot
from h5gym.sim.world import H5World

ROBOT_MOTIONS = Path(__file__).resolve().parents[1] / "motions" / "robots"
EXAMPLE_ROBOTS = [pytest.param(name, marks=needs_robots) for name in ("g1", "romeo")]


def _pybullet_inertias(world: H5World, robot_link_joint: dict[str, int], n_joints: int) -> np.ndarray:
    """Per Pinocchio joint: mass (kg), first moment m·c (kg·m) and inertia about the world origin
    (kg·m²) of the PyBullet links it carries, from PyBullet's link states: (n_joints, 13)."""
    c, body = world.client, world.body_id
    out = np.zeros((n_joints, 13))
    base_pos, base_orn = c.getBasePositionAndOrientation(body)
    names = [c.getBodyInfo(body)[0].decode()]
    poses = [(base_pos, base_orn)]
    for j in range(c.getNumJoints(body)):
        names.append(c.getJointInfo(body, j)[12].decode())
        state = c.getLinkState(body, j, computeForwardKinematics=1)
        poses.append((state[0], state[1]))  # the link's inertial (centre of mass) frame
    for link, (name, (pos, orn)) in enumerate(zip(names, poses, strict=True)):
        mass, _, diag = c.getDynamicsInfo(body, link - 1)[:3]
        rot = np.reshape(c.getMatrixFromQuaternion(orn), (3, 3))
        com = np.asarray(pos)
        inertia = rot @ np.diag(diag) @ rot.T + mass * (com @ com * np.eye(3) - np.outer(com, com))
        out[robot_link_joint[name]] += np.concatenate([[mass], mass * com, inertia.ravel()])
    return out


@pytest.mark.parametrize("name", ["h5", *EXAMPLE_ROBOTS])
def test_pinocchio_and_pybullet_have_the_same_masses_and_inertias(name: str) -> None:
    robot = load_robot(name)
    model = robot.model
    data = model.createData()
    q = robot.neutral()
    q[:3] = [0.1, -0.2, 1.0]
    q[3:7] = [0.0, 0.0, np.sin(0.2), np.cos(0.2)]
    pin.forwardKinematics(model, data, q)
    expected = np.zeros((model.njoints, 13))
    for j in range(1, model.njoints):
        inertia = data.oMi[j].act(model.inertias[j])
        com = np.asarray(inertia.lever)
        about_origin = np.asarray(inertia.inertia) + inertia.mass * (
            com @ com * np.eye(3) - np.outer(com, com)
        )
        expected[j] = np.concatenate([[inertia.mass], inertia.mass * com, about_origin.ravel()])
    link_joint = {frame.name: frame.parentJoint for frame in model.frames if frame.type == pin.FrameType.BODY}
    with H5World(robot) as world:
        world.reset(q)
        measured = _pybullet_inertias(world, link_joint, model.njoints)
    scale = np.maximum(np.abs(expected).max(axis=0), 1e-9)
    np.testing.assert_allclose(measured / scale, expected / scale, rtol=0.0, atol=1e-6)
    assert measured[:, 0].sum() == pytest.approx(robot.mass, rel=1e-9)


@needs_robots
@pytest.mark.parametrize(
    ("name", "ik", "height_m"),
    [("g1", "numeric", 1.32), ("romeo", "closed_form", 1.40)],  # the makers' published heights
)
def test_robot_json(name: str, ik: str, height_m: float, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robot", "--robot", name, "--json"]) == 0
    facts = json.loads(capsys.readouterr().out)
    assert {limb["method"] for limb in facts["ik"].values()} == {ik}
    assert set(facts["roles"]) == {"left_leg", "right_leg"}
    assert facts["height_from"] == "collision"
    assert facts["height_m"] == pytest.approx(height_m, abs=0.01)


@pytest.mark.slow
@needs_robots
@pytest.mark.parametrize("name", ["g1", "romeo"])
def test_walk_equilibrates_to_1_mm_by_an_independent_zmp(name: str) -> None:
    generated = generate(ROBOT_MOTIONS / f"{name}_walk.yaml", threads=1)
    result = generated.result
    assert result.stop_reason == "tolerance", result.error_history_mm
    assert result.final_error_mm <= 1.0
    wbt = result.wbt
    zmp = link_sum_zmp(wbt.robot, result.q, wbt.dt, wbt.zmp_ref, wbt.support_normal)
    error_mm = 1e3 * np.linalg.norm((zmp - wbt.zmp_ref)[2:-2], axis=1)
    assert error_mm.mean() <= 1.0


@pytest.mark.slow
@needs_robots
@pytest.mark.parametrize("name", ["g1", "romeo"])
def test_walk_plays_at_zero_action_without_falling(name: str) -> None:
    env = gym.make("H5Motion-v0", motion=str(ROBOT_MOTIONS / f"{name}_walk.yaml"))
    try:
        assert env.unwrapped.physics_hz == load_robot(name).servo_hz  # the robot file's servo rate
        record, _ = rollout(env)
    finally:
        env.close()
    assert not record.fell
    assert record.zmp_rms_mm <= 15.0
    assert record.distance_m == pytest.approx(record.planned_distance_m, abs=0.03)
