"""The import graph of ``agents`` is its architecture: no circle, no upward arrow, no hidden import.

Read from the source (``ast``), not from ``sys.modules``: an import inside a function, under
``TYPE_CHECKING`` or through ``importlib`` counts as much as one at the top of a module.

* The sub-packages form layers: ``schema`` and ``io`` at the bottom, then ``policy`` (the policy
  runtime), then ``eval``, then ``rl`` and ``thesis``, then ``cli``. A module imports only from
  its own layer or below: nothing in ``eval`` imports ``rl``.
* No circle between modules, and none between sub-packages.
* An import inside a function is one of a heavy, optional library (torch, stable-baselines3,
  Ray, CasADi, Matplotlib, pygame), or of a project module whose import imports one of them,
  or one of the few listed below with the reason for each. The CLI's modules and the policy
  runtime import no heavy library at their top.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "agents"

HEAVY = {"torch", "stable_baselines3", "ray", "casadi", "matplotlib", "pygame", "scipy.stats"}
"""Libraries a module may import inside a function (each is optional or slow to import:
``scipy.stats`` takes about a second, and only the interval estimates use it)."""

OPTIONAL_FEATURES = {
    "pyarrow": "Parquet trajectory files where pyarrow is installed, CSV otherwise",
    "markdown": "the thesis report's HTML where markdown is installed",
    "PIL": "the video extra (its one-line error says what to install)",
    "imageio_ffmpeg": "the video extra (its one-line error says what to install)",
}
"""Libraries probed inside a function because a feature uses them only when installed."""

ENTRY_POINTS = {
    "agents": "import agents stays cheap: agents.load and agents.train are imported on use",
    "agents.cli": "the console script imports the CLI inside main, so a Ctrl-C while the "
    "libraries load exits 130 quietly",
}
"""Modules whose lazy imports of the project are their point (the reason given)."""

DYNAMIC_IMPORTERS = {("agents.eval.video", "_require"): "imports one video library by name"}
"""Functions allowed to call ``importlib.import_module`` with a name not written out."""

LAYERS = {"schema": 0, "io": 0, "policy": 1, "eval": 2, "rl": 3, "thesis": 3, "cli": 4}
"""The sub-packages, by layer: a module imports only from its own layer or below."""


@dataclass(frozen=True)
class Import:
    source: str  # the importing module
    target: str  # the imported module (or package)
    line: int
    in_function: str | None  # the enclosing function's name, None at module level


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(source: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = source.split(".")
    is_package = MODULES[source].name == "__init__.py"
    base = base[: len(base) - node.level + (1 if is_package else 0)]
    return ".".join([*base, *([node.module] if node.module else [])])


def imports_of(source: str) -> Iterator[Import]:
    tree = ast.parse(MODULES[source].read_text(encoding="utf-8"))

    def walk(node: ast.AST, function: str | None) -> Iterator[Import]:
        for child in ast.iter_child_nodes(node):
            inner = function
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                inner = child.name if function is None else function
            elif isinstance(child, ast.Lambda) and function is None:
                inner = "<lambda>"
            if isinstance(child, ast.Import):
                for alias in child.names:
                    yield Import(source, alias.name, child.lineno, function)
            elif isinstance(child, ast.ImportFrom):
                module = _resolve(source, child)
                for alias in child.names:
                    full = f"{module}.{alias.name}"
                    yield Import(
                        source, full if full in MODULES else module, child.lineno, function
                    )
            elif isinstance(child, ast.Call) and _is_import_call(child):
                arg = child.args[0] if child.args else None
                name = arg.value if isinstance(arg, ast.Constant) else "<dynamic>"
                yield Import(source, str(name), child.lineno, function or "<module>")
            yield from walk(child, inner)

    yield from walk(tree, None)


def _is_import_call(call: ast.Call) -> bool:
    f = call.func
    if isinstance(f, ast.Attribute) and f.attr == "import_module":
        return True
    return isinstance(f, ast.Name) and f.id in ("__import__", "import_module")


ALL = [imp for source in MODULES for imp in imports_of(source)]


def _own(target: str) -> str | None:
    """The project module an import reaches (``None``: another distribution's)."""
    while target and target not in MODULES:
        target = target.rpartition(".")[0]
    return target or None


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def _is_heavy(target: str) -> bool:
    return any(target == h or target.startswith(h + ".") for h in HEAVY)


def heavy_modules() -> set[str]:
    """The project modules whose import imports a heavy library (itself or through another)."""
    top = [i for i in ALL if i.in_function is None]
    heavy = {i.source for i in top if _is_heavy(i.target)}
    while True:
        more = {i.source for i in top if _own(i.target) in heavy} - heavy
        if not more:
            return heavy
        heavy |= more


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component with more than one node, or a node importing itself."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in edges.get(v, ()):
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def _edges(level: str) -> dict[str, set[str]]:
    edges: dict[str, set[str]] = defaultdict(set)
    for imp in ALL:
        target = _own(imp.target)
        if target is None or target == imp.source:
            continue
        if level == "module":
            edges[imp.source].add(target)
        else:
            a, b = _layer(imp.source), _layer(target)
            if a and b and a != b:
                edges[a].add(b)
    return edges


def test_the_walk_sees_the_package() -> None:
    """Not vacuous: the modules and the edges the tests below judge are there."""
    assert {"agents.eval.engine", "agents.rl.training", "agents.policy.agent"} <= set(MODULES)
    targets = {(i.source, _own(i.target)) for i in ALL}
    assert ("agents.eval.engine", "agents.eval.policies") in targets
    assert ("agents.rl.training", "agents.rl.experiment") in targets
    assert any(i.in_function for i in ALL)  # the lazy imports of torch are seen
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize("level", ["module", "sub-package"])
def test_no_import_circle(level: str) -> None:
    assert _cycles(_edges(level)) == []


def test_every_import_goes_down_the_layers() -> None:
    upward = []
    for imp in ALL:
        target = _own(imp.target)
        a, b = _layer(imp.source), target and _layer(target)
        if a and b and LAYERS[b] > LAYERS[a]:
            upward.append(f"{imp.source}:{imp.line} imports {target} ({a} -> {b})")
    assert upward == []


def test_nothing_in_eval_imports_rl_even_by_name() -> None:
    found = [
        f"{i.source}:{i.line} {i.target}"
        for i in ALL
        if i.source.startswith(("agents.eval", "agents.policy", "agents.schema"))
        and i.target.startswith("agents.rl")
    ]
    assert found == []


def test_imports_inside_functions_are_for_heavy_libraries_only() -> None:
    heavy = heavy_modules()
    assert {"agents.rl.lean_ppo", "agents.rl.training", "agents.eval.distributed"} <= heavy
    assert not heavy & {"agents.eval.engine", "agents.policy.agent", "agents.cli.app"}
    wrong = []
    for imp in ALL:
        if imp.in_function is None or imp.source in ENTRY_POINTS:
            continue
        top = imp.target.split(".")[0]
        own = _own(imp.target)
        if imp.target == "<dynamic>":
            if (imp.source, imp.in_function) not in DYNAMIC_IMPORTERS:
                wrong.append(f"{imp.source}:{imp.line} import_module(<not written out>)")
        elif own is not None:
            if own not in heavy:
                wrong.append(f"{imp.source}:{imp.line} {imp.target} (imports nothing heavy)")
        elif not _is_heavy(imp.target) and top not in OPTIONAL_FEATURES:
            wrong.append(f"{imp.source}:{imp.line} {imp.target}")
    assert wrong == []
