"""Statically balanced input motions: place the COG's ground projection on a desired path.

Motion plugins author the limbs and a rough torso path; :func:`static_balance` then shifts the
torso horizontally, sample by sample, until the COG's horizontal position equals the desired ZMP's
(a statically stable motion in the paper's sense: at rest, every sample would be equilibrated).
"""

from __future__ import annotations

import numpy as np

from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.dynamics.zmp import cog_positions
from h5gym.errors import NotConvergedError


def static_balance(
    wbt: WholeBodyTrajectory, target_xy: np.ndarray | None = None, tol_m: float = 1e-10, max_iter: int = 40
) -> WholeBodyTrajectory:
    """A copy of ``wbt`` whose COG lies horizontally on ``target_xy`` (T, 2), m, at every sample.

    The default target is the desired ZMP ``wbt.zmp_ref``: the result is statically stable.

    Fixed-point iteration torso_xy += k (p*_xy - cog_xy) with k = Δtorso/Δcog estimated from the
    first step (the COG moves less than the torso, because the contact limbs stay put). The default
    tolerance is tight on purpose: the residual differs from sample to sample, and the ZMP sees its
    second time difference amplified by 1/Δt² (10 µm of residual at Δt = 5 ms is 0.4 m/s²).

    Raises:
        InfeasibleMotionError: the torso would have to go where a limb cannot follow.
        NotConvergedError: the COG cannot be brought within ``tol_m`` of the path.
    """
    torso = wbt.torso_pos.copy()
    target = wbt.zmp_ref[:, :2] if target_xy is None else target_xy
    cog = cog_positions(wbt.robot, wbt.configurations(torso))[:, :2]
    gain = np.ones(2)
    history: list[float] = []
    for j in range(max_iter):
        err = target - cog
        history.append(float(np.abs(err).max() * 1e3))
        if history[-1] <= tol_m * 1e3:
            return wbt.with_torso(torso)
        step = gain * err
        torso[:, :2] += step
        new = cog_positions(wbt.robot, wbt.configurations(torso))[:, :2]
        if j == 0:
            moved = new - cog
            big = np.abs(moved) > 1e-6
            for axis in range(2):
                if big[:, axis].any():
                    ratio = step[big[:, axis], axis] / moved[big[:, axis], axis]
                    gain[axis] = float(np.clip(np.median(ratio), 0.5, 3.0))
        cog = new
    raise NotConvergedError("static balance: the COG does not reach its target path", history)
