"""An animated GIF of the 3D robot, drawn from the same scene as the HTML viewer.

Rendering uses matplotlib's 3D axes (one depth-sorted ``Poly3DCollection`` of every visual face)
and its ``PillowWriter``; Pillow is a dependency of matplotlib, but if it is missing
``pillow_available()`` says so and the report leaves the animation out with a note.

    gif_bytes = animate([build_scene(plan)], [(0.0, 0.0)])
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: GIF frame rate [1/s] (of motion time: the GIF plays in real time).
GIF_FPS = 20.0
GIF_SIZE = (6.4, 4.2)  # [in]
GIF_DPI = 90
LIGHT = np.array([0.35, -0.5, 0.8]) / np.linalg.norm([0.35, -0.5, 0.8])
SIDE_RGB = {"left": (0.12, 0.47, 0.71), "right": (0.84, 0.15, 0.16)}


def pillow_available() -> bool:
    """True when Pillow (matplotlib's PillowWriter backend) can be imported."""
    try:
        import PIL  # noqa: F401
    except ImportError:
        return False
    return True


def _unit_faces(kind: str, size: Sequence[float]) -> list[np.ndarray]:
    """Faces (each (k, 3) vertices [m]) of a primitive in its own frame."""
    if kind == "box":
        sx, sy, sz = (0.5 * s for s in size)
        v = np.array([[x, y, z] for z in (-sz, sz) for y in (-sy, sy) for x in (-sx, sx)])
        idx = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
        return [v[i] for i in idx]
    n = 12
    a = 2 * np.pi * np.arange(n) / n
    if kind == "cylinder":
        r, h = size
        ring = np.column_stack([r * np.cos(a), r * np.sin(a)])
        bot = np.column_stack([ring, np.full(n, -h / 2)])
        top = np.column_stack([ring, np.full(n, h / 2)])
        sides = [np.array([bot[i], bot[(i + 1) % n], top[(i + 1) % n], top[i]]) for i in range(n)]
        return sides + [bot[::-1], top]
    r = size[0]  # sphere: an octahedron-like low-poly ball is enough at GIF size
    rings = [r * np.column_stack([np.sin(th) * np.cos(a), np.sin(th) * np.sin(a), np.full(n, np.cos(th))])
             for th in np.linspace(0, np.pi, 6)]
    return [np.array([rings[k][i], rings[k + 1][i], rings[k + 1][(i + 1) % n], rings[k][(i + 1) % n]])
            for k in range(5) for i in range(n)]


def _local_faces(scene: dict[str, Any]) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """(body index, faces (F, k, 3) in the link frame, outward normals (F, 3), rgb) per shape."""
    out = []
    for s in scene["shapes"]:
        R, p = np.array(s["R"], float), np.array(s["p"], float)
        faces = [f @ R.T + p for f in _unit_faces(s["kind"], s["size"])]
        groups: dict[int, list[np.ndarray]] = {}
        for f in faces:
            groups.setdefault(len(f), []).append(f)
        for arr in (np.array(g) for g in groups.values()):
            n = np.cross(arr[:, 1] - arr[:, 0], arr[:, 2] - arr[:, 0])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
            outward = np.einsum("ij,ij->i", n, arr.mean(axis=1) - p)
            n[outward < 0] *= -1
            out.append((s["body"], arr, n, np.array(s["rgb"], float)))
    return out


def animate(scenes: Sequence[dict[str, Any]], offsets: Sequence[Sequence[float]], fps: float = GIF_FPS,
            elev: float = 15.0, azim: float = -40.0) -> bytes:
    """GIF bytes of every scene (``unigait.report.scene.build_scene``) moving in real time at
    ``fps`` frames per second, scene k shifted by offsets[k] = (dx, dy) [m].  Camera: ``elev``,
    ``azim`` [deg] (matplotlib's convention).  Raises RuntimeError if Pillow is missing."""
    if not pillow_available():
        raise RuntimeError("Pillow is not installed: no GIF writer")
    from matplotlib.animation import PillowWriter
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = Figure(figsize=GIF_SIZE, dpi=GIF_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    fig.subplots_adjust(0, 0, 1, 1)
    T = max(s["t"][-1] - s["t"][0] for s in scenes)
    ticks = np.arange(int(np.floor(T * fps + 1e-9)) + 1) / fps
    local = [_local_faces(s) for s in scenes]
    ext = np.array([[s["extent"][0] + o[0], s["extent"][1] + o[0], s["extent"][2] + o[1], s["extent"][3] + o[1],
                     s["extent"][4]] for s, o in zip(scenes, offsets)])
    lo = np.array([ext[:, 0].min(), ext[:, 2].min(), 0.0]) - 0.05
    hi = np.array([ext[:, 1].max(), ext[:, 3].max(), ext[:, 4].max()]) + 0.05
    span = hi - lo  # equal scale on all axes: the box takes the data's proportions
    writer = PillowWriter(fps=fps)
    fd, tmp = tempfile.mkstemp(suffix=".gif")
    os.close(fd)
    try:
        with writer.saving(fig, tmp, dpi=GIF_DPI):
            for tk in ticks:
                ax.cla()
                polys, colors = [], []
                labels = []
                for s, o, lf in zip(scenes, offsets, local):
                    times = np.asarray(s["t"]) - s["t"][0]
                    f = int(np.searchsorted(times, min(tk, times[-1]) + 1e-9) - 1)
                    f = max(f, 0)
                    pose = np.asarray(s["poses"][f], float)
                    off = np.array([o[0], o[1], 0.0])
                    for b, faces, normals, rgb in lf:
                        R, p = pose[b, 3:].reshape(3, 3), pose[b, :3] + off
                        wf = faces @ R.T + p
                        shade = 0.35 + 0.65 * np.clip((normals @ R.T) @ LIGHT, 0, 1)
                        polys += list(wf)
                        colors += list(np.clip(rgb[None, :] * shade[:, None], 0, 1))
                    for fh in s["footholds"]:
                        c = np.array(fh["corners"], float) + off[:2]
                        ax.add_collection3d(Poly3DCollection([np.column_stack([c, np.zeros(len(c))])],
                                                             facecolors=[(*SIDE_RGB[fh["side"]], 0.25)],
                                                             edgecolors=[SIDE_RGB[fh["side"]]], linewidths=1.0))
                    zmp = np.asarray(s["zmp"], float) + off[:2]
                    ax.plot(zmp[:, 0], zmp[:, 1], np.zeros(len(zmp)), color="tab:purple", lw=1.2)
                    ax.plot(zmp[f:f + 1, 0], zmp[f:f + 1, 1], [0.0], "o", color="tab:purple", ms=4)
                    labels.append(f"{s['name']}: {s['phase'][f]}")
                ax.add_collection3d(Poly3DCollection(polys, facecolors=colors, edgecolors=colors, linewidths=0.3))
                ax.set_xlim(lo[0], hi[0])
                ax.set_ylim(lo[1], hi[1])
                ax.set_zlim(lo[2], hi[2])
                ax.set_box_aspect(tuple(span), zoom=1.1)
                ax.view_init(elev=elev, azim=azim)
                ax.set_xlabel("x [m]", fontsize=8, labelpad=-8)
                ax.set_ylabel("y [m]", fontsize=8, labelpad=-8)
                ax.set_zlabel("z [m]", fontsize=8, labelpad=-8)
                ax.tick_params(labelsize=6, pad=-3)
                ax.text2D(0.02, 0.96, f"t = {tk:.2f} s   " + "   ".join(labels), transform=ax.transAxes,
                          fontsize=8)
                writer.grab_frame()
        with open(tmp, "rb") as fh:
            data = fh.read()
    finally:
        os.unlink(tmp)
    return data


def gif_frame_count(data: bytes) -> int:
    """Number of frames of GIF ``data`` (Pillow)."""
    from PIL import Image

    with Image.open(io.BytesIO(data)) as im:
        return int(getattr(im, "n_frames", 1))


__all__ = ["GIF_FPS", "animate", "gif_frame_count", "pillow_available"]
