"""The largest push a controller survives, by bisection over the impulse."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy.signal import correlate2d

from h5gym.controllers.online import OnlineGains
from h5gym.dynamics.kinematics import limb_ik, quaternion_to_rotation
from h5gym.dynamics.robot import Limb
from h5gym.dynamics.scalar import convex_hull
from h5gym.dynamics.stabilizer import (
    capture_point,
    n_step_capture_margin_m,
    one_step_dcm_limit_m,
    patch_hull,
    push_limit_Ns,
    ray_distance,
    ray_extent,
)
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.plan import MotionPlan
from h5gym.errors import InfeasibleMotionError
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


#: Earliest touchdown of a re-timed step, s after its lift-off or after the push if that comes later:
#: the online controller's step-timing bound (see :func:`step_capture_limits`).
MIN_SWING_S = 0.3
#: Spacing of the grid of foothold offsets the reach is sampled on, m, and its half extent.
REACH_SPACING_M, REACH_EXTENT_M = 0.02, 0.4


def leg_reach(
    limb: Limb,
    height_m: float,
    torso_rotation: np.ndarray,
    sole_rotation: np.ndarray,
    *,
    spacing_m: float = REACH_SPACING_M,
    extent_m: float = REACH_EXTENT_M,
) -> np.ndarray:
    """Where a leg can put its sole: a boolean grid (n, n) over horizontal offsets (world x, y, m)
    of the sole frame from the torso origin, ``height_m`` (m) below it, at ``spacing_m`` on
    [−``extent_m``, ``extent_m``] per axis; True where :func:`~h5gym.dynamics.kinematics.limb_ik`
    solves it within the joint limits (torso and sole orientations (3, 3) given, world)."""
    grid = _grid(spacing_m, extent_m)
    mask = np.zeros((len(grid), len(grid)), dtype=bool)
    torso = np.array([[0.0, 0.0, height_m]])
    for i, x in enumerate(grid):
        for j, y in enumerate(grid):
            try:
                limb_ik(limb, torso, torso_rotation[None], np.array([[x, y, 0.0]]), sole_rotation[None])
            except InfeasibleMotionError:
                continue
            mask[i, j] = True
    return mask


def step_reach(
    swing: Limb,
    stance: Limb,
    height_m: float,
    torso_rotation: np.ndarray,
    sole_rotation: np.ndarray,
    *,
    spacing_m: float = REACH_SPACING_M,
    extent_m: float = REACH_EXTENT_M,
) -> np.ndarray:
    """The offsets (k, 2; world x, y, m) of the swing sole from the stance sole, both flat on the
    floor ``height_m`` (m) below the torso, at which both legs' IK has a solution for some
    horizontal torso position: {a − b}, a and b the two legs' :func:`leg_reach` offsets from the
    torso. On the grid of ``spacing_m`` (m)."""
    masks = [
        leg_reach(limb, height_m, torso_rotation, sole_rotation, spacing_m=spacing_m, extent_m=extent_m)
        for limb in (swing, stance)
    ]
    return _offsets(masks[0], masks[1], spacing_m)


def _offsets(swing: np.ndarray, stance: np.ndarray, spacing_m: float) -> np.ndarray:
    """{a − b} (k, 2; m) for a, b the True cells of two :func:`leg_reach` grids of ``spacing_m``."""
    both = correlate2d(swing.astype(float), stance.astype(float), mode="full") > 0.5
    return (np.argwhere(both) - (len(swing) - 1)) * spacing_m


def _grid(spacing_m: float, extent_m: float) -> np.ndarray:
    """Offsets −extent … extent (m) at ``spacing_m``, symmetric about 0."""
    half = round(extent_m / spacing_m)
    return np.arange(-half, half + 1) * spacing_m


#: Spacing of the re-timed touchdowns and lift-offs :func:`step_capture_limits` tries, s.
_TIMING_GRID_S = 0.02
#: The walk-on limits stop summing the ZMP reserve where its weight e^{−ωs} falls under e^{−14}.
_WEIGHT_HORIZON = 14.0


def step_capture_limits(
    plan: MotionPlan,
    time_s: float,
    direction: Sequence[float] | np.ndarray,
    *,
    max_shift_m: float,
    min_width_m: float,
    min_swing_s: float | None = None,
    reach: Mapping[str, np.ndarray] | None = None,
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

    *Step timing* (with ``min_swing_s``): the next step re-timed and re-placed, the best over
    both. Its lift-off ℓ comes at the plan's or, when the push comes before it, at any sample from
    the push on (the ZMP then held on the stance sole: its reserve is the far end, along the push,
    of the stance sole's chord through the plan's ZMP; a lift-off whose line misses the sole is
    not taken); its touchdown at any sample from ``min_swing_s`` after the later of ℓ and the push
    up to the plan's (the plan's touchdown alone when that is sooner), on a 0.02 s grid. The
    landed sole's centre goes anywhere in ``reach`` (offsets from the stance sole's centre, m;
    default :func:`step_reach` at the plan's torso height over the stance sole at the planned
    touchdown), at least ``min_width_m`` from the stance sole on the plan's side; the joints'
    speed limits are not counted (they allow a sole ~4.5 m/s or more on H5). *Stop*: the DCM
    error held by the new support polygon at that touchdown. *Walk on*, as the N-step
    capturability of :func:`~h5gym.dynamics.stabilizer.n_step_capture_margin_m`: every later
    step ``min_swing_s`` after the previous touchdown (no double support), the legs alternating,
    each advancing the support's edge along the push by as much as its reach allows (the
    generous side of the 1-D model: the edge of the support polygon at the first touchdown is
    taken as the landed sole's), or the plan's steps as above if that is better.

    Returns:
        ``one_step_limit_Ns`` and ``step_limit_Ns``: stop, without and with the move;
        ``walk_limit_Ns`` and ``walk_step_limit_Ns``: walk on, without and with the move;
        ``touchdown_in_s``: the time from the push to that touchdown, s. With ``min_swing_s``:
        ``timed_step_limit_Ns`` and ``timed_walk_limit_Ns``, stop and walk on with the step
        re-timed and re-placed; ``timed_touchdown_in_s`` (s after the push) and
        ``timed_shift_m`` (m, from the planned foothold) of the best stop.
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
    out = {
        "one_step_limit_Ns": mass * omega * stop(np.zeros(2)),
        "step_limit_Ns": mass * omega * max(stop(f * move) for f in fractions),
        "walk_limit_Ns": mass * omega * walk_on(np.zeros(2)),
        "walk_step_limit_Ns": mass * omega * max(walk_on(f * move) for f in fractions),
        "touchdown_in_s": (i_td - i0) * dt,
    }
    if min_swing_s is None:
        return out
    if not landed or not stance:  # no step to come: nothing to re-time
        return {
            **out,
            "timed_step_limit_Ns": out["one_step_limit_Ns"],
            "timed_walk_limit_Ns": out["walk_limit_Ns"],
            "timed_touchdown_in_s": out["touchdown_in_s"],
            "timed_shift_m": 0.0,
        }
    sw, st = landed[0], stance[0]
    names = list(plan.robot.contacts)
    rotations = plan.contact_rotation[i_td]
    if reach is None:
        height = float(plan.traj.q[i_td, 2] - plan.contact_position[i_td, st, 2])
        torso_rotation = quaternion_to_rotation(plan.traj.q[i_td, 3:7])
        masks = {
            k: leg_reach(plan.robot.limb_of(names[k]), height, torso_rotation, rotations[st])
            for k in (sw, st)
        }
        reach = {names[a]: _offsets(masks[a], masks[b], REACH_SPACING_M) for a, b in ((sw, st), (st, sw))}

    def footholds_of(k: int, stance_k: int, side_sign: float) -> np.ndarray:
        """Contact k's reachable offsets from contact stance_k's centre on its side, ≥ the width."""
        offsets = np.asarray(reach[names[k]], dtype=float)
        across = offsets @ plan.contact_rotation[i_td, stance_k][:2, 1]
        return offsets[side_sign * across >= min_width_m]

    centre = plan.contact_position[i_td, st]
    planned = plan.contact_position[i_td, sw, :2] - centre[:2]
    side = float(np.sign(planned @ rotations[st][:2, 1]))
    first = footholds_of(sw, st, side)
    # Later steps: the legs alternate, each stepping from the sole landed before (N-step margin).
    gains = [
        float((footholds_of(k, other, sign) @ u).max(initial=-math.inf))
        for k, other, sign in ((st, sw, -side), (sw, st, side))
    ]
    margin = n_step_capture_margin_m(gains, min_swing_s, omega) if min(gains) > -math.inf else 0.0

    pair_sizes = sizes[[st, sw]]
    pair_rotations = rotations[[st, sw]]

    def best_reserve(j: int, footholds: np.ndarray) -> tuple[float, np.ndarray]:
        """The largest touchdown reserve R at sample j over ``footholds`` (offsets), and that offset."""
        best, where = -math.inf, planned
        for offset in footholds:
            landed_centre = centre.copy()
            landed_centre[:2] += offset
            hull = patch_hull(np.stack([centre, landed_centre]), pair_rotations, pair_sizes)
            r = ray_distance(dcm(j), u, hull)
            if r > best:
                best, where = r, offset
        return best, where

    grid = max(1, round(_TIMING_GRID_S / dt))
    gap = math.ceil(min_swing_s / dt - 1e-9)
    aloft = np.flatnonzero(active[:i_td, sw])
    i_lift = int(aloft[-1]) + 1 if len(aloft) else 0
    lifts = sorted({*range(i0, i_lift, grid), i_lift}) if i_lift > i0 else [i_lift]
    stance_only = []
    for i in range(i0, min(n - 1, max(i_td, max(lifts[-1], i0) + gap))):
        hull = patch_hull(plan.contact_position[i, [st]], plan.contact_rotation[i, [st]], sizes[[st]])
        low, high = ray_extent(zmp[i], u, hull)
        stance_only.append(high if low <= high else -math.inf)
    reserves_at: dict[tuple[int, bool], tuple[float, np.ndarray]] = {}
    best_stop, best_walk, when, shift = 0.0, 0.0, i_td, 0.0
    for lift in lifts:
        if lift == i_lift:
            held = before + stance_only[i_td - i0 :]
        else:
            held = before[: lift - i0] + stance_only[lift - i0 :]
        earliest = min(max(lift, i0) + gap, i0 + len(held))
        # (touchdown, foothold free): re-placed no sooner than the minimum swing; the plan's
        # touchdown, when sooner, keeps the plan's foothold.
        touchdowns = [(j, True) for j in range(earliest, i_td, grid)] + [(i_td, earliest <= i_td)]
        if earliest > i_td:
            touchdowns.append((earliest, True))
        for j, free in touchdowns:
            if not all(d > -math.inf for d in held[: j - i0]):
                continue
            if (j, free) not in reserves_at:
                reserves_at[j, free] = best_reserve(j, first if free else planned[None])
            r, offset = reserves_at[j, free]
            limit = one_step_dcm_limit_m(held[: j - i0], dt, omega, r)
            if limit > best_stop:
                best_stop, when, shift = limit, j, float(np.linalg.norm(offset - planned))
            best_walk = max(best_walk, one_step_dcm_limit_m(held[: j - i0], dt, omega, r + margin))
    return {
        **out,
        "timed_step_limit_Ns": mass * omega * best_stop,
        "timed_walk_limit_Ns": max(mass * omega * best_walk, out["walk_limit_Ns"], out["walk_step_limit_Ns"]),
        "timed_touchdown_in_s": (when - i0) * dt,
        "timed_shift_m": shift,
    }


def no_step_limit_Ns(plan: MotionPlan, time_s: float, direction: Sequence[float] | np.ndarray) -> float:
    """J_max = m ω d of an impulse at ``time_s`` (s) along ``direction`` (world x, y): at the
    sample nearest it, the plan's DCM to the edge of the support polygon of the contacts the plan
    loads (0 from outside; :func:`~h5gym.dynamics.stabilizer.push_limit_Ns`)."""
    i = min(max(round(time_s / plan.traj.dt), 0), len(plan.t) - 1)
    corners = [
        contact.corners(plan.contact_position[i, k], plan.contact_rotation[i, k])[:, :2]
        for k, contact in enumerate(plan.robot.contacts.values())
        if plan.contact_active[i, k]
    ]
    if not corners:
        return 0.0
    omega = math.sqrt(GRAVITY / max(float(plan.cog_height[i]), 1e-3))
    dcm = capture_point(plan.cog[i, :2].tolist(), plan.cog_velocity[i, :2].tolist(), omega)
    hull = convex_hull(np.concatenate(corners).tolist())
    return push_limit_Ns(dcm, np.asarray(direction[:2], dtype=float), hull, plan.robot.mass, omega)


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
        bounds (:class:`~h5gym.controllers.OnlineGains`), re-timed down to :data:`MIN_SWING_S`.
    """
    env = make_env({"push_impulse_Ns": 1.0, "push_direction": "any"})
    try:
        env.reset(seed=seed)
        base = env.unwrapped
        push = base.episode.pushes[-1]
        plan = base.plan
        direction = np.asarray(push.force_N[:2], dtype=float)
        limit = no_step_limit_Ns(plan, push.time_s, direction)
        gains = OnlineGains()
        steps = step_capture_limits(
            plan,
            push.time_s,
            direction,
            max_shift_m=gains.max_step_shift_m,
            min_width_m=gains.min_step_width_m,
            min_swing_s=MIN_SWING_S,
        )
    finally:
        env.close()
    return {
        "push_time_s": float(push.time_s),
        "push_angle_rad": float(math.atan2(direction[1], direction[0])),
        "capture_limit_Ns": limit,
        **steps,
    }
