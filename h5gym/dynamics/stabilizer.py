"""Pure functions of a LIPM balance stabilizer: the DCM, its feedback law, and the ZMP split
between the soles (Caron et al. 2019, "Stair climbing stabilization of the HRP-4 humanoid robot
using whole-body admittance control"; Englsberger et al. 2015 for the DCM).

The linear inverted pendulum on a ZMP p has ``c̈ = ω² (c − p)``, ω = √(g / z_c). Its divergent
component of motion (DCM, the capture point) ``ξ = c + ċ / ω`` obeys ``ξ̇ = ω (ξ − p)``: the
ZMP pushes the DCM away, and the COG follows the DCM. World frame, horizontal x, y; m, s, N.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.optimize import linprog

from h5gym.dynamics.scalar import convex_hull


def capture_point(cog: Sequence[float], cog_velocity: Sequence[float], omega: float) -> tuple[float, float]:
    """The DCM ξ = c + ċ / ω (world x, y, m) of a COG c (m), its velocity ċ (m/s), ω (rad/s)."""
    return (cog[0] + cog_velocity[0] / omega, cog[1] + cog_velocity[1] / omega)


def dcm_feedback_zmp(
    zmp_desired: Sequence[float],
    dcm: Sequence[float],
    dcm_desired: Sequence[float],
    dcm_integral: Sequence[float],
    omega: float,
    k_p: float,
    k_i: float,
) -> tuple[float, float]:
    """The ZMP to command so that the DCM error e = ξ − ξ* obeys ``ė = −k_p e − k_i ∫e``.

    ``p = p* + (1 + k_p / ω) e + (k_i / ω) ∫e dt``: from ξ̇ = ω (ξ − p) and the plan's own
    ξ̇* = ω (ξ* − p*). With ``k_i = 0`` the error decays as exp(−k_p t).

    Args:
        zmp_desired: the plan's ZMP p*, world x, y, m.
        dcm, dcm_desired: measured and planned DCM ξ, ξ*, m.
        dcm_integral: ∫e dt, m·s.
        omega: ω, rad/s.
        k_p: proportional gain, 1/s (> 0 for a decaying error).
        k_i: integral gain, 1/s².
    """
    kp = 1.0 + k_p / omega
    ki = k_i / omega
    return tuple(  # type: ignore[return-value]
        zmp_desired[a] + kp * (dcm[a] - dcm_desired[a]) + ki * dcm_integral[a] for a in range(2)
    )


def nearest_on_segment(point: Sequence[float], a: Sequence[float], b: Sequence[float]) -> list[float]:
    """The point of the segment from ``a`` to ``b`` nearest to ``point`` (x, y, m); ``a`` when the
    segment is a point."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    length2 = ex * ex + ey * ey
    s = (
        0.0
        if length2 == 0.0
        else min(max(((point[0] - a[0]) * ex + (point[1] - a[1]) * ey) / length2, 0.0), 1.0)
    )
    return [a[0] + s * ex, a[1] + s * ey]


def floats(values: np.ndarray | Sequence[Any]) -> Any:
    """``values`` as (nested) lists of Python floats: an array's ``tolist()``; a sequence of arrays,
    each one's; any other sequence as it is. The same numbers, for arithmetic without numpy's
    per-call cost (elementwise products and sums round alike in both)."""
    if isinstance(values, np.ndarray):
        return values.tolist()
    if len(values) and isinstance(values[0], np.ndarray):
        return [v.tolist() for v in values]
    return values


def patch_hull(
    centres: np.ndarray | Sequence[Sequence[float]],
    rotations: np.ndarray | Sequence[np.ndarray | Sequence[Sequence[float]]],
    sizes: np.ndarray | Sequence[Sequence[float]],
) -> list[tuple[float, float]]:
    """Counter-clockwise convex hull (world x, y, m) of rectangular contact patches: centres (k, 3),
    m; rotations (k, 3, 3), the patch frames in the world; sizes (k, 2), length along the patch's x
    and width along its y, m (arrays, or sequences of their rows). [] for no patch."""
    corners = []
    for c, r, (sx, sy) in zip(floats(centres), floats(rotations), floats(sizes), strict=True):
        (r00, r01, _), (r10, r11, _) = r[0], r[1]
        for u, v in (
            (0.5 * sx, 0.5 * sy),
            (-0.5 * sx, 0.5 * sy),
            (-0.5 * sx, -0.5 * sy),
            (0.5 * sx, -0.5 * sy),
        ):
            corners.append((c[0] + r00 * u + r01 * v, c[1] + r10 * u + r11 * v))
    return convex_hull(corners) if corners else []


def ray_fraction(
    origin: Sequence[float], direction: Sequence[float], hull: Sequence[tuple[float, float]], margin_m: float
) -> float:
    """The largest λ in [0, 1] with ``origin + λ direction`` (x, y, m) in the convex polygon ``hull``
    (CCW vertices) shrunk by ``margin_m``: how far along a wanted ZMP shift the support allows.

    0 when ``origin`` itself is not that far inside, or the polygon has fewer than 3 vertices.
    """
    if len(hull) < 3:
        return 0.0
    ox, oy = float(origin[0]), float(origin[1])
    dx, dy = float(direction[0]), float(direction[1])
    fraction = 1.0
    for a, b in zip(hull, [*hull[1:], hull[0]], strict=True):
        ex, ey = b[0] - a[0], b[1] - a[1]
        length = math.hypot(ex, ey)
        # Signed distance inside this edge (left of it, CCW), and its rate along the direction.
        inside = (ex * (oy - a[1]) - ey * (ox - a[0])) / length - margin_m
        rate = (ex * dy - ey * dx) / length
        if inside < 0.0:
            return 0.0
        if rate < 0.0:
            fraction = min(fraction, inside / -rate)
    return fraction


def clamp_to_polygon(
    point: Sequence[float], hull: Sequence[tuple[float, float]], margin_m: float
) -> tuple[float, float]:
    """``point`` (x, y, m) moved into the convex polygon ``hull`` (CCW vertices) shrunk by ``margin_m``.

    A point at least ``margin_m`` inside is returned as it is; otherwise the nearest point of the
    polygon's boundary, moved ``margin_m`` towards the polygon's centroid (at most to it).
    """
    x, y = float(point[0]), float(point[1])
    if not hull:
        return (x, y)
    n = len(hull)
    if n >= 3:
        inside = min(
            ((b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])) / math.hypot(b[0] - a[0], b[1] - a[1])
            for a, b in zip(hull, [*hull[1:], hull[0]], strict=True)
        )
        if inside >= margin_m:
            return (x, y)
    best, best_d = hull[0], math.inf
    for a, b in zip(hull, [*hull[1:], hull[0]], strict=True) if n > 1 else [(hull[0], hull[0])]:
        e0, e1 = b[0] - a[0], b[1] - a[1]
        length2 = e0 * e0 + e1 * e1
        s = 0.0 if length2 == 0.0 else min(max(((x - a[0]) * e0 + (y - a[1]) * e1) / length2, 0.0), 1.0)
        q = (a[0] + s * e0, a[1] + s * e1)
        d = math.hypot(x - q[0], y - q[1])
        if d < best_d:
            best, best_d = q, d
    cx, cy = sum(p[0] for p in hull) / n, sum(p[1] for p in hull) / n
    to_centre = math.hypot(cx - best[0], cy - best[1])
    step = min(margin_m, to_centre)
    if to_centre == 0.0:
        return best
    return (best[0] + step * (cx - best[0]) / to_centre, best[1] + step * (cy - best[1]) / to_centre)


def _local(
    point: Sequence[float] | np.ndarray,
    centre: Sequence[float] | np.ndarray,
    rotation: Sequence[Sequence[float]],
) -> tuple[float, float]:
    """x, y of a world point in a sole's frame (the sole's horizontal axes; ``rotation``'s rows as
    floats), m."""
    dx, dy = point[0] - centre[0], point[1] - centre[1]
    return (
        rotation[0][0] * dx + rotation[1][0] * dy,
        rotation[0][1] * dx + rotation[1][1] * dy,
    )


def _inside(local: tuple[float, float], size: Sequence[float] | np.ndarray, tol: float = 1e-12) -> bool:
    return abs(local[0]) <= 0.5 * size[0] + tol and abs(local[1]) <= 0.5 * size[1] + tol


def _clamp_into(
    point: Sequence[float] | np.ndarray,
    centre: Sequence[float] | np.ndarray,
    rotation: np.ndarray,
    size: Sequence[float] | np.ndarray,
    rows: Sequence[Sequence[float]] | None = None,
) -> tuple[float, float]:
    """The point of a sole (frame ``centre``, ``rotation`` (3, 3), extents ``size``) nearest to
    ``point``, world x, y, m; ``rows``: the rotation's rows as floats, where the caller has them."""
    lx, ly = _local(point, centre, rotation.tolist() if rows is None else rows)
    hx, hy = 0.5 * size[0], 0.5 * size[1]
    # numpy's product (BLAS, which rounds differently from the same sums in floats), kept.
    mx, my = rotation[:2, :2].dot(np.array([min(max(lx, -hx), hx), min(max(ly, -hy), hy)])).tolist()
    return centre[0] + mx, centre[1] + my


def distribute_zmp(
    zmp: Sequence[float],
    centres: np.ndarray | Sequence[Sequence[float]],
    rotations: np.ndarray | Sequence[np.ndarray],
    sizes: np.ndarray | Sequence[Sequence[float]],
) -> tuple[np.ndarray, np.ndarray]:
    """Split a ZMP between one or two soles: each sole's share of the normal force and its CoP.

    The shares α_k ≥ 0 sum to 1 and the CoPs p_k lie in their soles, with Σ α_k p_k = p exactly
    (x, y) whenever p lies in the convex hull of the soles. Two soles: the closed form first,
    α from p's projection on the line of the sole centres and both CoPs moved by the same
    offset, p_k = c_k + d (Kajita's distribution ratio); if a CoP leaves its sole, the linear
    program over (α, α p_A, (1 − α) p_B) nearest to that α. One sole: all of it, the CoP at p
    clamped into the sole. A p outside the hull gives the nearest split (caller clamps p first).

    Args:
        zmp: the ZMP to realise, world x, y, m.
        centres: the soles' frame origins, world, m, (k, 3), k = 1 or 2.
        rotations: their rotations, (k, 3, 3) (the sole's x, y axes horizontal).
        sizes: their x, y extents, m, (k, 2).
        (Arrays, or sequences of their rows: :func:`split_zmp` computes it in floats.)

    Returns:
        The shares (k,) and the CoPs (k, 3) (on each sole's height).
    """
    frames = [np.asarray(r, dtype=float) for r in rotations]
    shares, cops = split_zmp(zmp, floats(centres), frames, floats(sizes))
    return np.array(shares), np.array(cops)


def split_zmp(
    zmp: Sequence[float],
    centres: Sequence[Sequence[float]],
    rotations: Sequence[np.ndarray],
    sizes: Sequence[Sequence[float]],
    rows: Sequence[Sequence[Sequence[float]]] | None = None,
) -> tuple[list[float], list[list[float]]]:
    """:func:`distribute_zmp`'s shares (k,) and CoPs (k, 3) as lists of floats.

    Args:
        zmp: the ZMP, world x, y, m.
        centres: the soles' frame origins as float rows, world, m, (k, 3), k = 1 or 2.
        rotations: their rotations as (3, 3) arrays: their products go through numpy's BLAS, whose
            rounding the same sums in floats would not repeat.
        sizes: their x, y extents as float rows, m, (k, 2).
        rows: the rotations' rows as floats, where the caller has them (else their ``tolist()``).
    """
    k = len(centres)
    if k == 1:
        x, y = _clamp_into(zmp, centres[0], rotations[0], sizes[0], None if rows is None else rows[0])
        return [1.0], [[x, y, centres[0][2]]]
    if k != 2:
        raise ValueError(f"distribute_zmp splits between one or two soles, got {k}")
    (ax, ay, az), (bx, by, bz) = centres
    zx, zy = float(zmp[0]), float(zmp[1])
    # The two dot products in numpy (BLAS rounds them differently from the same sums in floats).
    axis = np.array([ax - bx, ay - by])
    length2 = float(axis.dot(axis))
    alpha = (
        0.5 if length2 == 0.0 else min(max(float(np.array([zx - bx, zy - by]).dot(axis)) / length2, 0.0), 1.0)
    )
    dx, dy = zx - (alpha * ax + (1.0 - alpha) * bx), zy - (alpha * ay + (1.0 - alpha) * by)
    pa, pb = (ax + dx, ay + dy), (bx + dx, by + dy)
    r = [m.tolist() for m in rotations] if rows is None else rows
    if _inside(_local(pa, centres[0], r[0]), sizes[0]) and _inside(_local(pb, centres[1], r[1]), sizes[1]):
        return [alpha, 1.0 - alpha], [[*pa, az], [*pb, bz]]
    shares, cops = _distribute_lp(
        np.array([zx, zy]),
        alpha,
        np.array(centres, dtype=float),
        np.stack(rotations),
        np.array(sizes, dtype=float),
    )
    return shares.tolist(), cops.tolist()


def _distribute_lp(
    zmp: np.ndarray, alpha0: float, centres: np.ndarray, rotations: np.ndarray, sizes: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The split of :func:`distribute_zmp` by a linear program (HiGHS), nearest to ``alpha0``.

    Variables x = (α, u_A (2), u_B (2), t): u_A = α l_A and u_B = (1 − α) l_B, l the CoPs in the
    sole frames; α (c_A − c_B) + R_A u_A + R_B u_B = p − c_B; |u_A| ≤ α h_A, |u_B| ≤ (1 − α) h_B
    per axis (h: half-sizes); t ≥ |α − α0|, minimised. Infeasible (p outside the hull): the
    closed form's shares with each CoP clamped into its sole.
    """
    ra, rb = rotations[0][:2, :2], rotations[1][:2, :2]
    ha, hb = 0.5 * np.asarray(sizes[0], dtype=float), 0.5 * np.asarray(sizes[1], dtype=float)
    ca, cb = centres[0][:2], centres[1][:2]
    a_eq = np.zeros((2, 6))
    a_eq[:, 0] = ca - cb
    a_eq[:, 1:3] = ra
    a_eq[:, 3:5] = rb
    b_eq = zmp - cb
    rows, rhs = [], []
    for j in range(2):  # ±u_A,j − α h_A,j ≤ 0 ; ±u_B,j + α h_B,j ≤ h_B,j
        for sign in (1.0, -1.0):
            row = np.zeros(6)
            row[1 + j], row[0] = sign, -ha[j]
            rows.append(row)
            rhs.append(0.0)
            row = np.zeros(6)
            row[3 + j], row[0] = sign, hb[j]
            rows.append(row)
            rhs.append(hb[j])
    for sign in (1.0, -1.0):  # sign (α − α0) ≤ t
        row = np.zeros(6)
        row[0], row[5] = sign, -1.0
        rows.append(row)
        rhs.append(sign * alpha0)
    cost = np.zeros(6)
    cost[5] = 1.0
    bounds = [(0.0, 1.0), *[(None, None)] * 4, (0.0, None)]
    res = linprog(
        cost, A_ub=np.array(rows), b_ub=np.array(rhs), A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs"
    )
    cops = np.array(centres, dtype=float)
    if res.status != 0:
        for i in range(2):
            cops[i, :2] = _clamp_into(zmp, centres[i], rotations[i], sizes[i])
        return np.array([alpha0, 1.0 - alpha0]), cops
    alpha = float(res.x[0])
    la = res.x[1:3] / alpha if alpha > 1e-12 else np.zeros(2)
    lb = res.x[3:5] / (1.0 - alpha) if alpha < 1.0 - 1e-12 else np.zeros(2)
    cops[0, :2] = ca + ra @ la
    cops[1, :2] = cb + rb @ lb
    return np.array([alpha, 1.0 - alpha]), cops


def ray_extent(
    point: Sequence[float] | np.ndarray,
    direction: Sequence[float] | np.ndarray,
    hull: Sequence[tuple[float, float]],
) -> tuple[float, float]:
    """The interval [s_min, s_max] of s for which ``point + s u`` lies in the convex polygon ``hull``
    (CCW vertices), u the horizontal ``direction`` normalised; world x, y, m.

    (inf, -inf) when the line misses the polygon, the polygon has fewer than 3 vertices or the
    direction is zero. The point itself is inside exactly when s_min ≤ 0 ≤ s_max.
    """
    ux, uy = float(direction[0]), float(direction[1])
    norm = math.hypot(ux, uy)
    if len(hull) < 3 or norm == 0.0:
        return math.inf, -math.inf
    ux, uy = ux / norm, uy / norm
    x, y = float(point[0]), float(point[1])
    low, high = -math.inf, math.inf
    for a, b in zip(hull, [*hull[1:], hull[0]], strict=True):
        ex, ey = b[0] - a[0], b[1] - a[1]
        inward = -ey * (x - a[0]) + ex * (y - a[1])  # > 0: left of the CCW edge, inside
        speed = -(-ey * ux + ex * uy)  # how fast the ray approaches the edge's line
        if speed > 0.0:
            high = min(high, inward / speed)
        elif speed < 0.0:
            low = max(low, inward / speed)
        elif inward < 0.0:
            return math.inf, -math.inf
    return (low, high) if low <= high else (math.inf, -math.inf)


def ray_distance(
    point: Sequence[float] | np.ndarray,
    direction: Sequence[float] | np.ndarray,
    hull: Sequence[tuple[float, float]],
) -> float:
    """Distance (m) from ``point`` (world x, y, m) to the boundary of the convex polygon ``hull``
    (CCW vertices) along the horizontal ``direction`` (normalised here): s_max of
    :func:`ray_extent`.

    0 when the point is outside the polygon, the polygon has fewer than 3 vertices or the direction
    is zero.
    """
    low, high = ray_extent(point, direction, hull)
    return high if low <= 0.0 <= high else 0.0


def push_limit_Ns(
    dcm: Sequence[float] | np.ndarray,
    direction: Sequence[float] | np.ndarray,
    hull: Sequence[tuple[float, float]],
    mass_kg: float,
    omega: float,
) -> float:
    """The largest impulse survivable without a step: J_max = m ω d, N·s.

    An impulse J moves the DCM by J / (m ω) along its direction; without a step the robot
    recovers only while the DCM stays inside the support polygon. d is the distance from ``dcm``
    (world x, y, m) to the polygon's boundary along the unit horizontal ``direction``
    (:func:`ray_distance`); 0 when the DCM is already outside (or the polygon is degenerate): in
    walking, the DCM runs ahead of the stance sole between steps, and only the planned next step
    recovers it.

    Args:
        dcm: the DCM at the push, m.
        direction: the push's horizontal direction (normalised here).
        hull: the support polygon, counter-clockwise vertices (:func:`~h5gym.dynamics.scalar.convex_hull`).
        mass_kg: the robot's mass m, kg.
        omega: ω = √(g / z_c), rad/s.
    """
    return mass_kg * omega * ray_distance(dcm, direction, hull)


def one_step_dcm_limit_m(
    zmp_reserve_m: Sequence[float] | np.ndarray, dt: float, omega: float, touchdown_reserve_m: float
) -> float:
    """The largest DCM deviation (m, along a push's direction u) that one step can still capture.

    LIPM bound of one-step capturability (Koolen et al. 2012, "Capturability-based analysis and
    control of legged locomotion", with a time-varying support). A deviation e₀ = J / (m ω) of the
    DCM from the plan's grows as ė = ω (e − δp), where δp ≤ d(s) is how far the ZMP can be moved
    along u from the plan's ZMP inside the support of the instant. With the ZMP held at that edge
    (the best an ankle strategy can do), the deviation at the touchdown, τ = n dt after the push, is

        e(τ) = e₀ e^{ωτ} − Σᵢ dᵢ (e^{ω(τ − sᵢ)} − e^{ω(τ − sᵢ₊₁)}),  sᵢ = i dt,

    exactly, for a reserve dᵢ constant over each sample. The step captures it when
    e(τ) ≤ R, R the distance from the plan's DCM at the touchdown to the edge, along u, of the
    support polygon with the landed sole. Hence

        e₀ ≤ R e^{−ωτ} + Σᵢ dᵢ (e^{−ω sᵢ} − e^{−ω sᵢ₊₁}),

    clipped at 0. A foothold moved by a step adjustment enters through R only, scaled by
    e^{−ωτ}: on a slow step a moved foothold buys little.

    Args:
        zmp_reserve_m: dᵢ, m, one per sample from the push to the touchdown (n ≥ 0 samples;
            negative where the plan's ZMP lies outside the support along u).
        dt: the sample period, s.
        omega: ω = √(g / z_c), rad/s.
        touchdown_reserve_m: R, m.
    """
    d = np.asarray(zmp_reserve_m, dtype=float)
    s = np.arange(len(d) + 1) * dt
    decay = np.exp(-omega * s)
    return max(0.0, touchdown_reserve_m * float(decay[-1]) + float(d @ (decay[:-1] - decay[1:])))


def n_step_capture_margin_m(step_gains_m: Sequence[float], step_time_s: float, omega: float) -> float:
    """How far (m, along a push's direction u) the DCM may lie beyond the support's edge at a
    touchdown and still be captured by the steps that follow (Koolen et al. 2012's N-step
    capturability of the LIPM, N → ∞, along one direction).

    The ZMP is held at the edge, so the excess x of the DCM beyond it grows as x e^{ωT} over a step
    time T; the k-th later step puts the edge ℓ_k further along u: ``x_{k+1} = x_k e^{ωT} − ℓ_k``.
    Captured means x ≤ 0 at some touchdown (the DCM back over the support, which then holds it).
    From ``x_n = e^{nωT} (x_0 − S_n)``, ``S_n = Σ_{k<n} ℓ_k e^{−(k+1)ωT}``, the margin is
    ``max(0, sup_n S_n)``.

    Args:
        step_gains_m: ℓ_0, ℓ_1, ..., m, repeated cyclically (one per leg for alternating steps);
            negative where a step cannot advance the edge along u.
        step_time_s: T, s (> 0).
        omega: ω = √(g / z_c), rad/s.
    """
    gains = np.asarray(step_gains_m, dtype=float)
    if not len(gains):
        return 0.0
    n = len(gains) * math.ceil(36.0 / (omega * step_time_s * len(gains)))  # e^{−nωT} < e^{−36}
    weights = np.exp(-omega * step_time_s * np.arange(1, n + 1))
    return max(0.0, float(np.cumsum(np.resize(gains, n) * weights).max()))
