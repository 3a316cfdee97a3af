"""The automatic gain: evaluations to 1 mm, its fallback to the fixed gain, and its estimators.

Accuracy is checked by the independent link-sum ZMP (``tests/reference.py``), not by the
generator's own path.
"""

from __future__ import annotations

import numpy as np
import pytest
from reference import link_sum_zmp
from test_builtin_motions import SECOND_HUMANOID_PARAMS

from h5gym.dynamics.robot import Robot
from h5gym.equilibrium import generator
from h5gym.equilibrium.auto_gain import AndersonGain, EstimateRejected, SecantGain
from h5gym.equilibrium.generator import FALLBACK_GAIN, equilibrate
from h5gym.motion.registry import get_plugin

MOTIONS = ("walk", "squat", "stand_up_arms", "step_down")


def _motion(name: str, robot: Robot, **params: object):  # type: ignore[no-untyped-def]
    plugin = get_plugin(name)()
    p = plugin.Params(**params)
    return plugin.build(p, robot, plugin.default_scene(p), 0.005)


def _independent_error_mm(robot: Robot, result) -> float:  # type: ignore[no-untyped-def]
    wbt = result.wbt
    zmp = link_sum_zmp(robot, result.q, wbt.dt, wbt.zmp_ref, wbt.support_normal)
    return float(np.linalg.norm((wbt.zmp_ref - zmp)[2:-2], axis=1).mean() * 1e3)


def _check_auto(robot: Robot, wbt, max_evaluations: int) -> None:  # type: ignore[no-untyped-def]
    result = equilibrate(wbt, progress=False)
    assert result.gain_mode == "auto", result.fallback_reason
    assert result.stop_reason == "tolerance" and result.final_error_mm <= 1.0
    assert result.evaluations <= max_evaluations, result.error_history_mm
    assert len(result.gains) == result.evaluations - 1
    assert _independent_error_mm(robot, result) <= 1.0


@pytest.mark.parametrize("name", MOTIONS)
def test_auto_gain_reaches_1mm_in_3_evaluations(name: str, h5: Robot) -> None:
    _check_auto(h5, _motion(name, h5), 3)


@pytest.mark.parametrize("name", MOTIONS)
def test_auto_gain_on_the_second_humanoid(name: str, second_humanoid: Robot) -> None:
    _check_auto(second_humanoid, _motion(name, second_humanoid, **SECOND_HUMANOID_PARAMS[name]), 3)


def test_auto_gain_beats_the_fixed_gain(h5: Robot) -> None:
    wbt = _motion("squat", h5)
    auto, fixed = equilibrate(wbt, progress=False), equilibrate(wbt, gain=0.5, progress=False)
    assert auto.evaluations < fixed.evaluations
    assert fixed.gain_mode == "fixed" and fixed.gains == [(0.5, 0.5)] * fixed.iterations


@pytest.mark.parametrize(
    ("extra_height_m", "reason"),
    [(-1.5, "automatic correction 1 took E"), (2.0, "secant scale")],
    ids=["correction-rejected", "estimate-rejected"],
)
def test_fallback_to_the_fixed_gain_on_a_motion_that_defeats_the_estimate(
    extra_height_m: float, reason: str, h5: Robot, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The squat with its limbs' angular momentum mis-measured (a height added to eq. 12): below
    the COG the correction points the wrong way and is set aside, above it the secant's scale
    leaves its range; either way the fixed gain finishes, and the result says so."""
    real = generator.measure_auto_model

    def mismeasured(*args: object, **kwargs: object) -> tuple[np.ndarray, np.ndarray]:
        k_cog, extra = real(*args, **kwargs)  # type: ignore[arg-type]
        return k_cog, extra + extra_height_m

    monkeypatch.setattr(generator, "measure_auto_model", mismeasured)
    wbt = _motion("squat", h5)
    result = equilibrate(wbt, progress=False)
    assert result.gain_mode == "fallback"
    assert result.fallback_reason and reason in result.fallback_reason
    k = result.gains.index((FALLBACK_GAIN, FALLBACK_GAIN))
    assert result.gains[k:] == [(FALLBACK_GAIN, FALLBACK_GAIN)] * (len(result.gains) - k)
    assert result.stop_reason == "tolerance" and result.final_error_mm <= 1.0
    assert _independent_error_mm(h5, result) <= 1.0
    if extra_height_m < 0.0:  # the rejected correction is in the history; the fixed gain restarts
        fixed = equilibrate(wbt, gain=FALLBACK_GAIN, progress=False)
        assert result.error_history_mm[1] > 0.95 * result.error_history_mm[0]
        assert result.error_history_mm[2:] == fixed.error_history_mm[1:]
        assert result.iterations == fixed.iterations + 1


def test_secant_scale_cancels_a_measured_response() -> None:
    """A response 1.25 times the model's on x and 0.8 times on y: the next scale is 0.8 and 1.25."""
    rng = np.random.default_rng(3)
    e0 = rng.normal(size=(200, 2))
    secant = SecantGain()
    model = lambda e: 2.0 * e  # noqa: E731  (any linear model step)
    secant.step(e0, np.zeros((200, 2)), model)
    e1 = e0 - np.array([1.25, 0.8]) * e0  # what the correction achieved
    step = secant.step(e1, np.zeros((200, 2)), model)
    np.testing.assert_allclose(secant.gains, (0.8, 1.25))
    np.testing.assert_allclose(step, np.array([0.8, 1.25]) * model(e1))


def test_secant_cancels_a_response_three_times_the_model() -> None:
    """A ZMP that moves three times as far as the model predicts on y (1.1 times on x): the first
    correction overshoots to -2 e on y, the second, at the scale 1 / 3 the secant measures, leaves
    nothing on a linear system (a scale the range accepts: a shortened step is the safe side)."""
    rng = np.random.default_rng(4)
    e0 = rng.normal(size=(120, 2))
    response = np.array([1.1, 3.0])
    secant = SecantGain()
    model = lambda e: 0.5 * e  # noqa: E731  (any linear model step)
    e1 = e0 - response * secant.step(e0, np.zeros((120, 2)), model) / 0.5
    e2 = e1 - response * secant.step(e1, np.zeros((120, 2)), model) / 0.5
    np.testing.assert_allclose(secant.gains, 1.0 / response)
    np.testing.assert_allclose(e2, 0.0, atol=1e-12)


def test_secant_rejects_a_response_out_of_range() -> None:
    e0 = np.ones((50, 2))
    secant = SecantGain()
    secant.step(e0, np.zeros((50, 2)), lambda e: e)
    with pytest.raises(EstimateRejected, match="outside"):
        secant.step(e0 + 3.0 * e0, np.zeros((50, 2)), lambda e: e)  # the error grew: response -3


def test_anderson_solves_a_linear_fixed_point_in_two_steps() -> None:
    """On x = A x + b per axis (a scalar map per axis), Anderson(1) lands on the fixed point."""
    target = np.column_stack([np.linspace(0.0, 1.0, 30), np.linspace(1.0, -1.0, 30)])
    response = np.array([1.3, 0.7])  # error e(x) = response (target - x), the model's step is e
    anderson, x = AndersonGain(), np.zeros((30, 2))
    for _ in range(2):
        x = x + anderson.step(response * (target - x), x, lambda e: e)
    np.testing.assert_allclose(x, target, atol=1e-12)


def test_the_model_probes_agree_with_the_separate_measurements(h5: Robot) -> None:
    """One set of probes (auto_gain.probe_model) gives the k_cog of measure_k_cog and the momentum
    height of measure_momentum_height, which probe the same displacements with separate calls (the
    angular momentum at the displaced rather than the base configuration: O(probe) apart)."""
    wbt = _motion("walk", h5)
    evaluator, _ = generator._evaluate_input(wbt)
    stride = generator.AUTO_MODEL_STRIDE_S
    k_cog, extra = generator.measure_auto_model(wbt, evaluator, stride_s=stride)
    k_ref = generator.measure_k_cog(wbt, evaluator, stride_s=stride)
    np.testing.assert_allclose(k_cog, k_ref, rtol=1e-9)
    extra_ref = generator.measure_momentum_height(wbt, evaluator, k_ref, stride_s=stride)
    assert np.abs(extra_ref).max() > 0.05  # the limbs' momentum matters: the comparison can fail
    np.testing.assert_allclose(extra, extra_ref, atol=0.01 * np.abs(extra_ref).max())
