"""The native vector env: Gymnasium's VectorEnv contract and exact equivalence with gym.make."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from two_link_env import (
    ArmParams,
    BandLimitedNoise,
    ParamRandomization,
    Sinusoid,
    Step,
    UniformAbsolute,
    UniformScale,
)
from two_link_env.kernel import BLOCK
from two_link_env.plant_info import PARAMS_INFO_KEYS
from two_link_env.simulation import PARALLEL_MIN_ARMS
from two_link_env.vector import INFO_KEYS, TwoLinkArmVectorEnv

ROOT = Path(__file__).resolve().parents[1]

RANDOM_KW = {
    "task": "random",
    "randomization": ParamRandomization(
        m1=UniformScale(0.8, 1.2), m2=UniformScale(0.5, 2.0), friction=UniformAbsolute(0.0, 0.2)
    ),
    "disturbance": (
        Sinusoid(amplitude=UniformAbsolute(0.0, 5.0), phase=UniformAbsolute(0.0, 6.0)),
        Step(amplitude=3.0, time=UniformAbsolute(0.0, 0.3)),
        BandLimitedNoise(std=4.0, cutoff=8.0, n_components=6),
    ),
    "observation_noise": (0.01, 0.05),
}


def make_vec(n: int, **kw) -> TwoLinkArmVectorEnv:
    return gym.make_vec("TwoLinkArm-v0", num_envs=n, vectorization_mode="vector_entry_point", **kw)


def assert_same(a, b, path: str = "info") -> None:
    """Exact, recursive equality of (vector) infos: keys, masks, dtypes and values."""
    if isinstance(a, dict):
        assert isinstance(b, dict), path
        assert set(a) == set(b), (path, sorted(set(a) ^ set(b)))
        for key in a:
            assert_same(a[key], b[key], f"{path}/{key}")
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype, (path, a.dtype, b.dtype)
    if a.dtype == object:
        for x, y in zip(a, b, strict=True):
            assert (x is None) == (y is None), path
            if x is not None:
                np.testing.assert_array_equal(x, y, err_msg=path)
    else:
        np.testing.assert_array_equal(a, b, err_msg=path)


def test_make_vec_returns_native_env() -> None:
    envs = make_vec(3)
    assert isinstance(envs.unwrapped, TwoLinkArmVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert envs.max_episode_steps == 1000  # passed by make_vec from the registration
    assert envs.observation_space.shape == (3, 16)
    assert envs.action_space.shape == (3, 2)
    assert envs.single_observation_space == gym.make("TwoLinkArm-v0").observation_space
    assert envs.single_action_space == gym.make("TwoLinkArm-v0").action_space
    assert envs.spec.id == "TwoLinkArm-v0"
    obs, info = envs.reset(seed=0)
    assert obs.dtype == np.float32
    assert envs.observation_space.contains(obs)
    keys = (*INFO_KEYS, *PARAMS_INFO_KEYS)
    assert set(info) == {*keys, *(f"_{k}" for k in keys)}
    assert all(info[f"_{k}"].all() for k in keys)
    envs.close()
    assert envs.closed
    # with a vector_entry_point registered, make_vec picks it by default
    assert isinstance(gym.make_vec("TwoLinkArm-v0", num_envs=2).unwrapped, TwoLinkArmVectorEnv)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
@pytest.mark.parametrize("max_speed", [100.0, 4.0])
def test_identical_to_sync_vector_env(mode: str, max_speed: float) -> None:
    """Everything, infos included, equals SyncVectorEnv over gym.make (max_speed=4: divergences)."""
    n, steps = 5, 95
    kw = {**RANDOM_KW, "max_speed": max_speed}
    native = make_vec(n, autoreset_mode=mode, max_episode_steps=40, **kw)
    sync = gym.make_vec(
        "TwoLinkArm-v0",
        num_envs=n,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode(mode)},
        max_episode_steps=40,
        **kw,
    )
    o1, i1 = native.reset(seed=11)
    o2, i2 = sync.reset(seed=11)
    np.testing.assert_array_equal(o1, o2)
    assert_same(i1, i2)
    rng = np.random.default_rng(5)
    dones = 0
    for t in range(steps):
        a = rng.uniform(-1.2, 1.2, (n, 2)).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
            assert x.dtype == y.dtype
        assert_same(r1[4], r2[4], f"step {t}")
        dones += int((r1[2] | r1[3]).sum())
    assert dones >= n  # every arm ended at least one episode (truncation or divergence)
    if max_speed < 10:
        assert native.unwrapped._batch.diverged.any() or dones > 2 * n


@pytest.mark.parametrize(
    ("n", "steps", "limit"),
    [(4, 75, 30), pytest.param(2 * BLOCK + 7, 25, 10, marks=pytest.mark.slow)],  # 263 arms: 3 s
)
def test_arm_i_equals_single_env_seeded_s_plus_i(n: int, steps: int, limit: int) -> None:
    """Arm i of a vector env seeded s == gym.make env reset with seed s + i, across autoresets.

    With 2 blocks + 7 arms, most arms run in SIMD lanes of the kernel and the last few in its
    scalar remainder loop, while each single env is a batch of one: still bit-identical.
    """
    s = 100
    kw = {**RANDOM_KW, "max_speed": 6.0}
    envs = make_vec(n, max_episode_steps=limit, **kw)
    singles = [gym.make("TwoLinkArm-v0", max_episode_steps=limit, **kw) for _ in range(n)]
    obs, info = envs.reset(seed=s)
    single_out = [e.reset(seed=s + i) for i, e in enumerate(singles)]
    for i, (o, inf) in enumerate(single_out):
        np.testing.assert_array_equal(obs[i], o)
        for key in PARAMS_INFO_KEYS:
            np.testing.assert_array_equal(info[key][i], inf[key], err_msg=key)
    need_reset = [False] * n
    rng = np.random.default_rng(0)
    n_resets = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rew, term, trunc, info = envs.step(actions)
        for i, e in enumerate(singles):
            if need_reset[i]:  # NextStep: this step reset arm i
                o, inf = e.reset()
                r, te, tr = 0.0, False, False
                n_resets += 1
                assert info["_params_m2"][i]
            else:
                o, r, te, tr, inf = e.step(actions[i])
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r
            assert (term[i], trunc[i]) == (te, tr)
            for key in ("t", "q", "dq", "tau", "tau_dist", "qd", "reward_tracking", "diverged",
                        *PARAMS_INFO_KEYS):  # fmt: skip
                np.testing.assert_array_equal(info[key][i], inf[key], err_msg=key)
            need_reset[i] = te or tr
    assert n_resets >= n
    assert envs.np_random_seed == tuple(s + i for i in range(n))


def test_disabled_mode_and_reset_mask() -> None:
    n = 4
    envs = make_vec(n, autoreset_mode="Disabled", max_episode_steps=3, **RANDOM_KW)
    sync = gym.make_vec(
        "TwoLinkArm-v0",
        num_envs=n,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.DISABLED},
        max_episode_steps=3,
        **RANDOM_KW,
    )
    envs.reset(seed=1)
    sync.reset(seed=1)
    a = np.full((n, 2), 0.3, dtype=np.float32)
    for _ in range(3):
        out1, out2 = envs.step(a), sync.step(a)
    assert out1[3].all()
    np.testing.assert_array_equal(out1[0], out2[0])
    mask = np.array([True, False, True, False])
    o1, i1 = envs.reset(options={"reset_mask": mask})
    o2, i2 = sync.reset(options={"reset_mask": mask.copy()})
    np.testing.assert_array_equal(o1, o2)
    assert_same(i1, i2)
    np.testing.assert_array_equal(envs.unwrapped.elapsed_steps, [0, 3, 0, 3])


def test_seed_none_is_drawn_and_recorded() -> None:
    envs = make_vec(3, **RANDOM_KW)
    obs, info = envs.reset()
    base = envs.unwrapped.base_seed
    assert isinstance(base, int)
    assert envs.np_random_seed == (base, base + 1, base + 2)
    again = make_vec(3, **RANDOM_KW)
    obs2, info2 = again.reset(seed=base)
    np.testing.assert_array_equal(obs, obs2)
    assert_same(info, info2)
    other, _ = again.reset(seed=base + 7)
    assert not np.array_equal(other, obs)
    # a seed list: None keeps that arm's generator running
    again.reset(seed=[5, None, 7])
    assert again.np_random_seed == (5, base + 8, 7)


def test_per_arm_and_shared_options() -> None:
    envs = make_vec(3)
    qd = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]])
    params = [ArmParams(m1=2.0), {"m2": 3.0}, ArmParams()]
    obs, info = envs.reset(seed=0, options={"qd": qd, "params": params, "q0": (0.0, 0.0)})
    np.testing.assert_array_equal(info["qd"], qd)
    np.testing.assert_array_equal(info["q"], np.zeros((3, 2)))
    np.testing.assert_array_equal(info["params_m1"], [2.0, 1.0, 1.0])
    np.testing.assert_array_equal(info["params_m2"], [1.0, 3.0, 1.0])
    single = gym.make("TwoLinkArm-v0")
    o, _ = single.reset(seed=1, options={"qd": (0.3, 0.4), "params": {"m2": 3.0}, "q0": (0, 0)})
    np.testing.assert_array_equal(obs[1], o)
    o, inf = envs.reset(options={"qd": (1.0, -1.0), "reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(inf["qd"][1], [1.0, -1.0])
    assert inf["_qd"].tolist() == [False, True, False]
    np.testing.assert_array_equal(o[0], obs[0])


def test_outputs_handed_out_stay_valid() -> None:
    envs = make_vec(2)
    obs0, info0 = envs.reset(seed=0)
    kept = obs0.copy(), info0["qd"].copy()
    obs1, *_ = envs.step(np.ones((2, 2), dtype=np.float32))
    np.testing.assert_array_equal(obs0, kept[0])
    np.testing.assert_array_equal(info0["qd"], kept[1])
    assert not np.array_equal(obs0, obs1)


def test_plant_arrays_are_shared_until_a_reset_and_never_rewritten() -> None:
    envs = make_vec(3, max_episode_steps=2, randomization=ParamRandomization(m1=UniformScale(1, 3)))
    _, info0 = envs.reset(seed=0)
    kept = info0["params_m1"].copy()
    info1 = envs.step(np.zeros((3, 2), dtype=np.float32))[4]
    assert info1["params_m1"] is info0["params_m1"]  # no copy on a step without a reset
    envs.step(np.zeros((3, 2), dtype=np.float32))  # truncates every arm
    info3 = envs.step(np.zeros((3, 2), dtype=np.float32))[4]  # NextStep: resets them
    np.testing.assert_array_equal(info0["params_m1"], kept)
    np.testing.assert_array_equal(info3["params_m1"], [p.m1 for p in envs.unwrapped.plant_params])
    assert not np.array_equal(info3["params_m1"], kept)
    assert info3["params_m2"] is info0["params_m2"]  # the resets left m2 as it was
    kept = info3["params_m1"].copy()
    _, info4 = envs.reset(options={"reset_mask": np.array([False, True, False])})
    assert info4["_params_m1"].tolist() == [False, True, False]
    info5 = envs.step(np.zeros((3, 2), dtype=np.float32))[4]
    np.testing.assert_array_equal(info3["params_m1"], kept)
    masses = [p.m1 for p in envs.unwrapped.plant_params]
    assert info4["params_m1"][1] == masses[1] != kept[1]
    np.testing.assert_array_equal(info5["params_m1"], masses)


def test_plant_arrays_follow_a_reset_bit_for_bit() -> None:
    envs = make_vec(2)
    _, info0 = envs.reset(seed=0)
    _, info1 = envs.reset(options={"params": ArmParams(friction=(-0.0, 0.0))})
    assert info1["params_friction2"] is info0["params_friction2"]
    assert info1["params_friction1"] is not info0["params_friction1"]
    assert np.signbit(info1["params_friction1"]).all()
    assert not np.signbit(info0["params_friction1"]).any()


def test_threads_give_identical_results() -> None:
    n = PARALLEL_MIN_ARMS
    out = []
    for threads in (1, 2, "auto"):
        envs = make_vec(n, num_threads=threads, max_episode_steps=12, task="random", max_speed=8.0)
        obs, _ = envs.reset(seed=3)
        rng = np.random.default_rng(1)
        trace = [obs]
        for _ in range(15):
            trace.append(envs.step(rng.uniform(-1, 1, (n, 2)))[0])
        out.append(np.array(trace))
    np.testing.assert_array_equal(out[0], out[1])
    np.testing.assert_array_equal(out[0], out[2])


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"num_envs": 0}, ValueError),
        ({"num_envs": 2.5}, TypeError),
        ({"num_envs": 2, "autoreset_mode": "Sometimes"}, ValueError),
        ({"num_envs": 2, "max_episode_steps": 0}, ValueError),
        ({"num_envs": 2, "num_threads": 0}, ValueError),
        ({"num_envs": 2, "num_threads": "many"}, TypeError),
        ({"num_envs": 2, "render_mode": "human"}, ValueError),
        ({"num_envs": 2, "dt": -1.0}, ValueError),
        ({"num_envs": 2, "task": "dance"}, ValueError),
    ],
)
def test_bad_constructor_arguments(kwargs: dict, error: type) -> None:
    with pytest.raises(error):
        TwoLinkArmVectorEnv(**kwargs)


def test_bad_step_and_reset_input() -> None:
    envs = TwoLinkArmVectorEnv(3)
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((3, 2)))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((2, 2)))
    bad = np.zeros((3, 2))
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        envs.step(bad)
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.zeros(3, dtype=bool)})
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": [True, False, True]})
    with pytest.raises(ValueError, match="unknown reset option"):
        envs.reset(options={"goal": (0, 0)})
    with pytest.raises(ValueError, match="shape"):
        envs.reset(options={"qd": np.zeros((2, 2))})
    with pytest.raises(ValueError, match="num_envs"):
        envs.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="seed"):
        envs.reset(seed=-1)
    with pytest.raises(TypeError, match="seed"):
        envs.reset(seed="0")


def test_render_rgb_array() -> None:
    pytest.importorskip("pygame")
    envs = TwoLinkArmVectorEnv(6, render_mode="rgb_array")
    envs.reset(seed=0)
    frames = envs.render()
    assert len(frames) == 4
    assert frames[0].ndim == 3
    assert frames[0].dtype == np.uint8
    envs.close()
    assert TwoLinkArmVectorEnv(2).render() is None


ROLLOUT = """
import json, sys
import numpy as np
import gymnasium as gym
import two_link_env
from two_link_env import BandLimitedNoise, ParamRandomization, UniformScale
envs = gym.make_vec("TwoLinkArm-v0", num_envs=3, vectorization_mode="vector_entry_point",
    task="random", max_episode_steps=15, observation_noise=0.01,
    randomization=ParamRandomization(m2=UniformScale(0.5, 2.0)),
    disturbance=BandLimitedNoise(std=3.0, n_components=4))
obs, _ = envs.reset(seed=4)
rng = np.random.default_rng(0)
out = [obs.tolist()]
for _ in range(40):
    obs, r, te, tr, info = envs.step(rng.uniform(-1, 1, (3, 2)))
    out.append(obs.tolist() + [r.tolist(), (te | tr).tolist(), info["tau_dist"].tolist()])
env = gym.make("TwoLinkArm-v0")
o, _ = env.reset(seed=0)
single = [o.tolist()] + [env.step(np.array([0.5, -0.5]))[0].tolist() for _ in range(20)]
json.dump({"vector": out, "single": single}, sys.stdout)
"""


NO_NUMBA = "import sys; sys.modules['numba'] = None  # import numba raises ImportError\n"


def _rollout(mode: str) -> dict:
    """The ROLLOUT in a fresh interpreter: ``compiled``, ``disable_jit`` or ``no_numba``."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if mode == "disable_jit" else "0"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    code = (NO_NUMBA if mode == "no_numba" else "") + ROLLOUT
    res = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(res.stdout)


def _flatten(x) -> np.ndarray:
    if isinstance(x, list):
        return np.concatenate([_flatten(v) for v in x]) if x else np.zeros(0)
    return np.array([float(x)])


@pytest.mark.parametrize("mode", ["disable_jit", "no_numba"])
@pytest.mark.slow
def test_interpreted_path_matches_compiled(mode: str) -> None:
    """Interpreted (NUMBA_DISABLE_JIT=1, or Numba not installed), the same code gives the same
    rollouts bit for bit: the kernel's polynomial sincos is swapped in there too (libm's would
    differ in the last bits)."""
    compiled, interpreted = _rollout("compiled"), _rollout(mode)
    for key in ("vector", "single"):
        a, b = _flatten(compiled[key]), _flatten(interpreted[key])
        assert a.shape == b.shape
        np.testing.assert_array_equal(a, b)


def test_gymnasium_vector_wrappers_work() -> None:
    envs = gym.wrappers.vector.RecordEpisodeStatistics(make_vec(3, max_episode_steps=7))
    envs = gym.wrappers.vector.NormalizeObservation(envs)
    envs.reset(seed=0)
    lengths = []
    for _ in range(16):
        *_, info = envs.step(np.zeros((3, 2), dtype=np.float32))
        if "episode" in info:
            lengths += info["episode"]["l"][info["_episode"]].tolist()
    assert lengths == [7] * 6


def test_bad_actions_and_options_leave_the_vector_env_untouched() -> None:
    from two_link_env.vector import TwoLinkArmVectorEnv

    env = TwoLinkArmVectorEnv(3, autoreset_mode="Disabled", task="random")
    ref = TwoLinkArmVectorEnv(3, autoreset_mode="Disabled", task="random")
    obs0, _ = env.reset(seed=0)
    ref.reset(seed=0)
    with pytest.raises(ValueError, match="actions must be finite"):
        env.step(np.full((3, 2), np.nan))
    with pytest.raises(TypeError, match="actions must be a numeric array"):
        env.step([["a", "b"]] * 3)
    with pytest.raises(ValueError, match="must be finite"):
        env.reset(options={"q0": [[0.0, 0.0], [0.0, 0.0], [np.inf, 0.0]]})
    mask = np.array([True, False, False])
    got, _ = env.reset(options={"reset_mask": mask})
    want, _ = ref.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(got[1:], obs0[1:])


def test_info_values_are_numpy_arrays_with_a_dtype() -> None:
    envs = TwoLinkArmVectorEnv(3, autoreset_mode="SameStep", max_episode_steps=2)
    _, info = envs.reset(seed=0)
    for _ in range(2):
        _, _, _, _, info = envs.step(np.zeros((3, 2)))

    def check(d: dict, path: str) -> None:
        for key, value in d.items():
            if isinstance(value, dict):
                check(value, f"{path}/{key}")
            else:
                assert isinstance(value, np.ndarray), (f"{path}/{key}", type(value))
                assert value.shape[0] == 3, f"{path}/{key}"
                if key.startswith("_"):
                    assert value.dtype == np.bool_, f"{path}/{key}"

    check(info, "info")
    assert info["diverged"].dtype == np.bool_
    assert info["t"].dtype == np.float64
    assert info["final_obs"].dtype == object  # Gymnasium's convention: one array per arm
