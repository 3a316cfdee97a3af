"""Multibody ZMP against analytic cases and against an independent sum over the links.

Both implementations of :mod:`h5gym.dynamics.zmp` are checked: :func:`multibody_zmp` (centroidal
momentum) and :class:`ZmpEvaluator` (batched RNEA on a reduced model, the generator's). The
reference wrench is built here from link poses only (``pin.forwardKinematics`` + ``data.oMi``) and
finite differences, without Pinocchio's dynamics or centroidal functions.
"""

from __future__ import annotations

import numpy as np
import pytest
from reference import link_states, link_sum_wrench
from scipy.spatial.transform import Rotation

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import GRAVITY, ZmpEvaluator, multibody_zmp, plane_zmp

FLOOR = (np.zeros(3), np.array([0.0, 0.0, 1.0]))


def _slanted_plane(rng: np.random.Generator, max_tilt_rad: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    axis = rng.normal(size=3)
    axis[2] = 0.0
    tilt = Rotation.from_rotvec(rng.uniform(0.1, max_tilt_rad) * axis / np.linalg.norm(axis))
    return rng.uniform(-0.2, 0.2, 3), tilt.apply([0.0, 0.0, 1.0])


def _random_posture(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    model = robot.model
    q = robot.neutral()
    q[:3] = rng.uniform([-0.3, -0.3, 0.6], [0.3, 0.3, 0.9])
    q[3:7] = Rotation.from_rotvec(rng.uniform(-0.4, 0.4, 3)).as_quat()
    q[7:] = rng.uniform(model.lowerPositionLimit[7:], model.upperPositionLimit[7:])
    return q


def _cog(robot: Robot, q: np.ndarray) -> np.ndarray:
    com, _, mass, _ = link_states(robot, q)
    return np.einsum("b,tbi->ti", mass, com) / mass.sum()


def _evaluator_zmp(
    robot: Robot, q: np.ndarray, dt: float, point: np.ndarray, normal: np.ndarray
) -> np.ndarray:
    rot = Rotation.from_quat(q[:, 3:7]).as_matrix()
    wrench = ZmpEvaluator(robot, q, rot, dt).wrench(q)
    return plane_zmp(wrench.force, wrench.moment(point), point, normal)


def _both_zmps(
    robot: Robot, q: np.ndarray, dt: float, point: np.ndarray, normal: np.ndarray
) -> dict[str, np.ndarray]:
    return {
        "multibody_zmp": multibody_zmp(robot, q, dt, point, normal)[0],
        "ZmpEvaluator": _evaluator_zmp(robot, q, dt, point, normal),
    }


def test_static_posture_zmp_is_cog_ground_projection(robot: Robot) -> None:
    rng = np.random.default_rng(11)
    for _ in range(4):
        q = np.tile(_random_posture(robot, rng), (7, 1))
        cog = _cog(robot, q[:1])[0]
        for name, zmp in _both_zmps(robot, q, 0.01, *FLOOR).items():
            np.testing.assert_allclose(zmp, np.tile([cog[0], cog[1], 0.0], (7, 1)), atol=1e-9, err_msg=name)


def test_static_posture_zmp_on_slanted_plane_is_cog_projected_along_gravity(robot: Robot) -> None:
    rng = np.random.default_rng(12)
    for _ in range(4):
        q = np.tile(_random_posture(robot, rng), (5, 1))
        point, normal = _slanted_plane(rng)
        cog = _cog(robot, q[:1])[0]
        expect = cog - np.array([0.0, 0.0, (cog - point) @ normal / normal[2]])
        assert (expect - point) @ normal == pytest.approx(0.0, abs=1e-12)
        for name, zmp in _both_zmps(robot, q, 0.01, point, normal).items():
            np.testing.assert_allclose(zmp, np.tile(expect, (5, 1)), atol=1e-9, err_msg=name)


def test_translating_rigid_body_gives_cart_table_zmp(robot: Robot) -> None:
    """Base x, y sinusoids with fixed joints: p = c - c_z c̈ / g, c̈ analytic."""
    rng = np.random.default_rng(13)
    dt = 1e-3
    t = np.arange(0.0, 1.0 + dt / 2, dt)
    amp, omega = np.array([0.05, 0.03]), 2.0 * np.pi * np.array([1.5, 1.1])
    q = np.tile(_random_posture(robot, rng), (len(t), 1))
    q[:, :2] += amp * np.sin(omega * t[:, None])
    acc = -amp * omega**2 * np.sin(omega * t[:, None])
    cog = _cog(robot, q)
    expect = np.column_stack([cog[:, :2] - cog[:, 2:3] * acc / GRAVITY, np.zeros(len(t))])
    assert np.ptp(expect[:, 0] - cog[:, 0]) > 0.05  # the dynamic term is large
    for name, zmp in _both_zmps(robot, q, dt, *FLOOR).items():
        np.testing.assert_allclose(zmp[1:-1], expect[1:-1], atol=1e-5, err_msg=name)


def _smooth_motion(robot: Robot, rng: np.random.Generator, t: np.ndarray) -> np.ndarray:
    """Every joint and the torso (position and orientation) moving along random sinusoids."""
    model = robot.model
    low, high = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    n = len(low)
    phase = 2.0 * np.pi * (rng.uniform(0.3, 1.5, n) * t[:, None] + rng.uniform(0.0, 1.0, n))
    q = np.empty((len(t), model.nq))
    q[:, 7:] = 0.5 * (low + high) + 0.3 * (high - low) * np.sin(phase)
    q[:, :3] = [0.1, 0.05, 0.7] + 0.05 * np.sin(
        2 * np.pi * np.array([0.7, 1.1, 0.9]) * t[:, None] + np.array([0.0, 1.0, 2.0])
    )
    rotvec = np.column_stack(
        [
            0.3 * np.sin(2 * np.pi * 0.8 * t),
            0.2 * np.sin(2 * np.pi * 1.2 * t + 1.0),
            0.6 * np.sin(2 * np.pi * 0.5 * t + 2.0),
        ]
    )
    q[:, 3:7] = Rotation.from_rotvec(rotvec).as_quat()
    return q


def test_whole_body_motion_zmp_matches_link_sum(robot: Robot) -> None:
    rng = np.random.default_rng(14)
    dt = 2e-3
    t = np.arange(300) * dt
    q = _smooth_motion(robot, rng, t)
    force, moment_o = link_sum_wrench(robot, q, dt)
    inner = slice(3, -3)
    slanted = _slanted_plane(rng)
    for point, normal in (FLOOR, slanted):
        expect = plane_zmp(force, moment_o - np.cross(point, force), point, normal)
        spinless = plane_zmp(force, np.cross(_cog(robot, q) - point, force), point, normal)
        assert np.abs(spinless - expect)[inner].max() > 2e-3  # link spin matters in this motion
        for name, zmp in _both_zmps(robot, q, dt, point, normal).items():
            np.testing.assert_allclose(zmp[inner], expect[inner], atol=1e-4, err_msg=name)
            np.testing.assert_allclose((zmp - point) @ normal, 0.0, atol=1e-12)


def test_evaluator_locks_only_constant_joints(robot: Robot) -> None:
    """Joints constant in the reference are locked, the rest still move: same wrench as the full model."""
    rng = np.random.default_rng(15)
    dt = 2e-3
    t = np.arange(200) * dt
    q = _smooth_motion(robot, rng, t)
    still = [robot.q_index(j) for j in (*robot.limbs["right_arm"].joints, robot.joint_names[-1])]
    q[:, still] = q[0, still]
    rot = Rotation.from_quat(q[:, 3:7]).as_matrix()
    evaluator = ZmpEvaluator(robot, q, rot, dt)
    assert evaluator.model.nq == robot.model.nq - len(still)
    assert evaluator.mass == pytest.approx(robot.mass)
    force, moment_o = link_sum_wrench(robot, q, dt)
    wrench = evaluator.wrench(q)
    inner = slice(3, -3)
    np.testing.assert_allclose(wrench.force[inner], force[inner], atol=0.05)  # N, of ~300 N
    point, normal = FLOOR
    expect = plane_zmp(force, moment_o, point, normal)
    np.testing.assert_allclose(
        plane_zmp(wrench.force, wrench.moment(point), point, normal)[inner], expect[inner], atol=1e-4
    )
    np.testing.assert_allclose(evaluator.cog(q[::50]), _cog(robot, q[::50]), atol=1e-12)


def test_moved_wrench_is_the_wrench_of_the_assembled_configurations(robot: Robot) -> None:
    """Moving the root and some joints of the reference gives the full path's wrench to the bit,
    whichever joints an earlier call moved (their reference values come back); locked joints
    cannot be moved."""
    rng = np.random.default_rng(16)
    dt = 2e-3
    t = np.arange(120) * dt
    q = _smooth_motion(robot, rng, t)
    rot = Rotation.from_quat(q[:, 3:7]).as_matrix()
    legs = [robot.limbs[name].q_index for name in ("left_leg", "right_leg")]
    still = robot.limbs["right_arm"].q_index
    q[:, still] = q[0, still]
    evaluator = ZmpEvaluator(robot, q, rot, dt, movable=np.concatenate(legs))
    for moved in ([legs[0]], [legs[1]], legs, []):  # another set each time
        other = q.copy()
        other[:, :2] += rng.normal(scale=0.01, size=(len(t), 2))
        for index in moved:
            other[:, index] += rng.normal(scale=0.05, size=(len(t), len(index)))
        joints = [(index, other[:, index]) for index in moved]
        after_moved = evaluator.moved_wrench(other[:, :3], joints)
        expect = evaluator.wrench(other)
        after_full = evaluator.moved_wrench(other[:, :3], joints)
        for got in (after_moved, after_full):
            np.testing.assert_array_equal(got.force, expect.force)
            np.testing.assert_array_equal(got.moment_origin, expect.moment_origin)
    with pytest.raises(ValueError, match="locked"):
        evaluator.moved_wrench(q[:, :3], [(still, q[:, still])])
