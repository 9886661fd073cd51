"""The base of every file format, validation into it, and its JSON Schema."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final, TypeVar, overload

from pydantic import BaseModel, ConfigDict, TypeAdapter, ValidationError, model_validator

from agents.schema.errors import SchemaError, did_you_mean, format_errors
from agents.schema.types import fail

JSON_SCHEMA_DIALECT: Final = "https://json-schema.org/draft/2020-12/schema"


class StrictModel(BaseModel):
    """A frozen record of one file section: strict types, and unknown keys refused by name.

    An unknown key is reported with the allowed ones and the closest of them (a misspelling),
    before any value is checked.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _refuse_unknown_keys(cls, data: Any) -> Any:
        if not isinstance(data, Mapping):
            return data
        allowed = [f.alias or name for name, f in cls.model_fields.items()]
        unknown = [k for k in data if k not in allowed]
        if unknown:
            hints = "".join(did_you_mean(k, allowed) for k in unknown)
            raise fail(f"unknown key(s) {unknown}{hints}; allowed: {sorted(allowed)}")
        return data


M = TypeVar("M", bound=BaseModel)


@overload
def validate(
    model: type[M],
    data: Any,
    source: str,
    *,
    prefix: str | None = None,
    error: type[SchemaError] = SchemaError,
) -> M: ...


@overload
def validate(
    model: Any,
    data: Any,
    source: str,
    *,
    prefix: str | None = None,
    error: type[SchemaError] = SchemaError,
) -> Any: ...


def validate(
    model: Any,
    data: Any,
    source: str,
    *,
    prefix: str | None = None,
    error: type[SchemaError] = SchemaError,
) -> Any:
    """``data`` validated into ``model``.

    Args:
        model: The file format (a :class:`StrictModel`), or any other type pydantic validates.
        data: Plain data (YAML or JSON as read).
        source: The file it came from, for the message (or a label such as ``<config>``).
        prefix: Path of ``data`` inside the file, written before each key's path.
        error: The :class:`SchemaError` subclass to raise (the file kind's own).

    Raises:
        SchemaError: Naming ``source``, the path to the key and what is allowed.
    """
    try:
        if isinstance(model, type) and issubclass(model, BaseModel):
            return model.model_validate(data)
        return TypeAdapter(model).validate_python(data)
    except ValidationError as exc:
        raise error(format_errors(exc, data, source, prefix)) from None


def json_schema(model: type[BaseModel], title: str, description: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of ``model``, for editors to check a file as it is typed."""
    schema = model.model_json_schema(mode="validation")
    return {"$schema": JSON_SCHEMA_DIALECT, **schema, "title": title, "description": description}


__all__ = ["StrictModel", "json_schema", "validate"]
