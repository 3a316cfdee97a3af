"""The command line as a new user meets it: --version, the top-level help, defaults and examples in
every subcommand's help, one summary line for demo and generate, the video flags, h5gym.save/load."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import h5gym
from h5gym.cli import build_parser, main
from h5gym.cli._help import HelpFormatter
from h5gym.cli.generate import iterations_text


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"h5gym {h5gym.__version__}"


def test_top_level_help_speaks_to_users_and_lists_every_command() -> None:
    text = build_parser().format_help()
    assert "ZMP" in text and "YAML" in text and "video" in text
    assert "register" not in text and "module" not in text  # not how the package is built
    for command in _subparsers():
        assert re.search(rf"^\s+{command}\s+\S", text, re.MULTILINE), command
    assert "examples:" in text


def test_a_subcommand_registers_only_itself_and_parses_as_with_every_command() -> None:
    """``h5gym generate`` builds only its own parser, so its start-up imports no controller (the
    DCM stabilizer loads SciPy's optimizer); its arguments parse as in the full parser."""
    argv = ["generate", "motions/walk.yaml", "-o", "out.npz", "--gain", "0.5", "--threads", "1"]
    full = vars(build_parser().parse_args(argv))
    alone = vars(build_parser("generate").parse_args(argv))
    assert {k: v for k, v in alone.items() if k != "func"} == {k: v for k, v in full.items() if k != "func"}
    script = (
        "import sys\n"
        "from h5gym.cli import main\n"
        "try:\n    main(['generate', '--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('h5gym.controllers', 'scipy.optimize', 'pybullet') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, text=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_every_option_shows_its_default_and_the_help_ends_with_examples(command: str) -> None:
    parser = _subparsers()[command]
    formatter = HelpFormatter(prog=parser.prog)
    for action in parser._actions:
        if action.option_strings and not isinstance(action, argparse._HelpAction):
            text = formatter._get_help_string(action)
            assert "default" in text or (action.required and "required" in text), (
                command,
                action.option_strings,
            )
    text = parser.format_help()
    tail = text[text.index("examples:") :].splitlines()[1:]
    examples = [line for line in tail if line.strip()]
    assert 1 <= len(examples) <= 2 and all(line.strip().startswith(f"h5gym {command}") for line in examples)
    assert text.rstrip().endswith(tail[-1].rstrip())  # nothing after the examples


def test_iteration_counts_agree_with_their_number() -> None:
    assert iterations_text(1) == "1 iteration"
    assert iterations_text(0) == "0 iterations"
    assert iterations_text(7) == "7 iterations"


def _summary(out: str) -> str:
    """The summary line without its file path and wall times."""
    line = next(line for line in out.splitlines() if "mean ZMP error" in line)
    line = line.split(": ", 1)[1]
    return re.sub(r"\d+\.\d+ s \(\S+x real time\)", "T", line)


@pytest.mark.slow
def test_demo_and_generate_print_the_same_summary_line(
    short_walk: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["generate", str(short_walk), "-o", str(tmp_path / "g.npz"), "--max-iter", "1"]) == 0
    generated = capsys.readouterr().out
    assert " in 1 iteration (" in generated
    short = tmp_path / "one.yaml"
    short.write_text(short_walk.read_text() + "generator: {max_iter: 1}\n")
    assert main(["demo", "--motion", str(short), "--out", str(tmp_path / "demo"), "--no-video"]) == 0
    demo = capsys.readouterr().out
    assert _summary(demo) == _summary(generated)
    assert (tmp_path / "demo" / "one.npz").exists()
    assert {p.name for p in (tmp_path / "demo" / "plots").iterdir()} == {
        "one_zmp_torso.png",
        "one_convergence.png",
        "one_footprints.png",
    }


@pytest.mark.slow
def test_play_video_flags_size_and_frame_rate(
    short_walk: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import imageio.v2 as imageio

    video = tmp_path / "walk.mp4"
    args = ["play", str(short_walk), "--video", str(video), "--max-steps", "40", "--size", "320x240"]
    assert main([*args, "--camera", "fixed", "--fps", "25"]) == 0
    reader = imageio.get_reader(video)
    meta = reader.get_meta_data()
    assert meta["size"] == (320, 240) and meta["fps"] == pytest.approx(25.0)
    assert sum(1 for _ in reader) == 5  # 40 steps at 200 Hz = 0.2 s, a frame every 8 steps


def test_a_bad_size_is_one_line(capsys: pytest.CaptureFixture[str], short_walk: Path) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["play", str(short_walk), "--size", "640"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--size" in err[-1] and "WIDTHxHEIGHT" in err[-1]


def test_save_and_load_from_python(short_walk: Path, tmp_path: Path) -> None:
    from h5gym.motion import build_motion, load_motion

    wbt = build_motion(load_motion(short_walk))
    result = h5gym.equilibrate(wbt, gain=0.5, tol_mm=1.0, max_iter=5)
    path = h5gym.save(result, tmp_path / "walk.npz")
    traj = h5gym.load(path)
    np.testing.assert_array_equal(traj.q, result.q)
    np.testing.assert_array_equal(traj.zmp, result.zmp)
    np.testing.assert_array_equal(traj.zmp_ref, wbt.zmp_ref)
    assert traj.meta["iterations"] == result.iterations
    assert traj.meta["final_error_mm"] == pytest.approx(result.final_error_mm)
    assert isinstance(traj, h5gym.TrajectoryFile)
    # a trajectory file saves as itself
    again = h5gym.load(h5gym.save(traj, tmp_path / "again.npz"))
    np.testing.assert_array_equal(again.q, traj.q)
    assert again.meta == traj.meta
    with pytest.raises(TypeError, match=r"h5gym\.save"):
        h5gym.save({"q": 1}, tmp_path / "bad.npz")
    assert not (tmp_path / "bad.npz").exists()
