"""Randomized plants and disturbances: reproducible, seed-sensitive, inside their specs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from two_link_env import (
    ArmParams,
    BandLimitedNoise,
    ParamRandomization,
    Sinusoid,
    Step,
    UniformAbsolute,
    UniformScale,
)
from two_link_env.env import TwoLinkArmEnv
from two_link_env.simulation import EnvConfig, sample_episode

SPEC = ParamRandomization(
    m1=UniformScale(0.5, 2.0),
    m2=UniformAbsolute(5.0, 10.0),
    l1=UniformScale(0.9, 1.1),
    l2=0.7,
    friction=UniformAbsolute(0.0, 0.3),
)
NOMINAL = ArmParams(m1=2.0, l1=0.5)


def test_same_seed_same_plant_and_disturbance() -> None:
    kwargs = {
        "params": NOMINAL,
        "randomization": SPEC,
        "disturbance": (Sinusoid(phase=UniformAbsolute(0, 6.0)), Step(time=UniformAbsolute(0, 2))),
    }
    a, b = TwoLinkArmEnv(**kwargs), TwoLinkArmEnv(**kwargs)
    for seed in (0, 1, 2):
        _, _ia = a.reset(seed=seed)
        _, _ib = b.reset(seed=seed)
        assert a.plant_params == b.plant_params
        np.testing.assert_array_equal(a._batch.terms, b._batch.terms)
    a.reset(seed=0)
    p0, t0 = a.plant_params, a._batch.terms.copy()
    a.reset(seed=1)
    assert a.plant_params != p0
    assert not np.array_equal(a._batch.terms, t0)


def test_samples_stay_within_their_specs() -> None:
    config = EnvConfig(params=NOMINAL, randomization=SPEC, task="random")
    rng = np.random.default_rng(0)
    m1, m2, l1, l2, b = [], [], [], [], []
    for _ in range(2000):
        ep = sample_episode(config, rng)
        p = ep.params
        m1.append(p.m1), m2.append(p.m2), l1.append(p.l1), l2.append(p.l2), b.append(p.friction)
        assert np.all((ep.x0[:2] >= -math.pi) & (ep.x0[:2] <= math.pi))
        assert np.all((ep.ref[:, 1] >= -math.pi) & (ep.ref[:, 1] <= math.pi))
    m1, m2, l1, b = map(np.array, (m1, m2, l1, b))
    assert m1.min() >= 1.0
    assert m1.max() <= 4.0
    assert m1.max() - m1.min() > 2.5
    assert m2.min() >= 5.0
    assert m2.max() <= 10.0
    assert l1.min() >= 0.45
    assert l1.max() <= 0.55
    assert set(l2) == {0.7}  # fixed value
    assert b.min() >= 0.0
    assert b.max() <= 0.3
    assert abs(np.corrcoef(b[:, 0], b[:, 1])[0, 1]) < 0.1  # independent draws per joint


def test_without_randomization_the_nominal_plant_is_used() -> None:
    env = TwoLinkArmEnv(params=NOMINAL)
    _, info = env.reset(seed=5)
    assert env.plant_params == NOMINAL
    assert info["params_m1"] == 2.0


def test_thesis_heavy_payload_as_fixed_randomization() -> None:
    env = TwoLinkArmEnv(randomization=ParamRandomization(m1=10.0, m2=10.0))
    env.reset(seed=0)
    assert env.plant_params == ArmParams(m1=10.0, m2=10.0)


def test_noise_realization_depends_on_seed_only() -> None:
    config = EnvConfig(disturbances=(BandLimitedNoise(std=1.0),))
    e1 = sample_episode(config, np.random.default_rng(3))
    e2 = sample_episode(config, np.random.default_rng(3))
    e3 = sample_episode(config, np.random.default_rng(4))
    np.testing.assert_array_equal(e1.terms, e2.terms)
    assert not np.array_equal(e1.terms, e3.terms)
    assert e1.terms.shape == (32, 6)
    assert np.all((e1.terms[:, 2] > 0) & (e1.terms[:, 2] <= 5.0))


def test_unseeded_reset_is_still_recorded_by_gymnasium() -> None:
    """An unseeded env draws its seed from OS entropy; np_random_seed records it."""
    env = TwoLinkArmEnv(task="random")
    obs, _ = env.reset()
    seed = env.np_random_seed
    assert isinstance(seed, int)
    assert seed >= 0
    replay = TwoLinkArmEnv(task="random")
    obs2, _ = replay.reset(seed=seed)
    np.testing.assert_array_equal(obs, obs2)


@pytest.mark.parametrize("dist", [UniformScale, UniformAbsolute])
def test_range_with_low_above_high_raises(dist: type) -> None:
    with pytest.raises(ValueError, match=f"{dist.__name__} needs low <= high"):
        dist(2.0, 1.0)


def test_randomization_rejects_non_distributions() -> None:
    with pytest.raises(TypeError, match="m2 must be a real number"):
        ParamRandomization(m2=[1.0, 2.0])  # type: ignore[arg-type]
