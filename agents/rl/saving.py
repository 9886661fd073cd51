"""Agent folders and checkpoints: written atomically, found again on resume."""

from __future__ import annotations

import io
import json
import os
import pickle
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents import io as aio
from agents.policy.agent import TrainedAgent
from agents.policy.agent_file import AgentFile
from agents.policy.folder import AGENT_FILE, CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE
from agents.policy.network import NETWORK_FILE, PolicyNetwork, network_bytes
from agents.rl.algos import algo

CHECKPOINT_DIR: Final = "checkpoints"
BEST_DIR: Final = "best"
KEEP_CHECKPOINTS: Final = 3
"""Number of periodic checkpoints kept (older ones are deleted; the interrupt one is kept)."""

_CKPT_RE: Final = re.compile(r"^step_(\d{9,})$")


def _obs_stats(venv: Any) -> tuple[np.ndarray | None, np.ndarray | None]:
    if not venv.norm_obs:
        return None, None
    return venv.obs_rms.mean.copy(), venv.obs_rms.var.copy()


def exported_network(model: Any, meta: AgentFile) -> PolicyNetwork:
    """The NumPy actor of ``model``, by the exporter of the algorithm ``meta`` names."""
    network: PolicyNetwork = algo(meta.algo).export_network(model.policy)
    return network


def agent_from_model(model: Any, venv: Any, meta: AgentFile) -> TrainedAgent:
    """The in-memory agent for ``model`` with the current (frozen) normalization of ``venv``."""
    mean, var = _obs_stats(venv)
    return TrainedAgent(exported_network(model, meta), meta, mean, var)


def _model_bytes(model: Any) -> bytes:
    buf = io.BytesIO()
    model.save(buf)
    return buf.getvalue()


def _vecnormalize_bytes(venv: Any) -> bytes:
    return pickle.dumps(venv)


def _network_bytes(model: Any, venv: Any, meta: AgentFile) -> bytes:
    mean, var = _obs_stats(venv)
    return network_bytes(exported_network(model, meta), mean, var)


def save_agent(folder: Path, model: Any, venv: Any, meta: AgentFile, config_text: str) -> Path:
    """Write an agent folder atomically: built beside ``folder`` and renamed into place.

    Ctrl-C waits for the folder to be written (:func:`agents.io.interrupts_held`).
    """
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    with aio.interrupts_held():
        staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.partial-", dir=folder.parent))
        aio.make_public(staging)
        try:
            (staging / MODEL_FILE).write_bytes(_model_bytes(model))
            (staging / VECNORMALIZE_FILE).write_bytes(_vecnormalize_bytes(venv))
            (staging / NETWORK_FILE).write_bytes(_network_bytes(model, venv, meta))
            (staging / AGENT_FILE).write_text(
                json.dumps(meta.to_dict(), indent=2) + "\n", encoding="utf-8"
            )
            (staging / CONFIG_FILE).write_text(config_text, encoding="utf-8")
            old = None
            if folder.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.old-", dir=folder.parent))
                os.replace(folder, old / "x")
            os.replace(staging, folder)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
    return folder


def save_top_level(run_dir: Path, model: Any, venv: Any, meta: AgentFile) -> None:
    """Write the final agent's four files at the top of a run folder (each atomically).

    Ctrl-C waits for the four files to be written (:func:`agents.io.interrupts_held`).
    """
    with aio.interrupts_held():
        aio.atomic_write_bytes(run_dir / MODEL_FILE, _model_bytes(model))
        aio.atomic_write_bytes(run_dir / VECNORMALIZE_FILE, _vecnormalize_bytes(venv))
        aio.atomic_write_bytes(run_dir / NETWORK_FILE, _network_bytes(model, venv, meta))
        aio.atomic_write_json(run_dir / AGENT_FILE, meta.to_dict())


def checkpoints(run_dir: Path) -> list[tuple[int, Path]]:
    """``(num_timesteps, folder)`` of every complete checkpoint of a run, oldest first."""
    root = Path(run_dir) / CHECKPOINT_DIR
    found = []
    if root.is_dir():
        for p in root.iterdir():
            m = _CKPT_RE.match(p.name)
            if m and (p / MODEL_FILE).is_file() and (p / VECNORMALIZE_FILE).is_file():
                found.append((int(m.group(1)), p))
    return sorted(found)
