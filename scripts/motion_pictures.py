"""The pictures of the docs: every built-in motion's key postures and footprints (docs/motions.md),
the walk's plots, video frames and viewer page (README).

python scripts/motion_pictures.py [--out docs/img] [--motions NAME ...] [--video] [--viewer]

``--video`` adds four frames of the walk's video (fixed camera) side by side; ``--viewer`` a
screenshot of ``h5gym view`` on the walk (needs the viewer extra and Chromium).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from h5gym.cli.generate import run_title, write_plots
from h5gym.motion.builtin_files import builtin_motion_files
from h5gym.pipeline import Generated, generate
from h5gym.plots import plot_footprints, plot_key_postures

#: Motion times of the video frames, s.
FRAME_TIMES_S = (0.0, 3.0, 6.0, 9.0)


def video_frames(motion: str, path: Path) -> Path:
    """Frames of ``motion`` played with the default controller, fixed camera, at FRAME_TIMES_S, as
    one 2 × 2 PNG."""
    from PIL import Image

    from h5gym.envs import make_env

    env = make_env(motion, render_mode="rgb_array", camera="fixed")
    base = env.unwrapped
    frames = []
    try:
        env.reset(seed=0)
        step = 0
        for t_s in FRAME_TIMES_S:
            while step < round(t_s * base.control_hz):  # type: ignore[attr-defined]
                _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
                step += 1
                if terminated or truncated:
                    break
            frames.append(env.render())
    finally:
        env.close()
    images = [np.asarray(frame) for frame in frames]
    top, bottom = np.concatenate(images[:2], axis=1), np.concatenate(images[2:], axis=1)
    Image.fromarray(np.concatenate([top, bottom], axis=0)).save(path, optimize=True)
    return path


def viewer_picture(gen: Generated, path: Path) -> Path:
    """A screenshot of the viewer page of ``gen``'s trajectory at t = 3.4 s."""
    from PIL import Image

    from h5gym.viewer.app import ViewerApp
    from h5gym.viewer.scene import viewer_scene
    from h5gym.viewer.screenshot import screenshot

    app = ViewerApp(viewer_scene(gen.trajectory), port=8097, title=gen.motion.path.name)
    try:
        app.slider.value = 3.4  # type: ignore[misc]
        app.show(app.scene.index_at(3.4))
        screenshot(app.url, path, size=(1100, 650))
    finally:
        app.server.stop()
    # Without the left third, where headless Chromium's "software WebGL" notice sits.
    image = Image.open(path)
    image.crop((320, 0, image.width, image.height)).save(path, optimize=True)
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img", help="folder of the pictures (default docs/img)")
    ap.add_argument("--video", action="store_true", help="also the walk's video frames")
    ap.add_argument("--viewer", action="store_true", help="also a screenshot of the viewer on the walk")
    ap.add_argument("--motions", nargs="+", metavar="NAME", help="only these built-in motions (default all)")
    args = ap.parse_args()
    out = Path(args.out)
    for name, path in builtin_motion_files().items():
        if args.motions and name not in args.motions:
            continue
        gen = generate(path)
        r = gen.result
        title = run_title(gen)
        plot_key_postures(
            r.wbt, r.q, r.zmp, out / f"motion_{name}_postures.png", title=f"{title}\nkey postures"
        )
        plot_footprints(r.wbt, r.q, r.zmp, out / f"motion_{name}_zmp.png", title=f"{title}\ntop view")
        print(title)
        if name != "walk":
            continue
        for written in write_plots(gen, out):
            print(f"wrote {written}")
        if args.video:
            print(f"wrote {video_frames(str(path), out / 'walk_video_frames.png')}")
        if args.viewer:
            print(f"wrote {viewer_picture(gen, out / 'walk_viewer.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
