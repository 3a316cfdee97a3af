"""The PyBullet world agrees with the Pinocchio model, and its sensors measure the right ZMP."""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest

import h5gym
from h5gym.dynamics.kinematics import limb_ik, rotation_to_quaternion
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import GRAVITY
from h5gym.sim import DisplayUnavailableError, FallCriterion, H5World, JointTargets, SimulationError, play
from h5gym.trajfile import TrajectoryFile


@pytest.fixture(scope="module")
def robot() -> Robot:
    return h5gym.load_robot("h5")


def standing(robot: Robot, torso_dx: float = 0.0) -> np.ndarray:
    """Nominal standing q: torso at the standing height (shifted forward by ``torso_dx``, m), each
    sole flat on the floor under its hip, arms and the other joints at their standing values."""
    q = robot.neutral()
    q[:3] = [torso_dx, 0.0, robot.standing_torso_height]
    for name, angle in robot.standing_joints.items():
        q[robot.q_index(name)] = angle
    eye = np.eye(3)[None]
    for limb in robot.limbs.values():
        if limb.name.endswith("leg"):
            sole = np.array([[0.0, limb.root_offset[1], 0.0]])
            q[limb.q_index] = limb_ik(limb, q[None, :3], eye, sole, eye)[0]
    return q


def cog_of(robot: Robot, q: np.ndarray) -> np.ndarray:
    return np.asarray(pin.centerOfMass(robot.model, robot.model.createData(), q))


def hold(world: H5World, q: np.ndarray, duration_s: float) -> None:
    world.reset(q)
    for _ in range(round(duration_s * world.physics_hz)):
        world.step(q[7:])


def test_inertias_match_pinocchio(robot: Robot) -> None:
    """Every body's mass, COM and inertia (world frame, bent posture) equal Pinocchio's."""
    rng = np.random.default_rng(1)
    q = robot.neutral()
    q[:3] = [0.2, -0.1, 0.9]
    q[3:7] = rotation_to_quaternion(pin.rpy.rpyToMatrix(0.3, -0.2, 0.5)[None])[0]
    q[7:] = rng.uniform(-0.4, 0.4, size=len(q) - 7)
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    with H5World(robot) as world:
        world.reset(q)
        c, body = world.client, world.body_id
        assert world.mass == pytest.approx(robot.mass, abs=1e-12)
        per_joint = {j: pin.Inertia.Zero() for j in range(1, model.njoints)}
        links = [(-1, c.getBodyInfo(body)[0].decode())] + [
            (j, c.getJointInfo(body, j)[12].decode()) for j in range(c.getNumJoints(body))
        ]
        for link, name in links:
            mass, _, diagonal = c.getDynamicsInfo(body, link)[:3]
            if link == -1:
                com, orn = c.getBasePositionAndOrientation(body)
            else:
                com, orn = c.getLinkState(body, link, computeForwardKinematics=1)[:2]
            rot = np.array(c.getMatrixFromQuaternion(orn)).reshape(3, 3)
            joint = model.frames[model.getFrameId(name, pin.BODY)].parentJoint
            per_joint[joint] += pin.Inertia(mass, np.array(com), rot @ np.diag(diagonal) @ rot.T)
        for j, inertia in per_joint.items():
            expected = data.oMi[j].act(model.inertias[j])
            np.testing.assert_allclose(inertia.matrix(), expected.matrix(), atol=1e-9, err_msg=model.names[j])
        np.testing.assert_allclose(world.cog(), cog_of(robot, q), atol=1e-9)


def test_reset_round_trips_configuration_and_velocity(robot: Robot) -> None:
    rng = np.random.default_rng(2)
    q = robot.neutral()
    q[:3] = [0.1, 0.05, 0.8]
    q[3:7] = rotation_to_quaternion(pin.rpy.rpyToMatrix(-0.4, 0.3, 1.2)[None])[0]
    q[7:] = rng.uniform(-0.5, 0.5, size=len(q) - 7)
    v = rng.normal(size=robot.model.nv)
    with H5World(robot) as world:
        world.reset(q, v)
        np.testing.assert_allclose(world.configuration(), q, atol=1e-9)
        np.testing.assert_allclose(world.velocity(), v, atol=1e-9)


def test_standing_zmp_is_cog_projection(robot: Robot) -> None:
    """Held 2 s on the floor: no fall, ZMP under the COG, feet carrying the weight."""
    q = standing(robot)
    with H5World(robot) as world:
        world.reset(q)
        errors = []
        for k in range(2000):
            world.step(q[7:])
            if k >= 1500:
                zmp = world.sensing().zmp
                errors.append(np.linalg.norm(zmp[:2] - cog_of(robot, world.configuration())[:2]))
        sensing = world.sensing()
        q_end = world.configuration()
    assert not FallCriterion.for_robot(robot).fallen(q_end)
    assert abs(q_end[2] - q[2]) < 0.01
    assert max(errors) < 0.005
    soles = [k for k, name in enumerate(sensing.contact_names) if robot.contacts[name].limb.endswith("leg")]
    assert sensing.normal_force[soles].sum() == pytest.approx(robot.mass * GRAVITY, rel=0.02)
    np.testing.assert_allclose(sensing.cell_forces.sum(axis=(1, 2)), sensing.normal_force, atol=1e-9)
    for k in soles:  # each foot carries half the weight, its centre of pressure inside its sole
        contact = robot.contacts[sensing.contact_names[k]]
        assert sensing.normal_force[k] == pytest.approx(robot.mass * GRAVITY / 2, rel=0.1)
        hip_y = robot.limb_of(contact.name).root_offset[1]
        assert abs(sensing.cop[k, 0]) < contact.size[0] / 2
        assert abs(sensing.cop[k, 1] - hip_y) < contact.size[1] / 2


def test_zmp_follows_a_static_cog_shift(robot: Robot) -> None:
    """Torso 3 cm forward, soles fixed: the ZMP moves forward by the COG shift."""
    shifts = {}
    for dx in (0.0, 0.03):
        q = standing(robot, dx)
        with H5World(robot) as world:
            hold(world, q, 2.0)
            shifts[dx] = (world.sensing().zmp, cog_of(robot, world.configuration()))
    zmp_shift = shifts[0.03][0] - shifts[0.0][0]
    cog_shift = shifts[0.03][1] - shifts[0.0][1]
    assert cog_shift[0] > 0.015
    assert abs(zmp_shift[0] - cog_shift[0]) < 0.003
    assert abs(zmp_shift[1]) < 0.002


def test_sensing_cells_bin_the_pressure_where_the_centre_of_pressure_is(robot: Robot) -> None:
    """Torso 3 cm forward and 2 cm left: each sole's cell-weighted centre (cell centres in the
    sole frame by Pinocchio's FK) lies within half a cell of its centre of pressure."""
    q = standing(robot, 0.03)
    q[1] += 0.02
    with H5World(robot, sensor_grid=(5, 4)) as world:
        hold(world, q, 1.0)
        sensing = world.sensing()
        q_end = world.configuration()
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_end)
    nx, ny = 5, 4
    for k, name in enumerate(sensing.contact_names):
        if sensing.normal_force[k] < 10.0:
            continue
        contact = robot.contacts[name]
        pose = data.oMf[robot.frame_id(contact.frame)]
        cop = pose.rotation.T @ (sensing.cop[k] - pose.translation)
        sx, sy = contact.size
        x = (np.arange(nx) + 0.5) / nx * sx - sx / 2
        y = (np.arange(ny) + 0.5) / ny * sy - sy / 2
        cells = sensing.cell_forces[k]
        assert cells.sum() == pytest.approx(sensing.normal_force[k], abs=1e-9)
        centre = np.array([x @ cells.sum(axis=1), y @ cells.sum(axis=0)]) / cells.sum()
        assert abs(centre[0] - cop[0]) <= sx / nx / 2 and abs(centre[1] - cop[1]) <= sy / ny / 2
        assert abs(cop[0]) > sx / nx / 2  # off the middle cell: a swapped or mirrored axis would show


def test_mass_scale_changes_the_measured_weight(robot: Robot) -> None:
    with H5World(robot, mass_scale=1.2) as world:
        assert world.mass == pytest.approx(1.2 * robot.mass)
        hold(world, standing(robot), 0.5)
        assert world.sensing().total_force[2] == pytest.approx(1.2 * robot.mass * GRAVITY, rel=0.02)


def test_gains_and_mass_scale_by_name(robot: Robot) -> None:
    torso_mass = robot.model.inertias[1].mass
    with H5World(robot, kp={"l_knee_pitch": 123.0}, mass_scale={robot.torso: 1.5}) as world:
        assert world.kp[world.joint_names.index("l_knee_pitch")] == 123.0
        assert world.kp[world.joint_names.index("r_knee_pitch")] != 123.0
        assert world.mass == pytest.approx(robot.mass + 0.5 * torso_mass)
    with pytest.raises(SimulationError, match="no joint named knee"):
        H5World(robot, kd={"knee": 1.0})
    with pytest.raises(SimulationError, match="no link"):
        H5World(robot, mass_scale={"tail": 1.1})


def test_contact_forces_and_push_balance_the_momentum(robot: Robot) -> None:
    """Newton on the whole robot under a sideways push: Σ (contact force + push + weight) Δt is the
    change of m ċ (friction forces included, with their sign)."""
    q = standing(robot)
    push = np.array([15.0, -10.0, 0.0])
    with H5World(robot) as world:
        hold(world, q, 0.3)
        world.apply_push(push, 1.0)
        forces, cogs = [], []
        for _ in range(500):
            world.step(q[7:])
            forces.append(world.sensing().total_force)
            cogs.append(world.cog())
    cog = np.array(cogs)
    mass = robot.mass
    dt = world.dt
    v_start = (cog[51] - cog[49]) / (2 * dt)
    v_end = (cog[451] - cog[449]) / (2 * dt)
    impulse = (np.array(forces[51:451]) + push + [0.0, 0.0, -mass * GRAVITY]).sum(axis=0) * dt
    np.testing.assert_allclose(impulse, mass * (v_end - v_start), atol=0.01)  # N·s
    assert np.abs(impulse[:2]).max() < 0.5 * np.abs(push[:2] * 400 * dt).max()  # friction resists


def test_run_is_step_after_step(robot: Robot) -> None:
    """``run`` over m rows of targets is m ``step`` calls, bit for bit (a push in progress too)."""
    q = standing(robot)
    rng = np.random.default_rng(4)
    q_targets = q[7:] + rng.normal(0.0, 0.05, (40, len(q) - 7))
    v_targets = rng.normal(0.0, 0.5, q_targets.shape)
    finals = []
    for batched in (False, True):
        with H5World(robot) as world:
            world.reset(q)
            world.apply_push(np.array([20.0, -10.0, 0.0]), 0.02)
            if batched:
                world.run(q_targets, v_targets)
            else:
                for q_target, v_target in zip(q_targets, v_targets, strict=True):
                    world.step(q_target, v_target)
            finals.append((*world.state(), world.joint_torque(), world.time_s))
    for a, b in zip(*finals, strict=True):
        np.testing.assert_array_equal(a, b)


def test_worlds_do_not_interfere(robot: Robot) -> None:
    """Two worlds stepped alternately: the second behaves exactly as when alone."""
    q = standing(robot)

    def run(world: H5World, other: H5World | None) -> np.ndarray:
        world.reset(q)
        if other is not None:
            other.reset(standing(robot, 0.02))
            other.apply_push(np.array([40.0, 20.0, 0.0]), 0.2)
        world.apply_push(np.array([0.0, -15.0, 0.0]), 0.1)
        states = []
        for _ in range(300):
            if other is not None:
                other.step(np.zeros(len(q) - 7))
            world.step(q[7:])
            states.append(np.concatenate([world.configuration(), world.sensing().zmp]))
        return np.array(states)

    with H5World(robot) as alone:
        reference = run(alone, None)
    with H5World(robot) as first, H5World(robot) as second:
        together = run(second, first)
    np.testing.assert_allclose(together, reference, rtol=0, atol=1e-12)


def static_trajectory(robot: Robot, duration_s: float, dt: float, reverse_joints: bool) -> TrajectoryFile:
    """The standing posture held for ``duration_s``, optionally with the joint columns reversed."""
    q = standing(robot)
    t = np.arange(round(duration_s / dt) + 1) * dt
    names = list(robot.joint_names)
    order = list(range(len(names)))[::-1] if reverse_joints else list(range(len(names)))
    q_file = np.tile(np.concatenate([q[:7], q[7:][order]]), (len(t), 1))
    zmp = np.tile(np.append(cog_of(robot, q)[:2], 0.0), (len(t), 1))
    contact_names = tuple(robot.contacts)
    return TrajectoryFile(
        t=t,
        q=q_file,
        joint_names=tuple(names[k] for k in order),
        zmp_ref=zmp,
        zmp=zmp,
        support_normal=np.tile([0.0, 0.0, 1.0], (len(t), 1)),
        contact_names=contact_names,
        contacts=np.array([[c.endswith("sole") for c in contact_names]] * len(t)),
        robot_urdf=robot.urdf,
        robot_description=robot.description,
    )


def test_joint_targets_interpolate_linearly(robot: Robot) -> None:
    traj = static_trajectory(robot, 0.02, 0.005, reverse_joints=False)
    q = traj.q.copy()
    q[:, 7] = [0.0, 0.1, 0.3, 0.3, 0.2]
    traj = TrajectoryFile(**{**traj.__dict__, "q": q})
    targets = JointTargets.from_trajectory(traj, robot.joint_names, 1000.0)
    np.testing.assert_array_equal(targets.sample_steps, [0, 5, 10, 15, 20])
    np.testing.assert_allclose(targets.q[targets.sample_steps, 0], q[:, 7], atol=1e-12)
    np.testing.assert_allclose(targets.q[7, 0], 0.1 + 0.4 * 0.2, atol=1e-12)
    np.testing.assert_allclose(targets.v[:5, 0], 20.0)
    np.testing.assert_allclose(targets.v[15:, 0], -20.0)


def test_play_maps_joints_by_name_and_logs_every_sample(robot: Robot) -> None:
    """A file whose joint columns are in reverse order plays as the standing posture."""
    traj = static_trajectory(robot, 1.0, 0.01, reverse_joints=True)
    with H5World(robot) as world:
        log = play(world, traj, settle_s=0.3)
    np.testing.assert_array_equal(log.t, traj.t)
    assert log.q.shape == (len(traj.t), robot.model.nq)
    assert log.fall_time_s is None
    assert np.nanmax(log.zmp_error) < 0.005
    np.testing.assert_allclose(log.torso_position[-1], traj.q[0, :3], atol=0.01)


def test_play_detects_a_fall(robot: Robot) -> None:
    traj = static_trajectory(robot, 2.0, 0.01, reverse_joints=False)
    with H5World(robot, kp=0.0, kd=0.0) as world:  # limp: the robot collapses
        log = play(world, traj, settle_s=0.0)
    assert log.fall_time_s is not None and log.fall_time_s < 2.0
    assert log.fell[-1] and not log.fell[:-1].any()
    assert len(log.t) < len(traj.t)


def test_render_gives_an_rgb_frame(robot: Robot) -> None:
    with H5World(robot) as world:
        world.reset(standing(robot))
        image = world.render(64, 48)
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert image.std() > 5  # the robot and the floor, not a blank frame


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="DISPLAY matters to X11 only")
def test_gui_without_display_raises(robot: Robot, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(DisplayUnavailableError):
        H5World(robot, gui=True)
