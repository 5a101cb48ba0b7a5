"""Figures of the walk, the kick and the step over a box, checked on the Figure objects.

The plans are the session fixtures of conftest (``walk_plan_dir``: start, one cyclic step, stop;
``kick_plan_dir``: the paper's kick; ``obstacle_plan_dir``: the static step over a 3 cm box), each
planned, written and verified by the real CLI.  The tests read them and never write into them.
"""

from __future__ import annotations

from figure_helpers import legend_texts as _legend_texts
from figure_helpers import lines_with_gid as _lines

import re

import numpy as np
import pytest

from unigait.report import figures
from unigait.report.feet import MAX_DS_PANELS
from unigait.report.loading import double_support_intervals, edge_midpoint, swing_intervals

_CACHE: dict = {}


def _load(d):
    if d not in _CACHE:
        _CACHE[d] = figures.load_plan(d)
    return _CACHE[d]


@pytest.fixture
def walk(walk_plan_dir):
    return _load(walk_plan_dir)


@pytest.fixture
def kick(kick_plan_dir):
    return _load(kick_plan_dir)


@pytest.fixture
def obstacle(obstacle_plan_dir):
    return _load(obstacle_plan_dir)


@pytest.fixture(params=["walk", "kick", "obstacle"])
def any_gait(request):
    return request.getfixturevalue(request.param)


def _unit(label: str) -> bool:
    return re.search(r"\[[^\]]+\]", label) is not None


def _patches(ax, gid):
    return [p for p in ax.patches if p.get_gid() == gid]


# ----------------------------------------------------------------------------------------------
# every gait


def test_every_figure_has_units_and_data(any_gait):
    """Each figure of each gait: every visible panel has a y label with a unit (or none, when it
    shares its y axis with a panel that has one) and an x label with one (or none, when it shares
    the panel below's), and draws at least one curve of the plan."""
    for name, fn in figures.figures_for(any_gait).items():
        fig = fn(any_gait)
        for ax in (a for a in fig.get_axes() if a.get_visible()):
            ylabels = [a.get_ylabel() for a in ax.get_shared_y_axes().get_siblings(ax)]
            assert _unit(ax.get_ylabel()) or (ax.get_ylabel() == "" and any(map(_unit, ylabels))), \
                f"{name}: y label {ax.get_ylabel()!r} without a unit"
            assert ax.get_xlabel() == "" or _unit(ax.get_xlabel()), f"{name}: x label {ax.get_xlabel()!r}"
            assert any(len(ln.get_xdata()) >= 5 for ln in ax.get_lines()), f"{name}: a panel without a curve"


def test_joint_legends_and_curves(any_gait):
    fig = figures.joint_angles(any_gait)
    for ax, side in zip(fig.get_axes(), ("left", "right")):
        joints = any_gait.leg_joints(side)
        assert all(n in _legend_texts(ax) for n in joints)
        for ln, n in zip(_lines(ax, "joint:"), joints):
            np.testing.assert_allclose(ln.get_ydata(), np.degrees(any_gait.traj[f"q_{n}"]))


def test_event_lines_and_readable_labels(any_gait):
    """One dashed line at every distinct event instant, and no two event labels overlap."""
    fig = figures.joint_angles(any_gait)
    r = fig.canvas.get_renderer()
    instants = sorted({round(t, 6) for t in any_gait.events.values()})
    for ax in fig.get_axes():
        xs = sorted(round(float(ln.get_xdata()[0]), 6) for ln in _lines(ax, "event:"))
        assert xs == instants
        for ln in _lines(ax, "event:"):  # each line names an event at its time
            assert any_gait.events[ln.get_gid()[len("event:"):]] == pytest.approx(ln.get_xdata()[0])
        boxes = sorted((t.get_window_extent(r) for t in ax.texts if (t.get_gid() or "").startswith("event_label:")),
                       key=lambda b: b.x0)
        assert len(boxes) >= 3
        assert all(b.x0 >= a.x1 for a, b in zip(boxes, boxes[1:])), "event labels overlap"


def test_double_support_panels(any_gait):
    """One panel per double-support interval, on that interval, with both feet's normal and
    tangential forces from the trajectory."""
    fig = figures.double_support(any_gait)
    runs = double_support_intervals(any_gait)
    axes = [a for a in fig.get_axes() if a.get_visible()]
    assert len(axes) == min(len(runs), MAX_DS_PANELS) >= 1
    tr, t = any_gait.traj, any_gait.t
    for ax in axes:
        t0, t1 = ax.get_xlim()
        run = next(r for r in runs if r[0]["t0"] == pytest.approx(t0) and r[-1]["t1"] == pytest.approx(t1))
        k = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        for side in ("left", "right"):
            (fz,), (ft,) = _lines(ax, f"fz:{side}"), _lines(ax, f"ft:{side}")
            np.testing.assert_allclose(fz.get_ydata(), tr[f"{side}_fz"][k])
            np.testing.assert_allclose(ft.get_ydata(), np.hypot(tr[f"{side}_fx"][k], tr[f"{side}_fy"][k]))
            assert np.all(fz.get_ydata() >= -1e-6)  # both feet press on the ground
        shaded = [p.get_gid() for p in ax.patches if (p.get_gid() or "").startswith("phase:")]
        assert shaded == [f"phase:{ph['name']}" for ph in run]
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "left normal f_z" in legend and "right tangential |f_t|" in legend


def test_stick_figure_over_the_whole_motion(any_gait):
    fig = figures.stick_figure(any_gait, n=6)
    sag, lat = fig.get_axes()
    pel = [ln.get_data() for ln in _lines(sag, "leg:left")]
    assert len(pel) == 6
    assert pel[0][0][0] == pytest.approx(any_gait.traj["base_x"][0])  # first instant: the start
    assert pel[-1][0][0] == pytest.approx(any_gait.traj["base_x"][-1])  # last instant: the end


# ----------------------------------------------------------------------------------------------
# the walk


def test_walk_pieces_named_and_both_legs_untitled(walk):
    fig = figures.joint_angles(walk)
    pieces = walk.pieces
    assert [p[0] for p in pieces] == walk.meta["gait"]["pieces"] == ["start", "c1", "stop"]
    for ax, side in zip(fig.get_axes(), ("left", "right")):
        assert ax.get_title() == f"{side} leg"  # both legs swing in a walk: no stance/swing role
        names = [t.get_text() for t in ax.texts if (t.get_gid() or "").startswith("piece_name:")]
        assert names == ["start", "c1", "stop"]
        assert not [t for t in ax.texts if (t.get_gid() or "").startswith("phase_name:")]
        starts = [float(ln.get_xdata()[0]) for ln in _lines(ax, "piece:")]
        assert starts == pytest.approx([p[1] for p in pieces[1:]])


def test_walk_swing_feet_land_on_their_footholds(walk):
    fig = figures.swing_foot(walk)
    ax, ax_t = fig.get_axes()
    assert walk.swing_sides == ["right", "left"]
    for side in ("left", "right"):
        (sole,) = _lines(ax, f"sole:{side}")
        np.testing.assert_allclose(sole.get_xdata(), walk.kin[f"{side}_sole"][:, 0])
        np.testing.assert_allclose(sole.get_ydata(), walk.kin[f"{side}_sole"][:, 2])
        assert len(_lines(ax_t, f"sole_t:{side}")) == len(_lines(ax_t, f"corner_t:{side}")) == 1
    touchdowns = [ln for ln in _lines(ax, "mark:") if re.search(r"(touchdown|heel_strike)$", ln.get_gid())]
    assert len(touchdowns) == sum(len(swing_intervals(walk, s)) for s in ("left", "right")) == 5  # start 2, c1, stop 2
    holds = [(f["x"], f["side"]) for f in walk.meta["footholds"]]
    for ln in touchdowns:
        x, z = ln.get_xdata()[0], ln.get_ydata()[0]
        assert z < 0.01 and min(abs(x - fx) for fx, _ in holds) < 0.01  # on a foothold
    assert fig.texts[0].get_text().endswith("swing feet (right, left)")


def test_walk_zmp_top_view_below_and_polygons(walk):
    fig = figures.zmp_cog(walk)
    ax_x, ax_y, ax_top = fig.get_axes()
    assert ax_top.get_position().y1 < ax_y.get_position().y0  # the long top view goes below
    filled = [p for p in ax_top.patches if (p.get_gid() or "").startswith("ss_polygon:")]
    assert len(filled) == sum(1 for ph in walk.phases if any(ph["contact"][s] == "none" for s in ("left", "right")))
    prints = [p for p in ax_top.patches if (p.get_gid() or "").startswith("footprint:")]
    assert len(prints) == len(walk.meta["footholds"])


# ----------------------------------------------------------------------------------------------
# the kick


def test_kick_path_reaches_the_ball(kick):
    fig = figures.swing_foot(kick)
    ax, _ = fig.get_axes()
    ball = kick.meta["ball"]["position"]
    (b,) = _lines(ax, "ball")
    assert (b.get_xdata()[0], b.get_ydata()[0]) == pytest.approx((ball[0], ball[2]))
    (toe,) = _lines(ax, "toe:left")
    np.testing.assert_allclose(toe.get_xdata(), edge_midpoint(kick, "left", "toe")[:, 0])
    (hit,) = _lines(ax, "toe_at_ball")
    assert hit.get_xdata()[0] == pytest.approx(ball[0], abs=1e-3)  # the toe is at the ball's x at t4
    assert any("ball" in t for t in _legend_texts(ax))
    assert fig.texts[0].get_text().endswith("kicking foot (left)")
    assert [a.get_title() for a in figures.joint_angles(kick).get_axes()] == ["left leg (kicking)", "right leg (stance)"]


def test_kick_speed_figure(kick, static_plan_dir):
    assert "kick_speed" in figures.figures_for(kick)
    assert "kick_speed" not in figures.figures_for(_load(static_plan_dir))
    fig = figures.kick_speed(kick)
    ax_v, ax_x = fig.get_axes()
    assert ax_v.get_ylabel() == "velocity [m/s]" and ax_x.get_xlabel() == "t [s]" and "[m]" in ax_x.get_ylabel()
    p, t4 = kick.meta["gait"]["parameters"], kick.events["t4_ball"]
    (vx,) = _lines(ax_v, "toe_vx")
    k = int(np.argmin(np.abs(kick.t - t4)))
    assert vx.get_ydata()[k] == pytest.approx(p["kick_speed"], abs=0.05)  # the planned kick speed
    (target,) = _lines(ax_v, "kick_speed_target")
    assert (target.get_xdata()[0], target.get_ydata()[0]) == pytest.approx((t4, p["kick_speed"]))
    (x,) = _lines(ax_x, "toe_x")
    assert x.get_ydata()[k] == pytest.approx(p["ball_x"], abs=1e-3)
    (x_max,) = _lines(ax_x, "x_max")
    assert x_max.get_ydata()[0] == pytest.approx(p["ball_x"] + p["follow_through"])


# ----------------------------------------------------------------------------------------------
# the step over a box


def test_obstacle_box_and_sole_clearance(obstacle):
    box = obstacle.meta["obstacle"]
    fig = figures.swing_foot(obstacle)
    ax, ax_t = fig.get_axes()
    (rect,) = _patches(ax, "obstacle")
    assert (rect.get_x(), rect.get_y()) == pytest.approx((box["x0"], 0.0))
    assert (rect.get_width(), rect.get_height()) == pytest.approx((box["x1"] - box["x0"], box["height"]))
    assert any("obstacle box" in t for t in _legend_texts(ax))
    lines = _lines(ax, f"sole_line:{box['lane']}")
    assert len(lines) >= 3
    for ln in lines:  # the sole's heel-toe line is above the box wherever it is over it
        x, z = ln.get_data()
        xs = np.linspace(max(min(x), box["x0"]), min(max(x), box["x1"]), 20)
        assert np.interp(xs, *(np.array(v)[np.argsort(x)] for v in (x, z))).min() > box["height"]
    (top,) = _lines(ax_t, "obstacle_top")
    assert top.get_ydata()[0] == pytest.approx(box["height"])


def test_obstacle_in_stick_figure_and_top_view(obstacle):
    box = obstacle.meta["obstacle"]
    sag, lat = figures.stick_figure(obstacle).get_axes()
    (r_sag,), (r_lat,) = _patches(sag, "obstacle"), _patches(lat, "obstacle")
    assert r_sag.get_x() == pytest.approx(box["x0"]) and r_lat.get_x() == pytest.approx(box["y0"])
    assert r_lat.get_width() == pytest.approx(box["y1"] - box["y0"])
    top = figures.zmp_cog(obstacle).get_axes()[2]
    (r_top,) = _patches(top, "obstacle")
    assert (r_top.get_x(), r_top.get_y()) == pytest.approx((box["x0"], box["y0"]))
