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

Compiled at the first call and cached on disk (``cache=True``); the environment warms them up
at construction.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["center_of_mass", "limb_ik_blend", "servo_controls"]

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
    out: np.ndarray,
    failed: np.ndarray,
) -> None:
    """:meth:`TorsoOffsetIK.correction <h5gym.envs.actuation.TorsoOffsetIK.correction>` (no foot
    adjustments, no tilt) of M environments, bit for bit.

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
        out: the joint-angle changes, rad, (M, n), written here (zero where the offset is).
        failed: whether an end effector of each environment is out of reach, (M,) (its row of
            ``out`` left zero).
    """
    q = np.empty(6)
    change = np.empty(6)
    for i in range(len(steps)):
        s = steps[i]
        dx, dy = offset[i, 0], offset[i, 1]
        failed[i] = False
        for j in range(out.shape[1]):
            out[i, j] = 0.0
        if dx == 0.0 and dy == 0.0:  # not moved (either zero's sign): no change
            continue
        n_samples = 1 if on_grid[s] else 2
        for limb in range(rows.shape[0]):
            for j in range(6):
                change[j] = 0.0
            for k in range(n_samples):
                sample = first[s] + k
                w = 1.0 if n_samples == 1 else (w_first[s] if k == 0 else w_second[s])
                x, y, z = torso[sample, 0], torso[sample, 1], torso[sample, 2]
                if not _limb_ik(
                    rows[limb], sample, x + dx, y + dy, z, lengths[limb, 0], lengths[limb, 1],
                    bend[limb], low[limb], high[limb], q,
                ):  # fmt: skip
                    failed[i] = True
                    break
                for j in range(6):
                    change[j] += w * (q[j] - planned[limb, sample, j])
            if failed[i]:
                break
            for j in range(6):
                out[i, columns[limb, j]] = change[j]
        if failed[i]:
            for j in range(out.shape[1]):
                out[i, j] = 0.0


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
