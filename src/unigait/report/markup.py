"""Small HTML helpers of the report page: escaping, numbers, tables, embedded images, captions."""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Callable, Sequence
from typing import Any

from unigait.report.decor import DPI


def esc(x: Any) -> str:
    """``x`` as text, HTML-escaped (quotes too)."""
    return html.escape(str(x), quote=True)


def num(v: Any, fmt: str = ".4g") -> str:
    """A number formatted with ``fmt``; anything else (None, a bool, text) escaped as text."""
    if isinstance(v, bool) or v is None:
        return esc(v)
    if isinstance(v, (int, float)):
        return format(v, fmt)
    return esc(v)


def table(head: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "", row_cls: Sequence[str] = ()) -> str:
    """An HTML table; cells are trusted HTML (escape before)."""
    out = [f'<table class="{cls}"><thead><tr>' + "".join(f"<th>{h}</th>" for h in head) + "</tr></thead><tbody>"]
    for i, r in enumerate(rows):
        rc = f' class="{row_cls[i]}"' if i < len(row_cls) and row_cls[i] else ""
        out.append(f"<tr{rc}>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def figure_png(fig) -> bytes:
    """PNG bytes of a matplotlib figure at the figures' dpi, cropped to its content."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    return buf.getvalue()


def img(data: bytes, mime: str, alt: str, gid: str) -> str:
    """An <img> with ``data`` embedded as a base64 data URL (the page stays self-contained)."""
    b64 = base64.b64encode(data).decode("ascii")
    return f'<img id="{esc(gid)}" src="data:{mime};base64,{b64}" alt="{esc(alt)}">'


def caption(fn: Callable) -> str:
    """The first paragraph of a figure function's docstring, on one line."""
    doc = (fn.__doc__ or "").strip().split("\n\n")[0]
    return " ".join(doc.split())


def figure_block(fig_fn: Callable, fig, gid: str, alt: str) -> str:
    """<figure> of a matplotlib figure (PNG, embedded) captioned by its function's docstring."""
    return f'<figure>{img(figure_png(fig), "image/png", alt, gid)}<figcaption>{esc(caption(fig_fn))}</figcaption></figure>'


__all__ = ["caption", "esc", "figure_block", "figure_png", "img", "num", "table"]
