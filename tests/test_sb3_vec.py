"""The stable-baselines3 VecEnv adapter over the native batch."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

from agents.rl.sb3_vec import TwoLinkArmVecEnv  # noqa: E402
from two_link_env import ArmParams, ParamRandomization, Sinusoid, UniformScale  # noqa: E402
from two_link_env.vector import TwoLinkArmVectorEnv  # noqa: E402

KW = {
    "task": "random",
    "randomization": ParamRandomization(m2=UniformScale(0.5, 2.0)),
    "disturbance": Sinusoid(amplitude=2.0),
}


def test_reset_and_step_contract() -> None:
    venv = TwoLinkArmVecEnv(4, seed=3, max_episode_steps=5, **KW)
    ref = TwoLinkArmVectorEnv(4, autoreset_mode="SameStep", max_episode_steps=5, **KW)
    obs = venv.reset()
    ref_obs, _ = ref.reset(seed=3)
    assert obs.shape == (4, 16)
    assert obs.dtype == np.float32
    np.testing.assert_array_equal(obs, ref_obs)
    assert venv.reset_infos[0]["params_m2"] == venv.get_attr("plant_params")[0].m2
    rng = np.random.default_rng(0)
    for t in range(1, 12):
        a = rng.uniform(-1, 1, (4, 2)).astype(np.float32)
        obs, rewards, dones, infos = venv.step(a)
        r_obs, r_rew, r_term, r_trunc, r_info = ref.step(a)
        assert rewards.dtype == np.float32
        assert dones.dtype == np.bool_
        assert len(infos) == 4
        np.testing.assert_array_equal(obs, r_obs)
        np.testing.assert_array_equal(rewards, r_rew.astype(np.float32))
        np.testing.assert_array_equal(dones, r_term | r_trunc)
        for i, info in enumerate(infos):
            assert info["TimeLimit.truncated"] == bool(r_trunc[i] and not r_term[i])
            if dones[i]:
                np.testing.assert_array_equal(info["terminal_observation"], r_info["final_obs"][i])
            else:
                assert "terminal_observation" not in info
        assert dones.all() == (t % 5 == 0)


def test_seed_and_set_options() -> None:
    venv = TwoLinkArmVecEnv(3, **KW)
    assert venv.seed(7) == [7, 8, 9]
    a = venv.reset()
    assert venv.get_attr("np_random_seed") == [7, 8, 9]
    venv.seed(7)
    np.testing.assert_array_equal(venv.reset(), a)
    b = venv.reset()  # no pending seed: the generators go on
    assert not np.array_equal(a, b)
    venv.set_options({"qd": (0.5, -0.5)})
    obs = venv.reset()
    np.testing.assert_allclose(obs[:, 8:10], np.tile([0.5, -0.5], (3, 1)), rtol=1e-6)
    venv.set_options([{"params": ArmParams(m1=2.0)}, {"params": ArmParams()}, {"params": {}}])
    venv.reset()
    assert [p.m1 for p in venv.get_attr("plant_params")] == [2.0, 1.0, 1.0]
    venv.set_options([{"qd": (0, 0)}, {}, {}])
    with pytest.raises(ValueError, match="same option keys"):
        venv.reset()


def test_attributes_methods_and_wrappers() -> None:
    venv = TwoLinkArmVecEnv(3, seed=0)
    venv.reset()
    assert venv.get_attr("dt") == [0.01] * 3
    assert venv.get_attr("max_torque", indices=[1]) == [(200.0, 200.0)]
    assert len(venv.get_attr("np_random", indices=[0, 2])) == 2
    assert venv.has_attr("nominal_params")
    assert venv.env_is_wrapped(Monitor) == [False, False, False]
    assert venv.env_is_wrapped(Monitor, indices=1) == [False]
    assert venv.env_method("render", indices=[0, 1]) == [None, None]
    venv.set_attr("num_threads", 2)
    assert venv.venv.num_threads == 2
    with pytest.raises(ValueError, match="all"):
        venv.set_attr("num_threads", 1, indices=[0])
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    with pytest.raises(ValueError, match="SameStep"):
        TwoLinkArmVecEnv.from_vector_env(TwoLinkArmVectorEnv(2))
    with pytest.raises(TypeError):
        TwoLinkArmVecEnv.from_vector_env(venv)
    wrapped = TwoLinkArmVecEnv.from_vector_env(TwoLinkArmVectorEnv(2, autoreset_mode="SameStep"))
    assert wrapped.reset().shape == (2, 16)
    venv.close()


def test_ppo_learns_under_vecnormalize_and_vecmonitor() -> None:
    torch.set_num_threads(1)
    venv = VecNormalize(VecMonitor(TwoLinkArmVecEnv(4, seed=0, max_episode_steps=32, **KW)))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(512)
    assert model.num_timesteps >= 512
    assert len(model.ep_info_buffer) >= 4  # VecMonitor saw the time-limited episodes
    assert all(ep["l"] == 32 for ep in model.ep_info_buffer)
    assert venv.obs_rms.count > 500
    mean, _ = evaluate_policy(model, venv, n_eval_episodes=4, warn=False)
    assert np.isfinite(mean)
