"""Open-loop playback of a trajectory file on a simulated robot, with the measured ZMP logged.

The joint angles of the file are the servo targets: linearly interpolated from the file's Δt to the
physics rate, with the slope of each segment as the target joint rate. The root is not actuated; it
starts where the file's first sample puts it and then goes where the contacts take it.

The pieces are separate so that an environment stepping the world itself can reuse them:
:class:`JointTargets` (targets at the physics rate), :func:`measure` (one logged sample) and
:class:`FallCriterion`. :func:`play` strings them together; :func:`scene_of` gives the boxes to build
the world with.

Frames and units: world frame, z up; m, s, rad, N.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from h5gym.dynamics.robot import Robot
from h5gym.scene import Box
from h5gym.sim.exceptions import SimulationError
from h5gym.sim.world import H5World, torso_tilt
from h5gym.trajfile import TrajectoryFile


@dataclass(frozen=True)
class JointTargets:
    """Servo targets of a trajectory at the physics rate, in the world's joint order.

    Attributes:
        t: time of each physics step, s, (N,), starting at the file's first sample.
        q: joint angle targets, rad, (N, n): linear interpolation of the file's samples.
        v: joint rate targets, rad/s, (N, n): slope of the interpolated segment.
        sample_steps: physics step index of each file sample, (T,): the state after
            ``sample_steps[i]`` steps from the start is the state at ``traj.t[i]``.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    sample_steps: np.ndarray

    @classmethod
    def from_trajectory(
        cls, traj: TrajectoryFile, joint_names: tuple[str, ...], physics_hz: float
    ) -> JointTargets:
        """Interpolate ``traj`` to ``physics_hz`` (Hz) for joints ``joint_names`` (world order).

        Raises:
            SimulationError: the file lacks one of the joints or has fewer than two samples.
        """
        q_file = joints_of(traj, joint_names)
        t_file = np.asarray(traj.t, dtype=float)
        if len(t_file) < 2:
            raise SimulationError("a trajectory needs at least two samples to be played")
        sample_steps = np.round((t_file - t_file[0]) * physics_hz).astype(int)
        t = t_file[0] + np.arange(sample_steps[-1] + 1) / physics_hz
        seg = np.clip(np.searchsorted(t_file, t, side="right") - 1, 0, len(t_file) - 2)
        span = t_file[seg + 1] - t_file[seg]
        frac = ((t - t_file[seg]) / span)[:, None]
        delta = q_file[seg + 1] - q_file[seg]
        return cls(t=t, q=q_file[seg] + frac * delta, v=delta / span[:, None], sample_steps=sample_steps)


def joints_of(traj: TrajectoryFile, joint_names: tuple[str, ...]) -> np.ndarray:
    """The file's joint angles (T, n) reordered to ``joint_names``.

    Raises:
        SimulationError: the file lacks one of the joints.
    """
    column = {name: k for k, name in enumerate(traj.joint_names)}
    missing = [name for name in joint_names if name not in column]
    if missing:
        raise SimulationError(f"the trajectory file has no joint {', '.join(missing)}")
    return np.asarray(traj.q, dtype=float)[:, [7 + column[name] for name in joint_names]]


@dataclass(frozen=True)
class FallCriterion:
    """The robot has fallen when its torso is too low or too tilted.

    Attributes:
        min_torso_height_m: lowest torso (root) height above the floor still standing, m.
        max_tilt_rad: largest angle between the torso's z axis and the vertical, rad.
    """

    min_torso_height_m: float
    max_tilt_rad: float = math.radians(45.0)

    @classmethod
    def for_robot(cls, robot: Robot, height_fraction: float = 0.5) -> FallCriterion:
        """Fallen below ``height_fraction`` of the robot's standing torso height, or tilted > 45°."""
        return cls(min_torso_height_m=height_fraction * robot.standing_torso_height)

    def fallen(
        self,
        q: Sequence[float] | np.ndarray,
        floor_height: float = 0.0,
        planned_quaternion: Sequence[float] | np.ndarray | None = None,
    ) -> bool:
        """Whether configuration ``q`` (7+n,; array or list) on a floor at ``floor_height`` (m) is a fall.

        The tilt is measured from the vertical, or from the torso's z axis in the plan when
        ``planned_quaternion`` (x, y, z, w) is given: a motion that pitches the torso on purpose
        (standing up from a seat) is not a fall.
        """
        low = float(q[2]) - floor_height < self.min_torso_height_m
        if planned_quaternion is None:
            tilt = torso_tilt(q[3:7])
        else:
            a, b = _z_axis(q[3:7]), _z_axis(planned_quaternion)
            cos = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
            tilt = math.acos(max(-1.0, min(1.0, cos)))
        return bool(low or tilt > self.max_tilt_rad)


def _z_axis(quaternion: Sequence[float] | np.ndarray) -> tuple[float, float, float]:
    """The z axis of the rotation of a quaternion (x, y, z, w) (normalised here)."""
    x, y, z, w = quaternion.tolist() if isinstance(quaternion, np.ndarray) else map(float, quaternion)
    s = 2.0 / (x * x + y * y + z * z + w * w)
    return (s * (x * z + w * y), s * (y * z - w * x), 1.0 - s * (x * x + y * y))


@dataclass(frozen=True)
class Measurement:
    """One logged sample of a simulated robot.

    Attributes:
        time_s: simulation time, s.
        q: configuration (7+n,), Pinocchio free-flyer convention.
        zmp: measured ZMP, world frame, m, (3,) (NaN when airborne).
        cog: centre of gravity, world frame, m, (3,).
        normal_force: normal force on each contact patch, N, (k,).
    """

    time_s: float
    q: np.ndarray
    zmp: np.ndarray
    cog: np.ndarray
    normal_force: np.ndarray


def measure(
    world: H5World, plane_point: np.ndarray | None = None, plane_normal: np.ndarray | None = None
) -> Measurement:
    """Sample ``world`` after its last physics step.

    The ZMP is taken on the plane through ``plane_point`` (world frame, m) with unit normal
    ``plane_normal``, by default the floor.
    """
    sensing = world.sensing()
    if plane_point is None or plane_normal is None:
        zmp = sensing.zmp
    else:
        zmp = sensing.zmp_on(plane_point, plane_normal)
    return Measurement(
        time_s=world.time_s,
        q=world.configuration(),
        zmp=zmp,
        cog=world.cog(),
        normal_force=sensing.normal_force,
    )


@dataclass(frozen=True)
class PlaybackLog:
    """What happened when a trajectory was played, one row per file sample (until a fall).

    Attributes:
        t: trajectory time of each row, s, (T,).
        q: measured configuration, (T, 7+n) (root pose: world frame, m and quaternion x, y, z, w).
        zmp: measured ZMP on the plane of the desired one (through ``zmp_ref`` with normal
            ``support_normal`` of the file), world frame, m, (T, 3) (NaN when airborne).
        zmp_ref: desired ZMP of the file, world frame, m, (T, 3).
        cog: measured centre of gravity, world frame, m, (T, 3).
        normal_force: normal force per contact patch, N, (T, k).
        contact_names: the contact patches of ``normal_force``, (k,).
        fell: whether the robot counted as fallen at each row, (T,) bool.
    """

    t: np.ndarray
    q: np.ndarray
    zmp: np.ndarray
    zmp_ref: np.ndarray
    cog: np.ndarray
    normal_force: np.ndarray
    contact_names: tuple[str, ...]
    fell: np.ndarray

    @property
    def torso_position(self) -> np.ndarray:
        """Torso (root) origin, world frame, m, (T, 3)."""
        return self.q[:, :3]

    @property
    def torso_quaternion(self) -> np.ndarray:
        """Torso orientation as quaternions (x, y, z, w), (T, 4)."""
        return self.q[:, 3:7]

    @property
    def fall_time_s(self) -> float | None:
        """Time of the first row counted as a fall, s, or None if the robot stayed up."""
        return float(self.t[np.argmax(self.fell)]) if self.fell.any() else None

    @property
    def zmp_error(self) -> np.ndarray:
        """Horizontal distance between measured and desired ZMP, m, (T,) (NaN when airborne)."""
        return np.asarray(np.linalg.norm(self.zmp[:, :2] - self.zmp_ref[:, :2], axis=1))


def play(
    world: H5World,
    traj: TrajectoryFile,
    *,
    settle_s: float = 0.5,
    fall: FallCriterion | None = None,
    stop_on_fall: bool = True,
) -> PlaybackLog:
    """Play ``traj`` open loop on ``world`` and log one row per file sample.

    The robot is reset to the first sample and held there by the servos for ``settle_s`` (s) so
    that the contacts load before the motion starts; then the interpolated joint targets are
    tracked at the physics rate. The world's clock is not the log's: rows carry ``traj.t``.

    Args:
        world: the simulated world (reset by this call).
        traj: the trajectory file; its joints are matched to the world's by name.
        settle_s: time to hold the first posture before the motion, s.
        fall: when the robot counts as fallen (default :meth:`FallCriterion.for_robot`).
        stop_on_fall: end the playback at the first fallen row (the log stops there).

    Raises:
        SimulationError: the file lacks joints of the world's robot or has fewer than two samples.
    """
    targets = JointTargets.from_trajectory(traj, world.joint_names, world.physics_hz)
    fall = fall if fall is not None else FallCriterion.for_robot(world.robot)
    q0 = np.concatenate([np.asarray(traj.q[0, :7], dtype=float), targets.q[0]])
    world.reset(q0)
    for _ in range(round(settle_s * world.physics_hz)):
        world.step(targets.q[0])
    rows: list[Measurement] = []
    fell: list[bool] = []
    step = 0
    for i, end in enumerate(targets.sample_steps):
        while step < end:
            world.step(targets.q[step], targets.v[step])
            step += 1
        rows.append(measure(world, traj.zmp_ref[i], traj.support_normal[i]))
        fell.append(fall.fallen(rows[-1].q, world.floor_height))
        if fell[-1] and stop_on_fall:
            break
    n = len(rows)
    return PlaybackLog(
        t=np.asarray(traj.t[:n], dtype=float),
        q=np.array([r.q for r in rows]),
        zmp=np.array([r.zmp for r in rows]),
        zmp_ref=np.asarray(traj.zmp_ref[:n], dtype=float),
        cog=np.array([r.cog for r in rows]),
        normal_force=np.array([r.normal_force for r in rows]),
        contact_names=world.contact_names,
        fell=np.array(fell, dtype=bool),
    )


def scene_of(traj: TrajectoryFile) -> list[Box]:
    """The static boxes a trajectory file was made with (``meta["scene"]``; empty if none)."""
    return [Box.model_validate(obj) for obj in traj.meta.get("scene", [])]
