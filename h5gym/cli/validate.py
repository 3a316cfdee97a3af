"""``h5gym validate``: check a motion file, build its trajectory, check it and equilibrate it."""

from __future__ import annotations

import argparse

from h5gym.cli._help import examples


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="check a motion file, the trajectory its plugin builds and its equilibration",
        description="Check a motion file (fields, types, ranges), build its trajectory, check that "
        "every limb reaches its poses, then equilibrate it with the file's generator settings (the "
        "corrected torso must be within the limbs' reach too; nothing is written); one line per "
        "problem, with file, line and field.",
        epilog=examples(
            "h5gym validate motions/walk.yaml --set steps=10",
            "h5gym validate my_motion.yaml --no-equilibrate   # the plugin's trajectory only",
        ),
    )
    p.add_argument("motion", metavar="FILE", help="motion file (YAML)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a motion parameter, e.g. --set steps=10 (repeatable)",
    )
    p.add_argument(
        "--no-equilibrate",
        action="store_true",
        help="check the plugin's trajectory only, not its equilibration",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load the file, build the trajectory, solve its limbs' IK, equilibrate; print ``FILE: ok (...)``."""
    from h5gym.cli.generate import iterations_text
    from h5gym.motion.loader import load_motion, parse_overrides
    from h5gym.motion.registry import build_motion
    from h5gym.pipeline import generate

    overrides = parse_overrides(args.set)
    if not args.no_equilibrate:  # the generator solves the plugin's poses first, then the corrected ones
        gen = generate(args.motion, overrides, progress=False)
        motion, wbt, r = gen.motion, gen.input, gen.result
        done = (
            f"; equilibrated: mean ZMP error {r.error_history_mm[0]:.1f} -> {r.final_error_mm:.2f} mm "
            f"in {iterations_text(r.iterations)}"
        )
    else:
        motion = load_motion(args.motion, overrides)
        wbt = build_motion(motion)
        with motion.locating_infeasibility():
            wbt.configurations()  # every limb reaches its poses within its joint limits
        done = ""
    print(f"{args.motion}: ok (plugin {motion.plugin.name}, {len(wbt)} samples, {wbt.duration:.3f} s{done})")
    return 0
