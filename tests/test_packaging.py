"""A real wheel install works in a fresh interpreter, outside the source tree."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

DONE_WHEN = (
    "import gymnasium as gym; e = gym.make('two_link_env:TwoLinkArm-v0'); e.reset(seed=0); "
    "print(e.step(e.action_space.sample())[1])"
)


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build the wheel and install it, without dependencies, into a new venv.

    The new venv sees the test interpreter's third-party packages through a plain ``.pth`` line
    (so no download is needed), which does not execute the editable-install hook: the project
    itself is importable only from the wheel.
    """
    tmp = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp / "dist"), str(ROOT)],
        check=True,
    )  # fmt: skip
    (whl,) = (tmp / "dist").glob("two_link_arm-*.whl")
    names = zipfile.ZipFile(whl).namelist()
    for pkg in ("two_link_env/__init__.py", "baselines/__init__.py", "agents/__init__.py"):
        assert pkg in names
    assert "two_link_env/py.typed" in names
    assert "agents/configs/zoo/ppo.yml" in names  # python -m rl_zoo3.train --conf-file
    assert not any(n.startswith("tests/") for n in names)
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()  # fmt: skip
    Path(site, "parent_site.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q", str(whl)],
        check=True,
    )
    return env_dir


def run_fresh(env_dir: Path, code: str, cwd: Path) -> str:
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    proc = subprocess.run(
        [str(env_dir / "bin" / "python"), "-c", code],
        cwd=cwd, capture_output=True, text=True, env=clean, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


@pytest.mark.slow
def test_wheel_install_registers_the_env(wheel_venv: Path, tmp_path: Path) -> None:
    out = run_fresh(wheel_venv, DONE_WHEN, tmp_path)
    float(out.strip().splitlines()[-1])
    where = run_fresh(
        wheel_venv,
        "import two_link_env, gymnasium as gym; gym.make('TwoLinkArm-v0').reset(seed=0); "
        "print(two_link_env.__file__)",
        tmp_path,
    )
    assert str(wheel_venv) in where
    assert str(ROOT) not in where


@pytest.mark.slow
def test_console_script_is_installed(wheel_venv: Path, tmp_path: Path) -> None:
    script = wheel_venv / "bin" / "two-link-arm"
    proc = subprocess.run([str(script), "--help"], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "compare" in proc.stdout


@pytest.mark.slow
def test_import_registers_and_imports_nothing_heavy() -> None:
    """Importing the packages pulls in no ML, plotting or rendering library.

    (PyYAML and SciPy may be loaded: Numba's own start-up imports them when installed.)
    """
    code = (
        "import sys, gymnasium as gym, two_link_env, baselines, agents\n"
        "assert 'TwoLinkArm-v0' in gym.registry\n"
        "heavy = [m for m in ('torch', 'stable_baselines3', 'matplotlib', 'pygame', 'tqdm') "
        "if m in sys.modules]\n"
        "print(heavy)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert proc.stdout.strip() == "[]"
