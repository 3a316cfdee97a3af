"""The ``h5gym`` command: one module per subcommand in this package, each with ``register``.

A subcommand module defines ``register(subparsers) -> None``, which adds its parser and sets
``func`` (taking the parsed arguments, returning an exit code). Errors of h5gym (user input,
infeasible motions, divergence) become one line on stderr and exit code 2; no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from h5gym.errors import H5GymError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand module of this package registered."""
    parser = argparse.ArgumentParser(prog="h5gym", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``h5gym`` console script."""
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
    except H5GymError as exc:
        print(f"h5gym {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"h5gym {args.command}: interrupted", file=sys.stderr)
        return 130
    return code
