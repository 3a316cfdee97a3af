"""The look of ``h5gym … --help``: every option with its default, examples at the end."""

from __future__ import annotations

import argparse
import textwrap
from typing import Any

#: Width of the wrapped descriptions, characters.
DESCRIPTION_WIDTH = 88


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Argparse's help, with ``(default …)`` added to each option whose help does not say it
    (``off`` for a flag, ``none`` for a repeatable option given no value; ``(required)`` for a
    required one), and the description and epilog (the examples) kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "default" in text
            or not action.option_strings
            or isinstance(action, argparse._HelpAction | argparse._VersionAction)
            or action.default is argparse.SUPPRESS
        ):
            return text
        if action.required:
            return f"{text} (required)"
        if isinstance(action, argparse._StoreConstAction):  # a flag (store_true is one too)
            return f"{text} (default off)"
        if action.default is None or action.default == []:
            return f"{text} (default none)"
        return f"{text} (default {_shown(action.default)})"


def _shown(value: Any) -> str:
    if isinstance(value, tuple) and len(value) == 2 and all(isinstance(v, int) for v in value):
        return f"{value[0]}x{value[1]}"  # a size
    return str(value)


class Parser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` with :class:`HelpFormatter` unless told otherwise and its
    description wrapped (the class of the subcommands' parsers)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        if kwargs.get("description"):  # wrapped here: the formatter keeps the text as it is given
            paragraphs = str(kwargs["description"]).split("\n\n")
            kwargs["description"] = "\n\n".join(textwrap.fill(par, DESCRIPTION_WIDTH) for par in paragraphs)
        super().__init__(*args, **kwargs)


def examples(*lines: str) -> str:
    """The epilog of a subcommand's help: ``examples:`` and one indented command per line (a
    ``# comment`` after two spaces is kept)."""
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)
