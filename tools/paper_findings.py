#!/usr/bin/env python3
"""Figures and Sect. 5 findings of the paper for a static and a dynamic cyclic plan.

    python tools/paper_findings.py [STATIC_DIR [DYNAMIC_DIR]] [--out docs/figures]

Writes docs/figures/static_*.png, docs/figures/dynamic_*.png and
docs/figures/compare_static_dynamic_zmp.png, and prints a markdown table comparing the two plans
on the findings of Yi, Tian, Chen, Sect. 5 (Figs. 4-6):

  (a) body angle: torso pitch (Z-Y-X Euler from the base quaternion) mean / max, and step length;
  (b) the joint with the peak |torque|, and whether it is on the support leg at that instant
      (the support leg is the stance leg while the other foot has contact 'none');
  (c) the hip-yaw torque peak of both legs is not zero;
  (d) horizontal ZMP-CoG distance, mean / max;
  (e) CoG (CoM ground projection) outside the phase support polygon (A p > b) while the ZMP
      stays inside.
Plus two rows on the other Sect. 5 observations (vertical / lateral body motion, swing apex dwell).
Fractions of time are fractions of the 1 kHz samples (the few extra event rows are negligible).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from unigait.report.decor import DPI, figure as _figure  # noqa: E402
from unigait.report.figures import (SIDES, load_plan, save_all,  # noqa: E402
                                    torso_pitch)

INSIDE_TOL = 1e-6  # [m] a point is inside the polygon when max(A p - b) <= this
EDGE_BAND = 1e-3  # [m] "on the edge": within this of the boundary


# ----------------------------------------------------------------------------------------------
# per-plan numbers


def support_leg(plan, k: int) -> str | None:
    """The leg that alone carries the robot at sample k, else None (double support)."""
    c = plan.phase_of(k)["contact"]
    on = [s for s in SIDES if c[s] != "none"]
    return on[0] if len(on) == 1 else None


def polygon_margin(plan, xy: np.ndarray) -> np.ndarray:
    """max(A p - b) per sample against that sample's phase polygon (> 0: outside)."""
    out = np.zeros(len(xy))
    for k in range(len(xy)):
        sp = plan.phase_of(k)["support_polygon"]
        A, b = np.asarray(sp["A"], float), np.asarray(sp["b"], float)
        out[k] = np.max(A @ xy[k] - b)
    return out


def step_length(plan) -> float:
    """Forward distance from the stance foothold to the next swing foothold."""
    fh = plan.meta["footholds"]
    st = next(f for f in fh if f["side"] == plan.stance)
    nxt = [f for f in fh if f["side"] == plan.swing and f["x"] > st["x"]]
    return float(min(f["x"] for f in nxt) - st["x"]) if nxt else float("nan")


def findings(plan) -> dict:
    tr, t, names = plan.traj, plan.t, plan.joint_names
    out = {"name": plan.name, "T": float(t[-1] - t[0]), "speed": plan.meta["gait"]["parameters"].get("speed")}
    pitch = np.degrees(torso_pitch(plan))
    out["pitch_mean"], out["pitch_max"], out["pitch_min"] = pitch.mean(), pitch.max(), pitch.min()
    out["step"] = step_length(plan)
    out["yaw_max"] = np.degrees(np.abs(plan.kin["torso_yaw"])).max()
    # (b) peak |tau|
    T = np.column_stack([tr[f"tau_{n}"] for n in names])
    k, j = np.unravel_index(np.argmax(np.abs(T)), T.shape)
    jn = names[j]
    side = next(s for s in SIDES if jn in plan.leg_joints(s))
    sup = support_leg(plan, k)
    out["peak"] = dict(joint=jn, tau=T[k, j], t=t[k], phase=tr["phase"][k], side=side, support=sup,
                       on_support=(sup == side), stance=plan.stance)
    # per-joint peaks, and the peak over single support only
    out["joint_peaks"] = {n: float(np.abs(tr[f"tau_{n}"]).max()) for n in names}
    ss = np.array([support_leg(plan, i) is not None for i in range(len(t))])
    Tss = np.where(ss[:, None], np.abs(T), 0.0)
    k2, j2 = np.unravel_index(np.argmax(Tss), T.shape)
    out["peak_ss"] = dict(joint=names[j2], tau=T[k2, j2], t=t[k2], phase=tr["phase"][k2])
    # second-ranked joint overall (by its own peak)
    ranked = sorted(out["joint_peaks"].items(), key=lambda kv: -kv[1])
    out["ranked"] = ranked[:3]
    # (c) hip yaw
    hy = {}
    for s in SIDES:
        n = plan.leg_joints(s)[0]
        i = int(np.argmax(np.abs(tr[f"tau_{n}"])))
        hy[s] = dict(joint=n, tau=tr[f"tau_{n}"][i], t=t[i], phase=tr["phase"][i])
    out["hip_yaw"] = hy
    # (d) ZMP-CoG distance
    zmp = np.column_stack([tr["zmp_x"], tr["zmp_y"]])
    cog = np.column_stack([tr["com_x"], tr["com_y"]])
    dist = np.linalg.norm(zmp - cog, axis=1)
    out["dist_mean"], out["dist_max"], out["dist_t"] = dist.mean(), dist.max(), t[np.argmax(dist)]
    # (e) polygon
    mc, mz = polygon_margin(plan, cog), polygon_margin(plan, zmp)
    out["cog_out"] = float(np.mean(mc > INSIDE_TOL))
    out["cog_out_max"] = float(mc.max())
    out["zmp_out"] = float(np.mean(mz > INSIDE_TOL))
    out["zmp_out_max"] = float(mz.max())
    out["zmp_out_t"] = float(t[np.argmax(mz)])
    out["zmp_out_phase"] = tr["phase"][int(np.argmax(mz))]
    out["zmp_edge"] = float(np.mean(np.abs(mz) <= EDGE_BAND))
    # other Sect. 5 observations
    out["base_z_range"] = float(np.ptp(tr["base_z"]))
    out["com_z_range"] = float(np.ptp(tr["com_z"]))
    out["com_y_range"] = float(np.ptp(tr["com_y"]))
    zs = plan.kin[f"{plan.swing}_sole"][:, 2]
    out["apex"] = float(zs.max())
    out["apex_dwell"] = float(np.mean(zs >= zs.max() - 0.005) * out["T"])  # time within 5 mm of the apex
    out["apex_dwell_frac"] = out["apex_dwell"] / out["T"]
    # force oddities
    out["fz_min"] = min(float(tr[f"{s}_fz"].min()) for s in SIDES)
    out["fz_max"] = max(float(tr[f"{s}_fz"].max()) for s in SIDES)
    return out


# ----------------------------------------------------------------------------------------------
# output


def _fmt_peak(p):
    sup = "yes" if p["on_support"] else ("no (double support)" if p["support"] is None else
                                         f"no ({p['support']} leg supports)")
    role = "stance" if p["side"] == p["stance"] else "swing"
    return (f"`{p['joint']}` ({p['side']} = {role} leg) {p['tau']:+.2f} N m at t = {p['t']:.3f} s "
            f"({p['phase']}); on the support leg: {sup}")


def table(fs: list[dict]) -> str:
    s, d = fs
    rows = []

    def row(label, f, paper=""):
        rows.append(f"| {label} | {f(s)} | {f(d)} | {paper} |")

    row("speed [m/s], cycle [s]", lambda f: f"{f['speed']}, {f['T']:.2f}", "0.15 vs 0.4")
    row("(a) torso pitch mean / max [deg]", lambda f: f"{f['pitch_mean']:.2f} / {f['pitch_max']:.2f}",
        "dynamic: bigger body angle")
    row("(a) step length [m]", lambda f: f"{f['step']:.3f}", "dynamic: bigger step")
    row("(b) peak \\|torque\\| joint", lambda f: _fmt_peak(f["peak"]),
        "static: knee of support leg; dynamic: ankle roll / pitch of support leg")
    row("(b) peak \\|torque\\| in single support", lambda f: f"`{f['peak_ss']['joint']}` {f['peak_ss']['tau']:+.2f}"
        f" N m at t = {f['peak_ss']['t']:.3f} s ({f['peak_ss']['phase']})", "")
    row("(b) top-3 joints by peak \\|torque\\| [N m]",
        lambda f: ", ".join(f"`{n}` {v:.2f}" for n, v in f["ranked"]), "")
    row("(c) hip-yaw torque peak, left / right [N m]",
        lambda f: " / ".join(f"{f['hip_yaw'][x]['tau']:+.2f} (t = {f['hip_yaw'][x]['t']:.3f} s, "
                             f"{f['hip_yaw'][x]['phase']})" for x in SIDES), "not zero; up to 12 N m (dynamic, SSP->DSP)")
    row("(c) hip-yaw torque non-zero?",
        lambda f: "yes" if min(abs(f["hip_yaw"][x]["tau"]) for x in SIDES) > 1e-3 else "NO", "yes")
    row("(d) ZMP-CoG horizontal distance mean / max [m]",
        lambda f: f"{f['dist_mean']:.4f} / {f['dist_max']:.4f} (max at t = {f['dist_t']:.3f} s)",
        "static: overlap; dynamic: larger")
    row("(e) CoG outside support polygon [% of time], worst excess [m]",
        lambda f: f"{100 * f['cog_out']:.1f} %, {f['cog_out_max']:+.4f}", "static: ~0; dynamic: leaves it")
    row("(e) ZMP outside support polygon [% of time], worst excess [m]",
        lambda f: f"{100 * f['zmp_out']:.1f} %, {f['zmp_out_max']:+.4f} (t = {f['zmp_out_t']:.3f} s, "
                  f"{f['zmp_out_phase']})", "stays inside")
    row("(e) ZMP within 1 mm of the polygon edge [% of time]", lambda f: f"{100 * f['zmp_edge']:.1f} %", "")
    row("body motion: base z / CoM z / CoM y range [m]",
        lambda f: f"{f['base_z_range']:.4f} / {f['com_z_range']:.4f} / {f['com_y_range']:.4f}",
        "static: more lateral motion")
    row("swing apex height [m], time within 5 mm of apex [s] (% cycle)",
        lambda f: f"{f['apex']:.4f}, {f['apex_dwell']:.3f} ({100 * f['apex_dwell_frac']:.0f} %)",
        "static: holds at apex; dynamic: sharp")
    row("normal force min / max over both feet [N]", lambda f: f"{f['fz_min']:+.2f} / {f['fz_max']:.2f}",
        "min >= 0")
    head = ["| finding | static | dynamic | paper (Sect. 5) |", "|---|---|---|---|"]
    return "\n".join(head + rows)


def compare_figure(plans, path: Path) -> Path:
    fig = _figure((11.0, 4.2))
    axes = fig.subplots(1, 2)
    colors = {0: "tab:blue", 1: "tab:red"}
    for i, p in enumerate(plans):
        tr, t = p.traj, p.t
        tau = (t - t[0]) / (t[-1] - t[0])
        for ax, c in zip(axes, ("x", "y")):
            ax.plot(tau, tr[f"zmp_{c}"], color=colors[i], lw=1.6, label=f"{p.name} ZMP")
            ax.plot(tau, tr[f"com_{c}"], color=colors[i], lw=1.4, ls="--", label=f"{p.name} CoG")
    for ax, c in zip(axes, ("x", "y")):
        ax.set_xlabel("normalised time t / T [-]")
        ax.set_ylabel(f"{c} [m]")
        ax.set_xlim(0, 1)
        ax.grid(True, lw=0.3)
        ax.set_title(f"ZMP and CoG {c}", fontsize=10)
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle("static vs dynamic: ZMP (solid) and CoG (dashed) over one cycle", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("static", nargs="?", default="out/static")
    ap.add_argument("dynamic", nargs="?", default="out/dynamic")
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    plans = [load_plan(a.static, name="static"), load_plan(a.dynamic, name="dynamic")]
    written = []
    for p in plans:
        written += save_all(p, out, prefix=f"{p.name}_")
    written.append(compare_figure(plans, out / "compare_static_dynamic_zmp.png"))
    fs = [findings(p) for p in plans]
    print(table(fs))
    print()
    print("figures:")
    for w in written:
        print(f"  {w}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
