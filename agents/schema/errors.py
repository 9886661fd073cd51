"""One-line messages for pydantic's validation errors: the path to the key, what is allowed.

pydantic reports each error with its location (a tuple of keys, list indices and, inside a
tagged union, the tag of the member tried) and a type. :func:`format_errors` writes the location
as the user wrote it (``TwoLinkArm-v0.env_mixture[0].n_envs``: the tags, which are not keys of
the file, are left out) and the error as the range or the values allowed, with the closest valid
name for a misspelt one (:func:`did_you_mean`).
"""

from __future__ import annotations

import ast
import difflib
from collections.abc import Mapping, Sequence
from typing import Any, Final

from pydantic import ValidationError
from pydantic_core import ErrorDetails

MAX_REPORTED: Final = 3
"""Errors written out in one message; more are counted."""


class SchemaError(ValueError):
    """A file or mapping that does not follow its format; the message names the source and key."""


def did_you_mean(name: Any, choices: Sequence[Any]) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``choices``, or ``""`` if none is close."""
    if not isinstance(name, str):
        return ""
    strings = [str(c) for c in choices]
    close = difflib.get_close_matches(name, strings, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def location(loc: Sequence[str | int], data: Any) -> str:
    """``loc`` written as a path into ``data`` (``a.b[2].c``), without the union tags.

    A component is part of the path when it is a key of the mapping (or an index of the list)
    reached so far; a tag that pydantic adds inside a union is neither, nor is the key that a
    ``missing`` error names (the message names it).
    """
    parts: list[str] = []
    node = data
    for key in loc:
        if isinstance(key, int) and isinstance(node, list | tuple) and 0 <= key < len(node):
            parts.append(f"[{key}]")
            node = node[key]
        elif isinstance(node, Mapping) and key in node:
            parts.append(f".{key}")
            node = node[key]
    return "".join(parts).lstrip(".")


def _choices(expected: str) -> list[Any]:
    """The values of pydantic's ``"'a', 'b' or 'c'"`` (a literal error's ``expected``)."""
    try:
        values = ast.literal_eval("[" + expected.replace(" or ", ", ") + "]")
    except (ValueError, SyntaxError):
        return [expected]
    return list(values)


def _got(value: Any) -> str:
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list | tuple):
        return "a list"
    return repr(value)


_KINDS: Final = {
    "float_type": "a number",
    "int_type": "an integer",
    "bool_type": "true or false",
    "string_type": "a string",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
    "list_type": "a list",
    "tuple_type": "a list",
    "literal_error": "",
}


def message(error: ErrorDetails) -> str:
    """The text of one error (without its location)."""
    kind, ctx, value = error["type"], error.get("ctx") or {}, error.get("input")
    if kind == "missing":
        return f"needs {error['loc'][-1]} (a required key)"
    if kind == "literal_error":
        choices = _choices(str(ctx.get("expected", "")))
        return f"expected one of {choices}, got {value!r}{did_you_mean(value, choices)}"
    if kind == "union_tag_invalid":
        choices = _choices(str(ctx.get("expected_tags", "")))
        key = str(ctx.get("discriminator", "kind")).strip("'")
        return (
            f"unknown {key} {ctx.get('tag')!r}{did_you_mean(ctx.get('tag'), choices)}; "
            f"expected one of {choices}"
        )
    if kind == "union_tag_not_found":
        key = str(ctx.get("discriminator", "kind")).strip("'")
        return f"needs {key} (which kind of entry this is)"
    if kind in _KINDS:
        return f"expected {_KINDS[kind]}, got {_got(value)}"
    if kind == "too_short":
        return f"expected at least {ctx.get('min_length')} item(s), got {_got(value)}"
    if kind == "value_error":
        return str(ctx.get("error", error["msg"]))
    return error["msg"]


def format_errors(exc: ValidationError, data: Any, source: str, prefix: str | None = None) -> str:
    """One line for the errors of ``exc``, raised while validating ``data`` read from ``source``.

    Args:
        exc: pydantic's error.
        data: The input that was validated (to write the locations as paths into it).
        source: The file (or a label such as ``<config>``) the data came from.
        prefix: Path of ``data`` inside the file (e.g. the env id of an experiment body).
    """
    errors = exc.errors()
    parts = []
    for error in errors[:MAX_REPORTED]:
        path = location(error["loc"], data)
        full = ".".join(p for p in (prefix, path) if p).replace(".[", "[")
        parts.append(f"{full}: {message(error)}" if full else message(error))
    more = len(errors) - MAX_REPORTED
    text = "; ".join(parts) + (f" (and {more} more)" if more > 0 else "")
    return f"{source}: {text}"


__all__ = ["SchemaError", "did_you_mean", "format_errors", "location", "message"]
