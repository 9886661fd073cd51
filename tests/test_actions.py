"""The action parameterization an agent carries (agents.policy.actions), applied alike by the
training VecEnv, agents.load and the evaluation engine; the mean-action-rate penalty."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from agents.policy.actions import ActionConfig, ActionMap, CommandMemory
from agents.rl import config as cfg
from agents.schema import SchemaError

DT = 0.01


def test_lowpass_is_the_exact_discretization_of_the_first_order_lag():
    """A held output ``a`` gives the step response ``s a (1 - exp(-t / T))`` at t = k dt."""
    T, s = 0.05, 0.8
    m = ActionMap(ActionConfig(kind="lowpass", time_constant=T), DT, s)
    u = np.zeros((1, 2), np.float32)
    a = np.array([[0.5, -2.0]])  # the second is clipped to -1
    for k in range(1, 40):
        u = m.command(a, u)
        want = s * np.array([0.5, -1.0]) * (1 - math.exp(-k * DT / T))
        np.testing.assert_allclose(u[0], want, rtol=1e-5, atol=1e-6)
    assert u.dtype == np.float32


def test_rate_actions_integrate_a_bounded_rate_and_saturate_at_the_scale():
    rate, s = 25.0, 0.5  # 25 torque limits per second: 0.25 per step at full output
    m = ActionMap(ActionConfig(kind="rate", max_rate=rate), DT, s)
    u = np.zeros(2, np.float32)
    seen = []
    for a in ([1.0, -0.4], [3.0, -0.4], [1.0, 0.0], [-1.0, 0.0]):
        u = m.command(np.array(a), u)
        seen.append(u.copy())
    np.testing.assert_allclose(seen[0], [0.25, -0.1], rtol=1e-6)
    np.testing.assert_allclose(seen[1], [0.5, -0.2], rtol=1e-6)  # output clipped to 1
    np.testing.assert_allclose(seen[2], [0.5, -0.2], rtol=1e-6)  # held at the scale
    np.testing.assert_allclose(seen[3], [0.25, -0.2], rtol=1e-6)


def test_direct_actions_are_the_scaled_clipped_output():
    m = ActionMap(ActionConfig(), DT, 0.5)
    out = m.command(np.array([[2.0, -0.3]]), np.array([[9.0, 9.0]]))
    np.testing.assert_allclose(out, [[0.5, -0.15]], rtol=1e-7)
    assert not m.stateful
    assert m.policy_input(np.ones((1, 3)), np.zeros((1, 2))).shape == (1, 3)


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ({"kind": "lowpass"}, "kind 'lowpass' needs time_constant"),
        ({"kind": "rate", "max_rate": 0.0}, r"max_rate: must be > 0"),
        ({"kind": "direct", "time_constant": 0.1}, "time_constant belongs to kind 'lowpass'"),
        ({"kind": "rate", "max_rate": 5.0, "time_constant": 0.1}, "belongs to kind 'lowpass'"),
        ({"kind": "filter"}, "kind"),
        ({"kind": "rate", "max_rate": 5.0, "rate": 1}, "rate"),
    ],
)
def test_a_bad_action_section_is_refused_naming_the_key(body, match, tiny_ppo):
    with pytest.raises(cfg.ConfigError, match=match):
        cfg.config_from_dict(tiny_ppo(action=body))


def test_the_remedies_are_config_keys_that_round_trip(tiny_ppo):
    body = tiny_ppo(
        action={"kind": "lowpass", "time_constant": 0.03},
        caps={"temporal_weight": 0.1, "spatial_weight": 0.2, "spatial_sigma": 0.05},
        shaping={"mean_action_rate_weight": 0.3},
        use_sde=True,
        sde_sample_freq=4,
        policy_kwargs={"full_std": False},
    )
    config = cfg.config_from_dict(body)
    again = cfg.config_from_dict(config.to_dict())
    assert again == config
    data = again.to_dict()["TwoLinkArm-v0"]
    assert data["action"] == {"kind": "lowpass", "time_constant": 0.03}
    assert data["caps"]["spatial_weight"] == 0.2
    assert data["shaping"]["mean_action_rate_weight"] == 0.3
    assert data["use_sde"] is True


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"sde_sample_freq": 4}, "sde_sample_freq set gSDE's exploration, which is off"),
        ({"policy_kwargs": {"use_expln": True}}, "policy_kwargs.use_expln"),
        ({"caps": {"spatial_sigma": 0.0}}, r"caps\.spatial_sigma: must be > 0"),
        ({"caps": {"temporal": 1.0}}, r"caps: unknown key\(s\) \['temporal'\] \(did you mean"),
        ({"shaping": {"mean_action_rate_weight": -1.0}}, "mean_action_rate_weight"),
    ],
)
def test_bad_remedy_settings_are_refused(changes, match, tiny_ppo):
    with pytest.raises(cfg.ConfigError, match=match):
        cfg.config_from_dict(tiny_ppo(**changes))


def test_the_command_memory_follows_state_and_episode_start():
    memory = CommandMemory()
    np.testing.assert_array_equal(memory.rows(3, None, None), np.zeros((3, 2)))
    memory.store(np.array([[1, 2], [3, 4], [5, 6]], np.float32))
    rows = memory.rows(3, None, np.array([False, True, False]))
    np.testing.assert_array_equal(rows, [[1, 2], [0, 0], [5, 6]])
    given = memory.rows(3, np.full((3, 2), 7.0), False)
    np.testing.assert_array_equal(given, np.full((3, 2), 7.0))
    with pytest.raises(ValueError, match="batch size changed from 3 to 2"):
        memory.rows(2, None, None)
    assert memory.rows(2, None, True).shape == (2, 2)
    with pytest.raises(ValueError, match="state must have shape"):
        memory.rows(2, np.zeros((3, 2)), None)


def test_an_old_agent_file_reads_as_a_direct_action():
    from agents.policy.agent_file import AgentFileError, read_agent_file
    from agents.policy.shipped import shipped_agent_path
    from agents.schema import validate

    path = shipped_agent_path("ppo")
    assert path is not None
    meta = read_agent_file(path.parent / "agent.json")
    assert meta.action == ActionConfig()
    assert "action" not in json.loads((path.parent / "agent.json").read_text())
    assert meta.input_dim == 16 + meta.features.n_extra
    data = {**meta.to_dict(), "action": {"kind": "rate"}}
    with pytest.raises(AgentFileError, match="kind 'rate' needs max_rate"):
        validate(type(meta), data, "agent.json", error=AgentFileError)
    assert issubclass(AgentFileError, SchemaError)


# --------------------------------------------------------------------------- trained agents

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

ACTIONS = {
    "lowpass": {"kind": "lowpass", "time_constant": 0.04},
    "rate": {"kind": "rate", "max_rate": 20.0},
}


@pytest.fixture(scope="module", params=list(ACTIONS))
def smooth_run(request, tmp_path_factory, tiny_ppo):
    """A tiny run with a stateful action and the mean-action-rate penalty."""
    from agents.rl.training import train

    config = cfg.config_from_dict(
        tiny_ppo(
            n_envs=3,
            n_timesteps=384,
            features={"error_scales": [0.1]},
            shaping={"action_scale": 0.8, "mean_action_rate_weight": 0.5},
            action=ACTIONS[request.param],
            eval={"freq": 384},
        )
    )
    out = tmp_path_factory.mktemp("smooth") / request.param
    train(config, out, seed=4, log=lambda _: None)
    return out


def _training_venv(run, seed, model):
    """The run's training VecEnv with its saved statistics, frozen, and ``model``'s mean."""
    from agents.rl.envs import attach_mean_policy, make_training_venv
    from agents.rl.experiment import resolve

    experiment = resolve(cfg.load_config(run / "config.yml"))
    venv, _ = make_training_venv(experiment, seed, "native", run / "vecnormalize.pkl")
    venv.training = False
    attach_mean_policy(venv, model.policy)
    return venv


def test_a_loaded_agent_acts_as_the_training_rollout_acts(smooth_run):
    """The commands training's VecEnv sends for the model's deterministic actions are those a
    loaded agent returns for the env's observations, across a reset of every arm."""
    from stable_baselines3 import PPO

    import agents

    model = PPO.load(smooth_run / "model.zip", device="cpu")
    agent = agents.load(smooth_run)
    assert agent.actions.stateful
    meta = json.loads((smooth_run / "agent.json").read_text())
    assert meta["action"] == ActionConfig.model_validate(meta["action"]).to_dict()
    assert agent.input_dim == 16 + 2 + 2
    venv = _training_venv(smooth_run, 21, model)
    wrapper = venv.venv
    obs = venv.reset()
    state, start = None, np.ones(3, dtype=bool)
    gain = agent.actions.gain
    previous = np.zeros((3, 2), np.float32)
    for k in range(120):
        if k == 60:  # every arm starts a new episode
            obs, start = venv.reset(), np.ones(3, dtype=bool)
            previous[:] = 0.0
        raw = wrapper.policy_obs[:, :16].copy()
        np.testing.assert_array_equal(wrapper.policy_obs[:, -2:], previous)
        action, _ = model.predict(obs, deterministic=True)
        obs, _, dones, _ = venv.step(action)
        command = wrapper.action.copy()
        got, state = agent.predict(raw, state=state, episode_start=start)
        # the NumPy network rounds a little differently from torch's
        np.testing.assert_allclose(got, command, rtol=0, atol=2e-6)
        np.testing.assert_array_equal(state, got)
        if agent.actions.config.kind == "rate":
            assert np.abs(command - previous).max() <= gain + 1e-6
        assert np.abs(command).max() <= 0.8 + 1e-6
        previous = np.where(dones[:, None], 0.0, command).astype(np.float32)
        start = dones


def test_the_engine_rolls_a_stateful_agent_out_as_a_single_env_loop_does(smooth_run):
    import agents
    from agents.eval import evaluate
    from two_link_env.scenarios import get_scenario

    scenario = get_scenario("random-targets").with_overrides(episodes=3, seed=50)
    result = evaluate(agents.load(smooth_run), scenario, trajectories="all", max_block=2)
    agent = agents.load(smooth_run)
    env = gym.make("TwoLinkArm-v0", max_episode_steps=scenario.steps(), **scenario.env_kwargs())
    for i in range(3):
        obs, _ = env.reset(seed=50 + i)
        agent.reset()
        taus = []
        for _ in range(scenario.steps()):
            action, _ = agent.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            taus.append(info["tau"])
            if terminated or truncated:  # an untrained agent may spin the arm off
                break
        np.testing.assert_array_equal(result.trajectory(i).tau, np.array(taus))


def test_the_run_card_and_agent_file_record_the_remedies(smooth_run):
    card = json.loads((smooth_run / "run_card.json").read_text())
    body = card["settings"]["TwoLinkArm-v0"]
    assert body["action"]["kind"] in ACTIONS
    assert body["shaping"]["mean_action_rate_weight"] == 0.5
    assert body["caps"] == {"temporal_weight": 0.0, "spatial_weight": 0.0, "spatial_sigma": 0.05}
    meta = json.loads((smooth_run / "best" / "agent.json").read_text())
    assert meta["action"] == body["action"]


def test_the_mean_action_rate_penalty_charges_the_mean_not_the_sample(smooth_run):
    """The shaped reward's penalty is w ‖m_t - m_{t-1}‖² of the mean actions m = s clip(μ),
    whatever the sampled actions are (here: noise far from the mean)."""
    from stable_baselines3 import PPO

    model = PPO.load(smooth_run / "model.zip", device="cpu")
    venv = _training_venv(smooth_run, 8, model)
    venv.norm_reward = False
    wrapper = venv.venv
    free = _training_venv(smooth_run, 8, model)  # the same arms, without the mean penalty
    free.norm_reward = False
    shaping = wrapper.shaping.model_copy(update={"mean_action_rate_weight": 0.0})
    free.venv.shaping = shaping
    obs, _ = venv.reset(), free.reset()
    rng = np.random.default_rng(3)
    prev_mean = np.zeros((3, 2))
    for _ in range(30):
        mean, _ = model.predict(obs, deterministic=True)
        mean = 0.8 * np.clip(mean, -1, 1)
        noise = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32)
        obs, reward, _, _ = venv.step(noise)
        _, reward_free, _, _ = free.step(noise)
        want = reward_free - 0.5 * np.sum((mean - prev_mean) ** 2, axis=1)
        np.testing.assert_allclose(reward, want, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(wrapper.mean, mean, atol=1e-6)
        prev_mean = mean


def test_the_mean_penalty_needs_the_policy(tiny_ppo):
    from agents.rl.envs import attach_mean_policy, make_training_venv
    from agents.rl.experiment import resolve

    config = cfg.config_from_dict(tiny_ppo(shaping={"mean_action_rate_weight": 0.5}))
    venv, _ = make_training_venv(resolve(config), 0, "native")
    venv.reset()
    with pytest.raises(RuntimeError, match="attach the policy's mean output first"):
        venv.step(np.zeros((2, 2), np.float32))
    with pytest.raises(TypeError, match="the VecEnv of make_training_venv"):
        attach_mean_policy(venv.venv, None)
