"""The report's "MuJoCo replay" section, from the files ``unigait simulate DIR [--video]`` writes.

    DIR/sim.json        the replay's summary and its 100 Hz time series (``unigait.sim.replay``)
    DIR/sim_strip.png   still frames of the side view (with --video)
    DIR/sim.gif         the replay as an animated GIF (with --video)

This module only reads them.  Without sim.json the section says how to make one.  Keys the
summary needs but a sim.json lacks show as "n/a"; the ZMP series is read from ``series.t`` and
``series.zmp_measured`` / ``series.zmp_planned`` (or ``series.zmp`` / ``series.zmp_ref``), with
None (no measured ZMP: the soles carried less than the load threshold) drawn as a gap.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from unigait.io import PlanFileError
from unigait.report.decor import figure, finish
from unigait.report.loading import Plan
from unigait.report.markup import esc, figure_block, img, num, table

SIM_FILE = "sim.json"
STRIP_FILE = "sim_strip.png"
GIF_FILE = "sim.gif"


def load_sim(directory: str | Path) -> dict | None:
    """DIR/sim.json as a dict, or None when there is none.  PlanFileError names the file when it
    is not JSON (e.g. truncated) or not a unigait replay report."""
    path = Path(directory) / SIM_FILE
    if not path.is_file():
        return None
    try:
        sim = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PlanFileError(f"{path}: not valid JSON ({exc}); rerun `unigait simulate {directory}` or remove it") from None
    if not isinstance(sim, dict) or sim.get("format") != "unigait-sim":
        raise PlanFileError(f"{path}: not a unigait replay report (format {sim.get('format') if isinstance(sim, dict) else None!r})")
    return sim


def zmp_series(sim: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t (K,) [s], measured (K, 2) [m], planned (K, 2) [m]) of sim.json's ZMP series, NaN where
    no ZMP was measured; None when sim.json has no such series."""
    s = sim.get("series") or {}
    meas = s.get("zmp_measured", s.get("zmp"))
    plan = s.get("zmp_planned", s.get("zmp_ref"))
    if not s.get("t") or meas is None or plan is None:
        return None

    def arr(rows):
        return np.array([[np.nan if v is None else v for v in r] for r in rows], float).reshape(-1, 2)

    t = np.asarray(s["t"], float)
    meas, plan = arr(meas), arr(plan)
    if not len(t) == len(meas) == len(plan):
        return None
    return t, meas, plan


def replay_zmp(plan: Plan, sim: dict) -> Figure:
    """MuJoCo replay: the ZMP of the simulated sole contact forces (measured) against the plan's
    ZMP (planned), x and y [m] against replay time t [s], from sim.json's 100 Hz series; gaps where
    the soles carried too little load for a ZMP; the fall, and the end of each planned cycle (a
    walk or a kick then holds its last posture), marked."""
    t, meas, ref = zmp_series(sim)
    fig = figure((11.0, 5.6))
    axes = fig.subplots(2, 1, sharex=True)
    T = plan.phases[-1]["t1"] - plan.phases[0]["t0"]
    ends = T * np.arange(1, int(sim.get("cycles", 1)) + 1) if sim.get("gait_kind") == "cyclic" else np.array([T])
    for ax, j, c in zip(axes, (0, 1), "xy"):
        ax.plot(t, ref[:, j], color="k", lw=1.4, ls="--", label="planned (plan's ZMP)", gid=f"sim_zmp_planned:{c}")
        ax.plot(t, meas[:, j], color="tab:purple", lw=1.0, label="measured (MuJoCo contact forces)",
                gid=f"sim_zmp_measured:{c}")
        for k, te in enumerate(ends[ends < t[-1] + 1e-9]):
            ax.axvline(te, color="0.5", lw=0.8, ls=":", gid="cycle_end",
                       label=("end of a planned cycle" if sim.get("gait_kind") == "cyclic" else "plan ends (hold)")
                       if k == 0 else None)
        if sim.get("fall"):
            ax.axvline(sim["fall"]["t"], color="tab:red", lw=1.6, gid="fall",
                       label=f"fall at {sim['fall']['t']:.2f} s")
        ax.set_ylabel(f"ZMP {c} [m]")
        ax.grid(True, lw=0.3)
    axes[0].tick_params(labelbottom=False)
    axes[1].set_xlabel("replay time t [s]")
    axes[0].legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    thr = (sim.get("zmp") or {}).get("load_threshold")
    note = f" (gaps: soles below {100 * thr:.0f} % of the weight)" if thr is not None else ""
    fig.suptitle(f"{plan.name}: MuJoCo replay, measured against planned ZMP{note}", fontsize=11)
    return finish(fig)


def _mm(v) -> str:
    return "n/a" if not isinstance(v, (int, float)) else f"{1000 * v:.1f} mm"


def _get(d: dict, *keys):
    for k in keys:
        d = d.get(k) if isinstance(d, dict) else None
    return d


def summary_rows(sim: dict) -> list[list[str]]:
    """(quantity, value) rows of the replay's summary, as escaped HTML; "n/a" for missing keys."""
    up = sim.get("stayed_up")
    fall = sim.get("fall") or {}
    dist = sim.get("distance") or {}
    ratio = dist.get("ratio")
    slip, trk, tq, z = (sim.get(k) or {} for k in ("slip", "tracking", "torque", "zmp"))
    end = dist.get("end_error_xy_m")
    rows = [
        ["stayed up", "<b>yes</b>" if up else "<b>NO</b>" if up is False else "n/a"],
        ["fell", f"at t = {num(fall.get('t'), '.3f')} s: {esc(fall.get('what', '?'))}" if fall else "no"],
        ["replayed", f"{num(sim.get('simulated_s'), '.2f')} of {num(sim.get('duration_planned_s'), '.2f')} s, "
                     f"{num(sim.get('cycles'))} cycle(s) of the {esc(sim.get('gait_kind', '?'))} plan"],
        ["distance walked (base x)", f"{num(dist.get('walked_m'), '.3f')} m of {num(dist.get('planned_m'), '.3f')} m "
                                     "planned" + (f" ({100 * ratio:.0f} %)" if isinstance(ratio, (int, float)) else "")
                                     + (f"; end off by ({end[0]:+.3f}, {end[1]:+.3f}) m" if end else "")],
        ["foot slip (flat foot, max)", _mm(slip.get("max_m")) + (f" ({esc(slip['foot'])} foot, t = "
                                       f"{num(slip.get('t'), '.3f')} s)" if slip.get("foot") else "")],
        ["joint tracking error", f"peak {num(trk.get('peak_rad'), '.4f')} rad ({esc(trk.get('peak_joint', '?'))}, "
                                 f"t = {num(trk.get('peak_t'), '.3f')} s), RMS {num(trk.get('rms_rad'), '.4f')} rad"],
        ["torque", (f"peak {100 * tq['peak_ratio']:.0f} % of the limit ({esc(tq.get('peak_joint', '?'))})"
                    if isinstance(tq.get("peak_ratio"), (int, float)) else "n/a")
                   + (f", at a limit {100 * tq['saturated_fraction']:.1f} % of the time"
                      if isinstance(tq.get("saturated_fraction"), (int, float)) else "")],
        ["ZMP measured vs planned", f"RMS {_mm(z.get('rms_error_m'))}, max {_mm(z.get('max_error_m'))}"
                                    + (f"; 10 ms average: RMS {_mm(_get(z, 'filtered_10ms', 'rms_error_m'))}"
                                       if "filtered_10ms" in z else "")],
    ]
    for e in sim.get("events") or []:
        rows.append(["event", f"t = {num(e.get('t'), '.3f')} s: {esc(e.get('what', ''))}"])
    return rows


def _video(plan: Plan, sim: dict, sfx: str) -> str:
    """The strip and the GIF sim.json lists (embedded), or a note on what is missing."""
    d = plan.directory
    listed = sim.get("video") or {}
    if not listed:
        old = [f for f in (STRIP_FILE, GIF_FILE) if (d / f).is_file()]
        extra = (f" ({', '.join(old)} here come from an earlier replay and are not shown)" if old else "")
        return (f'<p class="note" id="sim-no-video{sfx}">No pictures of this replay: run <code>unigait simulate '
                f"{esc(d)} --video</code> for a strip of stills and a GIF{extra}.</p>")
    out = []
    for key, default, mime, gid, text in (("strip", STRIP_FILE, "image/png", "sim-strip", "still frames of the replay "
                                           "(side view)"), ("gif", GIF_FILE, "image/gif", "sim-gif",
                                                            "the replay, animated (oblique view)")):
        path = d / str(listed.get(key, default))
        if path.is_file():
            out.append(f"<figure>{img(path.read_bytes(), mime, text, gid + sfx)}<figcaption>MuJoCo: {esc(text)} "
                       f"({esc(path.name)}).</figcaption></figure>")
        else:
            out.append(f'<p class="note" id="{gid}-missing{sfx}">sim.json lists {esc(path.name)}, but {esc(path)} '
                       "is missing.</p>")
    return "".join(out)


def replay_section(plan: Plan, name: str, sfx: str = "") -> str:
    """HTML of the MuJoCo replay of ``plan``: summary table, still strip, GIF and ZMP figure from
    DIR/sim.json and the files it lists; a note on how to make them when there is no sim.json.
    ``sfx`` makes the element ids unique when two plans share the page."""
    sim = load_sim(plan.directory)
    head = f"<h3>{esc(name)}</h3>" if sfx else ""
    if sim is None:
        return (head + f'<p class="note" id="no-sim{sfx}">No MuJoCo replay of this plan yet: run <code>unigait '
                f"simulate {esc(plan.directory)} --video</code> (it writes sim.json, sim_strip.png and sim.gif "
                "beside the plan), then <code>unigait report</code> again to show whether the robot stays up, "
                "how far it walks, foot slip, tracking error and the measured ZMP here.</p>")
    if sim.get("gait_kind") not in (None, plan.kind):
        head += (f'<p class="note bad">sim.json replays a {esc(sim.get("gait_kind"))} plan, but this plan is '
                 f"{esc(plan.kind)}: it is not this plan's replay.</p>")
    body = table(["", "MuJoCo replay (sim.json)"], summary_rows(sim), "replay")
    body += _video(plan, sim, sfx)
    if zmp_series(sim) is not None:
        body += figure_block(replay_zmp, replay_zmp(plan, sim), f"fig-sim_zmp{sfx}", f"{name}: replay ZMP")
    else:
        body += f'<p class="note" id="sim-no-series{sfx}">sim.json has no ZMP time series (series.t, ' \
                "series.zmp_measured, series.zmp_planned).</p>"
    return head + body


__all__ = ["GIF_FILE", "SIM_FILE", "STRIP_FILE", "load_sim", "replay_section", "replay_zmp", "summary_rows",
           "zmp_series"]
