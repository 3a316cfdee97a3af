"""The largest push a controller survives, by bisection over the impulse."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from h5gym.dynamics.scalar import convex_hull
from h5gym.dynamics.stabilizer import capture_point, push_limit_Ns
from h5gym.dynamics.zmp import GRAVITY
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


def capture_point_limit(make_env: Callable[[Mapping[str, Any]], Any], seed: int) -> dict[str, float]:
    """The no-step limit J_max (N·s) of the random push of ``seed``: a figure of the plan.

    The push's time and direction are those :func:`max_push` plays on that seed (drawn from the
    seed, whatever the impulse). At the sample nearest the push: the planned DCM
    ξ* = c* + ċ*/ω (ω = √(g / z_c), z_c the planned COG height over the desired ZMP) and the
    support polygon of the contacts the plan loads; J_max = m ω d, d the distance from ξ* to the
    polygon's edge along the push (:func:`~h5gym.dynamics.stabilizer.push_limit_Ns`).

    Returns:
        ``push_time_s`` (s), ``push_angle_rad`` (world, from x), ``capture_limit_Ns``.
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
    finally:
        env.close()
    return {
        "push_time_s": float(push.time_s),
        "push_angle_rad": float(math.atan2(direction[1], direction[0])),
        "capture_limit_Ns": limit,
    }
