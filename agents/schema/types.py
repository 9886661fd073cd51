"""Field types shared by the file formats: numbers with their range, counts, flags, names.

:class:`Real` and :class:`Integer` are pydantic metadata for ``Annotated`` types
(``Annotated[float, Real(0.0, 1.0, low_open=True)]``): their check runs before pydantic's own,
so that the message states the whole range (``must be in (0, 1], got 1.5``), and a number that
YAML read as a string (PyYAML reads ``3e-4`` as one) gets a hint on how to write it. The bounds
also go into the JSON Schema.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import BeforeValidator, Field, GetCoreSchemaHandler, GetJsonSchemaHandler
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import CoreSchema, PydanticCustomError, core_schema


def fail(text: str) -> PydanticCustomError:
    """The error a check raises: its text becomes the message (after the key's path)."""
    return PydanticCustomError("invalid", "{message}", {"message": text})


@dataclass(frozen=True)
class _Range:
    """Bounds of a number, as text (``in (0, 1]``, ``> 0``) and as JSON Schema keywords."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def text(self) -> str:
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
            return f"in {left}{lo:g}, {hi:g}{right}"
        if lo is not None:
            return f"{'>' if self.low_open else '>='} {lo:g}"
        if hi is not None:
            return f"{'<' if self.high_open else '<='} {hi:g}"
        return ""

    def holds(self, value: float) -> bool:
        lo, hi = self.low, self.high
        if lo is not None and (value <= lo if self.low_open else value < lo):
            return False
        return not (hi is not None and (value >= hi if self.high_open else value > hi))

    def json(self) -> dict[str, float]:
        out: dict[str, float] = {}
        if self.low is not None:
            out["exclusiveMinimum" if self.low_open else "minimum"] = self.low
        if self.high is not None:
            out["exclusiveMaximum" if self.high_open else "maximum"] = self.high
        return out

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        return core_schema.no_info_before_validator_function(self.check, handler(source))

    def __get_pydantic_json_schema__(
        self, schema: CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        return {**handler(schema), **self.json()}

    def check(self, value: Any) -> Any:  # pragma: no cover - each subclass has its own
        raise NotImplementedError


@dataclass(frozen=True)
class Real(_Range):
    """A finite number (an int is taken as a float) within the bounds (``*_open``: excluded).

    A string, a boolean or a non-finite value is refused.
    """

    def check(self, value: Any) -> float:
        """The value as a float, or the error that says what is allowed."""
        if isinstance(value, str):
            raise fail(
                f"expected a number, got the string {value!r} (YAML reads 3e-4 as a string; "
                "write 3.0e-4)"
            )
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise fail(f"expected a number, got {value!r}")
        if not math.isfinite(value):
            raise fail(f"expected a finite number, got {value}")
        if not self.holds(value):
            raise fail(f"must be {self.text()}, got {value}")
        return float(value)


@dataclass(frozen=True)
class Integer(_Range):
    """An integer within the bounds; a float with no fraction (YAML's ``2.0e6``) counts."""

    def check(self, value: Any) -> int:
        """The value as an int, or the error that says what is allowed."""
        what = f"an integer {self.text()}".rstrip()
        if isinstance(value, str):
            raise fail(
                f"expected {what}, got the string {value!r} (YAML reads 1e6 as a string; "
                "write 1000000 or 1.0e+6)"
            )
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail(f"expected {what}, got {value!r}")
        if not self.holds(value):
            raise fail(f"expected {what}, got {value}")
        return value


def _flag(value: Any) -> bool:
    if not isinstance(value, bool):
        raise fail(f"expected true or false, got {value!r}")
    return value


Flag = Annotated[bool, BeforeValidator(_flag)]
"""``true`` or ``false`` (not 0/1, not a string)."""


def _name(value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise fail(f"expected a non-empty string, got {value!r}")
    return value


Name = Annotated[str, BeforeValidator(_name), Field(json_schema_extra={"minLength": 1})]
"""A non-empty string."""


def _none_is_empty(value: Any) -> Any:
    return {} if value is None else value


NoneIsEmpty = BeforeValidator(_none_is_empty)
"""For a mapping section: ``null`` (a key written with no value) means the defaults."""

Number = Annotated[float, Real()]
"""Any finite number."""
NonNegative = Annotated[float, Real(0.0)]
Positive = Annotated[float, Real(0.0, low_open=True)]
UnitFraction = Annotated[float, Real(0.0, 1.0, low_open=True)]
"""A number in (0, 1]."""
Count = Annotated[int, Integer(1)]
"""An integer >= 1."""
NonNegativeCount = Annotated[int, Integer(0)]
"""An integer >= 0."""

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
    "UnitFraction",
    "fail",
]
