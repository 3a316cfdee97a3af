"""Independent reference computations for the tests: rigid-body sums over the links.

Built from link poses only (``pin.forwardKinematics`` + ``data.oMi``) and finite differences, without
Pinocchio's dynamics or centroidal functions, so that they check those rather than repeat them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import GRAVITY, plane_zmp


def link_states(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per sample and body: COG (T, B, 3), rotation (T, B, 3, 3); masses (B,), local inertias (B, 3, 3)."""
    model = robot.model
    data = model.createData()
    bodies = range(1, model.njoints)
    com = np.empty((len(q), len(bodies), 3))
    rot = np.empty((len(q), len(bodies), 3, 3))
    for i, qi in enumerate(q):
        pin.forwardKinematics(model, data, qi)
        for k, j in enumerate(bodies):
            placement = data.oMi[j]
            com[i, k] = placement.translation + placement.rotation @ model.inertias[j].lever
            rot[i, k] = placement.rotation
    mass = np.array([model.inertias[j].mass for j in bodies])
    inertia = np.array([model.inertias[j].inertia for j in bodies])
    return com, rot, mass, inertia


def link_sum_wrench(robot: Robot, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Contact force f (T, 3) and moment about the world origin (T, 3), summed over the links.

    f = Σ m_i (c̈_i + g ẑ), M_O = Σ [c_i × m_i (c̈_i + g ẑ) + d/dt(R_i I_i R_iᵀ ω_i)], with c̈_i, ω_i
    (from Ṙ_i R_iᵀ) and the spin rate by central differences; valid on samples 2 .. T-3.
    """
    com, rot, mass, inertia = link_states(robot, q)
    acc = np.zeros_like(com)
    acc[1:-1] = (com[2:] - 2.0 * com[1:-1] + com[:-2]) / dt**2
    rot_rate = np.zeros_like(rot)
    rot_rate[1:-1] = (rot[2:] - rot[:-2]) / (2.0 * dt)
    w = np.einsum("tbij,tbkj->tbik", rot_rate, rot)
    omega = 0.5 * np.stack(
        [w[..., 2, 1] - w[..., 1, 2], w[..., 0, 2] - w[..., 2, 0], w[..., 1, 0] - w[..., 0, 1]], axis=-1
    )
    spin = np.einsum("tbij,bjk,tblk,tbl->tbi", rot, inertia, rot, omega)
    spin_rate = np.zeros_like(spin)
    spin_rate[1:-1] = (spin[2:] - spin[:-2]) / (2.0 * dt)
    force_i = mass[None, :, None] * (acc + np.array([0.0, 0.0, GRAVITY]))
    return force_i.sum(axis=1), (np.cross(com, force_i) + spin_rate).sum(axis=1)


def link_sum_zmp(robot: Robot, q: np.ndarray, dt: float, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """ZMP (T, 3) on the planes (point, normal) from :func:`link_sum_wrench`; valid on 2 .. T-3."""
    force, moment_origin = link_sum_wrench(robot, q, dt)
    return plane_zmp(force, moment_origin - np.cross(point, force), point, normal)
