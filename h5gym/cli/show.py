"""``h5gym show``: what a motion file asks for, before any equilibration: key postures and the
desired ZMP, as PNG files."""

from __future__ import annotations

import argparse
from pathlib import Path

from h5gym.cli._help import examples
from h5gym.cli._output import check_output_path
from h5gym.cli.generate import plot_stem
from h5gym.errors import H5GymError
from h5gym.motion.loader import load_motion, parse_overrides
from h5gym.motion.registry import build_motion

#: The pictures written, by the end of their file names.
PICTURES = ("postures", "footprints", "desired_zmp")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "show",
        help="draw a motion file's key postures and desired ZMP, before equilibration",
        description="Build the motion of a motion file (any plugin, yours included) and draw it as "
        "its author meant it, before any equilibration: key postures from the side and the front, "
        "the soles and hands in contact with their times, and the desired ZMP against time.",
        epilog=examples(
            "h5gym show motions/walk.yaml -o out/show     # walk_postures.png, walk_footprints.png...",
            "h5gym show my_motion.yaml -o out/show --set steps=2 --count 8",
        ),
    )
    p.add_argument("motion", metavar="FILE", help="motion file (YAML)")
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="folder of the pictures")
    p.add_argument("--count", type=int, default=6, help="number of key postures, at least 2 (default 6)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a motion parameter, e.g. --set steps=10 (repeatable)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Check the output files, build the motion and its configurations, draw; print the files."""
    if args.count < 2:
        raise H5GymError(f"--count must be at least 2, got {args.count}")
    stem = plot_stem(args.motion)
    paths = [
        check_output_path(Path(args.out) / f"{stem}_{name}.png", (".png",), "-o/--out") for name in PICTURES
    ]
    motion = load_motion(args.motion, parse_overrides(args.set))
    wbt = build_motion(motion)
    with motion.locating_infeasibility():
        q = wbt.configurations()
    from h5gym.plots import plot_footprints, plot_key_postures, plot_zmp_torso

    title = (
        f"{Path(args.motion).name}: plugin {motion.plugin.name}, {wbt.duration:.2f} s, before equilibration"
    )
    written = [
        plot_key_postures(wbt, q, None, paths[0], count=args.count, title=f"{title}\nkey postures"),
        plot_footprints(wbt, q, None, paths[1], title=f"{title}\ncontacts and desired ZMP, top view"),
        plot_zmp_torso(
            wbt.t,
            wbt.zmp_ref,
            {"input": (None, wbt.torso_pos)},
            paths[2],
            title=f"{title}\ndesired ZMP and torso",
        ),
    ]
    for path in written:
        print(f"wrote {path}")
    return 0
