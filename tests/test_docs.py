"""Documentation that must not drift from the code."""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

from two_link_env.actuators import Actuator
from two_link_env.env import TwoLinkArmEnv
from two_link_env.params import ArmParams
from two_link_env.sensors import Sensor
from two_link_env.simulation import ENV_KEYS, EnvConfig
from two_link_env.tasks import SetpointTask
from two_link_env.vector import TwoLinkArmVectorEnv

ROOT = Path(__file__).resolve().parents[1]


def _arguments_table(doc: str) -> dict[str, str]:
    section = doc.split("## Arguments", 1)[1].split("##", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 2 and re.fullmatch(r"[a-z_]+", cells[0]) and cells[0] != "Argument":
            rows[cells[0]] = cells[1]
    return rows


def _config_defaults() -> dict[str, object]:
    """The env keywords' defaults: EnvConfig's fields (by their keyword) and render_mode."""
    defaults = {key: getattr(EnvConfig(), attr) for key, attr in ENV_KEYS.items()}
    defaults["render_mode"] = (
        inspect.signature(TwoLinkArmEnv.__init__).parameters["render_mode"].default
    )
    return defaults


def test_env_docstring_defaults_equal_the_config() -> None:
    table = _arguments_table(TwoLinkArmEnv.__doc__)
    defaults = _config_defaults()
    assert set(table) == set(defaults)
    objects = {
        "params": ArmParams(),
        "actuator": Actuator(),
        "sensor": Sensor(),
        "task": SetpointTask(),
        "disturbance": (),
    }
    for name, documented in table.items():
        if name in objects:
            assert defaults[name] == objects[name], name
            expected = {"task": '"thesis"', "disturbance": "None"}.get(name)
            assert documented == (expected or f"{type(objects[name]).__name__}()"), name
        else:
            assert ast.literal_eval(documented) == defaults[name], name


def test_env_docstring_lists_every_plant_info_key_with_a_unit() -> None:
    from two_link_env.plant_info import PARAMS_INFO_KEYS

    section = TwoLinkArmEnv.__doc__.split("## Starting State", 1)[1].split("##", 1)[0]
    documented = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("params_"):
            assert cells[2], cells  # a unit in every row
            documented += [key.strip() for key in cells[0].split(",")]
    assert documented == list(PARAMS_INFO_KEYS)
    info = TwoLinkArmEnv().reset(seed=0)[1]
    assert [key for key in info if key.startswith("params_")] == documented


def test_both_envs_take_the_config_keywords() -> None:
    from typing import get_type_hints

    from two_link_env.simulation import EnvKwargs

    assert set(get_type_hints(EnvKwargs)) == set(ENV_KEYS)
    for cls in (TwoLinkArmEnv, TwoLinkArmVectorEnv):
        kwargs = inspect.signature(cls.__init__).parameters["kwargs"]
        assert kwargs.kind is inspect.Parameter.VAR_KEYWORD
        assert kwargs.annotation == "Unpack[EnvKwargs]"


def test_env_docstring_example_runs() -> None:
    import doctest

    import two_link_env.env as module

    result = doctest.testmod(module, verbose=False)
    assert result.attempted > 0
    assert result.failed == 0


def test_readme_test_command_is_what_ci_runs() -> None:
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    match = re.search(r"```bash\n# Run the tests\n(.+?)\n```", readme, re.S)
    assert match, "README must show the test command under '# Run the tests'"
    command = match.group(1).strip().splitlines()[-1].split("&&")[-1].strip()
    assert command in ci


def test_pyproject_runs_the_notebooks_with_the_tests() -> None:
    import tomllib

    options = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "notebooks" in options["testpaths"]
    assert "--nbmake" in options["addopts"]


def test_readme_python_examples_run() -> None:
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert len(blocks) >= 3
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["action"].shape == (2,)


def test_vector_env_keywords_and_defaults_equal_the_single_envs() -> None:
    single = inspect.signature(TwoLinkArmEnv.__init__).parameters
    vector = inspect.signature(TwoLinkArmVectorEnv.__init__).parameters
    for name, param in single.items():
        if name != "self":
            assert name in vector, name
            assert vector[name].default == param.default, name
