"""Offscreen pictures of a replay: an animated GIF and a strip of still frames (cf. the paper's
Figs. 9 and 12).

Rendering needs an OpenGL backend without a display: ``MUJOCO_GL=egl`` (works on this project's
machines) or ``osmesa``; it must be set before MuJoCo is first imported, so :func:`make_renderer`
sets ``egl`` only when the variable is unset and MuJoCo is not loaded yet.  Images are written with
Pillow (already installed with matplotlib), so no video encoder is needed.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from unigait.errors import UnigaitError

WIDTH, HEIGHT = 480, 360  # [px]


class RenderError(UnigaitError):
    """Offscreen rendering is not available."""


def select_backend() -> None:
    """Default MUJOCO_GL to egl (call before importing mujoco)."""
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")


def make_renderer(model, width: int = WIDTH, height: int = HEIGHT):
    """A ``mujoco.Renderer`` for ``model``; RenderError naming MUJOCO_GL if no context can be made."""
    select_backend()
    import mujoco

    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # noqa: BLE001  (GL errors come as many types)
        raise RenderError(f"offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} "
                          f"({exc}); try MUJOCO_GL=egl or MUJOCO_GL=osmesa") from None


def write_gif(frames: list[np.ndarray], path: Path, fps: float) -> None:
    """Frames (H, W, 3) uint8 -> animated GIF at ``fps`` frames per second, looping."""
    from PIL import Image

    if not frames:
        raise RenderError(f"{path}: no frames to write")
    images = [Image.fromarray(f).quantize(colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
              for f in frames]
    tmp = path.with_name(f".{path.name}.partial")
    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps),
                   loop=0, optimize=False)
    os.replace(tmp, path)


def write_strip(frames: list[np.ndarray], path: Path, fps: float, n: int = 8, span: float | None = None,
                crop: float = 0.5) -> None:
    """``n`` frames evenly spaced over the first ``span`` seconds (all frames if None), each cropped
    to the middle ``crop`` of its width, side by side with their time printed, as a PNG."""
    from PIL import Image, ImageDraw

    if not frames:
        raise RenderError(f"{path}: no frames to write")
    last = len(frames) - 1 if span is None else min(len(frames) - 1, round(span * fps))
    idx = np.linspace(0, last, n).round().astype(int)
    h, w = frames[0].shape[:2]
    cw = int(w * crop)
    x0 = (w - cw) // 2
    strip = Image.new("RGB", (cw * n, h), "white")
    draw = ImageDraw.Draw(strip)
    for k, i in enumerate(idx):
        strip.paste(Image.fromarray(frames[i][:, x0:x0 + cw]), (k * cw, 0))
        draw.text((k * cw + 6, 6), f"t = {i / fps:.2f} s", fill=(0, 0, 0))
        if k:
            draw.line([(k * cw, 0), (k * cw, h)], fill=(255, 255, 255), width=2)
    tmp = path.with_name(f".{path.name}.partial")
    strip.save(tmp, format="PNG")
    os.replace(tmp, path)
