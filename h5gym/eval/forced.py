"""Falls no foothold-keeping controller can avoid: the benchmark's pushes against the plan's capture limits.

A controller that keeps the plan's footholds and step times (the torso compliance, the DCM
stabilizer) can move the ZMP inside the plan's supports and swing its upper body, nothing more.
In the LIPM (:mod:`h5gym.dynamics.stabilizer`) a push along u is then survivable only while the
DCM deviation it causes stays within what the supports to come can absorb: the best of

- the *no-step* limit J_max = m ω d (the support polygon of the push's instant holds the DCM);
- the *one-step* limit (the ZMP at the support's edge along u until the next touchdown, whose
  support polygon must hold the DCM error: the robot stops there);
- the *walk-on* limit (the plan goes on; every later support's ZMP reserve absorbs the error),

the last two with the plan's own footholds (:func:`~h5gym.eval.push.step_capture_limits` without
a move). These treat the push as an impulse. The benchmark's push is a constant force over
``push_duration_s`` (0.1 s): in the LIPM its effect on every one of these limits is that of an
impulse ``κ J`` at its start, ``κ = (1 − e^{−ωT}) / (ωT)`` (the DCM error's discounted
integral, :func:`push_equivalence`), so the limit in the push's own impulse is the impulsive one
divided by κ (≈ 0.83 at ω = 3.9 rad/s, T = 0.1 s: the limit is 20 % higher).

On top of the point mass, a hip strategy (the upper body pitched or rolled bang-bang by the hip's
torque) moves the CMP out of the support for a moment: :func:`hip_strategy_margin_Ns`. An episode
whose impulse exceeds the limit plus that margin falls with any foothold-keeping controller: the
count per motion is a lower bound on its falls.

The pushes are those the environment draws from the episode's seed (:func:`benchmark_push`:
:func:`~h5gym.envs.perturbations.draw_episode` itself, no engine). World frame; m, s, N, N·s.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from gymnasium.utils import seeding

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.actuation import LEG_ROLES
from h5gym.envs.config import EnvConfig
from h5gym.envs.perturbations import Push, draw_episode
from h5gym.envs.plan import MotionPlan
from h5gym.eval.push import no_step_limit_Ns, step_capture_limits

#: The push directions of the benchmark's scenarios (:func:`~h5gym.eval.scenarios.push_scenario`).
PUSH_DIRECTIONS = ("lateral", "sagittal")
#: The hip strategy's default swing of the upper body, rad (out and stopped; it then comes back).
HIP_SWING_RAD = 0.5
#: The points the upper body may turn about (:func:`upper_body_inertia`); ``"com"`` is no point but
#: the tilt the DCM stabilizer applies with the COM held (:func:`com_held_tilt_inertia`).
PIVOTS = ("hips", "torso", "com")


def benchmark_push(plan: MotionPlan, direction: str, seed: int, impulse_Ns: float = 1.0) -> Push:
    """The random push an episode of ``seed`` plays on ``plan`` with ``push_direction=direction``
    (``"lateral"``, ``"sagittal"`` or ``"any"``) and ``impulse_Ns``: drawn as
    :meth:`H5MotionEnv.reset <h5gym.envs.h5_motion.H5MotionEnv.reset>` draws it (the same generator,
    seeded by Gymnasium; time and direction do not depend on the impulse)."""
    config = EnvConfig.model_validate({"push_impulse_Ns": impulse_Ns, "push_direction": direction})
    rng, _ = seeding.np_random(seed)
    episode = draw_episode(config, {}, rng, duration_s=plan.duration_s, link_names=(), spots=tuple)
    return episode.pushes[-1]


def push_equivalence(omega: float, duration_s: float) -> float:
    """κ = (1 − e^{−ωT}) / (ωT): a constant force over T (s) acts on the LIPM's DCM error as an
    impulse κ J at its start (1 for T → 0). ω in rad/s."""
    x = omega * duration_s
    return 1.0 if x < 1e-12 else -math.expm1(-x) / x


def hip_strategy_margin_Ns(
    mass_kg: float, omega: float, torque_Nm: float, inertia_kgm2: float, swing_rad: float
) -> float:
    """What a hip strategy adds to a LIPM capture limit, N·s: the upper body (``inertia_kgm2``
    about the hip axis) driven bang-bang by ``torque_Nm`` through ``swing_rad`` and stopped, right
    after the push.

    The torque moves the CMP by δ = τ / (m g) for T = √(θ I / τ) (accelerating), then by −δ for T
    (braking). Its discounted effect on the DCM error, ∫ ω e^{−ωs} δ(s) ds, is δ (1 − e^{−ωT})²,
    worth m ω δ (1 − e^{−ωT})² of impulse. It never exceeds ω³ θ I / g, whatever the torque.
    """
    if torque_Nm <= 0 or inertia_kgm2 <= 0 or swing_rad <= 0:
        return 0.0
    delta = torque_Nm / (mass_kg * GRAVITY)
    t = math.sqrt(swing_rad * inertia_kgm2 / torque_Nm)
    return mass_kg * omega * delta * math.expm1(-omega * t) ** 2


def upper_body_inertia(
    robot: Robot,
    q: np.ndarray,
    axis: Sequence[float],
    *,
    without: Sequence[str] = LEG_ROLES,
    pivot: str = "hips",
) -> tuple[float, float]:
    """Moment of inertia (kg·m²) of every body but those of the limbs of the roles ``without``
    (default the legs, :data:`LEG_ROLES`) about the line along ``axis`` (world, normalised here)
    through the hip joints' midpoint (``pivot="hips"``) or the torso origin (``"torso"``: the
    point the DCM stabilizer's tilt turns about, :class:`~h5gym.envs.actuation.UpperBody`), at
    configuration ``q`` (Pinocchio's, (nq,)); and the hip torque limit about that axis, N·m: the
    effort limit of the legs' joint nearest the torso whose axis is within 30° of ``axis`` (the
    larger of the two legs')."""
    if pivot not in PIVOTS[:2]:
        raise ValueError(f"pivot must be one of {', '.join(PIVOTS[:2])}, got {pivot!r}")
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    legs = [robot.limb_for(role) for role in LEG_ROLES]
    left_out = {model.getJointId(name) for role in without for name in robot.limb_for(role).joints}
    below = {j for j in range(1, model.njoints) if any(s in left_out for s in model.supports[j])}
    hips = [model.getJointId(limb.joints[0]) for limb in legs]
    point = np.mean([data.oMi[j].translation for j in hips], axis=0) if pivot == "hips" else q[:3]
    inertia = 0.0
    for j in range(1, model.njoints):
        if j in below:
            continue
        body = data.oMi[j].act(model.inertias[j])  # world orientation, about the world origin's frame
        lever = np.cross(np.asarray(body.lever) - point, a)
        inertia += float(a @ np.asarray(body.inertia) @ a) + body.mass * float(lever @ lever)
    torque = 0.0
    for limb in legs:
        for name in limb.joints:
            j = model.getJointId(name)
            joint = model.joints[j]
            local = np.zeros(3)
            if joint.shortname().startswith("JointModelR") and joint.shortname()[-1] in "XYZ":
                local["XYZ".index(joint.shortname()[-1])] = 1.0
            if abs(float((data.oMi[j].rotation @ local) @ a)) > math.cos(math.radians(30.0)):
                torque = max(torque, float(model.effortLimit[joint.idx_v]))
                break
    return inertia, torque


def com_held_tilt_inertia(
    plan: MotionPlan, sample: int, *, pivot: str = "hips", cog_gain: float = 1.0, step_rad: float = 1e-5
) -> tuple[np.ndarray, np.ndarray]:
    """The torso tilt as the environment applies it (:class:`~h5gym.envs.actuation.TorsoOffsetIK`
    about ``pivot``, ``"hips"`` or ``"torso"``, with the torso offset −k_cog ℓ sin θ by which the
    DCM stabilizer cancels the tilt's COG shift, ``cog_gain`` its share, ℓ
    :class:`~h5gym.envs.actuation.UpperBody`'s lever about that pivot) at ``sample`` of ``plan``:
    the whole body's centroidal angular momentum per tilt rate, (3, 2), kg·m² (columns: pitch
    about world y, roll about world x), and its COM velocity per tilt rate, (3, 2), m/rad.

    Pinocchio's ``ccrba`` at the generalized velocity of the tilt's central difference (±
    ``step_rad``): the torso's pose, the IK's joint changes, the feet fixed. With the COM held
    (velocity ≈ 0), the flywheel's inertia about an axis a is a · L(a): the momentum the hip
    strategy really moves, which is neither the upper body's inertia about the hips' line nor
    about the torso origin (the legs turn too, the hips move back).
    """
    from h5gym.envs.actuation import TorsoOffsetIK, UpperBody, tilt_rotation

    model = plan.robot.model
    data = model.createData()
    ik = TorsoOffsetIK(plan)
    lever = cog_gain * UpperBody.of_plan(plan, sample, pivot=pivot).cog_lever_m
    k_cog = np.asarray(plan.k_cog[sample], dtype=float)
    rotation = pin.Quaternion(*np.roll(plan.traj.q[sample, 3:7], 1)).toRotationMatrix()
    hips = np.array(ik.hips_m[sample])  # the hips' midpoint from the torso origin, world, m

    def config(tilt: tuple[float, float]) -> np.ndarray:
        offset = np.array([-k_cog[0] * lever * math.sin(tilt[0]), k_cog[1] * lever * math.sin(tilt[1])])
        change = ik.correction(float(plan.t[sample]), offset, torso_tilt_rad=tilt, tilt_pivot=pivot)
        turn = tilt_rotation(*tilt)
        move = hips - turn @ hips if pivot == "hips" else np.zeros(3)
        origin = plan.traj.q[sample, :3] + np.r_[offset, 0.0] + move
        quaternion = pin.Quaternion(turn @ rotation).coeffs()  # x, y, z, w as the free flyer's
        return np.concatenate([origin, quaternion, plan.joints[sample] + change])

    momentum, com_velocity = np.zeros((3, 2)), np.zeros((3, 2))
    for axis in range(2):
        unit = np.eye(2)[axis] * step_rad
        q_minus, q_plus = config((-unit[0], -unit[1])), config((unit[0], unit[1]))
        v = pin.difference(model, q_minus, q_plus) / (2.0 * step_rad)
        pin.ccrba(model, data, config((0.0, 0.0)), v)
        momentum[:, axis] = data.hg.angular
        com_velocity[:, axis] = data.hg.linear / plan.robot.mass
    return momentum, com_velocity


@dataclass(frozen=True)
class PushLimit:
    """The capture limits of one benchmark push on a plan (figures of the plan, no controller).

    Attributes:
        direction: the scenario's direction (``"lateral"``, ``"sagittal"``, ``"any"``).
        seed: the episode's seed.
        time_s: the push's start, motion time, s.
        angle_rad: its horizontal direction, world, from x.
        omega: ω = √(g / z_c) at the push, rad/s.
        kappa: :func:`push_equivalence` of the push's duration.
        no_step_Ns, one_step_Ns, walk_on_Ns: the impulsive LIPM limits (module docstring), N·s.
        hip_Ns: :func:`hip_strategy_margin_Ns` of the upper body about the axis across the push.
    """

    direction: str
    seed: int
    time_s: float
    angle_rad: float
    omega: float
    kappa: float
    no_step_Ns: float
    one_step_Ns: float
    walk_on_Ns: float
    hip_Ns: float

    @property
    def planned_Ns(self) -> float:
        """The largest impulse of this push (N·s) survivable in the LIPM with the plan's footholds
        and step times: the walk-on limit over κ."""
        return self.walk_on_Ns / self.kappa

    @property
    def held_Ns(self) -> float:
        """The same with the plan's footholds but the steps' times free (the robot may stay on any
        support the plan gives it: no step, or stop at the next touchdown): the best of the three
        limits over κ."""
        return max(self.no_step_Ns, self.one_step_Ns, self.walk_on_Ns) / self.kappa

    def limit_Ns(self, *, timing: bool, hip: bool) -> float:
        """:attr:`held_Ns` (``timing``: the steps' times free) or :attr:`planned_Ns`, plus
        :attr:`hip_Ns` with ``hip``, N·s."""
        return (self.held_Ns if timing else self.planned_Ns) + (self.hip_Ns if hip else 0.0)

    def as_dict(self) -> dict[str, Any]:
        """The fields and the two limits by name."""
        return asdict(self) | {"planned_Ns": self.planned_Ns, "held_Ns": self.held_Ns}


def push_limit(
    plan: MotionPlan,
    direction: str,
    seed: int,
    *,
    duration_s: float | None = None,
    swing_rad: float = HIP_SWING_RAD,
    pivot: str = "hips",
) -> PushLimit:
    """The :class:`PushLimit` of the push of ``seed`` along ``direction`` on ``plan``.

    ``duration_s``: the push's duration (default: the environment's, ``push_duration_s``);
    ``swing_rad``: the hip strategy's swing (:func:`hip_strategy_margin_Ns`, the upper body's
    inertia and the hip's torque at the plan's posture of the push, :func:`upper_body_inertia`);
    ``pivot``: the point it turns about, ``"hips"`` (the hip joints' line: the most inertia, so
    the largest margin) or ``"torso"`` (the torso origin: on H5 about 0.6 of the margin), or
    ``"com"``: the tilt about the hips with the COM held, as the DCM stabilizer applies it, whose
    inertia is the centroidal momentum it moves (:func:`com_held_tilt_inertia`; the two others
    leave out that the hips or the COM move, a rigid body turning about a fixed line).
    """
    push = benchmark_push(plan, direction, seed)
    duration = push.duration_s if duration_s is None else duration_s
    u = np.asarray(push.force_N[:2], dtype=float)
    u = u / np.linalg.norm(u)
    i = min(max(round(push.time_s / plan.traj.dt), 0), len(plan.t) - 1)
    omega = math.sqrt(GRAVITY / max(float(plan.cog_height[i]), 1e-3))
    steps = step_capture_limits(plan, push.time_s, u, max_shift_m=0.0, min_width_m=0.0)
    q = np.concatenate([plan.traj.q[i, :7], plan.joints[i]])
    axis = (-float(u[1]), float(u[0]), 0.0)
    inertia, torque = upper_body_inertia(plan.robot, q, axis, pivot="hips" if pivot == "com" else pivot)
    if pivot == "com":  # a turn about the axis is a pitch of a_y and a roll of a_x
        momentum, _ = com_held_tilt_inertia(plan, i)
        inertia = float(np.array(axis) @ momentum @ np.array(axis[1::-1]))
    return PushLimit(
        direction=direction,
        seed=seed,
        time_s=float(push.time_s),
        angle_rad=float(math.atan2(u[1], u[0])),
        omega=omega,
        kappa=push_equivalence(omega, duration),
        no_step_Ns=no_step_limit_Ns(plan, push.time_s, u),
        one_step_Ns=steps["one_step_limit_Ns"],
        walk_on_Ns=steps["walk_limit_Ns"],
        hip_Ns=hip_strategy_margin_Ns(plan.robot.mass, omega, torque, inertia, swing_rad),
    )


def forced_falls(
    limits: Iterable[PushLimit], impulses_Ns: Iterable[float], *, timing: bool, hip: bool
) -> int:
    """How many of the episodes (every push of ``limits`` at every impulse of ``impulses_Ns``,
    N·s) exceed their :meth:`PushLimit.limit_Ns`: falls no controller keeping the plan's
    footholds (and, without ``timing``, its step times) avoids, within the LIPM (and, with
    ``hip``, the hip strategy's margin)."""
    levels = list(impulses_Ns)
    return sum(1 for limit in limits for j in levels if j > limit.limit_Ns(timing=timing, hip=hip))
