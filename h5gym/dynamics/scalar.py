"""Float "twins" of vectorised core functions, for the control loop: one sample, plain floats.

At one sample numpy's per-call overhead costs several times the arithmetic, so the environment's
per-step code uses these. Each is the same formula as its vectorised original and is tested
against it (tests/test_scalar.py, tests/test_kinematics.py, tests/test_support.py):

========================= ==========================================================
twin                      vectorised original
========================= ==========================================================
:func:`limb_ik_sample`    :meth:`h5gym.dynamics.kinematics.LimbTargets.solve`
:func:`quaternion_product` SciPy's ``Rotation`` composition
:func:`plane_zmp_sample`  :func:`h5gym.dynamics.zmp.plane_zmp`
:func:`floor_margin`      :func:`h5gym.dynamics.support.zmp_margin_on_floor`
:func:`convex_hull`       SciPy's ``ConvexHull`` (Qhull), through :func:`floor_margin`
========================= ==========================================================
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from h5gym.dynamics.kinematics import LIMIT_TOL_RAD, out_of_reach
from h5gym.dynamics.robot import Limb
from h5gym.dynamics.support import _DEGENERATE_M
from h5gym.errors import InfeasibleMotionError


def limb_ik_sample(
    limb: Limb, row: Sequence[float], torso_pos: Sequence[float], time_s: float | None = None
) -> tuple[float, ...]:
    """The six joint angles, rad, of one sample: :meth:`LimbTargets.solve` written out in floats.

    For a control loop that re-solves a limb every step: at one sample, numpy's per-call overhead
    costs several times the arithmetic. Same closed form, same branch choice (second proximal
    solution where the first leaves the joint limits and the second does not), no limit check.

    Args:
        limb: the limb.
        row: that sample of :meth:`LimbTargets.sample_rows` (R_dᵀ, anchor, rel0; 21 floats).
        torso_pos: torso (root) origin in the world, m, (3,).
        time_s: the sample's time, s, used only to say when a pose is out of reach.

    Raises:
        InfeasibleMotionError: the end effector is out of reach from that torso position.
    """
    a, b = limb.upper_length, limb.lower_length
    d00, d01, d02, d10, d11, d12, d20, d21, d22, o0, o1, o2 = row[:12]
    x, y, z = torso_pos
    rx = d00 * x + d01 * y + d02 * z + o0
    ry = d10 * x + d11 * y + d12 * z + o1
    rz = d20 * x + d21 * y + d22 * z + o2
    c = math.sqrt(rx * rx + ry * ry + rz * rz)
    cos_mid = (c * c - a * a - b * b) / (2.0 * a * b)
    if not abs(cos_mid) <= 1.0:
        rise = d02 * rx + d12 * ry + d22 * rz  # the world's vertical in the distal frame: R_dᵀ e_z
        raise InfeasibleMotionError(out_of_reach(limb, c, rise), time_s=time_s, limb=limb.name)
    mid = limb.bend * math.acos(cos_mid)
    side = -1.0 if rz < 0.0 else 1.0
    roll = math.atan2(side * ry, side * rz)
    alpha = math.atan2(a * math.sin(mid), b + a * math.cos(mid))
    pitch = wrap_angle(-math.atan2(rx, side * math.sqrt(ry * ry + rz * rz)) - alpha)
    cr, sr = math.cos(roll), math.sin(roll)
    phi = mid + pitch
    cp, sp = math.cos(phi), math.sin(phi)
    m01, m02, m11, m12, m20, m21, m22 = (row[13], row[14], row[16], row[17], row[18], row[19], row[20])
    r01 = m01 * cr - m02 * sr
    r11 = m11 * cr - m12 * sr
    r21 = m21 * cr - m22 * sr
    r20 = m20 * cp + m21 * (sr * sp) + m22 * (cr * sp)
    r22 = -m20 * sp + m21 * sr * cp + m22 * cr * cp
    yaw = math.atan2(-r01, r11)
    hip_roll = math.atan2(r21, -r01 * math.sin(yaw) + r11 * math.cos(yaw))
    hip_pitch = math.atan2(-r20, r22)
    q = (yaw, hip_roll, hip_pitch, mid, pitch, roll)
    low, high = limb.lower.tolist(), limb.upper.tolist()
    if any(not (low[j] - LIMIT_TOL_RAD <= q[j] <= high[j] + LIMIT_TOL_RAD) for j in range(6)):
        other = (
            wrap_angle(yaw + math.pi),
            wrap_angle(math.pi - hip_roll),
            wrap_angle(hip_pitch + math.pi),
        )
        if all(low[j] - LIMIT_TOL_RAD <= other[j] <= high[j] + LIMIT_TOL_RAD for j in range(3)):
            q = (*other, mid, pitch, roll)
    return q


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped to [−π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def quaternion_product(
    a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray
) -> tuple[float, float, float, float]:
    """Hamilton product a ⊗ b of two quaternions (x, y, z, w): the rotation b, then a.

    Written out in floats rather than through SciPy or numpy because the simulator calls it every
    step on single quaternions, where either would cost more than the product.
    """
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def plane_zmp_sample(
    force: np.ndarray, moment: np.ndarray, point: np.ndarray, normal: np.ndarray, min_force_N: float
) -> np.ndarray:
    """ZMP p0 + (n × M_p0) / (n · f) of one wrench on a plane: :func:`~h5gym.dynamics.zmp.plane_zmp`
    for one sample, with the moment about the world origin.

    Args:
        force: total contact force f, N, (3,).
        moment: total contact moment about the world origin, N·m, (3,).
        point: a point p0 of the plane, m, (3,).
        normal: unit normal n of the plane, (3,).
        min_force_N: below this pressing force n · f, N, there is no ZMP (NaN, (3,)).
    """
    # The cross products written out: np.cross costs ~20 µs on 3-vectors, this whole function less.
    x, y, z = (float(c) for c in point)
    n0, n1, n2 = (float(c) for c in normal)
    f0, f1, f2 = (float(c) for c in force)
    pressing = n0 * f0 + n1 * f1 + n2 * f2
    if pressing < min_force_N:
        return np.full(3, np.nan)
    m0 = float(moment[0]) - (y * f2 - z * f1)  # M_p0 = M_O - p0 × f
    m1 = float(moment[1]) - (z * f0 - x * f2)
    m2 = float(moment[2]) - (x * f1 - y * f0)
    return np.array(
        [
            x + (n1 * m2 - n2 * m1) / pressing,
            y + (n2 * m0 - n0 * m2) / pressing,
            z + (n0 * m1 - n1 * m0) / pressing,
        ]
    )


def convex_hull(points: Iterable[Sequence[float]], degenerate_m: float = 1e-9) -> list[tuple[float, float]]:
    """Counter-clockwise convex hull of the x, y of ``points`` (Andrew's monotone chain, floats).

    Points closer than ``degenerate_m`` to a hull edge's line are dropped; one or two points come
    back as they are.
    """
    pts = sorted({(float(c[0]), float(c[1])) for c in points})
    if len(pts) < 3:
        return pts
    hull: list[tuple[float, float]] = []
    for order in (pts, pts[::-1]):
        start = len(hull)
        for q in order:
            while len(hull) >= start + 2:
                (o0, o1), (a0, a1) = hull[-2], hull[-1]
                turn = (a0 - o0) * (q[1] - o1) - (a1 - o1) * (q[0] - o0)
                if turn > 0.0 and turn > degenerate_m * math.hypot(q[0] - o0, q[1] - o1):
                    break
                hull.pop()
            hull.append(q)
        hull.pop()
    return hull or pts[:1]


def floor_margin(zmp: np.ndarray | Sequence[float], points: Iterable[Sequence[float]]) -> float:
    """Signed distance of one ZMP inside the virtual sole on a flat floor, m: the single-sample
    counterpart of :func:`zmp_margin_on_floor`, for a control loop.

    The virtual sole is the convex hull of the x, y of ``points`` (the corners of the supporting
    contacts, world, m), built by Andrew's monotone chain in plain floats: for a dozen points
    that costs less than numpy's or Qhull's set-up. Positive inside (distance to the nearest
    edge), negative outside (minus the distance to the hull), 0 or less for a degenerate
    (collinear) support, -inf without points.
    """
    hull = convex_hull(points, _DEGENERATE_M)
    if not hull:
        return -math.inf
    x, y = float(zmp[0]), float(zmp[1])
    edges = list(zip(hull, hull[1:] + hull[:1], strict=True)) if len(hull) > 1 else []
    if len(hull) >= 3:
        inside = math.inf
        for (a0, a1), (b0, b1) in edges:
            e0, e1 = b0 - a0, b1 - a1
            inside = min(inside, (e0 * (y - a1) - e1 * (x - a0)) / math.hypot(e0, e1))
        if inside > 0.0:
            return inside
    distance = math.hypot(x - hull[0][0], y - hull[0][1])
    for (a0, a1), (b0, b1) in edges:
        e0, e1 = b0 - a0, b1 - a1
        s = min(max(((x - a0) * e0 + (y - a1) * e1) / (e0 * e0 + e1 * e1), 0.0), 1.0)
        distance = min(distance, math.hypot(x - a0 - s * e0, y - a1 - s * e1))
    return -distance
