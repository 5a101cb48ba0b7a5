"""Shared decorations of the report's figures: the Agg figure, phase bands, event lines, the
obstacle box and the ball, and a last pass that drops labels with no room (``finish``).

Labels are placed in data coordinates; ``finish`` lays the figure out and then removes every
phase or piece name wider than its band and every event label that would overlap the one before,
so a 7 s walk gets readable marks instead of a smear of text.  The lines and bands stay.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from unigait.report.loading import Plan, is_double_support

SIDE_COLOR = {"left": "tab:blue", "right": "tab:red"}
DS_COLOR = "0.86"  # shading of double-support phases
SS_COLOR = "#eef3fa"  # shading of single-support phases
DPI = 110
SIZE = (10.0, 4.0)  # [in]
LABEL_PAD_PX = 5.0  # least gap between two event labels [px]
NAME_PAD_PX = 1.0  # least room left and right of a phase or piece name in its band [px]
#: the fill of an obstacle box in every view
BOX_STYLE = {"fc": "0.6", "ec": "0.2", "alpha": 0.55, "hatch": "//", "lw": 1.0, "zorder": 3}


def figure(size=SIZE) -> Figure:
    """A matplotlib Figure on its own Agg canvas (pyplot is never touched); size [in]."""
    fig = Figure(figsize=size, dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def identity(t):
    return t


def short_name(name: str) -> str:
    """An event or phase name without its piece prefix ('c1.toe_off' -> 'toe_off')."""
    return name.rsplit(".", 1)[-1]


def shade_phases(ax, plan: Plan, label: bool = True, names: bool | str = True, tmap=identity,
                 span: tuple[float, float] | None = None) -> None:
    """Every phase as a vertical band (gid ``phase:<name>``): double-support phases grey, single
    support a faint blue, one legend entry each.  At the foot of the panel (``names`` True): each
    phase's name without its piece prefix (gid ``phase_name:<name>``) or, for a step sequence (a
    walk), each piece's name (gid ``piece_name:<piece>``) with a solid line where a piece begins
    (gid ``piece:<piece>``); ``names="phases"``: phase names even in a walk; False: none.
    ``tmap`` maps a time [s] to the x axis (identity; a share of the step in comparisons).
    ``span`` (t0, t1) [s]: only the phases inside it (a close-up)."""
    phases = [ph for ph in plan.phases if span is None or (ph["t0"] >= span[0] - 1e-9 and ph["t1"] <= span[1] + 1e-9)]
    seen = set()
    for ph in phases:
        x0, x1 = tmap(ph["t0"]), tmap(ph["t1"])
        kind = "double support" if is_double_support(ph) else "single support"
        ax.axvspan(x0, x1, color=DS_COLOR if kind == "double support" else SS_COLOR, zorder=0, lw=0,
                   label=kind if (label and kind not in seen) else None, gid=f"phase:{ph['name']}")
        seen.add(kind)
    if not names:
        return
    pieces = plan.pieces if names is True else []
    spans = [(f"piece_name:{n}", n, a, b) for n, a, b in pieces] if pieces else \
        [(f"phase_name:{ph['name']}", short_name(ph["name"]), ph["t0"], ph["t1"]) for ph in phases]
    for gid, text, a, b in spans:
        x0, x1 = tmap(a), tmap(b)
        txt = ax.text(0.5 * (x0 + x1), 0.012, text, transform=ax.get_xaxis_transform(), ha="center",
                      va="bottom", fontsize=6.5 if not pieces else 7.5, color="0.3", zorder=2, clip_on=True,
                      gid=gid)
        txt._unigait_band = (x0, x1)  # read by finish(): the name is dropped if wider than its band
    for n, a, _ in pieces[1:]:
        ax.axvline(tmap(a), color="0.15", lw=1.1, zorder=1, gid=f"piece:{n}")


def event_list(plan: Plan) -> list[tuple[str, float]]:
    """(name, t [s]) of the plan's events in time order, one per instant: where events coincide
    (a piece's end and the next one's start) the one that is not a bare start/end is kept."""
    items = sorted(plan.events.items(), key=lambda kv: (kv[1], short_name(kv[0]) in ("start", "end")))
    out: list[tuple[str, float]] = []
    for name, t in items:
        if out and abs(t - out[-1][1]) < 1e-6:
            continue
        out.append((name, float(t)))
    return out


def events(ax, plan: Plan, labels: bool = True, tmap=identity, style: dict | None = None,
           prefix: str = "event", span: tuple[float, float] | None = None) -> None:
    """Dashed vertical line at every event instant (gid ``event:<name>``, see ``event_list``);
    its name (without the piece prefix) written vertically at the top of the panel (gid
    ``event_label:<name>``).  ``tmap`` as in ``shade_phases``; ``style`` overrides the line
    style.  Sets the x range to the plan's span, or to ``span`` (t0, t1) [s], showing only the
    events inside it."""
    t0, t1 = span if span is not None else (plan.phases[0]["t0"], plan.phases[-1]["t1"])
    t_end = tmap(t1)
    kw = {"color": "0.35", "ls": "--", "lw": 0.8} | (style or {})
    for name, t in event_list(plan):
        if not t0 - 1e-9 <= t <= t1 + 1e-9:
            continue
        te = tmap(t)
        ax.axvline(te, zorder=1, gid=f"{prefix}:{name}", **kw)
        if labels:
            ha = "right" if te >= t_end - 1e-9 else "left"
            ax.text(te, 0.98, f" {short_name(name)} ", transform=ax.get_xaxis_transform(), rotation=90,
                    va="top", ha=ha, fontsize=7, color="0.25", clip_on=False, gid=f"event_label:{name}")
    ax.set_xlim(tmap(t0), t_end)


def draw_obstacle(ax, box: dict | None, view: str = "xz", label: bool = True) -> None:
    """The box a plan steps over as a hatched rectangle (gid ``obstacle``) in a side view ('xz':
    x against z), a front view ('yz', only if the box's y0, y1 are known) or the top view ('xy',
    ditto).  ``box``: ``Plan.obstacle`` (x0, x1, height [m], ...); None draws nothing."""
    if box is None or (view != "xz" and "y0" not in box):
        return
    (a0, a1), (b0, b1) = {"xz": ((box["x0"], box["x1"]), (0.0, box["height"])),
                          "yz": ((box["y0"], box["y1"]), (0.0, box["height"])),
                          "xy": ((box["x0"], box["x1"]), (box.get("y0", 0.0), box.get("y1", 0.0)))}[view]
    text = f"obstacle box ({100 * box['height']:.3g} cm high, {100 * (box['x1'] - box['x0']):.3g} cm deep)"
    ax.add_patch(Rectangle((a0, b0), a1 - a0, b1 - b0, gid="obstacle", label=text if label else None, **BOX_STYLE))


def draw_ball(ax, ball: dict | None, view: str = "xz", label: bool = True) -> None:
    """The kick's ball position (plan.json ``ball.position`` [m]) as a white circle (gid ``ball``)
    in view 'xz', 'yz' or 'xy'.  None draws nothing."""
    if ball is None:
        return
    p = ball["position"]
    a, b = {"xz": (p[0], p[2]), "yz": (p[1], p[2]), "xy": (p[0], p[1])}[view]
    ax.plot([a], [b], "o", ms=10, mfc="white", mec="k", mew=1.5, ls="none", zorder=6, gid="ball",
            label=f"ball at x = {p[0]:.3g} m (plan.json)" if label else None)


def nice_step(span: float) -> float:
    """A 1-2-5 tick step giving about 3 ticks over ``span``."""
    raw = span / 3.0
    mag = 10 ** np.floor(np.log10(raw))
    return float(min((m * mag for m in (1, 2, 5, 10) if m * mag >= raw), default=10 * mag))


def leg_colors(n):
    return [f"C{i}" for i in range(n)]


def _declutter(fig: Figure) -> None:
    """Remove names wider than their band and event labels that overlap the previous one."""
    r = fig.canvas.get_renderer()
    for ax in fig.get_axes():
        for txt in [t for t in ax.texts if hasattr(t, "_unigait_band")]:
            x0, x1 = ax.transData.transform([(v, 0.0) for v in txt._unigait_band])[:, 0]
            if txt.get_window_extent(r).width > abs(x1 - x0) - 2 * NAME_PAD_PX:
                txt.remove()
        labels = [t for t in ax.texts if (t.get_gid() or "").startswith("event_label:")]
        last = -np.inf
        for txt in sorted(labels, key=lambda t: t.get_window_extent(r).x0):
            box = txt.get_window_extent(r)
            if box.x0 < last + LABEL_PAD_PX:
                txt.remove()
            else:
                last = box.x1


def finish(fig: Figure, rect=None) -> Figure:
    """Lay the figure out (tight_layout within ``rect``), then drop the labels with no room."""
    fig.tight_layout(rect=rect)
    _declutter(fig)
    return fig


__all__ = ["BOX_STYLE", "DPI", "DS_COLOR", "SIDE_COLOR", "SIZE", "SS_COLOR", "draw_ball", "draw_obstacle",
           "event_list", "events", "figure", "finish", "identity", "leg_colors", "nice_step", "shade_phases",
           "short_name"]
