"""N MuJoCo worlds of one model, stepped together by one ``mujoco.rollout`` call.

The physics of the vectorised environment (:mod:`h5gym.envs.vector`). The worlds share the compiled
model of one :class:`~h5gym.sim.mujoco_world.MujocoWorld` (its servo, contacts, masses and gains)
and keep only their states (MuJoCo's full-physics state vectors, one row per world). The servo's
control term of every physics step of every world goes in as one array; the states after the
steps and the last step's sensor readings come out, with no Python between the steps or the worlds.

What :meth:`MujocoWorld.sensing <h5gym.sim.mujoco_world.MujocoWorld.sensing>` reads from MuJoCo's
contact list in Python comes here from MuJoCo's own sensors, added to the model by
:func:`add_env_sensors` (``MujocoWorld(spec_edit=...)``) and decoded for all worlds at once by
:meth:`MujocoBatch.sensing`:

- ``robot_contacts``: a contact sensor on the robot's subtree reduced to the net force (MuJoCo's
  ``netforce``: the number of contacts, the net force and the torque about the force-weighted
  centroid of the contact points, world frame), from which the contact wrench about the world
  origin and the ZMP on the floor;
- ``<contact>_contacts``: the same on the body carrying the geoms of each contact patch (the
  patch's force and its centroid);
- ``<contact>_origin``, ``<contact>_normal``: the origin and z axis of each patch frame (a site at
  the frame): the patch's normal force is its force along that axis and its centre of pressure
  the point of the patch plane about which its moment has no tangential part.

A sensor reads the state a step starts from, which is also the state whose contacts
:meth:`MujocoWorld.sensing` reports after the step. The rollout clears the constraint solver's warm
start at each call (``qacc_warmstart`` = 0); a :class:`MujocoWorld` with ``cold_start_runs=True``
steps the same, bit for bit.

Conventions (docs/method.md, "Conventions"): world frame z up, x forward, y left; SI units;
Pinocchio's free-flyer ``q``, ``v`` as in :class:`~h5gym.sim.base.World`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout

from h5gym.dynamics.robot import Robot
from h5gym.sim.mujoco_world import MujocoWorld, _quaternion_wxyz
from h5gym.sim.world import CONTACT_FORCE_THRESHOLD_N

#: The name of the robot's net contact sensor.
ROBOT_CONTACTS = "robot_contacts"
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
_CTRL = int(mujoco.mjtState.mjSTATE_CTRL)
_CTRL_XFRC = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED)
#: MuJoCo's contact-sensor data bits and its net-force reduction (``<contact data=... reduce=...>``).
_FOUND, _FORCE, _TORQUE, _POS = (
    1 << int(f)
    for f in (
        mujoco.mjtConDataField.mjCONDATA_FOUND,
        mujoco.mjtConDataField.mjCONDATA_FORCE,
        mujoco.mjtConDataField.mjCONDATA_TORQUE,
        mujoco.mjtConDataField.mjCONDATA_POS,
    )
)
_NETFORCE = 3


def add_env_sensors(spec: Any, robot: Robot) -> None:
    """Add the sensors :meth:`MujocoBatch.sensing` reads to ``spec`` (a ``mujoco.MjSpec`` of
    ``robot`` as :class:`MujocoWorld` builds it: one root body with a free joint)."""
    root = next(iter(spec.worldbody.bodies))
    contact = mujoco.mjtSensor.mjSENS_CONTACT
    spec.add_sensor(
        name=ROBOT_CONTACTS,
        type=contact,
        objtype=mujoco.mjtObj.mjOBJ_XBODY,  # the subtree of the root: every robot geom
        objname=root.name,
        intprm=[_FOUND | _FORCE | _TORQUE | _POS, _NETFORCE, 1],
    )
    for name, patch in robot.contacts.items():
        frame = spec.body(patch.link)
        placed = (
            {}
            if patch.on_limb
            else {
                "pos": patch.link_position.tolist(),
                "quat": _quaternion_wxyz(patch.link_rotation),
            }
        )
        frame.add_site(name=f"{name}_frame", group=5, **placed)
        spec.add_sensor(
            name=f"{name}_origin",
            type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{name}_frame",
        )
        spec.add_sensor(
            name=f"{name}_normal",
            type=mujoco.mjtSensor.mjSENS_FRAMEZAXIS,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{name}_frame",
        )
        # The body carrying the patch's geoms: its frame's body or the first up its welds with
        # geoms (H5's sole frames are links without geoms), as MujocoWorld assigns contact points.
        body = frame
        while not body.geoms and not body.joints and body.parent.name != "world":
            body = body.parent
        spec.add_sensor(
            name=f"{name}_contacts",
            type=contact,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            objname=body.name,
            intprm=[_FORCE | _TORQUE | _POS, _NETFORCE, 1],
        )


@dataclass(frozen=True)
class BatchSensing:
    """What the force sensors of N worlds measure at the last physics step (world frame, SI).

    Attributes:
        total_force: net contact force on each robot, N, (N, 3).
        total_moment: its moment about the world origin, N·m, (N, 3).
        normal_force: force along each contact patch's normal, N, (N, k).
        zmp: ZMP on the floor, m, (N, 3) (NaN when the robot presses less than the threshold).
    """

    total_force: np.ndarray
    total_moment: np.ndarray
    normal_force: np.ndarray
    zmp: np.ndarray


class MujocoBatch:
    """N worlds of the model of ``world`` (compiled with ``spec_edit`` = :func:`add_env_sensors`).

    Args:
        world: the world whose model, servo gains and index the batch uses (not stepped here).
        num_worlds: N.

    Attributes:
        state: MuJoCo's full-physics state of each world, (N, nstate).
        sensordata: each world's sensor readings at its last physics step, (N, nsensordata).
    """

    def __init__(self, world: MujocoWorld, num_worlds: int) -> None:
        m = world.model
        self.model = m
        self.num_worlds = int(num_worlds)
        self.floor_height = world.floor_height
        #: Servo gains per joint (N·m/rad, N·m·s/rad): the control term is k_p q* + k_d q̇*.
        self.kp, self.kd = world.kp.copy(), world.kd.copy()
        self.nstate = mujoco.mj_stateSize(m, _FULL)
        self.nu, self.nbody = m.nu, m.nbody
        self._data = mujoco.MjData(m)
        self._rollout = rollout.Rollout(nthread=0)
        self._models: dict[int, list[Any]] = {}
        #: The rollout's outputs (states, sensor data) by (worlds, steps), reused from call to call.
        self._buffers: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self.state = np.zeros((self.num_worlds, self.nstate))
        self.sensordata = np.zeros((self.num_worlds, m.nsensordata))
        #: The state columns of q and v (Pinocchio's order; time first, then qpos, qvel).
        self.q_columns = 1 + world._q_index
        self.v_columns = 1 + m.nq + world._v_index
        #: The root body's push (xfrc_applied) columns in an XFRC control row.
        self.push_columns = slice(self.nu + 6 * world._root, self.nu + 6 * world._root + 3)

        def sensor(name: str) -> slice:
            s = m.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

        robot = sensor(ROBOT_CONTACTS)
        self._robot_slice = robot
        # The net sensor's rows: found, force F (3), torque T (3), centroid c (3). Gathered for
        # the moment: c's and F's columns permuted for c x F (two products), and T.
        c0, f0, t0 = robot.start + 7, robot.start + 1, robot.start + 4
        self._moment_columns = np.array(
            [
                [start + (i + shift) % 3 for i in range(3)]
                for start, shift in ((c0, 1), (f0, 2), (c0, 2), (f0, 1), (t0, 0))
            ]
        )
        names = world.contact_names
        #: Per patch the columns of its net force, torque, centroid, frame origin and normal.
        self._patch_columns = np.array(
            [np.r_[sensor(f"{n}_contacts"), sensor(f"{n}_origin"), sensor(f"{n}_normal")] for n in names]
        )

    def read_state(self, data: Any) -> tuple[np.ndarray, np.ndarray]:
        """The full-physics state and the sensor readings of one ``mujoco.MjData`` of the model."""
        state = np.empty(self.nstate)
        mujoco.mj_getState(self.model, data, state, _FULL)
        return state, data.sensordata.copy()

    def run(self, rows: np.ndarray, controls: np.ndarray, pushed: np.ndarray | None = None) -> None:
        """Advance worlds ``rows`` (indices, (A,)) by ``controls.shape[1]`` physics steps.

        Args:
            rows: the worlds to step.
            controls: the servo's control term k_p q* + k_d q̇* per world and step, (A, m, nu).
            pushed: a force on each world's root link per step, world frame, N, (A, m, 3); None
                for none.
        """
        a, steps = len(rows), controls.shape[1]
        if pushed is None:
            spec, control = _CTRL, np.ascontiguousarray(controls)
        else:
            spec = _CTRL_XFRC
            control = np.zeros((a, steps, self.nu + 6 * self.nbody))
            control[:, :, : self.nu] = controls
            control[:, :, self.push_columns] = pushed
        models = self._models.get(a)
        if models is None:
            models = self._models[a] = [self.model] * a
        every = a == self.num_worlds
        state0 = self.state if every else self.state[rows]
        buffers = self._buffers.get((a, steps))
        if buffers is None:
            buffers = self._buffers[a, steps] = (
                np.empty((a, steps, self.nstate)),
                np.empty((a, steps, self.model.nsensordata)),
            )
        states, sensordata = buffers
        self._rollout.rollout(
            models,
            [self._data],
            np.ascontiguousarray(state0),
            control,
            control_spec=spec,
            skip_checks=True,
            nstep=steps,
            state=states,
            sensordata=sensordata,
        )
        if every:
            self.state[...] = states[:, -1]
            self.sensordata[...] = sensordata[:, -1]
        else:
            self.state[rows] = states[:, -1]
            self.sensordata[rows] = sensordata[:, -1]

    def configuration(self) -> np.ndarray:
        """q (N, 7+n): root position, m, quaternion (x, y, z, w), joint angles, rad."""
        return self.state[:, self.q_columns]

    def velocity(self) -> np.ndarray:
        """v (N, 6+n) but for the root's linear velocity: MuJoCo's, in the world frame, m/s; then the
        root's angular velocity in the root frame, rad/s, and the joint rates, rad/s."""
        return self.state[:, self.v_columns]

    def sensing(self) -> BatchSensing:
        """The contact sensors' readings of every world at its last physics step."""
        s = self.sensordata
        r = s[:, self._robot_slice]
        # The sensor reports what the robot exerts on its environment: the negated force on it,
        # and the torque about the contacts' centroid c: M_O = -(T + c × F_sensor), computed
        # as c × (-F_sensor) - T (negation is exact: (-p) - (-q) is q - p).
        force = -r[:, 1:4]
        g = s[:, self._moment_columns]  # (N, 5, 3)
        moment = g[:, 2] * g[:, 3]
        moment -= g[:, 0] * g[:, 1]
        moment -= g[:, 4]
        moment[r[:, 0] == 0] = 0.0
        patch = s[:, self._patch_columns]  # (N, k, 15)
        normal_force = -(patch[..., 12:15] * patch[..., 0:3]).sum(axis=-1)
        h = self.floor_height
        fz = force[:, 2]
        pressing = fz >= CONTACT_FORCE_THRESHOLD_N
        safe = np.where(pressing, fz, 1.0)
        zmp = np.empty((self.num_worlds, 3))
        zmp[:, 0] = (h * force[:, 0] - moment[:, 1]) / safe
        zmp[:, 1] = (moment[:, 0] + h * force[:, 1]) / safe
        zmp[:, 2] = h
        zmp[~pressing] = np.nan
        return BatchSensing(force, moment, normal_force, zmp)

    def cop(self) -> np.ndarray:
        """Each patch's centre of pressure on its plane at the last physics step, world, m,
        (N, k, 3): the point of the plane about which the patch's contact moment has no tangential
        part; NaN where the patch's normal force is under ``CONTACT_FORCE_THRESHOLD_N``."""
        patch = self.sensordata[:, self._patch_columns]
        p_force, p_torque, p_centroid = patch[..., 0:3], patch[..., 3:6], patch[..., 6:9]
        origin, normal = patch[..., 9:12], patch[..., 12:15]
        normal_force = -(normal * p_force).sum(axis=-1)
        # o + (n × M_o) / (n · f), M_o the moment about the frame origin o (the sensor's signs
        # cancel in the ratio).
        moment_o = p_torque + _cross(p_centroid - origin, p_force)
        loaded = normal_force >= CONTACT_FORCE_THRESHOLD_N
        cop = origin + _cross(normal, moment_o) / np.where(loaded, -normal_force, 1.0)[..., None]
        cop[~loaded] = np.nan
        return cop


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis (3) (np.cross's axis handling costs more than the products)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out
