"""Figures of the feet: the swing-foot path (with the obstacle box and the ball), the kicking
foot's speed, and the contact forces over the motion and in each double-support interval.

Every curve comes from the plan's files through ``unigait.report.loading``: sole, ankle and edge
positions are Pinocchio forward kinematics of trajectory.csv; speeds are finite differences of
those positions on the plan's own sample times; forces are trajectory.csv's wrench columns.

    fig = swing_foot(load_plan("out/walk"))     # both feet swing in a walk: both are drawn
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from unigait.report.decor import (SIDE_COLOR, draw_ball, draw_obstacle, event_list, events, figure, finish,
                                  shade_phases, short_name)
from unigait.report.loading import (SIDES, Plan, double_support_intervals, edge_midpoint, swing_intervals,
                                    velocity)

SOLE_INSTANTS = 5  # heel-toe lines drawn per swing over an obstacle box
MAX_DS_PANELS = 8  # double-support intervals drawn at most (evenly chosen beyond)
#: event short names marked on the swing path: marker, legend text
PATH_MARKS = {"swing_apex": ("^", "apex"), "apex": ("^", "apex"), "heel_strike": ("v", "touchdown"),
              "touchdown": ("v", "touchdown")}


def _swinging_at(plan: Plan, t: float) -> str | None:
    """The foot off the ground just before (else just after) time t [s], or None."""
    for tt in (t - 1e-6, t + 1e-6):
        for ph in plan.phases:
            if ph["t0"] <= tt < ph["t1"]:
                off = [s for s in SIDES if ph["contact"][s] == "none"]
                if off:
                    return off[0]
    return None


def kick_side(plan: Plan) -> str:
    """The kicking foot: the first word of plan.json's ball.foot_point if it names a side, else the
    first foot that swings."""
    word = str((plan.ball or {}).get("foot_point", "")).split(" ", 1)[0]
    return word if word in SIDES else plan.swing_sides[0]


def _ball_event(plan: Plan) -> tuple[str, float] | None:
    """The first event whose name mentions the ball (the kick's t4_ball), or None."""
    return next(((n, t) for n, t in event_list(plan) if "ball" in n), None)


def over_box(plan: Plan, side: str) -> list[int]:
    """Sample indices at which ``side``'s sole, off the ground, overlaps the obstacle box along x
    (SOLE_INSTANTS of them, evenly spread, per swing); [] without a box or outside its lane."""
    box = plan.obstacle
    if box is None or box.get("lane", side) != side:
        return []
    heel, toe = edge_midpoint(plan, side, "heel")[:, 0], edge_midpoint(plan, side, "toe")[:, 0]
    over = (np.maximum(heel, toe) >= box["x0"]) & (np.minimum(heel, toe) <= box["x1"])
    out: list[int] = []
    for k0, k1 in swing_intervals(plan, side):
        ks = k0 + np.flatnonzero(over[k0:k1 + 1])
        if len(ks):
            out += sorted({int(ks[int(round(i))]) for i in np.linspace(0, len(ks) - 1, min(len(ks), SOLE_INSTANTS))})
    return out


def _soles_over_box(ax, plan: Plan, side: str) -> None:
    """The sole's heel-toe line (side view, z against x [m]) at the instants of ``over_box``."""
    ks = over_box(plan, side)
    heel, toe = edge_midpoint(plan, side, "heel"), edge_midpoint(plan, side, "toe")
    for j, k in enumerate(ks):
        ax.plot([heel[k, 0], toe[k, 0]], [heel[k, 2], toe[k, 2]], color=SIDE_COLOR[side], lw=1.0, alpha=0.6,
                gid=f"sole_line:{side}", label=f"{side} sole heel-toe line over the box" if j == 0 else None)


def _side_view(ax, plan: Plan, sides: list[str]) -> None:
    """Height z [m] against forward position x [m] of each swinging foot: sole centre, ankle, apex
    and touchdown marks; the kick point and the ball, or the box and the sole's heel-toe line above
    it, where the plan has them."""
    kin, t = plan.kin, plan.t
    for side in sides:
        col = SIDE_COLOR[side]
        sole, ankle = kin[f"{side}_sole"], kin[f"{side}_ankle"]
        ax.plot(sole[:, 0], sole[:, 2], color=col, lw=1.8, label=f"{side} sole centre", gid=f"sole:{side}")
        ax.plot(ankle[:, 0], ankle[:, 2], color=col, lw=1.0, ls="--", label=f"{side} ankle", gid=f"ankle:{side}")
        _soles_over_box(ax, plan, side)
    marked = set()
    for name, te in event_list(plan):
        mark = PATH_MARKS.get(short_name(name))
        side = _swinging_at(plan, te)
        if mark is None or side not in sides:
            continue
        k = int(np.argmin(np.abs(t - te)))
        p = kin[f"{side}_sole"][k]
        ax.plot([p[0]], [p[2]], mark[0], color="0.15", ms=5.5, ls="none", zorder=5, gid=f"mark:{name}",
                label=None if mark[1] in marked else mark[1])
        marked.add(mark[1])
    if plan.ball is not None:
        side = kick_side(plan)
        toe = edge_midpoint(plan, side, "toe")
        ax.plot(toe[:, 0], toe[:, 2], color="tab:green", lw=1.3, label=f"{side} toe edge midpoint (kick point)",
                gid=f"toe:{side}")
        hit = _ball_event(plan)
        if hit is not None:
            k = int(np.argmin(np.abs(t - hit[1])))
            ax.plot([toe[k, 0]], [toe[k, 2]], "*", color="tab:green", mec="k", ms=11, ls="none", zorder=6,
                    gid="toe_at_ball", label=f"kick point at {short_name(hit[0])} ({hit[1]:.2f} s)")
        draw_ball(ax, plan.ball, "xz")
    draw_obstacle(ax, plan.obstacle, "xz")
    ax.axhline(0.0, color="0.3", lw=1.0, gid="ground")
    ax.set_xlabel("forward position x [m]")
    ax.set_ylabel("height z [m]")
    ax.set_title("path of the swinging foot (side view)" if len(sides) == 1 else
                 "paths of the swinging feet (side view)", fontsize=10)
    ax.grid(True, lw=0.3)


def _heights(ax, plan: Plan, sides: list[str]) -> None:
    """Sole-centre and lowest-sole-corner heights [m] of each swinging foot against t [s]."""
    kin, t = plan.kin, plan.t
    shade_phases(ax, plan)
    for side in sides:
        col = SIDE_COLOR[side]
        ax.plot(t, kin[f"{side}_sole"][:, 2], color=col, lw=1.8, label=f"{side} sole centre", gid=f"sole_t:{side}")
        ax.plot(t, kin[f"{side}_corners"][:, :, 2].min(axis=1), color=col, lw=0.9, ls="-.",
                label=f"{side} lowest sole corner", gid=f"corner_t:{side}")
    if plan.obstacle is not None:
        ax.axhline(plan.obstacle["height"], color="0.2", ls=":", lw=1.2, gid="obstacle_top",
                   label=f"obstacle top ({100 * plan.obstacle['height']:.3g} cm)")
    ax.axhline(0.0, color="0.3", lw=1.0)
    events(ax, plan)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("height z [m]")
    ax.set_title("heights vs time", fontsize=10)
    ax.grid(True, lw=0.3)


def swing_foot(plan: Plan) -> Figure:
    """Every foot that swings (one in a cyclic step or a kick, both in a walk): left, its height z
    [m] against forward position x [m] (sole centre, ankle, apex and touchdown marked; the obstacle
    box with the sole's heel-toe line at instants above it; the ball and the kick point's path);
    right, the sole centre's and the lowest sole corner's heights
    [m] against t [s] with phases shaded and events dashed."""
    sides = plan.swing_sides
    fig = figure((12.0, 5.0))
    gs = fig.add_gridspec(1, 2, width_ratios=[1.25, 1.0])
    ax, ax_t = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])
    _side_view(ax, plan, sides)
    _heights(ax_t, plan, sides)
    for a in (ax, ax_t):
        a.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=3, frameon=False)
    what = "kicking foot" if plan.kind == "kick" else "swing foot" if len(sides) == 1 else "swing feet"
    fig.suptitle(f"{plan.name}: {what} ({', '.join(sides)})", fontsize=11)
    return finish(fig)


def kick_speed(plan: Plan) -> Figure:
    """The kick point (plan.json ball.foot_point, the kicking sole's toe edge midpoint) against
    t [s]: top, its forward velocity v_x and speed |v| [m/s] (finite differences of its forward
    kinematics) with the planned kick speed at the ball event; bottom, its forward position x and
    height z [m] with the ball's x and the follow-through's end x_max.  Phases shaded, events
    dashed."""
    side, t, p = kick_side(plan), plan.t, plan.parameters
    toe = edge_midpoint(plan, side, "toe")
    v = velocity(plan, toe)
    fig = figure((11.0, 6.4))
    ax_v, ax_x = fig.subplots(2, 1, sharex=True)
    shade_phases(ax_v, plan, names=False)
    ax_v.plot(t, v[:, 0], color="tab:green", lw=1.8, label="v_x (forward)", gid="toe_vx")
    ax_v.plot(t, np.linalg.norm(v, axis=1), color="k", lw=1.0, ls="--", label="|v| (speed)", gid="toe_speed")
    hit = _ball_event(plan)
    if hit is not None and "kick_speed" in p:
        ax_v.plot([hit[1]], [p["kick_speed"]], "*", color="tab:green", mec="k", ms=12, ls="none", zorder=6,
                  gid="kick_speed_target", label=f"planned v_x = {p['kick_speed']:g} m/s at {short_name(hit[0])}")
    ax_v.axhline(0.0, color="0.3", lw=0.8)
    events(ax_v, plan)
    ax_v.set_ylabel("velocity [m/s]")
    ax_v.set_title(f"{side} toe edge midpoint: velocity", fontsize=10)
    shade_phases(ax_x, plan)
    ax_x.plot(t, toe[:, 0], color="tab:green", lw=1.8, label="x (forward)", gid="toe_x")
    ax_x.plot(t, toe[:, 2], color="tab:brown", lw=1.2, ls="-.", label="z (height)", gid="toe_z")
    if plan.ball is not None:
        ax_x.axhline(plan.ball["position"][0], color="0.2", ls=":", lw=1.2, gid="ball_x",
                     label=f"ball x = {plan.ball['position'][0]:g} m")
    if "ball_x" in p and "follow_through" in p:
        x_max = p["ball_x"] + p["follow_through"]
        ax_x.axhline(x_max, color="tab:olive", ls=":", lw=1.2, gid="x_max",
                     label=f"x_max = ball_x + follow_through = {x_max:.3g} m")
    events(ax_x, plan, labels=False)
    ax_x.set_xlabel("t [s]")
    ax_x.set_ylabel("position [m]")
    ax_x.set_title(f"{side} toe edge midpoint: position", fontsize=10)
    for a in (ax_v, ax_x):
        a.grid(True, lw=0.3)
        a.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    ax_v.tick_params(labelbottom=False)
    fig.suptitle(f"{plan.name}: kicking foot ({side}) speed and position", fontsize=11)
    return finish(fig)


def contact_forces(plan: Plan) -> Figure:
    """Contact forces of both feet vs time, phases shaded: normal force f_z [N] with the sum and
    m g (top), and the tangential force |f_t| = sqrt(f_x^2 + f_y^2) [N] with the friction bound
    mu f_z of the plan's friction coefficient (bottom)."""
    tr, t = plan.traj, plan.t
    fig = figure((10.0, 6.4))
    ax, ax_t = fig.subplots(2, 1, sharex=True)
    shade_phases(ax, plan)
    for side in SIDES:
        ax.plot(t, tr[f"{side}_fz"], color=SIDE_COLOR[side], lw=1.6, label=f"{side} f_z", gid=f"fz:{side}")
    ax.plot(t, tr["left_fz"] + tr["right_fz"], color="k", lw=1.0, ls="-.", label="sum", gid="fz:sum")
    mg = plan.meta["robot"].get("total_mass", float(pin.computeTotalMass(plan.model))) * 9.81
    ax.axhline(mg, color="0.4", ls=":", lw=1.0, label=f"m g = {mg:.0f} N")
    ax.axhline(0.0, color="0.3", lw=0.8)
    events(ax, plan)
    ax.set_ylabel("normal force f_z [N]")
    ax.grid(True, lw=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    ax.set_title("normal forces", fontsize=10)
    ax.tick_params(labelbottom=False)
    mu = plan.parameters.get("friction")
    shade_phases(ax_t, plan, names=False)
    for side in SIDES:
        ft = np.hypot(tr[f"{side}_fx"], tr[f"{side}_fy"])
        ax_t.plot(t, ft, color=SIDE_COLOR[side], lw=1.6, label=f"{side} |f_t|", gid=f"ft:{side}")
        if mu is not None:
            ax_t.plot(t, mu * tr[f"{side}_fz"], color=SIDE_COLOR[side], lw=1.0, ls=":",
                      label=f"{side} \u03bc f_z (\u03bc = {mu:g})", gid=f"friction:{side}")
    ax_t.axhline(0.0, color="0.3", lw=0.8)
    events(ax_t, plan, labels=False)
    ax_t.set_xlabel("t [s]")
    ax_t.set_ylabel("tangential force |f_t| [N]")
    ax_t.grid(True, lw=0.3)
    ax_t.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    ax_t.set_title("tangential forces and friction bound", fontsize=10)
    fig.suptitle(f"{plan.name}: contact forces (world axes)", fontsize=11)
    return finish(fig)


def shown_intervals(n: int) -> list[int]:
    """Indices of the double-support intervals drawn out of n: all, or MAX_DS_PANELS evenly spread
    (first and last included)."""
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, min(n, MAX_DS_PANELS))})


def double_support(plan: Plan) -> Figure:
    """Contact forces in each double-support interval (a run of phases with both feet down), one
    panel per interval on its own time axis t [s]: normal force f_z [N] of each foot (solid) and
    its tangential force |f_t| [N] (dotted); the interval's phases shaded and named, events dashed.
    At most 8 panels (MAX_DS_PANELS), evenly chosen; the title then says how many of how many."""
    tr, t = plan.traj, plan.t
    runs = double_support_intervals(plan)
    idx = shown_intervals(len(runs))
    ncols = min(4, len(idx))
    nrows = -(-len(idx) // ncols)
    fig = figure((max(6.5, 2.9 * ncols + 1.2), 2.7 * nrows + 1.1))
    axes = fig.subplots(nrows, ncols, sharey=True, squeeze=False)
    for j, ax in enumerate(axes.flat):
        if j >= len(idx):
            ax.set_visible(False)
            continue
        run = runs[idx[j]]
        t0, t1 = run[0]["t0"], run[-1]["t1"]
        k = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        shade_phases(ax, plan, label=False, names="phases", span=(t0, t1))
        for side in SIDES:
            col = SIDE_COLOR[side]
            ax.plot(t[k], tr[f"{side}_fz"][k], color=col, lw=1.6, gid=f"fz:{side}")
            ax.plot(t[k], np.hypot(tr[f"{side}_fx"][k], tr[f"{side}_fy"][k]), color=col, lw=1.1, ls=":",
                    gid=f"ft:{side}")
        events(ax, plan, span=(t0, t1))
        piece = run[0]["name"].split(".", 1)[0] + ": " if plan.pieces else ""
        ax.set_title(f"{piece}{t0:.2f}-{t1:.2f} s", fontsize=9)
        ax.grid(True, lw=0.3)
        ax.tick_params(labelsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4, prune="both"))  # no tick labels at the shared edges
        if j % ncols == 0:
            ax.set_ylabel("force [N]")
        if j >= len(idx) - ncols:
            ax.set_xlabel("t [s]")
    handles = [Line2D([], [], color=SIDE_COLOR[s], lw=lw, ls=ls) for s in SIDES for lw, ls in ((1.6, "-"), (1.1, ":"))]
    labels = [f"{s} {what}" for s in SIDES for what in ("normal f_z", "tangential |f_t|")]
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    some = "" if len(idx) == len(runs) else f" ({len(idx)} of {len(runs)}, evenly chosen)"
    fig.suptitle(f"{plan.name}: contact forces in double support{some}", fontsize=11)
    return finish(fig, rect=(0, 0.07 if nrows == 1 else 0.04, 1, 1))


__all__ = ["MAX_DS_PANELS", "contact_forces", "double_support", "kick_side", "kick_speed", "shown_intervals",
           "swing_foot"]
