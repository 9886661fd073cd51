"""MkDocs hook: the docstrings' Sphinx roles become cross-references.

The packages' docstrings are Google style but name other objects with Sphinx roles
(``:func:`~two_link_env.actions.action_to_torque```). Markdown renders such a role as the role
name followed by inline code; this hook turns that pair into an optional mkdocs-autorefs
reference, which links to the object's API entry where the site documents it and stays plain
code (no warning) where it does not. A leading ``~`` shows only the last name, and
``:role:`title <target>``` shows ``title``, as in Sphinx (``docs/griffe_roles.py`` writes that
form for targets relative to their docstring).
"""

from __future__ import annotations

import re
from typing import Any

ROLE = re.compile(
    r":(?:py:)?(?:func|class|meth|mod|data|attr|exc|obj|const):<code>"
    r"(?:(?P<title>[^<&]+?) &lt;(?P<explicit>[A-Za-z_][\w.]*)&gt;"
    r"|(?P<short>~)?(?P<target>[A-Za-z_][\w.]*)(?P<call>\(\))?)</code>"
)


def _reference(match: re.Match[str]) -> str:
    if match["explicit"]:
        target, title = match["explicit"], match["title"]
    else:
        target = match["target"]
        title = target.rsplit(".", 1)[-1] if match["short"] else target
        title += match["call"] or ""
    return f'<autoref identifier="{target}" optional><code>{title}</code></autoref>'


def on_page_content(html: str, **kwargs: Any) -> str:
    """Replace every rendered ``:role:`target``` in a page with an optional cross-reference."""
    return ROLE.sub(_reference, html)
