"""The shipped agents ``ppo``, ``ppo-robust``, ``ppo-smooth`` and ``sac-robust``: names, files,
loading, claims."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

import agents
from agents.eval import policies
from agents.eval.engine import evaluate
from agents.policy import shipped
from agents.rl import config as cfg
from agents.rl.experiment import resolve
from two_link_env.scenarios import BUILTIN_SCENARIOS, get_scenario

FILES = ("model.zip", "vecnormalize.pkl", "agent.json", "config.yml", "run_card.json", "README.md")


@pytest.mark.parametrize("name", shipped.SHIPPED_AGENTS)
def test_shipped_agent_files_load_by_name(name):
    path = shipped.shipped_agent_path(name)
    assert path is not None, f"agents/shipped/{name}/model.zip is missing"
    for f in FILES:
        assert (path.parent / f).is_file(), f
    meta = json.loads((path.parent / "agent.json").read_text())
    card = json.loads((path.parent / "run_card.json").read_text())
    assert meta["seed"] == card["seed"]
    resolve(cfg.load_config(path.parent / "config.yml"))  # the config it was trained from
    agent = agents.load(name)
    assert agent.path == path.parent
    action, _ = agent.predict(np.zeros((2, 16), dtype=np.float32))
    assert action.shape == (2, 2)


def test_shipped_names_are_policy_names():
    assert set(shipped.SHIPPED_AGENTS) <= set(policies.available())
    assert "ppo-robust" in policies.describe_valid()
    for name in shipped.SHIPPED_AGENTS:
        policies.check_name(name)
    with pytest.raises(ValueError, match="shipped agents"):
        shipped.shipped_agent_path("ppo-nope")
    with pytest.raises(policies.UnknownPolicyError, match="ppo-nope"):
        policies.check_name("ppo-nope")


def test_robust_agent_was_trained_on_the_committed_mixture():
    path = shipped.shipped_agent_path("ppo-robust")
    trained = cfg.load_config(path.parent / "config.yml")
    committed = resolve(
        cfg.load_config(cfg.default_config_path().parent / "ppo_two_link_arm_robust.yaml")
    )
    assert [g.name for g in trained.env_mixture] == [g.name for g in committed.config.env_mixture]
    assert resolve(trained).groups == committed.groups


def test_smooth_agent_was_trained_on_the_committed_config():
    path = shipped.shipped_agent_path("ppo-smooth")
    trained = cfg.load_config(path.parent / "config.yml")
    committed = cfg.load_config(cfg.default_config_path().parent / "ppo_two_link_arm_smooth.yaml")
    assert resolve(trained).groups == resolve(committed).groups  # the resolved plants and tasks
    assert (trained.action, trained.caps) == (committed.action, committed.caps)


def test_sac_agent_was_trained_by_sac_on_the_committed_config():
    path = shipped.shipped_agent_path("sac-robust")
    trained = cfg.load_config(path.parent / "config.yml")
    committed = cfg.load_config(cfg.default_config_path().parent / "sac_two_link_arm_robust.yaml")
    assert trained.algo == committed.algo == "sac"
    assert json.loads((path.parent / "agent.json").read_text())["algo"] == "sac"
    assert resolve(trained).groups == resolve(committed).groups
    assert trained.normalize == committed.normalize
    assert (trained.learning_rate, trained.gamma, trained.tau) == (
        committed.learning_rate,
        committed.gamma,
        committed.tau,
    )


@pytest.mark.slow
def test_smooth_agent_is_smooth_and_holds_up_on_the_hardware_plant():
    """What its README claims, on 50 other episodes (seeds 20000+): the median torque variation
    within the targets (<= 100 N·m/s on set points, <= 200 on tracking; 25 and 43 measured) and
    success on the hardware plant, where ppo-robust fails every episode (59 % on 500)."""
    agent = agents.load("ppo-smooth")
    for scenario, limit in (("random-targets", 100.0), ("tracking", 200.0)):
        result = evaluate(agent, get_scenario(scenario), episodes=50, seed=20000)
        tv = np.sum(result.metrics["torque_variation"], axis=1)
        assert np.median(tv) <= limit, (scenario, np.median(tv))
    hardware = evaluate(agent, get_scenario("hardware"), episodes=50, seed=20000)
    robust = evaluate(agents.load("ppo-robust"), get_scenario("hardware"), episodes=50, seed=20000)
    assert hardware.success_rate() >= 0.4, hardware.summary()
    assert hardware.success_rate() > robust.success_rate() + 0.3


def test_random_disturbance_scenario():
    s = BUILTIN_SCENARIOS["random-disturbance"]
    assert list(BUILTIN_SCENARIOS)[-1] == "random-disturbance"
    assert s.episodes == 200
    sine, step = s.config.disturbances
    rng = np.random.default_rng(0)
    for _ in range(50):
        t = sine.terms(rng)
        assert np.all((t[:, 1] >= 0) & (t[:, 1] <= 2))
        assert np.all((t[:, 2] >= 0.2) & (t[:, 2] <= 2))
        t = step.terms(rng)
        assert np.all(np.abs(t[:, 1]) <= 2)
        assert np.all((t[:, 4] >= 0) & (t[:, 4] <= 8))


@pytest.mark.parametrize(
    ("name", "scenario"),
    [
        ("ppo", "random-targets"),
        # About a second each: the fast loop checks one agent, CI all of them.
        pytest.param("ppo-robust", "random-targets", marks=pytest.mark.slow),
        pytest.param("ppo-robust", "random-masses", marks=pytest.mark.slow),
        pytest.param("ppo-robust", "tracking", marks=pytest.mark.slow),
        pytest.param("ppo-robust", "random-disturbance", marks=pytest.mark.slow),
    ],
)
def test_shipped_agent_succeeds_where_it_claims(name, scenario):
    """A quick check on 50 episodes (seeds 20000+); the README's numbers use 500 at 9000+."""
    result = evaluate(agents.load(name), get_scenario(scenario), episodes=50, seed=20000)
    assert result.success_rate() >= 0.9, result.summary()


@pytest.mark.slow
def test_sac_agent_fails_where_its_readme_says():
    """What its README reports, on 50 other episodes (seeds 20000+): SAC's agent moves toward
    the target and holds off it, chattering (2.2 % success, a 0.48 rad median offset and a
    median TV of 7093 N·m/s on 500 episodes), where ppo-robust settles on every episode."""
    scenario = get_scenario("random-targets")
    sac = evaluate(agents.load("sac-robust"), scenario, episodes=50, seed=20000)
    ppo = evaluate(agents.load("ppo-robust"), scenario, episodes=50, seed=20000)
    offset = np.median(np.max(sac.metrics["steady_state_error"], axis=1))
    tv = np.median(np.sum(sac.metrics["torque_variation"], axis=1))
    assert sac.success_rate() <= 0.1, sac.summary()
    assert 0.2 <= offset <= 1.0, offset
    assert tv >= 2000, tv
    assert ppo.success_rate() >= 0.9
