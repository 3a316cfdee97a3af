"""``h5gym demo``: the main job — equilibrate the built-in walk, write its pictures, play it."""

from __future__ import annotations

import argparse
from pathlib import Path

from h5gym.cli.generate import summary, write_plots
from h5gym.motion.builtin_files import motion_file_path
from h5gym.pipeline import generate
from h5gym.trajfile import save_trajectory


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="equilibrate the walk, write plots and a video under --out")
    p.add_argument("--out", default="out", help="output folder (default out/)")
    p.add_argument("--motion", default="walk", help="built-in motion name or motion file (default walk)")
    p.add_argument("--no-video", action="store_true", help="skip the simulated playback and its video")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    gen = generate(motion_file_path(args.motion))
    name = gen.input.name
    traj = save_trajectory(out / f"{name}.npz", gen.trajectory)
    s = summary(gen)
    print(
        f"{traj}: {name}, {s['duration_s']} s; mean ZMP error {s['input_error_mm']} -> "
        f"{s['final_error_mm']} mm in {s['iterations']} iterations, {s['elapsed_s']} s "
        f"({s['realtime_factor']}x real time)"
    )
    for path in write_plots(gen, out / "plots"):
        print(f"wrote {path}")
    if args.no_video:
        return 0
    from h5gym.cli import main

    # Playback in the simulated world with the torso compliance, a video and the fig. 6 plot.
    return main(["play", str(traj), "--video", str(out / f"{name}.mp4"), "--plots", str(out / "plots")])
