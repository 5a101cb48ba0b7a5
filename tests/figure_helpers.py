"""Helpers shared by the figure and report tests: a figure panel's lines and legend."""

from __future__ import annotations


def lines_with_gid(ax, prefix: str) -> list:
    """The panel's lines whose gid starts with ``prefix``."""
    return [ln for ln in ax.get_lines() if (ln.get_gid() or "").startswith(prefix)]


def legend_texts(ax) -> list[str]:
    """The panel's legend entries (the panel must have a legend)."""
    leg = ax.get_legend()
    assert leg is not None, "panel has no legend"
    return [t.get_text() for t in leg.get_texts()]
