"""The largest push a controller survives, by bisection over the impulse."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from h5gym.controllers.online import OnlineGains
from h5gym.dynamics.scalar import convex_hull
from h5gym.dynamics.stabilizer import (
    capture_point,
    one_step_dcm_limit_m,
    patch_hull,
    push_limit_Ns,
    ray_distance,
)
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


#: The walk-on limits stop summing the ZMP reserve where its weight e^{−ωs} falls under e^{−14}.
_WEIGHT_HORIZON = 14.0


def step_capture_limits(
    plan: MotionPlan,
    time_s: float,
    direction: Sequence[float] | np.ndarray,
    *,
    max_shift_m: float,
    min_width_m: float,
) -> dict[str, float]:
    """LIPM capture limits (N·s) of an impulse at ``time_s`` along ``direction``: figures of the plan.

    :func:`~h5gym.dynamics.stabilizer.one_step_dcm_limit_m` with two ends. *Stop*: the next
    touchdown (the first sample after the push where a contact the plan did not load is loaded; the
    plan's end when there is none) must hold the DCM error in its support polygon, the robot
    stopping there. *Walk on*: the plan goes on; the ZMP reserve of every later support (its
    polygon's edge along the push, from the plan's ZMP) absorbs the error, to where its weight
    e^{−ωs} is negligible. ω is taken at the push.

    A foothold move m: the landed sole moved along the push by as much as ``max_shift_m`` per
    horizontal axis allows (m), its centre kept at least ``min_width_m`` (m) from the stance
    sole's along the stance sole's y axis, on the side the plan put it; the best of 11 fractions of
    that move. Walking on, every placement loaded from that touchdown on moves by m, and the plan's
    ZMP with it where every loaded contact has moved (the online controller's ``shift_later``).

    Returns:
        ``one_step_limit_Ns`` and ``step_limit_Ns``: stop, without and with the move;
        ``walk_limit_Ns`` and ``walk_step_limit_Ns``: walk on, without and with the move;
        ``touchdown_in_s``: the time from the push to that touchdown, s.
    """
    sizes = np.array([c.size for c in plan.robot.contacts.values()], dtype=float)
    active = plan.contact_active
    n, dt, mass = len(active), plan.traj.dt, plan.robot.mass
    i0 = min(max(round(time_s / dt), 0), n - 1)
    starts = np.vstack([active[:1], active[1:] & ~active[:-1]])
    landed_at = np.maximum.accumulate(np.where(starts, np.arange(n)[:, None], -1), axis=0)
    later = np.flatnonzero(starts[i0 + 1 :].any(axis=1))
    i_td = i0 + 1 + int(later[0]) if len(later) else n - 1
    u = np.asarray(direction[:2], dtype=float)
    u = u / np.linalg.norm(u)
    omega = math.sqrt(GRAVITY / max(float(plan.cog_height[i0]), 1e-3))
    i_end = min(n - 1, i0 + math.ceil(_WEIGHT_HORIZON / (omega * dt)))
    zmp = plan.traj.zmp[:, :2]

    def dcm(i: int) -> np.ndarray:
        return np.array(capture_point(plan.cog[i, :2].tolist(), plan.cog_velocity[i, :2].tolist(), omega))

    def reserve(point: np.ndarray, i: int, move: np.ndarray, moved_from: int) -> float:
        """Distance along u from ``point`` to the edge of sample i's support, the placements
        loaded from ``moved_from`` on moved by ``move`` (and ``point`` with them if all are)."""
        loaded = np.flatnonzero(active[i])
        if not len(loaded):
            return 0.0
        moved = landed_at[i, loaded] >= moved_from
        centres = plan.contact_position[i, loaded].copy()
        centres[moved, :2] += move
        hull = patch_hull(centres, plan.contact_rotation[i, loaded], sizes[loaded])
        along = move if moved.all() else np.zeros(2)
        return ray_distance(point + along, u, hull) + float(along @ u)

    # The landed sole's move, kept clear of the stance sole sideways.
    landed = [int(k) for k in np.flatnonzero(starts[i_td])] if len(later) else []
    stance = [int(k) for k in np.flatnonzero(active[i_td]) if k not in landed]
    move = max_shift_m / max(abs(u[0]), abs(u[1])) * u if landed else np.zeros(2)
    if landed and stance:
        lateral = plan.contact_rotation[i_td, stance[0]][:2, 1]
        side = float(
            (plan.contact_position[i_td, landed[0], :2] - plan.contact_position[i_td, stance[0], :2])
            @ lateral
        )
        along = float(move @ lateral)
        if side != 0.0 and np.sign(side) * (side + along) < min_width_m:
            allowed = np.sign(side) * min_width_m - side
            move = move * (allowed / along if along != 0.0 and allowed / along > 0.0 else 0.0)

    before = [reserve(zmp[i], i, np.zeros(2), n) for i in range(i0, i_td)]

    def stop(m: np.ndarray) -> float:
        return one_step_dcm_limit_m(before, dt, omega, reserve(dcm(i_td), i_td, m, i_td))

    def walk_on(m: np.ndarray) -> float:
        after = [reserve(zmp[i], i, m, i_td) for i in range(i_td, i_end)]
        return one_step_dcm_limit_m(before + after, dt, omega, reserve(dcm(i_end), i_end, m, i_td))

    fractions = np.linspace(0.0, 1.0, 11)
    return {
        "one_step_limit_Ns": mass * omega * stop(np.zeros(2)),
        "step_limit_Ns": mass * omega * max(stop(f * move) for f in fractions),
        "walk_limit_Ns": mass * omega * walk_on(np.zeros(2)),
        "walk_step_limit_Ns": mass * omega * max(walk_on(f * move) for f in fractions),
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
