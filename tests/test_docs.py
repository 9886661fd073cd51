"""Documentation that must not drift from the code."""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

from two_link_env.env import TwoLinkArmEnv

ROOT = Path(__file__).resolve().parents[1]


def _arguments_table(doc: str) -> dict[str, str]:
    section = doc.split("## Arguments", 1)[1].split("##", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 2 and re.fullmatch(r"[a-z_]+", cells[0]) and cells[0] != "Argument":
            rows[cells[0]] = cells[1]
    return rows


def test_env_docstring_defaults_equal_the_signature() -> None:
    table = _arguments_table(TwoLinkArmEnv.__doc__)
    sig = inspect.signature(TwoLinkArmEnv.__init__)
    params = {k: v for k, v in sig.parameters.items() if k != "self"}
    assert set(table) == set(params)
    for name, documented in table.items():
        default = params[name].default
        if name == "params":
            assert documented == "ArmParams()"
            assert default is None  # None means ArmParams()
        elif name == "task":
            assert ast.literal_eval(documented) == default
        else:
            assert ast.literal_eval(documented) == default, name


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
    from two_link_env.vector import TwoLinkArmVectorEnv

    single = inspect.signature(TwoLinkArmEnv.__init__).parameters
    vector = inspect.signature(TwoLinkArmVectorEnv.__init__).parameters
    for name, param in single.items():
        if name != "self":
            assert name in vector, name
            assert vector[name].default == param.default, name
