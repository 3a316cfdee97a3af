"""``h5gym validate``: check a motion file, build its trajectory and check that too."""

from __future__ import annotations

import argparse

from h5gym.cli._help import examples


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="check a motion file and the trajectory its plugin builds",
        description="Check a motion file (fields, types, ranges), build its trajectory and check that "
        "every limb reaches its poses; one line per problem, with file, line and field.",
        epilog=examples("h5gym validate motions/walk.yaml", "h5gym validate my_motion.yaml --set steps=10"),
    )
    p.add_argument("motion", metavar="FILE", help="motion file (YAML)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a motion parameter, e.g. --set steps=10 (repeatable)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load the file, build the trajectory, solve its limbs' IK; print ``FILE: ok (...)``."""
    from h5gym.motion.loader import load_motion, parse_overrides
    from h5gym.motion.registry import build_motion

    motion = load_motion(args.motion, parse_overrides(args.set))
    wbt = build_motion(motion)
    with motion.locating_infeasibility():
        wbt.configurations()  # every limb reaches its poses within its joint limits
    print(f"{args.motion}: ok (plugin {motion.plugin.name}, {len(wbt)} samples, {wbt.duration:.3f} s)")
    return 0
