"""Feed-forward joint torques of a planned motion: inverse dynamics with the contact wrench split.

A PD servo that tracks a plan must sag by τ / k_p to carry the body; adding the plan's own joint
torques removes that sag. World frame, z up; m, s, N, N·m.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence

import numpy as np
import pinocchio as pin

from h5gym.dynamics.blend import smoothstep
from h5gym.dynamics.kinematics import frame_poses, quaternion_to_rotation
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import acceleration, velocity

#: Distance regularising the split of the contact wrench between patches, m (see
#: :func:`feedforward_torques`).
SPLIT_EPS_M = 1e-4
#: Time over which a contact on a link (a seat patch, not a limb's end effector) takes up and gives up
#: its share of the plan's contact force where the schedule starts or ends its support, s.
LINK_FADE_S = 0.3


def _nearest_on_patch(
    point: np.ndarray, position: np.ndarray, rotation: np.ndarray, size: np.ndarray
) -> np.ndarray:
    """The point of a contact rectangle (frame pose, extents ``size``) nearest to ``point``, m, (3,)."""
    # ndarray.dot: the same BLAS products as @, with less of numpy's per-call cost.
    lx, ly, _ = rotation.T.dot(point - position).tolist()
    hx, hy = 0.5 * size[0], 0.5 * size[1]
    local = np.array([min(max(lx, -hx), hx), min(max(ly, -hy), hy), 0.0])  # np.clip's values
    return np.asarray(position + rotation.dot(local))


def contact_split(
    zmp: np.ndarray,
    positions: Sequence[np.ndarray],
    rotations: Sequence[np.ndarray],
    sizes: Sequence[np.ndarray],
) -> tuple[list[np.ndarray], np.ndarray]:
    """How the plan splits the contact force between loaded patches: each patch's point nearest to
    the ZMP (world, m, (3,) each) and its share of the force, ∝ 1 / (d_k + ``SPLIT_EPS_M``), d_k
    that point's distance to ``zmp`` (world, m, (3,)); the shares sum to 1.

    Args:
        zmp: the ZMP, m.
        positions, rotations, sizes: the loaded patches' frames (m, (3,); (3, 3)) and extents (m, (2,)).
    """
    point = [_nearest_on_patch(zmp, p, r, s) for p, r, s in zip(positions, rotations, sizes, strict=True)]
    # ‖c − p‖ as np.linalg.norm computes it (√ of the vector's dot with itself), without its checks.
    share = 1.0 / (np.array([math.sqrt(d.dot(d)) for d in (c - zmp for c in point)]) + SPLIT_EPS_M)
    share /= share.sum()
    return point, share


def link_fade(
    robot: Robot, contact_names: Sequence[str], contacts: np.ndarray, dt: float, faded: Collection[str] = ()
) -> np.ndarray:
    """Weights (T, k) in [0, 1] of the contacts' shares of the plan's force: 1 for a limb's contact
    not in ``faded``; for a contact on a link or in ``faded``, a C2 ramp over ``LINK_FADE_S`` from 0
    at the first sample of its support and to 0 at the last, where these lie inside the trajectory
    (not at its first or last sample).

    A sole or a palm stops supporting once the ZMP has left it, when the split already gives it
    almost nothing; a seat patch stops while the ZMP is still near it (the palms and the seat patches
    lie on the same seat top), so without the ramp its share would drop at once.
    """
    weight = np.ones(contacts.shape)
    ramp = max(LINK_FADE_S / dt, 1.0)
    n = len(contacts)
    for k, name in enumerate(contact_names):
        if robot.contacts[name].on_limb and name not in faded:
            continue
        on = contacts[:, k].astype(bool)
        for run in np.split(np.arange(n), np.flatnonzero(np.diff(on.astype(int))) + 1):
            if not on[run[0]]:
                continue
            i = np.arange(len(run), dtype=float)
            w = np.ones(len(run))
            if run[0] > 0:
                w *= smoothstep(i / ramp)
            if run[-1] < n - 1:
                w *= smoothstep((len(run) - 1.0 - i) / ramp)
            weight[run, k] = w
    return weight


def feedforward_torques(
    robot: Robot,
    q: np.ndarray,
    dt: float,
    contact_names: Sequence[str],
    contacts: np.ndarray,
    zmp: np.ndarray,
    faded: Collection[str] = (),
) -> np.ndarray:
    """Joint torques that realise the plan on the rigid model, N·m, (T, n) in ``robot.joint_names`` order.

    Inverse dynamics with the contact wrenches as external forces, τ = RNEA(q, q̇, q̈, f_ext)[6:]
    (q̇, q̈ by the 3-point differences of eq. 13). The total contact wrench the motion needs is the
    base wrench of RNEA without contacts; it is split between the contacts active at the sample by
    their distance d_k to the plan's multibody ZMP p (``zmp``): contact k carries the share
    w_k ∝ 1 / (d_k + ε) of the force (ε = ``SPLIT_EPS_M``), applied at its point nearest to p, and
    the same share of the remaining moment as a couple. On a single sole that is the whole wrench
    at the ZMP; in double support the share moves from sole to sole with the ZMP. A contact on a
    link (a seat patch), and a contact named in ``faded``, takes up and gives up its share over
    ``LINK_FADE_S`` (:func:`link_fade`),
    the others' shares growing in proportion. The split sums to the total wrench, so the base rows
    of τ vanish (to rounding).

    Played by a PD servo, these torques remove the static sag k_p (q* − q) = τ that a pure PD needs
    to carry the body, which otherwise tilts the robot by tenths of a degree in single support.
    """
    model = robot.model
    data = model.createData()
    rot = quaternion_to_rotation(q[:, 3:7])
    v = velocity(q, rot, dt)
    a = acceleration(q, rot, dt)
    patches = [robot.contacts[n] for n in contact_names]
    pos, frot = frame_poses(robot, q, [c.frame for c in patches])
    joint_of = [model.frames[robot.frame_id(c.frame)].parentJoint for c in patches]
    fade = link_fade(robot, contact_names, contacts, dt, faded)
    out = np.empty((len(q), model.nv - 6))
    for i in range(len(q)):
        pin.forwardKinematics(model, data, q[i])
        total = data.oMi[1].act(pin.Force(pin.rnea(model, data, q[i], v[i], a[i])[:6]))
        pin.forwardKinematics(model, data, q[i])  # rnea may leave data.oMi stale (docs/method.md)
        active = np.flatnonzero(contacts[i])
        point, share = contact_split(
            zmp[i],
            [pos[i, k] for k in active],
            [frot[i, k] for k in active],
            [patches[k].size for k in active],
        )
        if np.any(fade[i, active] < 1.0):
            share = share * fade[i, active]
            share /= share.sum()
        force = total.linear
        couple = total.angular - sum(np.cross(c, s * force) for c, s in zip(point, share, strict=True))
        fext = pin.StdVec_Force()
        fext.extend([pin.Force.Zero() for _ in range(model.njoints)])
        for k, c, s in zip(active, point, share, strict=True):
            world = pin.Force(s * force, np.cross(c, s * force) + s * couple)
            fext[joint_of[k]] = fext[joint_of[k]] + data.oMi[joint_of[k]].actInv(world)
        out[i] = pin.rnea(model, data, q[i], v[i], a[i], fext)[6:]
    return out
