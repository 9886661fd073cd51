"""Policies from outside the project, by name: ``module:attr``, ``file.py:attr``, entry points.

A controller of one's own joins every command that takes a policy name (``evaluate``,
``compare``, ``sweep``, ``reproduce --video``, and the library's
:func:`~agents.eval.engine.evaluate` and :func:`~agents.eval.compare.run_compare`):

* ``package.module:Attr`` imports ``package.module`` (installed, or on ``PYTHONPATH``) and takes
  ``Attr`` from it (dots reach nested attributes, ``module:Outer.Inner``);
* ``path/to/file.py:Attr`` loads that file as a module (a relative path from the current
  folder);
* an installed distribution adds names with entry points in the group ``two_link_arm.policies``
  (:data:`ENTRY_POINT_GROUP`); in its ``pyproject.toml``::

      [project.entry-points."two_link_arm.policies"]
      my-pd = "my_package.pd:PD"

  and ``my-pd`` is then a policy name of ``two-link-arm list`` and of every command.

The target is built per scenario by :func:`baselines.build_policy`: a
:class:`baselines.base.Controller` subclass with the env's ``dt``, torque limit and the
scenario's nominal model; another class with ``predict``/``reset`` as ``cls(env, nominal)`` (or
``cls()``); a function as ``factory(env, nominal)``. Its ``predict`` gets a batch of
observations ``(N, 16)`` and returns actions ``(N, 2)`` in [-1, 1] (the engine refuses other
shapes and non-numeric dtypes, naming the policy).

Worker processes (``--workers``) and Ray tasks are sent the name, never the object, and import
the target themselves; a file's path is made absolute first (:func:`portable_name`). Every
failure (no such file or module, an import that raises, a missing attribute, a target that is
no policy) is a :class:`~agents.eval.policy_errors.PolicyError` whose one-line message names
the plug-in as it was given.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import baselines
from agents.eval.policy_errors import PolicyError, UnknownPolicyError
from agents.schema import did_you_mean
from two_link_env.params import ArmParams

ENTRY_POINT_GROUP: Final = "two_link_arm.policies"
"""The entry-point group through which installed distributions add policy names."""

MODULE_PATTERN: Final = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")
"""A dotted module path, or a dotted attribute path."""

FILE_MODULE_PREFIX: Final = "two_link_arm_plugin_"
"""Prefix of the module name a plug-in file is loaded under (``sys.modules``)."""


@dataclass(frozen=True)
class PluginReference:
    """A parsed ``module:attr`` or ``file.py:attr``.

    Attributes:
        text: The reference as given.
        attr: The attribute path inside the module.
        module: The dotted module path (``None`` for a file).
        path: The file (``None`` for a module).
    """

    text: str
    attr: str
    module: str | None = None
    path: Path | None = None

    @property
    def source(self) -> str:
        """The module or the file, as given."""
        return self.module if self.module is not None else str(self.path)


def is_reference(name: str) -> bool:
    """Whether ``name`` has the form of a plug-in reference (``something:attr``)."""
    return ":" in name


def parse_reference(text: str) -> PluginReference:
    """Split ``module.path:attr`` or ``path/to/file.py:attr`` (the last ``:`` separates).

    Raises:
        UnknownPolicyError: If either side is malformed.
    """
    source, _, attr = text.rpartition(":")
    if not source or not MODULE_PATTERN.fullmatch(attr):
        raise UnknownPolicyError(
            f"policy {text!r}: a plug-in is named module.path:attr or path/to/file.py:attr, "
            f"with attr a Python name (got {attr!r})"
        )
    if source.endswith(".py") or "/" in source or "\\" in source:
        return PluginReference(text, attr, path=Path(source))
    if not MODULE_PATTERN.fullmatch(source):
        raise UnknownPolicyError(
            f"policy {text!r}: {source!r} is neither a module path (package.module) nor a .py file"
        )
    return PluginReference(text, attr, module=source)


def portable_name(text: str) -> str:
    """``text`` as sent to other processes: a plug-in file's path made absolute."""
    ref = parse_reference(text)
    if ref.path is None:
        return text
    return f"{ref.path.resolve()}:{ref.attr}"


def _file_module(ref: PluginReference, given: Path) -> Any:
    """The module of the plug-in file ``given``, loaded once per process (``sys.modules``)."""
    path = given.resolve()
    if not path.is_file():
        raise UnknownPolicyError(f"policy {ref.text!r}: no such file {str(given)!r}")
    if path.suffix != ".py":
        raise UnknownPolicyError(f"policy {ref.text!r}: {str(given)!r} is not a .py file")
    stem = re.sub(r"\W", "_", path.stem)
    digest = hashlib.sha1(str(path).encode(), usedforsecurity=False).hexdigest()[:10]
    name = f"{FILE_MODULE_PREFIX}{stem}_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise UnknownPolicyError(f"policy {ref.text!r}: cannot load {str(given)!r}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look their module up there
    try:
        spec.loader.exec_module(module)
    except BaseException as exc:
        del sys.modules[name]
        if not isinstance(exc, Exception):
            raise
        raise PolicyError(
            f"policy {ref.text!r}: importing {str(given)!r} failed: {_describe(exc)}"
        ) from exc
    return module


def _import_module(ref: PluginReference, module: str) -> Any:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (module + ".").startswith(exc.name + "."):
            raise UnknownPolicyError(
                f"policy {ref.text!r}: no module named {module!r} (install it or put it on "
                "PYTHONPATH; a file is named as path/to/file.py:attr)"
            ) from exc
        raise PolicyError(
            f"policy {ref.text!r}: importing {module!r} failed: {_describe(exc)}"
        ) from exc
    except Exception as exc:
        raise PolicyError(
            f"policy {ref.text!r}: importing {module!r} failed: {_describe(exc)}"
        ) from exc


def _describe(exc: BaseException) -> str:
    if isinstance(exc, SyntaxError):
        return f"SyntaxError: {exc.msg} (line {exc.lineno})"
    return f"{type(exc).__name__}: {exc}"


def load_reference(text: str) -> Any:
    """Import the target of ``module:attr`` or ``file.py:attr`` and check that it is callable.

    Returns:
        The class or function named.

    Raises:
        PolicyError: If the module or file cannot be imported, lacks the attribute, or the
            attribute is neither a class nor a function (an
            :class:`~agents.eval.policy_errors.UnknownPolicyError` when it does not exist).
    """
    ref = parse_reference(text)
    if ref.module is not None:
        module = _import_module(ref, ref.module)
    else:
        module = _file_module(ref, Path(ref.source))
    target: Any = module
    for part in ref.attr.split("."):
        if not hasattr(target, part):
            names = [n for n in dir(target) if not n.startswith("_")]
            raise UnknownPolicyError(
                f"policy {text!r}: {ref.source} has no attribute {part!r}"
                f"{did_you_mean(part, names)}"
            )
        target = getattr(target, part)
    check_target(text, target)
    return target


def check_target(name: str, target: Any) -> None:
    """Refuse a target that cannot build a policy (a class without ``predict``/``reset``...).

    Raises:
        PolicyError: Naming ``name``.
    """
    if isinstance(target, type):
        missing = [m for m in ("predict", "reset") if not callable(getattr(target, m, None))]
        if missing:
            raise PolicyError(
                f"policy {name!r}: class {target.__name__} has no {' or '.join(missing)}() "
                "method (a policy has predict(observation, state, episode_start, "
                "deterministic) and reset())"
            )
        return
    if not callable(target):
        raise PolicyError(
            f"policy {name!r}: {type(target).__name__} is neither a class with predict()/reset() "
            "nor a factory(env, nominal)"
        )


def build_plugin(name: str, target: Any, env: Any, nominal: ArmParams | None) -> Any:
    """Build the policy of the plug-in ``name`` (its loaded ``target``) for ``env``.

    Raises:
        PolicyError: If building fails or what was built is not a policy (the message names
            ``name`` and says why).
    """
    model = env.unwrapped.config.params if nominal is None else nominal
    try:
        return baselines.build_policy(target, env, model)
    except Exception as exc:
        raise PolicyError(f"policy {name!r}: building it failed: {_describe(exc)}") from exc


def entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    """The policy names that installed distributions add (group :data:`ENTRY_POINT_GROUP`).

    Where two distributions give the same name, the first found is kept.
    """
    found: dict[str, importlib.metadata.EntryPoint] = {}
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, ep)
    return found


def load_entry_point(name: str, ep: importlib.metadata.EntryPoint) -> Any:
    """The target of the entry point ``ep`` (policy ``name``), checked like a reference.

    Raises:
        PolicyError: If it cannot be loaded or is not a policy factory.
    """
    where = f"entry point {ep.value!r}" + (f" of {ep.dist.name}" if ep.dist is not None else "")
    try:
        target = ep.load()
    except Exception as exc:
        raise PolicyError(f"policy {name!r}: loading its {where} failed: {_describe(exc)}") from exc
    check_target(name, target)
    return target


__all__ = [
    "ENTRY_POINT_GROUP",
    "PluginReference",
    "build_plugin",
    "check_target",
    "entry_points",
    "is_reference",
    "load_entry_point",
    "load_reference",
    "parse_reference",
    "portable_name",
]
