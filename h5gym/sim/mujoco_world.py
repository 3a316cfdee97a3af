"""A simulated humanoid in MuJoCo, behind the same interface as the PyBullet :class:`~h5gym.sim.H5World`.

:class:`MujocoWorld` is a drop-in for :class:`~h5gym.sim.H5World`: the same constructor (the
PyBullet-only contact knobs aside), the same configuration and velocity conventions (Pinocchio's
free-flyer ``q = [root xyz, quaternion (x, y, z, w), joints]``, ``v`` with the root terms in the
root frame, joints in :attr:`MujocoWorld.joint_names` order), the same servo, pushes and
:class:`~h5gym.sim.ContactSensing`. An environment or a controller cannot tell which engine runs.

The model is compiled from the robot's URDF by MuJoCo's own URDF importer (``mujoco.MjSpec``), with
the URDF inertias and joint limits, every fixed link kept as a welded body (so that the contact
frames of the robot file are bodies, as they are links in PyBullet) and a free joint on the root
link. Then:

- servo: one actuator per joint, τ = clip(k_p (q* − q) + k_d (q̇* − q̇), ±τ_max) with τ_max the URDF
  effort limit (the force range of the actuator), at every physics step (H5's 1 ms loop). The
  control is the target term k_p q* + k_d q̇*; the bias −k_p q − k_d q̇ is MuJoCo's, and the
  ``implicitfast`` integrator resolves its damping implicitly, as PyBullet's velocity motor does
  (on a light link it stops at q̇* instead of overshooting). The spring is explicit in both.
- contacts: the floor is the plane z = ``floor_height`` and scene boxes are static box geoms, both
  with priority over the robot's geoms so that their friction is the contact's (the robot's links
  have 1 in PyBullet, which multiplies the two, so there too the floor's coefficient is the
  contact's). Three-dimensional contacts (no torsional or rolling friction, as PyBullet's
  ``spinningFriction = 0``) on an elliptic friction cone; no self-collision (PyBullet's default for
  a URDF). MuJoCo's contacts are soft: ``solref`` / ``solimp`` set the softness (docs/benchmarks.md,
  "MuJoCo backend and sim-to-sim", gives the measured effect).
- sensing: each contact patch's cells are sites of the model (``<contact>_cell_<i>_<j>``, H5's 12
  sole sensors); each contact point's force (its ``efc_force`` entries, ``mj_contactForce``'s) goes through
  :func:`~h5gym.sim.world.sense_contacts`, PyBullet's own: the same pressure points, cells, centres
  of pressure, support corners and ZMP on the floor.

Conventions (docs/method.md, "Conventions"): world frame z up, x forward, y left; SI units.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display

import mujoco
import numpy as np

from h5gym.dynamics.kinematics import rotation_to_quaternion
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import GRAVITY
from h5gym.palette import FLOOR_DARK_RGB, FLOOR_LIGHT_RGB, FLOOR_TILE_M, part_rgb, unit_rgb
from h5gym.robots import load_robot
from h5gym.scene import Box
from h5gym.sim.base import PerJoint, World, per_joint
from h5gym.sim.camera import Camera, Overlay, draw_overlay
from h5gym.sim.exceptions import SimulationError
from h5gym.sim.world import ContactSensing, _compose, _rotation_rows, sense_contacts

#: Default contact softness (MuJoCo's solref: time constant, s, and damping ratio). The time
#: constant is the smallest MuJoCo allows at Δt = 1 ms (2 Δt): the stiffest contact, closest to
#: PyBullet's rigid one.
SOLREF = (0.002, 1.0)
#: Default solimp (d0, d_width, width m, midpoint, power): MuJoCo's defaults.
SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
#: Default rotor inertia (armature) per unit of effort limit, kg·m² / (N·m) = s²: the reflected
#: inertia of a geared servo, larger for the stronger ones (H5's knee: 0.03 kg·m²). MuJoCo's
#: constraint solver does not see the implicit damping of the servo (k_d Δt, up to 0.3 kg·m² on
#: H5's legs, against link inertias of 1e-4 to 1e-2), and without armature the standing robot's
#: soles chatter (docs/benchmarks.md, "MuJoCo backend and sim-to-sim"); PyBullet, whose damper is a
#: constraint solved with the contacts, needs none.
ARMATURE_PER_EFFORT = 2e-4
#: Mesh file formats MuJoCo's compiler reads; others are converted (:func:`_readable_meshes`).
MUJOCO_MESH_FORMATS = (".stl", ".obj", ".msh")
#: Collision bits: robot geoms collide with the environment's, not with each other.
_ROBOT_CONTYPE, _SCENE_CONTYPE = 1, 2


class MujocoWorld(World):
    """A humanoid standing on a floor, in its own MuJoCo model and data.

    Args:
        robot: the robot (default: H5, ``h5gym.load_robot("h5")``).
        physics_hz: physics and servo rate, Hz (H5: 1 kHz, a 1 ms servo loop).
        scene: static boxes resting in the world, each with its friction coefficient.
        floor_friction: Coulomb friction coefficient of the floor (the contact's).
        floor_height: height of the floor plane, m.
        kp: joint stiffness, N·m/rad, given as for :class:`~h5gym.sim.H5World` (same defaults).
        kd: joint damping, N·m·s/rad, likewise.
        mass_scale: model error: factor on the mass and inertia of every link (a float) or of the
            named URDF links (a mapping; others keep 1).
        sensor_grid: force-sensing cells (nx, ny) per contact patch (default 4 × 3 = 12).
        armature: rotor inertia of each joint, kg·m², given like ``kp`` (default
            ``ARMATURE_PER_EFFORT`` × effort limit; 0 for none).
        solver_iterations: iterations of MuJoCo's constraint solver per step (its Newton solver
            stops earlier when converged).
        solref: contact softness, MuJoCo's (time constant, s; damping ratio) (default ``SOLREF``).
        solimp: contact impedance, MuJoCo's 5 numbers (default ``SOLIMP``).
        cone: friction cone, ``"elliptic"`` (default) or ``"pyramidal"``.
        cold_start_runs: clear the constraint solver's warm start (``qacc_warmstart``) at the start
            of each :meth:`run`, as ``mujoco.rollout`` starts each rollout: the physics of the
            vectorised environment (:mod:`h5gym.envs.vector`), one rollout per control step.
        spec_edit: a function ``(spec, robot)`` that edits the model's ``mujoco.MjSpec`` before it
            is compiled (the vectorised environment adds its sensors with it); None for none.
        gui: not available with MuJoCo here (raises): use the PyBullet engine for a window.

    Raises:
        SimulationError: a gain or mass scale names an unknown joint or link or is negative, an
            option is out of range, or MuJoCo cannot compile the robot.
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
        sensor_grid: tuple[int, int] = (4, 3),
        armature: float | Mapping[str, float] | np.ndarray | None = None,
        solver_iterations: int = 50,
        solref: Sequence[float] = SOLREF,
        solimp: Sequence[float] = SOLIMP,
        cone: str = "elliptic",
        cold_start_runs: bool = False,
        spec_edit: Callable[[Any, Robot], None] | None = None,
        gui: bool = False,
    ) -> None:
        if physics_hz <= 0:
            raise SimulationError(f"physics_hz must be positive, got {physics_hz}")
        if gui:
            raise SimulationError("gui=True: the MuJoCo engine has no window here; use engine='pybullet'")
        if cone not in ("elliptic", "pyramidal"):
            raise SimulationError(f"cone must be 'elliptic' or 'pyramidal', got {cone!r}")
        self.robot = robot if robot is not None else load_robot("h5")
        self.physics_hz = float(physics_hz)
        self.floor_height = float(floor_height)
        self.sensor_grid = (int(sensor_grid[0]), int(sensor_grid[1]))
        self.time_s = 0.0
        #: Actuated joints in ``q[7:]`` order (the robot's).
        self.joint_names: tuple[str, ...] = self.robot.joint_names
        #: Number of ``mj_step`` calls so far (for the benchmarks' overhead figure).
        self.mj_steps = 0
        self._effort = self._effort_limits()
        self._cold_start_runs = bool(cold_start_runs)
        self._model = self._compile(
            scene, floor_friction, tuple(solref), tuple(solimp), cone, solver_iterations, spec_edit
        )
        self._data = mujoco.MjData(self._model)
        self._index()
        #: Rotor inertia of each joint, kg·m², in :attr:`joint_names` order.
        self.armature = per_joint(armature, ARMATURE_PER_EFFORT * self._effort, self.joint_names, "armature")
        self._model.dof_armature[self._vadr] = self.armature
        self._set_masses(mass_scale)
        self._set_gains(kp, kd)
        self._push_force = np.zeros(3)
        self._push_steps = 0
        self._renderer: Any = None
        self._closed = False

    # ----------------------------------------------------------------------------------------------
    # construction

    def _effort_limits(self) -> np.ndarray:
        """URDF effort limits τ_max, N·m, in :attr:`joint_names` order (Pinocchio's copy of them)."""
        model = self.robot.model
        return np.array(
            [model.effortLimit[model.joints[model.getJointId(n)].idx_v] for n in self.joint_names]
        )

    def _compile(
        self,
        scene: Sequence[Box],
        floor_friction: float,
        solref: tuple[float, ...],
        solimp: tuple[float, ...],
        cone: str,
        solver_iterations: int,
        spec_edit: Callable[[Any, Robot], None] | None = None,
    ) -> Any:
        try:
            spec = mujoco.MjSpec.from_string(self.robot.urdf)
        except ValueError as exc:
            raise SimulationError(
                f"MuJoCo could not read the URDF of robot {self.robot.name!r}: {_one_line(exc)}"
            ) from None
        spec.compiler.fusestatic = False  # keep the contact frames' fixed links as bodies
        _readable_meshes(spec, self.robot.name)
        # The importer has left the URDF's visual meshes out (its default for a URDF); keep the
        # textures and materials added below for render().
        spec.compiler.discardvisual = False
        roots = list(spec.worldbody.bodies)
        if len(roots) != 1:
            raise SimulationError(f"robot {self.robot.name!r}: the URDF must have one root link")
        roots[0].add_freejoint()
        # The force-sensing cells of each contact patch as sites ("<contact>_cell_<i>_<j>", the cell
        # (i, j) of ContactSensing.cell_forces) on its frame's body: H5's 12 sole sensors, in the
        # model for viewers and users (site group 4, hidden by default); no physics.
        nx, ny = self.sensor_grid
        for name, contact in self.robot.contacts.items():
            body = spec.body(contact.link)
            sx, sy = (float(v) for v in contact.size)
            # A contact on a link (pelvis, thigh): its cells placed on the link by the patch frame.
            placed = {} if contact.on_limb else {"quat": _quaternion_wxyz(contact.link_rotation)}
            for i in range(nx):
                for j in range(ny):
                    cell = [(i + 0.5) * sx / nx - sx / 2, (j + 0.5) * sy / ny - sy / 2, 0.0]
                    if not contact.on_limb:
                        cell = (contact.link_position + contact.link_rotation @ cell).tolist()
                    body.add_site(
                        name=f"{name}_cell_{i}_{j}",
                        type=mujoco.mjtGeom.mjGEOM_BOX,
                        pos=cell,
                        size=[sx / nx / 2, sy / ny / 2, 0.001],
                        group=4,
                        rgba=[0.9, 0.3, 0.2, 0.6],
                        **placed,
                    )
        # For render(): PyBullet's colours (soles and hands apart from the body, part_rgb; the
        # floor's checker of FLOOR_TILE_M tiles on a white sky), a light from above, the headlight.
        limb_of = {contact.link: contact.limb for contact in self.robot.contacts.values()}
        for geom in spec.geoms:
            geom.contype, geom.conaffinity = _ROBOT_CONTYPE, _SCENE_CONTYPE
            geom.condim = 3
            geom.friction = [1.0, 0.0, 0.0]
            geom.solref, geom.solimp = solref, solimp
            geom.rgba = [*unit_rgb(part_rgb(_limb_of_body(geom.parent, limb_of))), 1.0]
        world = spec.worldbody
        world.add_light(pos=[0.0, 0.0, 4.0], dir=[0.0, 0.0, -1.0], diffuse=[0.6, 0.6, 0.6])
        spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
        spec.add_texture(
            name="sky",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT,
            width=8,
            height=8,
            rgb1=[1.0, 1.0, 1.0],
            rgb2=[1.0, 1.0, 1.0],
        )
        spec.add_texture(
            name="floor_checker",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            width=64,
            height=64,
            rgb1=list(unit_rgb(FLOOR_LIGHT_RGB)),
            rgb2=list(unit_rgb(FLOOR_DARK_RGB)),
        )
        # One texture is 2 × 2 tiles; on a plane, texuniform repeats it texrepeat times per 2 m
        # (measured on a frame against PyBullet's tiles).
        material = spec.add_material(name="floor", texrepeat=[1.0 / FLOOR_TILE_M] * 2, texuniform=True)
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_checker"
        floor = world.add_geom(
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            name="floor",
            size=[20.0, 20.0, 0.1],
            pos=[0.0, 0.0, self.floor_height],
            material="floor",
        )
        boxes = [
            world.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                name=f"scene_{i}_{box.name}",
                size=[0.5 * s for s in box.size],
                pos=list(box.position),
            )
            for i, box in enumerate(scene)
        ]
        for geom, friction in (
            (floor, floor_friction),
            *zip(boxes, (b.friction for b in scene), strict=True),
        ):
            geom.contype, geom.conaffinity = _SCENE_CONTYPE, _ROBOT_CONTYPE
            geom.condim, geom.priority = 3, 1
            geom.rgba = [1.0, 1.0, 1.0, 1.0] if geom is floor else [0.55, 0.45, 0.35, 1.0]
            geom.friction = [float(friction), 0.0, 0.0]
            geom.solref, geom.solimp = solref, solimp
        for name, effort in zip(self.joint_names, self._effort, strict=True):
            spec.add_actuator(
                name=name,
                target=name,
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                gainprm=[1.0] + [0.0] * 9,
                biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                forcerange=[-float(effort), float(effort)],
            )
        option = spec.option
        option.timestep = self.dt
        option.gravity = [0.0, 0.0, -GRAVITY]
        option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        option.cone = (
            mujoco.mjtCone.mjCONE_ELLIPTIC if cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
        )
        option.iterations = int(solver_iterations)
        if spec_edit is not None:
            spec_edit(spec, self.robot)
        try:
            return spec.compile()
        except ValueError as exc:
            raise SimulationError(
                f"MuJoCo could not compile robot {self.robot.name!r}: {_one_line(exc)}"
            ) from None

    def _index(self) -> None:
        m = self._model
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.joint_names]
        missing = [n for n, i in zip(self.joint_names, ids, strict=True) if i < 0]
        if missing:
            raise SimulationError(f"MuJoCo model lacks joints {', '.join(missing)}")
        self._qadr = np.array([m.jnt_qposadr[i] for i in ids])
        self._vadr = np.array([m.jnt_dofadr[i] for i in ids])
        # q and v of the state in one gather each: MuJoCo's root quaternion (w, x, y, z) to
        # Pinocchio's (x, y, z, w), the joints to joint_names order.
        self._q_index = np.r_[0, 1, 2, 4, 5, 6, 3, self._qadr]
        self._v_index = np.r_[0:6, self._vadr]
        self._root = int(m.jnt_bodyid[0])  # the free joint's body: the URDF root link
        #: Body id by URDF link name.
        self._body_of = {m.body(b).name: b for b in range(1, m.nbody)}
        self._contact_names = tuple(self.robot.contacts)
        self._contact_bodies = [self._body_of[self.robot.contacts[n].link] for n in self._contact_names]
        #: Patch frame in its body's frame (position, rotation rows) of the contacts on a link that
        #: is not their own frame (pelvis, thighs); None for a limb's contact.
        self._patch_placement = [
            None if c.on_limb else (c.link_position.tolist(), c.link_rotation.reshape(9).tolist())
            for c in (self.robot.contacts[n] for n in self._contact_names)
        ]
        # Patch index of each body (-1: none): the body carrying the collision geoms of the patch's
        # frame, up its welds (a frame link without geoms, like H5's soles).
        self._patch_of = np.full(m.nbody, -1)
        for i, body in enumerate(self._contact_bodies):
            while m.body_geomnum[body] == 0 and m.body_jntnum[body] == 0 and m.body_parentid[body] > 0:
                body = int(m.body_parentid[body])
            self._patch_of[body] = i
        self._patch_size = [tuple(self.robot.contacts[n].size.tolist()) for n in self._contact_names]
        #: Per geom: whether it is the robot's, and its contact patch (-1: none), as lists.
        self._robot_geom_list: list[bool] = (m.geom_bodyid > 0).tolist()
        self._patch_of_geom_list: list[int] = self._patch_of[m.geom_bodyid].tolist()
        self._elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        #: The geoms an overlay's floor marks show on: the floor and the contact patches' geoms.
        self._marked_geoms = np.r_[
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor"),
            np.flatnonzero(self._patch_of[m.geom_bodyid] >= 0),
        ]
        self._wrench = np.zeros(6)

    def _set_masses(self, mass_scale: float | Mapping[str, float]) -> None:
        m = self._model
        if isinstance(mass_scale, Mapping):
            unknown = sorted(set(mass_scale) - set(self._body_of))
            if unknown:
                raise SimulationError(
                    f"mass_scale: robot {self.robot.name!r} has no link {', '.join(unknown)}"
                )
            scale = np.ones(m.nbody)
            for name, s in mass_scale.items():
                scale[self._body_of[name]] = float(s)
        else:
            scale = np.full(m.nbody, float(mass_scale))
            scale[0] = 1.0
        if (scale <= 0).any():
            raise SimulationError("mass_scale: factors must be positive")
        m.body_mass[:] *= scale
        m.body_inertia[:] *= scale[:, None]
        mujoco.mj_setConst(m, self._data)
        #: Link masses, kg, by body id (world first, 0).
        self._masses = m.body_mass.copy()

    def _set_gains(self, kp: PerJoint, kd: PerJoint) -> None:
        super()._set_gains(kp, kd)
        bias = self._model.actuator_biasprm
        bias[:, 1] = -self.kp
        bias[:, 2] = -self.kd

    # ----------------------------------------------------------------------------------------------
    # state

    @property
    def model(self) -> Any:
        """The compiled ``mujoco.MjModel`` (for queries this class does not wrap)."""
        return self._model

    @property
    def data(self) -> Any:
        """The ``mujoco.MjData`` of this world."""
        return self._data

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Put the robot at configuration ``q`` (7+n,) with velocity ``v`` (6+n,) (default zero).

        Clears the simulation time and any push in progress. The floor is not checked.
        """
        q, v = self._checked_state(q, v)
        m, d = self._model, self._data
        mujoco.mj_resetData(m, d)
        quat = q[3:7] / np.linalg.norm(q[3:7])
        d.qpos[:3] = q[:3]
        d.qpos[3:7] = (quat[3], quat[0], quat[1], quat[2])
        d.qpos[self._qadr] = q[7:]
        rot = _rotation(quat)
        d.qvel[:3] = rot @ v[:3]  # MuJoCo: the free joint's linear velocity in the world frame
        d.qvel[3:6] = v[3:6]  # and its angular velocity in the body frame, as Pinocchio's
        d.qvel[self._vadr] = v[6:]
        mujoco.mj_forward(m, d)
        self.time_s = 0.0
        self._push_steps = 0

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Generalized position q (7+n,) and velocity v (6+n,), Pinocchio's free-flyer convention.

        q: root pose of the URDF root frame (position, m; quaternion x, y, z, w), joint angles, rad.
        v: root linear and angular velocity in the root frame, m/s and rad/s, then joint rates, rad/s.
        """
        d = self._data
        q = d.qpos[self._q_index]
        v = d.qvel[self._v_index]
        # MuJoCo: the free joint's linear velocity in the world frame; Pinocchio: in the root frame.
        v[:3] = _rotation(q[3:7]).T @ v[:3]
        return q, v

    def cog(self) -> np.ndarray:
        """Centre of gravity of the robot, world frame, m, (3,), from MuJoCo's body poses at the
        current state."""
        m, d = self._model, self._data
        mujoco.mj_kinematics(m, d)
        return np.asarray(self._masses @ d.xipos / self._masses.sum())

    @property
    def mass(self) -> float:
        """Total mass of the simulated robot (with the mass scale applied), kg."""
        return float(self._masses.sum())

    def save_state(self) -> np.ndarray:
        """The world's full physics state (MuJoCo's integration state), for :meth:`restore_state`."""
        m, d = self._model, self._data
        # Contacts of the current state, so that sensing after a restore reads the same forces.
        mujoco.mj_forward(m, d)
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        return state

    def restore_state(self, state: np.ndarray) -> None:
        """Go back to a state of :meth:`save_state`; bit-identical stepping from there."""
        m, d = self._model, self._data
        mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(m, d)
        self._push_steps = 0

    # ----------------------------------------------------------------------------------------------
    # stepping

    def run(self, q_targets: np.ndarray, v_targets: np.ndarray) -> None:
        """Advance ``len(q_targets)`` physics steps, the servo tracking row k of the targets at step k.

        Args:
            q_targets: joint angle targets, rad, (m, n) in :attr:`joint_names` order.
            v_targets: joint rate targets, rad/s, (m, n).
        """
        m, d = self._model, self._data
        # The servo's target term k_p q* + k_d q̇* for every step at once; MuJoCo adds the bias.
        controls = self.kp * np.asarray(q_targets, dtype=float) + self.kd * np.asarray(v_targets, dtype=float)
        # The push, at the root link's centre of mass, for its first `pushed` steps.
        pushed = min(self._push_steps, len(controls))
        self._push_steps -= pushed
        root_force = d.xfrc_applied[self._root, :3]
        if pushed:
            root_force[:] = self._push_force
        if self._cold_start_runs:
            d.qacc_warmstart[:] = 0.0
        ctrl, step, dt, t = d.ctrl, mujoco.mj_step, self.dt, self.time_s
        for k, row in enumerate(controls):
            if k == pushed:
                root_force[:] = 0.0
            ctrl[:] = row
            step(m, d)
            t += dt
        self.time_s = t
        self.mj_steps += len(controls)

    def joint_torque(self) -> np.ndarray:
        """Joint torques of the last physics step, N·m, (n,): the clipped servo torque."""
        return np.asarray(self._data.actuator_force.copy())

    # ----------------------------------------------------------------------------------------------
    # sensing

    def sensing(self) -> ContactSensing:
        """Contact forces of the last physics step: sensor cells, centres of pressure, ZMP.

        Contact points and patch frames are those of the state the step's forces were computed at.
        """
        d = self._data
        bodies = self._contact_bodies

        def pose_of(patch: int) -> tuple[Sequence[float], Sequence[float]]:
            body = bodies[patch]
            placement = self._patch_placement[patch]
            if placement is not None:
                return _compose(d.xpos[body].tolist(), d.xmat[body].tolist(), *placement)
            return d.xpos[body].tolist(), d.xmat[body].tolist()

        return sense_contacts(
            self._robot_contacts(),
            pose_of,
            time_s=self.time_s,
            contact_names=self._contact_names,
            patch_size=self._patch_size,
            sensor_grid=self.sensor_grid,
            floor_height=self.floor_height,
        )

    def _robot_contacts(self) -> list[tuple[int, float, float, float, float, float, float]]:
        """The contact points between the robot and its environment, as
        :func:`~h5gym.sim.world.sense_contacts` takes them: patch index, point (world, m), force
        on the robot (world, N).

        A handful of points per step: plain floats from one ``tolist`` per array cost less than
        numpy's per-call overhead on arrays this small (measured: 16 µs for 8 contacts, against
        28 µs with a ``mj_contactForce`` call per point and 62 µs vectorised).
        """
        m, d = self._model, self._data
        robot_geom, patch_of, wrench = self._robot_geom_list, self._patch_of_geom_list, self._wrench
        contact = d.contact
        # With an elliptic cone a contact's frame force (normal, two tangents) is its efc_force
        # entries, what mj_contactForce copies; a pyramidal cone's needs mj_contactForce's decoding.
        efc = d.efc_force.tolist() if self._elliptic else None
        out = []
        for i, ((g1, g2), frame, (x, y, z), address) in enumerate(
            zip(
                contact.geom.tolist(),
                contact.frame.tolist(),
                contact.pos.tolist(),
                contact.efc_address.tolist(),
                strict=True,
            )
        ):
            first_robot = robot_geom[g1]
            if first_robot == robot_geom[g2]:
                continue
            if address < 0:  # a contact the solver left out (in the margin): no force
                c_n = c_a = c_b = 0.0
            elif efc is not None:
                c_n, c_a, c_b = efc[address], efc[address + 1], efc[address + 2]
            else:
                mujoco.mj_contactForce(m, d, i, wrench)
                c_n, c_a, c_b = wrench[0], wrench[1], wrench[2]
            # Frame rows: the normal (geom1 -> geom2) and two tangents; the force acts on geom2.
            sign = -1.0 if first_robot else 1.0
            out.append(
                (
                    patch_of[g1 if first_robot else g2],
                    x,
                    y,
                    z,
                    sign * (c_n * frame[0] + c_a * frame[3] + c_b * frame[6]),
                    sign * (c_n * frame[1] + c_a * frame[4] + c_b * frame[7]),
                    sign * (c_n * frame[2] + c_a * frame[5] + c_b * frame[8]),
                )
            )
        return out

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
        """RGB image (height, width, 3) uint8 from a camera looking at ``target_m`` (world, m;
        None: the root link, a camera that follows the torso), placed as :meth:`H5World.render
        <h5gym.sim.H5World.render>` places it (:class:`~h5gym.sim.camera.Camera`'s eye, view and
        field of view); MuJoCo's offscreen renderer, which needs an OpenGL context
        (``MUJOCO_GL=egl`` without a display). ``overlay`` (:class:`~h5gym.sim.camera.Overlay`) is
        drawn on the frame as on PyBullet's: its floor marks only where a segmentation render
        shows the floor or a contact patch's geoms, so the legs hide what they stand in front of.

        Raises:
            SimulationError: no OpenGL context can be made on this machine.
        """
        m, d = self._model, self._data
        if self._renderer is None or self._renderer.width != width or self._renderer.height != height:
            if self._renderer is not None:
                self._renderer.close()
            try:
                self._renderer = mujoco.Renderer(m, height, width)
            except Exception as exc:  # every GL back end fails its own way
                raise SimulationError(
                    f"MuJoCo rendering needs an OpenGL context (set MUJOCO_GL=egl or osmesa): {exc}"
                ) from None
        view = Camera(
            width=int(width),
            height=int(height),
            target_m=tuple(d.qpos[:3].tolist() if target_m is None else target_m),
            distance_m=distance_m,
            yaw_deg=yaw_deg,
            pitch_deg=pitch_deg,
            fov_deg=fov_deg,
        )
        m.vis.global_.fovy = fov_deg  # the free camera's vertical field of view, read at each scene
        camera = mujoco.MjvCamera()
        camera.lookat[:] = view.target_m
        camera.distance = distance_m
        # MuJoCo's eye is lookat - d (cos e cos a, cos e sin a, sin e): azimuth a = yaw + 90° and
        # elevation e = pitch put it at Camera.eye_m (PyBullet's yaw 0 looks along +y).
        camera.azimuth = yaw_deg + 90.0
        camera.elevation = pitch_deg
        renderer = self._renderer
        renderer.update_scene(d, camera)
        rgb = np.ascontiguousarray(renderer.render())
        if overlay is None:
            return rgb
        renderer.enable_segmentation_rendering()
        try:
            renderer.update_scene(d, camera)
            segmentation = renderer.render()  # (H, W, 2): object id, object type (-1: none)
        finally:
            renderer.disable_segmentation_rendering()
        geom = np.where(segmentation[:, :, 1] == mujoco.mjtObj.mjOBJ_GEOM, segmentation[:, :, 0], -1)
        return draw_overlay(rgb, view, overlay, np.isin(geom, self._marked_geoms))

    def close(self) -> None:
        """Release the renderer; the world is unusable afterwards."""
        if not self._closed:
            self._closed = True
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None


def _limb_of_body(body: Any, limb_of: Mapping[str, str]) -> str | None:
    """The limb of the contact patch on ``body`` or on a link welded below it without geoms of its
    own (a sole frame), None for another body: the colour of its geoms, as PyBullet paints them."""
    if body.name in limb_of:
        return limb_of[body.name]
    for child in body.bodies:
        if not child.joints and not child.geoms:
            limb = _limb_of_body(child, limb_of)
            if limb is not None:
                return limb
    return None


def _readable_meshes(spec: Any, robot_name: str) -> None:
    """Point the meshes of ``spec`` that MuJoCo cannot read (Romeo's COLLADA ``.dae`` collision
    meshes) at STL copies, converted once by trimesh into ``$H5GYM_CACHE/mujoco_meshes`` (named by
    the source's SHA-256; vertices in the source's units, the URDF's mesh scale kept).

    Raises:
        SimulationError: trimesh (or, for ``.dae``, pycollada) is missing, or cannot read a mesh.
    """
    foreign = [mesh for mesh in spec.meshes if Path(mesh.file).suffix.lower() not in MUJOCO_MESH_FORMATS]
    if not foreign:
        return
    first = Path(foreign[0].file)
    try:
        import trimesh

        if any(Path(mesh.file).suffix.lower() == ".dae" for mesh in foreign):
            import collada  # noqa: F401  (trimesh's COLLADA reader)
    except ImportError:
        raise SimulationError(
            f"robot {robot_name!r}: MuJoCo reads {', '.join(MUJOCO_MESH_FORMATS)} meshes, not "
            f"{first.suffix} ({first.name}): run `make setup-mujoco` (trimesh and pycollada convert "
            "them), or give the URDF STL or OBJ collision meshes"
        ) from None
    from h5gym.envs.cache import cache_dir, sha256

    folder = cache_dir() / "mujoco_meshes"
    folder.mkdir(parents=True, exist_ok=True)
    for mesh in foreign:
        source = Path(mesh.file)
        try:
            target = folder / f"{source.stem}-{sha256(source.read_bytes())[:16]}.stl"
            if not target.exists():
                converted = trimesh.load(source, force="mesh")
                partial = target.with_suffix(f".{os.getpid()}.part")
                converted.export(partial, file_type="stl")
                os.replace(partial, target)  # whole or not at all, also with several processes
        except Exception as exc:  # trimesh's readers raise their own types
            raise SimulationError(
                f"robot {robot_name!r}: cannot convert mesh {source} to STL for MuJoCo: {_one_line(exc)}"
            ) from None
        mesh.file = str(target)


def _one_line(exc: BaseException) -> str:
    """MuJoCo's message on one line (its compiler errors span several)."""
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (x, y, z, w)."""
    return np.array(_rotation_rows(quat.tolist())).reshape(3, 3)


def _quaternion_wxyz(rotation: np.ndarray) -> list[float]:
    """MuJoCo's quaternion (w, x, y, z) of a rotation matrix (3, 3)."""
    x, y, z, w = rotation_to_quaternion(np.asarray(rotation, dtype=float)[None])[0]
    return [float(w), float(x), float(y), float(z)]
