"""The COG correction from a ZMP error: the tridiagonal system of the paper's eqs. 12-16.

Linearised about the current motion (assumptions 1-2: force and moment about the COG unchanged),
a horizontal COG change r_err produces the ZMP change of eq. 12,

    p_err(t) = r_err(t) - z(t) r̈_err(t) / (z̈(t) + g),

with z the COG height above the support plane. With r̈ by the 3-point stencil of eq. 13 this is, per
horizontal axis and sample i = 1..n-1, a_i r_{i-1} + b_i r_i + c_i r_{i+1} = d_i with
a_i = c_i = -z_i / ((z̈_i + g) Δt²), b_i = 1 - 2 a_i, d_i = p_err(i) (eqs. 14-15), and at the ends
b = 1, a = c = 0 (eq. 16): the end samples get the static correction r_err = p_err.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dgtsv

from h5gym.dynamics.zmp import GRAVITY


def cog_correction(
    zmp_error: np.ndarray, cog_height: np.ndarray, cog_height_acc: np.ndarray, dt: float
) -> np.ndarray:
    """COG correction r_err (T, k) that moves the ZMP by ``zmp_error`` (T, k), m.

    Args:
        zmp_error: p* - p per sample for k horizontal axes, m, (T, k).
        cog_height: COG height z above the support plane, m, (T,), the same for every axis; or
            one height per axis, (T, k) (the automatic gain's effective heights, which add the
            angular momentum the torso correction gives the limbs).
        cog_height_acc: its second time derivative z̈, m/s², (T,).
        dt: sample period Δt, s.
    """
    if cog_height.ndim == 2:
        return np.column_stack(
            [
                _solve(zmp_error[:, axis], cog_height[:, axis], cog_height_acc, dt)
                for axis in range(zmp_error.shape[1])
            ]
        )
    return _solve(zmp_error, cog_height, cog_height_acc, dt)


def _solve(
    zmp_error: np.ndarray, cog_height: np.ndarray, cog_height_acc: np.ndarray, dt: float
) -> np.ndarray:
    """:func:`cog_correction` with one height (T,) for every column of ``zmp_error`` (T,) or (T, k)."""
    coeff = -cog_height / ((cog_height_acc + GRAVITY) * dt * dt)
    diagonal = 1.0 - 2.0 * coeff
    diagonal[0] = diagonal[-1] = 1.0
    upper = coeff[:-1].copy()  # c_i
    upper[0] = 0.0  # c_0
    lower = coeff[1:].copy()  # a_i
    lower[-1] = 0.0  # a_n
    # LAPACK's tridiagonal solver, the one scipy.linalg.solve_banded calls for one band each side,
    # without its checks and copies (they cost more than the solve at these sizes).
    *_, r_err, info = dgtsv(lower, diagonal, upper, zmp_error, 1, 1, 1, 0)
    if info > 0:
        raise np.linalg.LinAlgError(f"the tridiagonal system of eqs. 14-16 is singular (row {info})")
    return np.asarray(r_err)
