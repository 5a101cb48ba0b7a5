"""``unigait report DIR [DIR_B]``: one self-contained HTML page of a plan, or of two side by side.

The page holds the gait parameters, the solver summary, the verification table (every check's worst
value, margin to its tolerance, time and pass), the phases and events, every figure of
``unigait.report.figures.figures_for`` (PNG, base64-embedded), an animated GIF of the robot, an
interactive 3D view (orbit, play/pause, time slider; ``viewer.js``, a canvas renderer shipped in
this package) and the MuJoCo replay when the directory has one (``unigait.report.replay``).
Nothing is loaded from outside the file, so it works offline.  With two plans the comparison
figures overlay them and the 3D view shows both robots side by side.

The page is written to a temporary file beside the target and renamed into place, so a failed or
interrupted run leaves no half-written report (and an older report stays as it was).

    write_report(["out/static"])                       # -> out/static/report.html
    write_report(["out/static", "out/dynamic"], "cmp.html")
"""

from __future__ import annotations

import datetime as _dt
import itertools
import json
import os
import tempfile
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from unigait import __version__
from unigait.errors import UnigaitError
from unigait.report import animation as anim
from unigait.report import figures as figs
from unigait.report.markup import esc, figure_block, figure_png, img, num, table
from unigait.report.replay import replay_section
from unigait.report.scene import FPS, build_scene

#: Lateral gap [m] between two robots in the 3D view and the GIF.
SIDE_BY_SIDE_GAP = 0.25


class ReportError(UnigaitError):
    """The report cannot be written where asked."""


# ----------------------------------------------------------------------------------------------
# sections


def _status(plan: figs.Plan) -> tuple[str, str]:
    """(css class, text) of a plan's verification state."""
    ver = plan.meta.get("verification")
    if not ver or "checks" not in ver:
        return "warn", "not verified"
    bad = [c for c in ver["checks"] if not c.get("pass")]
    if bad:
        return "bad", f"verification FAILED ({len(bad)} of {len(ver['checks'])} checks)"
    return "ok", f"verified ({len(ver['checks'])} checks passed)"


def _header(plans: list[figs.Plan], names: list[str]) -> str:
    parts = []
    for k, (p, nm) in enumerate(zip(plans, names)):
        r, g, sv = p.meta["robot"], p.meta.get("gait", {}), p.meta.get("solver", {})
        cls, text = _status(p)
        scls = "ok" if str(sv.get("status", "")).startswith("Solve_Succeeded") else "warn"
        tag = f"{'AB'[k]}: " if len(plans) > 1 else ""
        dur = p.phases[-1]["t1"] - p.phases[0]["t0"]
        parts.append(
            f'<div class="card"><h2>{esc(tag + nm)}</h2><p>{esc(p.directory)}</p>'
            f"<p>robot <b>{esc(r.get('name', '?'))}</b>, {num(r.get('total_mass', float('nan')), '.3g')} kg, "
            f"{len(r['joint_names'])} joints; gait <b>{esc(g.get('kind', '?'))}</b>"
            f"{' (' + esc(g['preset']) + ')' if g.get('preset') else ''}, {dur:.3f} s, "
            f"{len(p.t)} samples; planned by unigait {esc(p.meta.get('unigait_version', '?'))}</p>"
            f'<p><span class="badge {scls}">solver: {esc(sv.get("status", "unknown"))}</span> '
            f'<span class="badge {cls}" id="verification-status-{k}">{esc(text)}</span></p></div>')
    return '<div class="cards">' + "".join(parts) + "</div>"


def _parameters(plans: list[figs.Plan], names: list[str]) -> str:
    from unigait.gait.params import CyclicParams

    fields = CyclicParams.model_fields
    params = [p.meta.get("gait", {}).get("parameters", {}) for p in plans]
    keys = list(dict.fromkeys(k for ps in params for k in ps))
    if not keys:
        return "<p>plan.json lists no gait parameters.</p>"
    rows, rcls = [], []
    for k in keys:
        vals = [ps.get(k, "") for ps in params]
        desc = fields[k].description if k in fields and fields[k].description else ""
        rows.append([f"<code>{esc(k)}</code>", *(num(v, ".6g") for v in vals), esc(desc)])
        rcls.append("diff" if len(plans) > 1 and len({json.dumps(v) for v in vals}) > 1 else "")
    head = ["parameter", *(esc(n) for n in names), "meaning [unit]"]
    return table(head, rows, "params", rcls)


def _solver(plans: list[figs.Plan], names: list[str]) -> str:
    keys = [("status", "status", ""), ("iterations", "iterations", "d"), ("wall_time_s", "wall time [s]", ".3g"),
            ("objective", "objective (integral of tau^T tau + weighted u^T u)", ".6g"),
            ("max_constraint_violation", "max constraint violation", ".3g")]
    rows = []
    for key, label, fmt in keys:
        vals = [p.meta.get("solver", {}).get(key, "–") for p in plans]
        rows.append([esc(label), *(num(v, fmt) if fmt and isinstance(v, (int, float)) else esc(v) for v in vals)])
    return table(["", *(esc(n) for n in names)], rows, "solver")


def _verification(plan: figs.Plan, name: str) -> str:
    ver = plan.meta.get("verification")
    if not ver or "checks" not in ver:
        return (f'<p class="note" id="not-verified">{esc(name)}: <b>not verified</b>: plan.json has no '
                f"verification section. Run <code>unigait verify {esc(plan.directory)}</code> to check it "
                "with the independent Pinocchio verifier.</p>")
    rows, rcls = [], []
    for c in ver["checks"]:
        worst, tol = c.get("worst"), c.get("tolerance")
        margin = tol - worst if isinstance(worst, (int, float)) and isinstance(tol, (int, float)) else "–"
        ok = bool(c.get("pass"))
        rows.append([esc(c.get("name", "?")), num(worst), num(tol, ".3g"), num(margin), esc(c.get("unit", "")),
                     num(c.get("t", "–"), ".4f"), esc(c.get("phase", "")), "pass" if ok else "<b>FAIL</b>"])
        rcls.append("" if ok else "fail")
    extra = []
    if "rows" in ver:
        extra.append(f"{ver['rows']} rows checked")
    if "wall_time_s" in ver:
        extra.append(f"in {ver['wall_time_s']:.2f} s")
    head = ["check", "worst", "tolerance", "margin (tolerance &minus; worst)", "unit", "at t [s]", "phase", "result"]
    return (f"<h3>{esc(name)}</h3>" + table(head, rows, "verification", rcls)
            + f'<p class="note">worst = largest violation over the rows (negative: slack); a check passes '
              f"when worst &le; tolerance. {esc(', '.join(extra))}</p>")


def _phases(plan: figs.Plan, name: str) -> str:
    rows = []
    for ph in plan.phases:
        c = ph.get("contact", {})
        rows.append([esc(ph["name"]), f"{ph['t0']:.4f}", f"{ph['t1']:.4f}", f"{ph['t1'] - ph['t0']:.4f}",
                     esc(c.get("left", "")), esc(c.get("right", "")), esc(ph.get("anchor", ""))])
    ev = ", ".join(f"{esc(k)} {v:.4f} s" for k, v in sorted(plan.events.items(), key=lambda kv: kv[1]))
    return (f"<h3>{esc(name)}</h3>"
            + table(["phase", "t0 [s]", "t1 [s]", "duration [s]", "left foot", "right foot", "anchor foot"], rows,
                     "phases")
            + f"<p>events: {ev}</p>")


def _figures(plans: list[figs.Plan], names: list[str]) -> str:
    out = []
    if len(plans) == 2:
        out.append("<h3>comparison (A solid, B dashed; against the share of each motion)</h3>")
        for key, fn in figs.COMPARE.items():
            out.append(figure_block(fn, fn(plans[0], plans[1]), "fig-" + key, key))
    for k, (p, nm) in enumerate(zip(plans, names)):
        items = [figure_block(fn, fn(p), f"fig-{key}" if len(plans) == 1 else f"fig-{'ab'[k]}-{key}", f"{nm}: {key}")
                 for key, fn in figs.figures_for(p).items()]
        if len(plans) == 1:
            out += items
        else:
            out.append(f"<details><summary>all figures of {'AB'[k]}: {esc(nm)}</summary>{''.join(items)}</details>")
    return "".join(out)


def _replays(plans: list[figs.Plan], names: list[str]) -> str:
    if len(plans) == 1:
        return replay_section(plans[0], names[0])
    return "".join(replay_section(p, f"{'AB'[k]}: {nm}", f"-{'ab'[k]}") for k, (p, nm) in enumerate(zip(plans, names)))


def scene_offsets(scenes: Sequence[dict[str, Any]]) -> list[list[float]]:
    """(dx, dy) [m] per scene: the first in place, each next one beside the previous (towards -y)."""
    offs, dy = [[0.0, 0.0]], 0.0
    for prev, sc in itertools.pairwise(scenes):
        dy += (prev["extent"][2]) - sc["extent"][3] - SIDE_BY_SIDE_GAP
        offs.append([0.0, round(dy, 6)])
    return offs[: len(scenes)]


def _viewer(scenes: list[dict[str, Any]], offsets: list[list[float]]) -> str:
    payload = json.dumps({"scenes": scenes, "offsets": offsets}, separators=(",", ":")).replace("</", "<\\/")
    js = resources.files("unigait.report").joinpath("viewer.js").read_text(encoding="utf-8")
    return (
        '<div class="viewer"><canvas id="view3d" width="960" height="540" '
        'aria-label="3D view of the robot"></canvas>'
        '<div class="controls"><button id="play" type="button" aria-pressed="false">Play</button>'
        '<input id="time" type="range" min="0" max="1" step="0.001" value="0" aria-label="time [s]">'
        '<span id="time-label">0.000 s</span>'
        '<label>speed <select id="speed"><option value="0.25">0.25×</option><option value="0.5">0.5×</option>'
        '<option value="1" selected>1×</option><option value="2">2×</option></select></label>'
        '<button id="reset-view" type="button">reset view</button></div>'
        '<p class="note">Drag to orbit, wheel to zoom, space to play or pause. Body poses: forward kinematics '
        "of trajectory.csv, every " + f"{1000.0 / FPS:.0f}" + " ms; purple: ZMP path, orange dashed: CoG "
        "projection, coloured rectangles: footholds.</p></div>"
        f'<script type="application/json" id="unigait-scene">{payload}</script>'
        f"<script>{js}</script>"
    )


def _animation(scenes: list[dict[str, Any]], offsets: list[list[float]], enabled: bool) -> str:
    if not enabled:
        return '<p class="note" id="no-animation">animation left out (--no-animation).</p>'
    if not anim.pillow_available():
        return ('<p class="note" id="no-animation">animation left out: Pillow is not installed '
                "(matplotlib's GIF writer needs it).</p>")
    data = anim.animate(scenes, offsets)
    return (f'<figure>{img(data, "image/gif", "animation of the robot", "animation")}'
            f"<figcaption>The robot at {anim.GIF_FPS:g} frames per second of motion time (real time), "
            "from the same body poses as the 3D view.</figcaption></figure>")


CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;max-width:1280px;
padding:0 18px 40px;color:#1d2330;background:#fbfbfd;line-height:1.4}
h1{font-size:1.6em;margin:18px 0 4px}h2{font-size:1.25em;margin:26px 0 8px;border-bottom:1px solid #d8dbe2}
h3{font-size:1.05em;margin:16px 0 6px}.sub{color:#5a6070;margin:0 0 10px}
.cards{display:flex;gap:14px;flex-wrap:wrap}.card{flex:1 1 380px;background:#fff;border:1px solid #dde0e6;
border-radius:8px;padding:8px 14px}.card h2{border:0;margin:6px 0}.card p{margin:4px 0}
.badge{display:inline-block;padding:2px 8px;border-radius:10px;font-size:.9em}.ok{background:#dff3e2;color:#14532d}
.warn{background:#fff1cc;color:#6b4e00}.bad{background:#fde0e0;color:#7f1d1d}
table{border-collapse:collapse;margin:6px 0 10px;font-size:.92em;background:#fff}
th,td{border:1px solid #dde0e6;padding:3px 8px;text-align:left;vertical-align:top}th{background:#f0f2f6}
td:not(:first-child){font-variant-numeric:tabular-nums}tr.fail td{background:#fde8e8}tr.diff td{background:#fff7dd}
figure{margin:12px 0 20px}figure img{max-width:100%;height:auto;border:1px solid #e4e6ea;background:#fff}
figcaption{color:#4a5060;font-size:.9em}.note{color:#4a5060;font-size:.92em}.note.bad{padding:2px 6px}
.viewer canvas{width:100%;max-width:1100px;aspect-ratio:16/9;display:block;border:1px solid #cfd4dc;
border-radius:6px;touch-action:none;cursor:grab;background:#eef2f7}
.controls{display:flex;gap:10px;align-items:center;margin:8px 0;max-width:1100px}
.controls input[type=range]{flex:1}.controls button{min-width:70px;padding:4px 10px}
details{margin:8px 0}summary{cursor:pointer;font-weight:600}code{background:#f0f2f6;padding:0 3px;border-radius:3px}
"""


def render_report(plans: list[figs.Plan], *, animation: bool = True, fps: float = FPS) -> str:
    """The report page of one plan, or of two compared, as an HTML string (self-contained)."""
    if not 1 <= len(plans) <= 2:
        raise ReportError(f"a report shows one plan or compares two, not {len(plans)}")
    names = figs.plan_labels(plans)
    scenes = [build_scene(p, fps=fps) for p in plans]
    for k, (sc, nm) in enumerate(zip(scenes, names)):
        sc["name"] = nm if len(plans) == 1 else f"{'AB'[k]}: {nm}"
    offsets = scene_offsets(scenes)
    title = "unigait report: " + " vs ".join(names)
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    body = [
        f"<h1>{esc(title)}</h1>",
        (f'<p class="sub">generated by unigait {esc(__version__)} on {now}; everything on this page is '
         "computed from the plan directory's own files.</p>"),
        _header(plans, names),
        '<h2 id="view">3D view</h2>', _viewer(scenes, offsets),
        '<h2 id="animation-section">Animation</h2>', _animation(scenes, offsets, animation),
        '<h2 id="figures">Figures</h2>', _figures(plans, names),
        '<h2 id="replay">MuJoCo replay</h2>', _replays(plans, names),
        '<h2 id="parameters">Gait parameters</h2>', _parameters(plans, names),
        '<h2 id="solver">Solver</h2>', _solver(plans, names),
        '<h2 id="verification">Verification</h2>', *(_verification(p, n) for p, n in zip(plans, names)),
        '<h2 id="phases">Phases and events</h2>', *(_phases(p, n) for p, n in zip(plans, names)),
    ]
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{esc(title)}</title><style>{CSS}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory and a rename."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_report(dirs: Sequence[str | Path], out: str | Path | None = None, *, animation: bool = True,
                 fps: float = FPS) -> Path:
    """Write the report of plan directory dirs[0] (compared with dirs[1] if given) to ``out``
    (default dirs[0]/report.html); returns its path.  Every input is read and every part rendered
    before anything is written.  Raises PlanFileError (an input file) or ReportError (the output)."""
    if not 1 <= len(dirs) <= 2:
        raise ReportError(f"a report shows one plan or compares two, not {len(dirs)}")
    plans = [figs.load_plan(d) for d in dirs]
    out = Path(out) if out is not None else Path(dirs[0]) / "report.html"
    if out.is_dir():
        raise ReportError(f"{out}: is a directory; give the report's file name")
    if not out.parent.is_dir():
        raise ReportError(f"{out.parent}: directory does not exist")
    text = render_report(plans, animation=animation, fps=fps)
    write_atomic(out, text)
    return out


__all__ = ["ReportError", "figure_png", "render_report", "scene_offsets", "write_atomic", "write_report"]
