"""unigait.report.figures on a solved plan directory, checked on the Figure objects (not pixels).

The plan comes from the environment variable UNIGAIT_TEST_PLAN (a plan directory, e.g.
out/static), else from a ``static_plan_dir`` fixture if conftest provides one; without
either the tests are skipped.
"""

from __future__ import annotations

from figure_helpers import legend_texts as _legend_texts
from figure_helpers import lines_with_gid as _lines

import os
from pathlib import Path

import numpy as np
import pytest

figures = pytest.importorskip("unigait.report.figures")

_CACHE: dict[Path, object] = {}


@pytest.fixture
def plan(request):
    env = os.environ.get("UNIGAIT_TEST_PLAN")
    if env:
        d = Path(env)
    else:
        try:
            d = Path(request.getfixturevalue("static_plan_dir"))
        except pytest.FixtureLookupError:
            pytest.skip("no plan directory: set UNIGAIT_TEST_PLAN or provide a static_plan_dir fixture")
    if not (d / "plan.json").is_file():
        pytest.skip(f"{d} is not a plan directory")
    d = d.resolve()
    if d not in _CACHE:
        _CACHE[d] = figures.load_plan(d)
    return _CACHE[d]


def _has_unit(label: str) -> bool:
    return "[" in label and "]" in label


def test_load_plan(plan):
    from matplotlib.figure import Figure  # noqa: F401  (import check of the Agg path)

    assert plan.model.nq == 7 + len(plan.joint_names)
    assert len(plan.t) == len(plan.traj["phase"])
    lim = figures.effort_limits(plan)
    assert set(lim) == set(plan.joint_names) and all(0 < v < 1e6 for v in lim.values())


def test_stick_figure(plan):
    from matplotlib.figure import Figure

    n = 6
    fig = figures.stick_figure(plan, n=n)
    assert isinstance(fig, Figure)
    axes = fig.get_axes()
    assert len(axes) == 2
    assert [a.get_xlabel() for a in axes] == ["x [m]", "y [m]"]
    assert all(a.get_ylabel() == "z [m]" for a in axes)
    for ax in axes:
        assert ax.get_aspect() == 1.0
        assert len(_lines(ax, "torso")) == n
        for side in ("left", "right"):
            assert len(_lines(ax, f"leg:{side}")) == n
            assert len(_lines(ax, f"sole:{side}")) == n
        assert len(_lines(ax, "ground")) == 1
        assert len(_lines(ax, "foothold:")) == len(plan.meta["footholds"])
    # legs are hip-yaw ... sole centre from forward kinematics: the stance sole sits on its foothold
    st = plan.stance
    fh = next(f for f in plan.meta["footholds"] if f["side"] == st)
    leg0 = _lines(axes[0], f"leg:{st}")[0]
    x, z = leg0.get_data()
    assert len(x) == 6  # pelvis, hip yaw, hip, knee, ankle, sole centre
    assert x[-1] == pytest.approx(fh["x"], abs=1e-4) and z[-1] == pytest.approx(0.0, abs=1e-4)
    y, _ = _lines(axes[1], f"leg:{st}")[0].get_data()
    assert y[-1] == pytest.approx(fh["y"], abs=1e-4)
    # the pelvis of the first instant is the CSV base position
    assert x[0] == pytest.approx(plan.traj["base_x"][0]) and z[0] == pytest.approx(plan.traj["base_z"][0])


@pytest.mark.parametrize("fn, col, unit, scale", [("joint_angles", "q", "[deg]", np.degrees(1.0)),
                                                  ("joint_torques", "tau", "[N m]", 1.0)])
def test_joint_panels(plan, fn, col, unit, scale):
    from matplotlib.figure import Figure

    fig = getattr(figures, fn)(plan)
    assert isinstance(fig, Figure)
    axes = fig.get_axes()
    assert len(axes) == 2
    assert unit in axes[0].get_ylabel()
    limits = figures.effort_limits(plan)
    for ax, side in zip(axes, ("left", "right")):
        assert ax.get_xlabel() == "t [s]"
        joints = plan.leg_joints(side)
        jl = _lines(ax, "joint:")
        assert len(jl) == len(joints) == 6
        assert [ln.get_gid()[len("joint:"):] for ln in jl] == joints
        legend = _legend_texts(ax)
        for name in joints:
            assert name in legend
        for ln, name in zip(jl, joints):
            np.testing.assert_allclose(ln.get_ydata(), scale * plan.traj[f"{col}_{name}"])
            np.testing.assert_allclose(ln.get_xdata(), plan.t)
        # events: one dashed line each; double support shaded
        ev = _lines(ax, "event:")
        assert len(ev) == len({round(t, 6) for t in plan.events.values()})  # one line per event instant
        assert all(ln.get_linestyle() == "--" for ln in ev)
        n_ds = sum(all(ph["contact"][s] != "none" for s in ("left", "right")) for ph in plan.phases)
        assert len(ax.patches) >= n_ds
        lim = _lines(ax, "limit:")
        if fn == "joint_torques":
            assert len(lim) == 2 * len(joints)
            for name, ln in zip(joints, jl):
                mine = [x for x in lim if x.get_gid() == f"limit:{name}"]
                assert sorted(float(x.get_ydata()[0]) for x in mine) == pytest.approx([-limits[name], limits[name]])
                assert all(x.get_color() == ln.get_color() for x in mine)
        else:
            assert lim == []


def test_zmp_cog(plan):
    from matplotlib.figure import Figure

    fig = figures.zmp_cog(plan)
    assert isinstance(fig, Figure)
    axes = fig.get_axes()
    assert len(axes) == 3
    ax_x, ax_y, ax_top = axes
    assert ax_x.get_ylabel() == "x [m]" and ax_y.get_ylabel() == "y [m]" and ax_y.get_xlabel() == "t [s]"
    assert ax_top.get_xlabel() == "x [m]" and ax_top.get_ylabel() == "y [m]"
    for ax, c in ((ax_x, "x"), (ax_y, "y")):
        (z,), (g,) = _lines(ax, "zmp"), _lines(ax, "cog")
        np.testing.assert_allclose(z.get_ydata(), plan.traj[f"zmp_{c}"])
        np.testing.assert_allclose(g.get_ydata(), plan.traj[f"com_{c}"])
        assert len(ax.collections) >= 1  # the support-polygon band
        assert "ZMP" in _legend_texts(ax_y)
    (z,), (g,) = _lines(ax_top, "zmp"), _lines(ax_top, "cog")
    np.testing.assert_allclose(z.get_xdata(), plan.traj["zmp_x"])
    np.testing.assert_allclose(g.get_ydata(), plan.traj["com_y"])
    prints = [p for p in ax_top.patches if (p.get_gid() or "").startswith("footprint:")]
    assert len(prints) == len(plan.meta["footholds"])
    assert ax_top.get_aspect() == 1.0


def test_swing_foot(plan):
    from matplotlib.figure import Figure

    fig = figures.swing_foot(plan)
    assert isinstance(fig, Figure)
    ax, ax_t = fig.get_axes()
    assert _has_unit(ax.get_xlabel()) and "[m]" in ax.get_xlabel() and "[m]" in ax.get_ylabel()
    assert ax_t.get_xlabel() == "t [s]" and "[m]" in ax_t.get_ylabel()
    assert plan.swing_sides == [plan.swing]  # a cyclic step: one foot swings
    (sole,), (ankle,) = _lines(ax, f"sole:{plan.swing}"), _lines(ax, f"ankle:{plan.swing}")
    assert _lines(ax, f"sole:{plan.stance}") == []
    assert len(sole.get_xdata()) == len(plan.t) == len(ankle.get_xdata())
    # the swing sole ends on its foothold (the plan's last swing foothold)
    fh = [f for f in plan.meta["footholds"] if f["side"] == plan.swing]
    assert sole.get_xdata()[-1] == pytest.approx(max(f["x"] for f in fh), abs=1e-4)
    assert sole.get_ydata()[-1] == pytest.approx(0.0, abs=1e-4)
    legend = _legend_texts(ax)
    assert f"{plan.swing} sole centre" in legend and f"{plan.swing} ankle" in legend
    assert "touchdown" in legend and "apex" in legend
    (lowest,) = _lines(ax_t, f"corner_t:{plan.swing}")
    np.testing.assert_allclose(lowest.get_ydata(), plan.kin[f"{plan.swing}_corners"][:, :, 2].min(axis=1))
    assert [p for p in ax.patches if p.get_gid() == "obstacle"] == []  # no box in this plan


def test_contact_forces(plan):
    from matplotlib.figure import Figure

    fig = figures.contact_forces(plan)
    assert isinstance(fig, Figure)
    ax, ax_t = fig.get_axes()  # normal forces; tangential forces below (sharing the time axis)
    assert ax_t.get_xlabel() == "t [s]" and "[N]" in ax.get_ylabel()
    for side in ("left", "right"):
        (ln,) = _lines(ax, f"fz:{side}")
        np.testing.assert_allclose(ln.get_ydata(), plan.traj[f"{side}_fz"])
    legend = _legend_texts(ax)
    assert "left f_z" in legend and "right f_z" in legend and "double support" in legend


def test_every_axis_has_units(plan):
    for name, fn in figures.FIGURES.items():
        fig = fn(plan)
        for ax in fig.get_axes():
            for lab in (ax.get_xlabel(), ax.get_ylabel()):
                assert lab == "" or _has_unit(lab), f"{name}: axis label {lab!r} has no unit"
            assert _has_unit(ax.get_ylabel()), f"{name}: y axis without a unit"


def test_save_all(plan, tmp_path):
    paths = figures.save_all(plan, tmp_path / "figs", prefix="t_")
    assert list(figures.figures_for(plan)) == list(figures.FIGURES)  # no ball: no kick-speed figure
    assert len(paths) == len(figures.FIGURES)
    for p in paths:
        p = Path(p)
        assert p.parent == tmp_path / "figs" and p.name.startswith("t_") and p.suffix == ".png"
        data = p.read_bytes()
        assert len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"
