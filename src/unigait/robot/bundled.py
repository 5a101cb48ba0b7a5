"""Robots that ship with unigait."""

from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).parent / "data"


def bundled_names() -> list[str]:
    return sorted(p.name for p in DATA.iterdir() if (p / f"{p.name}.toml").is_file())


def bundled_spec(name: str) -> Path | None:
    """Spec path of the bundled robot ``name``, or None if there is none by that name."""
    p = DATA / name / f"{name}.toml"
    return p if p.is_file() else None
