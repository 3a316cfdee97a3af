"""Multibody ZMP of a whole-body trajectory (paper eqs. 5-7, 17-18), by Pinocchio.

The total contact wrench a motion needs follows from the centroidal dynamics of the free-flyer
model: with COG c, centroidal angular momentum L_G and total mass m,

    f = m (c̈ - g),        M_p0 = (c - p0) × f + dL_G/dt,

the contact force and its moment about a point p0 (g = (0, 0, -9.81) m/s²). The ZMP on the plane
through p0 with unit normal n is ``p = p0 + (n × M_p0) / (n · f)`` (docs/method.md, "Multibody ZMP");
on the floor this is the paper's eq. 7, on a slanted plane it is the enhanced ZMP of eqs. 17-18.

Time derivatives are the 3-point central differences of eq. 13 on the uniform grid Δt: c̈_i =
(c_{i+1} - 2 c_i + c_{i-1}) / Δt², dL/dt_i = (L_{i+1} - L_{i-1}) / (2 Δt); the end samples copy
their neighbour. The generator's tridiagonal system uses the same stencil, so the model it
linearises is the one measured here.

Frames and units: world frame, z up; m, s, kg, N, N·m.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
import pinocchio as pin

from h5gym.dynamics.kinematics import quaternion_to_rotation
from h5gym.dynamics.robot import Robot

#: Gravity acceleration, m/s² (pointing along -z).
GRAVITY = 9.81
_G = np.array([0.0, 0.0, -GRAVITY])
#: Samples per ``pin.rneaInParallel`` call of :class:`ZmpEvaluator` on one thread. On more threads
#: every sample is in one call: each call is an OpenMP parallel region whose end waits for the
#: slowest thread, which on a machine shared with other jobs may wait for a core.
RNEA_BATCH = 256


@dataclass(frozen=True)
class CentroidalTrajectory:
    """COG and centroidal angular momentum along a trajectory, with their time derivatives.

    Attributes:
        mass: total mass, kg.
        cog: COG in the world, m, (T, 3).
        cog_acc: COG acceleration, m/s², (T, 3) (3-point stencil of eq. 13).
        angular_momentum: centroidal angular momentum L_G, kg·m²/s, (T, 3).
        angular_momentum_rate: dL_G/dt, N·m, (T, 3).
    """

    mass: float
    cog: np.ndarray
    cog_acc: np.ndarray
    angular_momentum: np.ndarray
    angular_momentum_rate: np.ndarray

    @property
    def force(self) -> np.ndarray:
        """Total contact force f = m (c̈ - g), N, (T, 3)."""
        return self.mass * (self.cog_acc - _G)

    def moment(self, point: np.ndarray) -> np.ndarray:
        """Total contact moment about ``point`` (T, 3) or (3,), N·m, (T, 3)."""
        return _cross(self.cog - point, self.force) + self.angular_momentum_rate


def second_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """(x_{i+1} - 2 x_i + x_{i-1}) / Δt² along axis 0; the two end samples copy their neighbour."""
    return _second_difference(x, dt, np.empty_like(x))


def central_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """(x_{i+1} - x_{i-1}) / (2 Δt) along axis 0; one-sided differences at the ends."""
    return _central_difference(x, dt, np.empty_like(x))


def _second_difference(x: np.ndarray, dt: float, out: np.ndarray) -> np.ndarray:
    """:func:`second_difference` of ``x`` written into ``out`` (same shape, not overlapping ``x``)."""
    inner = out[1:-1]
    np.multiply(x[1:-1], 2.0, out=inner)
    np.subtract(x[2:], inner, out=inner)
    inner += x[:-2]
    inner /= dt * dt
    out[0], out[-1] = out[1], out[-2]
    return out


def _central_difference(x: np.ndarray, dt: float, out: np.ndarray) -> np.ndarray:
    """:func:`central_difference` of ``x`` written into ``out`` (same shape, not overlapping ``x``)."""
    inner = out[1:-1]
    np.subtract(x[2:], x[:-2], out=inner)
    inner /= 2.0 * dt
    head, tail = out[:1], out[-1:]
    np.subtract(x[1:2], x[:1], out=head)
    head /= dt
    np.subtract(x[-1:], x[-2:-1], out=tail)
    tail /= dt
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b along the last axis of size 3, broadcast: ``np.cross``'s arithmetic without its axis handling."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
        component = out[..., k]
        np.multiply(a[..., i], b[..., j], out=component)
        component -= a[..., j] * b[..., i]
    return out


def _skew_vee(m: np.ndarray) -> np.ndarray:
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], axis=-1
    )


def velocity(q: np.ndarray, root_rot: np.ndarray, dt: float) -> np.ndarray:
    """Generalized velocity (T, nv) of ``q`` (T, nq) by central differences.

    The free-flyer part is Pinocchio's: linear and angular velocity of the root in the root frame.

    Args:
        q: generalized positions (free-flyer convention), (T, nq).
        root_rot: root orientation matrices of ``q``, (T, 3, 3).
        dt: sample period Δt, s.
    """
    v = np.empty((len(q), q.shape[1] - 1))
    v[:, 6:] = central_difference(q[:, 7:], dt)
    v[:, :3] = np.einsum("tji,tj->ti", root_rot, central_difference(q[:, :3], dt))
    v[:, 3:6] = _skew_vee(np.einsum("tji,tjk->tik", root_rot, central_difference(root_rot, dt)))
    return v


def centroidal_trajectory(
    robot: Robot, q: np.ndarray, dt: float, root_rot: np.ndarray | None = None
) -> CentroidalTrajectory:
    """COG and centroidal angular momentum of ``q`` (T, nq) sampled every ``dt`` s.

    ``root_rot`` (T, 3, 3), the root orientations, may be passed when known to save the conversion.
    """
    model = robot.model
    data = model.createData()
    if root_rot is None:
        root_rot = quaternion_to_rotation(q[:, 3:7])
    v = velocity(q, root_rot, dt)
    momentum = np.empty((len(q), 6))  # (linear, angular) about the COG
    cog = np.empty((len(q), 3))
    com = data.com  # bound once: the binding hands out views of the same vectors
    for i in range(len(q)):
        momentum[i] = pin.computeCentroidalMomentum(model, data, q[i], v[i]).vector
        cog[i] = com[0]
    ang = momentum[:, 3:]
    mass = float(data.mass[0])
    return CentroidalTrajectory(
        mass=mass,
        cog=cog,
        cog_acc=second_difference(cog, dt),
        angular_momentum=ang,
        angular_momentum_rate=central_difference(ang, dt),
    )


def centroidal_of_states(robot: Robot, q: np.ndarray, v: np.ndarray, dt: float) -> CentroidalTrajectory:
    """COG and centroidal angular momentum of sampled states (a simulation's), with their rates.

    Unlike :func:`centroidal_trajectory` the velocities are given, and the rates are backward
    differences of the centroidal momentum h_k = (m ċ_k, L_G,k) of (q_k, v_k): sample k's is
    (h_k - h_(k-1)) / Δt, the mean momentum rate over the interval ending at k. For a simulator that
    steps by semi-implicit Euler (velocity first, from the step's forces), with one state per
    physics step, that is the step's total external force, so the ZMP of the result is the one of
    the step's contact forces.

    Args:
        q: generalized positions (free-flyer convention), (T + 1, nq); q[0] the state before the
            first interval.
        v: generalized velocities (Pinocchio's convention), (T + 1, nv).
        dt: sample period Δt, s.

    Returns:
        The trajectory of samples 1..T (T of them); ``cog_acc`` is m⁻¹ dh_lin/dt.
    """
    model = robot.model
    data = model.createData()
    momentum = np.empty((len(q), 6))  # (linear, angular) about the COG
    cog = np.empty((len(q), 3))
    com = data.com
    for i in range(len(q)):
        momentum[i] = pin.computeCentroidalMomentum(model, data, q[i], v[i]).vector
        cog[i] = com[0]
    mass = float(data.mass[0])
    rate = np.diff(momentum, axis=0) / dt
    return CentroidalTrajectory(
        mass=mass,
        cog=cog[1:],
        cog_acc=rate[:, :3] / mass,
        angular_momentum=momentum[1:, 3:],
        angular_momentum_rate=rate[:, 3:],
    )


def plane_zmp(force: np.ndarray, moment: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """ZMP on the plane through ``point`` with unit ``normal``: p0 + (n × M_p0) / (n · f).

    Args:
        force: total contact force f, N, (T, 3).
        moment: total contact moment about ``point``, N·m, (T, 3).
        point: a point p0 of the plane, m, (T, 3) or (3,).
        normal: unit normal n of the plane, (T, 3) or (3,).

    Returns:
        ZMP in the world frame, m, (T, 3), on the plane.
    """
    normal = np.broadcast_to(normal, force.shape)
    fn = np.einsum("ti,ti->t", normal, force)
    return point + _cross(normal, moment) / fn[:, None]


def zmp_difference_terms(
    actual: CentroidalTrajectory,
    reference: CentroidalTrajectory,
    zmp: np.ndarray,
    point: np.ndarray,
    normal: np.ndarray,
) -> np.ndarray:
    """What bounds the distance between the ZMPs of two motions on the same planes: the terms due
    to their COGs' difference, their COG accelerations' and their angular momentum rates'.

    With f = m (c̈ - g) and M_p0 = (c - p0) × f + dL/dt (:class:`CentroidalTrajectory`) for the
    actual motion (ZMP p) and f̄, M̄ for the reference (ZMP p̄), n × M = (n · f)(p - p0) on the plane
    gives exactly p - p̄ = [n × δM - (n · δf)(p - p0)] / (n · f̄), δM = δc × f + (c̄ - p0) × δf +
    δ(dL/dt), so that

        |p - p̄| ≤ [|f| |δc| + (|c̄ - p0| + |p - p0|) m |δc̈| + |δ(dL/dt)|] / (n · f̄),

    the three terms in that order.

    Args:
        actual, reference: the two motions, sampled at the same instants (T of them).
        zmp: the actual motion's ZMP p on the planes, m, (T, 3).
        point, normal: the planes (p0, m; unit n), (T, 3) or (3,).

    Returns:
        The terms, m, (T, 3); their sum bounds |p - p̄|.
    """
    force, ref_force = actual.force, reference.force
    normal = np.broadcast_to(normal, ref_force.shape)
    pressing = np.einsum("ti,ti->t", normal, ref_force)
    lever = np.linalg.norm(reference.cog - point, axis=1) + np.linalg.norm(zmp - point, axis=1)
    terms = np.column_stack(
        [
            np.linalg.norm(force, axis=1) * np.linalg.norm(actual.cog - reference.cog, axis=1),
            lever * np.linalg.norm(force - ref_force, axis=1),
            np.linalg.norm(actual.angular_momentum_rate - reference.angular_momentum_rate, axis=1),
        ]
    )
    return terms / pressing[:, None]


def multibody_zmp(
    robot: Robot, q: np.ndarray, dt: float, point: np.ndarray, normal: np.ndarray
) -> tuple[np.ndarray, CentroidalTrajectory]:
    """Multibody ZMP (T, 3) of ``q`` on the planes (point, normal), and the centroidal trajectory."""
    cen = centroidal_trajectory(robot, q, dt)
    return plane_zmp(cen.force, cen.moment(point), point, normal), cen


def cog_positions(robot: Robot, q: np.ndarray) -> np.ndarray:
    """COG of every configuration of ``q`` (T, nq) in the world, m, (T, 3)."""
    model = robot.model
    data = model.createData()
    out = np.empty((len(q), 3))
    for i in range(len(q)):
        out[i] = pin.centerOfMass(model, data, q[i], False)
    return out


def acceleration(q: np.ndarray, root_rot: np.ndarray, dt: float) -> np.ndarray:
    """Generalized acceleration (T, nv) of ``q`` (T, nq) by the 3-point stencil of eq. 13.

    The free-flyer part is the time derivative of Pinocchio's local root velocity (v, ω):
    d/dt(Rᵀ ṗ) = Rᵀ p̈ - ω × Rᵀ ṗ, and dω/dt from the antisymmetric part of Rᵀ R̈.
    """
    a = np.empty((len(q), q.shape[1] - 1))
    a[:, 6:] = second_difference(q[:, 7:], dt)
    omega = _skew_vee(np.einsum("tji,tjk->tik", root_rot, central_difference(root_rot, dt)))
    v_lin = np.einsum("tji,tj->ti", root_rot, central_difference(q[:, :3], dt))
    a[:, :3] = np.einsum("tji,tj->ti", root_rot, second_difference(q[:, :3], dt)) - _cross(omega, v_lin)
    a[:, 3:6] = _skew_vee(np.einsum("tji,tjk->tik", root_rot, second_difference(root_rot, dt)))
    return a


@dataclass(frozen=True)
class ContactWrench:
    """Total contact wrench along a trajectory, world frame.

    Attributes:
        force: contact force f, N, (T, 3).
        moment_origin: contact moment about the world origin, N·m, (T, 3).
    """

    force: np.ndarray
    moment_origin: np.ndarray

    def moment(self, point: np.ndarray) -> np.ndarray:
        """Moment about ``point`` (T, 3) or (3,), N·m: M_O - p × f."""
        return self.moment_origin - _cross(point, self.force)


class ZmpEvaluator:
    """The multibody ZMP of many trajectories of one motion, fast: batched RNEA on a reduced model.

    Joints that keep one angle over the whole motion are locked into a reduced Pinocchio model
    (``pin.buildReducedModel``: same dynamics, fewer bodies), and the base wrench of every sample is
    computed by ``pin.rneaInParallel`` on ``threads`` threads (``RNEA_BATCH`` samples a call on one,
    all in one call on more; on a shared machine set ``OMP_WAIT_POLICY=PASSIVE`` before Pinocchio
    is imported, as ``h5gym generate`` does). The first six
    components of τ are the wrench the environment must supply, in the root frame at the root origin.

    Args:
        robot: the robot.
        q_reference: a trajectory (T, nq) of the motion; joints constant in it are locked.
        root_rot: root orientation of every sample, (T, 3, 3): the same for every ``q`` evaluated.
        dt: sample period Δt, s.
        movable: indices in ``q`` of joints never to lock (those IK may move later).
        threads: threads of ``pin.rneaInParallel`` (one ``pin.ModelPool`` data per thread); each
            sample is computed alone, so the result does not depend on it.
    """

    def __init__(
        self,
        robot: Robot,
        q_reference: np.ndarray,
        root_rot: np.ndarray,
        dt: float,
        movable: Iterable[int] = (),
        threads: int = 1,
    ) -> None:
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        model = robot.model
        keep = {int(i) for i in movable}
        idx_q = [model.joints[j].idx_q for j in range(model.njoints)]
        # A joint is constant when every sample equals the first (np.ptp == 0), compared on the
        # contiguous block of joint columns without gathering them first.
        same = np.all(q_reference[:, 7:] == q_reference[:1, 7:], axis=0)
        locked = [j for j in range(2, model.njoints) if idx_q[j] not in keep and same[idx_q[j] - 7]]
        self.model = pin.buildReducedModel(model, locked, q_reference[0]) if locked else model
        kept = [idx_q[j] for j in range(2, model.njoints) if j not in locked]
        self.columns = np.r_[np.arange(7), kept].astype(int)
        self.mass = float(pin.computeTotalMass(self.model))
        self.dt = dt
        self.threads = threads
        self._pool = pin.ModelPool(self.model, threads)
        #: A Pinocchio Data of ``model`` for single-sample calls (the pool's first: no second one).
        self.data = self._pool.getData(0)
        # The root orientation is the same for every torso path the generator tries: its angular
        # velocity and acceleration (root frame) are computed once. A root orientation constant over
        # the motion (the walk's) has zero rates, not computed then, and rotates every sample by the
        # same matrix (none at all for the identity).
        still = bool(np.all(root_rot == root_rot[:1]))
        self._still_rot: np.ndarray | None = root_rot[0].copy() if still else None
        self._identity = still and bool(np.all(root_rot[0] == np.eye(3)))
        # Per-sample rotations only for an orientation that changes.
        self._rot = root_rot[:0] if still else np.ascontiguousarray(root_rot)
        self._rot_t = (
            np.swapaxes(self._rot, -1, -2) if still else np.ascontiguousarray(np.swapaxes(root_rot, -1, -2))
        )
        self._omega = (
            np.zeros((len(root_rot), 3))
            if still
            else _skew_vee(self._rot_t @ central_difference(root_rot, dt))
        )
        # q's columns of the reduced model as runs of consecutive columns: (reduced, full) slices.
        cut = np.r_[0, np.flatnonzero(np.diff(self.columns) != 1) + 1, len(self.columns)]
        self._runs = [
            (slice(lo, hi), slice(self.columns[lo], self.columns[lo] + hi - lo)) for lo, hi in pairwise(cut)
        ]
        # Work arrays of wrench, reused by every call (fresh ones of this size cost page faults):
        # reduced q, v and a with samples as rows (their transposes are the Fortran-ordered
        # matrices rneaInParallel takes without copying), the root's angular rates filled once,
        # and τ.
        n, nv = len(root_rot), self.model.nv
        self._q_reference = q_reference  # not copied: moved_wrench's columns come from it
        self._qr = np.empty((n, self.model.nq))
        # The columns of the work array not holding the reference's values, by key (None: all).
        self._moved: dict[tuple[int, ...], slice | np.ndarray] | None = None
        self._v = np.empty((n, nv))
        self._a = np.empty((n, nv))
        self._v[:, 3:6] = self._omega
        self._a[:, 3:6] = 0.0 if still else _skew_vee(self._rot_t @ second_difference(root_rot, dt))
        self._derivative = np.empty_like(self._qr)  # a time derivative of the rows of qr
        self._tau = np.empty((nv, n), order="F")

    def _to_root(self, x: np.ndarray, out: np.ndarray) -> None:
        """Rᵀ x per sample: world vectors ``x`` (T, 3) in the root frame, written into ``out``."""
        if self._identity:
            out[:] = x
        elif self._still_rot is not None:
            np.matmul(x, self._still_rot, out=out)
        else:
            np.einsum("tij,tj->ti", self._rot_t, x, out=out)

    def _to_world(self, x: np.ndarray) -> np.ndarray:
        """R x per sample: root-frame vectors ``x`` (3, T) (τ's rows) in the world, (T, 3)."""
        if self._identity:
            return x.T.copy()
        if self._still_rot is not None:
            return x.T @ self._still_rot.T
        return np.einsum("tij,jt->ti", self._rot, x)

    def wrench(self, q: np.ndarray) -> ContactWrench:
        """Total contact wrench of ``q`` (T, nq, full model), whose root orientation is the one given."""
        qr = self._qr
        for reduced, full in self._runs:
            qr[:, reduced] = q[:, full]
        self._moved = {} if q is self._q_reference else None
        return self._wrench()

    def moved_wrench(
        self, torso_pos: np.ndarray, joints: Iterable[tuple[np.ndarray, np.ndarray]]
    ) -> ContactWrench:
        """:meth:`wrench` of ``q_reference`` with the root at ``torso_pos`` (T, 3), m, and some joints moved.

        Args:
            torso_pos: the root's positions, world, m, (T, 3).
            joints: pairs (indices in q (k,), angles (T, k), rad) of the joints that differ from
                ``q_reference`` (the IK limbs' of another torso path); they must be ``movable``.

        The same numbers as :meth:`wrench` of the full configurations, without assembling them:
        only these columns are written into the reduced model's configurations.
        """
        qr = self._qr
        columns = [(self._reduced_columns(index), angles) for index, angles in joints]
        moved: dict[tuple[int, ...], slice | np.ndarray] = {(0, 3): slice(0, 3)}
        for cols, _ in columns:
            moved[(cols.start, cols.stop) if isinstance(cols, slice) else tuple(cols)] = cols
        # The columns an earlier call moved and this one does not get the reference back.
        if self._moved is None:
            for reduced, full in self._runs:
                qr[:, reduced] = self._q_reference[:, full]
        else:
            for key, cols in self._moved.items():
                if key not in moved:
                    qr[:, cols] = self._q_reference[:, self.columns[cols]]
        self._moved = moved
        qr[:, :3] = torso_pos
        for cols, angles in columns:
            qr[:, cols] = angles
        return self._wrench()

    def _reduced_columns(self, index: np.ndarray) -> slice | np.ndarray:
        """The reduced model's columns of the full model's q columns ``index`` (a slice if consecutive)."""
        cols = np.searchsorted(self.columns, index)
        if np.any(cols >= len(self.columns)) or np.any(
            self.columns[np.minimum(cols, len(self.columns) - 1)] != index
        ):
            raise ValueError(
                f"q columns {np.asarray(index).tolist()} are locked in the reduced model (not movable)"
            )
        if len(cols) and np.all(np.diff(cols) == 1):
            return slice(int(cols[0]), int(cols[-1]) + 1)
        return cols

    def _wrench(self) -> ContactWrench:
        """The wrench of the reduced configurations in the work array."""
        dt = self.dt
        qr, tau = self._qr, self._tau
        # Root linear velocity and acceleration in the root frame, Rᵀ ṗ and Rᵀ p̈ - ω × Rᵀ ṗ (the
        # root's angular rates are filled once); the joint rates. Whole rows are differenced
        # (contiguous: twice as fast as the column groups), the quaternion columns unused.
        v, a, derivative = self._v, self._a, self._derivative
        _central_difference(qr, dt, derivative)
        self._to_root(derivative[:, :3], v[:, :3])
        v[:, 6:] = derivative[:, 7:]
        _second_difference(qr, dt, derivative)
        self._to_root(derivative[:, :3], a[:, :3])
        if self._still_rot is None:  # ω = 0 otherwise
            a[:, :3] -= _cross(self._omega, v[:, :3])
        a[:, 6:] = derivative[:, 7:]
        step = RNEA_BATCH if self.threads == 1 else len(qr)
        for k in range(0, len(qr), step):
            batch = slice(k, k + step)
            pin.rneaInParallel(self.threads, self._pool, qr[batch].T, v[batch].T, a[batch].T, tau[:, batch])
        force = self._to_world(tau[:3])
        moment = self._to_world(tau[3:6])
        moment += _cross(qr[:, :3], force)
        return ContactWrench(force=force, moment_origin=moment)

    def cog(self, q: np.ndarray) -> np.ndarray:
        """COG (T', 3), m, of configurations ``q`` (T', nq, full model)."""
        return self.cog_reduced(q[:, self.columns])

    def cog_reduced(self, qr: np.ndarray) -> np.ndarray:
        """COG (T', 3), m, of configurations ``qr`` (T', nq of the reduced model: ``q[:, columns]``)."""
        out = np.empty((len(qr), 3))
        for i in range(len(qr)):
            out[i] = pin.centerOfMass(self.model, self.data, qr[i], False)
        return out
