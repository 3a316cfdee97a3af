"""``h5gym generate``: the trajectory file, --json, --max-iter 0, --set, --plots, failures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from h5gym.cli import main
from h5gym.dynamics.zmp import multibody_zmp
from h5gym.trajfile import load_trajectory

WALK = "plugin: walk\nrobot: h5\nparams: {steps: 2, step_length: 0.15}\ngenerator: {gain: 0.5, tol_mm: 1.0}\n"
KEYS = {
    "t",
    "q",
    "joint_names",
    "zmp_ref",
    "zmp",
    "support_normal",
    "contact_names",
    "contacts",
    "robot_urdf",
    "meta",
}


@pytest.fixture()
def motion(tmp_path: Path) -> Path:
    path = tmp_path / "walk.yaml"
    path.write_text(WALK)
    return path


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_generate_writes_the_trajectory_file(
    motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "walk.npz"
    code, stdout, _ = _run(capsys, "generate", str(motion), "-o", str(out), "--json")
    assert code == 0
    line = json.loads(stdout.strip().splitlines()[-1])
    for key in ("iterations", "stop_reason", "error_history_mm", "final_error_mm", "elapsed_s", "duration_s"):
        assert key in line
    assert line["stop_reason"] == "tolerance" and line["final_error_mm"] <= 1.0
    with np.load(out, allow_pickle=False) as data:
        assert set(data.files) >= KEYS
    traj = load_trajectory(out)
    assert traj.meta["error_history_mm"] == pytest.approx(line["error_history_mm"], abs=1e-3)
    # the stored ZMP is the multibody ZMP of the stored motion (recomputed on the file's own robot)
    zmp, _ = multibody_zmp(traj.robot(), traj.q, traj.dt, traj.zmp_ref, traj.support_normal)
    assert np.abs(zmp - traj.zmp)[1:-1].max() < 2e-3
    assert np.linalg.norm(traj.zmp_ref - zmp, axis=1)[1:-1].mean() < 1.1e-3


def test_max_iter_zero_writes_the_input(
    motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    raw, done = tmp_path / "raw.npz", tmp_path / "done.npz"
    assert _run(capsys, "generate", str(motion), "-o", str(raw), "--max-iter", "0")[0] == 0
    assert _run(capsys, "generate", str(motion), "-o", str(done))[0] == 0
    a, b = load_trajectory(raw), load_trajectory(done)
    assert a.meta["iterations"] == 0
    np.testing.assert_array_equal(a.zmp_ref, b.zmp_ref)
    assert np.linalg.norm(a.zmp_ref - a.zmp, axis=1).mean() > 0.05  # the input is far from equilibrium
    assert np.abs(a.q[:, :2] - b.q[:, :2]).max() > 0.01  # and the generator moved the torso


def test_set_overrides_a_parameter(motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, _ = _run(
        capsys, "generate", str(motion), "-o", str(tmp_path / "w.npz"), "--set", "steps=4", "--json"
    )
    assert code == 0
    assert json.loads(stdout.strip().splitlines()[-1])["duration_s"] == pytest.approx(2 + 5 + 0.2)


def test_unreachable_step_is_reported_and_nothing_is_written(
    motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "far.npz"
    # 0.2 m is within the schema (reachable with a lower torso), not at the standing torso height
    code, _, err = _run(capsys, "generate", str(motion), "-o", str(out), "--set", "step_length=0.2")
    assert code == 2
    assert "limb " in err and "t = " in err and "out of reach" in err
    assert f"{motion}: walk steps=2 step_length=0.2: " in err and "step_length, " in err
    assert "Traceback" not in err
    assert not out.exists() and not list(tmp_path.glob("*.npz"))


def test_plots_and_baseline(motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, _ = _run(
        capsys,
        "generate",
        str(motion),
        "-o",
        str(tmp_path / "pc.npz"),
        "--method",
        "preview_control",
        "--plots",
        str(tmp_path / "plots"),
        "--json",
    )
    assert code == 0
    line = json.loads(stdout.strip().splitlines()[-1])
    assert line["stop_reason"] == "single_pass"
    assert line["final_error_mm"] > 1.0
    for path in line["plots"]:
        assert Path(path).stat().st_size > 10_000


@pytest.mark.parametrize("name", ["walk", "step_down", "squat", "stand_up_arms"])
def test_every_builtin_motion_generates_with_plots(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from h5gym.motion.builtin_files import motion_file_path

    code, stdout, _ = _run(
        capsys,
        "generate",
        str(motion_file_path(name)),
        "-o",
        str(tmp_path / f"{name}.npz"),
        "--plots",
        str(tmp_path),
        "--json",
    )
    assert code == 0
    line = json.loads(stdout.strip().splitlines()[-1])
    assert line["stop_reason"] == "tolerance" and line["final_error_mm"] <= 1.0
    assert len(line["plots"]) == 3 and all(Path(p).exists() for p in line["plots"])


def _json(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, object]:
    code, stdout, _ = _run(capsys, *args, "--json")
    assert code == 0
    line: dict[str, object] = json.loads(stdout.strip().splitlines()[-1])
    return line


def test_gain_auto_reports_its_mode_and_gains(
    motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "w.npz"
    auto = _json(capsys, "generate", str(motion), "-o", str(out), "--gain", "auto")
    assert auto["gain_mode"] == "auto" and auto["fallback_reason"] is None
    gains = auto["gains"]
    assert isinstance(gains, list) and len(gains) == auto["evaluations"] - 1  # type: ignore[operator]
    assert load_trajectory(out).meta["gain_mode"] == "auto"
    fixed = _json(capsys, "generate", str(motion), "-o", str(out), "--gain", "0.5")
    assert fixed["gain_mode"] == "fixed" and fixed["gains"] == [[0.5, 0.5]] * fixed["iterations"]  # type: ignore[operator]
    assert auto["evaluations"] < fixed["evaluations"]  # type: ignore[operator]


def test_gain_auto_in_the_motion_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "walk.yaml"
    path.write_text(WALK.replace("gain: 0.5", "gain: auto"))
    line = _json(capsys, "generate", str(path), "-o", str(tmp_path / "w.npz"))
    assert line["gain_mode"] == "auto" and line["final_error_mm"] <= 1.0  # type: ignore[operator]


def test_threads_1_and_2_write_the_same_trajectory(
    motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    one, two = tmp_path / "one.npz", tmp_path / "two.npz"
    assert _json(capsys, "generate", str(motion), "-o", str(one), "--threads", "1")["threads"] == 1
    assert _json(capsys, "generate", str(motion), "-o", str(two), "--threads", "2")["threads"] == 2
    a, b = load_trajectory(one), load_trajectory(two)
    np.testing.assert_allclose(b.q, a.q, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(b.zmp, a.zmp, rtol=0.0, atol=1e-12)


def test_two_stage_preview_control(motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "w.npz")
    two = _json(capsys, "generate", str(motion), "-o", out, "--method", "preview_control2")
    one = _json(capsys, "generate", str(motion), "-o", out, "--method", "preview_control")
    assert two["method"] == "preview_control2" and two["gain_mode"] == "none"
    assert two["final_error_mm"] < one["final_error_mm"]  # type: ignore[operator]


@pytest.mark.parametrize(("flag", "value"), [("--gain", "fast"), ("--threads", "0")])
def test_bad_gain_or_threads_is_one_line(
    flag: str, value: str, motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = main(["generate", str(motion), "-o", str(tmp_path / "w.npz"), flag, value])
    except SystemExit as exc:  # argparse's own check
        code = int(str(exc.code))
    assert code == 2
    assert flag in capsys.readouterr().err
