"""Field types shared by the file formats: numbers with their range, counts, flags, names.

:class:`Real` and :class:`Integer` are pydantic metadata for ``Annotated`` types
(``Annotated[float, Real(0.0, 1.0, low_open=True)]``): their check runs before pydantic's own,
so that the message states the whole range (``must be in (0, 1], got 1.5``), and a number that
YAML read as a string (PyYAML reads ``3e-4`` as one) gets a hint on how to write it. The bounds
also go into the JSON Schema. NumPy's numbers count as numbers (plain data handed over in
Python may hold them). :class:`SchemaRange` states a range in the JSON Schema only, for a value
whose class checks it when it is built (:class:`Built`).

:class:`Built` reads a plain-data form into an object: ``Annotated[ArmParams, Built(ArmParamsData,
ArmParamsData.build)]`` takes an ``ArmParams`` as it is, validates anything else as the model
``ArmParamsData`` and builds the object from it; the class's own ``TypeError``/``ValueError``
becomes the error at that value's path.
"""

from __future__ import annotations

import math
import numbers
import types
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import (
    BeforeValidator,
    Discriminator,
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import CoreSchema, PydanticCustomError, core_schema

from two_link_env.schema.errors import WRONG_FORM, WRONG_TYPE


def fail(text: str, kind: str = "invalid") -> PydanticCustomError:
    """The error a check raises: its text becomes the message (after the key's path).

    Args:
        text: The message.
        kind: The error's type: ``"invalid"`` for a wrong value, :data:`WRONG_TYPE` for an input
            of the wrong type (see :func:`~two_link_env.schema.errors.is_wrong_type`).
    """
    return PydanticCustomError(kind, "{message}", {"message": text})


def _is_real(value: Any) -> bool:
    """Whether ``value`` is a real number (Python's or NumPy's), not a boolean."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _number_string(value: str, integer: bool = False) -> str:
    """How to write a number that came as a string (PyYAML reads ``3e-4`` as one), or ``""``.

    YAML 1.1 reads a float with an exponent only with a point and a signed exponent
    (``3.0e-4``); a quoted number is a string whatever it spells.
    """
    try:
        number = float(value)
    except ValueError:
        return ""
    mantissa, e, exponent = value.strip().lower().partition("e")
    if not e:
        return " (a quoted number is a string; write it without the quotes)"
    mantissa += "" if "." in mantissa else ".0"
    exponent = exponent if exponent[:1] in ("+", "-") else f"+{exponent}"
    spelled = f"{mantissa}e{exponent}"
    if integer and number.is_integer():
        spelled = f"{int(number)} or {spelled}"
    return f" (YAML reads {value} as a string; write {spelled})"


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

    Python's numbers and NumPy's count; a string, a boolean or a non-finite value is refused.
    """

    def check(self, value: Any) -> float:
        """The value as a float, or the error that says what is allowed."""
        if isinstance(value, str):
            hint = _number_string(value)
            raise fail(f"expected a number, got the string {value!r}{hint}", WRONG_TYPE)
        if not _is_real(value):
            raise fail(f"expected a number, got {value!r}", WRONG_TYPE)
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
            hint = _number_string(value, integer=True)
            raise fail(f"expected {what}, got the string {value!r}{hint}", WRONG_TYPE)
        integral = isinstance(value, numbers.Integral) or (
            _is_real(value) and float(value).is_integer()  # YAML's 2.0e6
        )
        if not _is_real(value) or not integral:
            raise fail(f"expected {what}, got {value!r}", WRONG_TYPE)
        number = int(value)
        if not self.holds(number):
            raise fail(f"expected {what}, got {number}")
        return number


@dataclass(frozen=True)
class SchemaRange(_Range):
    """Bounds stated in the JSON Schema only: the class the value is built into checks them.

    For the fields of a config class whose ``__post_init__`` checks the range (and words the
    message) whatever the input, plain data or Python: the schema then tells an editor the same
    range, and the value is checked once.
    """

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        return handler(source)


@dataclass(frozen=True)
class Built:
    """Read a value as the plain-data ``form`` and build it into an object with ``build``.

    ``Annotated[T, Built(form, build)]``: an instance of ``T`` (a class, or a union of classes)
    is taken as it is; anything else is validated as ``form`` (a model or any annotated type)
    and passed to ``build``. A ``TypeError`` or ``ValueError`` that ``build`` raises (the
    class's own check) becomes the error at this value's path, with the class's message. The
    JSON Schema is the form's.
    """

    form: Any
    build: Callable[[Any], Any]

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        built = core_schema.no_info_after_validator_function(
            self._checked, handler.generate_schema(self.form)
        )
        objects = _classes(source)
        if not objects:
            return built

        def take(value: Any, validate: core_schema.ValidatorFunctionWrapHandler) -> Any:
            return value if isinstance(value, objects) else validate(value)

        return core_schema.no_info_wrap_validator_function(take, built)

    def _checked(self, data: Any) -> Any:
        try:
            return self.build(data)
        except TypeError as exc:
            raise fail(str(exc), WRONG_TYPE) from None
        except ValueError as exc:
            raise fail(str(exc)) from None


@dataclass(frozen=True)
class ReadAs:
    """Validate a field as ``form``, an annotated type built at run time, whatever its annotation.

    ``q0: Annotated[PerJointDist, ReadAs(per_joint_form)]``: type checkers read the annotation
    (what the field holds once read), pydantic validates and describes the field as ``form``.
    """

    form: Any

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        return handler.generate_schema(self.form)


def chosen_by(pick: Callable[[Any], str | None], expected: str) -> Discriminator:
    """A union's member chosen by the input: ``pick(value)`` returns the member's ``Tag``.

    For an input ``pick`` returns ``None`` for, the error is ``expected {expected}, got ...``
    (a wrong type, see :func:`~two_link_env.schema.errors.is_wrong_type`).
    """
    return Discriminator(pick, custom_error_type=WRONG_FORM, custom_error_message=expected)


def _classes(annotation: Any) -> tuple[type, ...]:
    """The classes an annotation names: itself, or the members of a union (``None`` left out)."""
    union = isinstance(annotation, types.UnionType) or get_origin(annotation) is Union
    members = get_args(annotation) if union else (annotation,)
    return tuple(
        m for m in members if isinstance(m, type) and get_origin(m) is None and m is not type(None)
    )


def _flag(value: Any) -> bool:
    if not isinstance(value, bool):
        raise fail(f"expected true or false, got {value!r}", WRONG_TYPE)
    return value


Flag = Annotated[bool, BeforeValidator(_flag)]
"""``true`` or ``false`` (not 0/1, not a string)."""


def _name(value: Any) -> str:
    if not isinstance(value, str):
        raise fail(f"expected a non-empty string, got {value!r}", WRONG_TYPE)
    if not value:
        raise fail("expected a non-empty string, got ''")
    return value


Name = Annotated[str, BeforeValidator(_name), Field(json_schema_extra={"minLength": 1})]
"""A non-empty string."""


@dataclass(frozen=True)
class _NoneIsEmpty:
    """For a mapping section: ``null`` (a key written with no value) means the defaults."""

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        return core_schema.no_info_before_validator_function(
            lambda value: {} if value is None else value, handler(source)
        )

    def __get_pydantic_json_schema__(
        self, schema: CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        return {"anyOf": [handler(schema), {"type": "null"}]}


NoneIsEmpty = _NoneIsEmpty()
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
    "SchemaRange",
    "UnitFraction",
    "chosen_by",
    "fail",
]
