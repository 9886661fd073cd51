"""Shared test configuration: one torch thread, and the small files several test modules use.

Fixtures:

* ``scenario_file(path, **changes)``: writes a short scenario file (2 random-target episodes of
  0.3 s with a randomized mass, a disturbance and sensor noise) with ``changes`` merged in;
  ``tiny`` is that file in ``tmp_path``;
* ``tiny_ppo(**changes)``: a tiny valid experiment config (2 arms, 256 steps, minibatches of
  64, an evaluation every 128 steps) with ``changes`` merged into its body; ``tiny_ppo_file``
  writes it as YAML.

A change that is a mapping is merged key by key into the mapping it replaces (``eval={"freq":
512}`` keeps the rest of ``eval``); any other value replaces the old one.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

ENV_ID = "TwoLinkArm-v0"

TINY_SCENARIO: dict[str, Any] = {
    "name": "tiny",
    "description": "short random episodes for tests",
    "env": {
        "task": {"kind": "random", "low": -1.0, "high": 1.0},
        "randomization": {"m2": {"uniform_scale": [0.5, 1.5]}},
        "disturbance": [
            {
                "kind": "sinusoid",
                "amplitude": 1.0,
                "frequency": 2.0,
                "phase": {"uniform_absolute": [0.0, 6.0]},
            }
        ],
        "observation_noise": [0.001, 0.01],
    },
    "duration": 0.3,
    "episodes": 2,
    "seed": 11,
}

TINY_PPO: dict[str, Any] = {
    "n_envs": 2,
    "n_timesteps": 256,
    "scenario": "random-targets",
    "eval": {"freq": 128, "episodes": 2, "seed": 123, "scenario": "random-targets"},
    "checkpoint_freq": 128,
    "policy_kwargs": {"net_arch": [16, 16]},
    "n_steps": 64,
    "batch_size": 64,
    "n_epochs": 1,
}


def merged(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``changes``: mappings merged key by key, other values replaced."""
    out = copy.deepcopy(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


@pytest.fixture(scope="session")
def scenario_file() -> Callable[..., str]:
    """``write(path, **changes)``: the tiny scenario, changed, written to ``path``."""

    def write(path: Path, **changes: Any) -> str:
        path.write_text(yaml.safe_dump(merged(TINY_SCENARIO, changes), sort_keys=False))
        return str(path)

    return write


@pytest.fixture
def tiny(tmp_path: Path, scenario_file: Callable[..., str]) -> str:
    """The tiny scenario's file."""
    return scenario_file(tmp_path / "tiny.yaml")


@pytest.fixture(scope="session")
def tiny_ppo() -> Callable[..., dict[str, Any]]:
    """``make(**changes)``: the tiny experiment config ``{env id: body}``, changed."""

    def make(**changes: Any) -> dict[str, Any]:
        return {ENV_ID: merged(TINY_PPO, changes)}

    return make


@pytest.fixture
def tiny_ppo_file(tmp_path: Path, tiny_ppo: Callable[..., dict[str, Any]]) -> str:
    """The tiny experiment config as a YAML file."""
    path = tmp_path / "tiny_ppo.yaml"
    path.write_text(yaml.safe_dump(tiny_ppo()))
    return str(path)
