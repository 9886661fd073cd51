"""Property-based tests (hypothesis) of the env's input contract.

* Random configurations, valid or not, with values spread over the whole float range: either the
  env refuses them at construction with a ValueError/TypeError, or 1000 steps of random finite
  actions (extremes included) keep every observation and reward finite.
* Random invalid values of every constructor keyword and reset argument: a ValueError/TypeError
  whose message names the keyword.
* A rejected ``step`` or ``reset`` leaves the env exactly as it was: its arrays and generators are
  unchanged, and it goes on exactly like a twin that never saw the bad call (single and vector).

Bounded for CI: every test has a fixed ``max_examples`` (the counts are in ``EXAMPLES``), no
deadline, ``derandomize=True`` and no example database, so every run tries the same cases. For a
longer local search, ``PROPERTY_EXAMPLES_SCALE=20 pytest tests/test_properties.py`` multiplies the
counts and draws new random cases each run.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from two_link_env import (  # noqa: E402
    ArmParams,
    BandLimitedNoise,
    Impulse,
    ParamRandomization,
    SetpointTask,
    Sinusoid,
    Step,
    TrackingTask,
    UniformAbsolute,
    UniformScale,
)
from two_link_env.env import TwoLinkArmEnv  # noqa: E402
from two_link_env.vector import TwoLinkArmVectorEnv  # noqa: E402

EXAMPLES = {
    "random_configs": 100,
    "invalid_single": 300,
    "invalid_vector": 100,
    "invalid_reset": 200,
    "rejected_single": 80,
    "rejected_vector": 50,
}
"""Generated cases per test (830 in all)."""


SCALE = int(os.environ.get("PROPERTY_EXAMPLES_SCALE", "1"))


def bounded(name: str) -> settings:
    return settings(
        max_examples=EXAMPLES[name] * SCALE,
        deadline=None,
        derandomize=SCALE == 1,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


# --------------------------------------------------------------------------- value strategies

EXTREMES = (5e-324, 1e-300, 1e-6, 1e-3, 1.0, 1e3, 1e6, 1e8, 1e20, 1e300, 1.7e308)


def magnitudes(low_exp: float = -12, high_exp: float = 12) -> st.SearchStrategy[float]:
    """Floats in ``[10**low_exp, 10**high_exp]`` spread over the decades, and the extremes there."""
    extremes = [x for x in EXTREMES if 10.0**low_exp <= x <= 10.0**high_exp]
    decades = st.floats(low_exp, high_exp).map(lambda e: 10.0**e)
    return st.one_of(decades, st.sampled_from(extremes)) if extremes else decades


def wide(low_exp: float, high_exp: float) -> st.SearchStrategy[float]:
    """:func:`magnitudes`, and now and then any extreme of the float range (valid or not)."""
    return st.one_of(magnitudes(low_exp, high_exp), st.sampled_from(EXTREMES))


def reals(low_exp: float = -12, high_exp: float = 12) -> st.SearchStrategy[float]:
    """Signed values over many decades (and 0), now and then an extreme of the float range."""
    return st.one_of(st.just(0.0), st.tuples(wide(low_exp, high_exp), st.booleans()).map(_signed))


def _signed(pair: tuple[float, bool]) -> float:
    return -pair[0] if pair[1] else pair[0]


def per_joint(values: st.SearchStrategy[float]) -> st.SearchStrategy[Any]:
    return st.one_of(values, st.tuples(values, values))


def distribution(values: st.SearchStrategy[float]) -> st.SearchStrategy[tuple]:
    """A ``("abs" | "scale", low, high)`` spec (built, and maybe refused, in the test)."""
    return st.tuples(st.sampled_from(["abs", "scale"]), values, values).map(
        lambda t: (t[0], min(t[1], t[2]), max(t[1], t[2]))
    )


def _dist(spec: Any) -> Any:
    if isinstance(spec, tuple) and spec and spec[0] in ("abs", "scale"):
        cls = UniformAbsolute if spec[0] == "abs" else UniformScale
        return cls(spec[1], spec[2])
    if isinstance(spec, tuple):
        return tuple(_dist(s) for s in spec)
    return spec


def maybe_sampled(values: st.SearchStrategy[float]) -> st.SearchStrategy[Any]:
    return st.one_of(per_joint(values), distribution(values))


@st.composite
def config_specs(draw: st.DrawFn) -> dict[str, Any]:
    """Plain-data description of an env configuration; :func:`build` makes the objects."""
    spec: dict[str, Any] = {}
    if draw(st.booleans()):
        spec["dt"] = draw(st.one_of(wide(-8, 1), st.sampled_from([0.01, 0.001, 0.1])))
    if draw(st.booleans()):
        spec["substeps"] = draw(st.sampled_from([1, 2, 3, 10, 1000, 0, 1001]))
    if draw(st.booleans()):
        spec["params"] = {
            k: draw(wide(-6, 6)) for k in ("m1", "m2", "l1", "l2") if draw(st.booleans())
        }
        if draw(st.booleans()):
            spec["params"]["g"] = draw(st.one_of(st.just(0.0), wide(-3, 4)))
        if draw(st.booleans()):
            spec["params"]["friction"] = draw(per_joint(st.one_of(st.just(0.0), wide(-6, 3))))
    if draw(st.booleans()):
        spec["max_torque"] = draw(per_joint(wide(-6, 12)))
    kind = draw(st.sampled_from(["default", "name", "setpoint", "tracking"]))
    if kind == "name":
        spec["task"] = draw(st.sampled_from(["thesis", "random", "tracking"]))
    elif kind == "setpoint":
        spec["task"] = (
            "setpoint",
            {
                "q0": draw(maybe_sampled(reals(-3, 7))),
                "qd": draw(maybe_sampled(reals(-3, 7))),
                "dq0": draw(per_joint(reals(-3, 7))),
                "move_time": draw(st.sampled_from([0.0, 1e-300, 1e-4, 1e-3, 0.3, 2.0, 1e300])),
            },
        )
    elif kind == "tracking":
        spec["task"] = (
            "tracking",
            {
                "center": draw(per_joint(reals(-3, 7))),
                "amplitude": draw(maybe_sampled(reals(-3, 7))),
                "frequency": draw(maybe_sampled(st.one_of(st.just(0.0), wide(-3, 5)))),
                "phase": draw(per_joint(reals(-3, 8))),
            },
        )
    if draw(st.booleans()):
        spec["randomization"] = {
            k: draw(distribution(wide(-4, 4)))
            for k in ("m1", "m2", "l1", "l2")
            if draw(st.booleans())
        }
    disturbances = []
    for _ in range(draw(st.integers(0, 2))):
        d = draw(st.sampled_from(["sinusoid", "step", "impulse", "noise"]))
        amplitude = draw(maybe_sampled(reals(-3, 12)))
        if d == "sinusoid":
            disturbances.append(
                (d, {"amplitude": amplitude, "frequency": draw(per_joint(wide(-3, 6)))})
            )
        elif d == "step":
            disturbances.append((d, {"amplitude": amplitude, "time": draw(wide(-3, 1))}))
        elif d == "impulse":
            disturbances.append((d, {"amplitude": amplitude, "duration": draw(wide(-3, 0))}))
        else:
            disturbances.append(
                (
                    d,
                    {
                        "std": draw(wide(-3, 6)),
                        "cutoff": draw(wide(-2, 4)),
                        "n_components": draw(st.integers(1, 4)),
                    },
                )
            )
    if disturbances:
        spec["disturbance"] = disturbances
    if draw(st.booleans()):
        spec["observation_noise"] = draw(per_joint(st.one_of(st.just(0.0), wide(-4, 8))))
    for key in (
        "reward_tracking_weight",
        "reward_velocity_weight",
        "reward_control_weight",
        "divergence_penalty",
    ):
        if draw(st.booleans()):
            spec[key] = draw(st.one_of(st.just(0.0), wide(-4, 8)))
    if draw(st.booleans()):
        spec["max_speed"] = draw(wide(-3, 8))
    return spec


DISTURBANCES = {"sinusoid": Sinusoid, "step": Step, "impulse": Impulse, "noise": BandLimitedNoise}


def build(spec: dict[str, Any]) -> dict[str, Any]:
    """Env keywords from a spec (raises what the config objects raise for invalid values)."""
    kwargs = dict(spec)
    if "params" in spec:
        kwargs["params"] = ArmParams(**spec["params"])
    if isinstance(spec.get("task"), tuple):
        kind, fields = spec["task"]
        cls = SetpointTask if kind == "setpoint" else TrackingTask
        kwargs["task"] = cls(**{k: _dist(v) for k, v in fields.items()})
    if "randomization" in spec:
        kwargs["randomization"] = ParamRandomization(
            **{k: _dist(v) for k, v in spec["randomization"].items()}
        )
    if "disturbance" in spec:
        kwargs["disturbance"] = tuple(
            DISTURBANCES[kind](**{k: _dist(v) for k, v in fields.items()})
            for kind, fields in spec["disturbance"]
        )
    return kwargs


ACTION_VALUES = (0.0, 1.0, -1.0, 0.5, 1e-300, -5e-324, 1e300, -1.7e308, 3.4e38, 2.0, -7.0)


def actions(seed: int, steps: int, n: int | None = None) -> np.ndarray:
    """Random finite actions: uniform in [-1.5, 1.5], a quarter of them extreme finite values."""
    rng = np.random.default_rng(seed)
    shape = (steps, 2) if n is None else (steps, n, 2)
    a = rng.uniform(-1.5, 1.5, shape)
    extreme = rng.random(shape) < 0.25
    a[extreme] = rng.choice(ACTION_VALUES, size=int(extreme.sum()))
    return a


# --------------------------------------------------------------------------- finite observations

REFUSED: list[str] = []
"""Messages of the configurations refused at construction (inspected while writing the tests)."""


@pytest.mark.slow
@bounded("random_configs")
@given(spec=config_specs(), seed=st.integers(0, 2**32 - 1))
def test_random_configs_are_refused_or_keep_observations_and_rewards_finite(
    spec: dict[str, Any], seed: int
) -> None:
    try:
        env = TwoLinkArmEnv(**build(spec))
    except (ValueError, TypeError) as exc:  # anything else (OverflowError, ...) fails the test
        REFUSED.append(str(exc))
        return
    obs, info = env.reset(seed=seed)
    assert np.isfinite(obs).all(), obs
    steps = 1000
    for a in actions(seed, steps):
        obs, reward, terminated, _, info = env.step(a)
        assert np.isfinite(obs).all(), (obs, info)
        assert math.isfinite(reward), (reward, info)
        assert env.observation_space.contains(obs)
        if terminated:
            obs, info = env.reset()
            assert np.isfinite(obs).all(), obs


# --------------------------------------------------------------------------- invalid keywords

NOT_REAL = st.sampled_from(["1.0", "x", None, True, 1j, [], {}, b"1", object()])
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])
NEGATIVE = magnitudes().map(lambda x: -x)


def bad_pair(element: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """A value that is not a valid per-joint pair, or a pair with a bad element."""
    return st.one_of(
        element,
        st.tuples(element, st.just(1.0)),
        st.tuples(st.just(1.0), element),
        st.just((1.0, 1.0, 1.0)),
        st.just(()),
        st.just("ab"),
    )


INVALID: dict[str, tuple[st.SearchStrategy[Any], tuple[str, ...]]] = {
    "dt": (
        st.one_of(
            NOT_REAL,
            NON_FINITE,
            NEGATIVE,
            st.just(0.0),
            magnitudes(0.01, 300),
            magnitudes(-300, -6.01),
        ),
        ("dt",),
    ),
    "substeps": (
        st.one_of(NOT_REAL, st.integers(max_value=0), st.integers(min_value=1001), st.just(2.0)),
        ("substeps",),
    ),
    "params": (
        st.one_of(
            st.sampled_from(["heavy", 3, [1.0]]),
            st.fixed_dictionaries({"m1": st.one_of(NEGATIVE, NON_FINITE, NOT_REAL)}),
            st.fixed_dictionaries({"mass": st.just(1.0)}),
        ),
        ("params", "m1", "ArmParams"),
    ),
    "max_torque": (
        bad_pair(st.one_of(NOT_REAL, NON_FINITE, NEGATIVE, st.just(0.0))),
        ("max_torque",),
    ),
    "task": (st.one_of(st.text(max_size=5), st.integers(), st.just(1.5)), ("task",)),
    "randomization": (st.sampled_from([3, "m1", [1.0], 1.5]), ("randomization",)),
    "disturbance": (
        st.one_of(st.text(max_size=5), st.sampled_from([3, 1.5, [3], ["sin"]])),
        ("disturbance",),
    ),
    "observation_noise": (
        bad_pair(st.one_of(NOT_REAL, NON_FINITE, NEGATIVE, magnitudes(6.01, 300))),
        ("observation_noise",),
    ),
    "max_speed": (
        st.one_of(NOT_REAL, NON_FINITE, NEGATIVE, st.just(0.0), magnitudes(6.01, 300)),
        ("max_speed",),
    ),
    "render_mode": (st.one_of(st.text(max_size=5), st.integers()), ("render_mode",)),
}
for _key in (
    "reward_tracking_weight",
    "reward_velocity_weight",
    "reward_control_weight",
    "divergence_penalty",
):
    INVALID[_key] = (st.one_of(NOT_REAL, NON_FINITE, NEGATIVE, magnitudes(6.01, 300)), (_key,))

VECTOR_INVALID = {
    "num_envs": (st.one_of(NOT_REAL, st.integers(max_value=0), st.just(2.0)), ("num_envs",)),
    "max_episode_steps": (
        st.one_of(st.sampled_from(["1", True, 1.5]), st.integers(max_value=0)),
        ("max_episode_steps",),
    ),
    "autoreset_mode": (st.one_of(st.text(max_size=5), st.integers()), ("autoreset_mode",)),
    "num_threads": (
        st.one_of(st.sampled_from(["many", 1.5, True]), st.integers(max_value=0)),
        ("num_threads",),
    ),
}


VALID = {
    "render_mode": (None, "human", "rgb_array"),
    "task": ("thesis", "random", "tracking"),
    "autoreset_mode": ("NextStep", "SameStep", "Disabled"),
}
"""Values an invalid-value strategy can hit by chance (text strategies) that are valid."""


def is_valid(key: str, value: Any, vector: bool = False) -> bool:
    if vector and key == "render_mode":
        return value in (None, "rgb_array")
    return isinstance(value, str | None) and value in VALID.get(key, ())


def assert_refused_naming(make: Any, names: tuple[str, ...]) -> None:
    with pytest.raises((ValueError, TypeError)) as info:
        make()
    message = str(info.value)
    assert any(name in message for name in names), message


@bounded("invalid_single")
@given(data=st.data(), key=st.sampled_from(sorted(INVALID)))
def test_invalid_keyword_values_raise_naming_the_keyword(data: st.DataObject, key: str) -> None:
    strategy, names = INVALID[key]
    value = data.draw(strategy, label=key)
    if is_valid(key, value):
        return
    assert_refused_naming(lambda: TwoLinkArmEnv(**{key: value}), names)


@bounded("invalid_vector")
@given(data=st.data(), key=st.sampled_from(sorted({**INVALID, **VECTOR_INVALID})))
def test_invalid_vector_keyword_values_raise_naming_the_keyword(
    data: st.DataObject, key: str
) -> None:
    strategy, names = {**INVALID, **VECTOR_INVALID}[key]
    value = data.draw(strategy, label=key)
    if is_valid(key, value, vector=True):
        return
    kwargs = {"num_envs": 2, key: value} if key != "num_envs" else {key: value}
    assert_refused_naming(lambda: TwoLinkArmVectorEnv(**kwargs), names)


BAD_SEEDS = st.one_of(
    st.integers(max_value=-1), st.sampled_from(["7", 1.5, True, np.float64(2.0), 2j, b"1"])
)
BAD_OPTIONS = st.one_of(
    st.fixed_dictionaries({"q0": bad_pair(st.one_of(NOT_REAL, NON_FINITE, magnitudes(6.01, 300)))}),
    st.fixed_dictionaries({"qd": bad_pair(st.one_of(NOT_REAL, NON_FINITE, magnitudes(6.01, 300)))}),
    st.fixed_dictionaries(
        {"dq0": bad_pair(st.one_of(NOT_REAL, NON_FINITE, magnitudes(6.01, 300)))}
    ),
    st.fixed_dictionaries({"params": st.sampled_from([{"m1": -1.0}, {"mass": 1.0}, 3, "x"])}),
    st.fixed_dictionaries({"target": st.just((0.0, 0.0))}),
)


def _option_names(call: dict[str, Any]) -> tuple[str, ...]:
    if "seed" in call:
        return ("seed",)
    key = next(iter(call["options"]))
    return (key, "m1", "ArmParams") if key == "params" else (key,)


RESET_CALLS = st.one_of(
    BAD_SEEDS.map(lambda s: {"seed": s}),
    BAD_OPTIONS.map(lambda o: {"options": o}),
    st.sampled_from([3, "q0", [("q0", 1)]]).map(lambda o: {"options": o}),
)


@bounded("invalid_reset")
@given(call=RESET_CALLS, vector=st.booleans())
def test_invalid_reset_arguments_raise_naming_the_argument(call: dict, vector: bool) -> None:
    env = TwoLinkArmVectorEnv(2) if vector else TwoLinkArmEnv()
    names = ("options",) if not isinstance(call.get("options", {}), dict) else _option_names(call)
    assert_refused_naming(lambda: env.reset(**call), names)


# --------------------------------------------------------------------------- rejected calls


def snapshot(env: Any) -> dict[str, Any]:
    """Everything a later step or reset reads: the batch arrays and every generator's state."""
    b = env._batch
    rngs = env._rngs if isinstance(env, TwoLinkArmVectorEnv) else [env.np_random]
    return {
        "arrays": {
            k: getattr(b, k).copy()
            for k in ("x", "k", "plant", "terms", "ref", "noise", "diverged", "obs", "out")
        },
        "rngs": [None if r is None else r.bit_generator.state for r in rngs],
        "noise_rngs": [None if r is None else r.bit_generator.state for r in b._noise_rngs],
        "extra": (
            (env.base_seed, env.np_random_seed, env._autoreset.copy(), env._has_reset)
            if isinstance(env, TwoLinkArmVectorEnv)
            else (env.np_random_seed, env._has_reset)
        ),
    }


def assert_same_snapshot(a: dict, b: dict) -> None:
    for key, value in a["arrays"].items():
        np.testing.assert_array_equal(value, b["arrays"][key], err_msg=key)
    assert a["rngs"] == b["rngs"]
    assert a["noise_rngs"] == b["noise_rngs"]
    for x, y in zip(a["extra"], b["extra"], strict=True):
        np.testing.assert_array_equal(np.asarray(x, dtype=object), np.asarray(y, dtype=object))


BAD_ACTION_ARRAYS = st.one_of(
    st.sampled_from(["U", "S", "c", "O", "b"]).map(lambda kind: ("dtype", kind)),
    st.tuples(st.just("nonfinite"), st.sampled_from([math.nan, math.inf, -math.inf])),
    st.tuples(st.just("shape"), st.sampled_from([(3,), (1, 2), (), (2, 2)])),
)


def bad_action(kind: tuple, shape: tuple[int, ...], row: int) -> np.ndarray:
    tag, arg = kind
    if tag == "dtype":
        good = np.full(shape, 0.5)
        return {
            "U": good.astype(str),
            "S": good.astype(bytes),
            "c": good + 0j,
            "O": good.astype(object),
            "b": good > 0,
        }[arg]
    if tag == "nonfinite":
        a = np.full(shape, 0.5)
        a[(row, 0) if len(shape) == 2 else (0,)] = arg
        return a
    return np.zeros(arg if len(shape) == 1 else (*arg, 5))


def make_bad_call(env: Any, bad: tuple, shape: tuple[int, ...], row: int) -> None:
    if bad[0] == "step":
        env.step(bad_action(bad[1], shape, row))
    else:
        env.reset(**bad[1])


SINGLE_KW = {
    "task": "random",
    "observation_noise": (0.01, 0.05),
    "randomization": ParamRandomization(m2=UniformScale(0.5, 2.0)),
    "disturbance": BandLimitedNoise(std=UniformAbsolute(0.0, 2.0), n_components=3),
}


@pytest.mark.slow
@bounded("rejected_single")
@given(
    prefix=st.integers(0, 140),
    bad=st.one_of(
        BAD_ACTION_ARRAYS.map(lambda k: ("step", k)), RESET_CALLS.map(lambda c: ("reset", c))
    ),
    seed=st.integers(0, 2**16),
)
def test_a_rejected_call_leaves_the_single_env_exactly_as_it_was(prefix, bad, seed) -> None:
    env, twin = TwoLinkArmEnv(**SINGLE_KW), TwoLinkArmEnv(**SINGLE_KW)
    env.reset(seed=seed)
    twin.reset(seed=seed)
    for a in actions(seed, prefix):  # past noise blocks of 128 steps
        env.step(a)
        twin.step(a)
    before = snapshot(env)
    with pytest.raises((ValueError, TypeError)):
        make_bad_call(env, bad, (2,), 0)
    assert_same_snapshot(before, snapshot(env))
    for a in actions(seed + 1, 30):
        r1, r2 = env.step(a), twin.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        assert r1[1:4] == r2[1:4]
    np.testing.assert_array_equal(env.reset()[0], twin.reset()[0])


@pytest.mark.slow
@bounded("rejected_vector")
@given(
    prefix=st.integers(0, 30),
    bad=st.one_of(
        BAD_ACTION_ARRAYS.map(lambda k: ("step", k)), RESET_CALLS.map(lambda c: ("reset", c))
    ),
    mode=st.sampled_from(["NextStep", "SameStep"]),
    row=st.integers(0, 4),
    first=st.booleans(),
)
def test_a_rejected_call_leaves_the_vector_env_exactly_as_it_was(
    prefix, bad, mode, row, first
) -> None:
    """``first``: the bad call comes before any reset seeded by the caller (a reset without a seed
    on a fresh env, which draws the base seed from the OS)."""
    n = 5
    kw = {**SINGLE_KW, "max_episode_steps": 25, "autoreset_mode": mode}
    env, twin = TwoLinkArmVectorEnv(n, **kw), TwoLinkArmVectorEnv(n, **kw)
    if first and bad[0] == "reset":
        before = snapshot(env)
        with pytest.raises((ValueError, TypeError)):
            env.reset(**bad[1])
        assert_same_snapshot(before, snapshot(env))
        return
    env.reset(seed=3)
    twin.reset(seed=3)
    for a in actions(prefix, prefix, n):
        env.step(a)
        twin.step(a)
    if bad[0] == "step" and bad[1][0] == "nonfinite" and env._autoreset[row]:
        row = int(np.flatnonzero(~env._autoreset)[0]) if (~env._autoreset).any() else row
        if env._autoreset.all():  # every arm is being reset: any real action is valid then
            return
    before = snapshot(env)
    with pytest.raises((ValueError, TypeError)):
        make_bad_call(env, bad, (n, 2), row)
    assert_same_snapshot(before, snapshot(env))
    for a in actions(prefix + 1, 30, n):
        r1, r2 = env.step(a), twin.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(env.reset()[0], twin.reset()[0])
