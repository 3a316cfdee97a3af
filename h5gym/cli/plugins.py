"""``h5gym plugins``: the installed motion plugins and their parameters, or their JSON schema."""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from annotated_types import Ge, Gt, Le, Lt
from pydantic.fields import FieldInfo

from h5gym.cli._help import examples

if TYPE_CHECKING:  # h5gym.motion (the loader, Pinocchio) is imported by run, not by --help
    from h5gym.motion.plugin import MotionPlugin

_BOUNDS = ((Gt, "gt", ">"), (Ge, "ge", ">="), (Lt, "lt", "<"), (Le, "le", "<="))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plugins",
        help="list the motion plugins and their parameters",
        description="List the installed motion plugins (built-in and from other packages), each with "
        "its parameters: type, bounds, default and meaning.",
        epilog=examples("h5gym plugins", "h5gym plugins --schema > motion.schema.json  # for your editor"),
    )
    p.add_argument(
        "--schema",
        action="store_true",
        help="print the JSON schema of a motion file of every plugin (for editors)",
    )
    p.set_defaults(func=run)


def _type(field: FieldInfo) -> str:
    """The field's type with its bounds: ``int >= 1``, ``float > 0, <= 5``."""
    from h5gym.motion.messages import bound, type_name

    name = type_name(field.annotation)
    bounds = [
        f"{sign} {bound(getattr(m, attr))}"
        for m in field.metadata
        for cls, attr, sign in _BOUNDS
        if isinstance(m, cls)
    ]
    return " ".join([name, ", ".join(bounds)]) if bounds else name


def _default(field: FieldInfo) -> str:
    from h5gym.motion.messages import show

    if field.is_required():
        return "required"
    value: Any = field.get_default(call_default_factory=True)
    return show(value)


def parameter_table(plugin: type[MotionPlugin]) -> list[tuple[str, str, str, str]]:
    """(name, type, default, description) of each parameter of ``plugin``."""
    return [
        (name, _type(f), _default(f), f.description or "") for name, f in plugin.Params.model_fields.items()
    ]


def _print_plugin(plugin: type[MotionPlugin], origin: str) -> None:
    doc = (plugin.__doc__ or "").strip().splitlines()
    print(f"{plugin.name}: {doc[0] if doc else ''} ({origin})")
    rows = [("parameter", "type", "default", "description"), *parameter_table(plugin)]
    widths = [max(len(row[k]) for row in rows) for k in range(3)]
    for row in rows:
        print(
            "  " + "  ".join(cell.ljust(w) for cell, w in zip(row[:3], widths, strict=True)) + "  " + row[3]
        )


def run(args: argparse.Namespace) -> int:
    """Print the plugins (or the schema); each plugin that failed to load is an error line."""
    from h5gym.motion.registry import plugin_sources
    from h5gym.motion.spec import motion_file_schema

    sources = plugin_sources()
    loaded = [(s.plugin, s.origin) for s in sources.values() if s.plugin is not None]
    if args.schema:
        print(json.dumps(motion_file_schema(plugin for plugin, _ in loaded), indent=2))
    else:
        for k, (plugin, origin) in enumerate(loaded):
            if k:
                print()
            _print_plugin(plugin, origin)
    broken = [s for s in sources.values() if s.plugin is None]
    for source in broken:
        print(f"h5gym plugins: error: {source.failure()}", file=sys.stderr)
    return 2 if broken else 0
