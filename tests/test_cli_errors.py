"""User errors of the ``h5gym`` commands: one line on stderr naming the flag or path, exit code 2.

Each case also checks that nothing was written (no output file, no temporary file left behind).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import h5gym
from h5gym.cli import main
from h5gym.cli._output import check_output_path
from h5gym.errors import H5GymError, OutputPathError, SettingError
from h5gym.motion.builtin_files import motion_file_path
from h5gym.motion.loader import load_motion
from h5gym.motion.registry import build_motion
from h5gym.trajfile import from_wbt, save_trajectory

WALK = "plugin: walk\nrobot: h5\nparams: {steps: 1}\ngenerator: {gain: 0.5, tol_mm: 1.0}\n"


@pytest.fixture()
def motion(tmp_path: Path) -> Path:
    path = tmp_path / "walk.yaml"
    path.write_text(WALK)
    return path


def _fails(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    """Run ``h5gym ARGS``; check exit code 2 and a one-line stderr without traceback; the line."""
    code = main(list(args))
    _, err = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize(
    ("flag", "value", "expected"),
    [
        ("--gain", "1.5", "--gain: must be < 1, got 1.5"),
        ("--gain", "0", "--gain: must be > 0, got 0.0"),
        ("--tol-mm", "-1", "--tol-mm: must be > 0, got -1.0"),
        ("--max-iter", "-3", "--max-iter: must be >= 0, got -3"),
    ],
)
def test_out_of_range_flag_is_one_line(
    flag: str, value: str, expected: str, motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "x.npz"
    line = _fails(capsys, "generate", str(motion), "-o", str(out), flag, value)
    assert line == f"h5gym generate: error: {expected}"
    assert not out.exists() and list(tmp_path.iterdir()) == [motion]


@pytest.mark.parametrize(
    ("output", "reason"),
    [
        ("x.txt", "must end in .npz"),
        ("some_file/x.npz", "some_file is a file, not a folder"),
        ("some_file/deeper/x.npz", "some_file is a file, not a folder"),
        ("folder.npz", "is a folder, not a file"),
    ],
)
def test_bad_output_path_is_one_line(
    output: str,
    reason: str,
    motion: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "some_file").write_text("not a folder\n")
    (tmp_path / "folder.npz").mkdir()
    before = sorted(tmp_path.rglob("*"))
    line = _fails(capsys, "generate", str(motion), "-o", output)
    assert line.startswith(f"h5gym generate: error: -o/--output {output}: ")
    assert line.endswith(reason)
    assert sorted(tmp_path.rglob("*")) == before


def test_unwritable_output_folder_is_one_line(motion: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line = _fails(capsys, "generate", str(motion), "-o", "/proc/x.npz")
    assert line.startswith("h5gym generate: error: -o/--output /proc/x.npz: cannot write in /proc: ")
    assert not Path("/proc/x.npz").exists()


def test_output_path_is_checked_before_the_equilibration(
    motion: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("generated before checking the output path")

    monkeypatch.setattr("h5gym.pipeline.generate", never)
    _fails(capsys, "generate", str(motion), "-o", str(tmp_path / "x.txt"))


def test_check_output_path(tmp_path: Path) -> None:
    # Missing folders are fine (the writer makes them) and nothing is created by the check.
    assert check_output_path(tmp_path / "a" / "b" / "v.MP4", (".mp4", ".gif"), "--video") == (
        tmp_path / "a" / "b" / "v.MP4"
    )
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(OutputPathError) as info:
        check_output_path(tmp_path / "v.avi", (".mp4", ".gif"), "--video")
    assert str(info.value) == f"--video {tmp_path / 'v.avi'}: must end in .mp4 or .gif"
    assert info.value.flag == "--video" and info.value.reason == "must end in .mp4 or .gif"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write in any folder")
def test_check_output_path_read_only_folder(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    with pytest.raises(OutputPathError, match="cannot create folders in"):
        check_output_path(locked / "new" / "x.npz", (".npz",), "-o")
    with pytest.raises(OutputPathError, match="cannot write in"):
        check_output_path(locked / "x.npz", (".npz",), "-o")


@pytest.mark.parametrize(
    ("kwargs", "setting"),
    [
        ({"gain": 1.5}, "gain"),
        ({"gain": float("nan")}, "gain"),
        ({"tol_mm": -1.0}, "tol_mm"),
        ({"max_iter": -3}, "max_iter"),
        ({"stall_ratio": 0.0}, "stall_ratio"),
    ],
)
def test_generator_range_checks_are_h5gym_errors(kwargs: dict[str, float], setting: str) -> None:
    wbt = build_motion(load_motion(motion_file_path("walk")))
    with pytest.raises(SettingError) as info:
        h5gym.equilibrate(wbt, **kwargs)  # type: ignore[arg-type]
    assert isinstance(info.value, H5GymError) and info.value.setting == setting
    assert str(info.value).startswith(f"{setting}: must be ")


def test_preview_control_range_check_is_an_h5gym_error() -> None:
    wbt = build_motion(load_motion(motion_file_path("walk")))
    with pytest.raises(SettingError, match=r"^preview_s: must be >= 0 s, got -1\.0$"):
        h5gym.equilibrate_preview_control(wbt, preview_s=-1.0)


def test_save_trajectory_failure_is_an_h5gym_error(tmp_path: Path) -> None:
    wbt = build_motion(load_motion(motion_file_path("walk")))
    traj = from_wbt(wbt, wbt.configurations(), wbt.zmp_ref)
    (tmp_path / "some_file").write_text("not a folder\n")
    with pytest.raises(OutputPathError, match="cannot write the trajectory file"):
        save_trajectory(tmp_path / "some_file" / "x.npz", traj)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["some_file"]
