"""Inverse kinematics for initial guesses: joint angles that put the base and the non-anchor sole
at given world poses while the anchor sole lies flat at its foothold (12 equations, 12 unknowns,
damped Newton)."""

from __future__ import annotations

import weakref

import casadi as ca
import numpy as np

from unigait.buffered import Buffered
from unigait.codegen import saved_function
from unigait.errors import UnigaitError
from unigait.model.anchor import anchor_base_pose, flat_sole_pose
from unigait.model.model import SymbolicModel
from unigait.model.spatial import vee
from unigait.problem.nodes import other
from unigait.robot.spec import SIDES


class IKError(UnigaitError):
    """A target the legs cannot reach."""


class PoseIK:
    """Solve  base pose = target,  other sole pose = target,  given the anchor foothold."""

    def __init__(self, model: SymbolicModel):
        self.model = model
        self._calls: dict[str, Buffered] = {}

    @property
    def residual(self) -> dict[str, ca.Function]:
        """Per anchor side: (q, anchor, Rb, pb, Ro, po) -> (r (12,), dr/dq (12, n), dense); built once
        per model."""
        if self.model not in _RESIDUALS:
            m = self.model  # kept on disk for the robot (unigait.codegen.saved_function)
            _RESIDUALS[m] = {side: saved_function(f"ik_{side}", m.fingerprint, lambda side=side: _residual(m, side))
                             for side in SIDES}
        return _RESIDUALS[self.model]

    def _call(self, side: str) -> Buffered:
        """``residual[side]`` on fixed numpy buffers (``unigait.buffered``): a call costs about a
        microsecond instead of 45."""
        if side not in self._calls:
            self._calls[side] = Buffered(self.residual[side])
        return self._calls[side]

    def solve(self, anchor_side: str, anchor: np.ndarray, base: tuple, sole: tuple,
              q0: np.ndarray, *, lower=None, upper=None, tol: float = 1e-10, iters: int = 60) -> np.ndarray:
        """Joint angles (n,) [rad].  base, sole: (R (3, 3), p (3,)) world targets; q0: start."""
        call = self._call(anchor_side)
        ins, (r_out, J_out), evaluate = call.ins, call.outs, call.run
        for a, v in zip(ins[1:], (anchor, base[0], base[1], sole[0], sole[1])):
            a[...] = np.reshape(v, a.shape)
        q = np.array(q0, dtype=float)
        n = len(q)
        for _ in range(iters):
            ins[0][:, 0] = q
            evaluate()
            r, J = r_out[:, 0], np.ascontiguousarray(J_out)  # C order, as np.array(DM) gave: the same bits
            if np.linalg.norm(r) < tol:
                return q
            step = np.linalg.solve(J.T @ J + 1e-8 * np.eye(n), J.T @ r)
            scale = min(1.0, 0.5 / max(1e-12, np.max(np.abs(step))))
            q = q - scale * step
            if lower is not None:
                q = np.clip(q, lower, upper)
        if np.linalg.norm(r) > 1e-6:
            raise IKError(
                f"inverse kinematics did not reach the target (residual {np.linalg.norm(r):.2e}); "
                "the step or the swing height may be beyond the legs' reach"
            )
        return q


#: PoseIK's residual functions per model (weakly: they go with it)
_RESIDUALS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _residual(m: SymbolicModel, side: str) -> ca.Function:
    q = ca.SX.sym("q", m.n)
    anchor = ca.SX.sym("anchor", 3)
    Rb_t, pb_t = ca.SX.sym("Rb", 3, 3), ca.SX.sym("pb", 3)
    Ro_t, po_t = ca.SX.sym("Ro", 3, 3), ca.SX.sym("po", 3)
    R_s, p_s = flat_sole_pose(anchor[0], anchor[1], anchor[2])
    R_b, p_b = anchor_base_pose(m, side, R_s, p_s, q)
    R_o, p_o = m.sole_frame(other(side), m.body_poses(R_b, p_b, q))
    r = ca.vertcat(p_b - pb_t, vee(Rb_t.T @ R_b), p_o - po_t, vee(Ro_t.T @ R_o))
    return ca.Function(f"ik_{side}", [q, anchor, Rb_t, pb_t, Ro_t, po_t], [ca.densify(r), ca.densify(ca.jacobian(r, q))])
