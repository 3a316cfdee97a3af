"""Pydantic validation errors as short sentences: ``must be >= 1, got -3``.

:func:`describe_error` turns one error of ``ValidationError.errors()`` into the part of a motion
file the error is about (a path of keys and list indices) and a sentence saying what was expected
and what was given; :func:`field_name` spells such a path as in ``scene[0].size``.
"""

from __future__ import annotations

import json
import math
import types
from collections.abc import Sequence
from difflib import get_close_matches
from typing import Annotated, Any, Literal, NamedTuple, Union, get_args, get_origin

from pydantic import BaseModel
from pydantic_core import ErrorDetails

#: A place in a YAML document: mapping keys and sequence indices from the root.
FieldPath = tuple[str | int, ...]

_COMPARISONS = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", ">="),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "<="),
}
_EXPECTED = {
    "int_parsing": "an integer",
    "int_type": "an integer",
    "int_from_float": "an integer",
    "float_parsing": "a number",
    "float_type": "a number",
    "finite_number": "a finite number",
    "bool_parsing": "true or false",
    "bool_type": "true or false",
    "string_type": "a string",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
    "list_type": "a list",
    "tuple_type": "a list",
    "set_type": "a list",
}
_SHOW_MAX = 40


class Problem(NamedTuple):
    """One validation error in words.

    Attributes:
        path: where in the file: mapping keys and list indices from the root.
        message: what was expected and what was given, e.g. ``must be >= 1, got -3``.
        at: which YAML node locates it: the value at ``path``, the key at ``path`` (an unknown
            field) or, for a missing field, the mapping that lacks it (``path`` minus its last key).
    """

    path: FieldPath
    message: str
    at: Literal["value", "key", "parent"]


def show(value: object) -> str:
    """A value as the YAML author wrote it, shortened: ``'abc'``, ``-3``, ``true``, ``[1, 2]``."""
    if isinstance(value, str):
        text = repr(value)
    elif isinstance(value, float) and not math.isfinite(value):
        text = ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
    else:
        text = json.dumps(value, default=str)
    return text if len(text) <= _SHOW_MAX else text[: _SHOW_MAX - 3] + "..."


def bound(value: object) -> str:
    """A bound of a range without a needless ``.0``: ``0``, ``0.5``, ``1e-06``."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def field_name(path: FieldPath) -> str:
    """``params.steps``, ``scene[0].size``: a path spelt as a field."""
    out = ""
    for item in path:
        out += f"[{item}]" if isinstance(item, int) else (f".{item}" if out else item)
    return out


def _strip(annotation: Any) -> Any:
    """The annotation without ``Annotated`` metadata and without ``| None``."""
    while get_origin(annotation) is Annotated:
        annotation = get_args(annotation)[0]
    if get_origin(annotation) in (Union, types.UnionType):
        args = [a for a in get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return _strip(args[0])
    return annotation


def _is_union(annotation: Any) -> bool:
    return get_origin(annotation) in (Union, types.UnionType)


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _member(annotation: Any, item: str | int) -> Any:
    """The annotation of member ``item`` (field, list index, mapping key) of ``annotation``, or None."""
    origin, args = get_origin(annotation), get_args(annotation)
    if isinstance(item, str) and _is_model(annotation):
        field = annotation.model_fields.get(item)
        return None if field is None else field.annotation
    if isinstance(item, str):
        return args[1] if origin is dict and len(args) == 2 else None
    if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
        return args[item] if item < len(args) else None
    return args[0] if origin in (list, set, frozenset, tuple) and args else None


def _walk(model: type[BaseModel], loc: Sequence[str | int]) -> tuple[FieldPath, Any, bool]:
    """Follow an error location through the model's annotations.

    Returns the part of ``loc`` that names places in the file, the annotation found there (None
    where unknown) and whether the walk stopped at a union (whose members pydantic names in
    ``loc``, although the file does not).
    """
    path: list[str | int] = []
    annotation: Any = model
    for item in loc:
        annotation = _strip(annotation)
        if _is_union(annotation):
            return tuple(path), annotation, True
        path.append(item)
        annotation = _member(annotation, item)
    return tuple(path), _strip(annotation), False


def type_name(annotation: Any) -> str:
    """A type annotation as a user reads it: ``int``, ``float | None``, ``list[float]``."""
    if isinstance(annotation, type):
        return annotation.__name__
    return str(annotation).replace("typing.", "")


def _value_at(data: Any, path: FieldPath) -> object:
    """The value at ``path`` in the YAML document ``data``, or None."""
    for item in path:
        try:
            data = data[item]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def describe_error(model: type[BaseModel], error: ErrorDetails, data: object) -> Problem:
    """One validation error of ``model`` on ``data`` (the YAML document) in words."""
    kind, ctx, value = error["type"], error.get("ctx", {}), error.get("input")
    path, annotation, at_union = _walk(model, error["loc"])
    if at_union:
        return Problem(path, f"must be {type_name(annotation)}, got {show(_value_at(data, path))}", "value")
    if kind == "extra_forbidden":
        _, parent, _ = _walk(model, error["loc"][:-1])
        known = list(parent.model_fields) if _is_model(parent) else []
        close = get_close_matches(str(path[-1]), known, n=1)
        hint = f"did you mean {close[0]!r}?" if close else f"known fields: {', '.join(known)}"
        return Problem(path, f"unknown field; {hint}", "key")
    if kind == "missing":
        if isinstance(path[-1], int):
            _, parent, _ = _walk(model, error["loc"][:-1])
            size = len(get_args(parent)) if get_origin(parent) is tuple else path[-1] + 1
            got = len(value) if isinstance(value, Sequence) else value
            return Problem(path[:-1], f"must have {size} items, got {got}", "value")
        return Problem(path, "required field missing", "parent")
    if kind in _COMPARISONS:
        key, sign = _COMPARISONS[kind]
        return Problem(path, f"must be {sign} {bound(ctx[key])}, got {show(value)}", "value")
    if kind in _EXPECTED:
        return Problem(path, f"must be {_EXPECTED[kind]}, got {show(value)}", "value")
    if kind in ("literal_error", "enum"):
        return Problem(path, f"must be {ctx['expected']}, got {show(value)}", "value")
    if kind == "too_short":
        return Problem(
            path, f"must have at least {ctx['min_length']} items, got {ctx['actual_length']}", "value"
        )
    if kind == "too_long":
        return Problem(
            path, f"must have at most {ctx['max_length']} items, got {ctx['actual_length']}", "value"
        )
    if kind in ("value_error", "assertion_error"):
        message = str(ctx.get("error", error["msg"]))
        return Problem(path, message[:1].lower() + message[1:], "value")
    message = error["msg"].replace("Input should be", "must be")
    return Problem(path, f"{message[:1].lower() + message[1:]}, got {show(value)}", "value")
