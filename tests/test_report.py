"""``unigait report``: figures (checked on the matplotlib objects), the 3D scene, the HTML page, bad
input, and the page in headless Chromium (no console errors, a non-blank 3D canvas, play moves it).

Tests that need a solved plan use the session fixture ``static_plan_dir`` (it
plans the static preset) or, if set, the plan directory in $UNIGAIT_TEST_PLAN.  They never
write into that directory.  The bad-input tests build deliberately broken directories.
"""

from __future__ import annotations

from figure_helpers import legend_texts as _legend_texts
from figure_helpers import lines_with_gid as _lines

import base64
import io
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from unigait import io as uio
from unigait.cli import main
from unigait.report import figures
from unigait.report.scene import frame_indices, quat_to_matrix, visual_shapes

KID13_URDF = Path(__file__).parents[1] / "src/unigait/robot/data/kid13/kid13.urdf"


# ----------------------------------------------------------------------------------------------
# fixtures


@pytest.fixture(scope="session")
def plan_dir(request) -> Path:
    env = os.environ.get("UNIGAIT_TEST_PLAN")
    d = Path(env) if env else Path(request.getfixturevalue("static_plan_dir"))
    assert (d / "plan.json").is_file(), f"{d} is not a plan directory"
    return d.resolve()


@pytest.fixture(scope="session")
def plan(plan_dir):
    return figures.load_plan(plan_dir)


@pytest.fixture(scope="session")
def plan_b(plan_dir, tmp_path_factory):
    """The same solved plan in a second directory: a real plan to overlay (A vs B)."""
    d = tmp_path_factory.mktemp("b") / "static_copy"
    shutil.copytree(plan_dir, d, ignore=shutil.ignore_patterns("report.html"))
    return figures.load_plan(d)


@pytest.fixture(scope="session")
def report_file(plan_dir, tmp_path_factory) -> Path:
    """The report ``unigait plan`` wrote into the static plan's directory; for a plan given by
    $UNIGAIT_TEST_PLAN, one written here by ``unigait report``."""
    if not os.environ.get("UNIGAIT_TEST_PLAN"):
        assert (plan_dir / "report.html").is_file(), "unigait plan wrote no report.html"
        return plan_dir / "report.html"
    out = tmp_path_factory.mktemp("report") / "report.html"
    assert main(["report", str(plan_dir), "--out", str(out)]) == 0
    return out


def _unit(label: str) -> bool:
    return re.search(r"\[[^\]]+\]", label) is not None


# ----------------------------------------------------------------------------------------------
# bad input (no solved plan needed: deliberately broken directories)


def _plan_shaped(d: Path, rows: int | None = None, t_end: float | None = None) -> Path:
    """A directory with a real plan.json of kid13's static schedule (no solve) and robot files,
    and, if ``rows`` is given, a trajectory.csv of that many rows over [0, t_end] with zero values:
    deliberately not a complete plan, for the refusal tests only."""
    from unigait.gait.params import make_params
    from unigait.gait.schedule import cyclic_schedule
    from unigait.robot import load_robot

    d.mkdir(parents=True)
    robot = load_robot("kid13")
    sched = cyclic_schedule(robot, make_params("static"))
    meta = {"format": uio.FORMAT, "format_version": uio.FORMAT_VERSION, "robot": uio.robot_section(robot),
            "gait": {"kind": "cyclic", "preset": "static"}, **sched.to_dict()}
    meta["robot"].update(uio.copy_robot(robot, d))
    uio.write_json(d / "plan.json", meta)
    if rows is not None:
        cols = uio.csv_columns(robot.joint_names)
        lines = [",".join(cols)]
        for t in np.linspace(0.0, t_end, rows):
            vals = ["0"] * len(cols)
            vals[0], vals[1] = f"{t:.6f}", sched.phases[0].name
            vals[cols.index("base_qw")] = "1"
            lines.append(",".join(vals))
        (d / "trajectory.csv").write_text("\n".join(lines) + "\n")
    return d


def _listing(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def _refused(capsys, argv, *needles):
    code = main(argv)
    err = capsys.readouterr().err
    assert code != 0, "a bad plan directory was accepted"
    for n in needles:
        assert n in err, f"error message {err!r} does not name {n!r}"
    return err


def test_report_on_a_directory_that_is_not_a_plan(tmp_path, capsys):
    d = tmp_path / "notaplan"
    d.mkdir()
    (d / "notes.txt").write_text("hello")
    _refused(capsys, ["report", str(d)], str(d), "plan.json")
    assert sorted(p.name for p in d.iterdir()) == ["notes.txt"]


def test_report_on_a_missing_directory(tmp_path, capsys):
    _refused(capsys, ["report", str(tmp_path / "nowhere")], "nowhere", "not a directory")
    assert list(tmp_path.iterdir()) == []


def test_report_without_trajectory(tmp_path, capsys):
    d = _plan_shaped(tmp_path / "p")
    (d / "report.html").write_text("an older report")
    before = _listing(d)
    _refused(capsys, ["report", str(d)], str(d / "trajectory.csv"), "missing")
    assert _listing(d) == before  # the old report is untouched, no temporary file is left


def test_report_with_trajectory_cut_mid_row(tmp_path, capsys):
    d = _plan_shaped(tmp_path / "p", rows=50, t_end=0.049)
    text = (d / "trajectory.csv").read_text()
    (d / "trajectory.csv").write_text(text[: len(text) - 37])  # cut inside the last row
    before = _listing(d)
    _refused(capsys, ["report", str(d)], str(d / "trajectory.csv"), "truncated")
    assert _listing(d) == before


def test_report_with_trajectory_cut_at_a_row_boundary(tmp_path, capsys):
    d = _plan_shaped(tmp_path / "p", rows=50, t_end=0.049)  # well-formed rows, but the plan runs to 1 s
    before = _listing(d)
    err = _refused(capsys, ["report", str(d)], str(d / "trajectory.csv"), "truncated")
    assert "0.049" in err
    assert _listing(d) == before


def test_check_trajectory_accepts_exactly_the_plan_span(tmp_path):
    d = _plan_shaped(tmp_path / "p", rows=11, t_end=1.0)
    meta = uio.read_plan(d)
    traj = uio.read_trajectory(d / "trajectory.csv", meta["robot"]["joint_names"])
    figures.check_trajectory(d / "trajectory.csv", meta, traj)  # spans [0, 1] s: accepted
    traj["t"][3] = traj["t"][2]
    with pytest.raises(uio.PlanFileError, match="increase"):
        figures.check_trajectory(d / "trajectory.csv", meta, traj)


# ----------------------------------------------------------------------------------------------
# scene helpers that need no plan


def test_frame_indices_pick_nearest_rows_and_the_last():
    t = np.concatenate([np.arange(0, 1001) / 1000.0, [0.3333]])
    t.sort()
    idx = frame_indices(t, fps=50.0)
    assert idx[0] == 0 and idx[-1] == len(t) - 1
    assert len(idx) == 51
    assert np.max(np.abs(t[idx] - np.arange(51) / 50.0)) < 1e-9


def test_quat_to_matrix():
    q = np.array([[0.0, 0.0, np.sin(0.25), np.cos(0.25)], [0.0, 0.0, 0.0, 2.0]])  # yaw 0.5 rad; unnormalised
    R = quat_to_matrix(q)
    c, s = np.cos(0.5), np.sin(0.5)
    np.testing.assert_allclose(R[0], [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(R[1], np.eye(3), atol=1e-12)


def test_visual_shapes_of_kid13():
    shapes = visual_shapes(KID13_URDF)
    torso = [s for s in shapes if s["link"] == "torso"]
    assert len(torso) == 6
    assert torso[0]["kind"] == "box" and torso[0]["size"] == [0.1, 0.18, 0.2] and torso[0]["p"] == [0, 0, 0.1]
    assert torso[0]["rgb"] == [0.75, 0.75, 0.78]  # material by name
    arm = next(s for s in torso if s["kind"] == "cylinder")
    assert arm["size"] == [0.02, 0.24]
    assert {s["link"] for s in shapes} >= {"l_foot", "r_foot", "l_thigh", "r_shank"}


# ----------------------------------------------------------------------------------------------
# figures (a solved plan)


def test_phases_shaded_and_named(plan):
    fig = figures.joint_angles(plan)
    names = [ph["name"] for ph in plan.phases]
    for ax in fig.get_axes():
        shaded = [p.get_gid() for p in ax.patches if (p.get_gid() or "").startswith("phase:")]
        assert shaded == [f"phase:{n}" for n in names]
        written = [t.get_text() for t in ax.texts if (t.get_gid() or "").startswith("phase_name:")]
        assert written == names
        legend = _legend_texts(ax)
        assert "double support" in legend and "single support" in legend
        ev = _lines(ax, "event:")
        assert [ln.get_gid() for ln in ev] == [f"event:{e}" for e in sorted(plan.events, key=plan.events.get)]
        for ln in ev:
            assert ln.get_xdata()[0] == pytest.approx(plan.events[ln.get_gid()[6:]])


def test_torque_limits_and_joint_legends(plan):
    fig = figures.joint_torques(plan)
    limits = figures.effort_limits(plan)
    for ax, side in zip(fig.get_axes(), ("left", "right")):
        joints = plan.leg_joints(side)
        assert "[N m]" in ax.get_ylabel() and ax.get_xlabel() == "t [s]"
        assert all(n in _legend_texts(ax) for n in joints)
        assert len(_lines(ax, "joint:")) == 6
        for n in joints:
            ys = sorted(float(ln.get_ydata()[0]) for ln in _lines(ax, f"limit:{n}"))
            assert ys == pytest.approx([-limits[n], limits[n]])
        lo, hi = ax.get_ylim()
        assert hi >= max(limits[n] for n in joints) and lo <= -max(limits[n] for n in joints)  # limits in view


def test_contact_forces_normal_and_tangential(plan):
    fig = figures.contact_forces(plan)
    ax, ax_t = fig.get_axes()
    assert "[N]" in ax.get_ylabel() and "[N]" in ax_t.get_ylabel() and ax_t.get_xlabel() == "t [s]"
    mu = plan.meta["gait"]["parameters"]["friction"]
    for side in ("left", "right"):
        (ft,) = _lines(ax_t, f"ft:{side}")
        np.testing.assert_allclose(ft.get_ydata(), np.hypot(plan.traj[f"{side}_fx"], plan.traj[f"{side}_fy"]))
        (fr,) = _lines(ax_t, f"friction:{side}")
        np.testing.assert_allclose(fr.get_ydata(), mu * plan.traj[f"{side}_fz"])
    legend = _legend_texts(ax_t)
    assert "left |f_t|" in legend and any("μ f_z" in t for t in legend)


def test_stick_figure_has_both_views(plan):
    fig = figures.stick_figure(plan, n=5)
    sag, lat = fig.get_axes()
    assert sag.get_xlabel() == "x [m]" and lat.get_xlabel() == "y [m]"
    assert "lateral" in lat.get_title() and "sagittal" in sag.get_title()
    for ax in (sag, lat):
        assert len(_lines(ax, "leg:left")) == len(_lines(ax, "leg:right")) == len(_lines(ax, "torso")) == 5
        assert len(_lines(ax, "ground")) == 1


def test_every_figure_axis_has_units(plan, plan_b):
    made = [(n, fn(plan)) for n, fn in figures.FIGURES.items()]
    made += [(n, fn(plan, plan_b)) for n, fn in figures.COMPARE.items()]
    for name, fig in made:
        for ax in fig.get_axes():
            assert _unit(ax.get_ylabel()), f"{name}: y label {ax.get_ylabel()!r} without a unit"
            assert ax.get_xlabel() == "" or _unit(ax.get_xlabel()), f"{name}: x label {ax.get_xlabel()!r}"


@pytest.mark.parametrize("fn, col, scale", [("compare_joint_angles", "q", np.degrees(1.0)),
                                            ("compare_joint_torques", "tau", 1.0)])
def test_compare_joints_overlay_both_plans(plan, plan_b, fn, col, scale):
    fig = getattr(figures, fn)(plan, plan_b)
    for ax, side in zip(fig.get_axes(), ("left", "right")):
        assert ax.get_xlabel() == "share of the motion [%]"
        joints = plan.leg_joints(side)
        for k, p in enumerate((plan, plan_b)):
            lines = _lines(ax, f"joint:{k}:")
            assert [ln.get_gid() for ln in lines] == [f"joint:{k}:{n}" for n in joints]
            for ln, n in zip(lines, joints):
                np.testing.assert_allclose(ln.get_ydata(), scale * p.traj[f"{col}_{n}"])
                x = ln.get_xdata()
                assert x[0] == pytest.approx(0.0) and x[-1] == pytest.approx(100.0)
                assert ln.get_linestyle() == ("-" if k == 0 else "--")
        legend = _legend_texts(ax)
        assert all(n in legend for n in joints)
        labels = figures.plan_labels([plan, plan_b])
        assert f"A: {labels[0]}" in legend and f"B: {labels[1]}" in legend
        assert len(_lines(ax, "event1:")) == len(_lines(ax, "event:")) > 0  # both plans' events
    assert labels[0] != labels[1]


def test_compare_zmp_and_sticks(plan, plan_b):
    fig = figures.compare_zmp_cog(plan, plan_b)
    _, ax_y, ax_top = fig.get_axes()
    for k, p in enumerate((plan, plan_b)):
        (z,) = _lines(ax_top, f"zmp:{k}")
        np.testing.assert_allclose(z.get_ydata(), p.traj["zmp_y"])
        (g,) = _lines(ax_y, f"cog:{k}")
        np.testing.assert_allclose(g.get_ydata(), p.traj["com_y"])
        prints = [q for q in ax_top.patches if (q.get_gid() or "").startswith("footprint:") and
                  q.get_gid().endswith(f":{k}")]
        assert len(prints) == len(p.meta["footholds"])
    assert ax_top.get_aspect() == 1.0
    fig = figures.compare_stick_figure(plan, plan_b, n=4)
    axes = fig.get_axes()
    assert len(axes) == 4
    assert [a.get_title()[:2] for a in axes] == ["A:", "A:", "B:", "B:"]
    assert axes[0].get_xlim() == axes[2].get_xlim()  # same scale
    assert all(len(_lines(a, "torso")) == 4 for a in axes)


# ----------------------------------------------------------------------------------------------
# scene and report


def test_scene_follows_the_plan(plan):
    from unigait.report.scene import build_scene

    sc = build_scene(plan)
    ticks = (plan.t[-1] - plan.t[0]) * 50.0  # 50 frames per second, plus the last row if off the grid
    n = int(np.floor(ticks + 1e-9)) + 1 + (abs(ticks - round(ticks)) > 1e-6)
    assert len(sc["t"]) == len(sc["poses"]) == len(sc["phase"]) == n
    assert sc["t"][0] == plan.t[0] and sc["t"][-1] == pytest.approx(plan.t[-1])
    P = np.array(sc["poses"])  # frames x bodies x 12
    assert P.shape[1:] == (len(sc["bodies"]), 12)
    k = [int(np.argmin(np.abs(plan.t - t))) for t in sc["t"]]
    # the root body is the CSV base pose
    np.testing.assert_allclose(P[:, 0, 0], plan.traj["base_x"][k], atol=1e-5)
    np.testing.assert_allclose(P[:, 0, 2], plan.traj["base_z"][k], atol=1e-5)
    # forward kinematics agrees with Pinocchio's (figures) at the stance sole, which stays on its foothold
    st = plan.stance
    foot = sc["bodies"].index(plan.meta["robot"]["feet"][st]["link"])
    c = np.array(plan.meta["robot"]["feet"][st]["sole"]["center"])
    sole = P[:, foot, :3] + np.einsum("fij,j->fi", P[:, foot, 3:].reshape(-1, 3, 3), c)
    np.testing.assert_allclose(sole, plan.kin[f"{st}_sole"][k], atol=2e-5)
    assert len(sc["footholds"]) == len(plan.meta["footholds"])
    assert sc["extent"][4] > P[:, :, 2].max()  # the head is above every body origin


def test_report_page(report_file, plan):
    from PIL import Image

    html = report_file.read_text()
    assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>")
    assert "http://" not in html and "https://" not in html  # nothing loaded from outside
    imgs = re.findall(r'<img id="([^"]+)" src="data:(image/[a-z]+);base64,([^"]+)"', html)
    ids = [i for i, _, _ in imgs]
    assert ids == ["animation", *(f"fig-{k}" for k in figures.figures_for(plan))]  # no sim.json: no replay images
    assert 'id="no-sim"' in html and "unigait simulate" in html
    for gid, mime, b64 in imgs:
        im = Image.open(io.BytesIO(base64.b64decode(b64)))
        assert im.format == ("GIF" if gid == "animation" else "PNG")
        assert im.size[0] > 300
    gif = Image.open(io.BytesIO(base64.b64decode(imgs[0][2])))
    assert gif.n_frames > 10
    scene = json.loads(re.search(r'<script type="application/json" id="unigait-scene">(.*?)</script>', html,
                                 re.DOTALL).group(1))
    assert len(scene["scenes"]) == 1 and len(scene["scenes"][0]["poses"]) > 10
    for p in plan.meta["gait"]["parameters"]:
        assert f"<code>{p}</code>" in html
    assert plan.meta["solver"]["status"] in html
    ver = plan.meta.get("verification")
    if ver:
        rows = re.search(r'<table class="verification">(.*?)</table>', html, re.DOTALL).group(1)
        assert rows.count("<tr") == len(ver["checks"]) + 1
        for c in ver["checks"]:
            assert c["name"] in rows
    else:
        assert 'id="not-verified"' in html


def test_report_verification_table(plan_dir, tmp_path):
    """A plan whose plan.json carries the verifier's report (run here on a copy) gets one table row
    per check, failing checks marked, and the status badge says which."""
    from unigait.verify import verify_plan

    d = tmp_path / "verified"
    shutil.copytree(plan_dir, d, ignore=shutil.ignore_patterns("report.html"))
    ver = verify_plan(d)
    meta = json.loads((d / "plan.json").read_text())
    meta["verification"] = ver
    uio.write_json(d / "plan.json", meta)
    assert main(["report", str(d), "--no-animation"]) == 0
    html = (d / "report.html").read_text()
    table = re.search(r'<table class="verification">(.*?)</table>', html, re.DOTALL).group(1)
    rows = re.findall(r"<tr( class=\"fail\")?><td>([^<]*)</td>", table)
    assert [name for _, name in rows] == [c["name"] for c in ver["checks"]]
    assert [bool(f) for f, _ in rows] == [not c["pass"] for c in ver["checks"]]
    badge = re.search(r'id="verification-status-0">([^<]*)<', html).group(1)
    n_bad = sum(not c["pass"] for c in ver["checks"])
    assert badge == (f"verification FAILED ({n_bad} of {len(ver['checks'])} checks)" if n_bad
                     else f"verified ({len(ver['checks'])} checks passed)")
    assert 'id="not-verified"' not in html


def test_report_compares_two_plans(plan_dir, plan_b, tmp_path):
    out = tmp_path / "cmp.html"
    assert main(["report", str(plan_dir), str(plan_b.directory), "--out", str(out), "--no-animation"]) == 0
    html = out.read_text()
    for key in figures.COMPARE:
        assert f'id="fig-{key}"' in html
    for key in figures.FIGURES:
        assert f'id="fig-a-{key}"' in html and f'id="fig-b-{key}"' in html
    scene = json.loads(re.search(r'id="unigait-scene">(.*?)</script>', html, re.DOTALL).group(1))
    assert len(scene["scenes"]) == 2
    (_, dy0), (_, dy1) = scene["offsets"]
    assert dy1 < dy0 - 0.2  # side by side, not on top of each other
    assert 'id="no-animation"' in html
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp.html"]  # no temporary file left


def test_report_with_a_second_directory_that_is_not_a_plan(plan_dir, tmp_path, capsys):
    out = tmp_path / "r.html"
    _refused(capsys, ["report", str(plan_dir), str(tmp_path / "b"), "--out", str(out)], str(tmp_path / "b"))
    assert list(tmp_path.iterdir()) == []


def test_report_default_location_replaces_atomically(plan_dir, tmp_path):
    d = tmp_path / "copy"
    shutil.copytree(plan_dir, d, ignore=shutil.ignore_patterns("report.html"))
    (d / "report.html").write_text("old")
    assert main(["report", str(d), "--no-animation"]) == 0
    assert (d / "report.html").read_text().startswith("<!DOCTYPE html>")
    assert not [p for p in d.iterdir() if p.name.startswith(".")]


# ----------------------------------------------------------------------------------------------
# the page in a real browser


def _chromium():
    from cdp import Chromium, find_chromium

    if find_chromium() is None:
        if os.environ.get("CI"):
            pytest.fail("chromium missing under CI: .ci/run should have installed it (tools/ensure_chromium.sh)")
        pytest.skip("chromium not installed (tools/ensure_chromium.sh installs it)")
    pytest.importorskip("websockets")
    return Chromium(width=1280, height=900)


def _pixels(png: bytes, box: dict) -> np.ndarray:
    """RGB pixels (int) of a viewport screenshot, cropped to a viewport-relative CSS box (scale 1)."""
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    x, y = round(box["x"]), round(box["y"])
    return a[max(y, 0):y + round(box["height"]), max(x, 0):x + round(box["width"])]


def test_report_in_headless_chromium(report_file, plan, tmp_path):
    with _chromium() as cr:
        cr.navigate(report_file.resolve().as_uri())
        cr.pump(0.5)
        assert cr.errors() == []
        # every embedded image decodes; nothing was fetched from anywhere
        assert cr.evaluate("Array.from(document.images).every(i => i.complete && i.naturalWidth > 0)")
        assert cr.evaluate("document.images.length") == 1 + len(figures.figures_for(plan))
        assert cr.evaluate("performance.getEntriesByType('resource').filter(e => !e.name.startsWith('data:'))"
                           ".length") == 0
        box = cr.evaluate("(() => { const c = document.getElementById('view3d'); c.scrollIntoView();"
                          " const r = c.getBoundingClientRect(); const b = document.getElementById('play')"
                          ".getBoundingClientRect(); return {x: r.x, y: r.y, width: r.width, height: r.height,"
                          " px: b.x + b.width / 2, py: b.y + b.height / 2}; })()")
        cr.pump(0.3)
        shot = cr.screenshot()
        (tmp_path / "before.png").write_bytes(shot)
        a = _pixels(shot, box)
        assert a.shape[0] > 300 and a.shape[1] > 500
        # non-blank: the robot's shaded faces are darker than any background and ground pixel, and
        # bring many colours (the background gradient and the ground alone have a few dozen)
        robot = a.max(axis=2) < 200
        assert robot.mean() > 0.02, "the 3D canvas shows no robot"
        assert len(np.unique(a.reshape(-1, 3), axis=0)) > 200
        assert cr.evaluate("window.unigaitViewer.time") == 0
        cr.click(box["px"], box["py"])  # press play
        cr.pump(0.8)
        assert cr.evaluate("document.getElementById('play').textContent") == "Pause"
        t = cr.evaluate("window.unigaitViewer.time")
        assert t > 0.2
        assert cr.evaluate("Number(document.getElementById('time').value)") == pytest.approx(t, abs=0.1)
        b = _pixels(cr.screenshot(), box)
        changed = np.abs(a - b).sum(axis=2) > 30
        assert changed.mean() > 0.002, "pressing play did not move the robot"
        cr.click(box["px"], box["py"])  # pause: the robot stops
        cr.pump(0.2)
        t1 = cr.evaluate("window.unigaitViewer.time")
        cr.pump(0.4)
        assert cr.evaluate("window.unigaitViewer.time") == t1
        assert cr.errors() == []
