"""Figures of a solved plan directory (the paper's Figs. 4-6 and a few diagnostics).

Every curve is drawn from the plan's own files: trajectory.csv (base pose, joints, ZMP, CoM,
wrenches), plan.json (phases, events, footholds, support polygons, sole rectangles, the obstacle
box, the ball) and robot.urdf (through Pinocchio, with a FreeFlyer root, for forward kinematics
and effort limits; see ``unigait.report.loading``).  Nothing is re-planned or smoothed.  The
figures of the feet (swing-foot path, kick speed, contact forces) are in ``unigait.report.feet``;
``figures_for(plan)`` lists the figures a plan gets (the kick adds its foot speed).

Figures are built on the Agg canvas directly (``matplotlib.figure.Figure`` + ``FigureCanvasAgg``),
so importing this module neither selects nor changes pyplot's backend and nothing is ever shown.

    plan = load_plan("out/static")
    fig = joint_angles(plan)
    save_all(plan, "docs/figures", prefix="static_")   # every figure of figures_for(plan)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from matplotlib.ticker import NullLocator

from unigait.report.decor import (DPI, SIDE_COLOR, draw_ball, draw_obstacle, events, figure, finish, identity,
                                  leg_colors, nice_step, shade_phases)
from unigait.report.feet import contact_forces, double_support, kick_speed, swing_foot
from unigait.report.loading import (SIDES, Plan, check_trajectory, configurations, effort_limits,
                                    is_double_support, load_plan, torso_pitch)

# ----------------------------------------------------------------------------------------------
# Fig. 4: stick figure


def _stick_extent(plan: Plan, pad: float = 0.03) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """x, y and z ranges [m] of everything a stick figure draws (body, soles, footholds, ground,
    the obstacle box and the ball)."""
    kin = plan.kin
    allp = np.concatenate([kin["pelvis"], kin["torso_top"]]
                          + [kin[f"{s}_{k}"] for s in SIDES for k in ("hip_yaw", "hip", "knee", "ankle")]
                          + [kin[f"{s}_corners"].reshape(-1, 3) for s in SIDES])
    fh_xy = [[f["x"], f["y"]] for f in plan.meta["footholds"]]
    box = plan.obstacle
    if box is not None:
        fh_xy += [[box["x0"], box.get("y0", fh_xy[0][1])], [box["x1"], box.get("y1", fh_xy[0][1])]]
    if plan.ball is not None:
        fh_xy.append(list(plan.ball["position"][:2]))
    fh_xy = np.array(fh_xy).reshape(-1, 2)
    lims = []
    for c in (0, 1):
        lo, hi = min(allp[:, c].min(), fh_xy[:, c].min()), max(allp[:, c].max(), fh_xy[:, c].max())
        lims.append((lo - pad, hi + pad))
    return lims[0], lims[1], (min(allp[:, 2].min(), 0.0) - pad, allp[:, 2].max() + pad)


def _draw_sticks(plan: Plan, axes, n: int, lims, zlim) -> int:
    """Sagittal (axes[0], x-z) and frontal (axes[1], y-z) stick figures of ``plan`` at n evenly
    spaced instants; returns the number of instants drawn."""
    kin, t = plan.kin, plan.t
    idx = np.unique(np.round(np.linspace(0, len(t) - 1, n)).astype(int))
    views = ((0, "x [m]", "sagittal view (x-z)"), (1, "y [m]", "lateral (frontal) view (y-z)"))
    alphas = np.linspace(0.3, 1.0, len(idx))
    for ax, (c, xlabel, title) in zip(axes, views):
        for a, k in zip(alphas, idx):
            pel, top = kin["pelvis"][k], kin["torso_top"][k]
            ax.plot([pel[c], top[c]], [pel[2], top[2]], color="k", lw=2.2, alpha=a, gid="torso")
            for side in SIDES:
                pts = np.array([pel, kin[f"{side}_hip_yaw"][k], kin[f"{side}_hip"][k], kin[f"{side}_knee"][k],
                                kin[f"{side}_ankle"][k], kin[f"{side}_sole"][k]])
                ax.plot(pts[:, c], pts[:, 2], "-o", color=SIDE_COLOR[side], lw=1.5, ms=2.5, alpha=a,
                        gid=f"leg:{side}")
                cor = kin[f"{side}_corners"][k]
                cor = np.vstack([cor, cor[:1]])
                ax.plot(cor[:, c], cor[:, 2], color=SIDE_COLOR[side], lw=1.2, alpha=a, gid=f"sole:{side}")
        ax.axhline(0.0, color="0.3", lw=1.0, gid="ground")
        for fh in plan.meta["footholds"]:
            p = fh["x"] if c == 0 else fh["y"]
            ax.plot([p], [0.0], marker="^", ms=8, color=SIDE_COLOR[fh["side"]], mec="k", ls="none",
                    zorder=5, gid=f"foothold:{fh['side']}")
        draw_obstacle(ax, plan.obstacle, "xz" if c == 0 else "yz", label=False)
        draw_ball(ax, plan.ball, "xz" if c == 0 else "yz", label=False)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("z [m]")
        ax.set_title(title, fontsize=10)
        ax.set_xlim(*lims[c])
        ax.set_ylim(*zlim)
        ax.set_aspect("equal", adjustable="box")
        ax.set_anchor("E" if c == 0 else "W")  # height-limited boxes: keep the two views together
        ax.grid(True, lw=0.3)
    return len(idx)


def _stick_legend(fig, ax) -> None:
    """Legend by proxy lines (the drawn lines carry gids, not labels), at the foot of the figure;
    the obstacle box and the ball join it when a panel draws them."""
    ax.plot([], [], color="k", lw=2.2, label="torso")
    ax.plot([], [], "-o", color=SIDE_COLOR["left"], ms=2.5, label="left leg / sole")
    ax.plot([], [], "-o", color=SIDE_COLOR["right"], ms=2.5, label="right leg / sole")
    ax.plot([], [], "^", color="0.6", mec="k", ms=8, label="footholds")
    handles, labels = ax.get_legend_handles_labels()
    extra = {"obstacle": "obstacle box", "ball": "ball (plan.json)"}
    for art in (a for panel in fig.get_axes() for a in [*panel.patches, *panel.lines]):
        if art.get_gid() in extra:
            handles.append(art)
            labels.append(extra.pop(art.get_gid()))
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)


def stick_figure(plan: Plan, n: int = 8) -> Figure:
    """Sagittal (x-z) and lateral (y-z) stick figures at n evenly spaced instants (later = darker):
    torso, both legs joint by joint, soles, the ground line, the footholds, and the obstacle box or
    the ball when the plan has one (paper Figs. 1, 4, 7).  Axes in [m], equal scale."""
    xl, yl, zlim = _stick_extent(plan)
    fig = figure((10.0, 5.2))
    gs = fig.add_gridspec(1, 2, width_ratios=[xl[1] - xl[0], yl[1] - yl[0]])
    axes = [fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])]
    drawn = _draw_sticks(plan, axes, n, (xl, yl), zlim)
    _stick_legend(fig, axes[0])
    t = plan.t
    fig.suptitle(f"{plan.name}: stick figure, {drawn} instants over t = "
                 f"{t[0]:.2f}-{t[-1]:.2f} s (later = darker)", fontsize=11)
    return finish(fig, rect=(0, 0.06, 1, 0.97))


def compare_stick_figure(a: Plan, b: Plan, n: int = 8) -> Figure:
    """Stick figures of two plans, one row each, on the same scale (paper Fig. 4)."""
    ext = [_stick_extent(p) for p in (a, b)]
    xl, yl, zl = ((min(e[i][0] for e in ext), max(e[i][1] for e in ext)) for i in range(3))
    fig = figure((10.0, 9.0))
    gs = fig.add_gridspec(2, 2, width_ratios=[xl[1] - xl[0], yl[1] - yl[0]])
    names = plan_labels([a, b])
    for row, plan in enumerate((a, b)):
        axes = [fig.add_subplot(gs[row, 0]), fig.add_subplot(gs[row, 1])]
        _draw_sticks(plan, axes, n, (xl, yl), zl)
        for ax in axes:
            ax.set_title(f"{'AB'[row]}: {ax.get_title()}", fontsize=10)
    _stick_legend(fig, fig.get_axes()[0])
    fig.suptitle(f"stick figures of A = {names[0]} and B = {names[1]}\n{n} instants over each motion "
                 "(later = darker)", fontsize=11)
    return finish(fig, rect=(0, 0.04, 1, 1))


# ----------------------------------------------------------------------------------------------
# Fig. 5: joint angles and torques


PLAN_LINESTYLES = ("-", "--")
PLAN_EVENT_STYLE = ({"color": "0.35", "ls": "--", "lw": 0.8}, {"color": "tab:olive", "ls": ":", "lw": 1.2})


def step_share(plan: Plan):
    """Map of a time [s] of ``plan`` to its share of the motion [%] (0 at the start, 100 at the end)."""
    t0, t1 = plan.phases[0]["t0"], plan.phases[-1]["t1"]
    return lambda t: 100.0 * (np.asarray(t, float) - t0) / (t1 - t0)


def plan_labels(plans: list[Plan]) -> list[str]:
    """Display names of plans to compare: their names, made unique with the directory name."""
    names = [p.name for p in plans]
    if len(set(names)) < len(names):
        names = [f"{p.name} ({p.directory.name})" for p in plans]
    return names


def _per_leg(plans: list[Plan], prefix: str, scale: float, ylabel: str, title: str, limits=None) -> Figure:
    """Per-leg panels of one joint quantity.  One plan: against t [s].  Two plans: overlaid against
    the share of each plan's motion [%] (plan A solid, B dashed; A's phases shaded, both's events)."""
    single = len(plans) == 1
    maps = [identity] * len(plans) if single else [step_share(p) for p in plans]
    names = plan_labels(plans)
    fig = figure((11.0, 4.4 if limits is None else 5.2) if single else (12.0, 5.6))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, side in zip(axes, SIDES):
        shade_phases(ax, plans[0], tmap=maps[0])
        for k, (plan, tmap) in enumerate(zip(plans, maps)):
            joints = plan.leg_joints(side)
            for i, (col, n) in enumerate(zip(leg_colors(len(joints)), joints)):
                ax.plot(tmap(plan.t), scale * plan.traj[f"{prefix}_{n}"], color=col, lw=1.4,
                        ls=PLAN_LINESTYLES[k], label=n if k == 0 else None,
                        gid=f"joint:{n}" if single else f"joint:{k}:{n}")
                if limits is not None and k == 0:
                    for sgn in (1, -1):
                        # dotted, phase-shifted per joint: coinciding limits interleave their colours
                        ax.axhline(sgn * limits[n], color=col, ls=(1.5 * i, (1.5, 7.5)), lw=1.4, gid=f"limit:{n}")
            events(ax, plan, labels=(k == 0), tmap=tmap, style=PLAN_EVENT_STYLE[k],
                    prefix="event" if k == 0 else f"event{k}")
        role = plans[0].role(side)
        ax.set_title(f"{side} leg ({role})" if role else f"{side} leg", fontsize=10)
        ax.set_xlabel("t [s]" if single else "share of the motion [%]")
        ax.grid(True, lw=0.3)
        handles, labels = ax.get_legend_handles_labels()
        if limits is not None:
            handles.append(Line2D([], [], color="0.3", ls=":"))
            labels.append("± effort limit")
        if not single:
            for k, nm in enumerate(names):
                handles.append(Line2D([], [], color="0.2", ls=PLAN_LINESTYLES[k], lw=1.4))
                labels.append(f"{'AB'[k]}: {nm}")
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=4, fontsize=7.5,
                  frameon=False)
    if limits is not None:
        # the limits (20-40 N m) dwarf the torques; a symmetric-log axis keeps the torques linear
        # within +-linthresh (most of the height) and still shows every limit line beyond it
        peak = max(float(np.abs(p.traj[f"{prefix}_{n}"]).max()) for p in plans for n in p.joint_names)
        top = max(limits.values())
        if top > 1.5 * peak:
            linthresh = float(np.ceil(peak * 1.15))
            for ax in axes:
                ax.set_yscale("symlog", linthresh=linthresh, linscale=1.6)
                ax.set_ylim(-1.12 * top, 1.12 * top)
                step = nice_step(linthresh)
                m = int(np.floor(linthresh / step + 1e-9))
                ticks = sorted({*(i * step for i in range(-m, m + 1)),
                                *(sgn * v for v in limits.values() for sgn in (1, -1))})
                ax.set_yticks(ticks)
                ax.set_yticklabels([f"{v:g}" for v in ticks], fontsize=8)
                ax.yaxis.set_minor_locator(NullLocator())
            ylabel = f"{ylabel}\n(linear within ±{linthresh:g}, log beyond)"
    for ax in axes:
        ax.set_ylabel(ylabel)
    axes[1].tick_params(labelleft=True)
    head = plans[0].name if single else " vs ".join(f"{'AB'[k]} {nm}" for k, nm in enumerate(names))
    fig.suptitle(f"{head}: {title}", fontsize=11)
    return finish(fig)


def joint_angles(plan: Plan) -> Figure:
    """Joint angles [deg] of each leg vs time, phases shaded, events dashed."""
    return _per_leg([plan], "q", np.degrees(1.0), "joint angle [deg]", "joint angles")


def joint_torques(plan: Plan) -> Figure:
    """Joint torques [N m] of each leg vs time with ± URDF effort limits (dotted, joint colour)."""
    return _per_leg([plan], "tau", 1.0, "joint torque [N m]", "joint torques (dotted: ± URDF effort limit)",
                    limits=effort_limits(plan))


def compare_joint_angles(a: Plan, b: Plan) -> Figure:
    """Joint angles [deg] of two plans overlaid against the share of each motion [%] (paper Figs. 8, 11)."""
    return _per_leg([a, b], "q", np.degrees(1.0), "joint angle [deg]", "joint angles")


def compare_joint_torques(a: Plan, b: Plan) -> Figure:
    """Joint torques [N m] of two plans overlaid (paper Fig. 5), with plan A's ± effort limits."""
    return _per_leg([a, b], "tau", 1.0, "joint torque [N m]", "joint torques (dotted: ± URDF effort limit of A)",
                    limits=effort_limits(a))


# ----------------------------------------------------------------------------------------------
# Fig. 6: ZMP and CoG


def _polygon_bounds(plan: Plan, axis: int):
    """Step band of the phase support polygons' vertex min/max along one axis."""
    ts, lo, hi = [], [], []
    for ph in plan.phases:
        v = np.asarray(ph["support_polygon"]["vertices"], float)
        ts += [ph["t0"], ph["t1"]]
        lo += [v[:, axis].min()] * 2
        hi += [v[:, axis].max()] * 2
    return np.array(ts), np.array(lo), np.array(hi)


def _sole_rect(plan: Plan, fh: dict) -> np.ndarray:
    so = plan.meta["robot"]["feet"][fh["side"]]["sole"]
    L, W = so["length"] / 2, so["width"] / 2
    c, s = np.cos(fh["yaw"]), np.sin(fh["yaw"])
    R = np.array([[c, -s], [s, c]])
    return np.array([[-L, -W], [L, -W], [L, W], [-L, W]]) @ R.T + [fh["x"], fh["y"]]


def _top_extent(plans: list[Plan], pad: float = 0.02) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y ranges [m] of the top view: ZMP, CoG, every footprint, padded."""
    xs, ys = [], []
    for plan in plans:
        tr = plan.traj
        rects = [_sole_rect(plan, fh) for fh in plan.meta["footholds"]]
        xs += [tr["zmp_x"], tr["com_x"], *(r[:, 0] for r in rects)]
        ys += [tr["zmp_y"], tr["com_y"], *(r[:, 1] for r in rects)]
    xs, ys = np.concatenate(xs), np.concatenate(ys)
    return (xs.min() - pad, xs.max() + pad), (ys.min() - pad, ys.max() + pad)


#: a top view wider than this (x span / y span) goes below the time panels, across the figure
WIDE_TOP_VIEW = 2.2


def _zmp_time_panels(axes, plans: list[Plan], maps, single: bool) -> None:
    """x(t) and y(t) [m] of the ZMP and the CoG with the support polygon's bounds."""
    for ax, axis, c in zip(axes, (0, 1), "xy"):
        shade_phases(ax, plans[0], tmap=maps[0], names=(c == "y"))
        for k, (plan, tmap) in enumerate(zip(plans, maps)):
            tr = plan.traj
            ts, lo, hi = _polygon_bounds(plan, axis)
            if k == 0:
                ax.fill_between(tmap(ts), lo, hi, color="tab:green", alpha=0.18, lw=0,
                                label="support polygon bounds (vertex min/max)" + ("" if single else " of A"),
                                gid="polygon_band")
            ax.plot(tmap(ts), lo, color="tab:green", lw=0.8, ls=PLAN_LINESTYLES[k])
            ax.plot(tmap(ts), hi, color="tab:green", lw=0.8, ls=PLAN_LINESTYLES[k])
            sfx = "" if single else f" {'AB'[k]}"
            ax.plot(tmap(plan.t), tr[f"zmp_{c}"], color="tab:purple", lw=1.6, ls=PLAN_LINESTYLES[k],
                    label=f"ZMP{sfx}", gid="zmp" if single else f"zmp:{k}")
            ax.plot(tmap(plan.t), tr[f"com_{c}"], color="tab:orange", lw=1.6, ls=("--", ":")[k],
                    label=f"CoG (CoM ground projection){sfx}", gid="cog" if single else f"cog:{k}")
            events(ax, plan, labels=(c == "x" and k == 0), tmap=tmap, style=PLAN_EVENT_STYLE[k],
                   prefix="event" if k == 0 else f"event{k}")
        ax.set_xlabel("t [s]" if single else "share of the motion [%]")
        ax.set_ylabel(f"{c} [m]")
        ax.grid(True, lw=0.3)
    axes[0].tick_params(labelbottom=False)
    axes[0].set_xlabel("")  # shares the time axis of the panel below
    axes[0].set_title("ZMP and CoG vs time" if single else "ZMP and CoG vs share of the motion", fontsize=10)


def _zmp_top_view(ax, plans: list[Plan], single: bool) -> None:
    """Footprints, support polygons (single support filled), ZMP path and CoG projection [m]; the
    obstacle box and the ball where the plan has them."""
    for k, plan in enumerate(plans):
        tr = plan.traj
        for fh in plan.meta["footholds"]:
            ax.add_patch(Polygon(_sole_rect(plan, fh), closed=True, fill=False, ec=SIDE_COLOR[fh["side"]], lw=1.3,
                                 ls=PLAN_LINESTYLES[k], gid=f"footprint:{fh['side']}" + ("" if single else f":{k}")))
            ax.plot([fh["x"]], [fh["y"]], "+", color=SIDE_COLOR[fh["side"]], ms=7)
        if k == 0:
            label = "single-support polygons (filled; dashed: every phase's)" + ("" if single else " of A")
            for ph in plan.phases:
                v = np.asarray(ph["support_polygon"]["vertices"], float)
                ax.add_patch(Polygon(v, closed=True, fill=False, ec="tab:green", lw=0.6, ls=(0, (3, 2)), alpha=0.8))
                if not is_double_support(ph):
                    ax.add_patch(Polygon(v, closed=True, fill=True, fc="tab:green", alpha=0.12, ec="none",
                                         label=label, gid=f"ss_polygon:{ph['name']}"))
                    label = None
            draw_obstacle(ax, plan.obstacle, "xy")
            draw_ball(ax, plan.ball, "xy")
        sfx = "" if single else f" {'AB'[k]}"
        ax.plot(tr["zmp_x"], tr["zmp_y"], color="tab:purple", lw=1.6, ls=PLAN_LINESTYLES[k],
                label=f"ZMP{sfx}", gid="zmp" if single else f"zmp:{k}")
        ax.plot(tr["com_x"], tr["com_y"], color="tab:orange", lw=1.6, ls=("--", ":")[k],
                label=f"CoG{sfx}", gid="cog" if single else f"cog:{k}")
        ax.plot(tr["zmp_x"][0], tr["zmp_y"][0], "o", color="tab:purple", ms=4)
        ax.plot(tr["com_x"][0], tr["com_y"][0], "o", color="tab:orange", ms=4)
    for side in SIDES:
        n = sum(fh["side"] == side for fh in plans[0].meta["footholds"])
        ax.plot([], [], color=SIDE_COLOR[side], label=f"{side} footprint{'s' if n > 1 else ''}")
    xl, yl = _top_extent(plans)
    ax.set_xlim(*xl)
    ax.set_ylim(*yl)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("top view: footprints, ZMP path, CoG projection (dots: start)", fontsize=10)
    ax.grid(True, lw=0.3)


def _zmp_cog(plans: list[Plan]) -> Figure:
    single = len(plans) == 1
    maps = [identity] if single else [step_share(p) for p in plans]
    names = plan_labels(plans)
    xl, yl = _top_extent(plans)
    wide = (xl[1] - xl[0]) > WIDE_TOP_VIEW * (yl[1] - yl[0])
    if wide:  # a walk: the time panels above, the long top view across the figure below
        fig = figure((12.0, 9.0))
        outer = fig.add_gridspec(2, 1, height_ratios=[2.0, 1.2])
        inner = outer[0].subgridspec(2, 1, hspace=0.08)
        ax_x = fig.add_subplot(inner[0])
        ax_y, ax_top = fig.add_subplot(inner[1], sharex=ax_x), fig.add_subplot(outer[1])
    else:
        fig = figure((12.0, 5.6) if single else (12.5, 6.2))
        gs = fig.add_gridspec(2, 2, width_ratios=[1.0, 1.15])
        ax_x = fig.add_subplot(gs[0, 0])
        ax_y, ax_top = fig.add_subplot(gs[1, 0], sharex=ax_x), fig.add_subplot(gs[:, 1])
    _zmp_time_panels((ax_x, ax_y), plans, maps, single)
    _zmp_top_view(ax_top, plans, single)
    if wide:
        ax_y.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
        ax_top.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    else:
        ax_y.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2, fontsize=8, frameon=False)
        ax_top.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8, frameon=False)
    head = plans[0].name if single else " vs ".join(f"{'AB'[k]} {nm}" for k, nm in enumerate(names))
    fig.suptitle(f"{head}: ZMP and CoG" + ("" if single else " (A solid, B dashed)"), fontsize=11)
    return finish(fig)


def zmp_cog(plan: Plan) -> Figure:
    """ZMP and CoG (CoM ground projection): x(t), y(t) [m] with the support-polygon bounds, and a
    top view of the footprints with the ZMP path and the CoG projection (paper Figs. 6, 10, 12)."""
    return _zmp_cog([plan])


def compare_zmp_cog(a: Plan, b: Plan) -> Figure:
    """ZMP and CoG of two plans overlaid: x, y [m] against the share of each motion, and the top
    view with both plans' footprints and paths (paper Fig. 6)."""
    return _zmp_cog([a, b])


# ----------------------------------------------------------------------------------------------

#: The figures of every plan, by name (the report's order).
FIGURES = {
    "stick_figure": stick_figure,
    "joint_angles": joint_angles,
    "joint_torques": joint_torques,
    "zmp_cog": zmp_cog,
    "swing_foot": swing_foot,
    "contact_forces": contact_forces,
    "double_support": double_support,
}
#: Figures only some plans have: name -> (figure, test of the plan).
OPTIONAL = {
    "kick_speed": (kick_speed, lambda plan: plan.ball is not None),
}


def figures_for(plan: Plan) -> dict:
    """The figures ``plan`` gets, by name: every one of FIGURES, then those of OPTIONAL that apply."""
    return FIGURES | {name: fn for name, (fn, applies) in OPTIONAL.items() if applies(plan)}


#: Figures overlaying two plans (``unigait report DIR_A DIR_B``).
COMPARE = {
    "compare_stick_figure": compare_stick_figure,
    "compare_joint_angles": compare_joint_angles,
    "compare_joint_torques": compare_joint_torques,
    "compare_zmp_cog": compare_zmp_cog,
}


def save_all(plan: Plan, outdir, prefix: str = "") -> list[Path]:
    """Every figure of ``figures_for(plan)`` as outdir/<prefix><name>.png (dpi 110, tight); returns
    the paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn in figures_for(plan).items():
        fig = fn(plan)
        path = outdir / f"{prefix}{name}.png"
        fig.savefig(path, dpi=DPI, bbox_inches="tight")
        paths.append(path)
    return paths


__all__ = [
    "COMPARE",
    "FIGURES",
    "OPTIONAL",
    "Plan",
    "check_trajectory",
    "compare_joint_angles",
    "compare_joint_torques",
    "compare_stick_figure",
    "compare_zmp_cog",
    "configurations",
    "contact_forces",
    "double_support",
    "effort_limits",
    "figures_for",
    "joint_angles",
    "joint_torques",
    "kick_speed",
    "load_plan",
    "plan_labels",
    "save_all",
    "step_share",
    "stick_figure",
    "swing_foot",
    "torso_pitch",
    "zmp_cog",
]
