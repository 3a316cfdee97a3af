"""The offline ZMP equilibration generator of Kagami et al. (sections 3.2-3.3, 4.1-4.2).

Given a whole-body trajectory WBT(t) and its desired ZMP p*(t), iterate (docs/method.md, "The iteration"):

1. IK of the limbs with the current torso path (contacts stay where they are);
2. multibody ZMP p(t) on the support plane by the centroidal dynamics of the model, the error
   p_err = p* - p (eq. 11) and E_j = mean ‖p_err‖ (eq. 21);
3. the COG correction r_err from the tridiagonal system of eqs. 14-16 per horizontal axis;
4. the torso moves horizontally by K · k_cog · r_err (eqs. 19-20), k_cog = Δtorso/Δcog measured on
   the model by a small torso displacement with the contact limbs fixed.

It stops when E_j falls under the tolerance, when E_j > C · E_{j-1} (less than 5 % progress with
C = 0.95: the stall rule) or after ``max_iter`` iterations, and says which; a stall returns the
best iterate. An error that grows by half in one iteration, a first iteration that does not improve
on the input, a NaN or an IK failure is an error, never a result.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np

from h5gym.dynamics.k_cog import K_COG_PROBE_M, K_COG_STRIDE_S, k_cog_from_probes, stride_index
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.dynamics.zmp import GRAVITY, ContactWrench, ZmpEvaluator, plane_zmp
from h5gym.equilibrium.auto_gain import (
    AUTO_METHODS,
    AutoMethod,
    EstimateRejected,
    auto_gain,
    momentum_height,
    probe_model,
)
from h5gym.equilibrium.preview_control import preview_control_cog
from h5gym.equilibrium.static import static_balance
from h5gym.equilibrium.tridiagonal import cog_correction
from h5gym.errors import InfeasibleMotionError, NotConvergedError, SettingError

StopReason = Literal["tolerance", "stalled", "max_iter", "single_pass"]
#: How the gain was chosen: ``"fixed"`` (a given K), ``"auto"`` (every correction by the automatic
#: gain), ``"fallback"`` (the automatic gain gave up and the fixed ``FALLBACK_GAIN`` finished).
GainMode = Literal["fixed", "auto", "fallback", "none"]

#: An iteration whose error exceeds the previous one by this factor is divergence.
DIVERGENCE_FACTOR = 1.5
#: The fixed gain K the automatic gain falls back to (the paper's 0.5, today's default).
FALLBACK_GAIN = 0.5
#: Stride of the automatic gain's model probes, s (the model varies slowly: coarser than k_cog's).
AUTO_MODEL_STRIDE_S = 0.2


@dataclass(frozen=True)
class ZmpEvaluation:
    """The multibody ZMP of one torso path.

    Attributes:
        torso_pos: the torso path, m, (T, 3).
        wrench: total contact wrench, world frame.
        zmp: multibody ZMP on the support planes, m, (T, 3).
        error: p* - p, m, (T, 3).
        cog_height: vertical COG height above the support plane, m, (T,).
        cog_height_acc: its second time derivative, m/s², (T,).
        configurations: the generalized positions (T, nq), or how to assemble them (into a given
            array, or a new one with None) when first asked for (:attr:`q`; the generator needs
            them only for its result).
    """

    torso_pos: np.ndarray
    wrench: ContactWrench
    zmp: np.ndarray
    error: np.ndarray
    cog_height: np.ndarray
    cog_height_acc: np.ndarray
    configurations: np.ndarray | Callable[[np.ndarray | None], np.ndarray] = field(repr=False)

    @cached_property
    def q(self) -> np.ndarray:
        """Generalized positions, (T, nq)."""
        q = self.configurations
        return q if isinstance(q, np.ndarray) else q(None)

    def q_into(self, out: np.ndarray) -> np.ndarray:
        """:attr:`q` written into ``out`` (T, nq), an array no longer needed (when not assembled yet)."""
        q = self.configurations
        if isinstance(q, np.ndarray) or "q" in self.__dict__:
            return self.q
        self.__dict__["q"] = q(out)
        return self.q

    @cached_property
    def mean_error(self) -> float:
        """E = mean ‖p* - p‖ over the samples, m (eq. 21)."""
        ex, ey, ez = self.error.T
        return float(np.sqrt(ex * ex + ey * ey + ez * ez).mean())


@dataclass(frozen=True)
class EquilibrationResult:
    """What :func:`equilibrate` returns.

    Attributes:
        wbt: the equilibrated whole-body trajectory (only ``torso_pos`` differs from the input).
        q: its generalized positions, (T, nq).
        zmp: its multibody ZMP, world, m, (T, 3).
        input_zmp: the multibody ZMP of the input motion, m, (T, 3).
        input_torso: the input torso path, m, (T, 3).
        error_history_mm: E_j per iteration, mm; E_0 is the input's. The result is the iterate with
            the smallest E (the last one, unless the stall rule stopped on a worse one).
        iterations: number of torso corrections applied to reach the result.
        stop_reason: ``"tolerance"``, ``"stalled"``, ``"max_iter"``, or ``"single_pass"`` for the
            preview-control baseline.
        elapsed_s: wall time of the equilibration, s.
        k_cog: measured Δtorso/Δcog per sample and horizontal axis, (T, 2), that the last
            correction used (the automatic gain's is measured about its first correction's
            midpoint, the fixed gain's about the input).
        method: ``"kagami"``, ``"preview_control"`` or ``"preview_control2"``.
        gain_mode: ``"fixed"``, ``"auto"``, ``"fallback"`` (see :data:`GainMode`), ``"none"`` for
            the preview-control baselines.
        gains: per correction, the gain applied per horizontal axis (x, y): K for a fixed gain; for
            the automatic gain the scale of its model's step (secant) or the weight of the
            iterate's step (Anderson, 1 - γ).
        fallback_reason: why the automatic gain gave up, when ``gain_mode`` is ``"fallback"``.
        auto_method: the automatic gain's estimator (``"secant"``, ``"anderson"``), None if fixed.
    """

    wbt: WholeBodyTrajectory
    q: np.ndarray
    zmp: np.ndarray
    input_zmp: np.ndarray
    input_torso: np.ndarray
    error_history_mm: list[float]
    iterations: int
    stop_reason: StopReason
    elapsed_s: float
    k_cog: np.ndarray
    method: str = field(default="kagami")
    gain_mode: GainMode = field(default="fixed")
    gains: list[tuple[float, float]] = field(default_factory=list)
    fallback_reason: str | None = None
    auto_method: str | None = None

    @property
    def evaluations(self) -> int:
        """Multibody ZMP evaluations made, the input's included (one per entry of the history)."""
        return len(self.error_history_mm)

    @property
    def final_error_mm(self) -> float:
        """Mean multibody ZMP error E of the result, mm (the smallest of the history)."""
        return min(self.error_history_mm)


def evaluate_zmp(
    wbt: WholeBodyTrajectory,
    evaluator: ZmpEvaluator,
    torso_pos: np.ndarray | None = None,
    cog_height: np.ndarray | None = None,
) -> ZmpEvaluation:
    """IK, then the multibody ZMP on the support planes of ``wbt`` for a torso path (T, 3).

    The COG height above the plane only scales the tridiagonal system: it is the input motion's
    (eq. 15's r^o_cog,z), measured every ``K_COG_STRIDE_S`` and interpolated, unless given. Its
    acceleration comes from the vertical contact force of this path, f_z = m (z̈ + g).
    """
    q = wbt.configurations(torso_pos)
    return _evaluate(wbt, evaluator, q, _cog_height(wbt, evaluator, q) if cog_height is None else cog_height)


def _evaluate(
    wbt: WholeBodyTrajectory, evaluator: ZmpEvaluator, q: np.ndarray, cog_height: np.ndarray
) -> ZmpEvaluation:
    """:func:`evaluate_zmp` of configurations ``q`` (T, nq) with the COG height (T,), m, given."""
    return _evaluation(wbt, evaluator, evaluator.wrench(q), q[:, :3], cog_height, q)


def _evaluate_path(
    wbt: WholeBodyTrajectory, evaluator: ZmpEvaluator, torso_pos: np.ndarray, cog_height: np.ndarray
) -> ZmpEvaluation:
    """:func:`evaluate_zmp` of a torso path (T, 3), m, by ``wbt``'s own evaluator (built on its
    configurations): the same numbers, with only the torso and the IK limbs' columns written
    (:meth:`ZmpEvaluator.moved_wrench`), and q assembled only if asked for."""
    angles = wbt.limb_angles(torso_pos)
    limbs = wbt.robot.limbs
    wrench = evaluator.moved_wrench(torso_pos, [(limbs[name].q_index, a) for name, a in angles.items()])
    return _evaluation(
        wbt,
        evaluator,
        wrench,
        torso_pos,
        cog_height,
        lambda out: wbt.configurations_from(torso_pos, angles, out),
    )


def _evaluation(
    wbt: WholeBodyTrajectory,
    evaluator: ZmpEvaluator,
    wrench: ContactWrench,
    torso_pos: np.ndarray,
    cog_height: np.ndarray,
    configurations: np.ndarray | Callable[[np.ndarray | None], np.ndarray],
) -> ZmpEvaluation:
    """The multibody ZMP and the error of a contact wrench of ``wbt``'s torso path ``torso_pos``."""
    zmp = plane_zmp(wrench.force, wrench.moment(wbt.zmp_ref), wbt.zmp_ref, wbt.support_normal)
    n = wbt.support_normal
    cog_acc = wrench.force / evaluator.mass + np.array([0.0, 0.0, -GRAVITY])
    height_acc = np.einsum("ti,ti->t", n, cog_acc) / n[:, 2]
    return ZmpEvaluation(
        torso_pos=torso_pos,
        wrench=wrench,
        zmp=zmp,
        error=wbt.zmp_ref - zmp,
        cog_height=cog_height,
        cog_height_acc=height_acc,
        configurations=configurations,
    )


def _cog_height(wbt: WholeBodyTrajectory, evaluator: ZmpEvaluator, q: np.ndarray) -> np.ndarray:
    """COG height of ``q`` (T, nq) above the support plane (T,), m: every ``K_COG_STRIDE_S``, interpolated."""
    idx = _stride_index(wbt)
    n = wbt.support_normal[idx]
    height = np.einsum("ti,ti->t", n, evaluator.cog(q[idx]) - wbt.zmp_ref[idx]) / n[:, 2]
    return np.interp(np.arange(len(wbt)), idx, height)


def _evaluate_input(wbt: WholeBodyTrajectory, threads: int = 1) -> tuple[ZmpEvaluator, ZmpEvaluation]:
    """The fast ZMP of ``wbt``'s torso paths (joints the IK never moves are locked) and the input's.

    The input's configurations are solved once, for both; ``threads`` of the batched RNEA.
    """
    q = wbt.configurations()
    movable = [int(i) for name in wbt.end_effectors for i in wbt.robot.limbs[name].q_index]
    evaluator = ZmpEvaluator(wbt.robot, q, wbt.torso_rot, wbt.dt, movable=movable, threads=threads)
    return evaluator, _evaluate(wbt, evaluator, q, _cog_height(wbt, evaluator, q))


def _stride_index(wbt: WholeBodyTrajectory, stride_s: float = K_COG_STRIDE_S) -> np.ndarray:
    return stride_index(len(wbt), wbt.dt, stride_s)


def measure_k_cog(
    wbt: WholeBodyTrajectory,
    evaluator: ZmpEvaluator,
    probe_m: float = K_COG_PROBE_M,
    stride_s: float = K_COG_STRIDE_S,
) -> np.ndarray:
    """k_cog = Δtorso / Δcog per sample and horizontal axis (T, 2), measured on the model.

    The torso is displaced by ``probe_m`` along x, then y, with every IK limb's end effector fixed;
    the ratio is taken every ``stride_s`` seconds and linearly interpolated between
    (:func:`h5gym.dynamics.k_cog.k_cog_from_probes`, which probes the other way and smaller where
    a limb cannot follow).
    """
    idx = _stride_index(wbt, stride_s)
    sub = _subsample(wbt, idx)

    def moved(axis: int, probe: float) -> np.ndarray:
        torso = sub.torso_pos.copy()
        torso[:, axis] += probe
        return evaluator.cog(sub.configurations(torso))

    return k_cog_from_probes(evaluator.cog(sub.configurations()), moved, idx, len(wbt), probe_m)


def _after_correction(
    wbt: WholeBodyTrajectory, torso: np.ndarray, exc: InfeasibleMotionError, j: int
) -> InfeasibleMotionError:
    """``exc`` (a limb cannot follow the torso path ``torso`` (T, 3), m, of correction ``j``) with
    how far the corrections had moved the torso from the authored path at its sample."""
    k = 0 if exc.time_s is None else int(np.argmin(np.abs(wbt.t - exc.time_s)))
    moved_mm = float(np.linalg.norm(torso[k, :2] - wbt.torso_pos[k, :2])) * 1e3
    return InfeasibleMotionError(
        f"{exc.reason} (after the equilibration's correction {j}, which moved the torso {moved_mm:.0f} mm "
        "from the authored path there; the authored motion is within reach)",
        time_s=exc.time_s,
        limb=exc.limb,
    )


def _subsample(wbt: WholeBodyTrajectory, idx: np.ndarray) -> WholeBodyTrajectory:
    """``wbt`` at the samples ``idx`` (:meth:`WholeBodyTrajectory.at`)."""
    return wbt.at(idx)


def _gain_advice(mode: GainMode, gain: float) -> str:
    """What to try when the fixed-gain iteration diverges: the automatic gain, or another K (a
    lower K is no cure: a fast motion's error can grow at any K; the automatic gain measures it)."""
    if mode == "fixed":
        return f"fixed gain K = {gain}; try gain auto or another K"
    return f"K = {gain}, the automatic gain's fallback; try a fixed gain K"


def equilibrate(
    wbt: WholeBodyTrajectory,
    gain: float | Literal["auto"] = "auto",
    tol_mm: float = 1.0,
    max_iter: int = 50,
    stall_ratio: float = 0.95,
    progress: bool | None = None,
    threads: int = 1,
    auto_method: AutoMethod = AUTO_METHODS[0],
) -> EquilibrationResult:
    """Make ``wbt`` dynamically equilibrated: its multibody ZMP follows ``wbt.zmp_ref``.

    With a float gain this is the paper's iteration with that K. With ``"auto"`` the first
    correction is the full step of eq. 12 with the limbs' angular momentum measured
    (:mod:`h5gym.equilibrium.auto_gain`), the model taken about the correction's midpoint
    (:func:`auto_model`), and the later ones scale it from the response measured
    on the corrections already made; an estimate out of range, or an automatic correction that
    gains less than the stall rule asks, is set aside and the fixed gain ``FALLBACK_GAIN`` goes on
    from the best iterate (``gain_mode == "fallback"``, with the reason).

    Args:
        wbt: the input whole-body trajectory (statically stable) with its desired ZMP.
        gain: the gain K of section 4.2, 0 < K < 1, or ``"auto"``.
        tol_mm: stop when the mean ZMP error E falls to this, mm (the paper uses 5).
        max_iter: at most this many torso corrections; 0 returns the input with its ZMP.
        stall_ratio: C of the stall rule, stop when E_j > C · E_{j-1}.
        progress: show a progress bar (None: only on a terminal).
        threads: threads of the batched inverse dynamics (the result does not depend on it).
        auto_method: the automatic gain's estimator, ``"secant"`` or ``"anderson"``.

    Raises:
        SettingError: a setting is out of range (names it; also a ValueError).
        InfeasibleMotionError: a limb cannot follow the corrected torso (names limb and time).
        NotConvergedError: the error grows or becomes NaN (carries the error history).
    """
    auto = isinstance(gain, str)
    if auto and gain != "auto":
        raise SettingError("gain", f"must be 'auto' or a number > 0 and < 1 (the gain K), got {gain!r}")
    if not auto and not 0.0 < float(gain) < 1.0:
        raise SettingError("gain", f"must be > 0 and < 1 (the gain K), got {gain}")
    if not tol_mm > 0.0:
        raise SettingError("tol_mm", f"must be > 0 mm, got {tol_mm}")
    if max_iter < 0:
        raise SettingError("max_iter", f"must be >= 0, got {max_iter}")
    if not 0.0 < stall_ratio <= 1.0:
        raise SettingError("stall_ratio", f"must be > 0 and <= 1 (C of the stall rule), got {stall_ratio}")
    if threads < 1:
        raise SettingError("threads", f"must be >= 1, got {threads}")
    if auto_method not in AUTO_METHODS:
        raise SettingError("auto_method", f"must be one of {', '.join(AUTO_METHODS)}, got {auto_method!r}")
    start = time.perf_counter()
    wbt.validate()
    torso = wbt.torso_pos.copy()
    evaluator, current = _evaluate_input(wbt, threads)
    input_zmp, cog_height = current.zmp, current.cog_height
    history = [current.mean_error * 1e3]
    fixed_k_cog = measure_k_cog(wbt, evaluator) if max_iter > 0 and not auto else None
    k_cog = np.ones((len(wbt), 2)) if fixed_k_cog is None else fixed_k_cog
    mode: GainMode = "auto" if auto else "fixed"
    fixed_gain = FALLBACK_GAIN if auto else float(gain)
    estimator = auto_gain(auto_method) if auto and max_iter > 0 else None
    fallback_reason: str | None = None
    gains: list[tuple[float, float]] = []
    if estimator is not None and history[0] > tol_mm:
        try:
            k_cog, height = auto_model(wbt, evaluator, current)
        except InfeasibleMotionError as exc:  # a probe left the limbs' reach: the fixed gain goes on
            estimator, mode, fallback_reason = None, "fallback", f"the automatic gain's model: {exc}"
    best_torso, best = torso.copy(), current
    first = current
    e_current = history[0]  # E of the iterate the next correction starts from
    reason: StopReason = "max_iter"
    bar = _progress_bar(max_iter, f"equilibrating {wbt.name}", progress)
    iterations = 0
    with bar:
        for j in range(1, max_iter + 1):
            if e_current <= tol_mm:
                reason = "tolerance"
                break
            step = None
            if estimator is not None:
                zdd = current.cog_height_acc

                def model_step(e: np.ndarray, zdd: np.ndarray = zdd, k_cog: np.ndarray = k_cog) -> np.ndarray:
                    return k_cog * cog_correction(e, height, zdd, wbt.dt)

                try:
                    step = estimator.step(current.error[:, :2], torso[:, :2], model_step)
                    gains.append(estimator.gains)
                except EstimateRejected as exc:
                    estimator, mode, fallback_reason = None, "fallback", str(exc)
            if step is None:
                if fixed_k_cog is None:
                    fixed_k_cog = measure_k_cog(wbt, evaluator)
                k_cog = fixed_k_cog
                r_err = cog_correction(
                    current.error[:, :2], current.cog_height, current.cog_height_acc, wbt.dt
                )
                step = fixed_gain * k_cog * r_err
                gains.append((fixed_gain, fixed_gain))
            trial = torso.copy()
            trial[:, :2] += step
            try:
                evaluation = _evaluate_path(wbt, evaluator, trial, cog_height)
            except InfeasibleMotionError as exc:
                if estimator is None:
                    raise _after_correction(wbt, trial, exc, j) from exc
                # A limb cannot follow the automatic correction: the fixed gain goes on from here.
                estimator, mode, fallback_reason = None, "fallback", f"correction {j}: {exc}"
                continue
            e = evaluation.mean_error * 1e3
            history.append(e)
            bar.update(1)
            bar.set_postfix(E_mm=f"{e:.2f}")
            if not np.isfinite(e):
                raise NotConvergedError(f"{wbt.name}: the ZMP error became NaN at iteration {j}", history)
            if estimator is not None and e > stall_ratio * e_current:
                # The automatic correction did not pay: set it aside, go on with the fixed gain.
                estimator, mode = None, "fallback"
                fallback_reason = (
                    f"the automatic correction {j} took E from {e_current:.3f} to {e:.3f} mm "
                    f"(less than the stall rule's {1.0 - stall_ratio:.0%} progress)"
                )
                continue
            if e > DIVERGENCE_FACTOR * e_current or e > DIVERGENCE_FACTOR * history[0]:
                raise NotConvergedError(
                    f"{wbt.name}: the ZMP error grows at iteration {j} ({_gain_advice(mode, fixed_gain)})",
                    history,
                )
            torso, current, e_previous, e_current = trial, evaluation, e_current, e
            if e < best.mean_error * 1e3:
                best_torso, best, iterations = torso, current, j
            if e <= tol_mm:
                reason = "tolerance"
                break
            if e > stall_ratio * e_previous:
                if iterations == 0:
                    raise NotConvergedError(
                        f"{wbt.name}: the first iteration does not reduce the ZMP error "
                        f"({_gain_advice(mode, fixed_gain)})",
                        history,
                    )
                reason = "stalled"
                break
        else:
            if e_current <= tol_mm:
                reason = "tolerance"
    out = wbt.with_torso(best_torso)
    return EquilibrationResult(
        wbt=out,
        # The input's configurations, no longer needed, hold the result's (no fresh pages).
        q=best.q_into(first.q) if best is not first else best.q,
        zmp=best.zmp,
        input_zmp=input_zmp,
        input_torso=wbt.torso_pos.copy(),
        error_history_mm=history,
        iterations=iterations,
        stop_reason=reason,
        elapsed_s=time.perf_counter() - start,
        k_cog=k_cog,
        gain_mode=mode,
        gains=gains,
        fallback_reason=fallback_reason,
        auto_method=auto_method if auto else None,
    )


class _NoBar(nullcontext):
    """The progress bar's interface doing nothing (tqdm's first bar costs about 10 ms of imports)."""

    def update(self, n: int = 1) -> None:
        """Nothing."""

    def set_postfix(self, **values: str) -> None:
        """Nothing."""


def _progress_bar(total: int, desc: str, progress: bool | None) -> Any:
    """A tqdm bar of ``total`` iterations when shown (``progress``, or None: stderr is a terminal)."""
    if not (sys.stderr.isatty() if progress is None else progress):
        return _NoBar()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="it", leave=False)


def measure_momentum_height(
    wbt: WholeBodyTrajectory,
    evaluator: ZmpEvaluator,
    k_cog: np.ndarray,
    probe_m: float = K_COG_PROBE_M,
    stride_s: float = K_COG_STRIDE_S,
) -> np.ndarray:
    """What the limbs' angular momentum adds to the COG height of eq. 12 per axis, m, (T, 2).

    Measured every ``stride_s`` like k_cog (:func:`h5gym.equilibrium.auto_gain.momentum_height`).
    """
    idx = _stride_index(wbt, stride_s)
    return momentum_height(_subsample(wbt, idx), evaluator, k_cog[idx], idx, len(wbt), probe_m)


def measure_auto_model(
    wbt: WholeBodyTrajectory,
    evaluator: ZmpEvaluator,
    torso_pos: np.ndarray | None = None,
    stride_s: float = AUTO_MODEL_STRIDE_S,
    probe_m: float = K_COG_PROBE_M,
) -> tuple[np.ndarray, np.ndarray]:
    """k_cog and the momentum height of the automatic gain's model about a torso path, (T, 2) each.

    Measured every ``stride_s`` about ``torso_pos`` (T, 3), m (default: ``wbt``'s) by one set of
    probes (:func:`h5gym.equilibrium.auto_gain.probe_model`).
    """
    idx = _stride_index(wbt, stride_s)
    sub = _subsample(wbt if torso_pos is None else wbt.with_torso(torso_pos), idx)
    return probe_model(sub, evaluator, idx, len(wbt), probe_m)


def auto_model(
    wbt: WholeBodyTrajectory, evaluator: ZmpEvaluator, evaluation: ZmpEvaluation
) -> tuple[np.ndarray, np.ndarray]:
    """The automatic gain's model for the torso path of ``evaluation``: k_cog and heights per axis.

    The first correction moves the torso by several centimetres, over which the legs' geometry,
    hence k_cog and the momentum height, change: the model is taken about the midpoint of that
    correction (a midpoint rule for the nonlinear step). The paper's COG correction r_err of eqs.
    14-16 serves as the guess of the step, and the model is measured, every
    ``AUTO_MODEL_STRIDE_S``, about the current path plus half of it (the torso's step is about
    k_cog ≈ 1.2 times r_err, so this is a little before the midpoint; on the built-in motions a
    measured guess placed it no better).

    Returns:
        k_cog (T, 2), dimensionless, and the effective COG heights z_eff (T, 2), m, of eq. 12
        (:mod:`h5gym.equilibrium.auto_gain`).

    Raises:
        InfeasibleMotionError: a probe leaves a limb's reach.
    """
    guess = cog_correction(evaluation.error[:, :2], evaluation.cog_height, evaluation.cog_height_acc, wbt.dt)
    midpoint = evaluation.torso_pos.copy()
    midpoint[:, :2] += 0.5 * guess
    k_cog, extra = measure_auto_model(wbt, evaluator, midpoint)
    return k_cog, evaluation.cog_height[:, None] + extra


def equilibrate_preview_control(
    wbt: WholeBodyTrajectory, preview_s: float = 1.6, stages: int = 1, threads: int = 1
) -> EquilibrationResult:
    """The baseline: the COG path of cart-table preview control (Kajita et al. 2003), same IK.

    The preview controller plans the COG for the desired ZMP with a constant COG height (the input's
    mean height above the support plane); the torso is then placed, sample by sample, so that the
    model's COG follows that plan (:func:`~h5gym.equilibrium.static.static_balance` with the plan
    as target). The multibody ZMP of the result shows the simple model's error that the paper's
    iteration removes.

    With ``stages=2`` this is Kajita et al.'s two-stage preview control (the preview dynamics
    filter of hrpsys): the multibody ZMP error of the first stage's result, p* - p, is the
    reference of a second preview controller (same gains, starting at rest at zero), whose COG
    path is added to the first plan before the torso is placed again. ``error_history_mm`` then
    holds the input's E, the first stage's and the second's.

    Raises:
        SettingError: ``preview_s``, the preview horizon in s, is negative, or ``stages`` is not
            1 or 2 (also a ValueError).
    """
    if not preview_s >= 0.0:
        raise SettingError("preview_s", f"must be >= 0 s, got {preview_s}")
    if stages not in (1, 2):
        raise SettingError("stages", f"must be 1 or 2, got {stages}")
    start = time.perf_counter()
    wbt.validate()
    evaluator, first = _evaluate_input(wbt, threads)
    cog0 = evaluator.cog(first.q[:1])[0]
    height = float(first.cog_height.mean())
    plan = preview_control_cog(wbt.zmp_ref[:, :2], height, wbt.dt, cog0_xy=cog0[:2], preview_s=preview_s)
    target = plan.cog
    out = static_balance(wbt, target_xy=target)
    result = evaluate_zmp(wbt, evaluator, out.torso_pos)
    history = [first.mean_error * 1e3, result.mean_error * 1e3]
    if stages == 2:
        second = preview_control_cog(
            result.error[:, :2], height, wbt.dt, cog0_xy=np.zeros(2), gains=plan.gains
        )
        out = static_balance(wbt, target_xy=target + second.cog)
        result = evaluate_zmp(wbt, evaluator, out.torso_pos)
        history.append(result.mean_error * 1e3)
    return EquilibrationResult(
        wbt=out,
        q=result.q,
        zmp=result.zmp,
        input_zmp=first.zmp,
        input_torso=wbt.torso_pos.copy(),
        error_history_mm=history,
        iterations=stages,
        stop_reason="single_pass",
        elapsed_s=time.perf_counter() - start,
        k_cog=np.ones((len(wbt), 2)),
        method="preview_control" if stages == 1 else "preview_control2",
        gain_mode="none",
    )


def equilibrate_preview_control2(
    wbt: WholeBodyTrajectory, preview_s: float = 1.6, threads: int = 1
) -> EquilibrationResult:
    """Two-stage preview control (Kajita et al. 2003): :func:`equilibrate_preview_control` with
    ``stages=2``."""
    return equilibrate_preview_control(wbt, preview_s, stages=2, threads=threads)
