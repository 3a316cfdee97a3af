"""The DCM stabilizer's pieces: the DCM feedback law on a linear inverted pendulum, the ZMP split
between the soles, and sole adjustments that really move the sole in PyBullet."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial import Delaunay
from scipy.spatial.transform import Rotation

from h5gym.controllers import Command
from h5gym.dynamics.kinematics import frame_poses
from h5gym.dynamics.scalar import convex_hull, floor_margin
from h5gym.dynamics.stabilizer import (
    capture_point,
    clamp_to_polygon,
    dcm_feedback_zmp,
    distribute_zmp,
    n_step_capture_margin_m,
    one_step_dcm_limit_m,
    push_limit_Ns,
    ray_distance,
    ray_extent,
)
from h5gym.envs.commands import FootAdjustment
from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.envs.plan import load_plan
from h5gym.eval.push import leg_reach, step_capture_limits, step_reach
from h5gym.wrappers import ControlledEnv


@pytest.mark.parametrize(("k_p", "k_i"), [(2.0, 0.0), (5.0, 0.0), (3.0, 2.0)])
def test_dcm_error_decays_at_the_designed_rate(k_p: float, k_i: float) -> None:
    """A LIPM c̈ = ω² (c − p) driven by the feedback ZMP, from a perturbed DCM: the DCM error obeys
    ė = −k_p e − k_i ∫e (exp(−k_p t) for k_i = 0). With the sign of the feedback flipped it grows."""
    omega, dt = math.sqrt(9.81 / 0.7), 1e-4

    def simulate(sign: float, t_end: float) -> list[float]:
        c, v, integral, out = 0.02, 0.0, 0.0, []
        for _ in range(round(t_end / dt)):
            xi = capture_point((c, 0.0), (v, 0.0), omega)[0]
            p = dcm_feedback_zmp((0.0, 0.0), (xi, 0.0), (0.0, 0.0), (integral, 0.0), omega, k_p, k_i)[0]
            p = sign * p
            v += dt * omega * omega * (c - p)
            c += dt * v
            integral += dt * xi
            out.append(xi)
        return out

    t_end = 1.0
    xi = simulate(1.0, t_end)
    # the error ODE ė = −k_p e − k_i ∫e from e(0) = ξ0, integrated exactly (2nd order linear)
    roots = np.roots([1.0, k_p, k_i]) if k_i > 0 else np.array([-k_p])
    ts = np.arange(1, len(xi) + 1) * dt
    if k_i == 0:
        expected = 0.02 * np.exp(-k_p * ts)
    else:
        r1, r2 = roots
        a = 0.02 * (-r2) / (r1 - r2)  # e(0) = ξ0, ė(0) = −k_p ξ0 ⇒ coefficients
        b = 0.02 - a
        a, b = (0.02 * (-k_p - r2)) / (r1 - r2), 0.02 * (r1 + k_p) / (r1 - r2)
        expected = np.real(a * np.exp(r1 * ts) + b * np.exp(r2 * ts))
    np.testing.assert_allclose(xi, expected, rtol=0, atol=2e-3 * 0.02)
    assert abs(simulate(-1.0, 0.5)[-1]) > 0.02  # the wrong sign diverges


def _sole(x: float, y: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([x, y, 0.0]), Rotation.from_euler("z", yaw).as_matrix()


def _local(point: np.ndarray, centre: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    return (rotation.T @ (np.append(point[:2], 0.0) - centre))[:2]


def test_distribution_reproduces_the_zmp_inside_the_soles() -> None:
    """For ZMPs anywhere in the hull of two (rotated) soles: shares ≥ 0 summing to 1, CoPs inside
    their soles, and Σ α_k p_k equal to the ZMP; one sole takes all of it, at the ZMP."""
    rng = np.random.default_rng(0)
    sizes = np.array([[0.22, 0.13], [0.22, 0.13]])
    lp_cases = 0
    for _ in range(300):
        (ca, ra), (cb, rb) = (
            _sole(0.0, 0.09, rng.uniform(-0.4, 0.4)),
            _sole(rng.uniform(-0.3, 0.3), rng.uniform(-0.2, -0.05), rng.uniform(-0.4, 0.4)),
        )
        corners = [
            c + r @ np.array([sx * 0.5 * u, sy * 0.5 * v, 0.0])
            for (c, r), (sx, sy) in zip(((ca, ra), (cb, rb)), sizes, strict=True)
            for u, v in ((1, 1), (-1, 1), (-1, -1), (1, -1))
        ]
        hull = convex_hull(corners)
        low, high = np.min(corners, axis=0)[:2], np.max(corners, axis=0)[:2]
        zmp = rng.uniform(low, high)
        if floor_margin(zmp, corners) < 1e-6:
            continue
        shares, cops = distribute_zmp(zmp, np.array([ca, cb]), np.array([ra, rb]), sizes)
        assert (shares >= -1e-12).all() and shares.sum() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(shares @ cops[:, :2], zmp, rtol=0, atol=1e-9)
        for cop, c, r, size in zip(cops, (ca, cb), (ra, rb), sizes, strict=True):
            assert (np.abs(_local(cop, c, r)) <= 0.5 * size + 1e-9).all()
        lp_cases += not np.allclose(cops[0, :2] - ca[:2], cops[1, :2] - cb[:2])
        assert floor_margin(clamp_to_polygon(zmp, hull, 0.0), corners) > 0
    assert lp_cases > 10  # the linear program, not only the closed form, was exercised
    shares, cops = distribute_zmp(np.array([0.05, 0.1]), np.array([ca]), np.array([ra]), sizes[:1])
    assert shares.tolist() == [1.0]
    if (np.abs(_local(np.array([0.05, 0.1]), ca, ra)) <= 0.5 * sizes[0]).all():
        np.testing.assert_allclose(cops[0, :2], [0.05, 0.1], atol=1e-12)


def test_clamp_keeps_the_zmp_inside_by_the_margin() -> None:
    square = convex_hull([(0.0, 0.0), (0.2, 0.0), (0.2, 0.1), (0.0, 0.1)])
    assert clamp_to_polygon((0.1, 0.05), square, 0.01) == (0.1, 0.05)
    x, y = clamp_to_polygon((0.5, 0.05), square, 0.01)
    assert floor_margin((x, y), square) == pytest.approx(0.01, abs=1e-12) and y == pytest.approx(0.05)


def test_push_limit_is_m_omega_times_the_distance_to_the_edge() -> None:
    """J_max = m ω d on a 0.2 m × 0.1 m support: d is the distance along the push from the DCM to
    the edge (half-widths along the axes, the corner's ray on the diagonal), 0 from outside."""
    rect = convex_hull([(-0.1, -0.05), (0.1, -0.05), (0.1, 0.05), (-0.1, 0.05)])
    m, omega = 33.0, 3.8
    assert push_limit_Ns((0.0, 0.0), (1.0, 0.0), rect, m, omega) == pytest.approx(m * omega * 0.1)
    assert push_limit_Ns((0.0, 0.0), (0.0, -3.0), rect, m, omega) == pytest.approx(m * omega * 0.05)
    assert push_limit_Ns((0.05, 0.0), (-1.0, 0.0), rect, m, omega) == pytest.approx(m * omega * 0.15)
    diagonal = push_limit_Ns((0.0, 0.0), (2.0, 1.0), rect, m, omega)
    assert diagonal == pytest.approx(m * omega * math.hypot(0.1, 0.05))
    assert push_limit_Ns((0.2, 0.0), (-1.0, 0.0), rect, m, omega) == 0.0


def test_one_step_limit_is_the_largest_deviation_an_integrated_lipm_captures() -> None:
    """The closed form against an independent integration: a LIPM DCM deviation ė = ω (e − d(t)),
    the ZMP held at a reserve d(t) that varies per sample, integrated with RK4 on 50 sub-steps per
    sample; bisection on e₀ for e(τ) = R gives the same limit to 1e-6 m. Fixed points: with d = R
    the limit is d at any τ; for a long τ it tends to the reserve."""
    omega, dt, touchdown = 3.9, 0.005, 0.06
    reserve = 0.03 + 0.02 * np.sin(np.linspace(0.0, 3.0, 80))

    def deviation_at_touchdown(e0: float) -> float:
        e, h = e0, dt / 50
        for d in reserve:
            for _ in range(50):
                k1 = omega * (e - d)
                k2 = omega * (e + 0.5 * h * k1 - d)
                k3 = omega * (e + 0.5 * h * k2 - d)
                k4 = omega * (e + h * k3 - d)
                e += h * (k1 + 2 * k2 + 2 * k3 + k4) / 6
        return e

    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if deviation_at_touchdown(mid) <= touchdown else (lo, mid)
    assert one_step_dcm_limit_m(reserve, dt, omega, touchdown) == pytest.approx(lo, abs=1e-6)
    assert one_step_dcm_limit_m(np.full(40, 0.05), dt, omega, 0.05) == pytest.approx(0.05, abs=1e-12)
    assert one_step_dcm_limit_m(np.full(2000, 0.05), dt, omega, 0.3) == pytest.approx(0.05, abs=1e-6)
    assert one_step_dcm_limit_m([], dt, omega, 0.07) == pytest.approx(0.07)


def test_one_step_limits_of_the_walk_grow_with_the_foothold_bound_and_respect_the_other_foot() -> None:
    """On the built-in walk: without a foothold move the two limits agree; a larger move bound
    never lowers the limit and raises it for a forward push in single support, by at most
    m ω × shift × e^{−ωτ} (the move enters only through the touchdown's reserve); a sideways push
    towards the stance sole cannot be helped by a landing foot that may not cross it."""
    plan = load_plan("walk")
    single = np.flatnonzero(plan.contact_active.sum(axis=1) == 1)
    t = float(plan.t[single[len(single) // 2]])
    limits = {
        shift: step_capture_limits(plan, t, (1.0, 0.0), max_shift_m=shift, min_width_m=0.12)
        for shift in (0.0, 0.1, 0.2)
    }
    assert limits[0.0]["step_limit_Ns"] == pytest.approx(limits[0.0]["one_step_limit_Ns"], abs=1e-12)
    assert limits[0.0]["walk_step_limit_Ns"] == pytest.approx(limits[0.0]["walk_limit_Ns"], abs=1e-12)
    assert (
        limits[0.2]["walk_step_limit_Ns"] > limits[0.1]["walk_step_limit_Ns"] > limits[0.0]["walk_limit_Ns"]
    )
    gains = [limits[s]["step_limit_Ns"] - limits[0.0]["one_step_limit_Ns"] for s in (0.1, 0.2)]
    omega = math.sqrt(9.81 / float(plan.cog_height[single[len(single) // 2]]))
    tau = limits[0.0]["touchdown_in_s"]
    assert 0.0 < gains[0] < gains[1] <= plan.robot.mass * omega * 0.2 * math.exp(-omega * tau) + 1e-9
    i = single[len(single) // 2]
    stance = int(np.flatnonzero(plan.contact_active[i])[0])
    landing = plan.contact_active[i + 1 :] & ~plan.contact_active[i:-1]
    swing = int(np.flatnonzero(landing[np.flatnonzero(landing.any(axis=1))[0]])[0])
    lateral = plan.contact_rotation[i, stance][:2, 1]
    swing_side = float(
        np.sign((plan.contact_position[i, swing, :2] - plan.contact_position[i, stance, :2]) @ lateral)
    )
    towards_stance = -swing_side * lateral
    crossing = step_capture_limits(plan, t, towards_stance, max_shift_m=0.2, min_width_m=0.12)
    assert crossing["step_limit_Ns"] == pytest.approx(crossing["one_step_limit_Ns"], abs=1e-9)


def test_walk_on_limit_of_a_standing_robot_is_the_no_step_limit() -> None:
    """Standing still (the squat's input in its last second: double support, the DCM on the ZMP, no
    step to come), absorbing the error with the ZMP at the polygon's edge to the end is keeping the
    DCM inside the polygon: the walk-on limit is J_max = m ω d, in every direction."""
    plan = load_plan("squat", equilibrate=False)
    i = len(plan.t) - 100
    omega = math.sqrt(9.81 / float(plan.cog_height[i]))
    assert np.abs(plan.cog_velocity[i:, :2]).max() < 1e-12
    hull = convex_hull(
        np.concatenate(
            [
                plan.robot.contacts[n].corners(plan.contact_position[i, k], plan.contact_rotation[i, k])[
                    :, :2
                ]
                for k, n in enumerate(plan.robot.contacts)
                if plan.contact_active[i, k]
            ]
        ).tolist()
    )
    for angle in np.linspace(0.0, 2 * np.pi, 7, endpoint=False):
        u = (math.cos(angle), math.sin(angle))
        limits = step_capture_limits(plan, float(plan.t[i]), u, max_shift_m=0.15, min_width_m=0.12)
        j_max = push_limit_Ns(plan.cog[i, :2], u, hull, plan.robot.mass, omega)
        assert j_max > 1.0
        assert limits["walk_limit_Ns"] == pytest.approx(j_max, rel=1e-9)
        assert limits["walk_step_limit_Ns"] == pytest.approx(limits["walk_limit_Ns"], abs=1e-9)


class _Fixed:
    """A controller commanding one fixed sole adjustment (and no torso offset)."""

    name = "fixed"

    def __init__(self, feet: dict[str, FootAdjustment]) -> None:
        self.feet = feet

    def reset(self, info: Any, control_dt_s: float) -> Command:
        return self.command(info)

    def command(self, info: Any) -> Command:
        return Command(np.zeros(2), {}, self.feet)

    def gains(self) -> dict[str, float]:
        return {}


def test_sole_adjustment_moves_the_swing_sole_in_physics(short_walk: Path) -> None:
    """A commanded height and pitch of the swinging sole show in PyBullet: mid-swing, in the torso
    frame, the sole is 2 cm higher than in bare playback and pitched 0.05 rad more (within the
    servo's error)."""
    bare = H5MotionEnv(short_walk)
    env = ControlledEnv(H5MotionEnv(short_walk), _Fixed({"r_sole": FootAdjustment(0.02, 0.05, 0.0)}))
    zero = np.zeros(2, dtype=np.float32)
    bare.reset(seed=0)
    env.reset(seed=0)
    plan = bare.plan
    column = list(plan.traj.contact_names).index("r_sole")
    swing = np.flatnonzero(~plan.traj.contacts[:, column])
    mid = float(plan.t[swing[len(swing) // 2]])
    while bare.step(zero)[4]["time_s"] < mid:
        env.step(zero)
    env.step(zero)
    relative = []
    for e in (bare, env.unwrapped):
        assert e.world is not None
        q = e.world.configuration()
        (foot,), (rot,) = (x[0] for x in frame_poses(e.plan.robot, q[None], ["r_sole"]))
        torso = Rotation.from_quat(q[3:7]).as_matrix()
        relative.append((torso.T @ (foot - q[:3]), torso.T @ rot))
    (pa, ra), (pb, rb) = relative
    assert pb[2] - pa[2] == pytest.approx(0.02, abs=3e-3)
    assert Rotation.from_matrix(ra.T @ rb).as_rotvec()[1] == pytest.approx(0.05, abs=5e-3)


@pytest.mark.slow
def test_dcm_controller_absorbs_an_early_touchdown() -> None:
    """controller="dcm" on the built-in walk with a 10 mm box under a landing: no fall, the planned
    distance, and a ZMP error at most 60 % of the paper's torso compliance on the same episode
    (force difference control raises the foot that lands early)."""
    from h5gym.eval import rollout

    def metrics(controller: str, **kwargs: Any) -> dict[str, Any]:
        env = gym.make("H5Walk-v0", controller=controller, **kwargs)
        try:
            return rollout(env, seed=0)[0].metrics()
        finally:
            env.close()

    early = {name: metrics(name, floor_height_error_m=0.01) for name in ("torso_compliance", "dcm")}
    assert not early["dcm"]["fell"] and early["dcm"]["distance_m"] > 0.85
    assert early["dcm"]["zmp_rms_mm"] <= 0.6 * early["torso_compliance"]["zmp_rms_mm"]


def test_ray_extent_is_the_chord_of_the_line_through_the_polygon() -> None:
    """The chord of a line through a rectangle, from inside and outside; a line that misses it is
    empty; the ray distance is the chord's far end from inside, 0 from outside."""
    rect = convex_hull([(-0.1, -0.05), (0.1, -0.05), (0.1, 0.05), (-0.1, 0.05)])
    assert ray_extent((0.0, 0.0), (1.0, 0.0), rect) == pytest.approx((-0.1, 0.1))
    assert ray_extent((-0.3, 0.02), (2.0, 0.0), rect) == pytest.approx((0.2, 0.4))
    assert ray_extent((0.3, 0.0), (1.0, 0.0), rect) == pytest.approx((-0.4, -0.2))
    assert ray_extent((0.0, 0.2), (1.0, 0.0), rect) == (math.inf, -math.inf)
    assert ray_extent((0.0, 0.2), (1.0, 1.0), rect) == (math.inf, -math.inf)
    assert ray_distance((0.3, 0.0), (-1.0, 0.0), rect) == 0.0
    assert ray_distance((0.05, 0.0), (-1.0, 0.0), rect) == pytest.approx(0.15)


@pytest.mark.parametrize("gains", [(0.3, -0.05), (-0.1, 0.5), (0.2,), (-0.1, -0.2)])
def test_n_step_margin_is_the_largest_excess_the_later_steps_capture(gains: tuple[float, ...]) -> None:
    """Against an independent simulation: the DCM's excess x over the support's edge integrated
    with RK4 (ẋ = ω x, the ZMP on the edge), each step T later moving the edge by the next gain;
    captured when x ≤ 0 at a touchdown. Bisection on x₀ over 40 steps gives the closed form's
    margin to 1e-6 m (0 when no step advances the edge)."""
    omega, step_time = 3.9, 0.3

    def captured(x0: float) -> bool:
        x, h = x0, step_time / 200
        for k in range(40):
            if x <= 0.0:
                return True
            for _ in range(200):
                k1 = omega * x
                k2 = omega * (x + 0.5 * h * k1)
                k3 = omega * (x + 0.5 * h * k2)
                k4 = omega * (x + h * k3)
                x += h * (k1 + 2 * k2 + 2 * k3 + k4) / 6
            x -= gains[k % len(gains)]
        return x <= 0.0

    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if captured(mid) else (lo, mid)
    margin = n_step_capture_margin_m(gains, step_time, omega)
    assert margin == pytest.approx(lo, abs=1e-6)
    assert (margin == 0.0) == (max(gains) < 0.0)


def test_leg_reach_is_the_straight_leg_circle_and_step_reach_its_difference() -> None:
    """H5's left leg, the torso at the walk's height: sideways, the sole reaches out to the hip's
    offset plus the straight leg's horizontal reach √((a + b)² − Δz²) (hip and ankle roll within
    their limits there), to within a grid cell and never beyond; the step reach is the set of
    differences of the two legs' reaches (a brute-force double loop on a coarse grid)."""
    plan = load_plan("walk")
    robot = plan.robot
    left, right = robot.limb_for("left_leg"), robot.limb_for("right_leg")
    height = float(plan.traj.q[0, 2])
    spacing = 0.01
    mask = leg_reach(left, height, np.eye(3), np.eye(3), spacing_m=spacing, extent_m=0.4)
    grid = np.arange(-40, 41) * spacing
    ankle_x = -left.end_position[0]  # the sole frame whose ankle lies under the hip
    column = mask[np.argmin(np.abs(grid - (left.root_offset[0] - ankle_x))), :]
    dz = height + left.root_offset[2] + left.end_position[2]
    outward = left.root_offset[1] + math.sqrt((left.upper_length + left.lower_length) ** 2 - dz**2)
    assert outward - spacing < grid[column].max() <= outward
    coarse = 0.05
    masks = [
        leg_reach(limb, height, np.eye(3), np.eye(3), spacing_m=coarse, extent_m=0.4)
        for limb in (left, right)
    ]
    cells = [np.argwhere(m) * coarse for m in masks]
    brute = {(round(x / coarse), round(y / coarse)) for x, y in (a - b for a in cells[0] for b in cells[1])}
    offsets = step_reach(left, right, height, np.eye(3), np.eye(3), spacing_m=coarse, extent_m=0.4)
    assert {(round(x / coarse), round(y / coarse)) for x, y in offsets} == brute


def test_retimed_step_limit_is_the_best_touchdown_and_reduces_to_the_plans_step() -> None:
    """A forward push early in a single support of the walk. With the planned foothold only and a
    minimum swing longer than the step, the re-timed limit is the plan's one-step limit. With
    re-timing, it is the best over the touchdowns from the minimum swing on of R e^{−ωτ} +
    Σ dᵢ (e^{−ωsᵢ} − e^{−ωsᵢ₊₁}), R recomputed here independently (the hull of the soles' corners
    and a marched ray); a longer minimum swing never raises it, nor does a smaller reach."""
    plan = load_plan("walk")
    single = np.flatnonzero(plan.contact_active.sum(axis=1) == 1)
    i0 = int(single[40])
    t, u = float(plan.t[i0]), np.array([1.0, 0.0])
    stance = int(np.flatnonzero(plan.contact_active[i0])[0])
    landing = plan.contact_active[i0 + 1 :] & ~plan.contact_active[i0:-1]
    i_td = i0 + 1 + int(np.flatnonzero(landing.any(axis=1))[0])
    swing = int(np.flatnonzero(landing[i_td - i0 - 1])[0])
    names = list(plan.robot.contacts)
    planned = plan.contact_position[i_td, swing, :2] - plan.contact_position[i_td, stance, :2]
    only_planned = {names[swing]: planned[None], names[stance]: -planned[None]}

    def limits(min_swing: float, reach: dict[str, np.ndarray] | None) -> dict[str, float]:
        return step_capture_limits(
            plan, t, u, max_shift_m=0.15, min_width_m=0.12, min_swing_s=min_swing, reach=reach
        )

    fixed = limits(10.0, only_planned)
    assert fixed["timed_step_limit_Ns"] == pytest.approx(fixed["one_step_limit_Ns"], abs=1e-9)
    retimed = limits(0.3, only_planned)["timed_step_limit_Ns"]

    omega = math.sqrt(9.81 / float(plan.cog_height[i0]))
    dt = plan.traj.dt
    corners = [
        plan.robot.contacts[names[k]].corners(plan.contact_position[i_td, k], plan.contact_rotation[i_td, k])[
            :, :2
        ]
        for k in (stance, swing)
    ]
    support = Delaunay(np.concatenate(corners))
    sole = Delaunay(corners[0])
    steps = np.arange(0.0, 0.5, 1e-5)

    def reach_along(point: np.ndarray, region: Delaunay) -> float:
        inside = region.find_simplex(point + steps[:, None] * u) >= 0
        return float(steps[np.argmin(inside)] if not inside.all() else steps[-1]) if inside[0] else 0.0

    reserve = [reach_along(plan.traj.zmp[i, :2], sole) for i in range(i0, i_td)]
    best = 0.0
    for j in range(i0 + round(0.3 / dt), i_td + 1, 4):
        dcm = plan.cog[j, :2] + plan.cog_velocity[j, :2] / omega
        decay = np.exp(-omega * np.arange(j - i0 + 1) * dt)
        best = max(
            best,
            reach_along(dcm, support) * decay[-1] + float(np.dot(reserve[: j - i0], decay[:-1] - decay[1:])),
        )
    assert retimed == pytest.approx(plan.robot.mass * omega * best, abs=plan.robot.mass * omega * 2e-5)
    assert retimed > fixed["one_step_limit_Ns"]
    free = {m: limits(m, None)["timed_step_limit_Ns"] for m in (0.2, 0.3, 0.4)}
    assert free[0.2] >= free[0.3] >= free[0.4] >= fixed["one_step_limit_Ns"] - 1e-9
    assert free[0.3] >= retimed - 1e-9


def test_force_difference_gain_per_phase_and_one_gain_for_both(
    walk_info: tuple[dict[str, Any], float],
) -> None:
    """The sole heights move apart at ``force_gain`` per N of force-difference error while the plan
    loads both soles, at ``swing_force_gain`` while it loads one (a swing sole loaded early: its
    commanded force is 0): ż = k (Δf* − Δf), the step's z to 1e-12 m. ``force_gain`` given
    alone sets both, as before the two were apart."""
    from h5gym.controllers import DcmGains, DcmStabilizer

    info, dt = walk_info
    soles = [i for i, limb in enumerate(info["contact_limbs"]) if limb in ("left_leg", "right_leg")]
    a, b = soles

    def step_height(active: list[int], force_a: float, force_b: float, **gains: float) -> float:
        controller = DcmStabilizer(height_leak_s=1e9, **gains)
        step = dict(info)
        step["contact_active_desired"] = np.isin(np.arange(len(info["contact_names"])), active)
        force = np.zeros(len(info["contact_names"]))
        step["normal_force"] = force
        controller.reset(step, dt)  # no force yet: the height stays 0
        assert controller._height == 0.0
        force[a], force[b] = force_a, force_b
        controller.command(step)
        return controller._height

    # Single support on sole b, sole a touching down early with 100 N of 400: Δf* = −400, Δf = −200.
    z = step_height([b], 100.0, 300.0, force_gain=1e-5, swing_force_gain=3e-4)
    assert z == pytest.approx(dt * 3e-4 * (-400.0 + 200.0), abs=1e-12)
    # Double support: the plan's split at the commanded ZMP against the measured one.
    z2 = step_height([a, b], 100.0, 300.0, force_gain=1e-5, swing_force_gain=3e-4)
    z3 = step_height([a, b], 100.0, 300.0, force_gain=2e-5, swing_force_gain=0.0)
    assert z2 != 0.0 and z3 == pytest.approx(2.0 * z2, rel=1e-9)
    assert DcmGains.from_mapping({"force_gain": 7e-5}).swing_force_gain == 7e-5
    assert DcmGains.from_mapping({"force_gain": 7e-5, "swing_force_gain": 0.0}).swing_force_gain == 0.0
    assert DcmGains().swing_force_gain == DcmGains.swing_force_gain
