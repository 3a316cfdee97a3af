"""The world interface every physics engine implements, and what the engines share.

:class:`World` is what an environment, a controller or :func:`~h5gym.sim.play` may use of a
simulated humanoid: reset and read the state in Pinocchio's free-flyer convention, step the joint
PD servo, push the torso, read the force sensors (:class:`~h5gym.sim.ContactSensing`), save and
restore the physics state, render. :class:`~h5gym.sim.H5World` (PyBullet) and
:class:`~h5gym.sim.mujoco_world.MujocoWorld` (MuJoCo) implement it; the servo's default gains and
the argument forms (scalar, joint-name mapping, array) are defined here once for both.

Conventions (docs/method.md, "Conventions"): world frame z up, x forward, y left; SI units;
``q = [root xyz, root quaternion (x, y, z, w), joints]`` with the root the URDF root link's frame,
``v = [root linear, root angular, joint rates]`` with the root terms in the root frame.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from h5gym.dynamics.robot import Robot
from h5gym.scene import Box
from h5gym.sim.exceptions import SimulationError

if TYPE_CHECKING:
    from h5gym.sim.world import ContactSensing

#: Default stiffness per unit of effort limit, (N·m/rad) / (N·m) = 1/rad: a stiff position servo
#: like H5's, at its torque limit 1/200 rad = 0.29° from its target. A softer servo sags under the
#: load in single support and the open-loop walk drifts from its plan (docs/benchmarks.md, "Servo
#: stiffness").
KP_PER_EFFORT = 200.0
#: Default damping per unit of effort limit, (N·m·s/rad) / (N·m) = s/rad (k_d / k_p = 10 ms).
KD_PER_EFFORT = 2.0
#: Bound on k_p Δt² / I for the default stiffness (I from :func:`effective_inertia`): the explicit
#: spring diverges beyond 4; only the lightest joints (eyes, grippers, wrists) reach the bound.
KP_STABILITY = 0.5

#: A per-joint value: None (the default), a scalar, a joint-name mapping or an (n,) array.
PerJoint = float | Mapping[str, float] | np.ndarray | None


class World(ABC):
    """A humanoid standing on a floor in one physics engine: the interface of every engine.

    Attributes set by the engine's constructor: ``robot``, ``physics_hz`` (Hz), ``floor_height``
    (m), ``sensor_grid`` (cells per patch), ``time_s`` (s), ``joint_names`` (the robot's joint
    order, that of ``q[7:]``), ``kp`` (N·m/rad) and ``kd`` (N·m·s/rad) per joint.
    """

    robot: Robot
    physics_hz: float
    floor_height: float
    sensor_grid: tuple[int, int]
    time_s: float
    joint_names: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    #: URDF effort limits τ_max, N·m, in :attr:`joint_names` order.
    _effort: np.ndarray
    _contact_names: tuple[str, ...]
    _push_force: np.ndarray
    _push_steps: int

    @abstractmethod
    def __init__(
        self,
        robot: Robot | None = None,
        *,
        physics_hz: float = 1000.0,
        scene: Sequence[Box] = (),
        floor_friction: float = 1.0,
        floor_height: float = 0.0,
        kp: PerJoint = None,
        kd: PerJoint = None,
        mass_scale: float | Mapping[str, float] = 1.0,
        sensor_grid: tuple[int, int] = (4, 3),
        solver_iterations: int = 50,
        gui: bool = False,
        **engine_options: Any,
    ) -> None:
        """The robot (default H5) on the floor plane z = ``floor_height`` (m) with the static
        ``scene`` boxes, its joint PD servo at ``physics_hz`` (Hz); ``engine_options`` are the
        engine's own contact settings. Each engine documents the arguments."""

    def _set_gains(self, kp: PerJoint, kd: PerJoint) -> None:
        """The servo gains: ``KP_PER_EFFORT`` × τ_max bounded by ``KP_STABILITY`` I / Δt² and
        ``KD_PER_EFFORT`` × τ_max unless given (:func:`per_joint` forms)."""
        inertia = effective_inertia(self.robot)
        kp_default = np.minimum(KP_PER_EFFORT * self._effort, KP_STABILITY * inertia / self.dt**2)
        #: Joint stiffness k_p, N·m/rad, in :attr:`joint_names` order.
        self.kp = per_joint(kp, kp_default, self.joint_names, "kp")
        #: Joint damping k_d, N·m·s/rad, in :attr:`joint_names` order.
        self.kd = per_joint(kd, KD_PER_EFFORT * self._effort, self.joint_names, "kd")

    def _checked_state(self, q: np.ndarray, v: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """``q`` (7+n,) and ``v`` (6+n,) (zero if None) as float arrays, shapes checked."""
        n = len(self.joint_names)
        q = np.asarray(q, dtype=float)
        v = np.zeros(6 + n) if v is None else np.asarray(v, dtype=float)
        if q.shape != (7 + n,) or v.shape != (6 + n,):
            raise SimulationError(
                f"reset: q must be ({7 + n},) and v ({6 + n},), got {q.shape} and {v.shape}"
            )
        return q, v

    # ----------------------------------------------------------------------------------------------
    # what every engine shares

    @property
    def dt(self) -> float:
        """Physics step Δt, s."""
        return 1.0 / self.physics_hz

    @property
    def effort_limit(self) -> np.ndarray:
        """Joint torque limits from the URDF, N·m, (n,)."""
        return self._effort.copy()

    @property
    def contact_names(self) -> tuple[str, ...]:
        """The contact patches :meth:`sensing` reports on, in its order (robot-file contacts)."""
        return self._contact_names

    def configuration(self) -> np.ndarray:
        """Generalized position q (7+n,): root pose of the URDF root frame, joint angles, rad."""
        return self.state()[0]

    def velocity(self) -> np.ndarray:
        """Generalized velocity v (6+n,): root linear and angular velocity in the root frame, m/s
        and rad/s (Pinocchio's free-flyer convention), then joint rates, rad/s."""
        return self.state()[1]

    def step(self, q_target: np.ndarray, v_target: np.ndarray | None = None) -> None:
        """Advance one physics step Δt with the joint PD servo tracking the targets.

        Args:
            q_target: joint angle targets, rad, (n,) in :attr:`joint_names` order (the root is not
                actuated, so it is not part of the target).
            v_target: joint rate targets, rad/s, (n,) (default zero).
        """
        q_targets = np.asarray(q_target, dtype=float).reshape(1, -1)
        v_targets = np.zeros_like(q_targets) if v_target is None else np.asarray(v_target, dtype=float)
        self.run(q_targets, v_targets.reshape(1, -1))

    def apply_push(self, force_N: np.ndarray, duration_s: float) -> None:
        """Push the torso with a constant force (world frame, N, (3,)) at its centre of mass for
        the next ``duration_s`` seconds of :meth:`step` calls (rounded to whole steps)."""
        self._push_force = np.asarray(force_N, dtype=float).reshape(3)
        self._push_steps = max(0, round(duration_s * self.physics_hz))

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ----------------------------------------------------------------------------------------------
    # what each engine implements

    @abstractmethod
    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Put the robot at configuration ``q`` (7+n,) with velocity ``v`` (6+n,) (default zero);
        clears the simulation time and any push in progress."""

    @abstractmethod
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Generalized position q (7+n,) and velocity v (6+n,), Pinocchio's free-flyer convention."""

    @abstractmethod
    def run(self, q_targets: np.ndarray, v_targets: np.ndarray) -> None:
        """Advance ``len(q_targets)`` physics steps, the servo tracking row k of the targets
        (rad, rad/s, (m, n)) at step k."""

    @abstractmethod
    def joint_torque(self) -> np.ndarray:
        """Joint torques of the last physics step, N·m, (n,)."""

    @abstractmethod
    def sensing(self) -> ContactSensing:
        """Contact forces of the last physics step: sensor cells, centres of pressure, ZMP."""

    @abstractmethod
    def cog(self) -> np.ndarray:
        """Centre of gravity of the robot, world frame, m, (3,), from the engine's link poses."""

    @property
    @abstractmethod
    def mass(self) -> float:
        """Total mass of the simulated robot (with the mass scale applied), kg."""

    @abstractmethod
    def save_state(self) -> Any:
        """The physics state, for :meth:`restore_state`."""

    @abstractmethod
    def restore_state(self, state: Any) -> None:
        """Go back to a state of :meth:`save_state`; bit-identical stepping from there."""

    @abstractmethod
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
        overlay: Any = None,
    ) -> np.ndarray:
        """RGB image (height, width, 3) uint8 from a camera looking at ``target_m`` (world, m;
        None: the root link) from ``distance_m`` (m) at ``yaw_deg`` about world z (0: looking
        along +y) and ``pitch_deg`` (negative: from above), with the engine's ``overlay``."""

    @abstractmethod
    def close(self) -> None:
        """Release the engine; the world is unusable afterwards (safe to call twice)."""


def per_joint(value: PerJoint, default: np.ndarray, names: Sequence[str], what: str) -> np.ndarray:
    """Expand a gain given as None (default), a scalar, a name -> value mapping or an (n,) array.

    Raises:
        SimulationError: a mapping names an unknown joint, or a value is negative.
    """
    if value is None:
        return default.copy()
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise SimulationError(f"{what}: no joint named {', '.join(unknown)}")
        arr = np.array([float(value.get(name, d)) for name, d in zip(names, default, strict=True)])
    else:
        arr = np.broadcast_to(np.asarray(value, dtype=float), default.shape).copy()
    if (arr < 0).any():
        raise SimulationError(f"{what}: gains must be non-negative")
    return arr


def effective_inertia(robot: Robot) -> np.ndarray:
    """Inertia each joint's torque drives, kg·m², (n,): 1 / (M⁻¹)ᵢᵢ at the neutral posture.

    M is the joint-space mass matrix of the free-floating robot, so the value accounts for the
    reaction on everything the joint connects (an elbow between a light forearm and a light upper
    arm drives far less than the forearm's inertia). An explicit spring on that joint is stable
    only for k_p Δt² / I < 4, whence the bound on the default stiffness.
    """
    model = robot.model
    mass_matrix = pin.crba(model, model.createData(), pin.neutral(model))
    mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
    return np.asarray(1.0 / np.diag(np.linalg.inv(mass_matrix))[6:])
