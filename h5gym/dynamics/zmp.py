"""Multibody ZMP of a whole-body trajectory (paper eqs. 5-7, 17-18), by Pinocchio.

The total contact wrench a motion needs follows from the centroidal dynamics of the free-flyer
model: with COG c, centroidal angular momentum L_G and total mass m,

    f = m (c̈ - g),        M_p0 = (c - p0) × f + dL_G/dt,

the contact force and its moment about a point p0 (g = (0, 0, -9.81) m/s²). The ZMP on the plane
through p0 with unit normal n is ``p = p0 + (n × M_p0) / (n · f)`` (METHOD.md); on the floor this is
the paper's eq. 7, on a slanted plane it is the enhanced ZMP of eqs. 17-18.

Time derivatives are the 3-point central differences of eq. 13 on the uniform grid Δt: c̈_i =
(c_{i+1} - 2 c_i + c_{i-1}) / Δt², dL/dt_i = (L_{i+1} - L_{i-1}) / (2 Δt); the end samples copy
their neighbour. The generator's tridiagonal system uses the same stencil, so the model it
linearises is the one measured here.

Frames and units: world frame, z up; m, s, kg, N, N·m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from h5gym.dynamics.kinematics import quaternion_to_rotation
from h5gym.dynamics.robot import Robot

#: Gravity acceleration, m/s² (pointing along -z).
GRAVITY = 9.81
_G = np.array([0.0, 0.0, -GRAVITY])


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
        return np.cross(self.cog - point, self.force) + self.angular_momentum_rate


def second_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """(x_{i+1} - 2 x_i + x_{i-1}) / Δt² along axis 0; the two end samples copy their neighbour."""
    out = np.empty_like(x)
    out[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / (dt * dt)
    out[0], out[-1] = out[1], out[-2]
    return out


def central_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """(x_{i+1} - x_{i-1}) / (2 Δt) along axis 0; one-sided differences at the ends."""
    out = np.empty_like(x)
    out[1:-1] = (x[2:] - x[:-2]) / (2.0 * dt)
    out[0] = (x[1] - x[0]) / dt
    out[-1] = (x[-1] - x[-2]) / dt
    return out


def _skew_vee(m: np.ndarray) -> np.ndarray:
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                           m[..., 1, 0] - m[..., 0, 1]], axis=-1)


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


def centroidal_trajectory(robot: Robot, q: np.ndarray, dt: float,
                          root_rot: np.ndarray | None = None) -> CentroidalTrajectory:
    """COG and centroidal angular momentum of ``q`` (T, nq) sampled every ``dt`` s.

    ``root_rot`` (T, 3, 3), the root orientations, may be passed when known to save the conversion.
    """
    model = robot.model
    data = model.createData()
    if root_rot is None:
        root_rot = quaternion_to_rotation(q[:, 3:7])
    v = velocity(q, root_rot, dt)
    cog = np.empty((len(q), 3))
    ang = np.empty((len(q), 3))
    for i in range(len(q)):
        h = pin.computeCentroidalMomentum(model, data, q[i], v[i])
        ang[i] = h.angular
        cog[i] = data.com[0]
    mass = float(data.mass[0])
    return CentroidalTrajectory(
        mass=mass, cog=cog, cog_acc=second_difference(cog, dt), angular_momentum=ang,
        angular_momentum_rate=central_difference(ang, dt),
    )


def plane_zmp(force: np.ndarray, moment: np.ndarray, point: np.ndarray,
              normal: np.ndarray) -> np.ndarray:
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
    return point + np.cross(normal, moment) / fn[:, None]


def multibody_zmp(robot: Robot, q: np.ndarray, dt: float, point: np.ndarray,
                  normal: np.ndarray) -> tuple[np.ndarray, CentroidalTrajectory]:
    """Multibody ZMP (T, 3) of ``q`` on the planes (point, normal), and the centroidal trajectory."""
    cen = centroidal_trajectory(robot, q, dt)
    return plane_zmp(cen.force, cen.moment(point), point, normal), cen
