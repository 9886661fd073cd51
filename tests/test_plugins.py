"""Plug-in policies: ``file.py:attr``, ``module:attr``, entry points and the plain ``register``.

Each plug-in here is a real file on disk imported the way a researcher's would be; the entry
point is a real distribution (a ``.dist-info`` folder on ``sys.path``), found by
``importlib.metadata`` as an installed package is.
"""

from __future__ import annotations

import re
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from agents.cli import app as cli
from agents.eval import evaluate, plugins
from agents.eval import policies as policy_names
from agents.eval.policy_errors import PolicyError, UnknownPolicyError
from two_link_env.scenarios import get_scenario

PD_FILE = '''
import numpy as np

from baselines.base import Controller
from two_link_env.dynamics import gravity


class PD(Controller):
    """PD with gravity compensation (N·m)."""

    def _law(self, obs, memory):
        tau = -np.array([400.0, 150.0]) * obs["e"] - np.array([60.0, 20.0]) * obs["dq"]
        return tau + gravity(obs["q"], self.nominal), memory


class Plain:
    """Not a Controller: built as Plain(env, nominal)."""

    def __init__(self, env, nominal):
        self.nominal = nominal
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        return np.zeros((len(observation), 2), dtype=np.float32), state

    def reset(self):
        pass


class NoArguments(Plain):
    def __init__(self):
        super().__init__(None, None)


def factory(env, nominal):
    return PD(dt=0.01, max_torque=200.0, nominal=nominal)


class NoPredict:
    def reset(self):
        pass


class WrongShape(Plain):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(2, dtype=np.float32), state


class WrongDtype(Plain):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(observation), 2), dtype=complex), state


class NoTuple(Plain):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(observation), 2), dtype=np.float32)


def not_a_policy(env, nominal):
    return 42


GAINS = {"kp": 1.0}
'''


@pytest.fixture
def pd_file(tmp_path: Path) -> Path:
    path = tmp_path / "my_pd.py"
    path.write_text(PD_FILE)
    return path


def short(name: str = "random-targets", episodes: int = 6):
    return get_scenario(name).with_overrides(episodes=episodes)


def test_a_file_plugin_evaluates_like_the_same_class_built_by_hand(pd_file):
    scenario = short()
    by_name = evaluate(f"{pd_file}:PD", scenario)
    module = sys.modules[
        next(n for n in sys.modules if n.startswith(plugins.FILE_MODULE_PREFIX + "my_pd_"))
    ]

    def by_hand(env, nominal):
        config = env.unwrapped.config
        return module.PD(dt=config.dt, max_torque=config.max_torque, nominal=nominal)

    reference = evaluate(by_hand, scenario)
    assert by_name.policy == f"{pd_file}:PD"
    for name in ("iae", "torque_variation", "spectral_smoothness"):
        np.testing.assert_array_equal(by_name.metrics[name], reference.metrics[name])
    assert by_name.success_rate() == 1.0  # the PD law settles every random target


def test_every_kind_of_target_builds(pd_file, tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in ("my_pd:PD", "my_pd:Plain", "my_pd:NoArguments", f"{pd_file}:factory"):
        policy_names.check_name(name)
        result = evaluate(name, short(episodes=2), trajectories="none")
        assert result.episodes == 2, name
        assert policy_names.policy_kind(name) == "plug-in"
    env = gym.make("TwoLinkArm-v0")
    built = policy_names.make_policy("my_pd:Plain", env, None)
    assert built.nominal == env.unwrapped.config.params  # the env's model when none is given


def test_a_relative_file_is_found_from_the_current_folder(pd_file, monkeypatch):
    monkeypatch.chdir(pd_file.parent)
    assert evaluate("my_pd.py:PD", short(episodes=2)).policy == "my_pd.py:PD"
    assert policy_names.portable_name("my_pd.py:PD") == f"{pd_file}:PD"
    assert policy_names.portable_name("pid") == "pid"


@pytest.mark.parametrize(
    ("attr", "message"),
    [
        ("Missing", "has no attribute 'Missing'"),
        ("pd", "has no attribute 'pd' (did you mean 'PD'?)"),
        ("NoPredict", "class NoPredict has no predict() method"),
        ("GAINS", "dict is neither a class with predict()/reset() nor a factory(env, nominal)"),
    ],
)
def test_a_target_that_is_no_policy_is_refused_when_named(pd_file, attr, message):
    with pytest.raises(PolicyError, match=re.escape(message)):
        policy_names.check_name(f"{pd_file}:{attr}")


@pytest.mark.parametrize(
    ("attr", "message"),
    [
        ("WrongShape", r"returned actions of shape \(2,\) for 2 observations; expected an array "),
        ("WrongDtype", "returned actions of dtype complex128; expected floats"),
        ("NoTuple", r"predict\(\) returned a ndarray; it must return \(actions, state\)"),
        ("not_a_policy", "built a int, which has no predict or reset"),
    ],
)
def test_a_plugin_that_acts_wrongly_is_named_in_the_error(pd_file, attr, message):
    with pytest.raises(PolicyError, match=message) as info:
        evaluate(f"{pd_file}:{attr}", short(episodes=2))
    assert f"{pd_file}:{attr}" in str(info.value)


def test_plugins_that_cannot_be_imported(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "broken.py").write_text("def f(:\n")
    (tmp_path / "raises.py").write_text("import no_such_module_here\n")
    cases = {
        f"{tmp_path}/nothing.py:PD": (UnknownPolicyError, "no such file"),
        f"{tmp_path}/broken.py:f": (PolicyError, r"importing .* failed: SyntaxError: .*\(line 1\)"),
        "raises:f": (PolicyError, "importing 'raises' failed: ModuleNotFoundError"),
        "no_such.module:PD": (UnknownPolicyError, "no module named 'no_such.module'"),
        "my pd:PD": (UnknownPolicyError, "neither a module path"),
        "my_pd.py:": (UnknownPolicyError, "attr a Python name"),
    }
    for name, (kind, message) in cases.items():
        with pytest.raises(kind, match=message) as info:
            policy_names.check_name(name)
        assert repr(name) in str(info.value)
        assert "\n" not in str(info.value)
    assert not any(n.startswith(plugins.FILE_MODULE_PREFIX + "broken") for n in sys.modules)


def test_bad_plugins_exit_2_with_one_line_naming_them(pd_file, tmp_path, capsys):
    for attr in ("NoPredict", "WrongShape", "Missing"):
        code = cli.main(
            [
                "evaluate",
                "--policy",
                f"{pd_file}:{attr}",
                "--scenario",
                "thesis-nominal",
                "--out",
                str(tmp_path / attr),
                "--no-progress",
            ]
        )
        err = capsys.readouterr().err
        assert code == 2
        assert err.count("\n") == 1
        assert err.startswith("two-link-arm evaluate: error: policy ")
        assert f"{pd_file}:{attr}" in err
        assert not (tmp_path / attr).exists()


def test_did_you_mean_ignores_case(tmp_path, capsys):
    argv = ["evaluate", "--scenario", "thesis-nominal", "--out", str(tmp_path / "o")]
    assert cli.main([*argv, "--policy", "PID"]) == 2
    assert "unknown policy 'PID' (did you mean 'pid'?)" in capsys.readouterr().err
    argv = ["evaluate", "--policy", "pid", "--out", str(tmp_path / "o")]
    assert cli.main([*argv, "--scenario", "Thesis-Nominal"]) == 2
    assert "(did you mean 'thesis-nominal'?)" in capsys.readouterr().err


@pytest.mark.slow
def test_compare_with_workers_writes_what_one_process_writes(pd_file, tmp_path, monkeypatch):
    monkeypatch.chdir(pd_file.parent)
    argv = [
        "compare",
        "--policies",
        "my_pd.py:PD",
        "pid",
        "--scenarios",
        "random-targets",
        "thesis-nominal",
        "--episodes",
        "8",
        "--no-figures",
        "--no-equal-actuators",
        "-q",
        "--no-progress",
    ]
    assert cli.main([*argv, "--workers", "1", "--out", "one"]) == 0
    assert cli.main([*argv, "--workers", "2", "--out", "two"]) == 0
    for name in ("metrics.csv", "summary.md", "summary.json"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()
    assert "my_pd.py:PD" in (tmp_path / "one" / "summary.md").read_text()


@pytest.fixture
def installed(tmp_path, monkeypatch):
    """A distribution with two ``two_link_arm.policies`` entry points, on ``sys.path``."""
    site = tmp_path / "site"
    package = site / "arm_plugins_demo"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "pd.py").write_text(PD_FILE)
    info = site / "arm_plugins_demo-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: arm-plugins-demo\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        textwrap.dedent(
            f"""\
            [{plugins.ENTRY_POINT_GROUP}]
            demo-pd = arm_plugins_demo.pd:PD
            pid = arm_plugins_demo.pd:Plain
            demo-broken = arm_plugins_demo.pd:NoPredict
            """
        )
    )
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("PYTHONPATH", str(site))
    return site


def test_an_installed_entry_point_adds_a_name_to_list_and_every_command(
    installed, tmp_path, capsys
):
    assert "demo-pd" in policy_names.available()
    assert policy_names.available().count("pid") == 1  # the built-in hides the entry point
    assert cli.main(["list"]) == 0
    listed = capsys.readouterr().out
    assert "demo-pd" in listed
    assert "arm-plugins-demo" in listed
    result = evaluate("demo-pd", short(episodes=3))
    assert result.policy == "demo-pd"
    assert result.success_rate() == 1.0
    assert evaluate("pid", short(episodes=1)).policy == "pid"
    code = cli.main(
        [
            "evaluate",
            "--policy",
            "demo-broken",
            "--scenario",
            "thesis-nominal",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "policy 'demo-broken': class NoPredict has no predict() method" in err


@pytest.mark.slow
def test_an_entry_point_runs_in_worker_processes(installed, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["compare", "--policies", "demo-pd", "ctc", "--scenarios", "random-targets"]
    argv += ["--episodes", "6", "--no-figures", "--no-equal-actuators", "-q", "--no-progress"]
    assert cli.main([*argv, "--workers", "2", "--out", "two"]) == 0
    assert cli.main([*argv, "--workers", "1", "--out", "one"]) == 0
    assert (tmp_path / "one" / "metrics.csv").read_bytes() == (
        tmp_path / "two" / "metrics.csv"
    ).read_bytes()


def test_register_takes_a_plain_factory_class_or_function(pd_file, monkeypatch):
    monkeypatch.syspath_prepend(str(pd_file.parent))
    from my_pd import PD, Plain

    env = gym.make("TwoLinkArm-v0")
    try:
        baselines.register("test-pd", PD)
        baselines.register("test-plain", lambda env, nominal: Plain(env, nominal), summary="x")
        assert baselines.describe()["test-pd"] == "PD with gravity compensation (N·m)."
        pd = baselines.make("test-pd", env)
        assert isinstance(pd, PD)
        assert pd.dt == env.unwrapped.config.dt
        heavy = baselines.make("test-pd", env, nominal={"m2": 5.0})
        assert heavy.nominal.m2 == 5.0
        with pytest.raises(ValueError, match=r"unknown override\(s\) \['kp'\]"):
            baselines.make("test-pd", env, kp=1.0)
        assert isinstance(baselines.make("test-plain", env), Plain)
        assert policy_names.policy_kind("test-pd") == "classical"
        assert evaluate("test-pd", short(episodes=2)).success_rate() == 1.0
    finally:
        baselines.factory.REGISTRY.pop("test-pd", None)
        baselines.factory.REGISTRY.pop("test-plain", None)


def test_register_refuses_half_a_gains_form():
    with pytest.raises(TypeError, match="gains_type and default_gains go together"):
        baselines.register("x", lambda *a: None, gains_type=baselines.PIDGains)
    with pytest.raises(TypeError, match="build must be a class or a function"):
        baselines.register("x", 42)
    assert "x" not in baselines.available()
