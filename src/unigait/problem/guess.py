"""Initial guesses from boundary postures: target poses of the base and the moving foot along the
motion, inverse kinematics at samples of it, and least-squares spline fits (continuity exact)."""

from __future__ import annotations

import numpy as np

from unigait.gait.schedule import Contact, Foothold, Phase, Schedule
from unigait.problem.ik import PoseIK
from unigait.problem.nodes import other
from unigait.problem.transcription import Transcription
from unigait.spline import section_grid


class Pchip:
    """Monotone piecewise cubic through key points (Fritsch-Carlson derivatives, the ends by
    Moler's one-sided estimate): x (n,) strictly increasing [s], y (n, ...) values.  Calling it at
    t (a time or times, [s]) gives the values (t.shape + y.shape[1:]), extrapolated past the ends.

    scipy's ``PchipInterpolator``, written out in the same operations (with scipy 1.17 the same
    bits; tests/test_guess.py compares them), so that a plan need not import scipy.interpolate
    (0.11-0.19 s)."""

    def __init__(self, x, y):
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if x.ndim != 1 or len(x) < 2 or y.shape[:1] != x.shape:
            raise ValueError(f"Pchip: x {x.shape} must be (n,) with n >= 2 and y (n, ...); y is {y.shape}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError("Pchip: x and y must be finite")
        dx = np.diff(x)
        if np.any(dx <= 0):
            raise ValueError("Pchip: x must be strictly increasing")
        d = self._derivatives(x.reshape((len(x),) + (1,) * (y.ndim - 1)), y)
        dxr = dx.reshape((len(dx),) + (1,) * (y.ndim - 1))
        slope = np.diff(y, axis=0) / dxr
        t = (d[:-1] + d[1:] - 2 * slope) / dxr
        self.x = x
        self.c = np.stack((t / dxr, (slope - d[:-1]) / dxr - t, d[:-1], y[:-1]))  # (4, n - 1, ...)

    @staticmethod
    def _derivatives(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        shape = y.shape
        if y.ndim == 1:
            x, y = x[:, None], y[:, None]
        hk = x[1:] - x[:-1]
        mk = (y[1:] - y[:-1]) / hk
        if y.shape[0] == 2:  # two points: the line
            dk = np.zeros_like(y)
            dk[0] = mk
            dk[1] = mk
            return dk.reshape(shape)
        smk = np.sign(mk)
        flat = (smk[1:] != smk[:-1]) | (mk[1:] == 0) | (mk[:-1] == 0)
        w1 = 2 * hk[1:] + hk[:-1]
        w2 = hk[1:] + 2 * hk[:-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            whmean = (w1 / mk[:-1] + w2 / mk[1:]) / (w1 + w2)
        dk = np.zeros_like(y)  # 0 where the slopes change sign or one is 0
        dk[1:-1][~flat] = 1.0 / whmean[~flat]
        dk[0] = Pchip._edge(hk[0], hk[1], mk[0], mk[1])
        dk[-1] = Pchip._edge(hk[-1], hk[-2], mk[-1], mk[-2])
        return dk.reshape(shape)

    @staticmethod
    def _edge(h0, h1, m0, m1) -> np.ndarray:
        d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        mask = np.sign(d) != np.sign(m0)
        mmm = ~mask & (np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0))
        d[mask] = 0.0
        d[mmm] = 3.0 * m0[mmm]
        return d

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        tt = t.ravel()
        i = np.clip(np.searchsorted(self.x, tt, side="right") - 1, 0, len(self.x) - 2)
        s = (tt - self.x[i]).reshape((len(tt),) + (1,) * (self.c.ndim - 2))
        c = self.c[:, i]
        res, z = np.zeros_like(c[0]), np.ones_like(s)
        for k in range(4):  # scipy's PPoly order: the constant first, powers of s built by products
            res = res + c[3 - k] * z
            if k < 3:
                z = z * s
        return res.reshape(t.shape + self.c.shape[2:])


def smoothstep(u: np.ndarray | float) -> np.ndarray | float:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def pitched_about_edge(hold: Foothold, edge_local: np.ndarray, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Sole pose pitched by ``pitch`` [rad] (toe down positive) about the edge point ``edge_local``
    (sole frame) kept where it lies when the sole is flat at ``hold``."""
    R = hold.rotation() @ rot_y(pitch)
    e = hold.to_world(edge_local[None, :])[0]
    return R, e - R @ edge_local


def rolling_sole(phase: Phase, side: str, u: float, pitch0: float, pitch1: float, half: float):
    """Sole pose of a foot rolling on its heel (HEEL) or toe (TOE) edge, pitch blended over u in [0, 1]."""
    c = phase.contact[side]
    edge = np.array([-half if c is Contact.HEEL else half, 0.0, 0.0])
    return pitched_about_edge(phase.footholds[side], edge, pitch0 + (pitch1 - pitch0) * smoothstep(u))


def fit_joint_guess(tr: Transcription, targets, q_start: np.ndarray, per_section: int = 6) -> np.ndarray:
    """IK at ``per_section`` samples per section of targets(t) -> (anchor, anchor xyyaw, base, sole)
    and a spline fit.  Returns joint coefficients (n_coeffs, n)."""
    ik = PoseIK(tr.fns.model)
    r = tr.robot
    ts = section_grid(tr.knots, per_section)
    qs, q = [], q_start
    for t in ts:
        anchor_side, anchor, base, sole = targets(t)
        q = ik.solve(anchor_side, anchor, base, sole, q, lower=r.lower, upper=r.upper)
        qs.append(q)
    return tr.spline.fit(ts, np.array(qs))


def blend_joint_guess(tr: Transcription, C: np.ndarray, q_of, weight, per_section: int = 6) -> np.ndarray:
    """Joint coefficients (n_coeffs, n) of a spline fit to (1 - w) q_C(t) + w q_of(t), with
    q_C the spline of coefficients C, w = weight(t) in [0, 1] and q_of(t) (n,) [rad] (called
    only where w > 0), sampled as ``fit_joint_guess`` samples."""
    ts = section_grid(tr.knots, per_section)
    qs = tr.spline.evaluate(C, ts, 0)
    for i, t in enumerate(ts):
        w = float(weight(t))
        if w > 0:
            qs[i] = (1 - w) * qs[i] + w * np.asarray(q_of(t))
    return tr.spline.fit(ts, qs)


def bent_posture(robot) -> np.ndarray:
    """A knees-bent start for the IK iterations: hips and ankles flexed, knees bent."""
    q = np.zeros(robot.n)
    for side in ("left", "right"):
        q[robot.index(side, "hip_pitch")] = -0.3
        q[robot.index(side, "knee")] = 0.6
        q[robot.index(side, "ankle_pitch")] = -0.3
    return np.clip(q, robot.lower, robot.upper)


def wrench_guess(tr: Transcription, schedule: Schedule) -> list[np.ndarray]:
    """The landing foot of each double-support run takes the weight over (smoothstep in time); a
    foot's share is zero where a boundary constraint unloads it and one half where the motion
    starts or ends standing.  The CoP sits on the contact point, moving to the sole centre after
    a same-foot change of contact state.  Coefficients (n_coeffs, k) per interval in units of m g
    (see ``Transcription``); call after the boundary constraints (they mark the unloaded ends)."""
    out = []
    run_start = run_end = 0.0
    landing = None
    for i, (iv, s) in enumerate(zip(tr.intervals, tr.wsplines)):
        if i == 0 or abs(tr.intervals[i - 1].t1 - iv.t0) > 1e-12:  # a new run of double support
            run_start = iv.t0
            run_end = iv.t1
            for nxt in tr.intervals[i + 1 :]:
                if abs(nxt.t0 - run_end) > 1e-12:
                    break
                run_end = nxt.t1
            landing = other(next(ph for ph in schedule.phases if ph.name == iv.phase).anchor)

        def run_share(t):
            u = smoothstep((t - run_start) / (run_end - run_start))
            return u if iv.side == landing else 1.0 - u

        def end_share(t: float) -> float:
            if (i, float(t)) in tr.unloaded:
                return 0.0
            if abs(t - schedule.t0) < 1e-12 or abs(t - schedule.t1) < 1e-12:
                return 0.5
            return float(run_share(t))

        t = np.linspace(iv.t0, iv.t1, 4 * s.n_sections + 1)
        u = smoothstep((t - iv.t0) / (iv.t1 - iv.t0))
        vals = np.zeros((len(t), 6))
        vals[:, 2] = (run_share(t) + (end_share(iv.t0) - run_share(iv.t0)) * (1 - u)
                      + (end_share(iv.t1) - run_share(iv.t1)) * u)
        if i > 0 and tr.intervals[i - 1].side == iv.side and abs(tr.intervals[i - 1].t1 - iv.t0) < 1e-12:
            d = tr.contact_point(i - 1) - tr.contact_point(i)
            u = smoothstep((t - iv.t0) / (iv.t1 - iv.t0))
            vals[:, 3:] = np.cross(d, vals[:, :3]) * (1.0 - u)[:, None]
        out.append(s.fit(t, vals[:, iv.components]))
    return out
