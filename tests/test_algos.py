"""The algorithm registry: PPO, SAC and TD3 trained, exported and acted with alike.

* the registry and the config refuse what an algorithm does not take, in one line naming the
  allowed values, and the CLI exits 2;
* the registry's keywords are stable-baselines3's own (its classes' signatures);
* SAC's and TD3's deterministic actors in NumPy (``policy.npz`` + ``agent.json``) act as
  stable-baselines3's ``model.predict(obs, deterministic=True)`` does, to float32 rounding, on
  the env's observations after the saved normalization;
* ``agent:PATH`` names an agent of any algorithm in every command; ``ppo:PATH`` is the same;
* the SAC config on ppo-robust's task mixture keeps that config's env, mixture and evaluation.
"""

from __future__ import annotations

import inspect
import json
import pickle
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from agents.cli import main
from agents.eval import policies
from agents.eval.policy_errors import UnknownPolicyError
from agents.policy import load
from agents.policy.shipped import shipped_agent_path
from agents.rl import config as cfg
from agents.rl.algos import ALGO_NAMES, ALGOS, algo
from two_link_env.observation import OBS_DIM

ENV_ID = cfg.ENV_ID
ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "agents" / "configs"


def body(**keys: Any) -> dict[str, Any]:
    """A config ``{env id: keys}``."""
    return {ENV_ID: keys}


# --------------------------------------------------------------------------- registry, config


def test_unknown_algorithm_is_one_line_naming_the_registered_ones() -> None:
    with pytest.raises(ValueError, match=r"^unknown algorithm 'a2c'; registered: ppo, sac, td3$"):
        algo("a2c")
    with pytest.raises(cfg.ConfigError) as err:
        cfg.config_from_dict(body(algo="a2c"), "x.yaml")
    assert str(err.value) == (
        "x.yaml: TwoLinkArm-v0.algo: unknown algorithm 'a2c'; registered: ppo, sac, td3"
    )
    assert ALGO_NAMES == ("ppo", "sac", "td3")


def usage_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    capsys.readouterr()
    try:
        code = main([*argv, "--no-progress"])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    return err


def test_train_refuses_an_unknown_algo_or_one_the_config_does_not_train(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    err = usage_error(capsys, ["train", "--algo", "a2c", "--out", str(out)])
    assert "--algo" in err
    assert "'ppo', 'sac', 'td3'" in err
    ppo = str(CONFIGS / "ppo_two_link_arm.yaml")
    err = usage_error(capsys, ["train", "--algo", "sac", "--config", ppo, "--out", str(out)])
    assert "--algo sac, but the config trains algo 'ppo'" in err
    err = usage_error(capsys, ["train", "--resume", str(out), "--algo", "sac"])
    assert "drop --algo" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"algo": "sac", "n_steps": 64}, r"n_steps: not a setting of algo 'sac' \(taken by: ppo\)"),
        ({"buffer_size": 1000}, r"buffer_size: not a setting of algo 'ppo' \(taken by: sac, td3\)"),
        ({"algo": "sac", "policy_delay": 2}, r"policy_delay: .* \(taken by: td3\)"),
        ({"algo": "td3", "ent_coef": 0.1}, r"ent_coef: not a setting of algo 'td3'"),
        ({"algo": "sac", "ppo_update": "sb3"}, r"ppo_update: not a setting of algo 'sac'"),
        ({"algo": "td3", "caps": {"temporal_weight": 0.1}}, r"caps: not a setting of algo 'td3'"),
        ({"algo": "sac", "gradient_steps": 0}, r"gradient_steps.* >= 1, or -1"),
        ({"algo": "sac", "gradient_steps": -2}, r"gradient_steps"),
        ({"algo": "sac", "tau": 0.0}, r"tau"),
        ({"algo": "sac", "tau": 1.5}, r"tau"),
        ({"algo": "sac", "learning_starts": -1}, r"learning_starts"),
        ({"algo": "sac", "buffer_size": 0}, r"buffer_size"),
        ({"algo": "sac", "train_freq": 0}, r"train_freq"),
        ({"algo": "sac", "train_freq": {"frequency": 2, "unit": "hour"}}, r"train_freq.unit"),
        ({"algo": "sac", "train_freq": {"every": 2}}, r"train_freq"),
        ({"algo": "td3", "action_noise": {"kind": "pink", "sigma": 0.1}}, r"action_noise"),
        ({"algo": "td3", "action_noise": {"kind": "normal", "sigma": -0.1}}, r"action_noise"),
        ({"algo": "sac", "ent_coef": "auto_0.1"}, r"ent_coef"),
        ({"algo": "sac", "target_entropy": "high"}, r"target_entropy"),
        ({"ent_coef": "auto"}, r"ent_coef: 'auto' \(a learned entropy coefficient\) is SAC's"),
        ({"algo": "sac", "policy_kwargs": {"ortho_init": False}}, r"policy_kwargs.ortho_init"),
        ({"policy_kwargs": {"n_critics": 3}}, r"policy_kwargs.n_critics: .*\(taken by: sac, td3"),
        (
            {"algo": "sac", "policy_kwargs": {"net_arch": {"pi": [8], "vf": [8]}}},
            r"net_arch.vf: sac's critic is 'qf'",
        ),
        ({"policy_kwargs": {"net_arch": {"pi": [8], "qf": [8]}}}, r"ppo's critic is 'vf'"),
    ],
)
def test_config_refuses_off_policy_keys_out_of_place_or_range(
    keys: dict[str, Any], message: str
) -> None:
    with pytest.raises(cfg.ConfigError, match=message) as err:
        cfg.config_from_dict(body(**keys), "c.yaml")
    assert len(str(err.value).splitlines()) == 1
    assert str(err.value).startswith("c.yaml: TwoLinkArm-v0")


def test_off_policy_keywords_become_sb3_objects_and_round_trip() -> None:
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    from agents.rl.sb3_kwargs import algo_keywords

    sac = cfg.config_from_dict(
        body(
            algo="sac",
            train_freq={"frequency": 2, "unit": "episode"},
            ent_coef={"kind": "auto", "init": 0.1},
            target_entropy="auto",
            gradient_steps=-1,
            action_noise={"kind": "ornstein_uhlenbeck", "sigma": 0.2},
            policy_kwargs={"net_arch": {"pi": [32], "qf": [64, 64]}, "n_critics": 3},
        )
    )
    kw = algo_keywords(sac, dt=0.01)
    assert kw["train_freq"] == (2, "episode")
    assert kw["ent_coef"] == "auto_0.1"
    assert kw["target_entropy"] == "auto"
    assert kw["gradient_steps"] == -1
    assert isinstance(kw["action_noise"], OrnsteinUhlenbeckActionNoise)
    assert kw["policy_kwargs"] == {"net_arch": {"pi": [32], "qf": [64, 64]}, "n_critics": 3}
    assert cfg.config_from_dict(yaml.safe_load(cfg.dump_config(sac))) == sac
    assert algo_keywords(cfg.config_from_dict(body(algo="sac", ent_coef="auto")))["ent_coef"] == (
        "auto"
    )
    td3 = cfg.config_from_dict(body(algo="td3", action_noise={"kind": "normal", "sigma": 0.3}))
    noise = algo_keywords(td3)["action_noise"]
    assert isinstance(noise, NormalActionNoise)
    assert np.array_equal(noise._sigma, [0.3, 0.3])
    assert td3.algo_kwargs == {"action_noise": {"kind": "normal", "sigma": 0.3}}
    with pytest.raises(ValueError, match="trains td3, not ppo"):
        _ = td3.ppo


@pytest.mark.parametrize("name", ALGO_NAMES)
def test_registry_keywords_are_the_sb3_classes_own(name: str) -> None:
    import stable_baselines3 as sb3

    entry = ALGOS[name]
    cls = getattr(sb3, entry.title)
    assert issubclass(entry.sb3_class(cfg.config_from_dict(body(algo=name))), cls)
    assert set(entry.keywords) <= set(inspect.signature(cls.__init__).parameters)
    policy = cls.policy_aliases["MlpPolicy"]
    params = set(inspect.signature(policy.__init__).parameters)
    assert set(entry.policy_kwargs) <= params
    assert entry.off_policy == issubclass(cls, sb3.common.off_policy_algorithm.OffPolicyAlgorithm)
    default = cfg.default_config(name)
    assert default.algo == name
    assert cfg.default_config_path(name).name == entry.default_config


def test_sac_robust_config_is_ppo_robusts_task_mixture() -> None:
    sac = cfg.load_config(CONFIGS / "sac_two_link_arm_robust.yaml")
    ppo = cfg.load_config(CONFIGS / "ppo_two_link_arm_robust.yaml")
    assert sac.algo == "sac"
    assert ppo.algo == "ppo"
    for key in ("scenario", "env_kwargs", "features", "shaping", "eval", "action"):
        assert getattr(sac, key) == getattr(ppo, key), key
    # the same observation normalization; SAC's rewards raw (PPO normalizes its advantages)
    assert (sac.normalize.norm_obs, sac.normalize.clip_obs) == (True, ppo.normalize.clip_obs)
    assert ppo.normalize.norm_obs
    assert ppo.normalize.norm_reward
    assert not sac.normalize.norm_reward
    assert [g.name for g in sac.env_mixture] == [g.name for g in ppo.env_mixture]
    assert [g.env_kwargs for g in sac.env_mixture] == [g.env_kwargs for g in ppo.env_mixture]
    ratio = {g.n_envs / s.n_envs for g, s in zip(ppo.env_mixture, sac.env_mixture, strict=True)}
    assert len(ratio) == 1  # the groups in the same proportions
    from agents.rl.experiment import resolve

    assert resolve(sac).groups[0].env == resolve(ppo).groups[0].env


# --------------------------------------------------------------------------- NumPy actors


def _model(name: str, venv: Any, seed: int = 0) -> Any:
    import stable_baselines3 as sb3

    kwargs: dict[str, Any] = {"policy_kwargs": {"net_arch": [32, 32]}, "learning_starts": 64}
    return getattr(sb3, ALGOS[name].title)("MlpPolicy", venv, seed=seed, device="cpu", **kwargs)


def _observations(n_episodes: int = 4, steps: int = 150) -> np.ndarray:
    """Env observations of random-action episodes, plus far-off ones (clipped by normalization)."""
    import gymnasium as gym

    import two_link_env  # noqa: F401

    env = gym.make(ENV_ID)
    rng = np.random.default_rng(5)
    rows = []
    for ep in range(n_episodes):
        obs, _ = env.reset(seed=100 + ep)
        for _ in range(steps):
            rows.append(obs)
            obs, *_ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    far = rng.normal(0.0, 20.0, (200, OBS_DIM)).astype(np.float32)
    return np.concatenate([np.asarray(rows, np.float32), far])


def _sb3_actions(run: Path, name: str, obs: np.ndarray) -> np.ndarray:
    """``model.predict(normalized obs, deterministic=True)`` through SB3's own files."""
    import stable_baselines3 as sb3

    from agents.policy.agent_file import read_agent_file

    model = getattr(sb3, ALGOS[name].title).load(run / "model.zip", device="cpu")
    with (run / "vecnormalize.pkl").open("rb") as fh:
        vecnorm = pickle.load(fh)
    x = read_agent_file(run / "agent.json").features.apply(obs)
    actions, _ = model.predict(vecnorm.normalize_obs(x), deterministic=True)
    return np.asarray(actions)


def test_untrained_sac_and_td3_actors_act_in_numpy_as_sb3() -> None:
    from agents.policy.sb3 import network_from_sb3, sac_network, td3_network
    from agents.rl.envs import make_training_venv
    from agents.rl.experiment import resolve

    x = np.random.default_rng(0).normal(0.0, 3.0, (500, 16)).astype(np.float32)
    for name, export in (("sac", sac_network), ("td3", td3_network)):
        experiment = resolve(cfg.config_from_dict(body(algo=name, n_envs=2)))
        venv, _ = make_training_venv(experiment, seed=0)
        model = _model(name, venv)
        network = export(model.policy)
        assert network.squash == "tanh"
        assert network.activation == "relu"
        expected, _ = model.predict(x, deterministic=True)
        np.testing.assert_allclose(network(x), expected, rtol=0, atol=1e-6)
        assert np.array_equal(network_from_sb3(model.policy)(x), network(x))
        venv.close()
    with pytest.raises(ValueError, match="unsupported policy class"):
        network_from_sb3(object())


def test_sac_learns_on_the_task_mixture_venv_of_the_robust_config() -> None:
    from stable_baselines3 import SAC

    from agents.rl.envs import ConcatVecEnv, make_training_venv
    from agents.rl.experiment import resolve

    config = cfg.load_config(CONFIGS / "sac_two_link_arm_robust.yaml")
    small = {"buffer_size": 4096, "learning_starts": 64, "batch_size": 32, "gradient_steps": 2}
    config = config.replace(**small, policy_kwargs=cfg.PolicyKwargs(net_arch=[16, 16]))
    experiment = resolve(config)
    venv, _ = make_training_venv(experiment, seed=0)
    assert isinstance(venv.venv.venv.venv, ConcatVecEnv)  # normalize <- shaping <- monitor <- mix
    assert [g.n_envs for g in experiment.groups] == [6, 3, 7]
    model = SAC("MlpPolicy", venv, seed=0, device="cpu", **experiment.algo_kwargs)
    model.learn(160)
    assert model.num_timesteps == 160
    assert model.replay_buffer.size() * venv.num_envs == 160  # one row per step of the 16 arms
    assert model.ent_coef_optimizer is not None  # ent_coef: auto
    venv.close()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sac", "td3"])
def test_trained_sac_and_td3_act_in_numpy_as_sb3_predicts(name: str, tmp_path: Path) -> None:
    from agents.rl import training

    config = cfg.config_from_dict(
        body(
            algo=name,
            n_envs=2,
            n_timesteps=3000,
            learning_starts=500,
            batch_size=64,
            gradient_steps=1,
            policy_kwargs={"net_arch": [32, 32]},
            eval={"freq": 0},
            checkpoint_freq=0,
        )
    )
    run = training.train(config, tmp_path / name, seed=3, log=lambda _: None)
    agent = load(run)
    assert agent.algo == name
    assert json.loads((run / "agent.json").read_text())["algo"] == name
    obs = _observations()
    expected = _sb3_actions(run, name, obs)
    assert np.abs(expected).max() > 0.05  # trained, not the zero action
    actions, _ = agent.predict(obs)
    # SB3's rescaling of the squashed action to [-1, 1] and torch's sums round as float32 does
    np.testing.assert_allclose(actions, expected, rtol=0, atol=1e-5)
    one = np.stack([agent.predict(o)[0] for o in obs[:50]])
    assert np.array_equal(one, actions[:50])  # one at a time = batched, bit for bit


# --------------------------------------------------------------------------- agent:PATH


def test_agent_prefix_names_any_trained_agent_and_ppo_prefix_is_its_alias(tmp_path: Path) -> None:
    import gymnasium as gym

    shipped = shipped_agent_path("ppo")
    assert shipped is not None
    folder = tmp_path / "my agent"
    shutil.copytree(shipped.parent, folder)
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    actions = {}
    for name in (f"agent:{folder}", f"ppo:{folder}", "ppo"):
        assert policies.is_learned_name(name)
        assert policies.policy_kind(name) == "agent"
        assert not policies.is_plugin(name)
        policies.check_agent(name)
        actions[name] = policies.make_policy(name, env).predict(obs)[0]
    assert np.array_equal(actions[f"agent:{folder}"], actions["ppo"])
    assert np.array_equal(actions[f"ppo:{folder}"], actions["ppo"])
    assert policies.agent_path(f"agent:{folder}") == folder
    assert policies.portable_name("agent:rel/dir") == f"agent:{Path('rel/dir').resolve()}"
    spec = policies.policy_spec(f"agent:{folder}", trust_pickle=True)
    assert isinstance(spec, policies.NamedPolicy)
    assert spec.name == f"agent:{folder}"
    with pytest.raises(UnknownPolicyError, match="no such file or folder"):
        policies.check_name("agent:/no/such/run")
    assert "agent:PATH" in policies.describe_valid()


@pytest.mark.slow
def test_train_algo_sac_through_the_cli_then_every_command_takes_agent_path(
    tmp_path: Path, tiny: str, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "sac.yaml"
    keys = {
        "algo": "sac",
        "n_envs": 2,
        "n_timesteps": 600,
        "learning_starts": 200,
        "batch_size": 32,
        "policy_kwargs": {"net_arch": [16, 16]},
        "eval": {"freq": 300, "episodes": 2, "seed": 7},
        "checkpoint_freq": 300,
    }
    config.write_text(yaml.safe_dump(body(**keys)))
    run = tmp_path / "run"
    argv = ["train", "--algo", "sac", "--config", str(config), "--seed", "1", "--out", str(run)]
    assert main([*argv, "--no-progress", "-q"]) == 0
    card = json.loads((run / "run_card.json").read_text())
    assert card["algo"] == "sac"
    assert card["status"] == "finished"
    assert card["num_timesteps"] == 600
    assert len(card["evaluations"]) == 2
    assert "__sac__" in card["run_name"]
    assert cfg.load_config(run / "config.yml").algo == "sac"
    assert load(run / "best").algo == "sac"
    name = f"agent:{run}"
    out = tmp_path / "eval"
    assert main(["evaluate", "--policy", name, "--scenario", tiny, "--out", str(out)]) == 0
    cmp_out = tmp_path / "cmp"
    argv = ["compare", "--policies", "pid", name, "--scenarios", tiny, "--out", str(cmp_out)]
    assert main([*argv, "--no-progress"]) == 0
    sweep = tmp_path / "sweep"
    argv = ["sweep", "--policies", name, "--scenario", tiny, "--mass-scales", "1", "2"]
    assert main([*argv, "--out", str(sweep), "--no-progress"]) == 0
    capsys.readouterr()
    # the resumed run continues from its last checkpoint (the replay buffer starts empty)
    assert main(["train", "--resume", str(run), "--timesteps", "900", "--no-progress", "-q"]) == 0
    assert json.loads((run / "run_card.json").read_text())["num_timesteps"] == 900


# --------------------------------------------------------------------------- tune's spaces


def test_sac_search_space_applies_to_the_sac_config_and_wrong_keys_fail_up_front() -> None:
    from agents.rl import search_space

    space = search_space.load_space(CONFIGS / "search_spaces" / "sac.yaml")
    assert space.algo == "sac"
    [point] = space.initial
    config = search_space.apply_settings(cfg.default_config("sac"), point)
    assert config.algo == "sac"
    assert config.tau == 0.02
    assert config.policy_kwargs.net_arch == [128, 128]
    assert config == cfg.default_config("sac")  # the first trial is the base config itself
    for dim in space.dimensions:  # every value of every choice is a valid SAC setting
        for value in dim.args if dim.kind == "choice" else dim.args[:1]:
            search_space.apply_settings(cfg.default_config("sac"), {dim.key: value})
    with pytest.raises(search_space.SearchSpaceError, match=r"space.n_steps: .*'sac'"):
        search_space.space_from_dict({"algo": "sac", "space": {"n_steps": {"choice": [8]}}})
    ppo_space = search_space.load_space(CONFIGS / "search_spaces" / "ppo.yaml")
    assert ppo_space.algo is None
    with pytest.raises(search_space.SearchSpaceError, match=r"space.n_steps: .*'td3'"):
        search_space.check_space_keys(ppo_space, "td3", "ppo.yaml")
    with pytest.raises(search_space.SearchSpaceError, match="unknown algorithm 'a2c'"):
        search_space.space_from_dict({"algo": "a2c", "space": {"tau": {"choice": [0.1]}}})
