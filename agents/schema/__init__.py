"""The file formats' base for the ``agents`` layer: :mod:`two_link_env.schema`, under this name.

The schema library (strict models, unknown keys refused with the closest valid one, one-line
messages naming the file and the path to the key, JSON Schemas for editors) lives in
:mod:`two_link_env.schema`, so that the env's own plain data (scenario files, the ``env``
section) is described with it too; the ``agents`` formats (experiment configs, search spaces,
``agent.json``) import it from here.
"""

from __future__ import annotations

from two_link_env.schema import (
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
    SchemaError,
    StrictModel,
    UnitFraction,
    did_you_mean,
    fail,
    format_errors,
    json_schema,
    validate,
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
