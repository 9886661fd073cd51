"""docs/cli.md is the live ``--help`` of the program and of every subcommand."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from agents.cli.app import build_parser

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"<!-- cli-help: (?P<name>[a-z-]+) -->\n```text\n(?P<text>.*?)\n```", re.S)
REGENERATE = "docs/cli.md is stale for {!r}: run `python docs/make_cli_reference.py`"


def _normalized(text: str) -> str:
    """Insensitive to wrapping: whitespace runs, and line breaks after a hyphen, do not count."""
    return re.sub(r"-\s+", "-", " ".join(text.split()))


def _live_help() -> dict[str, str]:
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # no public accessor in argparse
    return {"two-link-arm": parser.format_help()} | {
        name: sub.format_help() for name, sub in commands.items()
    }


def _documented() -> dict[str, str]:
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    return {m["name"]: m["text"] for m in BLOCK.finditer(text)}


def test_every_subcommand_is_documented_and_no_other() -> None:
    assert sorted(_documented()) == sorted(_live_help())


@pytest.mark.parametrize("name", sorted(_live_help()))
def test_documented_help_equals_live_help(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "100")
    documented = _documented().get(name)
    assert documented is not None, f"docs/cli.md lacks the block for {name!r}"
    assert _normalized(documented) == _normalized(_live_help()[name]), REGENERATE.format(name)


def test_readme_links_the_reference_and_names_every_subcommand() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "docs/cli.md" in readme
    for name in _live_help():
        if name != "two-link-arm":
            assert f"two-link-arm {name}" in readme, name


def test_train_help_names_the_default_configs_real_values() -> None:
    from agents.rl.config import default_config, default_config_path

    text = _normalized(_live_help()["train"])
    config = default_config()
    assert "(default: None)" not in text
    assert f"agents/configs/{default_config_path().name}" in text
    assert f"{config.n_timesteps} in the default config" in text
    assert f"{config.n_envs} in the default config" in text
    assert f"{config.scenario} in the default config" in text
