"""rl-zoo3: the shipped zoo file trains what ``two-link-arm train`` trains, for real."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import two_link_env  # noqa: F401  (registers the env)
from agents.rl import config as cfg
from agents.rl import envs
from agents.rl.experiment import resolve
from agents.rl.zoo import TrainingEnvWrapper, export_zoo_agent
from agents.rl.zoo_format import ZOO_CONFIG, ZOO_SAC_CONFIG, read_zoo_yaml
from two_link_env.observation import OBS_DIM
from two_link_env.simulation import EnvConfig

ENV_ID = "TwoLinkArm-v0"
WRAPPER = "agents.rl.zoo.TrainingEnvWrapper"

# Keys of the zoo file that are not PPO keywords (each handled by rl-zoo3's ExperimentManager).
ZOO_KEYS = {"n_envs", "n_timesteps", "policy", "env_kwargs", "env_wrapper", "normalize",
            "policy_kwargs"}  # fmt: skip


def zoo_body() -> dict:
    data = yaml.safe_load(ZOO_CONFIG.read_text(encoding="utf-8"))
    assert list(data) == [ENV_ID]
    return data[ENV_ID]


def wrapper_kwargs(body: dict) -> dict:
    (entry,) = body["env_wrapper"]
    (name, kwargs) = next(iter(entry.items()))
    assert name == WRAPPER
    return kwargs


def test_zoo_file_holds_the_default_configs_env_features_shaping_and_ppo_keywords() -> None:
    body = zoo_body()
    default = cfg.default_config()
    assert set(body) <= ZOO_KEYS | set(cfg.PPO_KWARGS)
    assert body["n_envs"] == default.n_envs
    assert body["n_timesteps"] == default.n_timesteps
    assert body["policy"] == default.policy
    assert EnvConfig.from_dict(body["env_kwargs"]) == resolve(default).env_config
    wrapped = TrainingEnvWrapper(gym.make(ENV_ID, **body["env_kwargs"]), **wrapper_kwargs(body))
    assert wrapped.features == default.features
    assert wrapped.shaping == default.shaping
    assert cfg.NormalizeConfig.model_validate(body["normalize"]) == default.normalize
    assert {k: v for k, v in body.items() if k in cfg.PPO_KWARGS} == default.ppo


def _zoo_style_venv(env_kwargs: dict, kwargs: dict, n: int, seed: int):
    """What rl-zoo3 builds: SB3's make_vec_env over gym.make, Monitor, then the env_wrapper."""
    from stable_baselines3.common.env_util import make_vec_env

    return make_vec_env(
        ENV_ID,
        n_envs=n,
        seed=seed,
        env_kwargs=env_kwargs,
        wrapper_class=TrainingEnvWrapper,
        wrapper_kwargs=kwargs,
    )


SCALED = {"precision_weight": 0.7, "precision_scale": 0.1, "action_scale": 0.5,
          "action_rate_weight": 2.0}  # fmt: skip


@pytest.mark.parametrize("shaping", [None, SCALED], ids=["default-config", "scaled-actions"])
def test_single_env_wrapper_matches_the_training_venv_on_the_same_seed(shaping) -> None:
    body = zoo_body()
    kwargs = dict(wrapper_kwargs(body))
    config = cfg.default_config()
    if shaping is not None:
        kwargs["shaping"] = shaping
        config = config.replace(shaping=cfg.ShapingConfig.model_validate(shaping))
    n, seed = 2, 7
    # The training path of `two-link-arm train`, without its normalization (VecNormalize.venv).
    train_venv, backend = envs.make_training_venv(
        resolve(config.replace(n_envs=n)), seed, backend="native"
    )
    assert backend == "native"
    vector = train_venv.venv
    single = _zoo_style_venv(body["env_kwargs"], kwargs, n, seed)
    assert single.observation_space.shape == vector.observation_space.shape
    assert vector.observation_space.shape == (OBS_DIM + config.features.n_extra,)
    np.testing.assert_array_equal(single.reset(), vector.reset())
    rng = np.random.default_rng(3)
    done_arms = set()
    for _ in range(1010):  # past the 1000-step time limit: the autoreset is compared too
        action = rng.uniform(-1.5, 1.5, size=(n, 2)).astype(np.float32)
        obs_s, rew_s, done_s, info_s = single.step(action)
        obs_v, rew_v, done_v, info_v = vector.step(action)
        np.testing.assert_array_equal(obs_s, obs_v)
        np.testing.assert_array_equal(done_s, done_v)
        # The same float64 shaping; the VecEnv rounds the env's reward to float32 first.
        np.testing.assert_allclose(rew_s, rew_v, rtol=1e-6, atol=1e-6)
        for i in np.flatnonzero(done_v):
            np.testing.assert_array_equal(
                info_s[i]["terminal_observation"], info_v[i]["terminal_observation"]
            )
            done_arms.add(int(i))
    assert done_arms == set(range(n))  # every arm ended an episode (time limit or divergence)


def test_wrapper_refuses_another_env_and_bad_sections() -> None:
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match=r"observations of shape \(16,\)"):
        TrainingEnvWrapper(gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="error_scale"):
        TrainingEnvWrapper(env, features={"error_scale": [0.1]})
    with pytest.raises(ValueError, match=r"shaping\.action_scale"):
        TrainingEnvWrapper(env, shaping={"action_scale": 2.0})
    with pytest.raises(TypeError, match="features must be a mapping"):
        TrainingEnvWrapper(env, features=[0.1])


def test_wrapper_without_sections_is_the_env_itself() -> None:
    plain = gym.make(ENV_ID, task="random")
    wrapped = TrainingEnvWrapper(gym.make(ENV_ID, task="random"))
    np.testing.assert_array_equal(wrapped.reset(seed=4)[0], plain.reset(seed=4)[0])
    a = np.array([0.3, -2.0], dtype=np.float32)
    obs_w, r_w, *_ = wrapped.step(a)
    obs_p, r_p, *_ = plain.step(a)
    np.testing.assert_array_equal(obs_w, obs_p)
    assert r_w == r_p


def test_zoo_run_files_are_read_without_any_python_tag_but_ordered_dict(tmp_path) -> None:
    good = tmp_path / "config.yml"
    good.write_text(
        "!!python/object/apply:collections.OrderedDict\n- - - n_envs\n    - 2\n  - - policy\n"
        "    - MlpPolicy\n"
    )
    assert read_zoo_yaml(good) == {"n_envs": 2, "policy": "MlpPolicy"}
    evil = tmp_path / "evil.yml"
    evil.write_text("!!python/object/apply:os.system ['echo owned']\n")
    with pytest.raises(ValueError, match="cannot read rl-zoo3 file"):
        read_zoo_yaml(evil)


def test_export_refuses_a_run_with_another_env_wrapper(tmp_path) -> None:
    run = tmp_path / "ppo" / f"{ENV_ID}_1"
    (run / ENV_ID).mkdir(parents=True)
    (run / f"{ENV_ID}.zip").write_bytes(b"not read: the config is refused first")
    (run / ENV_ID / "config.yml").write_text(
        yaml.safe_dump({"env_wrapper": ["rl_zoo3.wrappers.TimeFeatureWrapper"]})
    )
    with pytest.raises(ValueError, match="TimeFeatureWrapper"):
        export_zoo_agent(run, tmp_path / "agent")
    with pytest.raises(FileNotFoundError, match="rl-zoo3 model not found"):
        export_zoo_agent(run, tmp_path / "agent", best=True)


def _zoo(module: str, *args: str, cwd: Path, algo: str = "ppo") -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "TWO_LINK_ARM_TORCH_THREADS": "1", "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [
            sys.executable,
            "-m",
            module,
            "--algo",
            algo,
            "--env",
            ENV_ID,
            "--gym-packages",
            "two_link_env",
            "--num-threads",
            "1",
            *args,
        ],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.slow
def test_zoo_trains_from_the_shipped_file_and_enjoy_replays_it(tmp_path) -> None:
    import torch
    from stable_baselines3 import PPO

    import agents

    logs = tmp_path / "logs"
    train = _zoo(
        "rl_zoo3.train",
        "--conf-file",
        str(ZOO_CONFIG),
        "-n",
        "2048",
        "--seed",
        "0",
        "--eval-freq",
        "-1",
        "-f",
        str(logs),
        "-params",
        "n_envs:2",
        cwd=tmp_path,
    )
    assert train.returncode == 0, train.stderr[-3000:]
    run = logs / "ppo" / f"{ENV_ID}_1"
    default = cfg.default_config()
    n_obs = OBS_DIM + default.features.n_extra

    # The model the zoo trained: the project's feature observation and PPO settings.
    model = PPO.load(run / f"{ENV_ID}.zip", device="cpu")
    assert model.num_timesteps == 2048
    assert model.n_envs == 2
    assert model.observation_space.shape == (n_obs,)
    for key, value in default.ppo.items():
        got = getattr(model, key)
        assert (got(1.0) if callable(got) else got) == value, key
    assert model.policy_kwargs == resolve(default).ppo_kwargs["policy_kwargs"]
    assert model.policy_kwargs["activation_fn"] is torch.nn.Tanh
    saved = read_zoo_yaml(run / ENV_ID / "config.yml")
    assert saved["env_wrapper"] == zoo_body()["env_wrapper"]
    with (run / ENV_ID / "vecnormalize.pkl").open("rb") as fh:
        import pickle

        vecnormalize = pickle.load(fh)
    assert vecnormalize.obs_rms.mean.shape == (n_obs,)
    assert (vecnormalize.clip_obs, vecnormalize.gamma) == (10.0, default.discount)

    enjoy = _zoo(
        "rl_zoo3.enjoy",
        "-f",
        str(logs),
        "--no-render",
        "--deterministic",
        "-n",
        "1010",
        cwd=tmp_path,
    )
    assert enjoy.returncode == 0, enjoy.stderr[-3000:]
    assert "Loading running average" in enjoy.stdout
    lengths = [int(m) for m in re.findall(r"Episode Length (\d+)", enjoy.stdout)]
    assert lengths, enjoy.stdout[-2000:]
    assert all(1 <= n <= 1000 for n in lengths)

    # The zoo run as a project agent: the same actions as the zoo's model on the same input.
    agent = agents.load(export_zoo_agent(run, tmp_path / "agent"))
    assert (tmp_path / "agent" / "policy.npz").is_file()  # acts in NumPy, without torch
    assert agent.meta.num_timesteps == 2048
    assert agent.max_torque == (200.0, 200.0)
    env = gym.make(ENV_ID, **zoo_body()["env_kwargs"])
    obs, _ = env.reset(seed=5)
    features = cfg.FeatureConfig.model_validate(wrapper_kwargs(zoo_body())["features"])
    expected, _ = model.predict(
        vecnormalize.normalize_obs(features.apply(obs)[None]), deterministic=True
    )
    np.testing.assert_allclose(agent.predict(obs)[0], np.clip(expected[0], -1, 1), atol=1e-6)


def test_two_link_arm_train_reads_the_zoo_file_as_the_default_config() -> None:
    from agents.rl.zoo_format import parse_policy_kwargs

    zoo, default = cfg.load_config(ZOO_CONFIG), cfg.default_config()
    assert resolve(zoo).env_config == resolve(default).env_config
    assert resolve(zoo).ppo_kwargs == resolve(default).ppo_kwargs
    for name in ("n_envs", "n_timesteps", "normalize", "features", "shaping", "policy_kwargs"):
        assert getattr(zoo, name) == getattr(default, name), name
    assert parse_policy_kwargs("dict(net_arch=dict(pi=[8], vf=[4]), activation_fn=nn.ReLU)") == {
        "net_arch": {"pi": [8], "vf": [4]},
        "activation_fn": "relu",
    }
    for bad, match in (
        ("__import__('os').system('true')", "unsupported expression"),
        ("dict(activation_fn=nn.Sigmoidish)", "unsupported name 'nn.Sigmoidish'"),
        ("[64, 64]", r"expected dict\(...\)"),
        ("dict(", "not an expression"),
    ):
        with pytest.raises(ValueError, match=match):
            parse_policy_kwargs(bad)


def test_zoo_keys_the_trainer_cannot_honour_are_refused(tmp_path) -> None:
    data = read_zoo_yaml(ZOO_CONFIG)
    data["TwoLinkArm-v0"]["callback"] = "rl_zoo3.callbacks.ParallelTrainCallback"
    path = tmp_path / "zoo.yml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(cfg.ConfigError, match=r"callback .* has no counterpart in two-link-arm"):
        cfg.load_config(path)
    data["TwoLinkArm-v0"].pop("callback")
    data["TwoLinkArm-v0"]["env_wrapper"] = ["gymnasium.wrappers.TimeLimit"]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(cfg.ConfigError, match=r"is not agents\.rl\.zoo\.TrainingEnvWrapper"):
        cfg.load_config(path)


def test_zoo_sac_file_reads_as_the_default_sac_config_and_zoo_spellings_as_data(
    tmp_path,
) -> None:
    zoo, default = cfg.load_config(ZOO_SAC_CONFIG), cfg.default_config("sac")
    assert zoo.algo == "sac"
    assert zoo.algo_kwargs == default.algo_kwargs
    assert resolve(zoo).algo_kwargs == resolve(default).algo_kwargs
    assert resolve(zoo).env_config == resolve(default).env_config
    for name in ("n_envs", "n_timesteps", "normalize", "features", "shaping", "policy_kwargs"):
        assert getattr(zoo, name) == getattr(default, name), name
    body = {**yaml.safe_load(ZOO_SAC_CONFIG.read_text())[ENV_ID], "ent_coef": "auto_0.2"}
    body |= {"train_freq": [2, "episode"]}
    sac = cfg.config_from_dict({ENV_ID: body}, "z", "sac")
    assert sac.algo_kwargs["ent_coef"] == {"kind": "auto", "init": 0.2}
    assert sac.algo_kwargs["train_freq"] == {"frequency": 2, "unit": "episode"}
    td3 = {k: v for k, v in body.items() if k != "ent_coef"}
    td3 |= {"noise_type": "ornstein-uhlenbeck", "noise_std": 0.3}
    got = cfg.config_from_dict({ENV_ID: td3}, "z", "td3").algo_kwargs["action_noise"]
    assert got == {"kind": "ornstein_uhlenbeck", "sigma": 0.3, "theta": 0.15}
    with pytest.raises(cfg.ConfigError, match="noise_type: 'pink' is not one of"):
        cfg.config_from_dict({ENV_ID: {**td3, "noise_type": "pink"}}, "z", "td3")
    # a zoo file of PPO's keywords read as SAC is refused, naming the keyword
    path = tmp_path / "sac.yml"
    path.write_text(ZOO_CONFIG.read_text())
    with pytest.raises(cfg.ConfigError, match="n_steps: not a setting of algo 'sac'"):
        cfg.load_config(path)


@pytest.mark.slow
def test_zoo_trains_sac_from_the_shipped_file_and_the_export_acts_as_its_model(tmp_path) -> None:
    import pickle

    from stable_baselines3 import SAC

    import agents

    logs = tmp_path / "logs"
    params = ["n_envs:2", "learning_starts:200", "gradient_steps:1", "batch_size:64"]
    train = _zoo(
        "rl_zoo3.train",
        "--conf-file",
        str(ZOO_SAC_CONFIG),
        "-n",
        "1000",
        "--seed",
        "0",
        "--eval-freq",
        "-1",
        "-f",
        str(logs),
        "-params",
        *params,
        cwd=tmp_path,
        algo="sac",
    )
    assert train.returncode == 0, train.stderr[-3000:]
    run = logs / "sac" / f"{ENV_ID}_1"
    model = SAC.load(run / f"{ENV_ID}.zip", device="cpu")
    assert model.num_timesteps == 1000
    agent = agents.load(export_zoo_agent(run, tmp_path / "agent"))
    assert agent.algo == "sac"
    assert agent.meta.num_timesteps == 1000
    assert agent.network.squash == "tanh"
    with (run / ENV_ID / "vecnormalize.pkl").open("rb") as fh:
        vecnormalize = pickle.load(fh)
    body = yaml.safe_load(ZOO_SAC_CONFIG.read_text())[ENV_ID]
    features = cfg.FeatureConfig.model_validate(wrapper_kwargs(body)["features"])
    env = gym.make(ENV_ID, **body["env_kwargs"])
    rows = []
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        rows.append(obs)
        for _ in range(40):
            obs, *_ = env.step(env.action_space.sample())
            rows.append(obs)
    obs = np.asarray(rows, np.float32)
    expected, _ = model.predict(vecnormalize.normalize_obs(features.apply(obs)), deterministic=True)
    np.testing.assert_allclose(agent.predict(obs)[0], expected, rtol=0, atol=1e-5)
