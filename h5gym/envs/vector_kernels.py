"""The per-world loops of the vectorised MuJoCo environment, compiled by numba.

:class:`~h5gym.envs.vector.H5MotionVectorEnv` steps N worlds per Python call; what it computes per
world and control step (the torso-offset IK of the legs, the servo's control term of each physics
step, the whole-body COG) costs a few dozen floating-point operations per limb or body, far less
than one numpy call on arrays of N rows. These kernels loop over the worlds in compiled code,
one call per step for all of them.

Bits: numba compiles ``math.atan2``, ``acos``, ``sin``, ``cos`` and ``sqrt`` to the C library's
functions, which :mod:`math` calls too, and applies no fused multiply-adds or reassociation
(``fastmath`` off), so the kernels written in the float code's order give its bits:
:func:`limb_ik_blend` is :func:`~h5gym.dynamics.scalar.limb_ik_sample` and
:meth:`TorsoOffsetIK.correction <h5gym.envs.actuation.TorsoOffsetIK.correction>`'s blend,
:func:`servo_controls` the numpy expression of the environment's servo targets. :func:`center_of_mass`
is Pinocchio's ``centerOfMass`` written again (forward kinematics, then the mass-weighted sum)
in another order of operations: equal to it to rounding, not bit for bit (the test states the
tolerance). ``math.hypot`` is not compiled here (numba's is not CPython's algorithm).

The single MuJoCo environment's compiled step (:mod:`h5gym.envs.mujoco_step`) has its two
kernels here too, :func:`control_step` and :func:`observe_step`, with what they call: numba's
cache of a function is invalidated by its own source file only, not by the files of the functions
it calls, so the kernels that call :func:`limb_ik_blend` and :func:`servo_controls` live in
their file.

Compiled at the first call and cached on disk (``cache=True``, next to this file: a fresh clone
compiles them once); the environments warm them up at construction.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

__all__ = ["center_of_mass", "control_step", "limb_ik_blend", "observe_step", "servo_controls"]

#: Joint kinds of :func:`center_of_mass`'s tables.
FREE_FLYER, REVOLUTE, ALIGNED = 0, 1, 2


@njit(cache=True)
def _wrap(angle: float) -> float:
    """:func:`~h5gym.dynamics.scalar.wrap_angle` (numba's float modulo is Python's)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _limb_ik(
    rows: np.ndarray,
    sample: int,
    x: float,
    y: float,
    z: float,
    a: float,
    b: float,
    bend: float,
    low: np.ndarray,
    high: np.ndarray,
    q: np.ndarray,
) -> bool:
    """:func:`~h5gym.dynamics.scalar.limb_ik_sample` of one limb at plan sample ``sample`` of its
    rows (T, 21) for the torso at (x, y, z), m, written into ``q`` (6,) (yaw, hip roll, hip pitch,
    mid, pitch, roll, rad); ``low``/``high`` the limits widened by LIMIT_TOL_RAD. False: out of
    reach (``q`` not written)."""
    d = rows[sample]
    rx = d[0] * x + d[1] * y + d[2] * z + d[9]
    ry = d[3] * x + d[4] * y + d[5] * z + d[10]
    rz = d[6] * x + d[7] * y + d[8] * z + d[11]
    c = math.sqrt(rx * rx + ry * ry + rz * rz)
    cos_mid = (c * c - a * a - b * b) / (2.0 * a * b)
    if not abs(cos_mid) <= 1.0:
        return False
    mid = bend * math.acos(cos_mid)
    side = -1.0 if rz < 0.0 else 1.0
    roll = math.atan2(side * ry, side * rz)
    alpha = math.atan2(a * math.sin(mid), b + a * math.cos(mid))
    pitch = _wrap(-math.atan2(rx, side * math.sqrt(ry * ry + rz * rz)) - alpha)
    cr, sr = math.cos(roll), math.sin(roll)
    phi = mid + pitch
    cp, sp = math.cos(phi), math.sin(phi)
    m01, m02, m11, m12, m20, m21, m22 = d[13], d[14], d[16], d[17], d[18], d[19], d[20]
    r01 = m01 * cr - m02 * sr
    r11 = m11 * cr - m12 * sr
    r21 = m21 * cr - m22 * sr
    r20 = m20 * cp + m21 * (sr * sp) + m22 * (cr * sp)
    r22 = -m20 * sp + m21 * sr * cp + m22 * cr * cp
    yaw = math.atan2(-r01, r11)
    hip_roll = math.atan2(r21, -r01 * math.sin(yaw) + r11 * math.cos(yaw))
    hip_pitch = math.atan2(-r20, r22)
    q[0], q[1], q[2], q[3], q[4], q[5] = yaw, hip_roll, hip_pitch, mid, pitch, roll
    inside = True
    for j in range(6):
        if not (low[j] <= q[j] <= high[j]):
            inside = False
    if not inside:
        o0, o1, o2 = _wrap(yaw + math.pi), _wrap(math.pi - hip_roll), _wrap(hip_pitch + math.pi)
        if low[0] <= o0 <= high[0] and low[1] <= o1 <= high[1] and low[2] <= o2 <= high[2]:
            q[0], q[1], q[2] = o0, o1, o2
    return True


@njit(cache=True)
def limb_ik_blend(
    steps: np.ndarray,
    offset: np.ndarray,
    first: np.ndarray,
    on_grid: np.ndarray,
    w_first: np.ndarray,
    w_second: np.ndarray,
    torso: np.ndarray,
    rows: np.ndarray,
    planned: np.ndarray,
    columns: np.ndarray,
    lengths: np.ndarray,
    bend: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    feet: np.ndarray,
    adjusted: np.ndarray,
    out: np.ndarray,
    failed: np.ndarray,
    tilt: np.ndarray,
    about_hips: np.ndarray,
    torso_rotation: np.ndarray,
    roots: np.ndarray,
    hips: np.ndarray,
) -> None:
    """:meth:`TorsoOffsetIK.correction <h5gym.envs.actuation.TorsoOffsetIK.correction>` of M
    environments: bit for bit without a torso tilt; with one, to rounding (δR, the tilted rows and
    the hips' move in another order of operations than numpy's).

    Args:
        steps: the physics step of each environment, (M,).
        offset: the torso offsets, world x, y, m, (M, 2).
        first, on_grid, w_first, w_second: per physics step, its first plan sample, whether it is
            on the plan's grid (that sample alone, weight 1) and the two samples' weights, (S,).
        torso: the planned torso positions, world, m, (T, 3).
        rows: per IK limb its closed form's rows, (L, T, 21) (:meth:`LimbTargets.sample_rows`).
        planned: per IK limb its planned angles, rad, (L, T, 6).
        columns: per IK limb its joint columns, (L, 6).
        lengths: per IK limb its upper and lower lengths, m, (L, 2).
        bend: per IK limb its knee's bend sign, (L,).
        low, high: per IK limb its joint limits widened by LIMIT_TOL_RAD, rad, (L, 6).
        feet: per environment and IK limb its foot adjustment (``FootAdjustment``'s x, y, height,
            m, pitch, roll, rad) and whether it has one (1.0; 0.0: none), (M, L, 6); no rows (M = 0
            rows of a (0, L, 6) array): none for any.
        adjusted: whether each environment's correction has foot adjustments (on any limb: the
            correction is solved then even at a zero offset), (M,); no rows: none.
        out: the joint-angle changes, rad, (M, n), written here (zero where the offset is and no
            foot is adjusted).
        failed: whether an end effector of each environment is out of reach, (M,) (its row of
            ``out`` left zero).
        tilt: per environment its torso tilt (pitch about world y, roll about world x, rad;
            :func:`~h5gym.envs.actuation.tilt_rotation`), (M, 2); no rows: none for any.
        about_hips: per environment whether the tilt turns about the hips' midpoint (else the
            torso origin), (M,).
        torso_rotation: the planned torso orientations R_t, (T, 3, 3); ``roots``: per IK limb its
            root relative to the torso origin, R_t o, world, m, (L, T, 3); ``hips``: the hips'
            midpoint relative to the torso origin, world, m, (T, 3) (:class:`TorsoOffsetIK
            <h5gym.envs.actuation.TorsoOffsetIK>`'s; read only with a tilt).
    """
    q = np.empty(6)
    change = np.empty(6)
    delta = np.empty((3, 3))
    row = np.empty((1, 21))
    for i in range(len(steps)):
        s = steps[i]
        dx, dy = offset[i, 0], offset[i, 1]
        failed[i] = False
        for j in range(out.shape[1]):
            out[i, j] = 0.0
        footed = len(adjusted) > 0 and adjusted[i]
        tilted = len(tilt) > 0 and (tilt[i, 0] != 0.0 or tilt[i, 1] != 0.0)
        if dx == 0.0 and dy == 0.0 and not footed and not tilted:  # not moved (either zero's sign)
            continue
        if tilted:  # δR = R_y(pitch) R_x(roll)
            cp, sp = math.cos(tilt[i, 0]), math.sin(tilt[i, 0])
            cr, sr = math.cos(tilt[i, 1]), math.sin(tilt[i, 1])
            delta[0, 0], delta[0, 1], delta[0, 2] = cp, sp * sr, sp * cr
            delta[1, 0], delta[1, 1], delta[1, 2] = 0.0, cr, -sr
            delta[2, 0], delta[2, 1], delta[2, 2] = -sp, cp * sr, cp * cr
        n_samples = 1 if on_grid[s] else 2
        for limb in range(rows.shape[0]):
            fx = fy = fz = 0.0
            if footed and feet[i, limb, 5] != 0.0:  # the end effector moved: the torso the other way
                fx, fy, fz = feet[i, limb, 0], feet[i, limb, 1], feet[i, limb, 2]
            for j in range(6):
                change[j] = 0.0
            for k in range(n_samples):
                sample = first[s] + k
                w = 1.0 if n_samples == 1 else (w_first[s] if k == 0 else w_second[s])
                x, y, z = torso[sample, 0], torso[sample, 1], torso[sample, 2]
                table, at = rows[limb], sample
                if tilted:
                    if about_hips[i]:  # the torso origin moved by (δR − I)(o − p_h) = h − δR h
                        h0, h1, h2 = hips[sample, 0], hips[sample, 1], hips[sample, 2]
                        x += h0 - (delta[0, 0] * h0 + delta[0, 1] * h1 + delta[0, 2] * h2)
                        y += h1 - (delta[1, 0] * h0 + delta[1, 1] * h1 + delta[1, 2] * h2)
                        z += h2 - (delta[2, 0] * h0 + delta[2, 1] * h1 + delta[2, 2] * h2)
                    _tilted_row(
                        rows[limb, sample], roots[limb, sample], delta, torso_rotation[sample], row[0]
                    )
                    table, at = row, 0
                if not _limb_ik(
                    table, at, x + dx - fx, y + dy - fy, z - fz, lengths[limb, 0],
                    lengths[limb, 1], bend[limb], low[limb], high[limb], q,
                ):  # fmt: skip
                    failed[i] = True
                    break
                for j in range(6):
                    change[j] += w * (q[j] - planned[limb, sample, j])
            if failed[i]:
                break
            if footed and feet[i, limb, 5] != 0.0:  # its sole's tilts on the two distal joints
                change[4] += feet[i, limb, 3]
                change[5] += feet[i, limb, 4]
            for j in range(6):
                out[i, columns[limb, j]] = change[j]
        if failed[i]:
            for j in range(out.shape[1]):
                out[i, j] = 0.0


@njit(cache=True)
def _tilted_row(
    row: np.ndarray, root: np.ndarray, delta: np.ndarray, rotation: np.ndarray, out: np.ndarray
) -> None:
    """:func:`h5gym.envs.actuation._tilted_row`: the closed form's row (21,) (R_dᵀ, anchor, rel0) of
    a limb for the torso turned by ``delta`` δR about its origin, into ``out`` (21,): anchor' =
    anchor + R_dᵀ (δR root − root), rel0' = (R_tᵀ δRᵀ R_t) rel0, ``root`` = R_t o (m), ``rotation``
    R_t."""
    for j in range(9):
        out[j] = row[j]
    moved = np.empty(3)
    for r in range(3):
        moved[r] = delta[r, 0] * root[0] + delta[r, 1] * root[1] + delta[r, 2] * root[2] - root[r]
    for r in range(3):
        out[9 + r] = row[9 + r] + (
            row[3 * r] * moved[0] + row[3 * r + 1] * moved[1] + row[3 * r + 2] * moved[2]
        )
    turn = np.empty((3, 3))  # R_tᵀ δRᵀ R_t
    for r in range(3):
        for c in range(3):
            total = 0.0
            for a in range(3):
                for b in range(3):
                    total += rotation[a, r] * delta[b, a] * rotation[b, c]
            turn[r, c] = total
    for r in range(3):
        for c in range(3):
            out[12 + 3 * r + c] = (
                turn[r, 0] * row[12 + c] + turn[r, 1] * row[15 + c] + turn[r, 2] * row[18 + c]
            )


@njit(cache=True)
def servo_controls(
    q_table: np.ndarray,
    v_table: np.ndarray,
    start: np.ndarray,
    ramp: np.ndarray,
    correction: np.ndarray,
    target: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    control_hz: float,
    out: np.ndarray,
) -> None:
    """The servo's control term k_p q* + k_d q̇* of A environments over one control step's m
    physics steps, written into ``out`` (A, m, n): the servo targets of physics step
    ``start[a] + s`` (``q_table``, ``v_table``, (S, n)) plus the joint correction ramped from
    ``correction`` (A, n) to ``target`` (A, n) by ``ramp`` (m,) and its rate, rad, rad/s."""
    for a in range(out.shape[0]):
        for s in range(out.shape[1]):
            row = start[a] + s
            for j in range(out.shape[2]):
                dc = target[a, j] - correction[a, j]
                q = q_table[row, j] + (correction[a, j] + ramp[s] * dc)
                v = v_table[row, j] + dc * control_hz
                out[a, s, j] = kp[j] * q + kd[j] * v


@njit(cache=True)
def center_of_mass(
    q: np.ndarray,
    v: np.ndarray,
    parent: np.ndarray,
    kind: np.ndarray,
    q_index: np.ndarray,
    v_index: np.ndarray,
    placement_rotation: np.ndarray,
    placement_translation: np.ndarray,
    axis: np.ndarray,
    mass: np.ndarray,
    lever: np.ndarray,
    out: np.ndarray,
    out_velocity: np.ndarray,
) -> None:
    """The whole-body COG (world, m) of configurations ``q`` (N, nq) (Pinocchio's order), written
    into ``out`` (N, 3), and where ``v`` has rows, its velocity (world, m/s) into ``out_velocity``
    (N, 3): Pinocchio's forward kinematics and ``centerOfMass``, in another order of operations.

    ``v`` (N, nv, or no rows): the velocities in Pinocchio's order but for the root's linear
    velocity, in the world frame (MuJoCo's free joint: :meth:`MujocoBatch.velocity
    <h5gym.sim.mujoco_vec.MujocoBatch.velocity>`); the root's angular velocity in its own frame.

    Per joint j ≥ 1 of the tables (Pinocchio's joint order, parents before children):
    ``parent`` (its parent joint, 0 the universe), ``kind`` (FREE_FLYER, REVOLUTE or ALIGNED),
    ``q_index`` and ``v_index`` (its first columns of q and v), its placement in the parent's frame
    (``placement_rotation`` (J, 3, 3), ``placement_translation`` (J, 3), m), its unit axis
    (``axis`` (J, 3), joint frame; for ALIGNED, a revolute joint about a coordinate axis placed
    unrotated, the axis's index a and the two others u, v with e_u × e_v = e_a) and its body's
    mass (kg) and COM in the joint frame (``lever`` (J, 3), m).
    """
    n_joints = len(parent)
    rot = np.empty((n_joints, 3, 3))
    pos = np.empty((n_joints, 3))
    omega = np.zeros((n_joints, 3))  # angular velocity, world, rad/s
    speed = np.zeros((n_joints, 3))  # the joint origin's velocity, world, m/s
    motion = np.empty((3, 3))
    local = np.empty((3, 3))
    moving = v.shape[0] > 0
    total = 0.0
    for j in range(1, n_joints):
        total += mass[j]
    for i in range(q.shape[0]):
        for r in range(3):
            pos[0, r] = 0.0
            for c in range(3):
                rot[0, r, c] = 1.0 if r == c else 0.0
        cx = cy = cz = 0.0
        vx = vy = vz = 0.0
        for j in range(1, n_joints):
            k = q_index[j]
            p = parent[j]
            pt = placement_translation[j]
            for r in range(3):
                pos[j, r] = pos[p, r] + rot[p, r, 0] * pt[0] + rot[p, r, 1] * pt[1] + rot[p, r, 2] * pt[2]
            if kind[j] == ALIGNED:  # R_p R_a(θ): e_u -> c e_u + s e_v, e_v -> -s e_u + c e_v
                sine, cosine = math.sin(q[i, k]), math.cos(q[i, k])
                a, u, w = int(axis[j, 0]), int(axis[j, 1]), int(axis[j, 2])
                for r in range(3):
                    ru, rw = rot[p, r, u], rot[p, r, w]
                    rot[j, r, u] = cosine * ru + sine * rw
                    rot[j, r, w] = cosine * rw - sine * ru
                    rot[j, r, a] = rot[p, r, a]
            else:
                if kind[j] == FREE_FLYER:  # translation, then the quaternion (x, y, z, w) as Eigen's
                    x, y, z, qw = q[i, k + 3], q[i, k + 4], q[i, k + 5], q[i, k + 6]
                    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
                    twx, twy, twz = tx * qw, ty * qw, tz * qw
                    txx, txy, txz = tx * x, ty * x, tz * x
                    tyy, tyz, tzz = ty * y, tz * y, tz * z
                    motion[0, 0], motion[0, 1], motion[0, 2] = 1.0 - (tyy + tzz), txy - twz, txz + twy
                    motion[1, 0], motion[1, 1], motion[1, 2] = txy + twz, 1.0 - (txx + tzz), tyz - twx
                    motion[2, 0], motion[2, 1], motion[2, 2] = txz - twy, tyz + twx, 1.0 - (txx + tyy)
                    pr = placement_rotation[j]
                    for r in range(3):  # the translation in the placed frame
                        for c in range(3):
                            placed = (
                                rot[p, r, 0] * pr[0, c] + rot[p, r, 1] * pr[1, c] + rot[p, r, 2] * pr[2, c]
                            )
                            pos[j, r] += placed * q[i, k + c]
                else:  # Rodrigues: I + sin K + (1 - cos) K², K the axis's cross-product matrix
                    ux, uy, uz = axis[j, 0], axis[j, 1], axis[j, 2]
                    sine, cosine = math.sin(q[i, k]), math.cos(q[i, k])
                    t = 1.0 - cosine
                    motion[0, 0], motion[0, 1], motion[0, 2] = (
                        cosine + t * ux * ux,
                        t * ux * uy - sine * uz,
                        t * ux * uz + sine * uy,
                    )
                    motion[1, 0], motion[1, 1], motion[1, 2] = (
                        t * ux * uy + sine * uz,
                        cosine + t * uy * uy,
                        t * uy * uz - sine * ux,
                    )
                    motion[2, 0], motion[2, 1], motion[2, 2] = (
                        t * ux * uz - sine * uy,
                        t * uy * uz + sine * ux,
                        cosine + t * uz * uz,
                    )
                pr = placement_rotation[j]  # R = R_p R_pl R_m
                for r in range(3):
                    for c in range(3):
                        local[r, c] = (
                            pr[r, 0] * motion[0, c] + pr[r, 1] * motion[1, c] + pr[r, 2] * motion[2, c]
                        )
                for r in range(3):
                    rp0, rp1, rp2 = rot[p, r, 0], rot[p, r, 1], rot[p, r, 2]
                    for c in range(3):
                        rot[j, r, c] = rp0 * local[0, c] + rp1 * local[1, c] + rp2 * local[2, c]
            m = mass[j]
            bx, by, bz = lever[j, 0], lever[j, 1], lever[j, 2]
            lx = rot[j, 0, 0] * bx + rot[j, 0, 1] * by + rot[j, 0, 2] * bz  # R_j lever, world
            ly = rot[j, 1, 0] * bx + rot[j, 1, 1] * by + rot[j, 1, 2] * bz
            lz = rot[j, 2, 0] * bx + rot[j, 2, 1] * by + rot[j, 2, 2] * bz
            cx += m * (pos[j, 0] + lx)
            cy += m * (pos[j, 1] + ly)
            cz += m * (pos[j, 2] + lz)
            if not moving:
                continue
            kv = v_index[j]
            if kind[j] == FREE_FLYER:  # MuJoCo's free joint: linear in the world, angular in the body
                wx, wy, wz = v[i, kv + 3], v[i, kv + 4], v[i, kv + 5]
                for r in range(3):
                    speed[j, r] = v[i, kv + r]
                    omega[j, r] = rot[j, r, 0] * wx + rot[j, r, 1] * wy + rot[j, r, 2] * wz
            else:  # ω_j = ω_p + (R_j axis) q̇, v_j = v_p + ω_p × (p_j - p_p)
                rate = v[i, kv]
                dx, dy, dz = pos[j, 0] - pos[p, 0], pos[j, 1] - pos[p, 1], pos[j, 2] - pos[p, 2]
                ox, oy, oz = omega[p, 0], omega[p, 1], omega[p, 2]
                speed[j, 0] = speed[p, 0] + (oy * dz - oz * dy)
                speed[j, 1] = speed[p, 1] + (oz * dx - ox * dz)
                speed[j, 2] = speed[p, 2] + (ox * dy - oy * dx)
                for r in range(3):
                    if kind[j] == ALIGNED:
                        world_axis = rot[j, r, int(axis[j, 0])]
                    else:
                        world_axis = (
                            rot[j, r, 0] * axis[j, 0] + rot[j, r, 1] * axis[j, 1] + rot[j, r, 2] * axis[j, 2]
                        )
                    omega[j, r] = omega[p, r] + world_axis * rate
            ox, oy, oz = omega[j, 0], omega[j, 1], omega[j, 2]
            vx += m * (speed[j, 0] + (oy * lz - oz * ly))
            vy += m * (speed[j, 1] + (oz * lx - ox * lz))
            vz += m * (speed[j, 2] + (ox * ly - oy * lx))
        out[i, 0], out[i, 1], out[i, 2] = cx / total, cy / total, cz / total
        if moving:
            out_velocity[i, 0], out_velocity[i, 1], out_velocity[i, 2] = vx / total, vy / total, vz / total


@njit(cache=True)
def observe(
    state: np.ndarray,
    state_columns: np.ndarray,
    q: np.ndarray,
    planned_z: np.ndarray,
    resetting: np.ndarray,
    fall: np.ndarray,
    zmp: np.ndarray,
    zmp_desired: np.ndarray,
    cog: np.ndarray,
    cog_desired: np.ndarray,
    normal_force: np.ndarray,
    weight: float,
    phase: np.ndarray,
    action: np.ndarray,
    reward_weights: np.ndarray,
    fallen: np.ndarray,
    terms: np.ndarray,
    reward: np.ndarray,
    obs: np.ndarray,
) -> None:
    """The fall test, the reward terms and the observation of N environments after their step,
    as :class:`~h5gym.envs.h5_motion.H5MotionEnv` computes them one by one.

    Args:
        state: MuJoCo's full-physics state of each world, (N, nstate); ``state_columns`` its
            columns of the observation's first entries (joint angles and rates, root quaternion
            and angular velocity).
        q: the configurations, (N, 7+n) (root position, m, quaternion x, y, z, w, joints).
        planned_z: the plan's torso z axis at each step's end, world, (N, 3).
        resetting: the environments reset in this step (no fall).
        fall: the fall criterion: floor height, lowest torso height above it (m), largest tilt (rad).
        zmp: the measured ZMP, world, m, (N, 3) (NaN: airborne); ``zmp_desired`` the plan's.
        cog, cog_desired: the measured and the planned COG, world, m, (N, 3).
        normal_force: the contact patches' normal forces, N, (N, k); ``weight`` the robot's, N.
        phase: the motion's phase at each step's end, (N,).
        action: the clipped actions, (N, n_a).
        reward_weights: healthy reward, ZMP cost weight, ZMP error cap (m), COG cost weight,
            action cost weight.
        fallen: out, (N,).
        terms: out, the reward terms alive, ZMP, COG, action, (4, N).
        reward: out, their sum, (N,).
        obs: out, the observations, (N, n_obs) float32.

    :func:`~h5gym.sim.playback.FallCriterion.fallen`'s and the observation's arithmetic bit for
    bit; the ZMP's and the COG's horizontal errors are √(dx² + dy²), which differs from
    ``math.hypot`` (CPython's own algorithm) in the last bit.
    """
    floor, min_height, max_tilt = fall[0], fall[1], fall[2]
    healthy, w_zmp, cap, w_cog, w_ctrl = (
        reward_weights[0],
        reward_weights[1],
        reward_weights[2],
        reward_weights[3],
        reward_weights[4],
    )
    n_state = len(state_columns)
    n_force = normal_force.shape[1]
    for i in range(state.shape[0]):
        x, y, z, w = q[i, 3], q[i, 4], q[i, 5], q[i, 6]
        s = 2.0 / (x * x + y * y + z * z + w * w)
        b = planned_z[i]
        cos = s * (x * z + w * y) * b[0] + s * (y * z - w * x) * b[1] + (1.0 - s * (x * x + y * y)) * b[2]
        down = False
        if not resetting[i]:
            down = q[i, 2] - floor < min_height or math.acos(max(-1.0, min(1.0, cos))) > max_tilt
        fallen[i] = down
        airborne = math.isnan(zmp[i, 0])
        if airborne:
            zmp_error = math.inf
        else:
            dx, dy = zmp[i, 0] - zmp_desired[i, 0], zmp[i, 1] - zmp_desired[i, 1]
            zmp_error = math.sqrt(dx * dx + dy * dy)
        dx, dy = cog[i, 0] - cog_desired[i, 0], cog[i, 1] - cog_desired[i, 1]
        cog_error = math.sqrt(dx * dx + dy * dy)
        squares = 0.0
        for j in range(action.shape[1]):  # Python's left-to-right sum
            squares += action[i, j] * action[i, j]
        terms[0, i] = 0.0 if down else healthy
        terms[1, i] = -w_zmp * min(zmp_error, cap)
        terms[2, i] = -w_cog * cog_error
        terms[3, i] = -w_ctrl * squares
        reward[i] = terms[0, i] + terms[1, i] + terms[2, i] + terms[3, i]
        for j in range(n_state):
            obs[i, j] = state[i, state_columns[j]]
        tx, ty = q[i, 0], q[i, 1]
        obs[i, n_state] = 0.0 if airborne else zmp[i, 0] - tx
        obs[i, n_state + 1] = 0.0 if airborne else zmp[i, 1] - ty
        obs[i, n_state + 2] = zmp_desired[i, 0] - tx
        obs[i, n_state + 3] = zmp_desired[i, 1] - ty
        for j in range(n_force):
            obs[i, n_state + 4 + j] = normal_force[i, j] / weight
        obs[i, n_state + 4 + n_force] = phase[i]


@njit(cache=True)
def contact_sensing(
    sensordata: np.ndarray,
    robot: np.ndarray,
    patches: np.ndarray,
    floor_height: float,
    threshold: float,
    total_force: np.ndarray,
    total_moment: np.ndarray,
    normal_force: np.ndarray,
    zmp: np.ndarray,
) -> None:
    """:meth:`MujocoBatch.sensing <h5gym.sim.mujoco_vec.MujocoBatch.sensing>` of N worlds, bit for
    bit: their net contact wrench, the patches' normal forces and the ZMP on the floor.

    Args:
        sensordata: each world's sensor readings, (N, nsensordata).
        robot: the columns of the robot's net contact sensor: found, force (3), torque (3),
            centroid (3), (10,).
        patches: per contact patch the columns of its net force (3), torque (3), centroid (3),
            frame origin (3) and normal (3), (k, 15).
        floor_height: m; ``threshold``: the least pressing force of a ZMP, N.
        total_force, total_moment: out, the robot's net contact force, N, and its moment about the
            world origin, N·m, world, (N, 3).
        normal_force: out, each patch's force along its normal, N, (N, k).
        zmp: out, the ZMP on the floor, world, m, (N, 3) (NaN under the threshold).
    """
    f0, t0, c0 = robot[1], robot[4], robot[7]
    h = floor_height
    for i in range(sensordata.shape[0]):
        s = sensordata[i]
        found = s[robot[0]] != 0
        for r in range(3):  # what the robot exerts: -F, and M_O = c x (-F) - T
            total_force[i, r] = -s[f0 + r]
            u, v = (r + 1) % 3, (r + 2) % 3
            moment = s[c0 + v] * s[f0 + u] - s[c0 + u] * s[f0 + v] - s[t0 + r]
            total_moment[i, r] = moment if found else 0.0
        for p in range(patches.shape[0]):
            col = patches[p]
            normal_force[i, p] = -(s[col[12]] * s[col[0]] + s[col[13]] * s[col[1]] + s[col[14]] * s[col[2]])
        fz = total_force[i, 2]
        if fz >= threshold:
            zmp[i, 0] = (h * total_force[i, 0] - total_moment[i, 1]) / fz
            zmp[i, 1] = (total_moment[i, 0] + h * total_force[i, 1]) / fz
            zmp[i, 2] = h
        else:
            zmp[i, 0] = zmp[i, 1] = zmp[i, 2] = math.nan


@njit(cache=True)
def torso_compliance(
    restart: np.ndarray,
    zmp: np.ndarray,
    zmp_desired: np.ndarray,
    cog: np.ndarray,
    cog_desired: np.ndarray,
    cog_velocity: np.ndarray,
    cog_velocity_desired: np.ndarray,
    cog_height: np.ndarray,
    k_cog: np.ndarray,
    gains: np.ndarray,
    dt: float,
    gravity: float,
    filtered: np.ndarray,
    offset: np.ndarray,
    rate: np.ndarray,
    command: np.ndarray,
) -> None:
    """:class:`~h5gym.controllers.torso_compliance.TorsoComplianceController` of N environments
    after their step, bit for bit: the ZMP filter, the inverted pendulum's ZMP command and the
    tracker's next torso offset.

    Args:
        restart: the environments whose episode starts at this step (the controller's ``reset``:
            offset and rate zeroed, the filter started at the measured ZMP, the desired one if
            airborne), (N,).
        zmp, zmp_desired, cog, cog_desired, cog_velocity, cog_velocity_desired: the step's
            ``info`` entries of those names, world, m and m/s, (N, 3) (the ZMP NaN: airborne).
        cog_height: the plan's COG height z_c, m, (N,); ``k_cog``: the plan's Δtorso/Δcog, (N, 2).
        gains: k_zmp, k_p, k_d, zmp_filter_s, leak_rad_s, leak_damping, max_offset_m.
        dt: the control period Δt, s; ``gravity``: g, m/s².
        filtered, offset, rate: the state, in and out, (N, 2): p̄ (world, m), δ (m), δ̇ (m/s).
        command: out, the commanded ZMP p_cmd, world, m, (N, 2).
    """
    k_zmp, k_p, k_d, tau, w, zeta, bound = (
        gains[0],
        gains[1],
        gains[2],
        gains[3],
        gains[4],
        gains[5],
        gains[6],
    )
    for i in range(zmp.shape[0]):
        mx, my = zmp[i, 0], zmp[i, 1]
        measured = math.isfinite(mx) and math.isfinite(my)
        if restart[i]:  # ZmpTracker.reset
            offset[i, 0] = offset[i, 1] = 0.0
            rate[i, 0] = rate[i, 1] = 0.0
            if measured:
                filtered[i, 0], filtered[i, 1] = mx, my
            else:
                filtered[i, 0], filtered[i, 1] = zmp_desired[i, 0], zmp_desired[i, 1]
        if measured:  # ZmpTracker.filter
            alpha = dt / (tau + dt)
            zx, zy = filtered[i, 0], filtered[i, 1]
            filtered[i, 0], filtered[i, 1] = zx + alpha * (mx - zx), zy + alpha * (my - zy)
        omega0_sq = gravity / max(cog_height[i], 1e-3)
        for axis in range(2):  # the pendulum's command, then ZmpTracker.track
            command[i, axis] = (
                zmp_desired[i, axis]
                + k_p * (cog[i, axis] - cog_desired[i, axis])
                + k_d * (cog_velocity[i, axis] - cog_velocity_desired[i, axis])
            )
            error = command[i, axis] - filtered[i, axis]
            acc = (
                -k_zmp * k_cog[i, axis] * omega0_sq * error
                - 2.0 * zeta * w * rate[i, axis]
                - w * w * offset[i, axis]
            )
            r = rate[i, axis] + dt * acc
            x = offset[i, axis] + dt * r
            offset[i, axis] = min(max(x, -bound), bound)
            rate[i, axis] = 0.0 if offset[i, axis] != x else r


# --------------------------------------------------------------------------------------------------
# the single MuJoCo environment's compiled step (h5gym.envs.mujoco_step)

#: The float tables of the kernels, in the order of their rows of offsets (:func:`_pack`).
(
    T_Q_SERVO, T_V_PLAN, T_RAMP, T_KP, T_KD, T_IK_W_LO, T_IK_W_HI, T_IK_TORSO, T_IK_ROWS, T_IK_PLANNED,
    T_IK_LENGTHS, T_IK_BEND, T_IK_LOW, T_IK_HIGH, T_TIME, T_PLAN_ROWS, T_PLANNED_QUAT, T_CONTACT_POS,
    T_CONTACT_ROT, T_PATCH_SIZE, T_SUPPORT_NORMAL, T_PARAMS, T_COG_ROTATION, T_COG_TRANSLATION, T_COG_AXIS,
    T_COG_MASS, T_COG_LEVER, T_TORSO_ROTATION, T_ROOTS, T_HIPS,
) = range(30)  # fmt: skip
N_FLOAT_TABLES = 30
#: The int tables (after the float tables' offsets and their own in the int array).
(
    I_HEADER, I_IK_LO, I_IK_ON_GRID, I_IK_COLUMNS, I_RESIDUAL, I_ROBOT_GEOM, I_PATCH_OF_GEOM, I_BODIES,
    I_Q_INDEX, I_V_INDEX, I_SLANTED, I_COG_PARENT, I_COG_KIND, I_COG_Q, I_COG_V,
) = range(15)  # fmt: skip
N_INT_TABLES = 15
#: The header's entries: sizes, then the mj_step call's addresses.
(
    H_STEPS, H_JOINTS, H_SAMPLES, H_LIMBS, H_PATCHES, H_SUB, H_LAST, H_ACTIONS, H_JOINT_START, H_COLUMNS,
    H_NQ, H_NV, H_MJ_STEP, H_MODEL, H_DATA, H_COLD_START, H_QPOS, H_QVEL, H_XPOS, H_XMAT, H_CTRL, H_WARMSTART,
    H_ROOT_FORCE, H_MJ_NQ, H_MJ_NV, H_NBODY, H_NU, H_SLICES,
) = range(28)  # fmt: skip
#: The float parameters (T_PARAMS).
(
    P_SCALE, P_RESIDUAL_RAD, P_CONTROL_HZ, P_DT, P_FLOOR, P_MIN_HEIGHT, P_MAX_TILT, P_WEIGHT, P_PLAN_DT,
    P_HEALTHY, P_W_ZMP, P_ZMP_CAP, P_W_CTRL, P_THRESHOLD, P_W_COG,
) = range(15)  # fmt: skip
#: The work array's parts: the joint correction, the torso offset and tilt applied, the
#: compensation, then the clipped action.
W_OFFSET, W_TILT, W_COMPENSATION = 0, 2, 4
#: Status of :func:`control_step`.
OK, NON_FINITE = 0, 1
#: ``info``'s array (:func:`observe_step`): ZMP measured, on the floor, desired; COG desired and its
#: velocity; k_cog; torso position and desired; offset, tilt, compensation; the COG and its
#: velocity; the torso compliance's p̄, p_cmd and next offset, and that offset again (the
#: environment's next compensation; all written where the kernel runs the law); then per patch:
#: normal force, centre of pressure, planned position, planned rotation.
(
    B_ZMP, B_ZMP_FLOOR, B_ZMP_DESIRED, B_COG_DESIRED, B_COG_VELOCITY_DESIRED, B_K_COG, B_TORSO,
    B_TORSO_DESIRED, B_OFFSET, B_TILT, B_COMPENSATION, B_COG, B_COG_VELOCITY, B_ZMP_FILTERED, B_ZMP_COMMAND,
    B_COMPENSATION_NEXT, B_NEXT_OFFSET, B_PATCHES,
) = (0, 3, 6, 9, 12, 15, 17, 20, 23, 25, 27, 29, 32, 35, 37, 39, 41, 43)  # fmt: skip
#: The torso compliance's block at the end of :func:`observe_step`'s ``work`` (N_LAW entries): 1.0
#: where the kernel runs the law, its gains (:func:`torso_compliance`'s seven), Δt (s), g (m/s²),
#: then its state p̄ (world, m), δ (m), δ̇ (m/s), two each.
L_ACTIVE, L_GAINS, L_DT, L_GRAVITY, L_FILTERED, L_OFFSET, L_RATE, N_LAW = 0, 1, 8, 9, 10, 12, 14, 16


# --------------------------------------------------------------------------------------------------
# the kernels


def _call_pointers_typing(typingctx: Any, address: Any, first: Any, second: Any) -> Any:
    """Call the C function ``void f(void *, void *)`` at ``address`` with two pointers (ints)."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        pointer = ir.IntType(8).as_pointer()
        function = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [pointer, pointer]).as_pointer())
        builder.call(function, [builder.inttoptr(args[1], pointer), builder.inttoptr(args[2], pointer)])
        return context.get_dummy_value()

    return sig, codegen


#: Compiled code's call of a C function by its address (numba's intrinsic).
_call_pointers: Any = intrinsic(_call_pointers_typing)


@njit(cache=True)
def _floats(tables: np.ndarray, ints: np.ndarray, which: int) -> np.ndarray:
    """Float table ``which`` of the packed ``tables`` (:func:`_pack`; its offsets open ``ints``)."""
    return tables[ints[which] : ints[which + 1]]


@njit(cache=True)
def _ints(ints: np.ndarray, which: int) -> np.ndarray:
    """Int table ``which`` of the packed ``ints`` (:func:`_pack`)."""
    base = N_FLOAT_TABLES + 1 + which
    return ints[ints[base] : ints[base + 1]]


def _float_pointer_typing(typingctx: Any, address: Any) -> Any:
    """The address (an int) as a pointer to float64, for ``numba.carray``."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


#: Compiled code's float64 pointer at an address (numba's intrinsic), for ``numba.carray``.
_float_pointer: Any = intrinsic(_float_pointer_typing)


@njit(cache=True)
def _hypot(a: float, b: float) -> float:
    """CPython 3.11's ``math.hypot(a, b)`` (Modules/mathmodule.c ``vector_norm``: the sum of the
    scaled squares in double-double, a square root and one correction), bit for bit."""
    x0, x1 = abs(a), abs(b)
    largest = 0.0
    if x0 > largest:
        largest = x0
    if x1 > largest:
        largest = x1
    if math.isinf(largest):
        return largest
    if math.isnan(x0) or math.isnan(x1):
        return math.nan
    if largest == 0.0:
        return largest
    _, exponent = math.frexp(largest)
    if exponent < -1023:  # subnormal: brought up into the normal range first
        tiny = 2.2250738585072014e-308
        return tiny * _vector_norm(x0 / tiny, x1 / tiny, largest / tiny)
    return _vector_norm(x0, x1, largest)


@njit(cache=True)
def _vector_norm(x0: float, x1: float, largest: float) -> float:
    """CPython 3.11's ``vector_norm`` of two finite magnitudes, the larger ``largest`` > 0."""
    _, exponent = math.frexp(largest)
    scale = math.ldexp(1.0, -exponent)
    split = 134217729.0  # 2^27 + 1
    total, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    for x in (x0 * scale, x1 * scale):
        t = x * split
        hi = t - (t - x)
        lo = x - hi
        y = hi * hi
        old = total
        total += y
        frac1 += (old - total) + y
        y = 2.0 * hi * lo
        old = total
        total += y
        frac2 += (old - total) + y
        frac3 += lo * lo
    h = math.sqrt(total - 1.0 + (frac1 + frac2 + frac3))
    t = h * split
    hi = t - (t - h)
    lo = h - hi
    y = -hi * hi
    old = total
    total += y
    frac1 += (old - total) + y
    y = -2.0 * hi * lo
    old = total
    total += y
    frac2 += (old - total) + y
    y = -lo * lo
    old = total
    total += y
    frac3 += (old - total) + y
    y = total - 1.0 + (frac1 + frac2 + frac3)
    return (h + y / (2.0 * h)) / scale


@njit(cache=True)
def _floor_margin(x: float, y: float, corners: np.ndarray, count: int, degenerate_m: float) -> float:
    """:func:`~h5gym.dynamics.scalar.floor_margin` of the ZMP (x, y) over the first ``count``
    corners (x, y, …) of ``corners``: the same hull (the sorted distinct points, Andrew's
    monotone chain) and the same edge distances, the same floats."""
    pts = np.empty((count, 2))
    n = 0
    for i in range(count):  # sorted({...}): distinct points in lexicographic order
        px, py = corners[i, 0], corners[i, 1]
        duplicate = False
        for j in range(n):
            if pts[j, 0] == px and pts[j, 1] == py:
                duplicate = True
                break
        if duplicate:
            continue
        j = n
        while j > 0 and (pts[j - 1, 0] > px or (pts[j - 1, 0] == px and pts[j - 1, 1] > py)):
            pts[j, 0], pts[j, 1] = pts[j - 1, 0], pts[j - 1, 1]
            j -= 1
        pts[j, 0], pts[j, 1] = px, py
        n += 1
    hull = np.empty((2 * n + 2, 2))
    size = 0
    if n < 3:
        for i in range(n):
            hull[i, 0], hull[i, 1] = pts[i, 0], pts[i, 1]
        size = n
    else:
        for direction in range(2):
            start = size
            for step in range(n):
                k = step if direction == 0 else n - 1 - step
                q0, q1 = pts[k, 0], pts[k, 1]
                while size >= start + 2:
                    o0, o1 = hull[size - 2, 0], hull[size - 2, 1]
                    a0, a1 = hull[size - 1, 0], hull[size - 1, 1]
                    turn = (a0 - o0) * (q1 - o1) - (a1 - o1) * (q0 - o0)
                    if turn > 0.0 and turn > degenerate_m * _hypot(q0 - o0, q1 - o1):
                        break
                    size -= 1
                hull[size, 0], hull[size, 1] = q0, q1
                size += 1
            size -= 1
        if size == 0:  # hull or pts[:1]
            hull[0, 0], hull[0, 1] = pts[0, 0], pts[0, 1]
            size = 1
    if size == 0:
        return -math.inf
    edges = size if size > 1 else 0
    if size >= 3:
        inside = math.inf
        for e in range(edges):
            a0, a1 = hull[e, 0], hull[e, 1]
            b0, b1 = hull[(e + 1) % size, 0], hull[(e + 1) % size, 1]
            e0, e1 = b0 - a0, b1 - a1
            d = (e0 * (y - a1) - e1 * (x - a0)) / _hypot(e0, e1)
            if d < inside:  # min(inside, d)
                inside = d
        if inside > 0.0:
            return inside
    distance = _hypot(x - hull[0, 0], y - hull[0, 1])
    for e in range(edges):
        a0, a1 = hull[e, 0], hull[e, 1]
        b0, b1 = hull[(e + 1) % size, 0], hull[(e + 1) % size, 1]
        e0, e1 = b0 - a0, b1 - a1
        s = ((x - a0) * e0 + (y - a1) * e1) / (e0 * e0 + e1 * e1)
        s = 0.0 if s < 0.0 else s  # max(s, 0.0): s unless 0.0 > s
        s = 1.0 if s > 1.0 else s  # min(s, 1.0)
        d = _hypot(x - a0 - s * e0, y - a1 - s * e1)
        if d < distance:
            distance = d
    return -distance


@njit(cache=True)
def control_step(
    tables: np.ndarray,
    ints: np.ndarray,
    work: np.ndarray,
    action: np.ndarray,
    compensation: np.ndarray,
    tilt: np.ndarray,
    about_hips: bool,
    feet: np.ndarray,
    adjusted: bool,
    k: int,
    push_force: np.ndarray,
    push_steps: int,
    time_s: float,
) -> tuple[int, bool, int, int, float]:
    """One control step's action, IK, servo controls and physics (:meth:`H5MotionEnv.step
    <h5gym.envs.h5_motion.H5MotionEnv.step>` up to ``world.run``, and ``MujocoWorld.run``).

    ``work`` holds the offset (2), tilt (2) and compensation (2) applied, the clipped action and
    the joint correction (n) of the last step; updated here. ``tilt``: the torso tilt (pitch,
    roll, rad), turned about the hips' midpoint where ``about_hips`` (else the torso origin; the
    IK's rows tilted in the kernel: the Python path's to rounding). ``feet``: per IK limb its foot
    adjustment (:func:`limb_ik_blend`'s rows, (L, 6)), ``adjusted``: whether the controller
    adjusts any end effector (the IK solved even at a zero offset). ``k``: the control step; the push
    (``push_force``, N, for ``push_steps`` more physics steps) goes on the root's ``xfrc_applied``
    force; ``time_s``: the world's time, s. MuJoCo's ``ctrl``, ``xfrc_applied`` and
    ``qacc_warmstart`` are written at their addresses (the header's: the data's buffers stay put).

    Returns:
        the status (OK; NON_FINITE: a NaN or infinite action, nothing done), whether the IK
        failed, the physics steps taken, the push's steps spent, and the world's time after them, s.
    """
    head = _ints(ints, I_HEADER)
    n, sub, last, n_actions = head[H_JOINTS], head[H_SUB], head[H_LAST], head[H_ACTIONS]
    params = _floats(tables, ints, T_PARAMS)
    for j in range(n_actions):
        if not math.isfinite(action[j]):
            return NON_FINITE, False, 0, 0, time_s
    clipped = work[6 : 6 + n_actions]
    correction = work[6 + n_actions : 6 + n_actions + n]
    for j in range(n_actions):
        x = float(action[j])
        clipped[j] = -1.0 if x < -1.0 else 1.0 if x > 1.0 else x
    scale = params[P_SCALE]
    dx = clipped[0] * scale + compensation[0]
    dy = clipped[1] * scale + compensation[1]
    start = k * sub
    end = min(start + sub, last)
    steps = end - start
    target = np.empty((1, n))
    failed = np.zeros(1, dtype=np.bool_)
    offset = np.empty((1, 2))
    offset[0, 0], offset[0, 1] = dx, dy
    where = np.empty(1, dtype=np.int64)
    where[0] = end
    footed = np.empty(1, dtype=np.bool_)
    footed[0] = adjusted
    n_limbs, n_samples = head[H_LIMBS], head[H_SAMPLES]
    limb_ik_blend(
        where, offset,
        _ints(ints, I_IK_LO), _ints(ints, I_IK_ON_GRID),
        _floats(tables, ints, T_IK_W_LO), _floats(tables, ints, T_IK_W_HI),
        _floats(tables, ints, T_IK_TORSO).reshape((n_samples, 3)),
        _floats(tables, ints, T_IK_ROWS).reshape((n_limbs, n_samples, 21)),
        _floats(tables, ints, T_IK_PLANNED).reshape((n_limbs, n_samples, 6)),
        _ints(ints, I_IK_COLUMNS).reshape((n_limbs, 6)),
        _floats(tables, ints, T_IK_LENGTHS).reshape((n_limbs, 2)),
        _floats(tables, ints, T_IK_BEND),
        _floats(tables, ints, T_IK_LOW).reshape((n_limbs, 6)),
        _floats(tables, ints, T_IK_HIGH).reshape((n_limbs, 6)),
        feet.reshape((1, n_limbs, 6)), footed, target, failed, tilt.reshape((1, 2)),
        np.full(1, about_hips), _floats(tables, ints, T_TORSO_ROTATION).reshape((n_samples, 3, 3)),
        _floats(tables, ints, T_ROOTS).reshape((n_limbs, n_samples, 3)),
        _floats(tables, ints, T_HIPS).reshape((n_samples, 3)),
    )  # fmt: skip
    if failed[0]:  # the last reachable correction, offset and tilt are kept
        for j in range(n):
            target[0, j] = correction[j]
    else:
        work[W_OFFSET], work[W_OFFSET + 1] = dx, dy
        work[W_TILT], work[W_TILT + 1] = tilt[0], tilt[1]
    work[W_COMPENSATION], work[W_COMPENSATION + 1] = compensation[0], compensation[1]
    residual = _ints(ints, I_RESIDUAL)
    joint_start, residual_rad = head[H_JOINT_START], params[P_RESIDUAL_RAD]
    for c in range(len(residual)):
        target[0, residual[c]] = target[0, residual[c]] + clipped[joint_start + c] * residual_rad
    ramp = _floats(tables, ints, T_RAMP)
    if steps != sub:
        ramp = np.empty(steps)
        for s in range(steps):
            ramp[s] = s / steps
    controls = np.empty((1, steps, n))
    first = np.empty(1, dtype=np.int64)
    first[0] = start
    n_steps = head[H_STEPS]
    servo_controls(
        _floats(tables, ints, T_Q_SERVO).reshape((n_steps, n)),
        _floats(tables, ints, T_V_PLAN).reshape((n_steps, n)),
        first, ramp, correction.reshape((1, n)), target,
        _floats(tables, ints, T_KP), _floats(tables, ints, T_KD), params[P_CONTROL_HZ], controls,
    )  # fmt: skip
    for j in range(n):
        correction[j] = target[0, j]
    # MujocoWorld.run: the push on the root for its first steps, the solver's cold start.
    ctrl = carray(_float_pointer(head[H_CTRL]), head[H_NU])
    root_force = carray(_float_pointer(head[H_ROOT_FORCE]), 3)
    warmstart = carray(_float_pointer(head[H_WARMSTART]), head[H_MJ_NV])
    pushed = min(push_steps, steps)
    if pushed:
        for j in range(3):
            root_force[j] = push_force[j]
    if head[H_COLD_START]:
        for j in range(len(warmstart)):
            warmstart[j] = 0.0
    dt = params[P_DT]
    for s in range(steps):
        if s == pushed:
            for j in range(3):
                root_force[j] = 0.0
        for j in range(n):
            ctrl[j] = controls[0, s, j]
        _call_pointers(head[H_MJ_STEP], head[H_MODEL], head[H_DATA])
        time_s += dt
    return OK, failed[0], steps, pushed, time_s


@njit(cache=True)
def observe_step(
    tables: np.ndarray,
    ints: np.ndarray,
    work: np.ndarray,
    geom: np.ndarray,
    frame: np.ndarray,
    point: np.ndarray,
    efc_address: np.ndarray,
    efc_force: np.ndarray,
    s: int,
    test_fall: bool,
    obs: np.ndarray,
    info: np.ndarray,
) -> tuple[bool, float, float, float, float, float, float, float, int]:
    """The state, sensing, plan, whole-body COG, fall test, observation and reward after a step
    at physics step ``s`` (:meth:`H5MotionEnv._observe <h5gym.envs.h5_motion.H5MotionEnv._observe>`,
    ``MujocoWorld.state`` and ``sensing``), no noise.

    Writes q (7+n) and v (6+n, Pinocchio's convention: the root's linear velocity in its own
    frame), the root's rotation (9, rows) and MuJoCo's linear velocity of the root (3, world)
    after the clipped action and the joint correction in ``work``, the observation into ``obs``
    (float32) and ``info``'s arrays into ``info`` (the B_* layout). Where the torso compliance's
    block that follows them in ``work`` is active (the L_* layout), runs its law
    (:func:`torso_compliance`: the next offset and the law's ``info`` entries; its state
    updated). The COG and its velocity (world, m and m/s) are :func:`center_of_mass`'s, not
    Pinocchio's ``centerOfMass`` (the same to rounding); every other output repeats the Python
    path's floating-point operations. ``test_fall``: False after a reset (no fall test).

    Returns:
        fallen, the support margin (m), the reward's alive, ZMP, COG and action terms and their
        sum, the plan's COG height (m) and the plan's sample nearest the step.
    """
    head = _ints(ints, I_HEADER)
    params = _floats(tables, ints, T_PARAMS)
    n, k_patches, n_cols = head[H_JOINTS], head[H_PATCHES], head[H_COLUMNS]
    nq, nv = head[H_NQ], head[H_NV]
    state = work[6 + head[H_ACTIONS] + n :]
    qpos, qvel = (
        carray(_float_pointer(head[H_QPOS]), head[H_MJ_NQ]),
        carray(_float_pointer(head[H_QVEL]), head[H_MJ_NV]),
    )
    xpos = carray(_float_pointer(head[H_XPOS]), (head[H_NBODY], 3))
    xmat = carray(_float_pointer(head[H_XMAT]), (head[H_NBODY], 9))
    q_index, v_index = _ints(ints, I_Q_INDEX), _ints(ints, I_V_INDEX)
    for j in range(nq):
        state[j] = qpos[q_index[j]]
    for j in range(nv):
        state[nq + j] = qvel[v_index[j]]
    v_world = state[nq + nv + 9 : nq + nv + 12]  # MuJoCo's linear velocity of the root, world
    for j in range(3):
        v_world[j] = qvel[v_index[j]]
    q, v = state[:nq], state[nq : nq + nv]
    x, y, z, w = q[3], q[4], q[5], q[6]  # _rotation_rows
    rot = state[nq + nv : nq + nv + 9]
    rot[0], rot[1], rot[2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    rot[3], rot[4], rot[5] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    rot[6], rot[7], rot[8] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    # The whole-body COG and its velocity (center_of_mass takes the root's linear velocity in the
    # world frame, as MuJoCo gives it), then that velocity turned into the root frame: Rᵀ v.
    n_cog = len(_ints(ints, I_COG_PARENT))
    center_of_mass(
        q.reshape((1, nq)), v.reshape((1, nv)), _ints(ints, I_COG_PARENT), _ints(ints, I_COG_KIND),
        _ints(ints, I_COG_Q), _ints(ints, I_COG_V),
        _floats(tables, ints, T_COG_ROTATION).reshape((n_cog, 3, 3)),
        _floats(tables, ints, T_COG_TRANSLATION).reshape((n_cog, 3)),
        _floats(tables, ints, T_COG_AXIS).reshape((n_cog, 3)), _floats(tables, ints, T_COG_MASS),
        _floats(tables, ints, T_COG_LEVER).reshape((n_cog, 3)),
        info[B_COG : B_COG + 3].reshape((1, 3)), info[B_COG_VELOCITY : B_COG_VELOCITY + 3].reshape((1, 3)),
    )  # fmt: skip
    for j in range(3):
        v[j] = rot[j] * v_world[0] + rot[3 + j] * v_world[1] + rot[6 + j] * v_world[2]
    # MujocoWorld._robot_contacts and sense_contacts: the same floats in the same order.
    robot_geom, patch_of = _ints(ints, I_ROBOT_GEOM), _ints(ints, I_PATCH_OF_GEOM)
    bodies = _ints(ints, I_BODIES)
    size = _floats(tables, ints, T_PATCH_SIZE).reshape((k_patches, 2))
    normal = np.zeros(k_patches)
    weighted = np.zeros((k_patches, 3))
    touched = np.zeros(k_patches, dtype=np.bool_)
    fx = fy = fz = mx = my = mz = 0.0
    for i in range(geom.shape[0]):
        g1, g2 = geom[i, 0], geom[i, 1]
        first_robot = robot_geom[g1] != 0
        if first_robot == (robot_geom[g2] != 0):
            continue
        address = efc_address[i]
        if address < 0:
            c_n = c_a = c_b = 0.0
        else:
            c_n, c_a, c_b = efc_force[address], efc_force[address + 1], efc_force[address + 2]
        sign = -1.0 if first_robot else 1.0
        fr = frame[i]
        f0 = sign * (c_n * fr[0] + c_a * fr[3] + c_b * fr[6])
        f1 = sign * (c_n * fr[1] + c_a * fr[4] + c_b * fr[7])
        f2 = sign * (c_n * fr[2] + c_a * fr[5] + c_b * fr[8])
        patch = patch_of[g1 if first_robot else g2]
        px, py, pz = point[i, 0], point[i, 1], point[i, 2]
        fx, fy, fz = fx + f0, fy + f1, fz + f2
        mx, my, mz = mx + py * f2 - pz * f1, my + pz * f0 - px * f2, mz + px * f1 - py * f0
        if patch < 0:
            continue
        touched[patch] = True
        r = xmat[bodies[patch]]
        pressure = r[2] * f0 + r[5] * f1 + r[8] * f2
        normal[patch] += pressure
        weighted[patch, 0] += pressure * px
        weighted[patch, 1] += pressure * py
        weighted[patch, 2] += pressure * pz
    threshold = params[P_THRESHOLD]
    corners = np.empty((4 * k_patches, 2))
    n_corners = 0
    base = B_PATCHES + k_patches
    for i in range(k_patches):
        info[B_PATCHES + i] = normal[i]
        for j in range(3):
            info[base + 3 * i + j] = 0.0  # the centre of pressure of an unloaded patch: zeros
        if normal[i] >= threshold and touched[i]:
            for j in range(3):
                info[base + 3 * i + j] = weighted[i, j] / normal[i]
            o, r = xpos[bodies[i]], xmat[bodies[i]]
            hx, hy = 0.5 * size[i, 0], 0.5 * size[i, 1]
            for cx, cy in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)):
                corners[n_corners, 0] = o[0] + r[0] * cx + r[1] * cy
                corners[n_corners, 1] = o[1] + r[3] * cx + r[4] * cy
                n_corners += 1
    h = params[P_FLOOR]
    nan = math.nan
    # plane_zmp_sample on the floor, written out
    floor = ((h * fx - my) / fz, (mx + h * fy) / fz, h) if fz >= threshold else (nan, nan, nan)
    # The plan's row at this step, interpolated in floats.
    t_phys = _floats(tables, ints, T_TIME)
    f = t_phys[s] / params[P_PLAN_DT]
    i0 = min(int(f), head[H_SAMPLES] - 2)
    frac = f - i0
    keep = 1.0 - frac
    rows = _floats(tables, ints, T_PLAN_ROWS).reshape((head[H_SAMPLES], n_cols))
    row = np.empty(n_cols)
    for j in range(n_cols):
        row[j] = keep * rows[i0, j] + frac * rows[i0 + 1, j]
    nearest = i0 + 1 if frac > 0.5 else i0
    slices = head[
        H_SLICES : H_SLICES + 12
    ]  # (start, end) of the ZMP, COG, COG velocity, torso, k_cog, height
    for j in range(3):
        info[B_ZMP_DESIRED + j] = row[slices[0] + j]
        info[B_COG_DESIRED + j] = row[slices[2] + j]
        info[B_COG_VELOCITY_DESIRED + j] = row[slices[4] + j]
        info[B_TORSO_DESIRED + j] = row[slices[6] + j]
    info[B_K_COG], info[B_K_COG + 1] = row[slices[8]], row[slices[8] + 1]
    cog_height = row[slices[10]]
    zd0, zd1 = row[slices[0]], row[slices[0] + 1]
    if _ints(ints, I_SLANTED)[nearest]:  # plane_zmp_sample on the desired ZMP's plane
        normals = _floats(tables, ints, T_SUPPORT_NORMAL).reshape((head[H_SAMPLES], 3))
        px, py, pz = zd0, zd1, row[slices[0] + 2]
        n0, n1, n2 = normals[nearest, 0], normals[nearest, 1], normals[nearest, 2]
        pressing = n0 * fx + n1 * fy + n2 * fz
        if pressing < threshold:
            zmp = (nan, nan, nan)
        else:
            m0 = mx - (py * fz - pz * fy)
            m1 = my - (pz * fx - px * fz)
            m2 = mz - (px * fy - py * fx)
            zmp = (
                px + (n1 * m2 - n2 * m1) / pressing,
                py + (n2 * m0 - n0 * m2) / pressing,
                pz + (n0 * m1 - n1 * m0) / pressing,
            )
        for j in range(3):
            info[B_ZMP + j] = zmp[j]
            info[B_ZMP_FLOOR + j] = floor[j] + (zmp[j] - zmp[j])
    else:
        zmp = floor
        for j in range(3):
            info[B_ZMP + j] = zmp[j]
            info[B_ZMP_FLOOR + j] = zmp[j]
    # The fall test (FallCriterion.fallen with the plan's torso orientation).
    fallen = False
    if test_fall:
        low = q[2] - params[P_FLOOR] < params[P_MIN_HEIGHT]
        quat = _floats(tables, ints, T_PLANNED_QUAT).reshape((head[H_STEPS], 4))
        a0, a1, a2 = _z_axis(q[3], q[4], q[5], q[6])
        b0, b1, b2 = _z_axis(quat[s, 0], quat[s, 1], quat[s, 2], quat[s, 3])
        cos = a0 * b0 + a1 * b1 + a2 * b2
        cos = cos if cos < 1.0 else 1.0  # min(1.0, cos)
        cos = cos if cos > -1.0 else -1.0  # max(-1.0, cos)
        fallen = low or math.acos(cos) > params[P_MAX_TILT]
    airborne = math.isnan(zmp[0])
    margin = -math.inf
    if n_corners and not math.isnan(floor[0]):
        margin = _floor_margin(floor[0], floor[1], corners, n_corners, 1e-9)
    # The reward's terms but the COG's (RewardWeights.terms).
    n_actions = head[H_ACTIONS]
    err = math.inf if math.isnan(zmp[0]) else _hypot(zmp[0] - zd0, zmp[1] - zd1)
    cap = params[P_ZMP_CAP]
    reward_alive = 0.0 if fallen else params[P_HEALTHY]
    reward_zmp = -params[P_W_ZMP] * (cap if cap < err else err)
    squares = 0.0
    for j in range(n_actions):
        a = work[6 + j]
        squares += a * a
    reward_action = -params[P_W_CTRL] * squares
    cog_error = _hypot(info[B_COG] - info[B_COG_DESIRED], info[B_COG + 1] - info[B_COG_DESIRED + 1])
    reward_cog = -params[P_W_COG] * cog_error
    reward = reward_alive + reward_zmp + reward_cog + reward_action
    # The observation, rounded to float32 once.
    t0, t1 = q[0], q[1]
    o = 0
    for j in range(7, nq):
        obs[o] = q[j]
        o += 1
    for j in range(6, nv):
        obs[o] = v[j]
        o += 1
    for j in range(3, 7):
        obs[o] = q[j]
        o += 1
    for j in range(3, 6):
        obs[o] = v[j]
        o += 1
    obs[o], obs[o + 1] = (0.0, 0.0) if airborne else (zmp[0] - t0, zmp[1] - t1)
    obs[o + 2], obs[o + 3] = zd0 - t0, zd1 - t1
    o += 4
    weight = params[P_WEIGHT]
    for i in range(k_patches):
        obs[o + i] = normal[i] / weight
    obs[o + k_patches] = t_phys[s] / t_phys[len(t_phys) - 1]
    for j in range(3):
        info[B_TORSO + j] = q[j]
    for j in range(6):
        info[B_OFFSET + j] = work[j]  # offset, tilt, compensation
    position = _floats(tables, ints, T_CONTACT_POS).reshape((head[H_SAMPLES], 3 * k_patches))
    rotation = _floats(tables, ints, T_CONTACT_ROT).reshape((head[H_SAMPLES], 9 * k_patches))
    base = B_PATCHES + 4 * k_patches
    for j in range(3 * k_patches):
        info[base + j] = position[nearest, j]
    base += 3 * k_patches
    for j in range(9 * k_patches):
        info[base + j] = rotation[nearest, j]
    law = state[nq + nv + 12 : nq + nv + 12 + N_LAW]
    if law[L_ACTIVE] != 0.0:
        one = np.empty(1)
        one[0] = cog_height
        command = info[B_ZMP_COMMAND : B_ZMP_COMMAND + 2].reshape((1, 2))
        torso_compliance(
            np.zeros(1, dtype=np.bool_), info[B_ZMP : B_ZMP + 3].reshape((1, 3)),
            info[B_ZMP_DESIRED : B_ZMP_DESIRED + 3].reshape((1, 3)), info[B_COG : B_COG + 3].reshape((1, 3)),
            info[B_COG_DESIRED : B_COG_DESIRED + 3].reshape((1, 3)),
            info[B_COG_VELOCITY : B_COG_VELOCITY + 3].reshape((1, 3)),
            info[B_COG_VELOCITY_DESIRED : B_COG_VELOCITY_DESIRED + 3].reshape((1, 3)), one,
            info[B_K_COG : B_K_COG + 2].reshape((1, 2)), law[L_GAINS : L_GAINS + 7], law[L_DT],
            law[L_GRAVITY], law[L_FILTERED : L_FILTERED + 2].reshape((1, 2)),
            law[L_OFFSET : L_OFFSET + 2].reshape((1, 2)), law[L_RATE : L_RATE + 2].reshape((1, 2)), command,
        )  # fmt: skip
        for j in range(2):
            info[B_ZMP_FILTERED + j] = law[L_FILTERED + j]
            info[B_COMPENSATION_NEXT + j] = info[B_NEXT_OFFSET + j] = law[L_OFFSET + j]
    return fallen, margin, reward_alive, reward_zmp, reward_cog, reward_action, reward, cog_height, nearest


@njit(cache=True)
def _z_axis(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """:func:`h5gym.sim.playback._z_axis`: the z axis of quaternion (x, y, z, w), normalised."""
    s = 2.0 / (x * x + y * y + z * z + w * w)
    return s * (x * z + w * y), s * (y * z - w * x), 1.0 - s * (x * x + y * y)
