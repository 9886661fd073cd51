"""The project's file formats, each described once as a pydantic model.

Every file a user writes or the project writes for itself (an experiment config, a search
space, an agent's ``agent.json``) is a strict :class:`StrictModel`: unknown keys are errors,
numbers written as strings are refused with a hint, and :func:`validate` turns pydantic's
errors into one line that names the file, the path to the key, the allowed values or range and,
for a misspelt key or value, the closest valid one. :func:`json_schema` gives the JSON Schema of
a model for editors (``two-link-arm schema KIND``).

This package imports nothing else of the project.
"""

from __future__ import annotations

from agents.schema.errors import SchemaError, did_you_mean, format_errors
from agents.schema.model import StrictModel, json_schema, validate
from agents.schema.types import (
    Count,
    Flag,
    Integer,
    Name,
    NoneIsEmpty,
    NonNegative,
    NonNegativeCount,
    Number,
    Positive,
    Real,
    UnitFraction,
    fail,
)

__all__ = [
    "Count",
    "Flag",
    "Integer",
    "Name",
    "NonNegative",
    "NonNegativeCount",
    "NoneIsEmpty",
    "Number",
    "Positive",
    "Real",
    "SchemaError",
    "StrictModel",
    "UnitFraction",
    "did_you_mean",
    "fail",
    "format_errors",
    "json_schema",
    "validate",
]
