"""A solved motion: the splines, and everything that follows from them at any time.

``Solution.sample(t)`` evaluates joint angles, rates, accelerations, torques, the base pose, ZMP,
CoM and both feet's wrenches with the optimiser's own (CasADi) model; ``unigait.verify`` checks
the written result with Pinocchio instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unigait.model.spatial import matrix_to_quat
from unigait.problem.nodes import NODE_OUT
from unigait.problem.transcription import Transcription


@dataclass
class Samples:
    """Arrays over K sample times: t (K,), phase names (K,), q/dq/ddq/tau (K, n), base_p (K, 3),
    base_quat (K, 4) (x, y, z, w), zmp (K, 2), com (K, 3), wrench[side] (K, 6)."""

    t: np.ndarray
    phase: list[str]
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    base_p: np.ndarray
    base_quat: np.ndarray
    zmp: np.ndarray
    com: np.ndarray
    wrench: dict[str, np.ndarray]


class Solution:
    """Coefficients of a transcription's splines, evaluable anywhere in [t0, t1]."""

    def __init__(self, tr: Transcription, x: np.ndarray):
        self.tr = tr
        self.x = np.asarray(x, dtype=float)
        self.C, self.W = tr.unpack(self.x)  # power coefficients (n_coeffs, n), per interval (n_coeffs_i, k_i)

    def joints(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        return self.tr.spline.evaluate(self.C, np.atleast_1d(t), derivative)

    def sample(self, t: np.ndarray) -> Samples:
        tr = self.tr
        t = np.atleast_1d(np.asarray(t, dtype=float))
        q, dq, ddq = (self.joints(t, d) for d in (0, 1, 2))
        K = len(t)
        res: dict[str, np.ndarray] = {}
        phases = [tr.schedule.phase_at(x) for x in t]
        groups: dict[tuple, list[int]] = {}
        for j, (x, ph) in enumerate(zip(t, phases)):
            given, iv = tr.given_side(ph, x)
            groups.setdefault((tr.schedule.phases.index(ph), given, iv), []).append(j)
        for (pi, given, iv), idx in groups.items():
            ph = tr.schedule.phases[pi]
            ts = t[idx]
            w = np.zeros((len(ts), 6))
            if iv is not None:
                w[:, tr.intervals[iv].components] = tr.weight * tr.wsplines[iv].evaluate(self.W[iv], ts)
            hold = ph.footholds[ph.anchor]
            anchor = np.tile([[hold.x], [hold.y], [hold.yaw]], (1, len(ts)))
            f = tr.fns.node(ph.anchor, given).map(len(ts))
            frame = np.tile(tr.frame(iv)[:, None], (1, len(ts)))
            vals = f(q[idx].T, dq[idx].T, ddq[idx].T, w.T, anchor, frame)
            for name, v in zip(NODE_OUT, vals):
                v = np.array(v).T
                if name not in res:
                    res[name] = np.zeros((K, v.shape[1]))
                res[name][idx] = v
        quat = np.array([matrix_to_quat(R.reshape(3, 3, order="F")) for R in res["base_R"]])
        return Samples(t, [ph.name for ph in phases], q, dq, ddq, res["tau"], res["base_p"], quat,
                       res["zmp"], res["com"], {"left": res["w_left"], "right": res["w_right"]})

    def to_dict(self) -> dict:
        """Enough to re-evaluate exactly: knot times and coefficients of every spline."""
        tr = self.tr
        return {
            "joint_names": list(tr.robot.joint_names),
            "joints": tr.spline.to_dict(self.C),
            "wrench_unit_N": tr.weight,
            "wrenches": [
                {"side": iv.side, "phase": iv.phase, "t0": iv.t0, "t1": iv.t1, "contact": iv.contact.value,
                 "components": [["fx", "fy", "fz", "mx", "my", "mz"][c] for c in iv.components],
                 "frame": {"yaw": float(tr.frame(i)[0]), "point_in_sole_frame": tr.frame(i)[1:].tolist()},
                 "spline": s.to_dict(W),
                 "about": "foothold axes (yaw about world z), about the contact point (sole centre when "
                          "flat, edge midpoint on heel or toe); [F N, M N m] / wrench_unit_N; absent "
                          "components are zero"}
                for i, (iv, s, W) in enumerate(zip(tr.intervals, tr.wsplines, self.W))
            ],
        }
