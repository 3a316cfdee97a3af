"""The equilibration generator: the tridiagonal system, the iteration, its stopping and its errors.

The accuracy of a result is checked by an independent computation (sums over the links of finite
differences of link poses, ``tests/reference.py``), not by the generator's own ZMP path.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from h5gym_plugins.walk import Walk
from reference import link_sum_zmp

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import GRAVITY
from h5gym.equilibrium import generator
from h5gym.equilibrium.generator import equilibrate, equilibrate_preview_control
from h5gym.equilibrium.tridiagonal import cog_correction
from h5gym.errors import H5GymError, InfeasibleMotionError, NotConvergedError
from h5gym.motion.authoring import assemble, flat, time_grid

DT = 0.005


def _walk(robot: Robot, **params: float) -> object:
    plugin = Walk()
    return plugin.build(plugin.Params(**params), robot, [], DT)


@pytest.fixture(scope="module")
def walk(h5: Robot):  # type: ignore[no-untyped-def]
    return _walk(h5, steps=3)


def test_tridiagonal_inverts_the_discrete_cart_table_relation() -> None:
    """d = r - z r̈/(z̈+g) with the 3-point stencil (and r = d at the ends): the solve returns r."""
    rng = np.random.default_rng(1)
    n = 400
    t = np.arange(n) * DT
    r = np.column_stack([0.05 * np.sin(2 * np.pi * 0.7 * t), 0.03 * np.cos(2 * np.pi * 1.3 * t) + 0.01])
    z = 0.7 + 0.02 * np.sin(t)
    zdd = rng.normal(0.0, 0.5, n)
    d = r.copy()
    d[1:-1] = r[1:-1] - (z[1:-1] / (zdd[1:-1] + GRAVITY))[:, None] * ((r[2:] - 2 * r[1:-1] + r[:-2]) / DT**2)
    np.testing.assert_allclose(cog_correction(d, z, zdd, DT), r, atol=1e-12)


def test_tridiagonal_end_rows_give_the_static_correction() -> None:
    """Eq. 16: b = 1, a = c = 0 at the ends, so r_err equals p_err at the first and last sample."""
    d = np.random.default_rng(2).normal(size=(50, 2))
    r = cog_correction(d, np.full(50, 0.7), np.zeros(50), DT)
    np.testing.assert_allclose(r[[0, -1]], d[[0, -1]], atol=1e-15)
    assert not np.allclose(r[1:-1], d[1:-1])


def test_walk_is_equilibrated_to_1mm_by_an_independent_computation(walk, h5: Robot) -> None:  # type: ignore[no-untyped-def]
    result = equilibrate(walk, gain=0.5, tol_mm=1.0)
    assert result.stop_reason == "tolerance"
    assert result.final_error_mm <= 1.0
    assert result.error_history_mm[0] > 50.0  # the statically stable input is far from equilibrium
    zmp = link_sum_zmp(h5, result.q, walk.dt, walk.zmp_ref, walk.support_normal)
    err = np.linalg.norm((walk.zmp_ref - zmp)[2:-2], axis=1)
    assert err.mean() * 1e3 <= 1.0
    # only the torso's horizontal position changed
    np.testing.assert_array_equal(result.wbt.torso_pos[:, 2], walk.torso_pos[:, 2])
    assert np.abs(result.wbt.torso_pos[:, :2] - walk.torso_pos[:, :2]).max() > 0.01


def test_contacts_stay_where_they_are(walk, h5: Robot) -> None:  # type: ignore[no-untyped-def]
    from h5gym.dynamics.kinematics import frame_poses

    result = equilibrate(walk)
    names = list(walk.end_effectors)
    pos, _ = frame_poses(h5, result.q[::20], [h5.limbs[n].end_effector for n in names])
    for k, name in enumerate(names):
        np.testing.assert_allclose(pos[:, k], walk.end_effectors[name].position[::20], atol=1e-9)


def test_higher_gain_converges_in_fewer_iterations(walk) -> None:  # type: ignore[no-untyped-def]
    counts = {k: equilibrate(walk, gain=k, tol_mm=5.0, max_iter=200).iterations for k in (0.1, 0.3, 0.5)}
    assert counts[0.5] <= 8
    assert counts[0.1] >= 2 * counts[0.5]
    assert counts[0.1] > counts[0.3] > counts[0.5]


def test_max_iter_zero_returns_the_input(walk) -> None:  # type: ignore[no-untyped-def]
    result = equilibrate(walk, max_iter=0)
    assert result.iterations == 0 and len(result.error_history_mm) == 1
    np.testing.assert_array_equal(result.wbt.torso_pos, walk.torso_pos)
    np.testing.assert_array_equal(result.zmp, result.input_zmp)


def test_max_iter_stops_the_iteration(walk) -> None:  # type: ignore[no-untyped-def]
    result = equilibrate(walk, gain=0.1, max_iter=3)
    assert result.stop_reason == "max_iter" and result.iterations == 3
    assert len(result.error_history_mm) == 4


def test_stall_rule_stops_when_progress_is_below_5_percent(walk) -> None:  # type: ignore[no-untyped-def]
    # with C = 0.95 and K = 0.1 each iteration removes about 10 %: a stricter C = 0.85 stalls at once
    result = equilibrate(walk, gain=0.1, stall_ratio=0.85)
    assert result.stop_reason == "stalled"
    hist = result.error_history_mm
    assert hist[-1] > 0.85 * hist[-2]
    assert result.final_error_mm == min(hist)


def test_divergence_raises_with_the_history(walk, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    """A torso correction three times too large (a wrong k_cog) overshoots: an error, not a result."""
    real = generator.measure_k_cog
    monkeypatch.setattr(generator, "measure_k_cog", lambda *a, **k: 3.0 * real(*a, **k))
    with pytest.raises(NotConvergedError) as info:
        equilibrate(walk, gain=0.7)
    hist = info.value.error_history_mm
    assert len(hist) >= 2 and hist[-1] > hist[-2]


def test_nan_raises(walk) -> None:  # type: ignore[no-untyped-def]
    bad = replace(walk, zmp_ref=np.where(np.arange(len(walk))[:, None] == 100, np.nan, walk.zmp_ref))
    with pytest.raises(H5GymError, match=r"non-finite|NaN"):
        equilibrate(bad)


def test_ik_failure_during_iteration_names_limb_and_time(h5: Robot) -> None:
    """A desired ZMP 0.3 m ahead of both feet needs the torso where the legs cannot follow."""
    t = time_grid(2.0, DT)
    n = len(t)
    soles = {}
    for name, y in (("left_leg", 0.09), ("right_leg", -0.09)):
        pos = np.zeros((n, 3))
        pos[:, :2] = (0.02, y)
        soles[name] = flat(pos)
    torso = np.tile([0.0, 0.0, h5.standing_torso_height], (n, 1))
    zmp = np.zeros((n, 3))
    zmp[:, 0] = 0.3
    wbt = assemble(
        h5,
        t,
        torso_pos=torso,
        end_effectors=soles,
        contacts={"l_sole": np.ones(n, bool), "r_sole": np.ones(n, bool)},
        zmp_ref=zmp,
    )
    with pytest.raises(InfeasibleMotionError) as info:
        equilibrate(wbt)
    assert info.value.limb in ("left_leg", "right_leg")
    assert info.value.time_s is not None and 0.0 <= info.value.time_s <= t[-1]


def test_settings_out_of_range_raise(walk) -> None:  # type: ignore[no-untyped-def]
    for kwargs in ({"gain": 0.0}, {"gain": 1.0}, {"tol_mm": 0.0}, {"max_iter": -1}):
        with pytest.raises(ValueError):
            equilibrate(walk, **kwargs)


def test_generator_is_robot_agnostic(second_humanoid: Robot) -> None:
    wbt = _walk(
        second_humanoid,
        steps=2,
        step_length=0.12,
        step_width=0.2,
        torso_height=second_humanoid.standing_torso_height - 0.04,
    )
    result = equilibrate(wbt)
    assert result.stop_reason == "tolerance" and result.final_error_mm <= 1.0
    zmp = link_sum_zmp(second_humanoid, result.q, wbt.dt, wbt.zmp_ref, wbt.support_normal)
    assert np.linalg.norm((wbt.zmp_ref - zmp)[2:-2], axis=1).mean() * 1e3 <= 1.0


def test_k_cog_is_measured_not_guessed(walk) -> None:  # type: ignore[no-untyped-def]
    """Heavy legs stay with the feet: the COG moves less than the torso, k_cog well above 1."""
    result = equilibrate(walk, max_iter=1)
    assert result.k_cog.min() > 1.1 and result.k_cog.max() < 2.5


def test_preview_control_leaves_the_simple_model_error(walk) -> None:  # type: ignore[no-untyped-def]
    ours = equilibrate(walk)
    baseline = equilibrate_preview_control(walk)
    assert baseline.stop_reason == "single_pass"
    assert baseline.final_error_mm >= 3.0 * ours.final_error_mm
    assert baseline.final_error_mm < 0.2 * baseline.error_history_mm[0]  # but it does most of the job


@pytest.mark.parametrize("gain", [0.5, "auto"])
def test_threads_1_and_2_give_the_same_result(walk, gain) -> None:  # type: ignore[no-untyped-def]
    one = equilibrate(walk, gain=gain, threads=1, progress=False)
    two = equilibrate(walk, gain=gain, threads=2, progress=False)
    np.testing.assert_allclose(two.q, one.q, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(two.zmp, one.zmp, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(two.error_history_mm, one.error_history_mm, rtol=0.0, atol=1e-9)
    assert two.iterations == one.iterations


@pytest.mark.parametrize("gain", [0.5, "auto"])
def test_result_configurations_are_those_of_its_torso_path(walk, gain) -> None:  # type: ignore[no-untyped-def]
    """q of the result (assembled at the end, into the input's array) is the IK of its torso path
    and its multibody ZMP is theirs, to the bit; the input trajectory is left as it was."""
    before = walk.configurations()
    result = equilibrate(walk, gain=gain, progress=False)
    assert result.iterations > 0
    np.testing.assert_array_equal(result.q, result.wbt.configurations())
    np.testing.assert_array_equal(result.q[:, :3], result.wbt.torso_pos)
    np.testing.assert_array_equal(walk.configurations(), before)
    evaluator, _ = generator._evaluate_input(walk)
    again = generator.evaluate_zmp(result.wbt, evaluator, result.wbt.torso_pos)
    np.testing.assert_array_equal(again.zmp, result.zmp)


def test_fixed_gain_records_its_gain_and_mode(walk) -> None:  # type: ignore[no-untyped-def]
    result = equilibrate(walk, gain=0.3, progress=False)
    assert result.gain_mode == "fixed" and result.auto_method is None
    assert result.gains == [(0.3, 0.3)] * (result.evaluations - 1)


def test_gain_and_threads_out_of_range_raise(walk) -> None:  # type: ignore[no-untyped-def]
    for kwargs in ({"gain": "fast"}, {"threads": 0}, {"auto_method": "newton"}):
        with pytest.raises(ValueError):
            equilibrate(walk, **kwargs)


def test_samples_of_a_trajectory_solve_like_the_whole(walk) -> None:  # type: ignore[no-untyped-def]
    """``wbt.at(idx)`` (repeats and any order, cached IK targets taken over or not) gives the
    configurations of the whole trajectory at those samples, to the bit."""
    idx = np.array([5, 0, 5, 17, len(walk) - 1])
    moved = walk.torso_pos + np.array([0.01, -0.02, 0.0])
    whole = walk.configurations(moved)  # caches the targets on ``walk``
    np.testing.assert_array_equal(walk.at(idx).configurations(moved[idx]), whole[idx])
    fresh = replace(walk, t=walk.t.copy())  # no cached targets: computed on the samples
    np.testing.assert_array_equal(fresh.at(idx).configurations(moved[idx]), whole[idx])
