"""The largest push a controller survives, by bisection over the impulse."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from h5gym.controllers.online import OnlineGains
from h5gym.dynamics.scalar import convex_hull
from h5gym.dynamics.stabilizer import capture_point, one_step_dcm_limit_m, push_limit_Ns, ray_distance
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.plan import MotionPlan
from h5gym.eval.rollout import Policy, rollout

#: Largest impulse the bisection tries, N·s, and its resolution.
MAX_PUSH_NS, MAX_PUSH_TOL_NS = 40.0, 1.0


def bisect_survival(
    survives: Callable[[float], bool], hi: float = MAX_PUSH_NS, tol: float = MAX_PUSH_TOL_NS
) -> float:
    """Largest impulse in [0, ``hi``] (N·s) for which ``survives`` holds, to within ``tol``.

    Assumes that survival is monotone in the impulse (survives up to a threshold, falls above).
    Returns 0 when it does not survive 0, ``hi`` when it survives ``hi``, else a survived impulse
    less than ``tol`` below the first fallen one found.
    """
    lo = 0.0
    if not survives(lo):
        return 0.0
    if survives(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if survives(mid) else (lo, mid)
    return lo


def max_push(
    make_env: Callable[[Mapping[str, Any]], Any],
    seed: int,
    policy: Policy | None = None,
    *,
    hi: float = MAX_PUSH_NS,
    tol: float = MAX_PUSH_TOL_NS,
) -> float:
    """Largest push (N·s, ``push_direction="any"``) survived on the episode of ``seed``.

    ``make_env(kwargs)`` builds the environment with the push's extra H5MotionEnv kwargs (none for
    the unpushed episode); each try is a :func:`rollout` with ``policy``. The push's time and
    direction come from the seed, so that survival is taken as monotone in the impulse alone
    (:func:`bisect_survival`).
    """

    def survives(impulse: float) -> bool:
        kwargs = {"push_impulse_Ns": impulse, "push_direction": "any"} if impulse > 0 else {}
        env = make_env(kwargs)
        try:
            record, _ = rollout(env, policy, seed=seed)
        finally:
            env.close()
        return not record.fell

    return bisect_survival(survives, hi, tol)


def step_capture_limits(
    plan: MotionPlan,
    time_s: float,
    direction: Sequence[float] | np.ndarray,
    *,
    max_shift_m: float,
    min_width_m: float,
) -> dict[str, float]:
    """LIPM one-step limits (N·s) of an impulse at ``time_s`` along ``direction``: figures of the plan.

    The next touchdown is the first sample after the push where a contact the plan did not load is
    loaded (the plan's end when there is none). Over the samples in between, the ZMP reserve is the
    distance from the plan's ZMP to its support polygon's edge along the push; at the touchdown,
    the reserve is the distance from the plan's DCM to the edge of the polygon with the landed
    sole(s) (:func:`~h5gym.dynamics.stabilizer.one_step_dcm_limit_m`). ω is taken at the push.

    Returns:
        ``one_step_limit_Ns``: the landed sole where the plan puts it;
        ``step_limit_Ns``: the landed sole moved along the push, at best, by as much as
        ``max_shift_m`` per horizontal axis allows (m; the best of 21 fractions of that move), its
        centre kept at least ``min_width_m`` (m) from the stance sole's along the stance sole's y
        axis, on the side the plan put it;
        ``touchdown_in_s``: the time from the push to that touchdown, s.
    """
    names = list(plan.robot.contacts)
    active = plan.contact_active
    n = len(active)
    i0 = min(max(round(time_s / plan.traj.dt), 0), n - 1)
    new = active[1:] & ~active[:-1]
    later = np.flatnonzero(new[i0:].any(axis=1))
    i_td = i0 + 1 + int(later[0]) if len(later) else n - 1

    def corners(i: int, k: int, offset: np.ndarray | None = None) -> np.ndarray:
        c = plan.robot.contacts[names[k]].corners(plan.contact_position[i, k], plan.contact_rotation[i, k])[
            :, :2
        ]
        return c if offset is None else c + offset

    def hull(i: int, moved: dict[int, np.ndarray] | None = None) -> list[tuple[float, float]]:
        pts = [corners(i, int(k), (moved or {}).get(int(k))) for k in np.flatnonzero(active[i])]
        return convex_hull(np.concatenate(pts).tolist()) if pts else []

    u = np.asarray(direction[:2], dtype=float)
    u = u / np.linalg.norm(u)
    omega = math.sqrt(GRAVITY / max(float(plan.cog_height[i0]), 1e-3))
    zmp = plan.traj.zmp[:, :2]
    reserve = [ray_distance(zmp[i], u, hull(i)) for i in range(i0, i_td)]
    dcm_td = capture_point(plan.cog[i_td, :2].tolist(), plan.cog_velocity[i_td, :2].tolist(), omega)
    landed = [int(k) for k in np.flatnonzero(active[i_td] & ~active[max(i_td - 1, 0)])] if len(later) else []
    stance = [int(k) for k in np.flatnonzero(active[i_td]) if k not in landed]
    shift = max_shift_m / max(abs(u[0]), abs(u[1]))
    moved: dict[int, np.ndarray] = {}
    for k in landed:
        offset = shift * u
        if stance:
            lateral = plan.contact_rotation[i_td, stance[0]][:2, 1]
            side = float(
                (plan.contact_position[i_td, k, :2] - plan.contact_position[i_td, stance[0], :2]) @ lateral
            )
            if side != 0.0 and np.sign(side) * (side + offset @ lateral) < min_width_m:
                along = offset @ lateral
                allowed = np.sign(side) * min_width_m - side
                offset = offset * (allowed / along if along != 0.0 and allowed / along > 0.0 else 0.0)
        moved[k] = offset
    dt, mass = plan.traj.dt, plan.robot.mass

    def limit(moves: dict[int, np.ndarray] | None) -> float:
        touchdown = ray_distance(dcm_td, u, hull(i_td, moves))
        return mass * omega * one_step_dcm_limit_m(reserve, dt, omega, touchdown)

    # The best move within the bound: a longer one can lose (the DCM left outside a crossed stance).
    best = max(limit({k: f * v for k, v in moved.items()}) for f in np.linspace(0.0, 1.0, 21))
    return {
        "one_step_limit_Ns": limit(None),
        "step_limit_Ns": best,
        "touchdown_in_s": (i_td - i0) * dt,
    }


def capture_point_limit(make_env: Callable[[Mapping[str, Any]], Any], seed: int) -> dict[str, float]:
    """The no-step limit J_max (N·s) of the random push of ``seed``: a figure of the plan.

    The push's time and direction are those :func:`max_push` plays on that seed (drawn from the
    seed, whatever the impulse). At the sample nearest the push: the planned DCM
    ξ* = c* + ċ*/ω (ω = √(g / z_c), z_c the planned COG height over the desired ZMP) and the
    support polygon of the contacts the plan loads; J_max = m ω d, d the distance from ξ* to the
    polygon's edge along the push (:func:`~h5gym.dynamics.stabilizer.push_limit_Ns`).

    Returns:
        ``push_time_s`` (s), ``push_angle_rad`` (world, from x), ``capture_limit_Ns``; and the
        one-step limits of :func:`step_capture_limits` with the online controller's default step
        bounds (:class:`~h5gym.controllers.OnlineGains`).
    """
    env = make_env({"push_impulse_Ns": 1.0, "push_direction": "any"})
    try:
        env.reset(seed=seed)
        base = env.unwrapped
        push = base.episode.pushes[-1]
        corners, i = base.planned_support(push.time_s)
        plan = base.plan
        omega = math.sqrt(GRAVITY / max(float(plan.cog_height[i]), 1e-3))
        dcm = capture_point(plan.cog[i, :2].tolist(), plan.cog_velocity[i, :2].tolist(), omega)
        direction = np.asarray(push.force_N[:2], dtype=float)
        limit = push_limit_Ns(dcm, direction, convex_hull(corners.tolist()), plan.robot.mass, omega)
        gains = OnlineGains()
        steps = step_capture_limits(
            plan,
            push.time_s,
            direction,
            max_shift_m=gains.max_step_shift_m,
            min_width_m=gains.min_step_width_m,
        )
    finally:
        env.close()
    return {
        "push_time_s": float(push.time_s),
        "push_angle_rad": float(math.atan2(direction[1], direction[0])),
        "capture_limit_Ns": limit,
        **steps,
    }
