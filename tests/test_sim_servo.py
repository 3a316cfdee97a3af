"""The PyBullet servo: its PD law in floats, from the joint states at each physics step."""

from __future__ import annotations

import numpy as np
import pytest

import h5gym
from h5gym.dynamics.robot import Robot
from h5gym.sim import H5World


@pytest.fixture(scope="module")
def robot() -> Robot:
    return h5gym.load_robot("h5")


def _bent(robot: Robot) -> np.ndarray:
    """A configuration 5 cm above the floor with every joint off its neutral angle (rad)."""
    q = robot.neutral()
    q[2] = robot.standing_torso_height + 0.05
    q[7:] = np.random.default_rng(3).uniform(-0.2, 0.2, len(q) - 7)
    return q


def test_the_spring_torque_is_the_clipped_pd_law(robot: Robot) -> None:
    """After one step from rest, the spring torques are clip(k_p (q* − q), ±τ_max) of the joint
    angles the step started from, computed here independently with numpy (a sign flip, a missing
    clip or the damper's bound in place of the effort limit breaks it)."""
    with H5World(robot) as world:
        q = _bent(robot)
        world.reset(q)
        target = q[7:] + np.linspace(-0.5, 0.5, len(q) - 7)  # some joints saturate, some do not
        world.step(target)
        c, body = world.client, world.body_id
        index = {c.getJointInfo(body, j)[1].decode(): j for j in range(c.getNumJoints(body))}
        motor = c.getJointStates(body, [index[name] for name in world.joint_names])
        damper = np.array([s[3] for s in motor])  # the velocity motor's applied torque
        spring = world.joint_torque() - damper
        expected = np.clip(world.kp * (target - q[7:]), -world.effort_limit, world.effort_limit)
        assert (np.abs(expected) == world.effort_limit).any() and (
            np.abs(expected) < world.effort_limit
        ).any()
        np.testing.assert_array_equal(spring, expected)


def test_the_first_servo_step_after_state_or_a_restore_sees_the_current_joints(robot: Robot) -> None:
    """Reading the state before each step changes nothing, and after a ``restore_state`` the step
    starts from the restored joints, not from the states read before it (the same as a world that
    never moved on)."""
    q = _bent(robot)
    with H5World(robot) as a, H5World(robot) as b:
        for world in (a, b):
            world.reset(q)
            for _ in range(20):
                world.step(q[7:])
        saved = a.save_state()
        before = np.concatenate(a.state())
        for _ in range(5):  # a reads its state before each step, b does not
            a.state()
            a.step(q[7:])
            b.step(q[7:])
        np.testing.assert_array_equal(np.concatenate(a.state()), np.concatenate(b.state()))
        moved = np.concatenate(a.state())  # what a read last: stale after the restore
        assert not np.array_equal(moved, before)
        a.restore_state(saved)
        a.step(q[7:])
        after = np.concatenate(a.state())
    with H5World(robot) as fresh:
        fresh.reset(q)
        for _ in range(21):
            fresh.step(q[7:])
        np.testing.assert_array_equal(after, np.concatenate(fresh.state()))


def test_the_servo_sees_joints_moved_through_the_client(robot: Robot) -> None:
    """A joint moved through ``world.client`` between a ``state()`` and the next step: the step's
    spring torques are the PD law of the moved joints (a servo that reused the joint states read
    by ``state()`` would act on the old ones)."""
    with H5World(robot) as world:
        q = _bent(robot)
        world.reset(q)
        for _ in range(5):
            world.step(q[7:])
        world.state()
        c, body = world.client, world.body_id
        index = {c.getJointInfo(body, j)[1].decode(): j for j in range(c.getNumJoints(body))}
        joints = [index[name] for name in world.joint_names]
        c.resetJointState(body, joints[0], q[7] + 0.3)
        now = np.array([s[0] for s in c.getJointStates(body, joints)])
        target = q[7:]
        world.step(target)
        damper = np.array([s[3] for s in c.getJointStates(body, joints)])
        spring = world.joint_torque() - damper
        expected = np.clip(world.kp * (target - now), -world.effort_limit, world.effort_limit)
        # (spring + damper) - damper: rounding only; the moved joint's stale torque is ~k_p 0.3 off
        np.testing.assert_allclose(spring, expected, rtol=0, atol=1e-9)
