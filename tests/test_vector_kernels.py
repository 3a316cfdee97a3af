"""The compiled loops of the vectorised MuJoCo environment against their references.

The whole-body COG and its velocity against Pinocchio's ``centerOfMass`` (another order of
operations: to 1e-12 m and 1e-11 m/s),
on H5, on a hand-built model with joint placements and unaligned revolute axes, and on G1 where
the robots extra is installed; the torso-offset IK's out-of-reach flag against the single
environment's IK, which raises there. The IK's and the servo's bits are checked through whole
episodes in tests/test_mujoco_vec.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from h5gym.sim import engine_available

if not engine_available("mujoco"):
    pytest.skip("the mujoco extra is not installed (make setup-mujoco)", allow_module_level=True)

import h5gym.envs.vector as vector
from h5gym.envs import make_env
from h5gym.envs.vector_kernels import center_of_mass
from h5gym.errors import H5GymError, InfeasibleMotionError
from h5gym.robots import load_robot

#: COG agreement with Pinocchio, m, and of its velocity, m/s.
COG_TOL, VELOCITY_TOL = 1e-12, 1e-11


def random_configurations(model: pin.Model, count: int, seed: int) -> np.ndarray:
    """``count`` configurations (count, nq): the root anywhere within 1 m, turned by a random unit
    quaternion, the joints anywhere in ±π."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, model.nq))
    q[:, :3] = rng.uniform(-1.0, 1.0, (count, 3))
    quaternion = rng.normal(size=(count, 4))
    q[:, 3:7] = quaternion / np.linalg.norm(quaternion, axis=1, keepdims=True)
    return q


def assert_cog_is_pinocchio(model: pin.Model, name: str, seed: int = 0) -> None:
    """The kernel's COG and COG velocity against Pinocchio's at random configurations and
    velocities (the root's linear velocity in the world frame for the kernel, MuJoCo's; in the
    root frame for Pinocchio), and the COG alone without velocities."""
    q = random_configurations(model, 50, seed)
    v = np.random.default_rng(seed + 100).uniform(-2.0, 2.0, (len(q), model.nv))
    tables = vector._cog_tables(model, name)
    out, velocity, alone = np.empty((len(q), 3)), np.empty((len(q), 3)), np.empty((len(q), 3))
    center_of_mass(q, v, *tables, out, velocity)
    center_of_mass(q, np.empty((0, 0)), *tables, alone, np.empty((0, 0)))
    data = model.createData()
    expected, expected_velocity = np.empty_like(out), np.empty_like(out)
    for i, (qi, vi) in enumerate(zip(q, v, strict=True)):
        local = vi.copy()
        local[:3] = pin.Quaternion(qi[6], *qi[3:6]).toRotationMatrix().T @ vi[:3]
        expected[i] = pin.centerOfMass(model, data, qi, local)
        expected_velocity[i] = data.vcom[0]
    np.testing.assert_allclose(out, expected, rtol=0, atol=COG_TOL)
    np.testing.assert_allclose(alone, out, rtol=0, atol=0)
    np.testing.assert_allclose(velocity, expected_velocity, rtol=0, atol=VELOCITY_TOL)
    assert np.abs(expected[:, :2] - q[:, :2]).max() > 0.01  # the bodies' offsets matter
    assert np.abs(expected_velocity - v[:, :3]).max() > 0.1  # and the joints' rates


def test_cog_of_h5_is_pinocchio() -> None:
    assert_cog_is_pinocchio(load_robot("h5").model, "h5")


def test_cog_with_placements_and_unaligned_axes_is_pinocchio() -> None:
    """A free-flying root with two branches: a revolute joint about a tilted axis, placed turned
    and shifted, then one about y beneath it; a third body on another branch about x."""
    model = pin.Model()
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    model.appendBodyToJoint(root, pin.Inertia.FromBox(5.0, 0.2, 0.3, 0.4), pin.SE3.Identity())
    turned = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.5, 1.1), np.array([0.1, -0.2, 0.05]))
    axis = np.array([0.3, -0.4, 0.866])
    first = model.addJoint(root, pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)), turned, "a")
    model.appendBodyToJoint(first, pin.Inertia.Random(), pin.SE3.Identity())
    second = model.addJoint(
        first, pin.JointModelRY(), pin.SE3(pin.rpy.rpyToMatrix(-0.2, 0.4, 0.0), np.ones(3)), "b"
    )
    model.appendBodyToJoint(second, pin.Inertia.Random(), pin.SE3.Identity())
    third = model.addJoint(root, pin.JointModelRX(), pin.SE3.Random(), "c")
    model.appendBodyToJoint(third, pin.Inertia.Random(), pin.SE3.Identity())
    assert_cog_is_pinocchio(model, "test", seed=1)


def test_cog_of_g1_is_pinocchio() -> None:
    try:
        robot = load_robot("g1")
    except H5GymError as error:
        pytest.skip(f"G1 needs the robots extra (make setup-robots): {error}")
    assert_cog_is_pinocchio(robot.model, "g1", seed=2)


def test_a_prismatic_joint_is_refused_in_one_line() -> None:
    model = pin.Model()
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    model.addJoint(root, pin.JointModelPZ(), pin.SE3.Identity(), "slider")
    with pytest.raises(H5GymError) as refused:
        vector._cog_tables(model, "test")
    assert "slider" in str(refused.value) and "\n" not in str(refused.value)


def test_out_of_reach_is_flagged_per_environment(short_walk: Path) -> None:
    """Of three offsets the middle one puts the legs out of reach: the single environment's IK
    raises for it, the batched one flags it (its row zero) and solves the others as the single
    one does."""
    env = make_env(short_walk, controller=None, engine="mujoco").unwrapped
    plan, times = env.plan, env._t_phys  # type: ignore[attr-defined]
    batched = vector._BatchedOffsetIK(
        plan.ik_limbs, np.asarray(plan.torso), plan.traj.dt, times, len(plan.robot.joint_names)
    )
    steps = np.array([10, 400, 801])
    offset = np.array([[0.01, -0.005], [0.6, 0.0], [-0.004, 0.008]])
    change, failed = batched.correction(steps, offset)
    assert failed.tolist() == [False, True, False]
    assert not change[1].any()
    single = env._ik  # type: ignore[attr-defined]
    with pytest.raises(InfeasibleMotionError):
        single.correction(float(times[steps[1]]), offset[1])
    for i in (0, 2):
        assert np.array_equal(change[i], single.correction(float(times[steps[i]]), offset[i]))
    env.close()


def test_contact_sensing_is_the_batch_sensing(short_walk: Path) -> None:
    """The compiled contact sensing against :meth:`MujocoBatch.sensing` (numpy), bit for bit, over
    a walk of three worlds with random actions (single and double support, one world pushed), and
    with no contact at all (the ZMP NaN, the moment zero)."""
    import gymnasium as gym

    from h5gym.envs.vector_kernels import contact_sensing
    from h5gym.sim.world import CONTACT_FORCE_THRESHOLD_N

    venv = gym.make_vec(
        "H5Motion-v0", num_envs=3, vectorization_mode="vector_entry_point", motion=str(short_walk),
        engine="mujoco", push_impulse_Ns=8.0,
    )  # fmt: skip
    venv.reset(seed=3)
    env = venv.unwrapped
    batch = env.batch  # type: ignore[attr-defined]
    robot, patches = vector._sensor_columns(batch.model, env.template.world.contact_names)  # type: ignore[attr-defined]
    rng = np.random.default_rng(0)

    def compare() -> int:
        out = [np.empty((3, 3)), np.empty((3, 3)), np.empty((3, len(patches))), np.empty((3, 3))]
        contact_sensing(batch.sensordata, robot, patches, batch.floor_height, CONTACT_FORCE_THRESHOLD_N, *out)
        expected = batch.sensing()
        for got, want in zip(
            out,
            (expected.total_force, expected.total_moment, expected.normal_force, expected.zmp),
            strict=True,
        ):
            assert np.array_equal(got, want, equal_nan=True)
        return int(np.count_nonzero(out[2] > CONTACT_FORCE_THRESHOLD_N))

    loaded = {compare()}
    for _ in range(120):
        venv.step(rng.uniform(-0.3, 0.3, (3, 2)).astype(np.float32))
        loaded.add(compare())
    assert len(loaded) > 1  # the number of loaded patches changed along the walk
    batch.sensordata[:] = 0.0  # no contact
    compare()
    venv.close()
