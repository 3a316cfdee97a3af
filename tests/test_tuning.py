"""Gain tuning (scripts/tune_controller.py) and the motion file's ``controller:`` block that the
environments read."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import h5gym  # noqa: F401  (registers the environments)
from h5gym.controllers import TUNABLE_GAINS, DcmGains, TorsoComplianceGains
from h5gym.envs import motion_controller_gains
from h5gym.errors import H5GymError, MotionSpecError
from h5gym.motion.loader import load_motion

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "tune_controller.py"
sys.path.insert(0, str(SCRIPT.parent))
import tune_controller  # noqa: E402

needs_tuning_extra = pytest.mark.skipif(
    importlib.util.find_spec("ray") is None or importlib.util.find_spec("optuna") is None,
    reason="the tuning needs the optional extra h5gym[ray] (Ray Tune, Optuna): make setup-ray",
)


def test_every_tunable_gain_is_a_gain_and_its_default_in_range() -> None:
    for name, gains in (("torso_compliance", TorsoComplianceGains()), ("dcm", DcmGains())):
        ranges = TUNABLE_GAINS[name]
        assert ranges and set(ranges) <= set(gains.__dataclass_fields__)
        for key, (lo, hi) in ranges.items():
            assert 0 <= lo < hi
            assert lo <= getattr(gains, key) <= hi, (name, key)


def test_tuning_seeds_are_not_evaluation_seeds() -> None:
    episodes = tune_controller.tuning_episodes(7)
    seeds = [s for _, s in episodes]
    assert seeds == list(range(10_000, 10_007))
    assert episodes[0][0].name == "nominal"
    # Every perturbation once before any repeats.
    names = [sc.name for sc, _ in episodes[1:6]]
    assert len(set(names)) == 5
    assert min(seeds) > 1000  # the benchmark's seeds run from --seed 0 over a few dozen


def test_score_puts_falls_first() -> None:
    ok = {"fell": False, "zmp_rms_mm": 900.0}
    fell = {"fell": True, "zmp_rms_mm": 1.0}
    assert tune_controller.score([ok])["score"] < tune_controller.score([fell])["score"]
    failed = {"failed": True, "error": "ValueError: x", "task": None}
    assert tune_controller.score([ok, failed])["falls"] == 1


def test_rounded_gains_stay_in_range() -> None:
    ranges = TUNABLE_GAINS["dcm"]
    gains = {k: hi - 1e-9 * (hi - lo) for k, (lo, hi) in ranges.items()}
    out = tune_controller.rounded(gains, ranges)
    assert all(ranges[k][0] <= v <= ranges[k][1] for k, v in out.items())


def test_write_gains_keeps_the_file_and_replaces_the_entry(tmp_path: Path) -> None:
    path = tmp_path / "walk.yaml"
    path.write_text("# a comment kept\nplugin: walk\nparams: {steps: 1}\ngenerator: {gain: 0.5}\n")
    tune_controller.write_gains(path, "dcm", {"k_p": 4.5, "force_gain": 0.00012}, "first")
    tune_controller.write_gains(path, "torso_compliance", {"k_zmp": 0.8}, "second")
    tune_controller.write_gains(path, "dcm", {"k_p": 5.0, "force_gain": 0.00001}, "third")
    text = path.read_text()
    assert text.startswith("# a comment kept\nplugin: walk\n")
    assert "  # third\n  dcm:" in text and "  # second\n  torso_compliance:" in text
    assert "first" not in text
    assert yaml.safe_load(text)["controller"] == {
        "dcm": {"k_p": 5.0, "force_gain": 0.00001},
        "torso_compliance": {"k_zmp": 0.8},
    }
    assert load_motion(path).file.controller["dcm"] == {"k_p": 5.0, "force_gain": 0.00001}
    assert motion_controller_gains(path, "torso_compliance") == {"k_zmp": 0.8}
    assert motion_controller_gains(path, "unknown") == {}


def test_write_gains_that_do_not_validate_leave_the_file(tmp_path: Path) -> None:
    path = tmp_path / "walk.yaml"
    path.write_text("plugin: walk\nparams: {steps: 1}\n")
    before = path.read_text()
    with pytest.raises(MotionSpecError):
        tune_controller.write_gains(path, "dcm", {"k_p": float("nan")}, "bad")  # nan: not a YAML float
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["walk.yaml"]


@pytest.mark.slow
def test_the_environment_plays_the_file_gains(short_walk: Path, tmp_path: Path) -> None:
    path = tmp_path / "short_walk.yaml"
    path.write_text(short_walk.read_text())
    tune_controller.write_gains(path, "dcm", {"k_p": 4.5}, "test")
    env = gym.make("H5Motion-v0", motion=str(path), controller="dcm")
    given = gym.make("H5Motion-v0", motion=str(path), controller="dcm", controller_gains={"k_p": 2.0})
    default = gym.make("H5Motion-v0", motion=str(short_walk), controller="dcm")
    gains = [e.get_wrapper_attr("controller").gains()["k_p"] for e in (env, given, default)]
    assert gains == [4.5, 2.0, DcmGains().k_p]
    bad = tmp_path / "bad.yaml"
    bad.write_text(short_walk.read_text() + "controller: {dcm: {kp: 4.0}}\n")
    with pytest.raises(
        H5GymError, match=r"bad.yaml: controller.dcm: dcm: unknown gain 'kp'; did you mean k_p"
    ):
        gym.make("H5Motion-v0", motion=str(bad), controller="dcm")
    for e in (env, given, default):
        e.close()


@needs_tuning_extra
@pytest.mark.slow
def test_a_three_trial_tuning_writes_gains_in_range(short_walk: Path, tmp_path: Path) -> None:
    path = tmp_path / "short_walk.yaml"
    path.write_text(short_walk.read_text())
    out = tmp_path / "out"
    command = ["--controller", "dcm", "--motion", str(path), "--trials", "3", "--episodes", "1"]
    run = subprocess.run(
        [sys.executable, str(SCRIPT), *command, "--jobs", "2", "--out", str(out)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    summary = json.loads((out / f"dcm_{path.stem}.json").read_text())
    done = [t for t in summary["trials"] if t["gains"] is not None]
    assert len(done) == 3
    assert summary["tuning_seeds"] == [10_000]
    ranges = TUNABLE_GAINS["dcm"]
    for trial in done:
        assert all(ranges[k][0] <= v <= ranges[k][1] for k, v in trial["gains"].items())
    assert summary["default_trial"] is not None  # the defaults were the first trial
    loaded = load_motion(path)  # the file still validates
    if summary["beats_defaults"]:
        written = loaded.file.controller["dcm"]
        assert written == summary["best"]["gains"]
        assert all(ranges[k][0] <= v <= ranges[k][1] for k, v in written.items())
        assert "# python scripts/tune_controller.py --controller dcm" in path.read_text()
    else:
        assert path.read_text() == short_walk.read_text()
