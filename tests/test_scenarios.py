import json

import pytest

from two_link_env.params import ArmParams
from two_link_env.scenarios import (
    BUILTIN_SCENARIOS,
    NON_BINDING_TORQUE,
    THESIS_SCENARIOS,
    ScenarioError,
    get_scenario,
    load_scenario,
    scenario_from_dict,
)

REQUIRED = (
    "thesis-nominal", "thesis-heavy", "thesis-heavy-known", "thesis-disturbance",
    "random-targets", "random-masses", "tracking",
)  # fmt: skip


def test_builtins_exist_and_fix_the_thesis_readings():
    assert set(REQUIRED) <= set(BUILTIN_SCENARIOS)
    for name in THESIS_SCENARIOS:
        s = BUILTIN_SCENARIOS[name]
        assert s.config.max_torque == (NON_BINDING_TORQUE, NON_BINDING_TORQUE)
        assert s.steps() == 1000
    heavy, known = BUILTIN_SCENARIOS["thesis-heavy"], BUILTIN_SCENARIOS["thesis-heavy-known"]
    assert (heavy.config.params.m1, heavy.config.params.m2) == (10.0, 10.0)
    assert heavy.nominal == ArmParams()
    assert known.nominal == known.config.params == ArmParams(m1=10.0, m2=10.0)
    (dist,) = BUILTIN_SCENARIOS["thesis-disturbance"].config.disturbances
    assert dist.amplitude == (2.0, 2.0)
    assert dist.frequency == (1.0, 1.0)
    assert dist.phase == (0, 0)
    assert "no amplitude" in BUILTIN_SCENARIOS["thesis-disturbance"].description


@pytest.mark.parametrize("name", list(BUILTIN_SCENARIOS))
def test_round_trip_through_plain_data(name):
    s = BUILTIN_SCENARIOS[name]
    assert scenario_from_dict(json.loads(json.dumps(s.to_dict()))) == s


def test_overrides_and_seeds():
    s = BUILTIN_SCENARIOS["random-targets"].with_overrides(episodes=3, seed=7, dt=0.02)
    assert s.seeds() == [7, 8, 9]
    assert s.steps() == 500
    assert s.config.dt == 0.02


YAML = """\
name: my-heavy
description: test
env:
  max_torque: [500.0, 500.0]
  params: {m2: 5.0}
  task: {kind: setpoint, q0: [0.0, 0.0], qd: [{uniform_absolute: [-1.0, 1.0]}, 0.5]}
  disturbance: [{kind: sinusoid, amplitude: 1.0, frequency: 0.5}]
  randomization: {m1: {uniform_scale: [0.8, 1.2]}}
  observation_noise: [0.001, 0.01]
nominal: {m1: 1.0, m2: 1.0}
duration: 2.0
episodes: 4
seed: 3
"""


def test_yaml_file_loads(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(YAML)
    s = get_scenario(str(path))
    assert s.name == "my-heavy"
    assert s.episodes == 4
    assert s.seeds() == [3, 4, 5, 6]
    assert s.config.params.m2 == 5.0
    assert s.nominal == ArmParams()
    assert s.config.max_torque == (500.0, 500.0)
    assert s.config.randomization.m1.low == 0.8
    assert s.steps() == 200
    assert load_scenario(path) == scenario_from_dict(s.to_dict())


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (YAML + "colour: red\n", "colour"),
        (YAML.replace("max_torque:", "max_torq:"), "max_torq"),
        (YAML.replace("kind: setpoint,", "kind: setpoint, speed: 2,"), "speed"),
        (YAML.replace("frequency: 0.5", "freq: 0.5"), "freq"),
        (YAML.replace("params: {m2: 5.0}", "params: {m3: 5.0}"), "m3"),
        (YAML.replace("uniform_scale", "uniform_scal"), "randomization"),
        (YAML.replace("episodes: 4", "episodes: 0"), "episodes"),
        (YAML.replace("episodes: 4", "episodes: four"), "episodes"),
        (YAML.replace("max_torque: [500.0, 500.0]", "max_torque: [-1.0, 500.0]"), "max_torque"),
    ],
)
def test_bad_yaml_names_file_and_key(tmp_path, text, key):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert str(path) in str(err.value)
    assert key in str(err.value)


def test_malformed_unreadable_and_unknown(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\nenv: {dt: [1, 2\n")
    with pytest.raises(ScenarioError, match="malformed YAML at line"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.yaml")
    with pytest.raises(ScenarioError, match="thesis-nominal"):
        get_scenario("thesis-nomnal")
    path.write_text("- just a list\n")
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(path)


def test_example_scenario_files_load_and_run():
    """The example files shipped in agents/configs/scenarios/ are valid and run."""
    from pathlib import Path

    from agents.eval import evaluate
    from two_link_env.scenarios import load_scenario

    folder = Path(__file__).resolve().parents[1] / "agents" / "configs" / "scenarios"
    files = sorted(folder.glob("*.yaml"))
    assert len(files) >= 3
    for path in files:
        scenario = load_scenario(path)
        assert scenario.description
        result = evaluate("ctc", scenario, episodes=2, trajectories="none")
        assert result.episodes == 2
