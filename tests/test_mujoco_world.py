"""The MuJoCo world agrees with the Pinocchio model and the URDF, and its sensors measure the right
forces; the tests that hold for both engines are in test_engines.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from h5gym.dynamics.kinematics import rotation_to_quaternion
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import GRAVITY
from h5gym.scene import Box
from h5gym.sim import SimulationError, engine_available

if not engine_available("mujoco"):
    pytest.skip("the mujoco extra is not installed (make setup-mujoco)", allow_module_level=True)

from robots_extra import needs_robots
from test_sim_world import cog_of, hold, standing

from h5gym.sim.mujoco_world import MujocoWorld


def bent(robot: Robot, seed: int) -> np.ndarray:
    """A configuration off the floor with the root turned and every joint bent."""
    rng = np.random.default_rng(seed)
    q = robot.neutral()
    q[:3] = [0.2, -0.1, 0.9]
    q[3:7] = rotation_to_quaternion(pin.rpy.rpyToMatrix(0.3, -0.2, 0.5)[None])[0]
    q[7:] = rng.uniform(-0.4, 0.4, size=len(q) - 7)
    return q


def test_inertias_match_pinocchio(robot: Robot) -> None:
    """Every body's mass, COM and inertia (world frame, bent posture), summed per Pinocchio joint,
    equal Pinocchio's: H5 and the second humanoid."""
    q = bent(robot, 1)
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    with MujocoWorld(robot) as world:
        world.reset(q)
        m, d = world.model, world.data
        assert world.mass == pytest.approx(robot.mass, abs=1e-12)
        per_joint = {j: pin.Inertia.Zero() for j in range(1, model.njoints)}
        for body in range(1, m.nbody):
            rot = d.ximat[body].reshape(3, 3)
            joint = model.frames[model.getFrameId(m.body(body).name, pin.BODY)].parentJoint
            per_joint[joint] += pin.Inertia(
                m.body_mass[body], d.xipos[body].copy(), rot @ np.diag(m.body_inertia[body]) @ rot.T
            )
        for j, inertia in per_joint.items():
            expected = data.oMi[j].act(model.inertias[j])
            np.testing.assert_allclose(inertia.matrix(), expected.matrix(), atol=1e-9, err_msg=model.names[j])
        np.testing.assert_allclose(world.cog(), cog_of(robot, q), atol=1e-9)


def test_joint_and_torque_limits_are_the_urdf_ones(robot: Robot) -> None:
    model = robot.model
    with MujocoWorld(robot) as world:
        m = world.model
        for k, name in enumerate(world.joint_names):
            joint = model.joints[model.getJointId(name)]
            jid = m.joint(name).id
            assert m.jnt_limited[jid]
            lower, upper = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            np.testing.assert_allclose(m.jnt_range[jid], [lower, upper], atol=1e-12, err_msg=name)
            effort = model.effortLimit[joint.idx_v]
            np.testing.assert_allclose(m.actuator(name).forcerange, [-effort, effort], err_msg=name)
            assert world.effort_limit[k] == effort
        assert m.nq == model.nq and m.nv == model.nv  # the free joint and one hinge per joint


def test_sensing_cells_are_sites_at_the_cell_centres(robot: Robot) -> None:
    """Each contact patch carries its nx × ny cells as sites, centred where ContactSensing's
    cells are, in the world by Pinocchio's frame poses (12 per sole by default)."""
    q = bent(robot, 6)
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    with MujocoWorld(robot) as world:
        world.reset(q)
        nx, ny = world.sensor_grid
        assert nx * ny == 12
        for name, contact in robot.contacts.items():
            pose = data.oMf[robot.frame_id(contact.frame)]
            sx, sy = contact.size
            for i in range(nx):
                for j in range(ny):
                    centre = [(i + 0.5) * sx / nx - sx / 2, (j + 0.5) * sy / ny - sy / 2, 0.0]
                    site = world.data.site(f"{name}_cell_{i}_{j}")
                    np.testing.assert_allclose(site.xpos, pose.act(np.array(centre)), atol=1e-12)


def test_reset_round_trips_configuration_and_velocity(h5: Robot) -> None:
    q = bent(h5, 2)
    v = np.random.default_rng(3).normal(size=h5.model.nv)
    with MujocoWorld(h5) as world:
        world.reset(q, v)
        np.testing.assert_allclose(world.configuration(), q, atol=1e-12)
        np.testing.assert_allclose(world.velocity(), v, atol=1e-12)
        # The root velocity in the root frame, as Pinocchio's: the torso origin's world velocity.
        data = h5.model.createData()
        pin.forwardKinematics(h5.model, data, q, v)
        linear = world.data.qvel[:3]
        np.testing.assert_allclose(linear, data.oMi[1].rotation @ data.v[1].linear, atol=1e-12)


def test_servo_torque_is_the_clipped_pd_law(h5: Robot) -> None:
    """One step from rest with targets off the posture: τ = clip(k_p (q* − q) + k_d (q̇* − q̇), ±τ_max)."""
    q = standing(h5)
    rng = np.random.default_rng(5)
    q_target = q[7:] + rng.normal(0.0, 0.02, len(q) - 7)
    v_target = rng.normal(0.0, 0.5, len(q) - 7)
    with MujocoWorld(h5) as world:
        world.reset(q)
        world.step(q_target, v_target)
        # The torque is computed at the state before the step (q, zero velocity).
        expected = np.clip(
            world.kp * (q_target - q[7:]) + world.kd * v_target, -world.effort_limit, world.effort_limit
        )
        np.testing.assert_allclose(world.joint_torque(), expected, rtol=1e-12, atol=1e-9)
        assert (np.abs(expected) == world.effort_limit).any()  # some joints saturate


def test_sensing_cells_bin_the_pressure_where_the_centre_of_pressure_is(h5: Robot) -> None:
    """Torso 3 cm forward and 2 cm left: each sole's cell-weighted centre lies within half a cell
    of its centre of pressure, and the cells add up to the patch's force."""
    q = standing(h5, 0.03)
    q[1] += 0.02
    with MujocoWorld(h5, sensor_grid=(5, 4)) as world:
        hold(world, q, 1.0)
        sensing = world.sensing()
        q_end = world.configuration()
    model = h5.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_end)
    nx, ny = 5, 4
    loaded = 0
    for k, name in enumerate(sensing.contact_names):
        if sensing.normal_force[k] < 10.0:
            continue
        loaded += 1
        contact = h5.contacts[name]
        pose = data.oMf[h5.frame_id(contact.frame)]
        cop = pose.rotation.T @ (sensing.cop[k] - pose.translation)
        sx, sy = contact.size
        x = (np.arange(nx) + 0.5) / nx * sx - sx / 2
        y = (np.arange(ny) + 0.5) / ny * sy - sy / 2
        cells = sensing.cell_forces[k]
        assert cells.sum() == pytest.approx(sensing.normal_force[k], abs=1e-9)
        centre = np.array([x @ cells.sum(axis=1), y @ cells.sum(axis=0)]) / cells.sum()
        assert abs(centre[0] - cop[0]) <= sx / nx / 2 and abs(centre[1] - cop[1]) <= sy / ny / 2
        assert abs(cop[0]) > sx / nx / 2  # off the middle cell: a swapped or mirrored axis would show
    assert loaded == 2


def test_contact_forces_and_push_balance_the_momentum(h5: Robot) -> None:
    """Newton on the whole robot under a sideways push: Σ (contact force + push + weight) Δt is the
    change of m ċ (friction included, with its sign)."""
    q = standing(h5)
    push = np.array([15.0, -10.0, 0.0])
    with MujocoWorld(h5) as world:
        hold(world, q, 0.3)
        world.apply_push(push, 1.0)
        forces, cogs = [], []
        for _ in range(500):
            cogs.append(world.cog())  # the state the step's forces act on
            world.step(q[7:])
            forces.append(world.sensing().total_force)
        cogs.append(world.cog())
    cog = np.array(cogs)
    dt = world.dt
    v_start = (cog[51] - cog[50]) / dt
    v_end = (cog[451] - cog[450]) / dt
    impulse = (np.array(forces[50:450]) + push + [0.0, 0.0, -h5.mass * GRAVITY]).sum(axis=0) * dt
    np.testing.assert_allclose(impulse, h5.mass * (v_end - v_start), atol=0.01)  # N·s
    assert np.abs(impulse[:2]).max() < 0.5 * np.abs(push[:2] * 400 * dt).max()  # friction resists


@pytest.mark.parametrize("cone", ["elliptic", "pyramidal"])
def test_sensed_forces_are_mujocos_contact_forces(h5: Robot, cone: str) -> None:
    """Standing with the torso 2 cm forward: the total sensed force and its moment are those of
    ``mj_contactForce`` on every robot-floor contact (its frame to the world, on the robot), and
    the floor carries the weight; the elliptic cone's forces are read from ``efc_force`` directly,
    the pyramidal one's decoded."""
    import mujoco

    q = standing(h5, 0.02)
    with MujocoWorld(h5, cone=cone) as world:
        hold(world, q, 0.5)
        sensing = world.sensing()
        m, d = world.model, world.data
        force, moment, wrench = np.zeros(3), np.zeros(3), np.zeros(6)
        for i in range(d.ncon):
            contact = d.contact[i]
            if (m.geom_bodyid[contact.geom] > 0).tolist() != [False, True]:
                continue  # the floor is geom1 (its priority), the robot geom2
            mujoco.mj_contactForce(m, d, i, wrench)
            f = contact.frame.reshape(3, 3).T @ wrench[:3]  # on geom2: the robot
            force += f
            moment += np.cross(contact.pos, f)
        assert d.ncon >= 8  # four corners per sole box
    np.testing.assert_allclose(sensing.total_force, force, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(sensing.total_moment, moment, rtol=1e-12, atol=1e-9)
    assert sensing.total_force[2] == pytest.approx(h5.mass * GRAVITY, rel=0.005)


def test_mass_scale_changes_the_measured_weight(h5: Robot) -> None:
    torso_mass = h5.model.inertias[1].mass
    with MujocoWorld(h5, mass_scale=1.2) as world:
        assert world.mass == pytest.approx(1.2 * h5.mass)
        hold(world, standing(h5), 0.5)
        assert world.sensing().total_force[2] == pytest.approx(1.2 * h5.mass * GRAVITY, rel=0.005)
    with MujocoWorld(h5, mass_scale={h5.torso: 1.5}, kp={"l_knee_pitch": 123.0}) as world:
        assert world.mass == pytest.approx(h5.mass + 0.5 * torso_mass)
        assert world.kp[world.joint_names.index("l_knee_pitch")] == 123.0
    with pytest.raises(SimulationError, match="no link"):
        MujocoWorld(h5, mass_scale={"tail": 1.1})
    with pytest.raises(SimulationError, match="no joint named knee"):
        MujocoWorld(h5, kd={"knee": 1.0})


def test_scene_box_carries_the_robot_with_its_friction(h5: Robot) -> None:
    """Standing on a 1 cm platform: the soles' centres of pressure are on its top, which carries
    the weight, with the box's friction coefficient."""
    q = standing(h5)
    q[2] += 0.01
    box = Box(name="platform", size=(0.6, 0.5, 0.01), position=(0.0, 0.0, 0.005), friction=0.8)
    with MujocoWorld(h5, scene=[box]) as world:
        hold(world, q, 0.5)
        sensing = world.sensing()
        soles = [k for k, n in enumerate(sensing.contact_names) if h5.contacts[n].limb.endswith("leg")]
        np.testing.assert_allclose(sensing.cop[soles, 2], box.top, atol=1e-3)
        assert sensing.normal_force[soles].sum() == pytest.approx(h5.mass * GRAVITY, rel=0.005)
        assert world.configuration()[2] == pytest.approx(q[2], abs=1e-3)
        assert world.model.geom("scene_0_platform").friction[0] == pytest.approx(0.8)


def test_run_is_step_after_step_and_restore_is_exact(h5: Robot) -> None:
    """``run`` over m rows is m ``step`` calls, bit for bit (a push in progress too); stepping on
    from a restored state repeats the same steps bit for bit."""
    q = standing(h5)
    rng = np.random.default_rng(4)
    q_targets = q[7:] + rng.normal(0.0, 0.05, (40, len(q) - 7))
    v_targets = rng.normal(0.0, 0.5, q_targets.shape)
    finals = []
    for batched in (False, True):
        with MujocoWorld(h5) as world:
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
    with MujocoWorld(h5) as world:
        hold(world, q, 0.2)
        saved = world.save_state()
        runs = []
        for _ in range(2):
            world.restore_state(saved)
            first = world.sensing().zmp
            world.run(q_targets, v_targets)
            runs.append(np.concatenate([first, *world.state(), world.sensing().zmp]))
        np.testing.assert_array_equal(runs[0], runs[1])


def test_gui_is_refused_in_one_line(h5: Robot) -> None:
    with pytest.raises(SimulationError, match="engine='pybullet'"):
        MujocoWorld(h5, gui=True)


def test_render_gives_an_rgb_frame(h5: Robot) -> None:
    with MujocoWorld(h5) as world:
        world.reset(standing(h5))
        try:
            image = world.render(64, 48)
        except SimulationError as exc:  # no OpenGL context on this machine
            pytest.skip(str(exc))
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert image.std() > 5  # the robot and the floor, not a blank frame


def _frame(world: MujocoWorld, overlay: object = None) -> np.ndarray:
    """A 160 × 120 frame of the default camera on a fixed target, or skip without OpenGL."""
    try:
        return world.render(160, 120, target_m=(0.0, 0.0, 0.5), overlay=overlay)
    except SimulationError as exc:  # no OpenGL context on this machine
        pytest.skip(str(exc))


def test_render_places_the_camera_as_camera_projects(h5: Robot) -> None:
    """A cube on the floor beside the robot shows where :class:`Camera` projects its centre
    (within 3 px at 160 × 120): MuJoCo's free camera has Camera's eye, direction and field of view,
    so the overlay's marks sit where MuJoCo draws the floor."""
    from h5gym.sim.camera import Camera

    centre = (0.6, 0.5, 0.05)
    frames = []
    for scene in ((), (Box(name="cube", size=(0.1, 0.1, 0.1), position=centre),)):
        with MujocoWorld(h5, scene=scene) as world:
            world.reset(standing(h5))
            frames.append(_frame(world).astype(int))
    rows, cols = np.nonzero(np.abs(frames[1] - frames[0]).sum(axis=2) > 30)
    assert len(rows) > 20  # the cube is in view
    pixel, front = Camera(160, 120, target_m=(0.0, 0.0, 0.5)).project(np.array(centre))
    assert front[0]
    np.testing.assert_allclose([cols.mean(), rows.mean()], pixel[0], atol=3.0)


def test_overlay_marks_the_floor_and_not_the_robot(h5: Robot) -> None:
    """The measured ZMP's red disc shows on open floor; on the floor point behind the torso (on the
    eye's ray through it) the torso hides it, as on PyBullet's frames."""
    from h5gym.palette import ZMP_MEASURED_RGB
    from h5gym.sim.camera import Camera, Overlay

    camera = Camera(160, 120, target_m=(0.0, 0.0, 0.5))
    eye, torso = camera.eye_m, np.array([0.0, 0.0, 0.9])
    behind = eye + eye[2] / (eye[2] - torso[2]) * (torso - eye)  # on the floor, z = 0
    open_floor = np.array([0.5, -0.6, 0.0])
    with MujocoWorld(h5) as world:
        world.reset(standing(h5))
        plain = _frame(world)
        marked = [_frame(world, Overlay(zmp_measured=point, legend=False)) for point in (open_floor, behind)]
    for point, frame, visible in ((open_floor, marked[0], True), (behind, marked[1], False)):
        col, row = np.round(camera.project(point)[0][0]).astype(int)
        if visible:
            np.testing.assert_array_equal(frame[row, col], ZMP_MEASURED_RGB)
        else:
            np.testing.assert_array_equal(frame[row, col], plain[row, col])


@needs_robots
def test_romeo_collada_meshes_are_converted_to_the_same_shapes(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Romeo's collision meshes are COLLADA, which MuJoCo does not read: converted to STL they
    have the bounds coal (assimp) reads from the same files, and the robot's mass is Pinocchio's."""
    import mujoco

    pytest.importorskip("trimesh")
    pytest.importorskip("collada")
    coal = pytest.importorskip("coal")
    from h5gym.robots import load_robot

    monkeypatch.setenv("H5GYM_CACHE", str(tmp_path))
    romeo = load_robot("romeo")
    sources = {Path(mesh.file).stem: Path(mesh.file) for mesh in mujoco.MjSpec.from_string(romeo.urdf).meshes}
    assert {path.suffix for path in sources.values()} == {".dae"}
    with MujocoWorld(romeo) as world:
        assert world.mass == pytest.approx(romeo.mass, rel=1e-9)
        assert world.model.nmesh == len(sources)
    loader = coal.MeshLoader()
    converted = sorted((tmp_path / "mujoco_meshes").glob("*.stl"))
    assert len(converted) == len(set(sources.values()))
    for stl in converted[:6]:
        expected = loader.load(str(sources[stl.stem.rsplit("-", 1)[0]]), np.ones(3))
        got = loader.load(str(stl), np.ones(3))
        for shape in (expected, got):
            shape.computeLocalAABB()
        np.testing.assert_allclose(got.aabb_local.min_, expected.aabb_local.min_, atol=1e-6)
        np.testing.assert_allclose(got.aabb_local.max_, expected.aabb_local.max_, atol=1e-6)


@needs_robots
def test_a_mesh_mujoco_cannot_read_without_trimesh_is_one_line(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import sys

    from h5gym.robots import load_robot

    monkeypatch.setitem(sys.modules, "trimesh", None)  # import trimesh raises ImportError
    with pytest.raises(SimulationError, match=r"not \.dae \(\w+\.dae\): run `make setup-mujoco`") as info:
        MujocoWorld(load_robot("romeo"))
    assert "\n" not in str(info.value)
