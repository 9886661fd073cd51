"""The schema library: one-line messages with the path, the range and the closest valid name."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Literal

import jsonschema
import pytest
import yaml
from pydantic import Discriminator, Field, Tag

from agents.cli import app as cli
from agents.schema import (
    Count,
    Flag,
    NonNegative,
    SchemaError,
    StrictModel,
    UnitFraction,
    did_you_mean,
    validate,
)


class Inner(StrictModel):
    rate: UnitFraction = 0.5
    on: Flag = True


class Linear(StrictModel):
    kind: Literal["linear"]
    start: NonNegative


class Constant(StrictModel):
    kind: Literal["constant"]
    value: NonNegative


def _kind(value):
    return "schedule" if isinstance(value, dict) else "number"


class Outer(StrictModel):
    steps: Count = 1
    mode: Literal["fast", "slow"] = "fast"
    inner: Inner = Field(default_factory=Inner)
    items: tuple[Inner, ...] = Field(default=(), strict=False)
    lr: Annotated[
        Annotated[NonNegative, Tag("number")]
        | Annotated[Annotated[Linear | Constant, Field(discriminator="kind")], Tag("schedule")],
        Discriminator(_kind),
    ] = 0.1


def message(data, **kw) -> str:
    with pytest.raises(SchemaError) as info:
        validate(Outer, data, "f.yaml", **kw)
    text = str(info.value)
    assert "\n" not in text
    return text


def test_an_unknown_key_names_the_allowed_keys_and_the_closest() -> None:
    text = message({"stpes": 3})
    assert text == (
        "f.yaml: unknown key(s) ['stpes'] (did you mean 'steps'?); allowed: "
        "['inner', 'items', 'lr', 'mode', 'steps']"
    )
    assert message({"items": [{}, {"rte": 1}]}, prefix="Root").startswith(
        "f.yaml: Root.items[1]: unknown key(s) ['rte'] (did you mean 'rate'?)"
    )


def test_the_path_leaves_out_the_union_tags() -> None:
    assert message({"lr": {"kind": "linear"}}) == "f.yaml: lr: needs start (a required key)"
    assert message({"lr": {"kind": "linar", "start": 1}}) == (
        "f.yaml: lr: unknown kind 'linar' (did you mean 'linear'?); expected one of "
        "['linear', 'constant']"
    )
    assert message({"lr": {"start": 1}}) == "f.yaml: lr: needs kind (which kind of entry this is)"
    assert message({"lr": -1}) == "f.yaml: lr: must be >= 0, got -1"


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"lr": "3e-4"}, "lr: expected a number, got the string '3e-4' (YAML reads 3e-4 as a "
         "string; write 3.0e-4)"),
        ({"steps": "1e6"}, "steps: expected an integer >= 1, got the string '1e6' (YAML reads "
         "1e6 as a string; write 1000000 or 1.0e+6)"),
        ({"steps": 0}, "steps: expected an integer >= 1, got 0"),
        ({"steps": 2.5}, "steps: expected an integer >= 1, got 2.5"),
        ({"steps": True}, "steps: expected an integer >= 1, got True"),
        ({"inner": {"rate": 1.5}}, "inner.rate: must be in (0, 1], got 1.5"),
        ({"inner": {"rate": float("nan")}}, "inner.rate: expected a finite number, got nan"),
        ({"inner": {"on": 1}}, "inner.on: expected true or false, got 1"),
        ({"inner": [1]}, "inner: expected a mapping, got a list"),
        ({"mode": "slwo"}, "mode: expected one of ['fast', 'slow'], got 'slwo' (did you mean "
         "'slow'?)"),
    ],
)  # fmt: skip
def test_a_bad_value_is_named_with_what_is_allowed(data, expected) -> None:
    assert message(data) == f"f.yaml: {expected}"


def test_integral_floats_are_counts_and_ints_are_numbers() -> None:
    parsed = validate(Outer, {"steps": 2.0e6, "lr": 1, "inner": {"rate": 1}}, "f.yaml")
    assert parsed.steps == 2_000_000
    assert isinstance(parsed.steps, int)
    assert parsed.lr == 1.0
    assert isinstance(parsed.lr, float)


def test_many_errors_are_counted_after_the_first_three() -> None:
    text = message({"steps": 0, "mode": "x", "inner": {"rate": 2}, "lr": -1, "items": [1]})
    assert text.count(";") == 2
    assert text.endswith("(and 2 more)")


def test_did_you_mean_only_suggests_close_names() -> None:
    assert did_you_mean("learning_rat", ["learning_rate", "gamma"]) == (
        " (did you mean 'learning_rate'?)"
    )
    assert did_you_mean("zzz", ["learning_rate", "gamma"]) == ""
    assert did_you_mean(3, ["3"]) == ""


# ----------------------------------------------------------------------------- the file kinds

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {
    "experiment": [*sorted((ROOT / "agents" / "configs").glob("*.yaml")),
                   *sorted((ROOT / "agents" / "shipped").glob("*/config.yml"))],
    "search-space": sorted((ROOT / "agents" / "configs" / "search_spaces").glob("*.yaml")),
    "agent": sorted((ROOT / "agents" / "shipped").glob("*/agent.json")),
}  # fmt: skip


def _read(path: Path):
    return (
        json.loads(path.read_text()) if path.suffix == ".json" else yaml.safe_load(path.read_text())
    )


@pytest.mark.parametrize("kind", sorted(SHIPPED))
def test_the_json_schema_of_each_kind_accepts_the_shipped_files(tmp_path, kind) -> None:
    out = tmp_path / f"{kind}.json"
    assert cli.main(["schema", kind, "--out", str(out)]) == 0
    schema = json.loads(out.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    assert SHIPPED[kind]
    for path in SHIPPED[kind]:
        assert not list(validator.iter_errors(_read(path))), path


@pytest.mark.parametrize(
    ("kind", "change"),
    [
        ("experiment", lambda d: d["TwoLinkArm-v0"].update(learning_rat=1.0)),
        ("experiment", lambda d: d["TwoLinkArm-v0"].update(learning_rate="3e-4")),
        ("experiment", lambda d: d["TwoLinkArm-v0"]["shaping"].update(action_scale=1.5)),
        ("experiment", lambda d: d["TwoLinkArm-v0"].update(learning_rate={"kind": "cosine"})),
        ("search-space", lambda d: d["space"].update(gamma={"normal": [0, 1]})),
        ("agent", lambda d: d.update(max_torque=[1.0, -2.0])),
    ],
)
def test_the_json_schema_refuses_what_the_loader_refuses(kind, change) -> None:
    from agents.cli.schema import KINDS, schema_of

    data = _read(SHIPPED[kind][0])
    change(data)
    assert list(jsonschema.Draft202012Validator(schema_of(kind)).iter_errors(data))
    with pytest.raises(SchemaError):
        validate(KINDS[kind].model, data, "f")


def test_schema_prints_and_never_overwrites_without_force(tmp_path, capsys) -> None:
    assert cli.main(["schema", "agent"]) == 0
    assert json.loads(capsys.readouterr().out)["title"] == "two-link-arm agent.json"
    out = tmp_path / "agent.json"
    out.write_text("mine")
    assert cli.main(["schema", "agent", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert out.read_text() == "mine"
    assert cli.main(["schema", "agent", "--out", str(out), "--force"]) == 0
    assert json.loads(out.read_text())["$schema"].endswith("2020-12/schema")
