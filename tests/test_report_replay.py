"""The report's MuJoCo replay section, and the report ``unigait plan`` writes: by default, not with
--no-report, and a report that fails after a verified plan.

The replay comes from a copy of the static plan (session fixture ``static_plan_dir``) replayed by
the real ``unigait.sim.replay.simulate`` for one cycle with video; the tests then change copies of
its sim.json (a fall, no video, missing keys, a truncated file) to check what the page says.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede the first mujoco import

from figure_helpers import lines_with_gid as _lines

import base64
import json
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from unigait import cli
from unigait.cli import main
from unigait.report import figures
from unigait.report.replay import load_sim, replay_zmp, summary_rows

IMG = re.compile(r'<img id="([^"]+)" src="data:image/[a-z]+;base64,([^"]+)"')


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("report.html"))
    return dst


@pytest.fixture(scope="module")
def replayed(static_plan_dir, tmp_path_factory) -> Path:
    """A copy of the static plan with a one-cycle MuJoCo replay and its pictures (sim.json,
    sim_strip.png, sim.gif), as ``unigait simulate DIR --cycles 1 --video`` writes them."""
    pytest.importorskip("mujoco")
    from unigait.sim.render import RenderError
    from unigait.sim.replay import simulate

    d = _copy(static_plan_dir, tmp_path_factory.mktemp("replay") / "static")
    try:
        simulate(d, cycles=1, video=True, verbose=False)
    except RenderError as exc:
        pytest.skip(str(exc))
    return d


def _section(html: str) -> str:
    return html[html.index('id="replay"'):html.index('id="parameters"')]


def _report(d: Path, out: Path) -> str:
    assert main(["report", str(d), "--out", str(out), "--no-animation"]) == 0
    return _section(out.read_text())


def _rewrite_sim(d: Path, change) -> None:
    sim = json.loads((d / "sim.json").read_text())
    (d / "sim.json").write_text(json.dumps(change(sim)))


# ----------------------------------------------------------------------------------------------
# the replay section


def test_replay_section_summary_pictures_and_zmp(replayed, tmp_path):
    sec = _report(replayed, tmp_path / "r.html")
    sim = json.loads((replayed / "sim.json").read_text())
    rows = dict(re.findall(r"<tr><td>([^<]*)</td><td>(.*?)</td></tr>", sec))
    assert rows["stayed up"] == ("<b>yes</b>" if sim["stayed_up"] else "<b>NO</b>")
    assert rows["fell"] == "no" if sim["stayed_up"] else sim["fall"]["what"] in rows["fell"]
    d = sim["distance"]
    assert f"{d['walked_m']:.3f} m of {d['planned_m']:.3f} m planned" in rows["distance walked (base x)"]
    assert f"{1000 * sim['slip']['max_m']:.1f} mm" in rows["foot slip (flat foot, max)"]
    assert f"peak {sim['tracking']['peak_rad']:.4f} rad ({sim['tracking']['peak_joint']}" in rows["joint tracking error"]
    imgs = dict(IMG.findall(sec))
    assert list(imgs) == ["sim-strip", "sim-gif", "fig-sim_zmp"]
    assert base64.b64decode(imgs["sim-strip"]) == (replayed / "sim_strip.png").read_bytes()
    assert base64.b64decode(imgs["sim-gif"]) == (replayed / "sim.gif").read_bytes()
    assert 'id="no-sim"' not in sec


def test_replay_zmp_figure_draws_sim_json_series(replayed):
    plan, sim = figures.load_plan(replayed), load_sim(replayed)
    fig = replay_zmp(plan, sim)
    s = sim["series"]
    for ax, j, c in zip(fig.get_axes(), (0, 1), "xy"):
        assert ax.get_ylabel() == f"ZMP {c} [m]"
        (meas,), (ref,) = _lines(ax, f"sim_zmp_measured:{c}"), _lines(ax, f"sim_zmp_planned:{c}")
        np.testing.assert_allclose(meas.get_xdata(), s["t"])
        np.testing.assert_allclose(meas.get_ydata(), [np.nan if r[j] is None else r[j] for r in s["zmp_measured"]])
        np.testing.assert_allclose(ref.get_ydata(), [r[j] for r in s["zmp_planned"]])
        assert _lines(ax, "fall") == []  # it stayed up
    assert fig.get_axes()[1].get_xlabel() == "replay time t [s]"


def test_replay_fall_is_marked(replayed):
    plan, sim = figures.load_plan(replayed), load_sim(replayed)
    sim |= {"stayed_up": False, "fall": {"t": 0.5, "what": "torso tilted 0.6 rad from vertical"}}
    (fall,) = _lines(replay_zmp(plan, sim).get_axes()[0], "fall")
    assert fall.get_xdata()[0] == 0.5
    rows = dict(summary_rows(sim))
    assert rows["stayed up"] == "<b>NO</b>" and rows["fell"] == "at t = 0.500 s: torso tilted 0.6 rad from vertical"


def test_replay_without_video_or_keys(replayed, tmp_path):
    d = _copy(replayed, tmp_path / "novideo")
    _rewrite_sim(d, lambda s: {k: v for k, v in s.items() if k != "video"})  # a replay without --video
    sec = _report(d, tmp_path / "a.html")
    assert 'id="sim-no-video"' in sec and "--video" in sec and "earlier replay" in sec
    assert [i for i, _ in IMG.findall(sec)] == ["fig-sim_zmp"]  # the older pictures are not shown
    _rewrite_sim(d, lambda s: {"format": s["format"], "stayed_up": True})  # keys this report does not know
    sec = _report(d, tmp_path / "b.html")
    assert "n/a" in sec and 'id="sim-no-series"' in sec and IMG.findall(sec) == []


def test_truncated_sim_json_is_refused(replayed, tmp_path, capsys):
    d = _copy(replayed, tmp_path / "cut")
    text = (d / "sim.json").read_text()
    (d / "sim.json").write_text(text[: len(text) // 2])
    before = sorted(p.name for p in d.iterdir())
    assert main(["report", str(d)]) == 2
    assert str(d / "sim.json") in capsys.readouterr().err
    assert sorted(p.name for p in d.iterdir()) == before  # no report.html, no temporary file


# ----------------------------------------------------------------------------------------------
# the report of `unigait plan`


def test_plan_writes_its_report_unless_told_not_to(static_plan_dir, walk_plan_dir, kick_plan_dir):
    html = (static_plan_dir / "report.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>")
    assert 'id="no-sim"' in _section(html)  # a fresh plan has no replay yet: the page says how to make one
    for d in (walk_plan_dir, kick_plan_dir):  # planned with --no-report
        assert not (d / "report.html").exists()


def _planned(d: Path, *flags: str):
    """cli._planned (what every `unigait plan` ends with) on the plan in ``d``."""
    meta = json.loads((d / "plan.json").read_text())
    res = SimpleNamespace(out=d, verification=meta["verification"], summary="(summary)")
    return cli._planned(res, cli.build_parser().parse_args(["plan", "cyclic", "--out", str(d), *flags]))


def test_report_failure_after_a_verified_plan(static_plan_dir, tmp_path, capsys, monkeypatch):
    """A report that fails after the plan is written leaves the plan as it is, no report.html and no
    temporary file, and exits with status 3 and a warning that says so."""
    d = _copy(static_plan_dir, tmp_path / "p")
    before = {p.name: p.read_bytes() for p in d.iterdir()}

    def broken(plan):
        raise RuntimeError("figure exploded")

    monkeypatch.setitem(figures.FIGURES, "joint_angles", broken)
    assert _planned(d, "--no-animation") == cli.REPORT_FAILED == 3
    err = capsys.readouterr().err
    for needle in (f"{d}/ is complete and verified", "RuntimeError: figure exploded", f"unigait report {d}"):
        assert needle in err
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before
    assert _planned(d, "--no-report") == 0 and not (d / "report.html").exists()
    monkeypatch.undo()
    assert _planned(d, "--no-animation") == 0
    assert "report written to" in capsys.readouterr().out and (d / "report.html").is_file()


def test_kick_report_page(kick_plan_dir, tmp_path):
    out = tmp_path / "kick.html"
    assert main(["report", str(kick_plan_dir), "--out", str(out), "--no-animation"]) == 0
    ids = [i for i, _ in IMG.findall(out.read_text())]
    assert ids == [f"fig-{k}" for k in figures.figures_for(figures.load_plan(kick_plan_dir))]
    assert "fig-kick_speed" in ids
