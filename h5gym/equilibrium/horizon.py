"""Re-equilibration of a short horizon of a motion from a measured COG state (receding horizon).

The paper's generator equilibrates a whole motion offline, its ends held by eq. 16's static rows.
Online, the robot is somewhere else than planned (a push, an early touchdown): its COG position
and velocity are measured at the horizon's first sample. Over a horizon of N samples of the
equilibrated plan (grid Δt, COG height z above the support plane, docs/method.md), two steps:

1. **Recovery path** (linear, per horizontal axis): the COG correction r (N,) that starts at the
   measured deviation, r₀ = e₀ and r₁ = e₀ + ė₀ Δt (the system's **initial rows take the measured
   state**), ends on the target, r_{N-2} = d_{N-2} and r_{N-1} = d_{N-1} (eq. 16's static end
   rows), and in between moves the ZMP as little as possible away from the target change d:
   ``min Σᵢ (A r − d)ᵢ²``, with A the tridiagonal operator of eqs. 14-15,
   (A r)ᵢ = rᵢ − zᵢ (r_{i+1} − 2 rᵢ + r_{i−1}) / ((z̈ᵢ + g) Δt²), the ZMP change a COG change
   makes. The normal equations are pentadiagonal and positive definite
   (:func:`scipy.linalg.solveh_banded`). ``A r − d`` is the ZMP the recovery needs beyond the
   target: it must stay inside the support polygon, or the robot must step.
2. **Multibody re-equilibration**: the torso moves by k_cog · r, and the paper's iteration runs on
   the horizon with the first two rows of its tridiagonal system fixed at zero (the measured state
   is not the generator's to change) and the static row at the end; interior samples get the
   multibody ZMP of the model onto the new desired ZMP p* + (A r − d) + d.

Units: m, s; world frame, z up. Everything here is pure numpy/SciPy/Pinocchio (no simulator).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from scipy import sparse
from scipy.linalg import solve_banded, solveh_banded

from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.dynamics.zmp import GRAVITY, ZmpEvaluator
from h5gym.equilibrium.generator import evaluate_zmp
from h5gym.errors import H5GymError

#: Samples at each end of a horizon whose multibody ZMP is not counted in its error: the finite
#: differences there are one-sided, and the first rows belong to the measured state.
EDGE_SAMPLES = 2


def _stiffness(cog_height: np.ndarray, cog_height_acc: np.ndarray, dt: float) -> np.ndarray:
    """The off-diagonal a = c = −z / ((z̈ + g) Δt²) of eqs. 14-15 per sample, (N,)."""
    return -np.asarray(cog_height) / ((np.asarray(cog_height_acc) + GRAVITY) * dt * dt)


def zmp_change(r: np.ndarray, cog_height: np.ndarray, cog_height_acc: np.ndarray, dt: float) -> np.ndarray:
    """The ZMP change (A r)ᵢ of a COG change ``r`` (N, k) at the interior samples, m, (N, k).

    The end rows are the static ones, (A r)₀ = r₀ and (A r)_{N−1} = r_{N−1} (eq. 16).
    """
    a = _stiffness(cog_height, cog_height_acc, dt)[:, None]
    out = np.array(r, dtype=float, copy=True)
    out[1:-1] += a[1:-1] * (r[2:] - 2.0 * r[1:-1] + r[:-2])
    return out


def recovery_path(
    start_offset: np.ndarray,
    start_velocity: np.ndarray,
    target_change: np.ndarray,
    cog_height: np.ndarray,
    cog_height_acc: np.ndarray,
    dt: float,
) -> np.ndarray:
    """The COG correction r (N, k) of step 1 of the module docstring, m.

    Args:
        start_offset: measured COG minus planned COG at the first sample, e₀, m, (k,).
        start_velocity: its time derivative, ė₀, m/s, (k,).
        target_change: the change d of the desired ZMP over the horizon, m, (N, k) (zeros: keep
            the planned ZMP; a moved foothold moves it).
        cog_height: COG height above the support plane, m, (N,).
        cog_height_acc: its second time derivative, m/s², (N,).
        dt: sample period Δt, s.

    Raises:
        H5GymError: fewer than 6 samples.
    """
    d = np.asarray(target_change, dtype=float)
    n = len(d)
    if n < 6:
        raise H5GymError(f"a recovery horizon needs at least 6 samples, got {n}")
    a = _stiffness(cog_height, cog_height_acc, dt)
    rows = np.arange(1, n - 1)
    # A restricted to the interior rows, (n−2, n): a r_{i−1} + (1 − 2a) r_i + a r_{i+1}.
    op = sparse.diags([a[rows], 1.0 - 2.0 * a[rows], a[rows]], [0, 1, 2], shape=(n - 2, n), format="csc")
    fixed = np.array([0, 1, n - 2, n - 1])
    free = np.arange(2, n - 2)
    r_fixed = np.stack([start_offset, start_offset + dt * np.asarray(start_velocity), d[-2], d[-1]])
    op_free = op[:, free]
    rhs = op_free.T @ (d[rows] - op[:, fixed] @ r_fixed)
    normal = (op_free.T @ op_free).todia()
    m = len(free)
    bands = np.zeros((3, m))  # upper form of solveh_banded: bands[2 + i − j, j] = N[i, j]
    for offset, values in zip(normal.offsets, normal.data, strict=True):
        if 0 <= offset <= 2:
            bands[2 - offset, offset:] = values[offset:]
    out = np.empty_like(d)
    out[fixed] = r_fixed
    out[free] = solveh_banded(bands, rhs, check_finite=False)
    return out


def anchored_correction(
    zmp_error: np.ndarray, cog_height: np.ndarray, cog_height_acc: np.ndarray, dt: float
) -> np.ndarray:
    """The paper's COG correction (eqs. 14-16) with the first two samples held: r₀ = r₁ = 0, m, (N, k).

    Rows 2..N−2 are eq. 14's, the last row eq. 16's static r_{N−1} = p_err(N−1); row 1's ZMP is
    what the measured state leaves it.
    """
    a = _stiffness(cog_height, cog_height_acc, dt)
    n = len(a)
    banded = np.zeros((3, n))
    banded[1] = 1.0 - 2.0 * a
    banded[0, 1:] = a[:-1]  # upper diagonal: c_i at column i + 1
    banded[2, :-1] = a[1:]  # lower diagonal: a_i at column i − 1
    banded[1, :2] = banded[1, -1] = 1.0
    banded[0, 1:3] = 0.0  # rows 0 and 1 have no upper entry
    banded[2, 0] = 0.0  # row 1 has no lower entry
    banded[2, -2] = 0.0  # the last row has no lower entry
    rhs = np.array(zmp_error, dtype=float, copy=True)
    rhs[:2] = 0.0
    return np.asarray(solve_banded((1, 1), banded, rhs, check_finite=False))


@dataclass(frozen=True)
class HorizonPlan:
    """One re-equilibrated horizon.

    Attributes:
        torso_pos: the new torso path, world, m, (N, 3).
        cog_offset: the COG correction of the new path from the plan, m, (N, 2): the recovery's
            r of step 1 plus the multibody corrections (it starts at the measured deviation).
        zmp_desired: the new desired ZMP p* + (A r − d) + d, world, m, (N, 3).
        zmp: the multibody ZMP of the new torso path, m, (N, 3).
        error_before_mm: mean ‖desired − multibody ZMP‖ beyond the plan's residual, over the
            interior samples, of the linear step alone (step 1), mm.
        error_after_mm: the same after the multibody iterations, mm.
        iterations: multibody corrections made.
        converged: whether ``error_after_mm`` reached the tolerance.
        elapsed_s: wall time, s.
    """

    torso_pos: np.ndarray
    cog_offset: np.ndarray
    zmp_desired: np.ndarray
    zmp: np.ndarray
    error_before_mm: float
    error_after_mm: float
    iterations: int
    converged: bool
    elapsed_s: float


def _interior(error: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray, float]:
    """The error beyond the plan's own residual, edges zeroed (N, 3), and its interior mean, mm."""
    e = error - residual
    e[:EDGE_SAMPLES] = 0.0
    e[-EDGE_SAMPLES:] = 0.0
    return e, float(np.linalg.norm(e, axis=1).mean() * 1e3) * len(e) / (len(e) - 2 * EDGE_SAMPLES)


def reequilibrate_horizon(
    segment: WholeBodyTrajectory,
    k_cog: np.ndarray,
    cog_height: np.ndarray,
    start_offset: np.ndarray,
    start_velocity: np.ndarray,
    target_change: np.ndarray | None = None,
    zmp_residual: np.ndarray | None = None,
    *,
    tol_mm: float = 1.0,
    max_iter: int = 3,
    evaluator: ZmpEvaluator | None = None,
) -> HorizonPlan:
    """Re-equilibrate ``segment`` (an equilibrated horizon) from a measured COG deviation.

    Args:
        segment: the horizon of the plan (``WholeBodyTrajectory.at``), its torso equilibrated for
            ``segment.zmp_ref`` (``wbt.at(np.arange(start, stop))``); a moved foothold is
            already in its end effectors.
        k_cog: Δtorso/Δcog per sample and horizontal axis, (N, 2).
        cog_height: the plan's COG height above the support plane, m, (N,).
        start_offset: measured minus planned COG, horizontal, m, (2,).
        start_velocity: measured minus planned COG velocity, horizontal, m/s, (2,).
        target_change: change of the desired ZMP over the horizon, m, (N, 2) (default zeros).
        zmp_residual: the plan's own error p* − p over the horizon, m, (N, 3) (what the offline
            generator left, within its tolerance; default zeros). Only the error beyond it is
            corrected, so that a state equal to the plan's leaves the plan as it is.
        tol_mm: stop the multibody iterations at this mean interior error, mm.
        max_iter: at most this many multibody corrections.
        evaluator: the multibody ZMP of the segment (default: built for it).

    Raises:
        InfeasibleMotionError: a limb cannot follow the new torso path (names limb and time).
    """
    start = time.perf_counter()
    n = len(segment)
    d = np.zeros((n, 2)) if target_change is None else np.asarray(target_change, dtype=float)
    dt = segment.dt
    if evaluator is None:
        movable = [int(i) for name in segment.end_effectors for i in segment.robot.limbs[name].q_index]
        evaluator = ZmpEvaluator(
            segment.robot, segment.configurations(), segment.torso_rot, dt, movable=movable
        )
    height_acc = np.zeros(n)  # the planned height's acceleration, refined by the first evaluation
    r = recovery_path(start_offset, start_velocity, d, cog_height, height_acc, dt)
    desired = segment.zmp_ref.copy()
    desired[:, :2] += zmp_change(r, cog_height, height_acc, dt)
    target = replace(segment, zmp_ref=desired)
    for key in ("_limb_targets", "torso_quat"):  # they do not depend on the desired ZMP
        if key in segment.__dict__:
            target.__dict__[key] = segment.__dict__[key]
    torso = segment.torso_pos.copy()
    torso[:, :2] += k_cog * r
    residual = np.zeros((n, 3)) if zmp_residual is None else np.asarray(zmp_residual, dtype=float)
    current = evaluate_zmp(target, evaluator, torso, cog_height)
    error, after = _interior(current.error, residual)
    before = after
    iterations = 0
    while after > tol_mm and iterations < max_iter:
        correction = anchored_correction(error[:, :2], cog_height, current.cog_height_acc, dt)
        trial = torso.copy()
        trial[:, :2] += k_cog * correction
        evaluation = evaluate_zmp(target, evaluator, trial, cog_height)
        trial_error, e = _interior(evaluation.error, residual)
        iterations += 1
        if not e < after:
            break
        torso, current, error, after = trial, evaluation, trial_error, e
        r = r + correction
    return HorizonPlan(
        torso_pos=torso,
        cog_offset=r,
        zmp_desired=desired,
        zmp=current.zmp,
        error_before_mm=before,
        error_after_mm=after,
        iterations=iterations,
        converged=after <= tol_mm,
        elapsed_s=time.perf_counter() - start,
    )
