"""Documentation that must not drift from the code."""

from __future__ import annotations

import ast
import inspect
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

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


# --------------------------------------------------------------------------- code blocks

DOC_PAGES = [
    "README.md",
    *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md") if p.name != "cli.md"),
]
"""The pages whose code blocks run (docs/cli.md is the generated ``--help``, checked by
tests/test_docs_cli.py)."""

FENCE = re.compile(
    r"(?:^<!-- (?P<marker>[^\n]*?) -->\n)?^```(?P<lang>[a-z]*)\n(?P<body>.*?)^```\s*$",
    re.S | re.M,
)
"""A fenced block, with the marker comment on the line before it if there is one."""

MARKERS = ("not run: ", "file: ")
"""``<!-- not run: why -->`` skips the block (a reason is required); ``<!-- file: NAME -->``
writes it to NAME in the page's folder, for the blocks after it (a plug-in, a scenario file)."""

RUN_LANGUAGES = ("python", "bash")
CHECKED_LANGUAGES = ("yaml", "toml")
"""Blocks that are parsed (not run), and those that are neither (``text``: program output)."""


@dataclass(frozen=True)
class Block:
    page: str
    line: int
    lang: str
    body: str
    marker: str | None

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"


def code_blocks(page: str) -> list[Block]:
    text = (ROOT / page).read_text()
    return [
        Block(page, text.count("\n", 0, m.start("body")), m["lang"], m["body"], m["marker"])
        for m in FENCE.finditer(text)
    ]


def _prepare(page: str, folder: Path) -> list[Block]:
    """Write the page's file blocks into ``folder``; the blocks that are left to run."""
    left = []
    for block in code_blocks(page):
        if block.marker and block.marker.startswith("file: "):
            (folder / block.marker.removeprefix("file: ")).write_text(block.body)
        elif not (block.marker and block.marker.startswith("not run: ")):
            left.append(block)
    return left


def test_every_block_is_run_or_says_why_not() -> None:
    seen = set()
    for page in DOC_PAGES:
        for block in code_blocks(page):
            seen.add(block.lang)
            if block.marker is not None:
                assert block.marker.startswith(MARKERS), f"{block.where}: {block.marker!r}"
                if block.marker.startswith("not run: "):
                    assert len(block.marker) > len("not run: ") + 10, f"{block.where}: why?"
            else:
                assert block.lang in (*RUN_LANGUAGES, *CHECKED_LANGUAGES, "text"), block.where
    assert {"python", "bash"} <= seen


@pytest.mark.parametrize("page", DOC_PAGES)
def test_python_blocks_run(page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every page's Python blocks run, in order, in one namespace per page."""
    import baselines

    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))  # a plug-in file written by the page
    monkeypatch.setattr(baselines.factory, "REGISTRY", dict(baselines.factory.REGISTRY))
    namespace: dict = {"__name__": f"docs:{page}"}
    modules = set(sys.modules)
    try:
        _run_python(page, tmp_path, namespace)
    finally:  # the page's own modules (a plug-in file) leave with it
        for name in set(sys.modules) - modules:
            if name.startswith(("my_", "two_link_arm_plugin_")):
                del sys.modules[name]


def _run_python(page: str, folder: Path, namespace: dict) -> None:
    for block in _prepare(page, folder):
        if block.lang == "python":
            exec(compile(block.body, block.where, "exec"), namespace)
        elif block.lang == "yaml":
            yaml.safe_load(block.body)
        elif block.lang == "toml":
            import tomllib  # Python 3.11+, as the packaging tests

            tomllib.loads(block.body)


@pytest.mark.slow
@pytest.mark.parametrize("page", DOC_PAGES)
def test_bash_blocks_run(page: str, tmp_path: Path) -> None:
    """Every page's shell commands run as written, in one folder per page (exit status 0)."""
    blocks = [b for b in _prepare(page, tmp_path) if b.lang == "bash"]
    # Run in a folder of their own, as from the repository root (where `python -m benchmarks...`
    # is run): the checkout first on the path.
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "TWO_LINK_ARM_QUICK": "1", "PYTHONPATH": path}
    for block in blocks:
        done = subprocess.run(
            ["bash", "-e", "-c", block.body],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert done.returncode == 0, f"{block.where}:\n{block.body}\n{done.stderr[-2000:]}"


def test_the_readme_is_a_front_page() -> None:
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250
    for page in ("docs/plugins.md", "docs/comparison.md", "docs/environment.md"):
        assert page in readme, page
    for link in re.findall(r"\]\((docs/[^)#]+)", readme):
        assert (ROOT / link).exists(), link


def test_vector_env_keywords_and_defaults_equal_the_single_envs() -> None:
    single = inspect.signature(TwoLinkArmEnv.__init__).parameters
    vector = inspect.signature(TwoLinkArmVectorEnv.__init__).parameters
    for name, param in single.items():
        if name != "self":
            assert name in vector, name
            assert vector[name].default == param.default, name
