"""A Markdown report as one self-contained HTML file: its PNG figures embedded as data URIs.

The file opens anywhere, mailed or moved, without the ``figures/`` folder beside it. Needs the
``markdown`` package (the ``cli`` extra); :func:`standalone_html` returns ``None`` without it.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path
from typing import Final

STYLE: Final = (
    "body{font-family:system-ui,sans-serif;max-width:1250px;margin:auto;padding:1em 2em;"
    "line-height:1.45;color:#222}"
    "table{border-collapse:collapse;font-size:85%;margin:0.6em 0}"
    "td,th{border:1px solid #ccc;padding:2px 6px;white-space:nowrap}"
    "th{background:#f3f3f3}tr:nth-child(even) td{background:#fafafa}"
    "img{max-width:100%;border:1px solid #eee}"
    "code{font-size:92%}"
    ".scroll{overflow-x:auto}"
)


def standalone_html(markdown_text: str, folder: Path, title: str) -> str | None:
    """``markdown_text`` as HTML, every ``![...](relative.png)`` read from ``folder`` and embedded.

    Wide tables scroll sideways instead of stretching the page. A figure that is not in
    ``folder`` stays a link.

    Returns:
        The HTML document, or ``None`` if the ``markdown`` package is not installed.
    """
    try:
        import markdown
    except ModuleNotFoundError:
        return None
    body = markdown.markdown(markdown_text, extensions=["tables"])
    body = body.replace("<table>", "<div class='scroll'><table>").replace(
        "</table>", "</table></div>"
    )

    def embed(match: re.Match[str]) -> str:
        source = match.group(2)
        path = folder / source
        if source.startswith(("http:", "https:", "data:")) or not path.is_file():
            return match.group(0)
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f"{match.group(1)}data:image/png;base64,{data}{match.group(3)}"

    body = re.sub(r'(<img[^>]*?src=")([^"]+\.png)(")', embed, body)
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{STYLE}</style></head><body>{body}</body></html>\n"
    )


__all__ = ["standalone_html"]
