"""Search spaces of ``two-link-arm tune``: the settings searched and their distributions.

The file (``agents/configs/search_spaces/ppo.yaml`` documents it; ``sac.yaml`` is SAC's) is
the pydantic model :class:`SearchSpaceFile` (``two-link-arm schema search-space`` writes its JSON
Schema)::

    algo: ppo                     # optional: the algorithm whose keywords are searched
    space:
      learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
      n_steps: {choice: [128, 256, 512]}
      n_epochs: {int: [5, 15]}
      policy_kwargs.net_arch: {choice: [[64, 64], [128, 128]]}
    initial:
      - {learning_rate: 3.0e-4, n_steps: 256}

:func:`space_from_dict` validates it into a :class:`SearchSpace` of :class:`Dimension`. This
module imports no Ray: :meth:`Dimension.tune_domain` does. :func:`apply_settings` writes a
trial's sampled values into a config; :func:`check_space_keys` refuses, before any trial, a
searched keyword that the base config's algorithm does not take.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Final

import yaml
from pydantic import AfterValidator, BeforeValidator, Discriminator, Field, Tag, model_validator

from agents.rl.algos import ALGO_NAMES, ALL_KEYWORDS, PPO_ONLY_SETTINGS, algo, algos_taking
from agents.rl.config import ENV_ID, ConfigError, ExperimentConfig, config_from_dict
from agents.schema import Name, SchemaError, StrictModel, did_you_mean, fail, validate

DISTRIBUTIONS: Final = ("uniform", "loguniform", "int", "choice")
"""Distribution names of a search space entry."""


class SearchSpaceError(SchemaError):
    """An invalid search space file (the file and the key are named)."""


def _bounds(value: Any) -> tuple[float, float]:
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        raise fail(f"expected [LOW, HIGH], got {value!r}")
    low, high = value
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise fail(f"expected finite LOW < HIGH, got {list(value)!r}")
    return low, high


Bounds = Annotated[tuple[float, float], BeforeValidator(_bounds)]
"""``[LOW, HIGH]``: two finite numbers, ``LOW < HIGH``."""


class Uniform(StrictModel):
    """``{uniform: [LOW, HIGH]}``: a float drawn uniformly from ``[LOW, HIGH]``."""

    uniform: Bounds


class LogUniform(StrictModel):
    """``{loguniform: [LOW, HIGH]}``: a float whose logarithm is uniform (``LOW > 0``)."""

    loguniform: Bounds

    @model_validator(mode="after")
    def _positive(self) -> LogUniform:
        if self.loguniform[0] <= 0:
            raise ValueError(f"loguniform needs LOW > 0, got {self.loguniform[0]!r}")
        return self


class IntRange(StrictModel):
    """``{int: [LOW, HIGH]}``: an integer from ``LOW`` to ``HIGH``, both included."""

    int_: Bounds = Field(alias="int")

    @model_validator(mode="after")
    def _integers(self) -> IntRange:
        if not all(float(v).is_integer() for v in self.int_):
            raise ValueError(f"int needs integer bounds, got {list(self.int_)!r}")
        return self


def _options(value: Any) -> Any:
    if not isinstance(value, list) or not value:
        raise fail(f"choice needs a non-empty list, got {value!r}")
    return value


class Choice(StrictModel):
    """``{choice: [A, B, ...]}``: one of the values (any YAML value)."""

    choice: Annotated[list[Any], BeforeValidator(_options), Field(min_length=1)]


def _distribution(value: Any) -> Any:
    """One entry names exactly one known distribution."""
    if isinstance(value, Mapping) and len(value) == 1:
        kind = next(iter(value))
        if kind in DISTRIBUTIONS:
            return value
        raise fail(
            f"unknown distribution {kind!r}{did_you_mean(kind, DISTRIBUTIONS)}; known: "
            f"{', '.join(DISTRIBUTIONS)}"
        )
    raise fail(f"expected one of {{{', '.join(DISTRIBUTIONS)}: ...}}, got {value!r}")


def _kind(value: Any) -> str | None:
    """The distribution an entry names (its one key), or the kind of a parsed entry."""
    if isinstance(value, Mapping):
        return next(iter(value), None)
    for kind, cls in zip(DISTRIBUTIONS, (Uniform, LogUniform, IntRange, Choice), strict=True):
        if isinstance(value, cls):
            return kind
    return None


Distribution = Annotated[
    Annotated[Uniform, Tag("uniform")]
    | Annotated[LogUniform, Tag("loguniform")]
    | Annotated[IntRange, Tag("int")]
    | Annotated[Choice, Tag("choice")],
    Discriminator(_kind),
    BeforeValidator(_distribution),
]


def _settings(value: Any) -> Any:
    if not isinstance(value, Mapping) or not value:
        raise fail("expected a non-empty mapping of settings")
    return value


def _registered(value: str) -> str:
    algo(value)  # a ValueError naming the registered algorithms
    return value


class SearchSpaceFile(StrictModel):
    """A search space file.

    Attributes:
        algo: The algorithm searched (``ppo``, ``sac``, ``td3``): its default config is the base
            of ``tune`` without ``--config``, and a base config must train it (``None``: any,
            PPO's default config by default).
        space: One entry per searched setting: a config key (a keyword of the algorithm such as
            ``learning_rate``, or ``n_envs``) or a dotted path into one of its mappings
            (``policy_kwargs.net_arch``, ``shaping.precision_weight``), mapped to its
            distribution.
        initial: Points tried first, each mapping some or all keys of ``space`` to a value (for a
            ``choice``, one of its values).
    """

    algo: (
        Annotated[
            Name, AfterValidator(_registered), Field(json_schema_extra={"enum": list(ALGO_NAMES)})
        ]
        | None
    ) = None
    space: Annotated[dict[str, Distribution], BeforeValidator(_settings)]
    initial: Annotated[list[dict[str, Any]], Field(default_factory=list, strict=False)]

    @model_validator(mode="after")
    def _initial_points(self) -> SearchSpaceFile:
        for i, point in enumerate(self.initial):
            extra = sorted(set(point) - set(self.space))
            if extra:
                raise ValueError(f"initial[{i}]: {extra} not in space")
            for key, value in point.items():
                entry = self.space[key]
                if isinstance(entry, Choice) and value not in entry.choice:
                    raise ValueError(f"initial[{i}].{key}: {value!r} is not one of {entry.choice}")
        return self


@dataclass(frozen=True)
class Dimension:
    """One searched setting.

    Attributes:
        key: Config key or dotted path (``policy_kwargs.net_arch``).
        kind: One of :data:`DISTRIBUTIONS`.
        args: ``(low, high)`` or, for ``choice``, the values.
    """

    key: str
    kind: str
    args: tuple[Any, ...]

    def tune_domain(self) -> Any:
        """The Ray Tune domain (a ``choice`` samples the index of its value)."""
        from ray import tune

        if self.kind == "uniform":
            return tune.uniform(*self.args)
        if self.kind == "loguniform":
            return tune.loguniform(*self.args)
        if self.kind == "int":
            return tune.randint(self.args[0], self.args[1] + 1)
        return tune.choice(list(range(len(self.args))))

    def decode(self, sampled: Any) -> Any:
        """The setting's value for a sampled one (a ``choice`` index becomes its value)."""
        if self.kind == "choice":
            return self.args[int(sampled)]
        if self.kind == "int":
            return int(sampled)
        return float(sampled)

    def encode(self, value: Any) -> Any:
        """The sampled value for a setting's value (for ``initial`` points)."""
        if self.kind == "choice":
            return self.args.index(value)
        return value


@dataclass(frozen=True)
class SearchSpace:
    """A parsed search space file: the dimensions, the points tried first and the algorithm."""

    dimensions: tuple[Dimension, ...]
    initial: tuple[dict[str, Any], ...] = ()
    algo: str | None = None

    def param_space(self) -> dict[str, Any]:
        """Ray Tune's ``param_space``."""
        return {d.key: d.tune_domain() for d in self.dimensions}

    def decode(self, sampled: Mapping[str, Any]) -> dict[str, Any]:
        """``{key: value}`` of a trial's sampled parameters."""
        return {d.key: d.decode(sampled[d.key]) for d in self.dimensions if d.key in sampled}

    def initial_points(self) -> list[dict[str, Any]]:
        """The ``initial`` points in sampled form (for ``points_to_evaluate``)."""
        by_key = {d.key: d for d in self.dimensions}
        return [{k: by_key[k].encode(v) for k, v in point.items()} for point in self.initial]


def _dimension(key: str, entry: Uniform | LogUniform | IntRange | Choice) -> Dimension:
    if isinstance(entry, Uniform):
        return Dimension(key, "uniform", entry.uniform)
    if isinstance(entry, LogUniform):
        return Dimension(key, "loguniform", entry.loguniform)
    if isinstance(entry, IntRange):
        return Dimension(key, "int", (int(entry.int_[0]), int(entry.int_[1])))
    return Dimension(key, "choice", tuple(entry.choice))


def space_from_dict(data: Any, source: str = "<space>") -> SearchSpace:
    """Validate search-space data (see ``agents/configs/search_spaces/ppo.yaml``).

    Raises:
        SearchSpaceError: For an unknown top-level key, an entry without exactly one known
            distribution, bad bounds, or an initial point naming an unknown key or value.
    """
    parsed = validate(SearchSpaceFile, data, source, error=SearchSpaceError)
    dims = tuple(_dimension(key, entry) for key, entry in parsed.space.items())
    space = SearchSpace(dims, tuple(dict(p) for p in parsed.initial), parsed.algo)
    if space.algo is not None:
        check_space_keys(space, space.algo, source)
    return space


def check_space_keys(space: SearchSpace, algo_name: str, source: str = "<space>") -> None:
    """Refuse a searched keyword that ``algo_name`` does not take (before any trial runs).

    Raises:
        SearchSpaceError: Naming the key and the algorithms that take it.
    """
    entry = algo(algo_name)
    for d in space.dimensions:
        top = d.key.split(".", 1)[0]
        known = top in ALL_KEYWORDS or top in PPO_ONLY_SETTINGS
        own = top in entry.keywords or (top in PPO_ONLY_SETTINGS and entry.name == "ppo")
        if known and not own:
            takers = algos_taking(top) or ["ppo"]
            raise SearchSpaceError(
                f"{source}: space.{d.key}: not a setting of algo {entry.name!r} (taken by: "
                f"{', '.join(takers)})"
            )


def apply_settings(config: ExperimentConfig, settings: Mapping[str, Any]) -> ExperimentConfig:
    """``config`` with ``settings`` (``{key or dotted path: value}``) applied and validated.

    Raises:
        agents.rl.config.ConfigError: If the result is not a valid config.
    """
    body = json.loads(json.dumps(config.to_dict()[ENV_ID]))  # a deep copy of plain data
    for key, value in settings.items():
        *parents, leaf = key.split(".")
        node = body
        for name in parents:
            child = node.get(name)
            if child is None:
                child = node[name] = {}
            if not isinstance(child, dict):
                raise ConfigError(f"{key}: {name!r} is not a mapping in the config")
            node = child
        node[leaf] = value
    return config_from_dict({ENV_ID: body}, "<search space>")


def load_space(path: str | Path) -> SearchSpace:
    """Read a search space YAML file.

    Raises:
        FileNotFoundError: If ``path`` does not exist.
        SearchSpaceError: If it is not valid YAML or not a valid space.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"search space file not found: {str(path)!r}")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError:
        raise SearchSpaceError(f"{path}: malformed YAML") from None
    return space_from_dict(data, str(path))


__all__ = [
    "DISTRIBUTIONS",
    "Dimension",
    "SearchSpace",
    "SearchSpaceError",
    "SearchSpaceFile",
    "apply_settings",
    "check_space_keys",
    "load_space",
    "space_from_dict",
]
