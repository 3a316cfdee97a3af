"""LIPM / cart-table preview control of the ZMP (Kajita et al. 2003), the baseline COG generator.

The COG moves at constant height z_c; per horizontal axis its state is x = (x, ẋ, ẍ) (m, m/s,
m/s²) and the input is the jerk u = x⃛ (m/s³), held constant over each sample period Δt:

    x(k+1) = A x(k) + B u(k),      p(k) = C x(k) = x(k) - (z_c / g) ẍ(k),

the cart-table ZMP p. The controller of Katayama et al. (1985), as used by Kajita et al. (2003),
minimises

    J = Σ_k  Q e(k)² + R Δu(k)²,       e(k) = p(k) - p_ref(k),

on the augmented (error-integral) system X(k) = (e(k), Δx(k)), whose Riccati solution P gives

    u(k) = -G_i Σ_{i ≤ k} e(i) - G_x x(k) + Σ_{j=1..N} G_d(j) p_ref(k+j).

The preview gains G_d here carry the sign of the feed-forward (G_d = -G_p of Kajita 2003), so they
are positive, G_d(1) = G_i, and Σ_j G_d(j) → G_x[0] as the horizon N grows: at rest on a constant
reference the feed-forward cancels the state feedback, so the static gain from reference to ZMP is 1.
The law is applied in its incremental form (summed Δu), which treats the reference as constant
beyond the preview horizon and is exactly translation invariant for any N, including N = 0.

Frames and units: world frame, x forward, y left; m, s. Both horizontal axes are solved at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.linalg import solve_discrete_are

from h5gym.dynamics.zmp import GRAVITY


@dataclass(frozen=True)
class PreviewGains:
    """Discrete cart-table model and the optimal preview-control gains for it.

    Attributes:
        cog_height_m: COG height z_c above the floor, m.
        dt_s: sample period Δt, s.
        q_weight: weight Q of the squared ZMP error, 1/m².
        r_weight: weight R of the squared jerk increment, s⁶/m².
        A: state transition of x = (x, ẋ, ẍ) over Δt, (3, 3).
        B: input (jerk, m/s³) matrix, (3, 1).
        C: output matrix to the cart-table ZMP, (1, 3): p = x - (z_c / g) ẍ.
        riccati: solution P of the discrete algebraic Riccati equation of the augmented system, (4, 4).
        Gi: integral-action gain on Σ e, (m/s³)/m.
        Gx: state feedback gain, (1, 3).
        Gd: preview gains on p_ref(k+1) ... p_ref(k+N), (N,), feed-forward sign (see module doc).
    """

    cog_height_m: float
    dt_s: float
    q_weight: float
    r_weight: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    riccati: np.ndarray
    Gi: float
    Gx: np.ndarray
    Gd: np.ndarray

    @property
    def preview_steps(self) -> int:
        """Preview horizon N, samples."""
        return len(self.Gd)

    def augmented_system(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The augmented system of state (e, Δx) and its weights: Ã (4, 4), B̃ (4, 1), Q̃ (4, 4), R (1, 1).

        Ã = [[1, C A], [0, A]], B̃ = [[C B], [B]], Q̃ = diag(Q, 0, 0, 0); P solves its DARE.
        """
        return _augmented_system(self.A, self.B, self.C, self.q_weight, self.r_weight)


def _augmented_system(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, q_weight: float, r_weight: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    a_aug = np.zeros((4, 4))
    a_aug[0, 0] = 1.0
    a_aug[0, 1:] = (c @ a)[0]
    a_aug[1:, 1:] = a
    b_aug = np.vstack([c @ b, b])
    q_aug = np.zeros((4, 4))
    q_aug[0, 0] = q_weight
    return a_aug, b_aug, q_aug, np.array([[r_weight]])


@dataclass(frozen=True)
class PreviewResult:
    """COG trajectory produced by preview control, world frame.

    Attributes:
        cog: horizontal COG position (x, y), m, (T, 2).
        cog_vel: its velocity, m/s, (T, 2).
        cog_acc: its acceleration, m/s², (T, 2).
        zmp: cart-table ZMP p = cog - (z_c / g) cog_acc, m, (T, 2).
        gains: the gains used.
    """

    cog: np.ndarray
    cog_vel: np.ndarray
    cog_acc: np.ndarray
    zmp: np.ndarray
    gains: PreviewGains


def cart_table_model(cog_height_m: float, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete cart-table model (A (3, 3), B (3, 1), C (1, 3)) for COG height z_c, m, and Δt, s."""
    dt = dt_s
    a = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    b = np.array([[dt**3 / 6.0], [0.5 * dt * dt], [dt]])
    c = np.array([[1.0, 0.0, -cog_height_m / GRAVITY]])
    return a, b, c


def preview_gains(
    cog_height_m: float, dt_s: float, preview_s: float = 1.6, q_weight: float = 1.0, r_weight: float = 1e-6
) -> PreviewGains:
    """Optimal preview-control gains of the cart-table model (Katayama et al. 1985, Kajita et al. 2003).

    Args:
        cog_height_m: COG height z_c above the floor, m (> 0).
        dt_s: sample period Δt, s (> 0).
        preview_s: preview horizon, s (≥ 0); N = round(preview_s / Δt) preview gains.
        q_weight: weight Q of the squared ZMP error (> 0).
        r_weight: weight R of the squared jerk increment (> 0).

    Raises:
        ValueError: a non-positive height, period or weight, or a negative horizon.
    """
    if cog_height_m <= 0.0 or dt_s <= 0.0:
        raise ValueError(f"cog_height_m and dt_s must be positive, got {cog_height_m} and {dt_s}")
    if preview_s < 0.0:
        raise ValueError(f"preview_s must be >= 0, got {preview_s}")
    if q_weight <= 0.0 or r_weight <= 0.0:
        raise ValueError(f"q_weight and r_weight must be positive, got {q_weight} and {r_weight}")
    a, b, c = cart_table_model(cog_height_m, dt_s)
    a_aug, b_aug, q_aug, r_aug = _augmented_system(a, b, c, q_weight, r_weight)
    p = solve_discrete_are(a_aug, b_aug, q_aug, r_aug)
    s = r_aug + b_aug.T @ p @ b_aug  # (1, 1)
    k = np.linalg.solve(s, b_aug.T @ p @ a_aug)  # (1, 4) = [G_i, G_x]
    a_closed = a_aug - b_aug @ k
    # G_d(j) = (R + B̃ᵀPB̃)⁻¹ B̃ᵀ (Ãcᵀ)^(j-1) P Ĩ with Ĩ = (1, 0, 0, 0); G_d(1) = G_i.
    n = round(preview_s / dt_s)
    gd = np.empty(n)
    x = p[:, :1].copy()  # P Ĩ
    for j in range(n):
        gd[j] = (b_aug.T @ x)[0, 0] / s[0, 0]
        x = a_closed.T @ x
    return PreviewGains(
        cog_height_m, dt_s, q_weight, r_weight, a, b, c, p, float(k[0, 0]), k[:, 1:].copy(), gd
    )


def preview_control_cog(
    zmp_ref_xy: np.ndarray,
    cog_height_m: float,
    dt_s: float,
    cog0_xy: np.ndarray | None = None,
    preview_s: float = 1.6,
    q_weight: float = 1.0,
    r_weight: float = 1e-6,
    gains: PreviewGains | None = None,
) -> PreviewResult:
    """COG trajectory whose cart-table ZMP tracks ``zmp_ref_xy``, by preview control.

    The COG starts at rest at ``cog0_xy`` (default: the first reference ZMP), as if the reference had
    held its first value before t = 0; beyond the last sample the reference holds its last value.

    Args:
        zmp_ref_xy: desired ZMP (x, y) in the world frame, m, sampled every Δt, (T, 2).
        cog_height_m: constant COG height z_c above the floor, m.
        dt_s: sample period Δt, s.
        cog0_xy: initial horizontal COG position, m, (2,).
        preview_s: preview horizon, s (0 disables the preview).
        q_weight: weight Q of the squared ZMP error.
        r_weight: weight R of the squared jerk increment.
        gains: precomputed gains (from :func:`preview_gains`) for this z_c and Δt; overrides
            ``preview_s``, ``q_weight`` and ``r_weight``.

    Raises:
        ValueError: ``zmp_ref_xy`` is not (T, 2) with T ≥ 1, or ``gains`` is for another z_c or Δt.
    """
    ref = np.asarray(zmp_ref_xy, dtype=float)
    if ref.ndim != 2 or ref.shape[1] != 2 or len(ref) == 0:
        raise ValueError(f"zmp_ref_xy must have shape (T, 2) with T >= 1, got {ref.shape}")
    if gains is None:
        gains = preview_gains(cog_height_m, dt_s, preview_s, q_weight, r_weight)
    elif gains.cog_height_m != cog_height_m or gains.dt_s != dt_s:
        raise ValueError(
            f"gains are for z_c = {gains.cog_height_m} m, dt = {gains.dt_s} s, "
            f"not z_c = {cog_height_m} m, dt = {dt_s} s"
        )
    n_samples, n_preview = len(ref), gains.preview_steps
    x0 = ref[0] if cog0_xy is None else np.asarray(cog0_xy, dtype=float).reshape(2)

    # Feed-forward f(k) = Σ_j G_d(j) (p_ref(k+j) - p_ref(j-1)): the summed incremental law.
    if n_preview:
        padded = np.concatenate([ref, np.repeat(ref[-1:], n_preview, axis=0)])
        feedforward = sliding_window_view(padded[1:], n_preview, axis=0) @ gains.Gd  # (T, 2)
        feedforward -= gains.Gd @ padded[:n_preview]
    else:
        feedforward = np.zeros_like(ref)

    # Closed loop on ξ(k) = (Σ_{i<k} e(i), x(k)) per axis: ξ(k+1) = M ξ(k) + D(k), with
    # u(k) = -G_i (Σ_{i<k} e(i) + C x(k) - p_ref(k)) - G_x (x(k) - x(0)) + f(k).
    a, b, c, gi, gx = gains.A, gains.B, gains.C, gains.Gi, gains.Gx
    m = np.zeros((4, 4))
    m[0, 0] = 1.0
    m[0, 1:] = c[0]
    m[1:, 0] = -gi * b[:, 0]
    m[1:, 1:] = a - b @ (gi * c + gx)
    drive = np.zeros((n_samples, 4, 2))
    drive[:, 0] = -ref
    drive[:, 1:] = b[None, :, :] * (gi * ref + feedforward + gx[0, 0] * x0)[:, None, :]
    xi = np.empty((n_samples, 4, 2))
    xi[0] = 0.0
    xi[0, 1] = x0
    for k in range(n_samples - 1):
        xi[k + 1] = m @ xi[k] + drive[k]
    state = xi[:, 1:]
    return PreviewResult(
        cog=state[:, 0].copy(),
        cog_vel=state[:, 1].copy(),
        cog_acc=state[:, 2].copy(),
        zmp=np.einsum("j,tjk->tk", c[0], state),
        gains=gains,
    )
