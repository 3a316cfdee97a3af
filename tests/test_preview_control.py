"""Cart-table preview control (Kajita et al. 2003): each test is a property a wrong controller breaks."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from h5gym.dynamics.zmp import GRAVITY, second_difference
from h5gym.equilibrium.preview_control import cart_table_model, preview_control_cog, preview_gains

ZC = 0.814  # Kajita 2003's COG height, m
DT = 0.005  # s


def _step_reference(n: int = 800, at: int = 400) -> np.ndarray:
    ref = np.zeros((n, 2))
    ref[at:] = [0.10, 0.05]
    return ref


def _walk_reference(steps: int = 8) -> np.ndarray:
    """Lateral ZMP alternating ±0.09 m every 0.8 s, after 1.6 s and before 2.4 s of standing at 0."""
    t = np.arange(round((4.0 + 0.8 * steps) / DT)) * DT
    ref = np.zeros((len(t), 2))
    ref[:, 1] = np.where((t // 0.8).astype(int) % 2 == 0, 0.09, -0.09)
    ref[(t < 1.6) | (t >= 1.6 + 0.8 * steps), 1] = 0.0
    return ref


def _fd_zmp(cog: np.ndarray) -> np.ndarray:
    """Cart-table ZMP x - z_c ẍ / g with ẍ from 3-point differences of the COG positions alone."""
    return cog - ZC / GRAVITY * second_difference(cog, DT)


def _rms(error: np.ndarray) -> float:
    """Largest per-axis RMS of an error (T, 2), m."""
    return float(np.sqrt(np.mean(error**2, axis=0)).max())


def test_riccati_solution_satisfies_the_dare() -> None:
    gains = preview_gains(ZC, DT)
    a, b, q, r = gains.augmented_system()
    p = gains.riccati
    residual = a.T @ p @ a - p - a.T @ p @ b @ np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a) + q
    assert np.linalg.norm(residual) <= 1e-9 * np.linalg.norm(p)
    assert np.allclose(p, p.T, rtol=1e-12, atol=0.0)
    k = np.hstack([[[gains.Gi]], gains.Gx])
    assert max(abs(np.linalg.eigvals(a - b @ k))) < 1.0


@pytest.mark.parametrize("case", ["step", "walk"])
def test_cart_table_zmp_of_the_cog_tracks_the_reference(case: str) -> None:
    ref = _step_reference() if case == "step" else _walk_reference()
    result = preview_control_cog(ref, ZC, DT)
    error = _fd_zmp(result.cog)[1:-1] - ref[1:-1]
    jumps = np.flatnonzero(np.any(np.diff(ref, axis=0) != 0.0, axis=1)) + 1
    near_jump = np.any(np.abs(np.arange(len(ref))[1:-1, None] - jumps[None, :]) * DT < 0.05, axis=1)
    if case == "step":
        assert _rms(error) < 0.005
    else:
        # Each 0.18 m jump costs a few samples of centimetre error at Q = 1, R = 1e-6 even for the
        # exact LQ optimum (the next test), so the RMS over all samples is about 7 mm; 50 ms away
        # from the jumps it is under a millimetre.
        assert _rms(error[~near_jump]) < 0.001
        assert _rms(error) < 0.008
    assert np.max(np.abs(error[~near_jump])) < 0.0025
    np.testing.assert_allclose(result.zmp[1:-1], _fd_zmp(result.cog)[1:-1], atol=0.003)
    np.testing.assert_allclose(result.cog[-1], ref[-1], atol=1e-4)
    np.testing.assert_allclose(result.zmp[-1], ref[-1], atol=1e-4)
    np.testing.assert_allclose(result.cog_vel[-1], 0.0, atol=1e-3)


@pytest.mark.slow
def test_cog_is_the_optimum_of_the_batch_lq_problem() -> None:
    """With a long preview the controller is the minimiser of Σ Q e² + R Δu² over the whole walk."""
    ref = _walk_reference(steps=4)[:, 1]
    n = len(ref)
    a, b, c = cart_table_model(ZC, DT)
    impulse = np.empty(n)
    power = np.eye(3)
    for k in range(n):
        impulse[k] = (c @ power @ b)[0, 0]
        power = a @ power
    lower = np.arange(n)[:, None] - np.arange(n)[None, :] - 1
    to_zmp = np.where(lower >= 0, impulse[np.clip(lower, 0, None)], 0.0)  # p = to_zmp @ u from rest
    increments = np.eye(n) - np.eye(n, k=-1)
    jerk = scipy.linalg.lstsq(
        np.vstack([to_zmp, np.sqrt(1e-6) * increments]),
        np.concatenate([ref, np.zeros(n)]),
        lapack_driver="gelsy",
    )[0]
    # The gains decay with the slowest closed-loop pole (0.983 per step): 6 s reach the infinite
    # preview to 1e-10 m (1.6 s: 1.4 mm); the last second differs as the batch has no terminal cost.
    result = preview_control_cog(np.column_stack([np.zeros(n), ref]), ZC, DT, preview_s=6.0)
    np.testing.assert_allclose(result.zmp[:-200, 1], (to_zmp @ jerk)[:-200], atol=1e-8)


def test_controller_anticipates_only_with_preview() -> None:
    ref = _step_reference(at=400)
    with_preview = preview_control_cog(ref, ZC, DT, preview_s=1.6)
    without = preview_control_cog(ref, ZC, DT, preview_s=0.0)
    # Before the step the COG already swings toward it (by > 1 mm 0.3 s ahead)...
    assert np.all(with_preview.cog[340] > 0.001)
    assert np.all(np.diff(with_preview.cog[300:400, 0]) > 0.0)
    # ...without preview it stays put until the step has been seen, and only then lags behind.
    np.testing.assert_array_equal(without.cog[:401], 0.0)
    assert np.all(without.cog[402] > 0.0)
    rms_without = np.sqrt(np.mean((without.zmp[400:480] - ref[400:480]) ** 2))
    rms_with = np.sqrt(np.mean((with_preview.zmp[400:480] - ref[400:480]) ** 2))
    assert rms_without > 5.0 * rms_with


def test_preview_gains_shape_and_static_gain() -> None:
    gains = preview_gains(ZC, DT, preview_s=1.6, q_weight=1.0, r_weight=1e-6)
    gd = gains.Gd
    assert gains.preview_steps == len(gd) == 320
    # Positive, G_d(1) = G_i, one early peak, then a monotone decay to under 1 % at the horizon.
    assert np.all(gd > 0.0)
    assert gd[0] == pytest.approx(gains.Gi, rel=1e-12)
    peak = int(np.argmax(gd))
    assert peak * DT < 0.1
    assert np.all(np.diff(gd[peak:]) < 0.0)
    assert gd[-1] < 0.01 * gd[peak]
    # Static gain 1: at rest on a constant reference the feed-forward Σ G_d p_ref cancels the state
    # feedback G_x x, i.e. Σ G_d → G_x[0] as the horizon grows (and the truncated sum falls short).
    long = preview_gains(ZC, DT, preview_s=5.0)
    assert long.Gd.sum() == pytest.approx(long.Gx[0, 0], rel=1e-6)
    assert gd.sum() < gains.Gx[0, 0]
    np.testing.assert_allclose(long.Gd[:320], gd, rtol=1e-10)


@pytest.mark.parametrize("preview_s", [0.0, 0.4, 1.6])
def test_translation_invariance_and_rest(preview_s: float) -> None:
    """Shifting the reference and the start shifts the COG; at rest on a constant reference it stays."""
    ref = _walk_reference()
    base = preview_control_cog(ref, ZC, DT, preview_s=preview_s)
    offset = np.array([1.5, -0.7])
    shifted = preview_control_cog(ref + offset, ZC, DT, preview_s=preview_s)
    np.testing.assert_allclose(shifted.cog, base.cog + offset, atol=1e-9)
    still = preview_control_cog(np.tile(offset, (200, 1)), ZC, DT, preview_s=preview_s)
    np.testing.assert_allclose(still.cog, np.tile(offset, (200, 1)), atol=1e-12)


def test_start_off_the_reference_converges() -> None:
    ref = np.zeros((600, 2))
    result = preview_control_cog(ref, ZC, DT, cog0_xy=np.array([0.02, -0.01]))
    np.testing.assert_allclose(result.cog[0], [0.02, -0.01])
    np.testing.assert_allclose(result.cog[-1], 0.0, atol=1e-4)


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="shape"):
        preview_control_cog(np.zeros((10, 3)), ZC, DT)
    with pytest.raises(ValueError, match="positive"):
        preview_gains(-1.0, DT)
    with pytest.raises(ValueError, match="not z_c"):
        preview_control_cog(np.zeros((10, 2)), 0.7, DT, gains=preview_gains(ZC, DT))


def test_the_second_stage_reduces_the_first_stages_multibody_error(h5) -> None:  # type: ignore[no-untyped-def]
    """Kajita et al.'s two-stage preview control: the multibody ZMP error of the first stage's
    result, fed to a second preview stage, comes down, on the same input and IK."""
    from h5gym_plugins.walk import Walk

    from h5gym.equilibrium.generator import equilibrate_preview_control, equilibrate_preview_control2

    plugin = Walk()
    wbt = plugin.build(plugin.Params(steps=2), h5, [], 0.005)
    one, two = equilibrate_preview_control(wbt), equilibrate_preview_control2(wbt)
    assert two.method == "preview_control2" and len(two.error_history_mm) == 3
    assert two.error_history_mm[1] == pytest.approx(one.final_error_mm, rel=1e-12)  # stage one alone
    assert two.error_history_mm[2] < 0.5 * two.error_history_mm[1]
    np.testing.assert_array_equal(two.wbt.torso_pos[:, 2], wbt.torso_pos[:, 2])
