"""What a MuJoCo replay measured, as the report written to DIR/sim.json and printed.

``unigait.sim.replay`` runs the simulation and logs it at 1 kHz; this module turns the log into the
report: fall, distance, slip and foothold error, tracking, torque, ZMP, the swing soles against the
floor and, for a kick, the kicking toe against the ball.  Lengths in m, angles in rad, forces in N,
torques in N m, times in s from the start of the replay.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from unigait.constants import GRAVITY
from unigait.robot.spec import SIDES
from unigait.sim.control import E_SAT

SLIP_EVENT = 0.005  # [m] a flat foot moving this far is reported as an event
SCUFF_CLEARANCE = 0.003  # [m] planned swing soles lower than this are counted as grazing the floor
SWING_TOUCH_LOAD = 0.1  # fraction of the weight on a planned swing sole that counts as hitting the floor
ZMP_MIN_LOAD = 0.1  # fraction of the weight the contacts must carry for a measured ZMP
ZMP_FILTER_SAMPLES = 10  # 1 kHz samples in the moving average of the measured ZMP (10 ms)
SERIES_HZ = 100.0  # [Hz] rate of the time series written to sim.json


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where mask (K,) is True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def build_report(plan, ref, log, events, fall, cycles, kp, kd, gain_scale, torque_scale, max_drop, max_tilt,
                 m) -> dict:
    """The report (see ``unigait.sim.replay``) of a replay's 1 kHz ``log`` (lists per quantity, at
    least one sample), its first-occurrence ``events`` and ``fall`` (None or {t, what})."""
    robot = plan.robot
    names = list(robot.joint_names)
    t = np.array(log["t"])
    err = np.array(log["q_err"])
    tau = np.array(log["tau"])
    zmp, zmp_ref = np.array(log["zmp"]), np.array(log["zmp_ref"])
    base, base_ref = np.array(log["base"]), np.array(log["base_ref"])
    sole, sole_ref = np.array(log["sole"]), np.array(log["sole_ref"])
    tilt, tilt_ref = np.array(log["tilt"]), np.array(log["tilt_ref"])
    rows = np.round(t / m.opt.timestep).astype(int)
    contact = ref.contact[rows]

    # slip and foothold error over planned-flat intervals
    slip = {"max_m": 0.0, "t": None, "foot": None}
    hold = {"max_m": 0.0, "t": None, "foot": None}
    for i, s in enumerate(SIDES):
        for a, b in runs(contact[:, i] == "flat"):
            xy = sole[a:b, i, :2]
            dev = np.linalg.norm(xy - xy[0], axis=1)
            j = int(np.argmax(dev))
            if dev[j] > slip["max_m"]:
                slip = {"max_m": float(dev[j]), "t": float(t[a + j]), "foot": s}
            if dev[j] > SLIP_EVENT and "slip" not in events:
                events["slip"] = {"t": round(float(t[a + int(np.argmax(dev > SLIP_EVENT))]), 4),
                                  "what": f"{s} foot slid more than {SLIP_EVENT * 1000:.0f} mm while flat"}
            off = np.linalg.norm(xy - sole_ref[a:b, i, :2], axis=1)
            j = int(np.argmax(off))
            if off[j] > hold["max_m"]:
                hold = {"max_m": float(off[j]), "t": float(t[a + j]), "foot": s}
    swing = swing_report(t, contact, np.array(log["clearance_ref"]), np.array(log["fz"]),
                          SWING_TOUCH_LOAD * robot.total_mass * GRAVITY)
    ok = np.all(np.isfinite(zmp), axis=1)
    dz = np.linalg.norm(zmp - zmp_ref, axis=1)
    zrep = {"samples": int(ok.sum()), "max_error_m": None, "rms_error_m": None, "t_max": None,
            "load_threshold": ZMP_MIN_LOAD}
    if ok.any():
        jz = int(np.nanargmax(np.where(ok, dz, -1)))
        zrep.update(max_error_m=float(dz[jz]), t_max=float(t[jz]), rms_error_m=float(np.sqrt(np.mean(dz[ok] ** 2))),
                    mean_error_xy_m=(zmp[ok] - zmp_ref[ok]).mean(axis=0).tolist())
        single = np.any(contact == "none", axis=1)
        for key, sel in (("rms_error_single_support_m", ok & single), ("rms_error_double_support_m", ok & ~single)):
            zrep[key] = float(np.sqrt(np.mean(dz[sel] ** 2))) if sel.any() else None
        # a 10 ms moving average (a force plate's bandwidth) takes out the soles' contact chatter
        win = np.ones(ZMP_FILTER_SAMPLES)
        zf = np.column_stack([np.convolve(np.where(ok, zmp[:, j], 0.0), win, "same") for j in range(2)])
        cnt = np.convolve(ok.astype(float), win, "same")
        full = cnt >= ZMP_FILTER_SAMPLES - 0.5
        if full.any():
            df = np.linalg.norm(zf[full] / cnt[full, None] - zmp_ref[full], axis=1)
            zrep["filtered_10ms"] = {"max_error_m": float(df.max()), "rms_error_m": float(np.sqrt(np.mean(df ** 2)))}
    peak = np.abs(err).max(axis=0)
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    jp = int(np.argmax(peak))
    tpk = float(t[int(np.argmax(np.abs(err[:, jp])))])
    tq = np.abs(tau).max(axis=0)
    ratio = tq / robot.effort
    jt = int(np.argmax(ratio))
    sat = np.abs(tau) >= 0.999 * robot.effort
    end = len(t) - 1
    walked = float(base[end, 0] - base[0, 0])
    planned = float(base_ref[end, 0] - base_ref[0, 0])
    report = {
        "format": "unigait-sim",
        "plan": str(plan.directory),
        "gait_kind": plan.kind,
        "cycles": cycles if plan.kind == "cyclic" else 1,
        "duration_planned_s": float(ref.t[-1]),
        "simulated_s": float(t[-1]),
        "stayed_up": fall is None,
        "fall": None if fall is None else {"t": float(fall["t"]), "what": fall["what"]},
        "bounds": {"max_drop_m": max_drop, "max_tilt_rad": max_tilt},
        "model": {"engine": "mujoco", "timestep_s": m.opt.timestep, "friction": plan.friction,
                  "cone": "elliptic", "integrator": "Euler"},
        "control": {"kp": kp.tolist(), "kd": kd.tolist(), "gain_scale": gain_scale, "torque_scale": torque_scale,
                    "rule": f"kp = effort / {E_SAT} rad, kd = 2 sqrt(kp * M_ii(zero posture))"},
        "torso": {"height_error_max_m": float(np.max(np.abs(base[:, 2] - base_ref[:, 2]))),
                  "tilt_max_rad": float(tilt.max()), "tilt_max_planned_rad": float(tilt_ref.max()),
                  "tilt_error_max_rad": float(np.max(np.abs(tilt - tilt_ref)))},
        "final": final_state(t, base, base_ref, tilt, np.array(log["fz"])),
        "distance": {"walked_m": walked, "planned_m": planned,
                     "ratio": walked / planned if abs(planned) > 1e-9 else None,
                     "end_error_xy_m": (base[end, :2] - base_ref[end, :2]).tolist()},
        "slip": slip,
        "foothold_error": hold,
        "tracking": {"peak_rad": float(peak[jp]), "peak_joint": names[jp], "peak_t": tpk,
                     "rms_rad": float(np.sqrt(np.mean(err ** 2))),
                     "per_joint": {nm: {"peak_rad": float(peak[i]), "rms_rad": float(rms[i])}
                                   for i, nm in enumerate(names)}},
        "torque": {"peak_ratio": float(ratio[jt]), "peak_joint": names[jt], "saturated_fraction": float(sat.any(axis=1).mean()),
                   "per_joint": {nm: {"peak_Nm": float(tq[i]), "limit_Nm": float(robot.effort[i])}
                                 for i, nm in enumerate(names)}},
        "zmp": zrep,
        "swing": swing,
        **({"kick": kick_report(t, np.array(log["toe"]), np.array(log["toe_ref"]), contact, plan.kick)}
           if plan.kick is not None else {}),
        "events": sorted(events.values(), key=lambda e: e["t"]),
    }
    every = max(1, round(1.0 / (SERIES_HZ * 0.001)))
    sl = slice(0, None, every)
    nan_none = lambda a: [[None if not np.isfinite(v) else round(float(v), 6) for v in r] for r in a]
    report["series"] = {"t": [round(float(x), 4) for x in t[sl]], "zmp_measured": nan_none(zmp[sl]),
                        "zmp_planned": nan_none(zmp_ref[sl]), "base_measured": nan_none(base[sl]),
                        "base_planned": nan_none(base_ref[sl]),
                        "fz_measured": nan_none(np.array(log["fz"])[sl])}
    return report


def final_state(t: np.ndarray, base: np.ndarray, base_ref: np.ndarray, tilt: np.ndarray, fz: np.ndarray) -> dict:
    """How the replay ended (its last sample; a walk or a kick ends after holding its final posture
    for 2 s): torso tilt [rad] and height error [m], base speed [m/s] over the last 10 ms, the
    floor's normal force on each sole (left, right) [N].  Arrays (K, ...) at 1 kHz as logged."""
    j = max(0, len(t) - 11)
    span = t[-1] - t[j]
    speed = float(np.linalg.norm(base[-1] - base[j]) / span) if span > 0 else 0.0
    return {"t": float(t[-1]), "tilt_rad": float(tilt[-1]), "height_error_m": float(base[-1, 2] - base_ref[-1, 2]),
            "base_speed_mps": speed, "fz_N": [float(v) for v in fz[-1]]}


def swing_report(t: np.ndarray, contact: np.ndarray, clearance: np.ndarray, fz: np.ndarray, load: float) -> dict:
    """The swing feet against the floor: the plan's clearance (height [m] of the swing sole's
    lowest corner, and the fraction of the swing time it is below SCUFF_CLEARANCE) and, in the
    replay, the normal force [N] on planned swing soles: its peak, its impulse [N s], the time [s]
    it exceeds ``load`` [N] and when it first did.  t (K,) [s] at 1 kHz, contact (K, 2) planned
    states, clearance (K, 2) [m], fz (K, 2) [N]."""
    air = contact == "none"
    out = {"planned_min_clearance_m": None, "planned_low_fraction": None, "low_threshold_m": SCUFF_CLEARANCE,
           "peak_force_N": 0.0, "impulse_Ns": 0.0, "hit_s": 0.0, "hit_load_N": load, "first_hit_t": None}
    if not air.any():
        return out
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    f = np.where(air, fz, 0.0)
    hit = f > load
    out.update(planned_min_clearance_m=float(clearance[air].min()),
               planned_low_fraction=float(np.mean(clearance[air] < SCUFF_CLEARANCE)),
               peak_force_N=float(f.max()), impulse_Ns=float(f.sum() * dt), hit_s=float(hit.any(axis=1).sum() * dt))
    if hit.any():
        out["first_hit_t"] = float(t[np.flatnonzero(hit.any(axis=1))[0]])
    return out


def kick_report(t: np.ndarray, toe: np.ndarray, toe_ref: np.ndarray, contact: np.ndarray, kick: dict) -> dict:
    """The kicking toe (the toe-edge midpoint of ``kick["side"]``) against the ball: where it is at
    the planned instant t_ball [s] and its x speed there [m/s] (central difference), where it
    crosses the ball's x while in the air, measured and planned (the plan fixes the toe's x and x
    speed at t_ball, not its height or lateral place).  t (K,) [s] at 1 kHz; toe, toe_ref (K, 2, 3) [m]; contact (K, 2) planned states."""
    i = SIDES.index(kick["side"])
    ball = np.asarray(kick["ball"], dtype=float)
    out = {"ball_m": ball.tolist(), "foot": kick["side"], "t_ball": kick["t_ball"], "speed_planned_mps": kick["speed"]}
    for key, p in (("measured", toe[:, i]), ("planned", toe_ref[:, i])):
        r = {"at_t_ball_m": None, "offset_at_t_ball_m": None, "distance_at_t_ball_m": None, "speed_x_mps": None,
             "crossing_t": None, "crossing_m": None, "crossing_distance_m": None}
        dist = np.linalg.norm(p - ball, axis=1)
        if t[-1] >= kick["t_ball"]:
            j = int(np.argmin(np.abs(t - kick["t_ball"])))
            r.update(at_t_ball_m=p[j].tolist(), offset_at_t_ball_m=(p[j] - ball).tolist(),
                     distance_at_t_ball_m=float(dist[j]))
            if 0 < j < len(t) - 1:
                r["speed_x_mps"] = float((p[j + 1, 0] - p[j - 1, 0]) / (t[j + 1] - t[j - 1]))
        air = contact[:, i] == "none"
        cross = np.flatnonzero(air[1:] & (p[:-1, 0] < ball[0]) & (p[1:, 0] >= ball[0])) + 1
        if len(cross):
            c = int(cross[0])
            r.update(crossing_t=float(t[c]), crossing_m=p[c].tolist(), crossing_distance_m=float(dist[c]))
        out[key] = r
    return out


def write_json_atomic(path: Path, data: dict) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=1)
            fh.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def format_report(r: dict) -> str:
    """The report as a few lines of text."""
    mm = lambda x: "n/a" if x is None else f"{1000 * x:.1f} mm"
    lines = [(f"MuJoCo replay of {r['plan']} ({r['gait_kind']}, {r['cycles']} cycle(s), "
             f"{r['simulated_s']:.2f} of {r['duration_planned_s']:.2f} s simulated)")]
    if r["stayed_up"]:
        lines.append("stayed up: yes")
    else:
        lines.append(f"stayed up: NO, fell at t = {r['fall']['t']:.3f} s: {r['fall']['what']}")
    d = r["distance"]
    ratio = "" if d["ratio"] is None else f" ({100 * d['ratio']:.0f} %)"
    lines.append(f"distance walked {d['walked_m']:.3f} m of {d['planned_m']:.3f} m planned{ratio}; end off by "
                 f"({d['end_error_xy_m'][0]:+.3f}, {d['end_error_xy_m'][1]:+.3f}) m")
    lines.append(f"torso: height error max {mm(r['torso']['height_error_max_m'])}, tilt max "
                 f"{r['torso']['tilt_max_rad']:.3f} rad (planned {r['torso']['tilt_max_planned_rad']:.3f})")
    if "final" in r and r["gait_kind"] != "cyclic":  # a cyclic replay ends mid-stride
        f = r["final"]
        lines.append(f"at the end (t = {f['t']:.3f} s): torso tilt {f['tilt_rad']:.3f} rad, height error "
                     f"{mm(f['height_error_m'])}, base speed {1000 * f['base_speed_mps']:.1f} mm/s, soles carry "
                     f"{f['fz_N'][0]:.0f} N (left) and {f['fz_N'][1]:.0f} N (right)")
    s, h = r["slip"], r["foothold_error"]
    lines.append(f"foot slip max {mm(s['max_m'])}" + (f" ({s['foot']}, t = {s['t']:.3f} s)" if s["foot"] else "")
                 + f"; flat foot vs plan max {mm(h['max_m'])}")
    tr = r["tracking"]
    lines.append(f"joint tracking: peak {tr['peak_rad']:.4f} rad ({tr['peak_joint']}, t = {tr['peak_t']:.3f} s), "
                 f"RMS {tr['rms_rad']:.4f} rad")
    tq = r["torque"]
    lines.append(f"torque: peak {100 * tq['peak_ratio']:.0f} % of the limit ({tq['peak_joint']}), at a limit "
                 f"{100 * tq['saturated_fraction']:.1f} % of the time")
    z = r["zmp"]
    lines.append(f"ZMP measured vs planned: max {mm(z['max_error_m'])}"
                 + (f" (t = {z['t_max']:.3f} s)" if z["t_max"] is not None else "")
                 + f", RMS {mm(z['rms_error_m'])} over {z['samples']} samples"
                 + (f" (single support {mm(z['rms_error_single_support_m'])}, double "
                    f"{mm(z['rms_error_double_support_m'])})" if "rms_error_single_support_m" in z else ""))
    if "filtered_10ms" in z:
        lines.append(f"ZMP, 10 ms moving average: max {mm(z['filtered_10ms']['max_error_m'])}, RMS "
                     f"{mm(z['filtered_10ms']['rms_error_m'])}")
    sw = r.get("swing", {})
    if sw.get("planned_min_clearance_m") is not None:
        hit = (f"; in the replay they hit the floor (> {sw['hit_load_N']:.0f} N) for {1000 * sw['hit_s']:.0f} ms, "
               f"first at t = {sw['first_hit_t']:.3f} s" if sw["first_hit_t"] is not None else "")
        lines.append(f"swing soles: planned lowest corner min {mm(sw['planned_min_clearance_m'])}, below "
                     f"{mm(sw['low_threshold_m'])} {100 * sw['planned_low_fraction']:.0f} % of the swing time; floor "
                     f"force on them peak {sw['peak_force_N']:.0f} N, impulse {sw['impulse_Ns']:.2f} N s" + hit)
    k = r.get("kick")
    if k is not None and k["measured"]["distance_at_t_ball_m"] is not None:
        me, pl = k["measured"], k["planned"]
        off = me["offset_at_t_ball_m"]
        line = (f"kick: at t = {k['t_ball']:.3f} s the {k['foot']} toe is {mm(me['distance_at_t_ball_m'])} from the ball "
                f"position (planned {mm(pl['distance_at_t_ball_m'])}; offset x {mm(off[0])}, y {mm(off[1])}, z "
                f"{mm(off[2])}), x speed {me['speed_x_mps']:.2f} m/s (planned {k['speed_planned_mps']:.2f})")
        if me["crossing_t"] is not None:
            line += f"; it crosses the ball's x at t = {me['crossing_t']:.3f} s, {mm(me['crossing_distance_m'])} from it"
        lines.append(line)
    for e in r["events"]:
        lines.append(f"  t = {e['t']:.3f} s: {e['what']}")
    if "video" in r:
        lines.append(f"video: {r['video']['gif']}, strip: {r['video']['strip']}")
    return "\n".join(lines)
