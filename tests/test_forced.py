"""Falls no foothold-keeping controller can avoid (h5gym.eval.forced): the benchmark's pushes as the
environment draws them, their capture limits against a brute-force LIPM simulation of the pushed
plan, and the hip strategy's margin against an integration of the bang-bang upper body."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from h5gym.envs.plan import MotionPlan, load_plan
from h5gym.eval.forced import (
    PushLimit,
    benchmark_push,
    forced_falls,
    hip_strategy_margin_Ns,
    push_equivalence,
    push_limit,
    upper_body_inertia,
)

GRAVITY = 9.81


@pytest.mark.parametrize("direction", ["lateral", "sagittal", "any"])
def test_benchmark_push_is_the_one_the_environment_plays(direction: str) -> None:
    """The push drawn without an engine is the episode's: same time and force, for every seed; and
    its time and direction do not depend on the impulse."""
    env = gym.make("H5Walk-v0", controller=None, push_impulse_Ns=7.0, push_direction=direction)
    try:
        plan = env.unwrapped.plan
        for seed in range(3):
            env.reset(seed=seed)
            played = env.unwrapped.episode.pushes[-1]
            drawn = benchmark_push(plan, direction, seed, 7.0)
            assert drawn.time_s == played.time_s
            np.testing.assert_array_equal(drawn.force_N, played.force_N)
            assert drawn.duration_s == played.duration_s
            other = benchmark_push(plan, direction, seed, 20.0)
            assert other.time_s == played.time_s
            np.testing.assert_allclose(other.force_N, played.force_N * 20.0 / 7.0, rtol=1e-12)
    finally:
        env.close()


def _reserve(plan: MotionPlan, i: int, point: np.ndarray, u: np.ndarray) -> float:
    """Distance along u from ``point`` to the edge of sample i's support polygon (scipy's hull of
    the loaded soles' corners; negative from outside, as far as the line's exit)."""
    corners = np.concatenate(
        [
            c.corners(plan.contact_position[i, k], plan.contact_rotation[i, k])[:, :2]
            for k, c in enumerate(plan.robot.contacts.values())
            if plan.contact_active[i, k]
        ]
    )
    hull = ConvexHull(corners)
    normal, offset = hull.equations[:, :2], hull.equations[:, 2]  # n·x + b ≤ 0 inside
    speed = normal @ u
    exits = -(normal @ point + offset)[speed > 0] / speed[speed > 0]
    return float(exits.min())


def _largest_captured(plan: MotionPlan, limit: PushLimit, stop: bool) -> float:
    """Bisection on the impulse (N·s) of the LIPM ``δc̈ = ω² (δc − δp) + f / m`` (deviation from the
    plan along the push, RK4 on 10 sub-steps per sample), the push's force J / T acting over its
    0.1 s, the ZMP held at the support's edge along the push (δp = reserve of the plan's ZMP).
    Walking on (``stop`` False): the deviation of the DCM at the plan's end within the reserve of
    the plan's DCM there. Stopping at the next touchdown: the robot stays on that support (the
    reserve of the plan's DCM there, held for 4 s after it)."""
    dt, n, m, omega = plan.traj.dt, len(plan.t), plan.robot.mass, limit.omega
    u = np.array([math.cos(limit.angle_rad), math.sin(limit.angle_rad)])
    i0 = round(limit.time_s / dt)
    zmp = plan.traj.zmp[:, :2]
    dcm = plan.cog[:, :2] + plan.cog_velocity[:, :2] / omega
    if stop:
        landing = plan.contact_active[i0 + 1 :] & ~plan.contact_active[i0:-1]
        i_end = i0 + 1 + int(np.flatnonzero(landing.any(axis=1))[0])
        final = _reserve(plan, i_end, dcm[i_end], u)
        reserves = [_reserve(plan, i, zmp[i], u) for i in range(i0, i_end)] + [final] * round(4.0 / dt)
    else:
        i_end = n - 1
        final = _reserve(plan, i_end, dcm[i_end], u)
        reserves = [_reserve(plan, i, zmp[i], u) for i in range(i0, i_end)]
    duration = 0.1

    def final_deviation(impulse: float) -> float:
        x, v, t, h = 0.0, 0.0, 0.0, dt / 10
        force = impulse / duration / m

        def acc(x: float, t: float, d: float) -> float:
            return omega**2 * (x - d) + (force if t < duration - 1e-12 else 0.0)

        for d in reserves:
            for _ in range(10):
                k1x, k1v = v, acc(x, t, d)
                k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, t + 0.5 * h, d)
                k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, t + 0.5 * h, d)
                k4x, k4v = v + h * k3v, acc(x + h * k3x, t + h, d)
                x += h * (k1x + 2 * k2x + 2 * k3x + k4x) / 6
                v += h * (k1v + 2 * k2v + 2 * k3v + k4v) / 6
                t += h
        return x + v / omega

    lo, hi = 0.0, 200.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if final_deviation(mid) <= final else (lo, mid)
    return lo


@pytest.mark.parametrize(("direction", "seed"), [("lateral", 0), ("sagittal", 2), ("sagittal", 4)])
def test_limits_are_the_largest_push_a_simulated_lipm_captures(direction: str, seed: int) -> None:
    """The plan's limits of a benchmark push on the walk, in the push's own impulse (the 0.1 s force
    through κ), against a brute-force LIPM of the pushed plan: walking on with the plan's steps, and
    stopping at the next touchdown, each to 0.5 %. An impulsive limit (κ left out) is 17 % off."""
    plan = load_plan("walk")
    limit = push_limit(plan, direction, seed)
    walk_on = _largest_captured(plan, limit, stop=False)
    assert limit.planned_Ns == pytest.approx(walk_on, rel=5e-3)
    assert limit.walk_on_Ns == pytest.approx(walk_on * limit.kappa, rel=5e-3)
    assert abs(limit.walk_on_Ns - walk_on) > 0.1 * walk_on
    stop = _largest_captured(plan, limit, stop=True)
    assert limit.one_step_Ns / limit.kappa == pytest.approx(stop, rel=5e-3)


def test_push_equivalence_is_the_discounted_force() -> None:
    """κ = (1 − e^{−ωT}) / (ωT): the DCM error of a constant force over T, discounted to its start
    (ė = ω e + f / (m ω) integrated, times e^{−ωT}), is κ J / (m ω); κ → 1 for a short push."""
    omega, duration, m, impulse = 3.9, 0.1, 33.0, 10.0
    e, h = 0.0, duration / 10000
    for _ in range(10000):
        e += h * (
            omega * (e + 0.5 * h * omega * e) + impulse / duration / (m * omega) * (1 + 0.5 * h * omega)
        )
    discounted = e * math.exp(-omega * duration)
    assert discounted == pytest.approx(push_equivalence(omega, duration) * impulse / (m * omega), rel=1e-6)
    assert push_equivalence(omega, 1e-9) == pytest.approx(1.0, abs=1e-8)
    assert push_equivalence(omega, 0.1) == pytest.approx(0.8281, abs=1e-4)


def test_hip_margin_is_the_deviation_a_bang_bang_upper_body_captures() -> None:
    """An upper body of inertia I driven by ±τ for T each (T = √(θ I / τ)) swings θ and stops; the
    CMP moved by ±τ / (m g) meanwhile brings a DCM deviation of hip / (m ω) back to 0 exactly (ė =
    ω (e − δ) integrated); a larger deviation stays. Never above ω³ θ I / g."""
    m, omega, torque, inertia, swing = 33.0, 3.9, 120.0, 1.9, 0.5
    margin = hip_strategy_margin_Ns(m, omega, torque, inertia, swing)
    t_half = math.sqrt(swing * inertia / torque)
    steps = 20000
    h = 2 * t_half / steps

    def run(e: float) -> tuple[float, float, float]:
        theta = rate = 0.0
        for k in range(steps):
            sign = 1.0 if (k + 0.5) * h < t_half else -1.0
            delta = sign * torque / (m * GRAVITY)
            # exact over the sub-step for the linear ė = ω (e − δ)
            e = delta + (e - delta) * math.exp(omega * h)
            theta += rate * h + 0.5 * sign * torque / inertia * h * h
            rate += sign * torque / inertia * h
        return e, theta, rate

    e_end, theta, rate = run(margin / (m * omega))
    assert e_end == pytest.approx(0.0, abs=1e-9)
    assert theta == pytest.approx(swing, rel=1e-9) and rate == pytest.approx(0.0, abs=1e-9)
    assert run(1.01 * margin / (m * omega))[0] > 1e-4
    assert margin < omega**3 * swing * inertia / GRAVITY
    assert hip_strategy_margin_Ns(m, omega, 1e6, inertia, swing) == pytest.approx(
        omega**3 * swing * inertia / GRAVITY, rel=1e-2
    )


def test_upper_body_inertia_of_the_whole_body_is_pinocchios_centroidal_inertia() -> None:
    """Leaving out no limb, the moment of inertia about a line through the hips is Pinocchio's
    centroidal composite inertia (ccrba) moved there by the parallel-axis theorem; the legs' share
    is positive; the hip's torque limits are the URDF's pitch and roll efforts (120, 100 N·m)."""
    plan = load_plan("walk")
    robot = plan.robot
    q = np.concatenate([plan.traj.q[600, :7], plan.joints[600]])
    model, data = robot.model, robot.model.createData()
    pin.ccrba(model, data, q, np.zeros(model.nv))
    com = np.asarray(data.com[0])
    hips = np.mean(
        [
            data.oMi[model.getJointId(robot.limb_for(r).joints[0])].translation
            for r in ("left_leg", "right_leg")
        ],
        axis=0,
    )
    for axis, effort in (((0.0, 1.0, 0.0), 120.0), ((1.0, 0.0, 0.0), 100.0)):
        a = np.asarray(axis)
        whole, torque = upper_body_inertia(robot, q, axis, without=())
        lever = np.cross(com - hips, a)
        expected = float(a @ np.asarray(data.Ig.inertia) @ a) + data.Ig.mass * float(lever @ lever)
        assert whole == pytest.approx(expected, rel=1e-9)
        upper, _ = upper_body_inertia(robot, q, axis)
        assert 0.0 < upper < whole
        assert torque == effort


def test_forced_falls_count_the_episodes_above_the_limit() -> None:
    """Episodes above the limit are counted; the hip margin and free step times only lower it."""
    limit = PushLimit("lateral", 0, 1.0, 0.0, 3.9, 0.8, 8.0, 10.0, 12.0, 6.0)
    assert limit.planned_Ns == pytest.approx(15.0) and limit.held_Ns == pytest.approx(15.0)
    other = PushLimit("lateral", 1, 1.0, 0.0, 3.9, 0.8, 16.0, 10.0, 8.0, 6.0)
    assert other.planned_Ns == pytest.approx(10.0) and other.held_Ns == pytest.approx(20.0)
    levels = (5.0, 10.0, 15.0, 20.0, 30.0)
    assert forced_falls([limit, other], levels, timing=False, hip=False) == 2 + 3
    assert forced_falls([limit, other], levels, timing=False, hip=True) == 1 + 2
    assert forced_falls([limit, other], levels, timing=True, hip=False) == 2 + 1
    assert forced_falls([limit, other], levels, timing=True, hip=True) == 1 + 1
