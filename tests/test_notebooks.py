"""The notebooks: committed stripped, consumers of the packages only, wired for quick CI runs.

Executing them is nbmake's job (``python -m pytest`` with ``--nbmake``); these checks are static
and cheap.
"""

from __future__ import annotations

import ast
import importlib.util
import os
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = ["01_quickstart.ipynb", "02_reproduce_thesis.ipynb", "03_train_and_compare.ipynb"]
ALLOWED_IMPORTS = {
    "os", "shutil", "tempfile", "warnings", "dataclasses", "pathlib",
    "gymnasium", "numpy", "matplotlib", "IPython", "sympy",
    "two_link_env", "baselines", "agents",
}  # fmt: skip
"""Top-level modules a notebook may import: the project, its plotting stack, sympy as a check."""


def _read(name: str) -> nbformat.NotebookNode:
    return nbformat.read(NOTEBOOK_DIR / name, as_version=4)


def _code(name: str) -> list[str]:
    return [c.source for c in _read(name).cells if c.cell_type == "code"]


def test_the_three_notebooks_exist_and_are_documented() -> None:
    found = sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb"))
    assert found == NOTEBOOKS
    readme = (NOTEBOOK_DIR / "README.md").read_text(encoding="utf-8")
    for name in NOTEBOOKS:
        assert f"`{name}`" in readme


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_valid_and_stripped(name: str) -> None:
    nb = _read(name)
    nbformat.validate(nb)
    assert nb.metadata["kernelspec"]["name"] == "python3"
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        assert cell.outputs == [], f"{name} cell {i} has outputs: strip them (notebooks/README.md)"
        assert cell.execution_count is None, f"{name} cell {i} has an execution count"
        assert "execution" not in cell.metadata, f"{name} cell {i} has execution timings"


QUICK_SWITCH = 'os.environ.get("TWO_LINK_ARM_QUICK", "0") == "1"'
"""How a notebook reads its settings: full by default, small when CI sets the variable."""


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_reads_the_quick_switch_or_says_it_needs_none(name: str) -> None:
    nb = _read(name)
    source = "\n".join(_code(name))
    text = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    if QUICK_SWITCH in source:
        assert "TWO_LINK_ARM_QUICK=1" in text, f"{name} must say what its quick settings change"
    else:
        assert "TWO_LINK_ARM_QUICK" not in source
        assert "ignores `TWO_LINK_ARM_QUICK`" in text, f"{name} must read or disclaim the switch"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_defines_no_physics_or_controller(name: str) -> None:
    for i, source in enumerate(_code(name)):
        tree = ast.parse(source, filename=f"{name}[{i}]")
        for node in ast.walk(tree):
            assert not isinstance(node, ast.ClassDef), f"{name} cell {i} defines a class"
            if isinstance(node, ast.FunctionDef):
                assert node.name not in {"predict", "reset", "_law"}, (
                    f"{name} cell {i} defines {node.name}(): controllers live in baselines/"
                )
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                modules = [node.module or ""]
            else:
                continue
            for module in modules:
                top = module.split(".")[0]
                assert top in ALLOWED_IMPORTS, f"{name} cell {i} imports {module}"
                assert "._" not in module, f"{name} cell {i} imports a private module {module}"


def test_symbolic_check_only_in_the_model_notebook() -> None:
    for name in NOTEBOOKS:
        uses_sympy = "import sympy" in "\n".join(_code(name))
        assert uses_sympy == (name == "02_reproduce_thesis.ipynb")


def _root_conftest():
    spec = importlib.util.spec_from_file_location("root_conftest", ROOT / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_notebook_environment_defaults_to_quick_and_keeps_user_choices() -> None:
    env = _root_conftest().notebook_environment
    quick = env({})
    assert quick["TWO_LINK_ARM_QUICK"] == "1"
    assert quick["PYTHONPATH"] == str(ROOT)
    assert quick["OMP_NUM_THREADS"] == "1"
    assert quick["PYTHONWARNINGS"].split(",")[0] == "error"  # notebook warnings fail CI
    full = env(
        {
            "TWO_LINK_ARM_QUICK": "0",
            "PYTHONPATH": "/elsewhere",
            "OMP_NUM_THREADS": "4",
            "PYTHONWARNINGS": "default",
        }
    )
    assert full["TWO_LINK_ARM_QUICK"] == "0"
    assert full["PYTHONPATH"].split(os.pathsep) == [str(ROOT), "/elsewhere"]
    assert full["OMP_NUM_THREADS"] == "4"
    assert full["PYTHONWARNINGS"] == "default"
