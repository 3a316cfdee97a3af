"""The pictures: what the plots show (clipped input ZMP, labelled footprints, titles, file names) and
what the video frames show (checkered floor, the robot where its torso projects, the ZMP drawn on
the floor, the real frame rate)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from h5gym.cli.generate import plot_stem, run_title, write_plots
from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.pipeline import Generated, generate
from h5gym.plots import footprints, readable_limits
from h5gym.sim.camera import Camera, camera_settings, frame_overlay


@pytest.fixture(scope="module")
def generated(short_walk: Path) -> Generated:
    return generate(short_walk)


# ------------------------------------------------------------------------------------------------
# plots


def test_zmp_panels_hold_desired_output_and_torso_and_clip_the_input(generated: Generated) -> None:
    r = generated.result
    series = {"input": (r.input_zmp, r.input_torso), "output": (r.zmp, r.wbt.torso_pos)}
    for axis in (0, 1):
        low, high = readable_limits(generated.input.zmp_ref, series, ["input"], axis)
        for curve in (generated.input.zmp_ref, r.zmp, r.wbt.torso_pos, r.input_torso):
            assert low < curve[:, axis].min() and curve[:, axis].max() < high
        # the input's multibody ZMP swings beyond the soles: the panel cuts it
        assert r.input_zmp[:, axis].min() < low or r.input_zmp[:, axis].max() > high
        # without clipping the panel would be at least as wide as the input's swing
        wide = readable_limits(generated.input.zmp_ref, series, [], axis)
        assert wide[1] - wide[0] > 2 * (high - low)


def test_footprints_are_labelled_by_side_with_their_touchdown_times(generated: Generated) -> None:
    r = generated.result
    prints = footprints(r.wbt, r.q)
    soles = [fp for fp in prints if fp.limb.endswith("leg")]
    assert {fp.limb for fp in soles} == {"left_leg", "right_leg"}
    for fp in soles:
        # world y is to the left: left footprints lie left of the walking line
        assert (fp.corners[:, 1].mean() > 0) == (fp.limb == "left_leg")
        assert fp.label.startswith("L " if fp.limb == "left_leg" else "R ")
        # the start time is a touchdown of that foot (or the start), the stop its lift-off (or the end)
        name = "l_sole" if fp.limb == "left_leg" else "r_sole"
        on = r.wbt.contacts[name]
        i = int(np.searchsorted(r.wbt.t, fp.start_s - 1e-9))
        assert on[i] and (i == 0 or not on[i - 1])
        assert fp.label.endswith("–end s") == (fp.stop_s is None)
        if fp.stop_s is not None:
            j = int(np.searchsorted(r.wbt.t, fp.stop_s - 1e-9))
            assert on[j] and not on[j + 1]
    # one footprint per touchdown of each sole (and one for the first stance)
    for limb, name in (("left_leg", "l_sole"), ("right_leg", "r_sole")):
        touchdowns = int(np.sum(np.diff(np.r_[0, r.wbt.contacts[name].astype(int)]) == 1))
        assert sum(fp.limb == limb for fp in soles) == touchdowns


def test_titles_name_the_motion_file_the_gain_mode_and_the_final_error(generated: Generated) -> None:
    title = run_title(generated)
    r = generated.result
    assert "short_walk.yaml" in title
    assert r.gain_mode in title or "fixed gain K =" in title
    assert f"{r.final_error_mm:.2f} mm" in title
    assert f"{r.error_history_mm[0]:.1f}" in title


@pytest.mark.slow
def test_plots_of_two_files_of_one_plugin_do_not_overwrite_each_other(
    tmp_path: Path, generated: Generated
) -> None:
    text = generated.motion.path.read_text()
    folder = tmp_path / "plots"
    written: list[Path] = []
    for stem in ("walk_a", "walk_b"):
        motion = tmp_path / f"{stem}.yaml"
        motion.write_text(text)
        gen = generate(motion)
        assert plot_stem(motion) == stem
        written += write_plots(gen, folder)
    assert len(set(written)) == len(written) == 6
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in written)
    assert all(p.name.startswith(("walk_a_", "walk_b_")) for p in written)


@pytest.mark.slow
def test_show_writes_postures_and_desired_zmp_for_a_user_plugin_file(
    tmp_path: Path, short_walk: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from h5gym.cli import main

    data = yaml.safe_load(short_walk.read_text())
    other = tmp_path / "mine.yaml"
    other.write_text(yaml.safe_dump({**data, "params": {**data["params"], "step_length": 0.1}}))
    for motion in (short_walk, other):
        assert main(["show", str(motion), "-o", str(tmp_path / "show"), "--count", "4"]) == 0
    names = sorted(p.name for p in (tmp_path / "show").iterdir())
    assert names == sorted(
        f"{stem}_{kind}.png"
        for stem in ("short_walk", "mine")
        for kind in ("postures", "footprints", "desired_zmp")
    )
    assert "before equilibration" not in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------
# video


def _brightness(image: np.ndarray, pixel: np.ndarray) -> float:
    col, row = np.round(pixel).astype(int)
    return float(image[row - 1 : row + 2, col - 1 : col + 2].mean())


def _camera(env: H5MotionEnv) -> Camera:
    cfg = env.config
    settings = camera_settings(
        cfg.camera,
        cfg.render_width,
        cfg.render_height,
        cfg.camera_distance_m,
        cfg.camera_yaw_deg,
        cfg.camera_pitch_deg,
        env.plan.torso,
    )
    target = settings.pop("target_m")
    return Camera(target_m=tuple(target), **settings)


def test_frame_shows_a_checkered_floor_and_the_robot_where_its_torso_projects(short_walk: Path) -> None:
    env = H5MotionEnv(short_walk, render_mode="rgb_array", camera="fixed", render_overlay=False)
    try:
        env.reset(seed=0)
        image = env.render()
        assert isinstance(image, np.ndarray) and image.shape == (480, 640, 3)
        assert env.world is not None
        camera = _camera(env)
        torso = env.world.configuration()[:3]
        (col, row), _ = camera.project(torso)[0][0], None
        patch = image[int(row) - 4 : int(row) + 5, int(col) - 4 : int(col) + 5].astype(int)
        blue = (patch[..., 2] - patch[..., 0] > 40).mean()
        assert blue > 0.8, f"{blue:.2f} of the pixels at the torso's projection are the body's blue"
        # Floor tiles between the robot and the camera (nothing hides them): neighbours differ,
        # diagonals match.
        tile = 0.25
        yaw = np.radians(camera.yaw_deg)
        towards_camera = np.array([np.sin(yaw), -np.cos(yaw)])
        across = np.array([towards_camera[1], -towards_camera[0]])
        checked = 0
        for s in (-0.9, -0.6, 0.6, 0.9):
            x0, y0 = np.floor((torso[:2] + 0.2 * towards_camera + s * across) / tile)
            centres = np.array(
                [[(x0 + a + 0.5) * tile, (y0 + b + 0.5) * tile, 0.0] for a, b in ((0, 0), (1, 0), (1, 1))]
            )
            pixels, front = camera.project(centres)
            assert front.all()
            assert ((pixels > 2) & (pixels < [camera.width - 3, camera.height - 3])).all(), pixels
            base, side, diagonal = (_brightness(image, p) for p in pixels)
            assert abs(base - side) > 25, (base, side)
            assert abs(base - diagonal) < 10, (base, diagonal)
            checked += 1
        assert checked == 4
    finally:
        env.close()


def test_overlay_draws_the_measured_zmp_on_the_floor(short_walk: Path) -> None:
    env = H5MotionEnv(short_walk)
    try:
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape))
        world = env.world
        assert world is not None
        sensing = world.sensing()
        assert np.isfinite(sensing.zmp).all()
        torso = world.configuration()[:3]
        # From the front (yaw 90: looking along -x), between the legs, the floor under the ZMP is seen.
        view = {"width": 320, "height": 240, "distance_m": 1.6, "yaw_deg": 90.0, "pitch_deg": -30.0}
        target = (float(torso[0]), float(torso[1]), 0.3)
        overlay = frame_overlay(0.0, sensing.zmp, sensing.zmp, sensing.support_corners, world.floor_height)
        marked = world.render(**view, target_m=target, overlay=overlay).astype(int)
        plain = world.render(**view, target_m=target).astype(int)
        camera = Camera(target_m=target, **view)
        col, row = np.round(camera.project(sensing.zmp)[0][0]).astype(int)
        red = marked[row, col]
        assert red[0] > 150 and red[1] < 90 and red[2] < 90, red
        assert abs(plain[row, col, 0] - plain[row, col, 1]) < 30  # the grey floor underneath
        # the time is written in the top-left corner: dark text pixels where the plain frame has none
        corner = (marked[:30, :100].sum(axis=2) < 150).sum()
        assert corner > 20 and (plain[:30, :100].sum(axis=2) < 150).sum() == 0
    finally:
        env.close()


@pytest.mark.parametrize(("render_fps", "frame_every"), [(25.0, 8), (30.0, 7)])
def test_render_fps_is_the_real_frame_rate_and_rgb_array_list_subsamples(
    short_walk: Path, render_fps: float, frame_every: int
) -> None:
    env = H5MotionEnv(
        short_walk, render_mode="rgb_array_list", render_fps=render_fps, render_width=64, render_height=48
    )
    try:
        assert env.metadata["render_fps"] == pytest.approx(env.control_hz / frame_every)
        env.reset(seed=0)
        for _ in range(3 * frame_every):
            env.step(np.zeros(env.action_space.shape))
        frames = env.render()
        assert isinstance(frames, list) and len(frames) == 1 + 3  # the reset's, then one every frame_every
        assert frames[0].shape == (48, 64, 3)
        assert env.render() == []
    finally:
        env.close()


def test_render_fps_above_the_control_rate_gives_a_frame_per_step(short_walk: Path) -> None:
    env = H5MotionEnv(short_walk, control_hz=20.0, render_fps=25.0)
    try:
        assert env.metadata["render_fps"] == pytest.approx(20.0)
    finally:
        env.close()


@pytest.mark.slow
def test_record_video_plays_at_real_speed(short_walk: Path, tmp_path: Path) -> None:
    import imageio.v2 as imageio
    from gymnasium.wrappers import RecordVideo

    env = gym.make(
        "H5Motion-v0", motion=str(short_walk), render_mode="rgb_array_list", render_width=96, render_height=64
    )
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda _: True, disable_logger=True)
    steps = 0
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
        steps += 1
        done = terminated or truncated
    fps = env.unwrapped.metadata["render_fps"]
    duration_s = steps / env.unwrapped.control_hz  # type: ignore[attr-defined]
    env.close()
    (video,) = tmp_path.glob("*.mp4")
    reader = imageio.get_reader(video)
    assert reader.get_meta_data()["fps"] == pytest.approx(fps)
    frames = sum(1 for _ in reader)
    assert abs(frames - fps * duration_s) <= 2, (frames, fps, duration_s)
