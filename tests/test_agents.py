"""PPO agents: config validation, a short training run, save/load, resume, errors, shipped agent."""

from __future__ import annotations

import inspect
import json
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from agents.io import OutputExistsError
from agents.rl import config as cfg
from agents.rl.algos import ALGOS
from agents.rl.experiment import resolve

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from agents import policy as ppo
from agents.cli import train as train_cli
from agents.rl import envs, saving
from agents.rl import training as tr

# ----------------------------------------------------------------------------- config


def _body(**extra):
    return {"TwoLinkArm-v0": {"n_envs": 2, "n_timesteps": 1000, **extra}}


def test_default_config_loads_and_round_trips():
    c = cfg.default_config()
    assert c.env_id == "TwoLinkArm-v0"
    again = cfg.config_from_dict(c.to_dict())
    assert again == c
    text = cfg.dump_config(resolve(c).config)
    import yaml

    assert cfg.config_from_dict(yaml.safe_load(text)) == resolve(c).config


CONFIGS = Path(__file__).parents[1] / "agents" / "configs"


@pytest.mark.parametrize(
    "path", sorted([*CONFIGS.glob("*.yaml"), *CONFIGS.glob("ablation/*.yaml")]), ids=str
)
def test_every_shipped_config_is_valid(path):
    experiment = resolve(cfg.load_config(path), str(path))
    assert experiment.env_config.dt > 0
    assert experiment.algo_kwargs["policy_kwargs"]["net_arch"]


ABLATION = {
    "baseline": set(),
    "caps": {"caps"},
    "gsde": {"use_sde", "sde_sample_freq", "policy_kwargs"},
    "lowpass": {"action"},
    "meanrate": {"shaping"},
    "combo": {"caps", "action"},
}
"""The keys each ablation method changes in the robust config (besides its budget)."""


@pytest.mark.parametrize("method", ABLATION)
def test_each_ablation_config_is_the_robust_one_with_its_remedy(method):
    robust = cfg.load_config(CONFIGS / "ppo_two_link_arm_robust.yaml").to_dict()[cfg.ENV_ID]
    config = cfg.load_config(CONFIGS / "ablation" / f"{method}.yaml")
    body = config.to_dict()[cfg.ENV_ID]
    changed = {k for k in robust.keys() | body.keys() if robust.get(k) != body.get(k)}
    assert changed - {"n_timesteps"} == ABLATION[method]
    assert config.n_timesteps == 2_000_000


def test_ppo_keys_are_sb3_keywords():
    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import ActorCriticPolicy

    assert set(cfg.PPO_KWARGS) <= set(inspect.signature(PPO.__init__).parameters)
    ppo_policy = set(ALGOS["ppo"].policy_kwargs)
    assert ppo_policy <= set(inspect.signature(ActorCriticPolicy.__init__).parameters)


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ({"learning_rat": 1.0e-3}, "learning_rat"),
        ({"policy_kwargs": {"net_arch": [8], "activation": "tanh"}}, "activation"),
        ({"learning_rate": {"kind": "linear", "begin": 1.0e-3}}, "begin"),
        ({"learning_rate": {"kind": "cosine", "start": 1.0e-3}}, "kind"),
        ({"learning_rate": "3e-4"}, "write 3.0e-4"),
        ({"n_steps": "1e6"}, "string"),
        ({"normalize": {"norm_obs": True, "gamma": 0.9}}, "gamma"),
        ({"env_kwargs": {"max_torq": 5.0}}, "max_torq"),
        ({"eval": {"every": 10}}, "every"),
        ({"shaping": {"action_scale": 2.0}}, "action_scale"),
        ({"policy_kwargs": {"activation_fn": "nn.Tanh"}}, "activation_fn"),
        ({"gamma": 1.5}, "gamma"),
    ],
)
def test_bad_config_keys_and_values_are_rejected(extra, match):
    with pytest.raises(cfg.ConfigError, match=match):
        resolve(cfg.config_from_dict(_body(**extra), "x.yaml"), "x.yaml")


def test_wrong_env_id_is_rejected():
    with pytest.raises(cfg.ConfigError, match="Pendulum-v1"):
        cfg.config_from_dict({"Pendulum-v1": {}})


def test_schedules_are_structured_data():
    c = cfg.config_from_dict(
        _body(learning_rate={"kind": "linear", "start": 1.0e-3, "end": 1.0e-4}, clip_range=0.1)
    )
    kw = resolve(c).ppo_kwargs
    lr = kw["learning_rate"]
    assert lr(1.0) == pytest.approx(1.0e-3)
    assert lr(0.0) == pytest.approx(1.0e-4)
    assert lr(0.5) == pytest.approx(5.5e-4)
    assert kw["clip_range"] == 0.1
    assert pickle.loads(pickle.dumps(lr))(0.5) == lr(0.5)
    const = cfg.parse_schedule({"kind": "constant", "value": 2.0e-4}, "lr")
    assert const(0.3) == 2.0e-4


def test_features_zoom_on_the_error():
    f = cfg.FeatureConfig(error_scales=(0.1,), velocity_scales=(1.0,))
    obs = np.zeros((3, 16), dtype=np.float32)
    obs[:, 14] = [0.0, 0.05, -1.0]
    out = f.apply(obs)
    assert out.shape == (3, 20)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out[:, 16], np.tanh(obs[:, 14] / 0.1), rtol=1e-6)
    np.testing.assert_array_equal(out[:, :16], obs)


# ----------------------------------------------------------------------------- training


@pytest.fixture(scope="session")
def tiny_config(tiny_ppo):
    """The shared tiny config with 4 arms, 1024 steps, features, shaping and a schedule."""
    return tiny_ppo(
        n_envs=4,
        n_timesteps=1024,
        env_kwargs={"divergence_penalty": 1000.0},
        features={"error_scales": [0.1], "velocity_scales": [1.0]},
        shaping={"precision_weight": 0.5, "precision_scale": 0.05},
        eval={"freq": 512},
        checkpoint_freq=512,
        policy_kwargs={"log_std_init": -1.0},
        learning_rate={"kind": "linear", "start": 3.0e-4},
        n_epochs=2,
    )


def _quiet(_msg: str) -> None:
    pass


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, tiny_config):
    out = tmp_path_factory.mktemp("runs") / "tiny"
    config = cfg.config_from_dict(tiny_config, "tiny")
    tr.train(config, out, seed=7, log=_quiet, command=["test"])
    return out


@pytest.mark.slow
def test_short_run_writes_everything(tiny_run):
    for name in ("model.zip", "vecnormalize.pkl", "agent.json", "config.yml", "run_card.json"):
        assert (tiny_run / name).is_file(), name
    assert (tiny_run / "best" / "model.zip").is_file()
    assert [s for s, _ in saving.checkpoints(tiny_run)] == [512, 1024]
    assert any((tiny_run / "tb").iterdir())
    card = json.loads((tiny_run / "run_card.json").read_text())
    assert card["status"] == "finished"
    assert card["seed"] == 7
    assert card["num_timesteps"] == 1024
    assert card["command_line"] == ["test"]
    assert [e["num_timesteps"] for e in card["evaluations"]] == [512, 1024]
    assert card["wall_time_s"] > 0
    assert "stable-baselines3" in card["libraries"]
    # The saved config is the resolved one and retrains the same experiment.
    saved = cfg.load_config(tiny_run / "config.yml")
    assert saved.scenario is None
    assert saved.env_kwargs["divergence_penalty"] == 1000.0


def test_loaded_agent_acts_like_the_in_memory_agent(tiny_run):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    agent = ppo.load(tiny_run)
    model = PPO.load(tiny_run / "model.zip", device="cpu")
    with (tiny_run / "vecnormalize.pkl").open("rb") as fh:
        vecnorm: VecNormalize = pickle.load(fh)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(32, 16)).astype(np.float32)
    features = cfg.FeatureConfig(error_scales=(0.1,), velocity_scales=(1.0,))
    expected, _ = model.predict(vecnorm.normalize_obs(features.apply(obs)), deterministic=True)
    action, state = agent.predict(obs)
    assert state is None
    assert action.dtype == np.float32
    assert action.shape == (32, 2)
    np.testing.assert_allclose(action, np.clip(expected, -1, 1), rtol=1e-6, atol=1e-7)
    one, _ = agent.predict(obs[0])
    assert one.shape == (2,)
    np.testing.assert_allclose(one, action[0], rtol=1e-6, atol=1e-7)
    assert agent.max_torque == (200.0, 200.0)
    with pytest.raises(ValueError, match="shape"):
        agent.predict(np.zeros(15, dtype=np.float32))


@pytest.mark.slow
def test_training_evaluation_is_the_engines_evaluation(tiny_run):
    """The run card's last evaluation is exactly `evaluate` of the saved final agent."""
    from agents.eval.engine import evaluate
    from two_link_env.scenarios import get_scenario

    card = json.loads((tiny_run / "run_card.json").read_text())
    last = card["evaluations"][-1]
    assert last["num_timesteps"] == card["num_timesteps"]
    scenario = get_scenario("random-targets")
    result = evaluate(f"ppo:{tiny_run / 'model.zip'}", scenario, episodes=2, seed=123)
    assert len(result.trajectories) == 2
    assert last["success_rate"] == result.success_rate()
    assert last["mean_return"] == float(np.mean(result.returns))
    assert last["mean_tail_error"] == float(np.mean(np.max(result.metrics["tail_error"], axis=1)))


def test_existing_run_folder_is_not_overwritten(tiny_run, tmp_path, tiny_config):
    config = cfg.config_from_dict(tiny_config, "tiny")
    with pytest.raises(OutputExistsError, match="--force"):
        tr.train(config, tiny_run, seed=7, log=_quiet)
    other = tmp_path / "notours"
    other.mkdir()
    (other / "precious.txt").write_text("keep")
    with pytest.raises(OutputExistsError, match="did not write"):
        tr.train(config, other, seed=7, force=True, log=_quiet)
    assert (other / "precious.txt").read_text() == "keep"


@pytest.mark.slow
def test_interrupt_saves_a_checkpoint_and_resume_continues(tmp_path, tiny_config):
    config = cfg.config_from_dict(tiny_config, "tiny")
    out = tmp_path / "run"

    def interrupt_at_first_eval(msg: str) -> None:
        if msg.startswith("[eval]"):
            raise KeyboardInterrupt

    with pytest.raises(tr.TrainingInterrupted) as info:
        tr.train(config, out, seed=3, log=interrupt_at_first_eval)
    ckpt = info.value.checkpoint
    assert ckpt.name == "step_000000512"
    card = json.loads((out / "run_card.json").read_text())
    assert card["status"] == "interrupted"
    with (ckpt / "vecnormalize.pkl").open("rb") as fh:
        count_before = pickle.load(fh).obs_rms.count
    from stable_baselines3 import PPO

    saved = PPO.load(ckpt / "model.zip", device="cpu")
    assert saved.num_timesteps == 512
    assert saved.policy.optimizer.state_dict()["state"]  # Adam moments were saved

    tr.resume(out, log=_quiet)
    card = json.loads((out / "run_card.json").read_text())
    assert card["status"] == "finished"
    assert card["num_timesteps"] == 1024
    assert card["resumed"][0]["num_timesteps"] == 512
    final = PPO.load(out / "model.zip", device="cpu")
    assert final.num_timesteps == 1024
    with (out / "vecnormalize.pkl").open("rb") as fh:
        count_after = pickle.load(fh).obs_rms.count
    # The statistics continued from the checkpoint's: 512 more steps (+ one reset of 4 arms).
    assert count_after == pytest.approx(count_before + 512 + 4)
    evals = [e["num_timesteps"] for e in card["evaluations"]]
    assert evals == [512, 1024]


def test_cli_errors_are_one_line_exit_2(tiny_run, tmp_path, capsys):
    assert train_cli.main(["--timesteps", "100", "--out", str(tiny_run)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "--force" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("TwoLinkArm-v0:\n  n_stepz: 64\n")
    assert train_cli.main(["--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "n_stepz" in err
    assert err.count("\n") == 1
    assert train_cli.main(["--resume", str(tmp_path / "missing")]) == 2
    assert "run_card" in capsys.readouterr().err
    assert train_cli.main(["--resume", str(tiny_run), "--seed", "3"]) == 2
    assert "--seed" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--timesteps", "-5", "--out", str(tmp_path / "o2")])
    assert exc.value.code == 2


# ----------------------------------------------------------------------------- load errors


def _copy_agent(
    src: Path, dst: Path, names: tuple[str, ...] = ("model.zip", "vecnormalize.pkl", "agent.json")
) -> Path:
    dst.mkdir()
    for name in names:
        (dst / name).write_bytes((src / name).read_bytes())
    return dst


def test_missing_agent_raises_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        ppo.load(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"model\.zip"):
        ppo.load(tmp_path / "empty")


def test_corrupt_pickled_model_raises_value_error_when_trusted(tiny_run, tmp_path):
    agent = _copy_agent(tiny_run, tmp_path / "a")
    (agent / "model.zip").write_bytes(b"this is not a zip file")
    with pytest.raises(ValueError, match=r"cannot load the model .*model\.zip"):
        ppo.load(agent / "model.zip", trust_pickle=True)
    agent = _copy_agent(tiny_run, tmp_path / "b")
    (agent / "vecnormalize.pkl").write_bytes(b"\x00garbage")
    with pytest.raises(ValueError, match="VecNormalize"):
        ppo.load(agent, trust_pickle=True)
    agent = _copy_agent(tiny_run, tmp_path / "c", ("agent.json", "policy.npz"))
    (agent / "agent.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"agent\.json"):
        ppo.load(agent)


def test_mismatched_agent_raises_value_error(tiny_run, tmp_path):
    agent = _copy_agent(tiny_run, tmp_path / "a", ("agent.json", "policy.npz"))
    meta = json.loads((agent / "agent.json").read_text())
    meta["observation"] = meta["observation"][::-1]
    (agent / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="observation layout"):
        ppo.load(agent)
    meta = json.loads((tiny_run / "agent.json").read_text())
    meta["env_id"] = "Pendulum-v1"
    (agent / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="Pendulum-v1"):
        ppo.load(agent)
    meta = json.loads((tiny_run / "agent.json").read_text())
    meta["features"]["error_scales"] = [0.1, 0.01]  # the network takes 20 inputs, not 22
    (agent / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"policy\.npz. does not fit .*agent\.json.*needs 22"):
        ppo.load(agent)


@pytest.mark.slow
def test_importing_agents_does_not_import_torch():
    code = textwrap.dedent(
        """
        import sys, agents, agents.policy, agents.rl.config
        import agents.eval, agents.eval.compare, agents.eval.sweep, agents.thesis
        import agents.eval.aggregate, agents.eval.outputs, agents.cli.app
        from agents.eval import evaluate
        from two_link_env.scenarios import get_scenario
        evaluate("pid", get_scenario("thesis-nominal").with_overrides(dt=0.05)).summary()
        ml = [m for m in sys.modules if m.split(".")[0] in ("torch", "stable_baselines3")]
        assert not ml, ml
        assert callable(agents.load)
        """
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[1])


# ----------------------------------------------------------------------------- shipped agent


@pytest.mark.slow
def test_shipped_agent_reaches_random_targets():
    from agents.eval.engine import evaluate
    from two_link_env.scenarios import get_scenario

    path = ppo.shipped_agent_path()
    assert path is not None, "agents/shipped/ppo/model.zip is missing"
    agent = ppo.load(path)
    meta = json.loads((path.parent / "agent.json").read_text())
    card = json.loads((path.parent / "run_card.json").read_text())
    assert meta["seed"] == card["seed"]
    result = evaluate(agent, get_scenario("random-targets"), episodes=200, seed=0)
    assert result.success_rate() >= 0.9, result.success()


@pytest.mark.slow
def test_ctrl_c_on_the_command_line_saves_a_checkpoint(tmp_path, tiny_config):
    import signal
    import time

    import yaml

    long = {"TwoLinkArm-v0": {**tiny_config["TwoLinkArm-v0"], "n_timesteps": 10_000_000}}
    conf = tmp_path / "long.yaml"
    conf.write_text(yaml.safe_dump(long))
    out = tmp_path / "run"
    argv = ["--config", str(conf), "--seed", "1", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "agents.cli.train", *argv],
        cwd=Path(__file__).parents[1],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    card = out / "run_card.json"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if card.is_file() and json.loads(card.read_text()).get("status") == "running":
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "--resume" in err
    assert json.loads(card.read_text())["status"] == "interrupted"
    assert saving.checkpoints(out), "no checkpoint after Ctrl-C"


@pytest.mark.parametrize("backend", ["native", "dummy"])
def test_training_wrapper_shapes_reward_features_and_actions(backend, tiny_config):
    from stable_baselines3.common.vec_env import VecMonitor

    env_config = resolve(cfg.config_from_dict(tiny_config)).env_config
    features = cfg.FeatureConfig(error_scales=(0.1,), velocity_scales=())
    shaping = cfg.ShapingConfig(
        precision_weight=0.7, precision_scale=0.05, action_scale=0.5, action_rate_weight=2.0
    )
    raw = envs.make_base_venv(env_config, 3, seed=11, backend=backend)
    wrapped = envs.TrainingWrapper(
        VecMonitor(envs.make_base_venv(env_config, 3, seed=11, backend=backend)), features, shaping
    )
    obs_raw, obs = raw.reset(), wrapped.reset()
    assert obs.shape == (3, 18)
    np.testing.assert_array_equal(obs[:, :16], obs_raw)
    rng = np.random.default_rng(0)
    prev = np.zeros((3, 2))
    for _ in range(5):
        a = rng.uniform(-1.5, 1.5, size=(3, 2)).astype(np.float32)
        env_a = np.clip(a, -1, 1) * 0.5
        obs_raw, r_raw, _, _ = raw.step(env_a.astype(np.float32))
        obs, r, _, _ = wrapped.step(a)
        np.testing.assert_array_equal(obs[:, :16], obs_raw)
        e = np.linalg.norm(obs_raw[:, 14:16].astype(np.float64), axis=1)
        expected = r_raw + 0.7 * np.exp(-e / 0.05) - 2.0 * np.sum((env_a - prev) ** 2, axis=1)
        np.testing.assert_allclose(r, expected, rtol=1e-5, atol=1e-4)
        prev = env_a


def test_force_keeps_the_old_run_when_the_new_one_fails_to_start(tmp_path, monkeypatch) -> None:
    from agents.rl import training as train_module

    run = tmp_path / "run"
    run.mkdir()
    (run / "run_card.json").write_text('{"tool": "train"}')
    (run / "model.zip").write_bytes(b"old agent")

    def broken(*args, **kwargs):
        raise RuntimeError("setup failed")

    monkeypatch.setattr(train_module, "_learn", broken)
    with pytest.raises(RuntimeError, match="setup failed"):
        train_module.train(None, run, timesteps=64, seed=0, force=True)
    assert (run / "model.zip").read_bytes() == b"old agent"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("features", {"error_scale": [0.1]}, r"features: unknown key\(s\) \['error_scale'\]"),
        ("max_torque", [1.0], r"max_torque: expected 2 numbers > 0 \(N·m, per joint\)"),
        ("epsilon", "x", "epsilon: expected a number, got the string 'x'"),
        ("action_scale", 1.5, r"action_scale: must be in \(0, 1\], got 1.5"),
    ],
)
def test_a_parseable_but_wrong_agent_file_errors_cleanly(tmp_path, key, value, match) -> None:
    import json
    import shutil

    from agents.policy import load, shipped_agent_path

    folder = tmp_path / "agent"
    shutil.copytree(shipped_agent_path().parent, folder)
    meta = json.loads((folder / "agent.json").read_text())
    meta[key] = value
    (folder / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=match):
        load(folder)


def test_resume_with_the_budget_already_done_evaluates_without_learning(tiny_run, tmp_path):
    """A checkpoint that holds the whole budget: resume evaluates and finishes (no learn())."""
    import shutil

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    card = json.loads((run / "run_card.json").read_text())
    last = card["evaluations"].pop()  # as if the run was interrupted before its last evaluation
    (run / "run_card.json").write_text(json.dumps(card))
    tr.resume(run, log=_quiet)
    card = json.loads((run / "run_card.json").read_text())
    assert card["status"] == "finished"
    assert card["evaluations"][-1]["num_timesteps"] == last["num_timesteps"]
    assert card["evaluations"][-1]["success_rate"] == last["success_rate"]


def test_resume_of_a_finished_run_says_there_is_nothing_to_do(tiny_run, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    lines: list[str] = []
    assert tr.resume(run, log=lines.append) == run
    assert len(lines) == 1
    assert lines[0].startswith(f"nothing to do: {run} finished its ")
    assert "--timesteps N" in lines[0]
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before


def test_interrupts_held_deliver_ctrl_c_after_the_block():
    import signal

    from agents.io import interrupts_held

    finished = []

    def write():
        with interrupts_held():
            signal.raise_signal(signal.SIGINT)
            signal.raise_signal(signal.SIGINT)
            finished.append(True)  # the block runs to its end first

    with pytest.raises(KeyboardInterrupt):
        write()
    assert finished == [True]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler

    calls = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: calls.append(signum))
    try:
        with interrupts_held():
            signal.raise_signal(signal.SIGTERM)
            signal.raise_signal(signal.SIGTERM)
            assert calls == []  # held
        assert calls == [signal.SIGTERM]  # once, to the handler that was in place
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_interrupts_held_do_nothing_outside_the_main_thread():
    import threading

    from agents.io import interrupts_held

    errors = []

    def work():
        try:
            with interrupts_held():
                pass
        except Exception as exc:  # signal.signal would raise ValueError here
            errors.append(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert errors == []


def test_ctrl_c_inside_an_agent_save_finishes_the_folder_first(tmp_path, monkeypatch, tiny_config):
    """An interrupt in the middle of a checkpoint write (inside torch's zip writer it comes out
    as a corrupt-stream error) waits for the folder to be complete."""
    import signal

    from agents.policy.agent_file import agent_file
    from agents.rl.lean_ppo import LeanPPO

    experiment = resolve(cfg.config_from_dict(tiny_config, "tiny"))
    config, env_config = experiment.config, experiment.env_config
    venv, _ = envs.make_training_venv(experiment, 0, "native")
    meta = agent_file(
        env_config=env_config,
        features=config.features,
        action_scale=1.0,
        normalize=config.normalize,
        num_timesteps=64,
        seed=0,
    )
    model = LeanPPO(config.policy, venv, seed=0, device="cpu", **experiment.ppo_kwargs)
    model_bytes = saving._model_bytes

    def interrupted_model_bytes(m):
        signal.raise_signal(signal.SIGINT)  # Ctrl-C arrives while the checkpoint is written
        return model_bytes(m)

    monkeypatch.setattr(saving, "_model_bytes", interrupted_model_bytes)
    folder = tmp_path / "checkpoints" / "step_000000064"
    with pytest.raises(KeyboardInterrupt):
        saving.save_agent(folder, model, venv, meta, "TwoLinkArm-v0: {}\n")
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        ["model.zip", "vecnormalize.pkl", "policy.npz", "agent.json", "config.yml"]
    )
    assert saving.checkpoints(tmp_path) == [(64, folder)]
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".")]
    with pytest.raises(KeyboardInterrupt):
        saving.save_top_level(tmp_path, model, venv, meta)
    for name in ("model.zip", "vecnormalize.pkl", "policy.npz", "agent.json"):
        assert (tmp_path / name).is_file(), name
