"""The ``h5gym`` command: one module per subcommand in this package, each with ``register``.

A subcommand module defines ``register(subparsers) -> None``, which adds its parser (with an
``epilog`` of examples, :func:`~h5gym.cli._help.examples`) and sets ``func`` (taking the parsed
arguments, returning an exit code). Errors of h5gym (user input, infeasible motions, divergence)
become one line on stderr and exit code 2; no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

from h5gym.cli._help import HelpFormatter, Parser, examples
from h5gym.errors import H5GymError

#: What ``h5gym --help`` says h5gym is, for someone who has not read the docs.
DESCRIPTION = """\
Make humanoid motions dynamically balanced, then watch a simulated robot perform them.

You describe a motion in a small YAML file (a walk, a squat, a step down, your own plugin's).
h5gym moves the robot's torso so that the zero-moment point (ZMP) follows the one you asked for
(Kagami et al.'s fast equilibration), writes the result as a trajectory file (.npz), plots it,
and plays it on a simulated H5 humanoid (PyBullet) with a video, or in your browser."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every subcommand module of this package registered, or only
    ``command``'s when it names one (a subcommand's start-up then imports nothing of the others:
    ``play`` lists the controllers, which imports SciPy's optimizer)."""
    from h5gym import __version__

    parser = argparse.ArgumentParser(
        prog="h5gym",
        description=DESCRIPTION,
        formatter_class=HelpFormatter,
        epilog=examples(
            "h5gym demo                                   # the walk: trajectory, plots, video in out/",
            "h5gym show motions/walk.yaml -o out/show     # look at a motion file before anything else",
            "h5gym generate motions/walk.yaml -o out/walk.npz --plots out/plots",
        )
        + "\n\n`h5gym COMMAND --help` tells more about each command.",
    )
    parser.add_argument("--version", action="version", version=f"h5gym {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)
    names = sorted(info.name for info in pkgutil.iter_modules(__path__) if not info.name.startswith("_"))
    for name in [command] if command in names else names:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``h5gym`` console script."""
    from h5gym.cli.generate import OMP_WAIT_POLICY

    os.environ.setdefault("OMP_WAIT_POLICY", OMP_WAIT_POLICY)  # before a subcommand loads Pinocchio
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv[0] if argv else None).parse_args(argv)
    try:
        code: int = args.func(args)
    except H5GymError as exc:
        print(f"h5gym {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"h5gym {args.command}: interrupted", file=sys.stderr)
        return 130
    return code
