"""h5gym.eval: the intervals, the episode figures on synthetic records, ``h5gym play`` against the
rollout on one real episode, and the push bisection."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from h5gym.eval import EpisodeRecord, bisect_survival, mean_ci, rollout, wilson


def _wilson_roots(k: int, n: int, confidence: float) -> tuple[float, float]:
    """The Wilson bounds as the roots in p of (k/n − p)² = z² p (1 − p) / n."""
    z = stats.norm.ppf(0.5 + confidence / 2)
    phat = k / n
    roots = np.roots([1 + z * z / n, -(2 * phat + z * z / n), phat * phat])
    lo, hi = sorted(float(np.real(r)) for r in roots)
    return lo, hi


@pytest.mark.parametrize(("k", "n", "confidence"), [(3, 10, 0.95), (1, 7, 0.95), (12, 20, 0.9)])
def test_wilson_interval_solves_the_score_equation(k: int, n: int, confidence: float) -> None:
    """The bounds are the two roots of the score equation (an independent closed form)."""
    assert wilson(k, n, confidence) == pytest.approx(_wilson_roots(k, n, confidence), abs=1e-12)


def test_wilson_interval_at_hand_computed_values() -> None:
    """95 % bounds computed by hand with z = 1.959964; k = 0 and k = n pinned to 0 and 1; n = 0 is (0, 1)."""
    assert wilson(0, 10) == pytest.approx((0.0, 0.277533), abs=1e-6)
    assert wilson(5, 10) == pytest.approx((0.236593, 0.763407), abs=1e-6)
    assert wilson(10, 10) == pytest.approx((0.722467, 1.0), abs=1e-6)
    assert wilson(0, 0) == (0.0, 1.0)


def test_mean_interval_is_scipys_t_interval() -> None:
    """Mean ± t(n − 1) s / √n as scipy.stats.t.interval gives it, over the finite values only."""
    values = [0.3, 1.7, 2.2, 4.1, math.nan, 2.9, math.inf]
    finite = np.array([0.3, 1.7, 2.2, 4.1, 2.9])
    for confidence in (0.95, 0.8):
        m, lo, hi = mean_ci(values, confidence)
        expected = stats.t.interval(confidence, len(finite) - 1, loc=finite.mean(), scale=stats.sem(finite))
        assert m == pytest.approx(finite.mean(), abs=1e-12)
        assert (lo, hi) == pytest.approx(expected, abs=1e-12)
    assert mean_ci([4.0, math.nan]) == (4.0, None, None)
    m, lo, hi = mean_ci([math.nan])
    assert math.isnan(m) and lo is None and hi is None


def _record(torso_end: tuple[float, float], planned: tuple[float, float]) -> EpisodeRecord:
    """Three steps: the second airborne (ZMP NaN, margin −inf), the ZMP 3 mm and 4 mm off elsewhere."""
    zmp_desired = np.zeros((3, 3))
    zmp = np.array([[0.003, 0.0, 0.0], [math.nan, math.nan, math.nan], [0.0, -0.004, 0.0]])
    torso = np.array([[0.1, 0.2, 0.6], [0.3, 0.2, 0.6], [0.1 + torso_end[0], 0.2 + torso_end[1], 0.6]])
    return EpisodeRecord(
        name="synthetic",
        t=np.array([0.005, 0.01, 0.015]),
        zmp=zmp,
        zmp_desired=zmp_desired,
        torso=torso,
        torso_desired=torso.copy(),
        margin=np.array([0.02, -math.inf, -0.001]),
        torso_start=np.array([0.1, 0.2, 0.6]),
        fell=True,
        planned_displacement=np.asarray(planned, dtype=float),
    )


def test_distance_is_the_displacement_along_the_plan() -> None:
    """Torso moved (0.8, 0.3) m: along a plan of (2, 0) m that is 0.8 m, not the 0.854 m of the norm;
    along a plan of (−1, 1) m it is −0.354 m; a plan under 1 cm (in place) gives the norm."""
    assert _record((0.8, 0.3), (2.0, 0.0)).distance_m == pytest.approx(0.8, abs=1e-12)
    assert _record((0.8, 0.3), (-1.0, 1.0)).distance_m == pytest.approx(-0.5 / math.sqrt(2), abs=1e-12)
    assert _record((0.8, 0.3), (0.005, 0.0)).distance_m == pytest.approx(math.hypot(0.8, 0.3), abs=1e-12)
    assert _record((0.8, 0.3), (2.0, 0.0)).planned_distance_m == 2.0


def test_zmp_and_margin_figures_leave_out_airborne_steps() -> None:
    """RMS over the two finite ZMP steps (3 and 4 mm: √12.5 mm), minimum over the finite margins
    (−1 mm), inside share over all three steps (1/3), time and fall of the last step."""
    m = _record((0.8, 0.3), (2.0, 0.0)).metrics()
    assert m["zmp_rms_mm"] == pytest.approx(math.sqrt(12.5), abs=1e-9)
    assert m["support_margin_min_mm"] == pytest.approx(-1.0, abs=1e-12)
    assert m["zmp_inside_share"] == pytest.approx(1 / 3)
    assert m["fell"] is True and m["time_s"] == 0.015


def test_play_json_reports_the_rollout_figures(capsys: pytest.CaptureFixture[str]) -> None:
    """``h5gym play --json`` and :func:`rollout` on the same (truncated) walk: the same distance (the
    projection, which here differs from the norm of the displacement), ZMP RMS error and fall."""
    from h5gym.cli import main
    from h5gym.envs import make_env

    steps = 240
    assert main(["play", "walk", "--json", "--max-steps", str(steps)]) == 0
    played = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    env = make_env("walk")
    try:
        record, _ = rollout(env, seed=0, max_steps=steps)
    finally:
        env.close()
    assert len(record.t) == steps == played["steps"]
    norm = float(np.linalg.norm(record.torso[-1, :2] - record.torso_start[:2]))
    assert abs(norm - record.distance_m) > 1e-3, "the episode must tell projection from norm"
    assert played["distance_m"] == round(record.distance_m, 4)
    assert played["zmp_rms_error_mm"] == round(record.zmp_rms_mm, 2)
    assert played["fell"] is record.fell is False


def test_play_compare_plays_the_other_controller_on_the_same_episode(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """``h5gym play --controller dcm --compare torso_compliance``: the comparison's figures are those
    of the torso compliance's own rollout of the same seed, and one figure holds both."""
    from h5gym.cli import main
    from h5gym.envs import make_env

    steps = 120
    args = ["play", "walk", "--json", "--max-steps", str(steps), "--controller", "dcm"]
    assert main([*args, "--compare", "torso_compliance", "--plots", str(tmp_path)]) == 0
    played = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    env = make_env("walk", controller="torso_compliance")
    try:
        record, _ = rollout(env, seed=0, max_steps=steps)
    finally:
        env.close()
    assert played["compare"]["controller"] == "torso_compliance"
    assert played["compare"]["zmp_rms_error_mm"] == round(record.zmp_rms_mm, 2)
    assert played["zmp_rms_error_mm"] != played["compare"]["zmp_rms_error_mm"]
    assert [Path(f).name for f in played["files"]] == ["walk_play_zmp_dcm_vs_torso_compliance.png"]


@pytest.mark.parametrize("threshold", [0.0, 3.3, 17.25, 39.5])
def test_bisection_finds_a_monotone_threshold(threshold: float) -> None:
    """Survives up to ``threshold`` N·s: the result is a survived impulse within the tolerance of it."""
    tried: list[float] = []

    def survives(impulse: float) -> bool:
        tried.append(impulse)
        return impulse <= threshold

    found = bisect_survival(survives, hi=40.0, tol=1.0)
    assert found <= threshold < found + 1.0
    assert len(tried) <= 2 + math.ceil(math.log2(40.0))


def test_bisection_ends() -> None:
    """A fall without a push is 0; surviving the largest impulse is that impulse."""
    assert bisect_survival(lambda j: False, hi=40.0, tol=1.0) == 0.0
    assert bisect_survival(lambda j: True, hi=40.0, tol=1.0) == 40.0
