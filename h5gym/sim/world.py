"""A simulated humanoid in PyBullet: joint PD servo loop, contact sensing, pushes, rendering.

One :class:`H5World` owns one PyBullet physics client, so several worlds live side by side in one
process. The robot is the same URDF the core's Pinocchio model is built from, loaded with its own
inertias (``URDF_USE_INERTIA_FROM_FILE``) and its cylinders as true cylinders
(``URDF_USE_IMPLICIT_CYLINDER``; PyBullet otherwise takes a polygonal hull with a collision margin
that lets a seated thigh rest a millimetre high and the feet hang unloaded). Every actuated joint
is driven at each physics step (H5's 1 ms servo loop) by a PD law on torque,
τ = k_p (q* − q) + k_d (q̇* − q̇), within the URDF effort limit τ_max:

- the spring term, clip(k_p (q* − q), ±τ_max), is applied as a joint torque (``TORQUE_CONTROL``);
- the damping term is PyBullet's joint velocity motor with target q̇* and a force bounded by
  k_d |q̇* − q̇| (and by what the spring leaves of τ_max). The constraint solver resolves it
  implicitly, together with the contacts: on a loaded leg it is the viscous torque k_d (q̇* − q̇);
  on a light link (a swinging foot, a hand) it stops at q̇* instead of overshooting, where an
  explicit damper of the same gain would diverge at Δt = 1 ms.

Conventions (docs/method.md, "Conventions"): world frame z up, x forward, y left; SI units.
Configurations follow Pinocchio's free-flyer convention
``q = [root xyz, root quaternion (x, y, z, w), joints]`` with the root the URDF root link's frame
(not PyBullet's base inertial frame) and the joints in :attr:`H5World.joint_names` order;
velocities ``v = [root linear, root angular, joint rates]`` with the root terms in the root frame,
as in Pinocchio.

Contacts: the floor is the plane z = ``floor_height`` and every contact patch of the robot file
(soles and palms) is a force-sensing surface divided into a grid of cells, like H5's twelve sole
force sensors. :meth:`H5World.sensing` reports the cell forces, each patch's centre of pressure and
the measured ZMP.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.scalar import plane_zmp_sample, quaternion_product
from h5gym.dynamics.zmp import GRAVITY
from h5gym.palette import FLOOR_TILE_M, part_rgb
from h5gym.robots import load_robot
from h5gym.scene import Box
from h5gym.sim._stdout import stdout_to_stderr
from h5gym.sim.base import KD_PER_EFFORT, KP_PER_EFFORT, KP_STABILITY, World, effective_inertia  # noqa: F401 (old names)
from h5gym.sim.camera import Camera, Overlay, checker_texture, draw_overlay
from h5gym.sim.exceptions import DisplayUnavailableError, SimulationError

with stdout_to_stderr():  # the import prints a build banner
    import pybullet as p
    from pybullet_utils.bullet_client import BulletClient

#: Error reduction parameter of rigid contacts: the share of a penetration removed per step.
CONTACT_ERP = 0.2
#: Normal force below which a contact patch counts as unloaded, N.
CONTACT_FORCE_THRESHOLD_N = 1.0
#: Half side of the visible floor, m (the collision plane is infinite).
FLOOR_HALF_M = 20.0


@dataclass(frozen=True)
class ContactSensing:
    """What the simulated force sensors measure after a physics step.

    Attributes:
        time_s: simulation time, s.
        contact_names: the contact patches (robot-file contacts), in the order of the arrays.
        normal_force: total normal force on each patch (along its frame's z axis), N, (k,).
        cop: centre of pressure of each patch, world frame, m, (k, 3); NaN when the patch carries
            less than ``CONTACT_FORCE_THRESHOLD_N``.
        total_force: total contact force f the environment exerts on the robot, world frame, N, (3,).
        total_moment: moment of the contact forces about the world origin, N·m, (3,).
        zmp: measured ZMP on the floor plane, world frame, m, (3,): :meth:`zmp_on` the floor. On
            flat ground it is the combined centre of pressure of the contacts.
        support_corners: world corners, m, of the patches that carry at least
            ``CONTACT_FORCE_THRESHOLD_N``, four per patch in patch order, from the simulated link
            poses: the points whose convex hull is the support polygon
            (:func:`~h5gym.dynamics.support.floor_margin`).
        sensor_grid: sensing cells (nx, ny) per patch.
        pressure_points: per contact point on a patch: patch index, its patch-frame x / sx + 1/2
            and y / sy + 1/2 ((sx, sy): the patch size; 0 to 1 on the patch), its normal force, N.
            :attr:`cell_forces` bins them.
    """

    time_s: float
    contact_names: tuple[str, ...]
    normal_force: np.ndarray
    cop: np.ndarray
    total_force: np.ndarray
    total_moment: np.ndarray
    zmp: np.ndarray
    support_corners: tuple[tuple[float, float, float], ...]
    sensor_grid: tuple[int, int]
    pressure_points: tuple[tuple[int, float, float, float], ...]

    @cached_property
    def cell_forces(self) -> np.ndarray:
        """Normal force on each sensing cell, N, (k, nx, ny).

        Cell (i, j) covers x ∈ [-sx/2 + i sx/nx, -sx/2 + (i+1) sx/nx] (and likewise y) in the patch
        frame, where (sx, sy) is the patch size; contact points outside the patch go to the
        nearest cell. Binned when first read: the control loop does not need it.
        """
        nx, ny = self.sensor_grid
        cells = np.zeros((len(self.contact_names), nx, ny))
        for patch, u, w, pressure in self.pressure_points:
            cells[
                patch, min(max(math.floor(u * nx), 0), nx - 1), min(max(math.floor(w * ny), 0), ny - 1)
            ] += pressure
        return cells

    def zmp_on(self, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """ZMP on the plane through ``point`` (world frame, m, (3,)) with unit ``normal`` (3,).

        ``p = p0 + (n × M_p0) / (n · f)`` from all contact forces on the robot (floor and scene
        boxes), M_p0 their moment about p0 (docs/method.md, "Multibody ZMP"); world frame, m, (3,).
        NaN when n · f is below ``CONTACT_FORCE_THRESHOLD_N`` (the robot does not press on that
        plane).
        """
        return plane_zmp_sample(self.total_force, self.total_moment, point, normal, CONTACT_FORCE_THRESHOLD_N)

    @property
    def in_contact(self) -> np.ndarray:
        """Whether each patch carries at least ``CONTACT_FORCE_THRESHOLD_N``, (k,) bool."""
        return np.asarray(self.normal_force >= CONTACT_FORCE_THRESHOLD_N)


def sense_contacts(
    contacts: Iterable[tuple[int, float, float, float, float, float, float]],
    pose_of: Callable[[int], tuple[Sequence[float], Sequence[float]]],
    *,
    time_s: float,
    contact_names: tuple[str, ...],
    patch_size: Sequence[tuple[float, float]],
    sensor_grid: tuple[int, int],
    floor_height: float,
) -> ContactSensing:
    """What the force sensors measure, from the contact points of any engine.

    Args:
        contacts: per contact point between the robot and its environment (self-contacts left
            out): the index of the robot's contact patch it is on (-1: another link), the point
            (world, m) and the force on the robot (world, N).
        pose_of: a patch's frame pose, (origin (3,), rotation rows (9,)), world; called once per
            touched patch, at its first contact.
        time_s, contact_names, sensor_grid: as in :class:`ContactSensing`; patch_size: each patch's
            (sx, sy), m; floor_height: height of the floor plane the ZMP is on, m.
    """
    k = len(contact_names)
    points: list[tuple[int, float, float, float]] = []
    normal = [0.0] * k
    weighted = [[0.0, 0.0, 0.0] for _ in range(k)]
    fx = fy = fz = mx = my = mz = 0.0
    poses: list[tuple[Sequence[float], Sequence[float]] | None] = [None] * k
    # A handful of contact points per step: plain floats cost less than numpy's per-call overhead
    # on arrays this small.
    for patch, x, y, z, f0, f1, f2 in contacts:
        fx, fy, fz = fx + f0, fy + f1, fz + f2
        mx, my, mz = mx + y * f2 - z * f1, my + z * f0 - x * f2, mz + x * f1 - y * f0
        if patch < 0:
            continue
        pose = poses[patch]
        if pose is None:
            pose = poses[patch] = pose_of(patch)
        (o0, o1, o2), r = pose
        d0, d1, d2 = x - o0, y - o1, z - o2
        # Patch-frame coordinates Rᵀ (x - o) and the force along the patch normal (R's z axis).
        local_x = r[0] * d0 + r[3] * d1 + r[6] * d2
        local_y = r[1] * d0 + r[4] * d1 + r[7] * d2
        pressure = r[2] * f0 + r[5] * f1 + r[8] * f2
        sx, sy = patch_size[patch]
        points.append((patch, local_x / sx + 0.5, local_y / sy + 0.5, pressure))
        normal[patch] += pressure
        w = weighted[patch]
        w[0] += pressure * x
        w[1] += pressure * y
        w[2] += pressure * z
    nan = math.nan
    cop = [[nan, nan, nan]] * k
    corners: list[tuple[float, float, float]] = []
    for i in range(k):
        pose = poses[i]
        if normal[i] >= CONTACT_FORCE_THRESHOLD_N and pose is not None:
            cop[i] = [w / normal[i] for w in weighted[i]]
            (o0, o1, o2), r = pose
            hx, hy = 0.5 * patch_size[i][0], 0.5 * patch_size[i][1]
            for cx, cy in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)):
                corners.append(
                    (o0 + r[0] * cx + r[1] * cy, o1 + r[3] * cx + r[4] * cy, o2 + r[6] * cx + r[7] * cy)
                )
    # plane_zmp_sample on the floor (p0 = (0, 0, h), n = z), written out: p0 + (n × M_p0) / f_z.
    h = floor_height
    if fz >= CONTACT_FORCE_THRESHOLD_N:
        zmp = np.array([(h * fx - my) / fz, (mx + h * fy) / fz, h])
    else:
        zmp = np.full(3, np.nan)
    return ContactSensing(
        time_s=time_s,
        contact_names=contact_names,
        normal_force=np.array(normal),
        cop=np.array(cop),
        total_force=np.array([fx, fy, fz]),
        total_moment=np.array([mx, my, mz]),
        zmp=zmp,
        support_corners=tuple(corners),
        sensor_grid=sensor_grid,
        pressure_points=tuple(points),
    )


class H5World(World):
    """A humanoid standing on a floor, in its own PyBullet physics client.

    Args:
        robot: the robot (default: H5, ``h5gym.load_robot("h5")``).
        physics_hz: physics and servo rate, Hz (H5: 1 kHz, a 1 ms servo loop).
        scene: static boxes (mass 0) resting in the world, each with its friction coefficient.
        floor_friction: Coulomb friction coefficient of the floor. PyBullet multiplies the two
            bodies' coefficients; the robot's links have 1, so this is the contact's coefficient.
        floor_height: height of the floor plane, m; non-zero to model a floor-height error
            (motions are planned on z = 0).
        kp: joint stiffness, N·m/rad: None for the default (``KP_PER_EFFORT`` × effort limit,
            bounded for stability by the joint's inertia), a scalar, a joint-name mapping that
            overrides the defaults, or an array in :attr:`joint_names` order.
        kd: joint damping, N·m·s/rad, given like ``kp`` (default ``KD_PER_EFFORT`` × effort limit).
        mass_scale: model error: factor on the mass (and inertia) of every link (a float) or of
            the named URDF links (a mapping; others keep 1).
        contact_stiffness: stiffness of each contact point of the robot, N/m, for a compliant
            contact (with ``contact_damping``, N·s/m); None for rigid contacts (penetration removed
            at the rate ``CONTACT_ERP`` per step).
        contact_damping: damping of each contact point, N·s/m (needs ``contact_stiffness``).
        sensor_grid: number of force-sensing cells (nx, ny) along the x and y axes of each contact
            patch (default 4 × 3 = 12, as H5's sole sensors).
        solver_iterations: iterations of PyBullet's contact solver per step.
        gui: open a PyBullet GUI window (needs a display; the camera of :meth:`render` is
            independent of it).

    Raises:
        DisplayUnavailableError: ``gui=True`` on Linux with ``DISPLAY`` unset.
        SimulationError: a gain or mass scale names an unknown joint or link or is negative, or
            PyBullet cannot load the robot.
    """

    def __init__(
        self,
        robot: Robot | None = None,
        *,
        physics_hz: float = 1000.0,
        scene: Sequence[Box] = (),
        floor_friction: float = 1.0,
        floor_height: float = 0.0,
        kp: float | Mapping[str, float] | np.ndarray | None = None,
        kd: float | Mapping[str, float] | np.ndarray | None = None,
        mass_scale: float | Mapping[str, float] = 1.0,
        contact_stiffness: float | None = None,
        contact_damping: float | None = None,
        sensor_grid: tuple[int, int] = (4, 3),
        solver_iterations: int = 50,
        gui: bool = False,
    ) -> None:
        if physics_hz <= 0:
            raise SimulationError(f"physics_hz must be positive, got {physics_hz}")
        self.robot = robot if robot is not None else load_robot("h5")
        self.physics_hz = float(physics_hz)
        self.floor_height = float(floor_height)
        self.sensor_grid = (int(sensor_grid[0]), int(sensor_grid[1]))
        self.time_s = 0.0
        #: Actuated joints in ``q[7:]`` order (the robot's).
        self.joint_names: tuple[str, ...] = self.robot.joint_names
        if gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            # PyBullet's X11 window would end the process rather than raise.
            raise DisplayUnavailableError("gui=True needs a display, but DISPLAY is unset")
        with stdout_to_stderr():
            self._client = BulletClient(connection_mode=p.GUI if gui else p.DIRECT)
            self._closed = False
            self._body = self._load_robot()
        c = self._client
        # Bound once: BulletClient looks every attribute up through __getattr__ (an inspect call and
        # a new functools.partial per call), a cost the servo loop would pay every millisecond.
        self._get_joint_states = c.getJointStates
        self._set_motors = c.setJointMotorControlArray
        self._get_base_pose = c.getBasePositionAndOrientation
        self._get_base_velocity = c.getBaseVelocity
        self._get_contact_points = c.getContactPoints
        self._get_link_states = c.getLinkStates
        # stepSimulation is bound on the client itself: run() finds it there without __getattr__,
        # and a caller may still replace it there (scripts/bench_env.py times every call so).
        c.stepSimulation = c.stepSimulation
        c.setGravity(0.0, 0.0, -GRAVITY)
        c.setPhysicsEngineParameter(
            fixedTimeStep=self.dt,
            numSubSteps=0,
            numSolverIterations=int(solver_iterations),
            deterministicOverlappingPairs=1,
            enableConeFriction=1,
            erp=CONTACT_ERP,
            contactERP=CONTACT_ERP,
            frictionERP=CONTACT_ERP,
            restitutionVelocityThreshold=0.0,
        )
        self._index_links()
        self._add_floor(floor_friction)
        self._painted = False
        if gui:
            self._paint()
        for box in scene:
            self._add_box(box)
        self._set_dynamics(mass_scale)
        if (contact_stiffness is None) != (contact_damping is None):
            raise SimulationError("contact_stiffness and contact_damping go together: give both or neither")
        if contact_stiffness is not None and contact_damping is not None:
            for link in self._links:
                c.changeDynamics(
                    self._body,
                    link,
                    contactStiffness=float(contact_stiffness),
                    contactDamping=float(contact_damping),
                )
        self._set_gains(kp, kd)
        self._push_force = np.zeros(3)
        self._push_steps = 0
        #: The servo's spring torques of the last physics step, N·m (a list: read only by joint_torque).
        self._spring_torque: list[float] = [0.0] * len(self._joints)
        c.setJointMotorControlArray(
            self._body, self._joints, p.VELOCITY_CONTROL, forces=np.zeros(len(self._joints))
        )

    # ----------------------------------------------------------------------------------------------
    # construction

    def _load_robot(self) -> int:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{self.robot.name}.urdf"
            path.write_text(self.robot.urdf)
            try:  # mesh paths are absolute already (h5gym.robots.urdf): the temporary copy finds them
                flags = p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER
                body = self._client.loadURDF(str(path), flags=flags)
            except p.error:
                body = -1
        if body < 0:
            where = self.robot.source or f"robot {self.robot.name!r}"
            raise SimulationError(f"{where}: PyBullet cannot load the URDF (a mesh format it does not read?)")
        return int(body)

    def _index_links(self) -> None:
        c, body = self._client, self._body
        info = [c.getJointInfo(body, j) for j in range(c.getNumJoints(body))]
        joint_index = {i[1].decode(): i[0] for i in info}
        missing = [n for n in self.joint_names if n not in joint_index]
        if missing:
            raise SimulationError(f"PyBullet model lacks joints {', '.join(missing)}")
        self._joints = [joint_index[n] for n in self.joint_names]
        self._effort = np.array([info[j][10] for j in self._joints])
        self._effort_list: list[float] = self._effort.tolist()
        #: PyBullet link index by URDF link name (the base link is -1).
        self._link_index = {i[12].decode(): i[0] for i in info}
        self._link_index[c.getBodyInfo(body)[0].decode()] = -1
        self._links = [-1, *range(len(info))]
        self._parent = {i[0]: i[16] for i in info}
        self._fixed = {i[0] for i in info if i[2] == p.JOINT_FIXED}
        base = c.getDynamicsInfo(body, -1)
        # Pose of the base inertial frame in the URDF root frame: PyBullet's base pose is that
        # frame's. Composed here in double precision, as PyBullet's multiplyTransforms works in
        # single precision.
        self._inertial_offset: tuple[float, float, float] = tuple(base[3])
        self._inertial_quat: tuple[float, float, float, float] = tuple(base[4])
        x, y, z, w = base[4]
        self._inertial_quat_inv = (-x, -y, -z, w)
        self._contact_names = tuple(self.robot.contacts)
        self._contact_frames = [self._link_index[self.robot.contacts[n].link] for n in self._contact_names]
        #: Patch frame in its link's frame (position, rotation rows) of the contacts on a link that
        #: is not their own frame (pelvis, thighs); None for a limb's contact.
        self._patch_placement = [
            None if c.on_limb else (c.link_position.tolist(), c.link_rotation.reshape(9).tolist())
            for c in (self.robot.contacts[n] for n in self._contact_names)
        ]
        # Patch index of each PyBullet link (-1: not a contact patch), indexed by link + 1.
        self._patch_of = [-1] * (len(info) + 1)
        for i, frame in enumerate(self._contact_frames):
            self._patch_of[self._collision_link(frame) + 1] = i
        self._patch_size = [tuple(self.robot.contacts[n].size.tolist()) for n in self._contact_names]

    def _placed_patch_frames(self) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
        """Every patch frame's world pose (origin, m; rotation rows), contacts on a link placed on it.

        The root link's frame (index -1, the pelvis) is the base pose less its inertial offset.
        """
        body = self._body
        links = [f for f in self._contact_frames if f >= 0]
        states = dict(zip(links, self._get_link_states(body, links, computeForwardKinematics=1), strict=True))
        out = []
        for link, placement in zip(self._contact_frames, self._patch_placement, strict=True):
            if link >= 0:
                pos, rows = tuple(states[link][4]), _rotation_rows(states[link][5])
            else:
                centre, orn = self._get_base_pose(body)
                rows = _rotation_rows(quaternion_product(orn, self._inertial_quat_inv))
                pos = tuple(np.asarray(centre) - np.reshape(rows, (3, 3)) @ self._inertial_offset)
            if placement is not None:
                pos, rows = _compose(pos, rows, *placement)
            out.append((pos, rows))
        return out

    def _collision_link(self, link: int) -> int:
        """The link carrying the collision shapes of frame link ``link`` (up its fixed joints)."""
        c = self._client
        while link in self._fixed and not c.getCollisionShapeData(self._body, link):
            link = self._parent[link]
        return link

    def _add_floor(self, friction: float) -> None:
        c = self._client
        shape = c.createCollisionShape(p.GEOM_PLANE)
        # The visible floor: a square of FLOOR_HALF_M whose texture (a 2 × 2 checker, set at the
        # first render) repeats every two tiles.
        half, repeats = FLOOR_HALF_M, FLOOR_HALF_M / FLOOR_TILE_M
        visual = c.createVisualShape(
            p.GEOM_MESH,
            vertices=[[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]],
            indices=[0, 1, 2, 0, 2, 3],
            uvs=[[0.0, 0.0], [repeats, 0.0], [repeats, repeats], [0.0, repeats]],
            normals=[[0.0, 0.0, 1.0]] * 4,
            rgbaColor=[1.0, 1.0, 1.0, 1.0],
        )
        floor = c.createMultiBody(0.0, shape, visual, basePosition=[0.0, 0.0, self.floor_height])
        self._floor = int(floor)
        c.changeDynamics(
            floor,
            -1,
            lateralFriction=float(friction),
            restitution=0.0,
            spinningFriction=0.0,
            rollingFriction=0.0,
        )

    def _paint(self) -> None:
        """Colours of the robot's links (soles and hands apart from the body, :func:`part_rgb`) and
        the floor's checker texture (a PNG PyBullet loads from a temporary folder)."""
        c, body = self._client, self._body
        limb_of = {
            self._collision_link(frame): self.robot.contacts[name].limb
            for name, frame in zip(self._contact_names, self._contact_frames, strict=True)
        }
        for link in self._links:
            rgb = part_rgb(limb_of.get(link))
            c.changeVisualShape(body, link, rgbaColor=[v / 255 for v in rgb] + [1.0])
        from PIL import Image

        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "floor.png"
            Image.fromarray(checker_texture()).save(path)
            texture = c.loadTexture(str(path))
        c.changeVisualShape(self._floor, -1, textureUniqueId=texture)
        self._painted = True

    def _add_box(self, box: Box) -> None:
        c = self._client
        half = [0.5 * s for s in box.size]
        shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
        visual = c.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.55, 0.45, 0.35, 1])
        body = c.createMultiBody(0.0, shape, visual, basePosition=list(box.position))
        c.changeDynamics(
            body,
            -1,
            lateralFriction=float(box.friction),
            restitution=0.0,
            spinningFriction=0.0,
            rollingFriction=0.0,
        )

    def _set_dynamics(self, mass_scale: float | Mapping[str, float]) -> None:
        c, body = self._client, self._body
        if isinstance(mass_scale, Mapping):
            unknown = sorted(set(mass_scale) - set(self._link_index))
            if unknown:
                raise SimulationError(
                    f"mass_scale: robot {self.robot.name!r} has no link {', '.join(unknown)}"
                )
            scale = {self._link_index[name]: float(s) for name, s in mass_scale.items()}
        else:
            scale = dict.fromkeys(self._links, float(mass_scale))
        if any(s <= 0 for s in scale.values()):
            raise SimulationError("mass_scale: factors must be positive")
        masses = []
        for link in self._links:
            mass, _, inertia = c.getDynamicsInfo(body, link)[:3]
            s = scale.get(link, 1.0)
            c.changeDynamics(
                body,
                link,
                mass=mass * s,
                localInertiaDiagonal=[s * i for i in inertia],
                lateralFriction=1.0,
                spinningFriction=0.0,
                rollingFriction=0.0,
                restitution=0.0,
                linearDamping=0.0,
                angularDamping=0.0,
                jointDamping=0.0,
            )
            masses.append(mass * s)
        #: Link masses, kg, in ``self._links`` order (base first).
        self._masses = np.array(masses)

    # ----------------------------------------------------------------------------------------------
    # state

    @property
    def body_id(self) -> int:
        """PyBullet id of the robot body in :attr:`client`."""
        return self._body

    @property
    def client(self) -> BulletClient:
        """The PyBullet client of this world (for queries this class does not wrap)."""
        return self._client

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Put the robot at configuration ``q`` (7+n,) with velocity ``v`` (6+n,) (default zero).

        Clears the simulation time and any push in progress. The floor is not checked: a ``q``
        whose soles are below the floor starts in penetration.
        """
        c, body = self._client, self._body
        q, v = self._checked_state(q, v)
        quat = q[3:7] / np.linalg.norm(q[3:7])
        rot = np.reshape(_rotation_rows(quat.tolist()), (3, 3))
        lever = rot @ np.array(self._inertial_offset)
        c.resetBasePositionAndOrientation(body, q[:3] + lever, quaternion_product(quat, self._inertial_quat))
        omega = rot @ v[3:6]
        c.resetBaseVelocity(body, rot @ v[:3] + np.cross(omega, lever), omega)
        c.resetJointStatesMultiDof(body, self._joints, [[x] for x in q[7:]], [[x] for x in v[6:]])
        self.time_s = 0.0
        self._push_steps = 0
        self._spring_torque = [0.0] * len(self._joints)

    def save_state(self) -> int:
        """Save the physics state (PyBullet's ``saveState``, contact points included) in the
        client; the id is for :meth:`restore_state`."""
        return int(self._client.saveState())

    def restore_state(self, state: int) -> None:
        """Go back to a state of :meth:`save_state`; bit-identical stepping from there."""
        self._client.restoreState(state)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Generalized position q (7+n,) and velocity v (6+n,) of the robot, read together
        (base pose, base velocity and joint states: three PyBullet queries).

        q: root pose of the URDF root frame (position, m; quaternion x, y, z, w), joint angles, rad.
        v: root linear and angular velocity in the root frame, m/s and rad/s (Pinocchio's
        free-flyer convention), then joint rates, rad/s.
        """
        body = self._body
        (c0, c1, c2), orn = self._get_base_pose(body)
        (u0, u1, u2), (w0, w1, w2) = self._get_base_velocity(body)
        joints = self._get_joint_states(body, self._joints)
        quat = quaternion_product(orn, self._inertial_quat_inv)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation_rows(quat)
        p0, p1, p2 = self._inertial_offset
        # Root origin -> base inertial origin, world; PyBullet's base velocity is that origin's.
        l0 = r00 * p0 + r01 * p1 + r02 * p2
        l1 = r10 * p0 + r11 * p1 + r12 * p2
        l2 = r20 * p0 + r21 * p1 + r22 * p2
        e0 = u0 - (w1 * l2 - w2 * l1)  # root origin velocity, world
        e1 = u1 - (w2 * l0 - w0 * l2)
        e2 = u2 - (w0 * l1 - w1 * l0)
        # One list per vector, one array each: numpy's calls cost more than the floats here.
        q = np.array([c0 - l0, c1 - l1, c2 - l2, *quat, *[s[0] for s in joints]])
        v = np.array(
            [
                r00 * e0 + r10 * e1 + r20 * e2,
                r01 * e0 + r11 * e1 + r21 * e2,
                r02 * e0 + r12 * e1 + r22 * e2,
                r00 * w0 + r10 * w1 + r20 * w2,
                r01 * w0 + r11 * w1 + r21 * w2,
                r02 * w0 + r12 * w1 + r22 * w2,
                *[s[1] for s in joints],
            ]
        )
        return q, v

    def cog(self) -> np.ndarray:
        """Centre of gravity of the robot, world frame, m, (3,), from PyBullet's link states."""
        c = self._client
        states = c.getLinkStates(self._body, self._links[1:], computeForwardKinematics=1)
        base = c.getBasePositionAndOrientation(self._body)[0]
        com = np.array([base, *(s[0] for s in states)])
        return np.asarray(self._masses @ com / self._masses.sum())

    @property
    def mass(self) -> float:
        """Total mass of the simulated robot (with the mass scale applied), kg."""
        return float(self._masses.sum())

    # ----------------------------------------------------------------------------------------------
    # stepping

    def run(self, q_targets: np.ndarray, v_targets: np.ndarray) -> None:
        """Advance ``len(q_targets)`` physics steps, the servo tracking row k of the targets at step k.

        The servo law is the module's (explicit spring, implicit damper), at every physics step;
        one call for a control step's physics steps saves the per-call lookups of :meth:`step`.

        Args:
            q_targets: joint angle targets, rad, (m, n) in :attr:`joint_names` order.
            v_targets: joint rate targets, rad/s, (m, n).
        """
        c, body, joints, effort = self._client, self._body, self._joints, self._effort_list
        gains = list(zip(self.kp.tolist(), self.kd.tolist(), effort, strict=True))
        get_states, set_motors, step_simulation = self._get_joint_states, self._set_motors, c.stepSimulation
        velocity_control, torque_control = p.VELOCITY_CONTROL, p.TORQUE_CONTROL
        dt = self.dt
        spring: list[float] = []
        # The PD law in floats, joint by joint: the same IEEE operations as numpy's elementwise
        # ones on 30 numbers, without its per-call cost (PyBullet takes lists either way).
        for q_row, v_row in zip(q_targets.tolist(), v_targets.tolist(), strict=True):
            states = get_states(body, joints)
            spring, damper = [], []
            for (q, qd, _, _), q_target, v_target, (kp, kd, e) in zip(
                states, q_row, v_row, gains, strict=True
            ):
                s = kp * (q_target - q)  # clip(k_p (q* - q), ±τ_max), NaN kept
                s = -e if s < -e else s
                s = e if s > e else s
                d = kd * abs(v_target - qd)  # min(k_d |q̇* - q̇|, τ_max - |spring|)
                r = e - abs(s)
                spring.append(s)
                damper.append(r if r < d else d)
            set_motors(body, joints, velocity_control, targetVelocities=v_row, forces=damper)
            set_motors(body, joints, torque_control, forces=spring)
            if self._push_steps > 0:
                com = self._get_base_pose(body)[0]
                c.applyExternalForce(body, -1, self._push_force, com, p.WORLD_FRAME)
                self._push_steps -= 1
            step_simulation()
            self.time_s += dt
        if spring:
            self._spring_torque = spring

    def joint_torque(self) -> np.ndarray:
        """Joint torques of the last physics step, N·m, (n,): the spring term plus the damper's."""
        damper = np.array([s[3] for s in self._client.getJointStates(self._body, self._joints)])
        return np.asarray(np.array(self._spring_torque) + damper)

    # ----------------------------------------------------------------------------------------------
    # sensing

    def sensing(self) -> ContactSensing:
        """Contact forces of the last physics step: sensor cells, centres of pressure, ZMP.

        PyBullet computes contacts during a step, so right after :meth:`reset` the robot carries no
        load until the next :meth:`step`.
        """
        body = self._body
        frames: list[tuple[tuple[float, ...], tuple[float, ...]]] = []

        def pose_of(patch: int) -> tuple[Sequence[float], Sequence[float]]:
            if not frames:  # the link states of all patches, fetched at the first touched one
                if any(self._patch_placement):
                    frames.extend(self._placed_patch_frames())
                else:
                    states = self._get_link_states(body, self._contact_frames, computeForwardKinematics=1)
                    frames.extend((f[4], _rotation_rows(f[5])) for f in states)
            return frames[patch]

        def contacts() -> Iterator[tuple[int, float, float, float, float, float, float]]:
            for pt in self._get_contact_points(bodyA=body):
                if pt[2] == body:  # a self-contact is an internal force
                    continue
                (x, y, z), (n0, n1, n2), f_n = pt[6], pt[7], pt[9]
                (a0, a1, a2), (b0, b1, b2), f_a, f_b = pt[11], pt[13], pt[10], pt[12]
                yield (
                    self._patch_of[pt[3] + 1],
                    x,
                    y,
                    z,
                    f_n * n0 + f_a * a0 + f_b * b0,  # force on the robot: normal and two frictions
                    f_n * n1 + f_a * a1 + f_b * b1,
                    f_n * n2 + f_a * a2 + f_b * b2,
                )

        return sense_contacts(
            contacts(),
            pose_of,
            time_s=self.time_s,
            contact_names=self._contact_names,
            patch_size=self._patch_size,
            sensor_grid=self.sensor_grid,
            floor_height=self.floor_height,
        )

    # ----------------------------------------------------------------------------------------------
    # rendering and lifetime

    def render(
        self,
        width: int = 640,
        height: int = 480,
        *,
        distance_m: float = 2.2,
        yaw_deg: float = 50.0,
        pitch_deg: float = -15.0,
        fov_deg: float = 50.0,
        target_m: Sequence[float] | None = None,
        overlay: Overlay | None = None,
    ) -> np.ndarray:
        """RGB image (height, width, 3) uint8 of the robot on its checkered floor.

        The camera looks at ``target_m`` (world, m; None: the root link, a camera that follows the
        torso) from ``distance_m`` away, at ``yaw_deg`` about world z (0: looking along +y) and
        ``pitch_deg`` (negative: from above); CPU renderer (TinyRenderer), no display. ``overlay``
        (:class:`~h5gym.sim.camera.Overlay`) is drawn on the frame: its floor marks only where
        the floor or a contact patch (sole, palm) is seen, so the legs hide what they stand in
        front of.
        """
        if not self._painted:
            self._paint()
        camera = Camera(
            width=int(width),
            height=int(height),
            target_m=tuple(self.configuration()[:3] if target_m is None else target_m),
            distance_m=distance_m,
            yaw_deg=yaw_deg,
            pitch_deg=pitch_deg,
            fov_deg=fov_deg,
        )
        image = self._client.getCameraImage(
            camera.width,
            camera.height,
            camera.view_matrix().T.ravel().tolist(),  # column-major, as OpenGL
            camera.projection_matrix().T.ravel().tolist(),
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        )
        rgba = np.asarray(image[2], dtype=np.uint8).reshape(camera.height, camera.width, 4)
        rgb = np.ascontiguousarray(rgba[:, :, :3])
        if overlay is None:
            return rgb
        # The floor marks show on the floor and on the contact patches' links (a loaded sole
        # covers its ZMP): segmentation value = body + (link + 1) << 24.
        seen = np.asarray(image[4]).reshape(camera.height, camera.width)
        patches = [self._body + ((self._collision_link(f) + 1) << 24) for f in self._contact_frames]
        return draw_overlay(rgb, camera, overlay, np.isin(seen, [self._floor, *patches]))

    def close(self) -> None:
        """Disconnect the physics client; the world is unusable afterwards."""
        if not self._closed:
            self._closed = True
            self._client.disconnect()


def _compose(
    position: Sequence[float], rows: Sequence[float], offset: Sequence[float], offset_rows: Sequence[float]
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """World pose (origin, m; rotation rows) of a frame at ``offset`` (m) with rotation rows
    ``offset_rows`` in a link frame whose world pose is ``position`` and ``rows``."""
    r = np.reshape(rows, (3, 3))
    pos = np.asarray(position, dtype=float) + r @ np.asarray(offset, dtype=float)
    rot = r @ np.reshape(offset_rows, (3, 3))
    return tuple(pos.tolist()), tuple(rot.reshape(9).tolist())


def _rotation_rows(quat: Sequence[float]) -> tuple[float, ...]:
    """Row-major entries (r00, r01, ..., r22) of the rotation of a unit quaternion (x, y, z, w)."""
    x, y, z, w = quat
    return (
        1 - 2 * (y * y + z * z),
        2 * (x * y - z * w),
        2 * (x * z + y * w),
        2 * (x * y + z * w),
        1 - 2 * (x * x + z * z),
        2 * (y * z - x * w),
        2 * (x * z - y * w),
        2 * (y * z + x * w),
        1 - 2 * (x * x + y * y),
    )


def torso_tilt(quaternion: Sequence[float] | np.ndarray) -> float:
    """Angle between the torso's z axis and the world's z axis, rad, for a quaternion (x, y, z, w)."""
    x, y = np.asarray(quaternion, dtype=float)[:2] / np.linalg.norm(quaternion)
    return float(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))
