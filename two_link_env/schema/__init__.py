"""The schema library of every file format and plain-data form of the project (pydantic v2).

Every file a user writes or the project writes for itself (a scenario file, the env's plain
data, an experiment config, a search space, an agent's ``agent.json``) is described once by a
strict :class:`StrictModel`: unknown keys are errors,
numbers written as strings are refused with a hint, and :func:`validate` turns pydantic's
errors into one line that names the file, the path to the key, the allowed values or range and,
for a misspelt key or value, the closest valid one. :func:`json_schema` gives the JSON Schema of
a model for editors (``two-link-arm schema KIND``).

It lives at the bottom of the import graph, in the env package, so that the env's own forms
(:mod:`two_link_env.config_data`, scenario files) and the ``agents`` formats (through
:mod:`agents.schema`) share it; it imports nothing else of the project.
"""

from __future__ import annotations

from two_link_env.schema.errors import SchemaError, did_you_mean, format_errors, is_wrong_type
from two_link_env.schema.model import StrictModel, json_schema, validate
from two_link_env.schema.types import (
    Built,
    Count,
    Flag,
    Integer,
    Name,
    NoneIsEmpty,
    NonNegative,
    NonNegativeCount,
    Number,
    Positive,
    ReadAs,
    Real,
    SchemaRange,
    UnitFraction,
    chosen_by,
    fail,
)

__all__ = [
    "Built",
    "Count",
    "Flag",
    "Integer",
    "Name",
    "NonNegative",
    "NonNegativeCount",
    "NoneIsEmpty",
    "Number",
    "Positive",
    "ReadAs",
    "Real",
    "SchemaError",
    "SchemaRange",
    "StrictModel",
    "UnitFraction",
    "chosen_by",
    "did_you_mean",
    "fail",
    "format_errors",
    "is_wrong_type",
    "json_schema",
    "validate",
]
