"""Per-node functions: everything the constraints and the cost need at one instant, as one CasADi
function of the joint state, mapped over all nodes of a problem (one graph, not one per node).

A node function is keyed by (anchor, given): the anchor is the flat foot that fixes the base, the
given foot is the one whose contact wrench is a decision variable; the other foot carries what the
dynamics leave (the total contact wrench, fixed by the six unactuated rows, minus the given one).
Inputs:
    q, dq, ddq (n,)   joint angles [rad], rates [rad/s], accelerations [rad/s^2]
    w_given (6,)      wrench [N, N m] on the ``given`` foot in its *contact frame*: the axes of its
                      foothold (yaw about world z), about its contact point (the sole centre when
                      flat, the heel or toe edge midpoint when rolling); with these axes and this
                      point, normal force, friction and centre of pressure are linear in it
    anchor (3,)       x, y [m], yaw [rad] of the anchor sole centre on the ground
    frame (4,)        the given foot's contact frame: foothold yaw [rad], contact point (3,) [m] in
                      the sole frame
Outputs (column vectors):
    tau (n,) joint torques [N m];  F (3,), M (3,) total contact wrench (M about the world origin);
    zmp (2,) [m];  com (3,) [m];  base_p (3,), base_R (9,) base pose (R column-major);
    sole_p_<side> (3,), sole_R_<side> (9,) sole frames;  w_left, w_right (6,) each foot's wrench
    about its sole centre, world axes.
``motion`` adds, for each side, the sole frame's twist (6,) (velocity of the sole centre, angular
velocity; world axes) and its time derivative (6,), and the ankle (foot link origin) position and
velocity (3,) each.
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca

from unigait.codegen import saved_function
from unigait.model.anchor import anchor_base_motion, flat_sole_pose
from unigait.model.contact import shift_moment, total_contact_wrench, zmp
from unigait.model.model import SymbolicModel
from unigait.model.spatial import rot_z, vee
from unigait.robot import Robot
from unigait.robot.spec import SIDES

NODE_OUT = ("tau", "F", "M", "zmp", "com", "base_p", "base_R",
            "sole_p_left", "sole_R_left", "sole_p_right", "sole_R_right", "w_left", "w_right")
#: The node core's outputs (``node_core``): NODE_OUT without the ZMP, which the rows compute from
#: F and M (``core_outputs``).  The ZMP is the one output not affine in (ddq, w); without it the
#: core's Hessian has no (ddq, w) block and 45 % fewer instructions.
CORE_OUT = tuple(k for k in NODE_OUT if k != "zmp")
#: The row of the node and motion cores' parameters p that is the time scale s (``node_core``):
#: the NLP's parameter, not a constant (``unigait.problem.lifting``).
TIME_ROW = {"node": 7, "motion": 3}
MOTION_OUT = ("twist_left", "dtwist_left", "twist_right", "dtwist_right",
              "ankle_p_left", "ankle_v_left", "ankle_p_right", "ankle_v_right")


def other(side: str) -> str:
    return "right" if side == "left" else "left"


class NodeFunctions:
    """The per-node CasADi functions of one robot, for either anchor foot."""

    def __init__(self, model: SymbolicModel):
        self.model = model
        self.n = model.n
        self._nodes: dict[tuple[str, str], ca.Function] = {}
        self._cores: dict[str, ca.Function] = {}

    def _symbols(self):
        n = self.n
        return (ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("ddq", n),
                ca.SX.sym("w_given", 6), ca.SX.sym("anchor", 3), ca.SX.sym("frame", 4))

    def _kinematics(self, anchor_side, q, dq, ddq, anchor):
        R_s, p_s = flat_sole_pose(anchor[0], anchor[1], anchor[2])
        R_b, p_b, v, a = anchor_base_motion(self.model, anchor_side, R_s, p_s, q, dq, ddq)
        return R_b, p_b, v, a

    def _node_expr(self, anchor_side: str, given: str, q, dq, ddq, w_local, anchor, frame):
        m = self.model
        R_b, p_b, v, a = self._kinematics(anchor_side, q, dq, ddq, anchor)
        poses = m.body_poses(R_b, p_b, q)
        frames = {s: m.sole_frame(s, poses) for s in SIDES}
        gen = m.rnea(R_b, q, v, a)
        F, M = total_contact_wrench(R_b, p_b, gen[:6])
        # the given foot's wrench about the world origin; the rest, about the other sole centre
        rest = other(given)
        (R_g, p_g), p_r = frames[given], frames[rest][1]
        Rz = rot_z(frame[0])
        f_g = Rz @ w_local[:3]
        w_given = ca.vertcat(f_g, Rz @ w_local[3:] + ca.cross(R_g @ frame[1:4], f_g))  # about the sole centre
        m_g_origin = w_given[3:] + ca.cross(p_g, f_g)
        f_r = F - f_g
        w = {given: w_given, rest: ca.vertcat(f_r, shift_moment(f_r, M - m_g_origin, p_r))}
        contact = m.contact_generalized_force(given, R_b, q, w[given]) + m.contact_generalized_force(
            rest, R_b, q, w[rest]
        )
        tau = (gen - contact)[6:]
        out = [tau, F, M, zmp(F, M), m.com(R_b, p_b, q), p_b, ca.reshape(R_b, 9, 1)]
        for s in SIDES:
            out += [frames[s][1], ca.reshape(frames[s][0], 9, 1)]
        out += [w["left"], w["right"]]
        return out

    def node(self, anchor_side: str, given: str) -> ca.Function:
        """The node function of (anchor, given) (see module docstring), built once."""
        key = (anchor_side, given)
        if key not in self._nodes:
            def build():
                syms = self._symbols()
                return ca.Function(f"node_{anchor_side}_{given}", list(syms),
                                   self._node_expr(anchor_side, given, *syms),
                                   ["q", "dq", "ddq", "w_given", "anchor", "frame"], list(NODE_OUT))

            self._nodes[key] = self._saved(f"node_{anchor_side}_{given}", build)
        return self._nodes[key]

    def _saved(self, name: str, build) -> ca.Function:
        """``build()``'s function, kept on disk for this robot (``unigait.codegen.saved_function``)."""
        return saved_function(name, self.model.fingerprint, build)

    def _core(self, key: str, build) -> ca.Function:
        """The core ``key``: ``build()``'s, made (or loaded) once."""
        if key not in self._cores:
            self._cores[key] = self._saved(f"core_{key}", build)
        return self._cores[key]

    def _poses(self, anchor_side: str):
        """(q, dq, ddq, anchor) symbols and the world poses of every body with ``anchor_side``'s
        sole on its foothold."""
        q, dq, ddq, _, anchor, _ = self._symbols()
        R_b, p_b, _, _ = self._kinematics(anchor_side, q, dq, ddq, anchor)
        return q, dq, ddq, anchor, self.model.body_poses(R_b, p_b, q)

    def _build_motion(self, anchor_side: str) -> ca.Function:
        m = self.model
        q, dq, ddq, anchor, poses = self._poses(anchor_side)
        x, dx = ca.vertcat(q, dq), ca.vertcat(dq, ddq)
        out = []
        ankles = []
        for s in SIDES:
            R, p = m.sole_frame(s, poses)
            dp = ca.jtimes(p, q, dq)
            dR = ca.reshape(ca.jtimes(ca.reshape(R, 9, 1), q, dq), 3, 3)
            twist = ca.vertcat(dp, vee(dR @ R.T))
            out += [twist, ca.jtimes(twist, x, dx)]
            pa = poses[m.body_index(m.robot.legs[s].foot_link)][1]
            ankles += [pa, ca.jtimes(pa, q, dq)]
        return ca.Function(f"motion_{anchor_side}", [q, dq, ddq, anchor], out + ankles,
                           ["q", "dq", "ddq", "anchor"], list(MOTION_OUT))

    @cached_property
    def motion(self) -> dict[str, ca.Function]:
        """anchor side -> motion function (sole twists and their rates, ankle positions)."""
        return {s: self._saved(f"motion_{s}", lambda s=s: self._build_motion(s)) for s in SIDES}

    def _build_corners(self, anchor_side: str) -> ca.Function:
        m = self.model
        q, _, _, anchor, poses = self._poses(anchor_side)
        z = []
        for s in SIDES:
            R, p = m.sole_frame(s, poses)
            z.append((ca.repmat(p, 1, 4) + R @ ca.DM(m.robot.legs[s].sole.corners_local().T))[2, :].T)
        return ca.Function(f"corners_{anchor_side}", [q, anchor], [ca.vertcat(*z)], ["q", "anchor"], ["z"])

    @cached_property
    def corners(self) -> dict[str, ca.Function]:
        """anchor side -> (q (n,), anchor (3,)) -> heights (8,) [m] of the sole corners above the
        ground, left then right, each in ``Sole.corners_local`` order: kinematics only, for
        bounds on a grid denser than the nodes (``terms.add_clearance_grid``)."""
        return {s: self._saved(f"corners_{s}", lambda s=s: self._build_corners(s)) for s in SIDES}

    # ------------------------------------------------------------- cores (for lifting)
    def node_core(self, anchor_side: str, given: str) -> ca.Function:
        """``node`` as a core function (see ``unigait.problem.lifting``): z = (q, dq, ddq, w_given)
        (3 n + 6,) with dq and ddq per *reference* second, p = (anchor, frame, s) (8,) -> y = the
        outputs CORE_OUT stacked (69,); read them with ``core_outputs``.  s [-] is the time scale
        (``TIME_ROW``): a real second is s reference seconds' worth of motion, so the node's rates
        are dq / s [rad/s] and its accelerations ddq / s^2 [rad/s^2]."""
        key = f"node_{anchor_side}_{given}"

        def build():
            n = self.n
            z, p = ca.SX.sym("z", 3 * n + 6), ca.SX.sym("p", 8)
            s = p[TIME_ROW["node"]]
            out = self.node(anchor_side, given)(z[:n], z[n:2 * n] / s, z[2 * n:3 * n] / s ** 2, z[3 * n:],
                                                p[:3], p[3:7])
            out = [o for k, o in zip(NODE_OUT, out) if k in CORE_OUT]
            return ca.Function(key, [z, p], [ca.vertcat(*out)], ["z", "p"], ["y"])

        return self._core(key, build)

    def motion_core(self, anchor_side: str) -> ca.Function:
        """``motion`` as a core function: z = (q, dq, ddq) (3 n,) (rates per reference second, as
        ``node_core``), p = (anchor, s) (4,) -> y = the outputs MOTION_OUT stacked (36,), per real
        second."""
        key = f"motion_{anchor_side}"

        def build():
            n = self.n
            z, p = ca.SX.sym("z", 3 * n), ca.SX.sym("p", 4)
            s = p[TIME_ROW["motion"]]
            out = self.motion[anchor_side](z[:n], z[n:2 * n] / s, z[2 * n:] / s ** 2, p[:3])
            return ca.Function(key, [z, p], [ca.vertcat(*out)], ["z", "p"], ["y"])

        return self._core(key, build)

    def corners_core(self, anchor_side: str) -> ca.Function:
        """``corners`` as a core function: z = q (n,), p = anchor (3,) -> y = heights (8,)."""
        key = f"corners_{anchor_side}"

        def build():
            z, p = ca.SX.sym("z", self.n), ca.SX.sym("p", 3)
            return ca.Function(key, [z, p], [self.corners[anchor_side](z, p)], ["z", "p"], ["y"])

        return self._core(key, build)


def node_functions(robot: Robot) -> NodeFunctions:
    """``robot``'s NodeFunctions, made once per Robot object and kept on it: the gaits planned
    in one process (a walk's pieces, a benchmark's repeats, a re-plan) share their expressions
    and compiled derivatives (``unigait.oracle.core_derivatives``) instead of building and
    loading them again (0.8 s of each walk's cyclic step, before its start gait could be forked)."""
    fns = robot.__dict__.get("_node_functions")
    if fns is None:
        fns = robot._node_functions = NodeFunctions(SymbolicModel(robot))
    return fns


def core_outputs(fn: ca.Function, y) -> dict:
    """A node core's output y (69, N) (SX or MX) as the node function ``fn``'s named outputs,
    NODE_OUT, with the ZMP computed from F and M."""
    out = split_outputs(fn, CORE_OUT, y)
    out["zmp"] = zmp(out["F"], out["M"])
    return {k: out[k] for k in NODE_OUT}


def split_outputs(fn: ca.Function, names: tuple[str, ...], y) -> dict:
    """A core's stacked output y (ny, N) (SX or MX): ``fn``'s outputs ``names``, stacked in that
    order, split into a dict (rows per output as in ``fn``)."""
    offsets = [0]
    for k in names:
        offsets.append(offsets[-1] + fn.size1_out(fn.index_out(k)))
    return dict(zip(names, ca.vertsplit(y, offsets)))
