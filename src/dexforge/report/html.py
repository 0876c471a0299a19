"""A small, dependency-free HTML report: sections of text, tables, images, videos and links."""

from __future__ import annotations

import html
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dexforge.utils.io import atomic_write_text


@dataclass
class Section:
    """One block of the report. Paths are made relative to the report file."""

    title: str
    text: str = ""
    images: list[str | os.PathLike] = field(default_factory=list)
    videos: list[str | os.PathLike] = field(default_factory=list)
    table: list[dict[str, Any]] | None = None
    links: list[str | os.PathLike] = field(default_factory=list)


_CSS = """
body{font-family:system-ui,sans-serif;margin:2em;max-width:1200px;color:#222}
h1{font-size:1.6em}h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}
img,video{max-width:32%;margin:0.3%;border:1px solid #ccc;vertical-align:top}
table{border-collapse:collapse;margin:0.6em 0}td,th{border:1px solid #ccc;padding:3px 8px;font-size:0.9em}
pre{background:#f6f6f6;padding:0.6em;overflow-x:auto}
"""


def _rel(p: str | os.PathLike, base: Path) -> str:
    p = Path(p)
    try:
        return os.path.relpath(p.resolve(), base.resolve())
    except ValueError:  # pragma: no cover - different drives
        return str(p)


def write_report(path: str | os.PathLike, title: str, sections: list[Section], summary: dict | None = None) -> Path:
    """Write ``path`` (usually ``<run>/report.html``) atomically and return it."""
    path = Path(path)
    base = path.parent
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
             f"<style>{_CSS}</style></head><body><h1>{html.escape(title)}</h1>"]
    if summary:
        parts.append(_table([summary]))
    for s in sections:
        parts.append(f"<h2>{html.escape(s.title)}</h2>")
        if s.text:
            parts.append(f"<pre>{html.escape(s.text)}</pre>")
        if s.table:
            parts.append(_table(s.table))
        for img in s.images:
            r = html.escape(_rel(img, base))
            parts.append(f"<a href='{r}'><img src='{r}' alt='{r}'></a>")
        for vid in s.videos:
            r = html.escape(_rel(vid, base))
            if r.endswith(".gif"):
                parts.append(f"<img src='{r}' alt='{r}'>")
            else:
                parts.append(f"<video src='{r}' controls loop muted></video>")
        if s.links:
            parts.append("<ul>" + "".join(
                f"<li><a href='{html.escape(_rel(x, base))}'>{html.escape(_rel(x, base))}</a></li>" for x in s.links
            ) + "</ul>")
    parts.append("</body></html>")
    return atomic_write_text(path, "\n".join(parts))


def _table(rows: list[dict[str, Any]]) -> str:
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_fmt(r.get(c, '')))}</td>" for c in cols) + "</tr>" for r in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
