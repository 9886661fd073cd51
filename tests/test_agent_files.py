"""Agent folders are data: loading, evaluating or comparing an agent runs none of its code.

An agent is read from ``agent.json`` and ``policy.npz`` alone. The pickles of a
stable-baselines3 folder (``model.zip``, ``vecnormalize.pkl``) are read only when the user
says ``--trust-pickle`` (``trust_pickle=True``): a planted pickle that would write a file when
loaded writes nothing through any command without the flag, and writes it with the flag (so
the test could fail). Every way a file the runtime reads can be damaged, or be something other
than its name says, is a one-line error naming the file, exit status 2.
"""

from __future__ import annotations

import base64
import builtins
import io
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

import agents
from agents.cli import app as cli
from agents.policy.shipped import SHIPPED_AGENTS

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "shipped" / "ppo"


class Plant:
    """Unpickled, it writes ``marker``: what a hostile pickle could do instead."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "this ran"))


def planted_folder(folder: Path, markers: Path) -> tuple[Path, Path]:
    """A folder from before ``policy.npz`` whose two pickles each write a marker when read."""
    shutil.copytree(SHIPPED, folder)
    (folder / "policy.npz").unlink()
    by_model, by_stats = markers / "model-ran", markers / "stats-ran"
    (folder / "vecnormalize.pkl").write_bytes(pickle.dumps(Plant(by_stats)))
    with zipfile.ZipFile(SHIPPED / "model.zip") as z:
        entries = {name: z.read(name) for name in z.namelist()}
    data = json.loads(entries["data"])
    payload = base64.b64encode(pickle.dumps(Plant(by_model))).decode()
    data["observation_space"] = {":type:": "<class 'object'>", ":serialized:": payload}
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(folder / "model.zip", "w") as z:
        for name, content in entries.items():
            z.writestr(name, content)
    return by_model, by_stats


def one_line_error(capsys, argv: list[str]) -> str:
    capsys.readouterr()
    code = cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    return err


def commands(policy: str, tmp_path: Path, scenario: str) -> list[list[str]]:
    """Every command that evaluates an agent, on a tiny scenario."""
    evaluate = ["evaluate", "--policy", policy, "--scenario", scenario]
    compare = ["compare", "--policies", "pid", policy, "--scenarios", scenario, "--no-figures"]
    sweep = ["sweep", "--policies", policy, "--scenario", scenario, "--mass-scales", "1"]
    return [
        [*evaluate, "--out", str(tmp_path / "e")],
        [*compare, "--no-equal-actuators", "--out", str(tmp_path / "c")],
        [*sweep, "--amplitudes", "0", "--no-figures", "--out", str(tmp_path / "s")],
    ]


# --------------------------------------------------------------------------- no code runs


def test_a_planted_pickle_runs_nowhere_without_the_flag(tmp_path, capsys, tiny):
    folder = tmp_path / "agent"
    by_model, by_stats = planted_folder(folder, tmp_path)
    with pytest.raises(FileNotFoundError, match=r"no policy\.npz.*export-policy"):
        agents.load(folder)
    with pytest.raises(FileNotFoundError, match=r"no policy\.npz"):
        agents.load(folder / "model.zip")
    for argv in commands(f"ppo:{folder}", tmp_path, tiny):
        err = one_line_error(capsys, [*argv, "--no-progress", "-q"])
        assert "policy.npz" in err
        assert f"export-policy {folder} --trust-pickle" in err
    err = one_line_error(capsys, ["export-policy", str(folder)])
    assert "--trust-pickle" in err
    assert not by_model.exists()
    assert not by_stats.exists()
    assert not any((tmp_path / name).exists() for name in ("e", "c", "s"))
    # the flag is what lets them run: the test would see it
    err = one_line_error(
        capsys,
        [*commands(f"ppo:{folder}", tmp_path, tiny)[0], "--trust-pickle", "--no-progress"],
    )
    assert "model.zip" in err
    assert by_model.read_text() == "this ran"
    by_model.unlink()
    shutil.copy(SHIPPED / "model.zip", folder / "model.zip")  # a real model, planted statistics
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl"):
        agents.load(folder, trust_pickle=True)
    assert by_stats.read_text() == "this ran"


def test_loading_an_agent_opens_its_agent_json_and_policy_npz_only(tmp_path, monkeypatch):
    folder = tmp_path / "agent"
    folder.mkdir()
    for name in ("agent.json", "policy.npz"):  # nothing else is needed
        shutil.copy(SHIPPED / name, folder / name)
    opened: list[str] = []
    real_open = io.open

    def recording_open(file, *args, **kwargs):
        opened.append(os.fspath(file) if isinstance(file, str | os.PathLike) else repr(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", recording_open)
    monkeypatch.setattr(io, "open", recording_open)
    agent = agents.load(folder)
    monkeypatch.undo()
    inside = sorted({Path(p).name for p in opened if Path(p).parent == folder})
    assert inside == ["agent.json", "policy.npz"]
    shipped = agents.load("ppo")
    obs = np.random.default_rng(0).normal(size=(20, 16)).astype(np.float32)
    assert np.array_equal(agent.predict(obs)[0], shipped.predict(obs)[0])


@pytest.mark.parametrize("name", list(SHIPPED_AGENTS))
def test_every_shipped_agent_has_its_policy_file(name):
    folder = ROOT / "agents" / "shipped" / name
    assert (folder / "policy.npz").is_file()
    assert agents.load(name).meta.env_id == "TwoLinkArm-v0"


# --------------------------------------------------------------------------- damaged files


def _npz(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


def _shipped_arrays() -> dict[str, np.ndarray]:
    with np.load(SHIPPED / "policy.npz", allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _changed(**changes) -> bytes:
    arrays = _shipped_arrays()
    for key, value in changes.items():
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value
    return _npz(**arrays)


def _fifo(path: Path) -> None:
    os.mkfifo(path)


def _folder(path: Path) -> None:
    path.mkdir()


def _device(path: Path) -> None:
    path.symlink_to("/dev/zero")


SHIPPED_NPZ = (SHIPPED / "policy.npz").read_bytes()
SHIPPED_JSON = (SHIPPED / "agent.json").read_bytes()
GOOD_META = json.loads(SHIPPED_JSON)

DAMAGED = {
    "policy.npz": {
        "truncated": SHIPPED_NPZ[: len(SHIPPED_NPZ) // 2],
        "empty": b"",
        "garbage": b"\x93NUMPY not really" * 10,
        "a pickle": pickle.dumps({"weight_0": np.zeros((2, 2))}),
        "one .npy array": _npy(np.zeros((64, 22))),
        "an object array": _npz(format=np.array([{"a": 1}], dtype=object)),
        "a missing layer": _changed(bias_1=None),
        "text weights": _changed(weight_0=np.array([["a", "b"]])),
        "non-finite weights": _changed(
            weight_0=np.full_like(_shipped_arrays()["weight_0"], np.nan)
        ),
        "a negative variance": _changed(obs_var=-_shipped_arrays()["obs_var"]),
        "statistics of another shape": _changed(obs_mean=np.zeros(3), obs_var=np.ones(3)),
        "absurd layers": _changed(n_layers=np.array(10**9)),
        "another layout": _changed(format=np.array(7)),
        "another network": _npz(
            format=np.array(1),
            activation=np.array("tanh"),
            n_layers=np.array(1),
            weight_0=np.zeros((2, 5), np.float32),
            bias_0=np.zeros(2, np.float32),
        ),
        "a folder": _folder,
        "a pipe": _fifo,
        "a device": _device,
    },
    "agent.json": {
        "truncated": SHIPPED_JSON[: len(SHIPPED_JSON) // 2],
        "empty": b"",
        "not UTF-8": b"\xff\xfe\x00garbage",
        "a list": b"[1, 2, 3]",
        "an unknown key": json.dumps({**GOOD_META, "extra": 1}).encode(),
        "another env": json.dumps({**GOOD_META, "env_id": "Pendulum-v1"}).encode(),
        "a bad action scale": json.dumps({**GOOD_META, "action_scale": -1}).encode(),
        "a folder": _folder,
        "a pipe": _fifo,
    },
}
"""For each file the runtime reads, ways it can be damaged: bytes written into it, or a
function that puts something else in its place."""

CASES = [(file, how) for file, ways in DAMAGED.items() for how in ways]


@pytest.mark.parametrize(("file", "how"), CASES, ids=[f"{f}: {h}" for f, h in CASES])
def test_a_damaged_agent_file_is_one_line_naming_it(tmp_path, capsys, tiny, file, how):
    folder = tmp_path / "agent"
    folder.mkdir()
    for name in ("agent.json", "policy.npz"):
        shutil.copy(SHIPPED / name, folder / name)
    target = folder / file
    target.unlink()
    damage = DAMAGED[file][how]
    if callable(damage):
        damage(target)
    else:
        target.write_bytes(damage)
    with pytest.raises((ValueError, FileNotFoundError), match=file.replace(".", r"\.")):
        agents.load(folder)
    argv = commands(f"ppo:{folder}", tmp_path, tiny)[0]
    err = one_line_error(capsys, [*argv, "--no-progress"])
    assert file in err
    assert not (tmp_path / "e").exists()


PICKLED = {
    "model.zip": {"truncated": lambda b: b[: len(b) // 3], "garbage": lambda b: b"PK\x03\x04junk"},
    "vecnormalize.pkl": {"truncated": lambda b: b[: len(b) // 2], "garbage": lambda b: b"\x80junk"},
}


@pytest.mark.parametrize(
    ("file", "how"), [(f, h) for f, ways in PICKLED.items() for h in ways], ids=str
)
def test_a_damaged_pickle_read_on_trust_is_one_line_naming_it(tmp_path, capsys, tiny, file, how):
    folder = tmp_path / "agent"
    shutil.copytree(SHIPPED, folder)
    (folder / "policy.npz").unlink()
    (folder / file).write_bytes(PICKLED[file][how]((SHIPPED / file).read_bytes()))
    argv = commands(f"ppo:{folder}", tmp_path, tiny)[0]
    err = one_line_error(capsys, [*argv, "--trust-pickle", "--no-progress"])
    assert file in err
    assert not (tmp_path / "e").exists()


def test_an_old_folder_evaluates_with_the_flag_and_after_its_export(tmp_path, capsys, tiny):
    folder = tmp_path / "agent"
    shutil.copytree(SHIPPED, folder)
    (folder / "policy.npz").unlink()
    base = commands(f"ppo:{folder}", tmp_path, tiny)[0][:-2]
    assert cli.main([*base, "--trust-pickle", "--out", str(tmp_path / "a"), "-q"]) == 0
    assert cli.main(["export-policy", str(folder), "--trust-pickle", "-q"]) == 0
    assert (folder / "policy.npz").read_bytes() == SHIPPED_NPZ
    err = one_line_error(capsys, ["export-policy", str(folder), "--trust-pickle"])
    assert "--force" in err  # nothing is overwritten without it
    assert cli.main([*base, "--out", str(tmp_path / "b"), "-q", "--no-progress"]) == 0
    metrics = [(tmp_path / d / "metrics.csv").read_bytes() for d in ("a", "b")]
    assert metrics[0] == metrics[1]
