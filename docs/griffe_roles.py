"""Griffe extension: qualify the targets of the docstrings' Sphinx roles.

A docstring writes ``:func:`available``` for a name in its own scope; the site's cross-references
need the full path. After a package is loaded, every role whose target resolves in the scope of
its docstring's object (Python's name lookup, as griffe does it) is rewritten to Sphinx's
explicit form ``:func:`available <baselines.factory.available>```, which ``docs/hooks.py``
turns into a link. Targets that do not resolve are left as they are.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(
    r"(?P<role>:(?:py:)?(?:func|class|meth|mod|data|attr|exc|obj|const):)"
    r"`(?P<short>~)?(?P<target>[A-Za-z_][\w.]*)(?P<call>\(\))?`"
)


def _qualify(obj: griffe.Object, match: re.Match[str]) -> str:
    target = match["target"]
    head, _, rest = target.partition(".")
    try:
        path = obj.resolve(head)
    except (griffe.NameResolutionError, AttributeError):
        return match[0]
    full = f"{path}.{rest}" if rest else path
    if full == target:
        return match[0]
    shown = target.rsplit(".", 1)[-1] if match["short"] else target
    return f"{match['role']}`{shown}{match['call'] or ''} <{full}>`"


def _walk(obj: griffe.Object) -> None:
    if obj.docstring is not None:
        obj.docstring.value = ROLE.sub(lambda m: _qualify(obj, m), obj.docstring.value)
    for member in obj.members.values():
        if not member.is_alias and member.parent is obj:
            _walk(member)


class QualifyRoleTargets(griffe.Extension):
    """Rewrite relative role targets to full paths once the whole package is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        """Walk every object of ``pkg`` that is not an alias."""
        _walk(pkg)
