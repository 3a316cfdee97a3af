"""``h5gym demo``: the main job — equilibrate the built-in walk, write its pictures, play it."""

from __future__ import annotations

import argparse
from pathlib import Path

from h5gym.cli._help import examples
from h5gym.cli.generate import plot_stem, summary_line, write_plots


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="equilibrate the walk, write plots and a video under --out",
        description="Equilibrate a motion (the walk by default), write its trajectory file and plots, "
        "then play it in PyBullet with the torso compliance and write a video and the measured ZMP.",
        epilog=examples(
            "h5gym demo                           # out/walk.npz, out/walk.mp4, out/plots/walk_*.png",
            "h5gym demo --motion squat --out out/squat --no-video",
        ),
    )
    p.add_argument("--out", default="out", help="output folder (default out/)")
    p.add_argument("--motion", default="walk", help="built-in motion name or motion file (default walk)")
    p.add_argument("--no-video", action="store_true", help="skip the simulated playback and its video")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h5gym.motion.builtin_files import motion_file_path
    from h5gym.pipeline import generate
    from h5gym.trajfile import save_trajectory

    out = Path(args.out)
    gen = generate(motion_file_path(args.motion))
    name = plot_stem(gen.motion.path)
    traj = save_trajectory(out / f"{name}.npz", gen.trajectory)
    print(summary_line(gen, traj))
    for path in write_plots(gen, out / "plots"):
        print(f"wrote {path}")
    if args.no_video:
        return 0
    from h5gym.cli import main

    # Playback in the simulated world with the torso compliance, a video from a camera fixed in the
    # world (the robot is seen to walk over the floor) and the fig. 6 plot.
    video = ["--video", str(out / f"{name}.mp4"), "--camera", "fixed"]
    return main(["play", str(traj), *video, "--plots", str(out / "plots")])
